#pragma once
//! @file config_ros.hpp
//! Internal to config.cpp: the keys of issue 26, communication.publish,
//! communication.cmd_vel_type and the recording section (read, validated, and written
//! back by to_yaml for --check).

#include <string>

#include <yaml-cpp/yaml.h>

#include "config_section.hpp"
#include "robot/config.hpp"

namespace robot {
namespace config_yaml {

//! The topic names communication.publish accepts, in the order to_yaml lists them.
extern const char* const kRosTopicNames[7];

//! communication.publish and communication.cmd_vel_type, from the communication section.
void read_ros_topics(Section& comm, CommConfig& cc);
//! The recording section (absent: recording off). Relative dirs resolve against `base_dir`.
RecordingConfig read_recording(Section rec, const std::string& base_dir);

void emit_ros_topics(YAML::Emitter& e, const CommConfig& cc);  //!< keys inside communication
void emit_recording(YAML::Emitter& e, const RecordingConfig& r);  //!< the recording section

}  // namespace config_yaml
}  // namespace robot
