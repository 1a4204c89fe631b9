#pragma once
//! @file config_controller.hpp
//! Internal to config.cpp: the `controller:` and `avoidance:` sections, read and written
//! with the simulator's names (docs/deployment.md, "Configuration"; docs/controller.md).

#include <yaml-cpp/yaml.h>

#include "config_section.hpp"
#include "robot/config.hpp"

namespace robot {
namespace config_yaml {

//! Reads `controller:` into c.controller (c.period and c.controller.limits set before) and
//! c.leads, then `avoidance:` into c.avoidance and the controller's separation fields.
//! Throws ConfigError naming the key.
void read_controller(Section& top, RobotConfig& c);
//! Writes both sections back (every default filled in), for --check.
void write_controller(YAML::Emitter& e, const RobotConfig& c);

}  // namespace config_yaml
}  // namespace robot
