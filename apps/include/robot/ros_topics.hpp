#pragma once
//! @file ros_topics.hpp
//! The robot's ROS 2 topics besides its velocity (issue 26), on the DdsLink's participant
//! with ROS 2 wire names (rt/<ns>/..., pkg::msg::dds_::T_), and the same messages handed
//! to the recorder (recorder.hpp). Per period, from the loop's own values:
//!  - /<ns>/formation/command   geometry_msgs/TwistStamped, the body velocity commanded
//!  - /<ns>/odom                nav_msgs/Odometry, frame <ns>/odom, child <ns>/base_link,
//!                              integrated from the wheel speeds sent (no encoder feedback)
//!  - /<ns>/formation/leader_pose geometry_msgs/PoseStamped in <ns>/base_link (follower)
//!  - /<ns>/formation/detection formation_msgs/Detection, one per mark found (follower)
//!  - /<ns>/formation/error     formation_msgs/FormationError (follower)
//!  - /<ns>/formation/state     formation_msgs/SafetyState, on change and every
//!                              communication.republish_interval_s
//!  - /tf_static                tf2_msgs/TFMessage, <ns>/base_link -> <ns>/camera_<i>, once
//! QoS: reliable (so both reliable and best-effort readers match), keep-last, never
//! blocking (max_blocking_time 0); state and tf_static transient-local. A writer that
//! cannot be created (DDS Security permissions, say) is left out and named by
//! unavailable(); writing never throws and never blocks the loop.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <formation/types.hpp>

#include "robot/config.hpp"
#include "robot/driver.hpp"
#include "robot/safety.hpp"
#include "robot/vision.hpp"

namespace robot {

class DdsLink;
class Recorder;

//! What one control period hands to the topics and the recorder.
struct PeriodOutput {
  uint64_t k = 0;               //!< the period's index (the log's `k`)
  double t = 0.0;               //!< [s] monotonic, since the start (the log's `t`)
  double realtime = 0.0;        //!< [s] CLOCK_REALTIME at the period's start: every stamp
  formation::Twist2 cmd;        //!< the command sent this period
  WheelSpeeds wheels;           //!< [turns/s] what went to the driver
  bool motors_enabled = false;  //!< the driver runs with the motors confirmed healthy
  SafetyMode mode = SafetyMode::Ok;
  const char* reason = "";      //!< why `mode` (safety_reason())
  const std::vector<MarkObservation>* detections = nullptr;  //!< follower: marks this period
  const formation::Pose2* leader = nullptr;  //!< follower: the leader estimate, null: none
  bool velocity_published = false;           //!< DdsLink::publish() wrote the velocity
  const formation::Twist2* cmd_vel = nullptr;  //!< leader: the operator command taken, or null
};

//! A few words on why the robot is in `mode` ("" for ok); `driver_error` for driver_fault.
const char* safety_reason(SafetyMode mode, const char* driver_error) noexcept;

//! Unicycle odometry from the wheel speeds sent: the exact arc (paper eq. 4) of the last
//! period's body velocity over the time it was applied.
class WheelOdometry {
 public:
  explicit WheelOdometry(const DriveConfig& drive) : drive_(drive) {}
  //! Integrates the previous wheel speeds over `dt` [s], then takes `w` as the current.
  void update(const WheelSpeeds& w, double dt) noexcept;
  const formation::Pose2& pose() const noexcept { return pose_; }
  //! Body velocity of the current wheel speeds (inverse of wheel_speeds()).
  const formation::Twist2& twist() const noexcept { return twist_; }

 private:
  DriveConfig drive_;
  formation::Pose2 pose_;
  formation::Twist2 twist_;
};

class RosOutputs {
 public:
  //! `dds` (null: DDS off) and `rec` (null: no recording) outlive this. Opens the writers
  //! of communication.publish on dds's participant.
  RosOutputs(const RobotConfig& cfg, DdsLink* dds, Recorder* rec);
  ~RosOutputs();
  RosOutputs(const RosOutputs&) = delete;
  RosOutputs& operator=(const RosOutputs&) = delete;

  //! Publishes and records this period's messages. Never throws.
  void period(const PeriodOutput& p) noexcept;
  //! The final state (mode shutdown, motors disabled) after the motors were stopped.
  void stop(const PeriodOutput& p) noexcept;

  //! "command odom state tf_static ..." the topics published on DDS, for the start event.
  std::string published_line() const;
  //! Topics whose writer could not be created ("" none), for an event.
  const std::string& unavailable() const noexcept { return unavailable_; }
  uint64_t written() const noexcept { return written_; }  //!< DDS samples written
  uint64_t failed() const noexcept { return failed_; }    //!< DDS writes that failed

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string unavailable_;
  uint64_t written_ = 0, failed_ = 0;
};

}  // namespace robot
