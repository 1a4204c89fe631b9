#pragma once
//! @file driver_supervisor.hpp
//! Runs a MotorDriver through faults, with time as an argument (a fake clock in tests).
//!
//! The rules (docs/deployment.md, "Safety"):
//! - Commands reach the driver only while it is Running: open, and the motors confirmed
//!   healthy (DriverStatus::Ok). While it is Starting it gets zero, so a reconnect never
//!   ramps the wheels up before the axes answer (issue 22, item 3).
//! - A fault (DriverStatus::Fail) sends zero if the link still takes it, then idle
//!   (shutdown), closes the link and reconnects after a backoff that starts at
//!   drive.retry_initial_s and doubles up to drive.retry_max_s.
//! - A fault episode starts at the first fault (or at start-up) and ends only after the
//!   driver has been Running for drive.error_exit_s without a break. Neither an open() nor
//!   a short recovery resets its clock or the backoff, so a persistent fault and a
//!   repeated one both end the same way: once an episode with a fault in it is older
//!   than drive.error_exit_s and the driver is not Running, failed() is true (exit 3).

#include <cstdint>
#include <functional>
#include <string>

#include "robot/config.hpp"
#include "robot/driver.hpp"

namespace robot {

class DriverSupervisor {
 public:
  //! Receives driver_error, driver_retry, driver_ready, driver_recovered, driver_failed.
  using EventSink = std::function<void(double t, const char* event, const std::string& detail)>;

  DriverSupervisor(MotorDriver& driver, const DriveConfig& cfg, EventSink sink);

  //! Opens the driver at time `t` [s].
  void start(double t);
  //! One control period at time `t` [s]: `w` goes out if the driver is Running (zero
  //! while Starting, nothing while Down), a due reconnect is tried, and the episode clock
  //! is checked. Returns the speeds actually commanded.
  WheelSpeeds step(double t, const WheelSpeeds& w);
  //! Zero if the link is open, then idle, then close. Never throws.
  void stop() noexcept;

  bool running() const noexcept { return state_ == State::Running; }
  //! The driver has not been Running for drive.error_exit_s of an episode: exit 3.
  bool failed() const noexcept { return failed_; }
  //! The last fault, or what a Starting driver waits for; empty while Running.
  const std::string& error() const noexcept { return error_; }
  uint64_t faults() const noexcept { return faults_; }
  uint64_t opens() const noexcept { return opens_; }

 private:
  enum class State { Down, Starting, Running };
  void fault(double t, const std::string& why);
  void try_open(double t);
  void became_ready(double t);

  MotorDriver& driver_;
  DriveConfig cfg_;
  EventSink sink_;
  State state_ = State::Down;
  bool failed_ = false;
  std::string error_;
  uint64_t faults_ = 0, opens_ = 0;
  double episode_since_ = -1.0;  // [s] start of the current fault episode; -1: none
  double running_since_ = 0.0;   // [s]
  double next_retry_ = 0.0;      // [s]
  double backoff_ = 0.0;         // [s] the wait after the next failure
};

}  // namespace robot
