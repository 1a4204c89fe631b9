#pragma once
//! @file config_sources.hpp
//! Internal to config.cpp: robot.clock and the `dds:` camera sources (issue 25), read,
//! checked against the rest of the file, and written back by to_yaml for --check.

#include <string>

#include <yaml-cpp/yaml.h>

#include "config_section.hpp"
#include "robot/config.hpp"

namespace robot {
namespace config_yaml {

//! robot.clock: monotonic (default) | ros.
RobotConfig::Clock read_clock(Section& robot);
//! A camera's source as the file gives it: a dds: source is checked and kept as it is
//! (not a path); true if it was one.
bool read_dds_source(const std::string& key, const std::string& source);
//! What these keys need elsewhere in the file: DDS (communication.enabled).
void check_sources(const RobotConfig& c);
const char* clock_name(RobotConfig::Clock clock) noexcept;

}  // namespace config_yaml
}  // namespace robot
