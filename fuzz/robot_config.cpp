// Fuzz target: the robot's YAML config (robot::parse_config, what load_config and --check
// run). Contract: any text gives a RobotConfig or a robot::ConfigError (which names the
// key, the value and the problem); anything else escaping is a defect, since main()
// would then print an error without a key. A config that parses must print (--check,
// to_yaml) to YAML that parses again to the same printout, or --check would show a file
// that the robot refuses. Relative paths resolve against apps/config, so inputs can
// name the example camera_info and mark files.
#include <cstdint>
#include <exception>
#include <string>

#include "fuzz_common.hpp"
#include "robot/config.hpp"

#ifndef FORMATION_FUZZ_CONFIG_DIR
#error "FORMATION_FUZZ_CONFIG_DIR (apps/config) must be defined"
#endif

namespace {

// [B] a config is a few kB; longer inputs only slow the fuzzer down.
constexpr std::size_t kMaxInput = 64 * 1024;

bool parse(const std::string& text, robot::RobotConfig& out, std::string& error) {
  try {
    out = robot::parse_config(text, FORMATION_FUZZ_CONFIG_DIR);
    return true;
  } catch (const robot::ConfigError& e) {
    error = e.what();
    return false;
  } catch (const std::exception& e) {
    fuzz::fail("robot_config", std::string("parse_config threw a non-ConfigError: ") + e.what());
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size > kMaxInput) return -1;  // not added to the corpus
  const std::string text(reinterpret_cast<const char*>(data), size);
  robot::RobotConfig c;
  std::string error;
  if (!parse(text, c, error)) return 0;
  std::string printed;
  try {
    printed = robot::to_yaml(c);
  } catch (const std::exception& e) {
    fuzz::fail("robot_config", std::string("to_yaml threw: ") + e.what());
  }
  robot::RobotConfig again;
  if (!parse(printed, again, error))
    fuzz::fail("robot_config", "--check prints a config that does not parse again: " + error +
                                   "\n--- printed:\n" + printed);
  if (robot::to_yaml(again) != printed)
    fuzz::fail("robot_config", "--check output changes when parsed again:\n" + printed +
                                   "\n--- second:\n" + robot::to_yaml(again));
  return 0;
}
