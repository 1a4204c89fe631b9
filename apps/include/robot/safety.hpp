#pragma once
//! @file safety.hpp
//! The safety state machine and the command gate. Pure: time is an argument (a fake
//! clock in tests), nothing here touches a device.

#include <cstdint>

#include <formation/types.hpp>

#include "robot/config.hpp"

namespace robot {

enum class SafetyMode {
  Ok = 0,              //!< inputs fresh: the controller's command goes through the gate
  Coasting = 1,        //!< leader unseen this period but within the timeout: predicted pose
  LeaderLost = 2,      //!< unseen beyond safety.leader_lost_timeout_s: ramp to a stop
  VelocityStale = 3,   //!< leader velocity older than safety.velocity_stale_s: ramp to a stop
  LivelinessLost = 4,  //!< the leader's DDS writer lost liveliness: ramp to a stop
  CmdVelTimeout = 5,   //!< leader role: no fresh cmd_vel: ramp to a stop
  DriverFault = 6,     //!< the driver failed: zero command, reconnecting
  Shutdown = 7,        //!< signal received
};

const char* to_string(SafetyMode m) noexcept;
//! True for the modes that ramp the command to zero instead of following.
bool is_stopping(SafetyMode m) noexcept;

//! The verdict on an incoming header.stamp (builtin_interfaces/Time).
enum class StampCheck {
  Ok = 0,
  Zero = 1,        //!< sec 0 and nanosec 0: the writer never set it
  BadNanosec = 2,  //!< nanosec >= 1e9: not a time
  Future = 3,      //!< more than the skew tolerance ahead of the robot's clock
  TooOld = 4,      //!< older than the sample's lifespan plus the skew tolerance
  Reordered = 5,   //!< older than the newest stamp already taken from that writer (a replay)
};
const char* to_string(StampCheck c) noexcept;

//! Checks `sec`/`nanosec` against the robot's CLOCK_REALTIME `now` [s]: accepted within
//! [now - max_age - skew, now + skew] and not before `newest` [s] (the newest stamp taken
//! from the same writer; negative: none). `max_age` [s] is the writer's lifespan (a late
//! joiner's sample may be that old); `skew` [s] bounds the clock difference between the
//! robots (communication.max_stamp_skew_s). So sec 0 and 2^31-1 are refused at any date.
StampCheck check_stamp(int32_t sec, uint32_t nanosec, double now, double max_age, double skew,
                       double newest) noexcept;
//! The stamp in [s] since the epoch.
double stamp_seconds(int32_t sec, uint32_t nanosec) noexcept;

//! What the loop observed this period.
struct SafetyInputs {
  bool leader_seen = false;        //!< a detection of the leader's mark this period
  bool velocity_received = false;  //!< a valid leader velocity (or cmd_vel) sample arrived
  bool leader_alive = true;        //!< the leader's writer holds liveliness (no writer: true)
};

class SafetyMonitor {
 public:
  SafetyMonitor(Role role, LeaderSource source, const SafetyConfig& cfg,
                const formation::Limits& limits);

  //! Feeds one period's observations at monotonic time `now` [s]; returns the new mode.
  SafetyMode update(double now, const SafetyInputs& in) noexcept;
  SafetyMode mode() const noexcept { return mode_; }
  //! [s] since the leader was last seen (or since start, if never).
  double unseen_for(double now) const noexcept;

  //! The command gate: `desired` if the mode allows it, else a ramp to zero; always finite,
  //! within the velocity limits and within the acceleration window from `last` over `dt`
  //! (paper eq. 10's window). A non-finite `desired` ramps down too.
  formation::Twist2 gate(const formation::Twist2& desired, const formation::Twist2& last,
                         double dt) const noexcept;

  //! Decelerates `last` towards zero by at most a_max * dt and alpha_max * dt.
  static formation::Twist2 ramp_to_zero(const formation::Twist2& last,
                                        const formation::Limits& limits, double dt) noexcept;
  //! Clamps into [v_min, v_max] x [-omega_max, omega_max] and the window around `last`.
  static formation::Twist2 clamp(const formation::Twist2& desired, const formation::Twist2& last,
                                 const formation::Limits& limits, double dt) noexcept;

 private:
  Role role_;
  LeaderSource source_;
  SafetyConfig cfg_;
  formation::Limits limits_;
  SafetyMode mode_ = SafetyMode::LeaderLost;
  double start_ = -1.0;
  double last_seen_ = -1.0;      // [s], -1: never
  double last_velocity_ = -1.0;  // [s], -1: never
};

}  // namespace robot
