#pragma once
//! @file sim_clock.hpp
//! The robot's clock. By default the loop's period, the watchdogs and every timeout run on
//! CLOCK_MONOTONIC and messages are stamped with CLOCK_REALTIME. With `robot.clock: ros`
//! (ROS 2's use_sim_time) both come from the newest rosgraph_msgs/msg/Clock on rt/clock
//! (a simulator's time, which may run slower or faster than real time): a RosClock, while
//! it exists, is the process's clock. Stage timings in the log stay on CLOCK_MONOTONIC
//! (they measure the computer, not the simulated world).

#include <atomic>
#include <cstdint>
#include <memory>

namespace robot {

//! [s] the robot's time: CLOCK_MONOTONIC, or the ROS time of the newest Clock message.
double clock_now() noexcept;
//! [s] the time in message stamps: CLOCK_REALTIME, or the ROS time (as rclcpp does).
double stamp_now() noexcept;
//! Sleeps until clock_now() >= t, or until `stop` (checked at least every 50 ms of real
//! time) or a signal (EINTR) ends the wait early.
void clock_sleep_until(double t, const std::atomic<bool>& stop) noexcept;

//! Reads rosgraph_msgs/msg/Clock on rt/clock (best effort, volatile, keep-last 1: it
//! matches reliable and best-effort publishers, as rclcpp's ClockQoS does) on `participant`,
//! and is the process's clock from its construction to its destruction. Before the first
//! message the time is 0, as in ROS 2. A message older than the newest is ignored and
//! counted: the robot's time never goes back.
class RosClock {
 public:
  explicit RosClock(int32_t participant);  //!< throws std::runtime_error (DDS)
  ~RosClock();
  RosClock(const RosClock&) = delete;
  RosClock& operator=(const RosClock&) = delete;
  //! Waits (real time) until the first Clock message came, `stop`, or `timeout_s`. True if
  //! one came.
  bool wait_first(const std::atomic<bool>& stop, double timeout_s) const;
  uint64_t received() const noexcept;  //!< Clock messages taken
  uint64_t backwards() const noexcept; //!< messages ignored for going back in time

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace robot
