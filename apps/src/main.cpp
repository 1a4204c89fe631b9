//! formation-robot: the on-robot app. See docs/deployment.md.
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include <sys/stat.h>

#include "robot/app.hpp"
#include "robot/config.hpp"
#include "robot/driver.hpp"
#include "robot/signals.hpp"

#ifndef FORMATION_VERSION
#define FORMATION_VERSION "0.0.0"
#endif

namespace {

std::atomic<bool> g_stop{false};

//! Makes the log file's directory when it is missing (as `mkdir -p`, mode 0755), so that a
//! run by hand finds what systemd's LogsDirectory= makes for the service. When it cannot
//! be made, --check and the run stop here (exit 2) and say why and what to do.
void make_log_dir(const std::string& path) {
  if (path == "-") return;
  const std::size_t slash = path.find_last_of('/');
  if (slash == std::string::npos || slash == 0) return;
  const std::string dir = path.substr(0, slash);
  for (std::size_t end = dir.find('/', 1);; end = dir.find('/', end + 1)) {
    const std::string part = dir.substr(0, end);
    if (::mkdir(part.c_str(), 0755) != 0 && errno != EEXIST)
      throw robot::ConfigError("log.path", path,
                               "its directory " + dir + " is missing and cannot be made (" + part +
                                   ": " + std::strerror(errno) + "): create it, e.g. sudo install -d -o "
                                   "$(id -un) " + dir + ", or give --log FILE");
    if (end == std::string::npos) return;
  }
}

void usage(FILE* out) {
  std::fprintf(out,
               "usage: formation-robot --config ROBOT.yaml [--check] [--dry-run] [--duration S]\n"
               "\n"
               "Runs one robot of a leader-follower formation: cameras -> mark detection ->\n"
               "predictive controller -> motor driver, velocities shared over Cyclone DDS as\n"
               "ROS 2 geometry_msgs/msg/TwistStamped on rt/<ns>/formation/velocity.\n"
               "\n"
               "  --config PATH   the robot's YAML file (apps/config/*.yaml are examples)\n"
               "  --check         validate the file and the files it names (making log.path's\n"
               "                  directory when missing), print the resolved config as YAML,\n"
               "                  exit 0 (2 on an error)\n"
               "  --dry-run       run everything but the motors (the null driver)\n"
               "  --duration S    stop after S seconds (overrides robot.duration_s)\n"
               "  --log PATH      override log.path (\"-\" is stdout)\n"
               "  --help          this text\n"
               "  --version       print the version\n"
               "\n"
               "Exit codes: 0 stopped by SIGINT/SIGTERM or duration, 1 runtime failure,\n"
               "2 configuration error (names the key), 3 driver failed for drive.error_exit_s.\n"
               "Any other catchable signal also stops the motors first, then ends the process\n"
               "the way that signal does (SIGTSTP: exit 148; the robot cannot be paused).\n");
}

}  // namespace

int main(int argc, char** argv) {
  std::string config_path, log_override;
  bool check = false, dry_run = false;
  double duration = -1.0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* name) -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "formation-robot: %s needs a value\n", name);
        std::exit(robot::kExitConfig);
      }
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      usage(stdout);
      return 0;
    } else if (a == "--version") {
      std::printf("formation-robot %s\n", FORMATION_VERSION);
      return 0;
    } else if (a == "--config") {
      config_path = value("--config");
    } else if (a.rfind("--config=", 0) == 0) {
      config_path = a.substr(9);
    } else if (a == "--check") {
      check = true;
    } else if (a == "--dry-run") {
      dry_run = true;
    } else if (a == "--duration") {
      const std::string v = value("--duration");
      char* end = nullptr;
      duration = std::strtod(v.c_str(), &end);
      if (end == v.c_str() || *end || !(duration > 0.0)) {
        std::fprintf(stderr, "formation-robot: --duration %s: must be a number > 0\n", v.c_str());
        return robot::kExitConfig;
      }
    } else if (a == "--log") {
      log_override = value("--log");
    } else {
      std::fprintf(stderr, "formation-robot: unknown argument %s\n", a.c_str());
      usage(stderr);
      return robot::kExitConfig;
    }
  }
  if (config_path.empty()) {
    std::fprintf(stderr, "formation-robot: --config is required\n");
    usage(stderr);
    return robot::kExitConfig;
  }

  robot::RobotConfig cfg;
  try {
    cfg = robot::load_config(config_path);
    cfg.dry_run = dry_run;
    if (duration > 0.0) cfg.duration = duration;
    if (!log_override.empty()) cfg.log.path = log_override;
    make_log_dir(cfg.log.path);
    robot::check_resources(cfg);
  } catch (const robot::ConfigError& e) {
    std::fprintf(stderr, "formation-robot: %s: %s\n", config_path.c_str(), e.what());
    return robot::kExitConfig;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "formation-robot: %s: config error: %s\n", config_path.c_str(), e.what());
    return robot::kExitConfig;
  }
  if (check) {
    std::fputs(robot::to_yaml(cfg).c_str(), stdout);
    return 0;
  }

  robot::install_signal_handlers(g_stop);

  try {
    const int code = robot::run(cfg, g_stop);
    // The motors are stopped and the log closed: now end as the signal asked.
    if (code == robot::kExitOk && robot::stop_signal() != 0) {
      const int by_signal = robot::finish_after_stop(robot::stop_signal());
      if (by_signal != 0) return by_signal;
    }
    return code;
  } catch (const robot::ConfigError& e) {
    std::fprintf(stderr, "formation-robot: %s: %s\n", config_path.c_str(), e.what());
    return robot::kExitConfig;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "formation-robot: fatal: %s\n", e.what());
    return robot::kExitRuntime;
  }
}
