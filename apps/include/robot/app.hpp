#pragma once
//! @file app.hpp
//! The robot's control loop (see docs/deployment.md). Exit codes of run():
//!   0 normal end (signal or robot.duration_s), 1 runtime failure (DDS, log file),
//!   2 configuration error, 3 the driver kept failing for drive.error_exit_s.

#include <atomic>

#include "robot/config.hpp"

namespace robot {

enum ExitCode { kExitOk = 0, kExitRuntime = 1, kExitConfig = 2, kExitDriver = 3 };

//! Builds everything from `cfg` (throws ConfigError for a file that does not load) without
//! opening devices or the network: what --check validates beyond the YAML itself.
void check_resources(const RobotConfig& cfg);

//! Runs until `stop` becomes true, robot.duration_s passes, or a fatal driver failure.
int run(const RobotConfig& cfg, const std::atomic<bool>& stop);

}  // namespace robot
