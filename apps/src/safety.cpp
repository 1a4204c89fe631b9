#include "robot/safety.hpp"

#include <algorithm>
#include <cmath>

namespace robot {

using formation::Limits;
using formation::Twist2;

const char* to_string(SafetyMode m) noexcept {
  switch (m) {
    case SafetyMode::Ok: return "ok";
    case SafetyMode::Coasting: return "coasting";
    case SafetyMode::LeaderLost: return "leader_lost";
    case SafetyMode::VelocityStale: return "velocity_stale";
    case SafetyMode::LivelinessLost: return "liveliness_lost";
    case SafetyMode::CmdVelTimeout: return "cmd_vel_timeout";
    case SafetyMode::DriverFault: return "driver_fault";
    case SafetyMode::Shutdown: return "shutdown";
  }
  return "?";
}

const char* to_string(StampCheck c) noexcept {
  switch (c) {
    case StampCheck::Ok: return "ok";
    case StampCheck::Zero: return "zero";
    case StampCheck::BadNanosec: return "bad_nanosec";
    case StampCheck::Future: return "future";
    case StampCheck::TooOld: return "too_old";
    case StampCheck::Reordered: return "reordered";
  }
  return "?";
}

double stamp_seconds(int32_t sec, uint32_t nanosec) noexcept {
  return static_cast<double>(sec) + 1e-9 * static_cast<double>(nanosec);
}

StampCheck check_stamp(int32_t sec, uint32_t nanosec, double now, double max_age, double skew,
                       double newest) noexcept {
  if (sec == 0 && nanosec == 0) return StampCheck::Zero;
  if (nanosec >= 1000000000u) return StampCheck::BadNanosec;
  const double t = stamp_seconds(sec, nanosec);
  if (t > now + skew) return StampCheck::Future;
  if (t < now - max_age - skew) return StampCheck::TooOld;
  if (newest >= 0.0 && t < newest) return StampCheck::Reordered;
  return StampCheck::Ok;
}

bool is_stopping(SafetyMode m) noexcept {
  return m != SafetyMode::Ok && m != SafetyMode::Coasting;
}

SafetyMonitor::SafetyMonitor(Role role, LeaderSource source, const SafetyConfig& cfg,
                             const Limits& limits)
    : role_(role), source_(source), cfg_(cfg), limits_(limits) {
  if (role_ == Role::Leader)
    mode_ = source_ == LeaderSource::CmdVel ? SafetyMode::CmdVelTimeout : SafetyMode::Ok;
}

double SafetyMonitor::unseen_for(double now) const noexcept {
  return now - (last_seen_ >= 0.0 ? last_seen_ : start_);
}

SafetyMode SafetyMonitor::update(double now, const SafetyInputs& in) noexcept {
  if (start_ < 0.0) start_ = now;
  if (in.velocity_received) last_velocity_ = now;
  if (role_ == Role::Leader) {
    if (source_ == LeaderSource::Script) return mode_ = SafetyMode::Ok;
    bool fresh = last_velocity_ >= 0.0 && now - last_velocity_ <= cfg_.cmd_vel_timeout;
    return mode_ = fresh ? SafetyMode::Ok : SafetyMode::CmdVelTimeout;
  }
  if (in.leader_seen) last_seen_ = now;
  if (last_seen_ < 0.0 || now - last_seen_ > cfg_.leader_lost_timeout)
    return mode_ = SafetyMode::LeaderLost;
  if (cfg_.require_leader_velocity) {
    if (!in.leader_alive) return mode_ = SafetyMode::LivelinessLost;
    if (last_velocity_ < 0.0 || now - last_velocity_ > cfg_.velocity_stale)
      return mode_ = SafetyMode::VelocityStale;
  }
  return mode_ = in.leader_seen ? SafetyMode::Ok : SafetyMode::Coasting;
}

Twist2 SafetyMonitor::ramp_to_zero(const Twist2& last, const Limits& lim, double dt) noexcept {
  Twist2 t = last;
  if (!std::isfinite(t.v)) t.v = 0.0;  // nothing to ramp from: stop at once
  if (!std::isfinite(t.omega)) t.omega = 0.0;
  if (!(dt > 0.0) || !std::isfinite(dt)) dt = 0.0;
  const double dv = lim.a_max * dt, dw = lim.alpha_max * dt;
  t.v = t.v > 0.0 ? std::max(0.0, t.v - dv) : std::min(0.0, t.v + dv);
  t.omega = t.omega > 0.0 ? std::max(0.0, t.omega - dw) : std::min(0.0, t.omega + dw);
  return t;
}

Twist2 SafetyMonitor::clamp(const Twist2& desired, const Twist2& last, const Limits& lim,
                            double dt) noexcept {
  if (!formation::is_finite(desired)) return ramp_to_zero(last, lim, dt);
  Twist2 base = last;
  if (!std::isfinite(base.v)) base.v = 0.0;
  if (!std::isfinite(base.omega)) base.omega = 0.0;
  if (!(dt > 0.0) || !std::isfinite(dt)) dt = 0.0;
  Twist2 t;
  t.v = std::clamp(desired.v, base.v - lim.a_max * dt, base.v + lim.a_max * dt);
  t.omega = std::clamp(desired.omega, base.omega - lim.alpha_max * dt,
                       base.omega + lim.alpha_max * dt);
  // Velocity limits last: they win over the window (a robot above v_max slows at once).
  // A stop (0) is always allowed even when v_min > 0 is configured.
  t.v = std::clamp(t.v, std::min(lim.v_min, 0.0), lim.v_max);
  t.omega = std::clamp(t.omega, -lim.omega_max, lim.omega_max);
  return t;
}

Twist2 SafetyMonitor::gate(const Twist2& desired, const Twist2& last, double dt) const noexcept {
  if (is_stopping(mode_)) return clamp(ramp_to_zero(last, limits_, dt), last, limits_, dt);
  return clamp(desired, last, limits_, dt);
}

}  // namespace robot
