#pragma once
//! @file ros_msgs.hpp
//! The ROS 2 messages the robot publishes and records, as ROS 2 bags describe them: the
//! `ros2msg` schema text (the type's .msg definition, then each type it uses after a line
//! of 80 '=' and `MSG: pkg/Type`, as rosbag2 writes it) and the CDR bytes of a sample
//! (cdr.hpp), encoded from the same C structs that go to DDS (apps/idl/RosMsgs.idl).
//! formation_msgs definitions come from python/formation/msg/*.msg, embedded at build time.

#include <string>
#include <vector>

#include "RosMsgs.h"
#include "robot/cdr.hpp"

namespace robot {

//! sensor_msgs/msg/CompressedImage, recorded only (never published on DDS).
struct CompressedImage {
  std_msgs_msg_dds__Header_ header{};
  const char* format = "jpeg";
  std::vector<uint8_t> data;  //!< the JPEG file's bytes
};

//! The ros2msg schema of `type` ("geometry_msgs/msg/TwistStamped"; "pkg/Type" works too)
//! with its dependencies. Throws std::invalid_argument for a type it does not know.
std::string ros2msg_schema(const std::string& type);
//! Every type ros2msg_schema() knows, as pkg/msg/Type.
std::vector<std::string> ros2msg_types();

//! CDR of one sample (clears `w` first).
void encode(const geometry_msgs_msg_dds__Twist_& m, CdrWriter& w);
void encode(const geometry_msgs_msg_dds__TwistStamped_& m, CdrWriter& w);
void encode(const geometry_msgs_msg_dds__PoseStamped_& m, CdrWriter& w);
void encode(const nav_msgs_msg_dds__Odometry_& m, CdrWriter& w);
void encode(const tf2_msgs_msg_dds__TFMessage_& m, CdrWriter& w);
void encode(const formation_msgs_msg_dds__Detection_& m, CdrWriter& w);
void encode(const formation_msgs_msg_dds__FormationError_& m, CdrWriter& w);
void encode(const formation_msgs_msg_dds__SafetyState_& m, CdrWriter& w);
void encode(const CompressedImage& m, CdrWriter& w);

}  // namespace robot
