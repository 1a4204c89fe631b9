#pragma once
//! @file plan.hpp
//! What a robot shares with its followers beyond its velocity, and its wire form.

#include <cstddef>
#include <cstdint>

#include "formation/types.hpp"

namespace formation {

//! What a robot shares with its followers beyond its velocity: the plan it chose (eq. 10),
//! in a compact form (docs/conventions.md, "What a leader shares"). Period j of the plan
//! (j = 0 is the period the command is applied in) has the velocity
//! twist + (accel, alpha) * period * max(0, j - hold), each component clipped to its bounds
//! ([v_lo, v_hi], [omega_lo, omega_hi]); after the last period the plan holds its last
//! velocity. A controller's plan is clipped at its velocity limits (eq. 10); a scripted
//! leader ramping towards a target velocity clips at the target, so "accelerate to 0.3 m/s
//! and hold" is one plan.
struct Plan {
  Twist2 twist;            //!< velocity of the plan's first period (the command) [m/s, rad/s]
  double accel = 0.0;      //!< [m/s^2] linear acceleration after the first period
  double alpha = 0.0;      //!< [rad/s^2] angular acceleration after the first period
  double v_lo = 0.0;       //!< [m/s] bounds of the speed over the plan
  double v_hi = 0.0;       //!< [m/s]
  double omega_lo = 0.0;   //!< [rad/s] bounds of the turn rate over the plan
  double omega_hi = 0.0;   //!< [rad/s]
  double period = 0.1;     //!< [s] the sender's control period
  int steps = 0;           //!< periods the plan covers (the sender's horizon), >= 1
  //! periods the twist is held before the accelerations start (0 for a controller's plan;
  //! a scripted leader announces a change it will make later, 0 <= hold < steps)
  int hold = 0;
  //! [s] time from the start of the plan's first period to the receiving step. A robot's
  //! StepResult::plan carries lag = period: the chain convention, each robot's plan passed
  //! to its followers one period late. A transport that knows more sets it.
  double lag = 0.1;

  //! Velocity of the plan's period j (clipped; j < 0 gives the first, j >= steps the last).
  Twist2 at(int j) const noexcept;
  //! The sender's velocity at `t` [s] after the start of the plan's first period.
  Twist2 at_time(double t) const noexcept;
  //! True when the fields are finite and consistent (steps >= 1, period > 0, lo <= hi, ...).
  bool valid() const noexcept;
};

//! Bytes of the wire form: version (1), steps (1), hold (1), then 9 float32 little-endian:
//! twist.v, twist.omega, accel, alpha, v_lo, v_hi, omega_lo, omega_hi, period. `lag` is
//! not sent: the receiver knows how old the message is.
constexpr std::size_t kPlanWireBytes = 39;
constexpr std::uint8_t kPlanWireVersion = 1;

//! Writes kPlanWireBytes into out. steps and hold above 255 are sent as 255.
void encode_plan(const Plan& plan, std::uint8_t* out) noexcept;
//! Reads the wire form; false (and `plan` untouched) when the size or version is wrong or
//! the decoded plan is not valid(). `lag` [s] is set from the argument.
bool decode_plan(const std::uint8_t* data, std::size_t size, double lag, Plan* plan) noexcept;

}  // namespace formation
