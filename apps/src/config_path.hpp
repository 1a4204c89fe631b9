#pragma once
//! @file config_path.hpp
//! Internal to config.cpp: `limits:` and the leader's `path:`, in the robot's own names or
//! in the simulator's scenario vocabulary (docs/simulator.md, "Scenario files"), so that a
//! scenario's sections can be copied into a robot's config as they are.

#include <vector>

#include <yaml-cpp/yaml.h>

#include "config_section.hpp"
#include "robot/config.hpp"

namespace robot {
namespace config_yaml {

//! `limits:` into c.controller.limits: v_min | v_min_m_s, v_max | v_max_m_s,
//! omega_max | omega_max_rad_s, a_max | a_max_m_s2, alpha_max | alpha_max_rad_s2 (one of
//! each pair). Throws ConfigError naming the key.
void read_limits(Section& top, RobotConfig& c);

//! `leader.path`: the scenario's segments (line, arc, circle, stop, twist, sine) as the
//! script of constant velocities the robot runs; a sine segment becomes one entry per
//! control period at its velocity in the middle of that period. `key` names the list in
//! errors; every velocity is checked against `limits`.
std::vector<ScriptSegment> read_path(const YAML::Node& segs, const std::string& key,
                                     const formation::Limits& limits, double period);

}  // namespace config_yaml
}  // namespace robot
