#include "robot/driver_supervisor.hpp"

#include <algorithm>
#include <cstdio>

#include "robot/signals.hpp"

namespace robot {

DriverSupervisor::DriverSupervisor(MotorDriver& driver, const DriveConfig& cfg, EventSink sink)
    : driver_(driver), cfg_(cfg), sink_(std::move(sink)), backoff_(cfg.retry_initial) {}

void DriverSupervisor::start(double t) {
  // Until the motors confirm, start-up counts as an episode: a driver that never becomes
  // healthy fails after drive.error_exit_s like one that broke.
  episode_since_ = t;
  try_open(t);
}

void DriverSupervisor::try_open(double t) {
  ++opens_;
  DriverStatus st = driver_.open();
  if (!st.ok) {
    error_ = st.error;
    driver_.close();
    next_retry_ = t + backoff_;
    char next[48];
    std::snprintf(next, sizeof next, " (next try in %.2f s)", backoff_);
    backoff_ = std::min(2.0 * backoff_, cfg_.retry_max);
    if (faults_ == 0 && opens_ == 1) {
      ++faults_;  // the very first open failing is the first fault
      sink_(t, "driver_error", st.error);
    } else {
      sink_(t, "driver_retry", st.error + next);
    }
    state_ = State::Down;
    return;
  }
  state_ = State::Starting;
  error_ = st.error;
  if (st.ready) became_ready(t);
}

void DriverSupervisor::became_ready(double t) {
  // A crash from here on still gets zero out of the link (signals.hpp); only while the
  // link is open and known good.
  std::string zero;
  const int fd = driver_.emergency_zero(zero);
  if (fd >= 0) arm_emergency_stop(fd, zero.data(), zero.size());
  state_ = State::Running;
  running_since_ = t;
  error_.clear();
  if (faults_ == 0)
    sink_(t, "driver_ready", std::string(driver_.name()) + ": motors confirmed healthy");
  else
    sink_(t, "driver_recovered", std::string(driver_.name()) + ": motors confirmed healthy");
}

void DriverSupervisor::fault(double t, const std::string& why) {
  disarm_emergency_stop();  // the descriptor is about to close (and may be reused)
  ++faults_;
  error_ = why;
  (void)driver_.command(WheelSpeeds{});  // zero, if the link still takes it
  driver_.shutdown();                    // zero and idle
  driver_.close();
  state_ = State::Down;
  if (episode_since_ < 0.0) episode_since_ = t;
  next_retry_ = t + backoff_;
  backoff_ = std::min(2.0 * backoff_, cfg_.retry_max);
  sink_(t, "driver_error", why);
}

WheelSpeeds DriverSupervisor::step(double t, const WheelSpeeds& w) {
  WheelSpeeds sent;
  if (failed_) return sent;
  if (state_ == State::Down) {
    if (t >= next_retry_) try_open(t);
  } else {
    const bool was_running = state_ == State::Running;
    const WheelSpeeds out = was_running ? w : WheelSpeeds{};
    DriverStatus st = driver_.command(out);
    if (!st.ok) {
      fault(t, st.error);
    } else if (!st.ready) {
      if (was_running)
        fault(t, "no longer confirmed healthy: " + st.error);
      else
        error_ = st.error;  // still starting
    } else {
      sent = out;
      if (!was_running) became_ready(t);
    }
  }
  if (state_ == State::Running && episode_since_ >= 0.0 &&
      t - running_since_ >= cfg_.error_exit_after) {
    episode_since_ = -1.0;  // healthy long enough: the next fault starts afresh
    backoff_ = cfg_.retry_initial;
  }
  // Only an episode with a fault in it can fail: waiting for the axes at start-up is no
  // fault by itself (the driver's own start window turns a silent axis into one), so
  // error_exit_s: 0 still lets a healthy robot start.
  if (state_ != State::Running && episode_since_ >= 0.0 && faults_ > 0 &&
      t - episode_since_ > cfg_.error_exit_after) {
    failed_ = true;
    char b[96];
    std::snprintf(b, sizeof b, "motors not confirmed healthy for %.2f s (drive.error_exit_s %.2f): ",
                  t - episode_since_, cfg_.error_exit_after);
    if (state_ == State::Starting) {
      disarm_emergency_stop();
      (void)driver_.command(WheelSpeeds{});
      driver_.shutdown();
      driver_.close();
      state_ = State::Down;
    }
    sink_(t, "driver_failed", b + error_);
  }
  return sent;
}

void DriverSupervisor::stop() noexcept {
  disarm_emergency_stop();
  if (state_ != State::Down) (void)driver_.command(WheelSpeeds{});
  driver_.shutdown();
  driver_.close();
  state_ = State::Down;
}

}  // namespace robot
