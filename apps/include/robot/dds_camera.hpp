#pragma once
//! @file dds_camera.hpp
//! A camera whose frames come over DDS: `cameras[i].source: dds:<topic>` reads ROS 2
//! sensor_msgs/msg/Image on the DDS topic rt/<topic> (a ROS 2 camera driver's image_raw,
//! or the SIL world's rendered frames). Encodings bgr8, rgb8 and mono8; anything else, or
//! a sample whose sizes do not add up, is refused and counted (never a crash).
//! The reader is best effort, volatile, keep-last 1: it matches reliable and best-effort
//! (sensor data QoS) publishers, and the loop always gets the newest frame.

#include <cstdint>
#include <memory>
#include <string>

#include "robot/vision.hpp"

namespace robot {

//! "dds:" at the start of a camera source.
bool is_dds_source(const std::string& source) noexcept;
//! The DDS topic of a `dds:<topic>` source: `dds:/robot2/camera/image_raw` and
//! `dds:robot2/camera/image_raw` are both rt/robot2/camera/image_raw (ROS 2's mapping).
std::string dds_camera_topic(const std::string& source);
//! Throws ConfigError (key) unless `source` is dds: with a valid ROS 2 topic name.
void check_dds_source(const std::string& key, const std::string& source);

//! Opens the reader on `participant` (DdsLink::participant()). Throws ConfigError naming
//! cameras[index].source when DDS refuses the topic or reader.
std::unique_ptr<FrameSource> open_dds_camera(const CameraConfig& cam, int index,
                                             int32_t participant);

}  // namespace robot
