#include "config_sources.hpp"

#include "robot/dds_camera.hpp"

namespace robot {
namespace config_yaml {

RobotConfig::Clock read_clock(Section& robot) {
  return robot.choice("clock", "monotonic", {"monotonic", "ros"}) == "ros" ? RobotConfig::Clock::Ros
                                                                           : RobotConfig::Clock::Monotonic;
}

bool read_dds_source(const std::string& key, const std::string& source) {
  if (!is_dds_source(source)) return false;
  check_dds_source(key, source);
  return true;
}

void check_sources(const RobotConfig& c) {
  if (c.clock == RobotConfig::Clock::Ros && !c.comm.enabled)
    throw ConfigError("robot.clock", "ros",
                      "needs communication.enabled: the time comes over DDS on rt/clock");
  for (std::size_t i = 0; i < c.cameras.size(); ++i)
    if (is_dds_source(c.cameras[i].source) && !c.comm.enabled)
      throw ConfigError("cameras[" + std::to_string(i) + "].source", c.cameras[i].source,
                        "needs communication.enabled: the frames come over DDS");
}

const char* clock_name(RobotConfig::Clock clock) noexcept {
  return clock == RobotConfig::Clock::Ros ? "ros" : "monotonic";
}

}  // namespace config_yaml
}  // namespace robot
