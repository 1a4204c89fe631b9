#include "robot/plan_link.hpp"

#include <algorithm>
#include <cmath>

#include "robot/safety.hpp"

namespace robot {

using formation::Plan;
using formation::Twist2;

const char* to_string(PlanCheck c) noexcept {
  switch (c) {
    case PlanCheck::Ok: return "ok";
    case PlanCheck::NonFinite: return "non_finite";
    case PlanCheck::BadSteps: return "bad_steps";
    case PlanCheck::BadPeriod: return "bad_period";
    case PlanCheck::BadBounds: return "bad_bounds";
    case PlanCheck::OutOfRange: return "out_of_range";
  }
  return "?";
}

const char* to_string(LeaderPlan::State s) noexcept {
  switch (s) {
    case LeaderPlan::State::None: return "none";
    case LeaderPlan::State::Fresh: return "fresh";
    case LeaderPlan::State::Stale: return "stale";
    case LeaderPlan::State::Superseded: return "superseded";
    case LeaderPlan::State::Lost: return "lost";
  }
  return "?";
}

PlanCheck check_plan(const Plan& p, const CommConfig& cfg) noexcept {
  const double f[9] = {p.twist.v, p.twist.omega, p.accel,    p.alpha, p.v_lo,
                       p.v_hi,    p.omega_lo,    p.omega_hi, p.period};
  for (double x : f)
    if (!std::isfinite(x)) return PlanCheck::NonFinite;
  if (p.steps < 1 || p.steps > kMaxPlanSteps || p.hold < 0 || p.hold >= p.steps)
    return PlanCheck::BadSteps;
  if (!(p.period >= kMinPlanPeriod) || p.period > kMaxPlanPeriod) return PlanCheck::BadPeriod;
  if (p.v_lo > p.v_hi || p.omega_lo > p.omega_hi) return PlanCheck::BadBounds;
  const double vmax = cfg.max_incoming_v, wmax = cfg.max_incoming_omega;
  for (double v : {p.twist.v, p.v_lo, p.v_hi})
    if (std::fabs(v) > vmax) return PlanCheck::OutOfRange;
  for (double w : {p.twist.omega, p.omega_lo, p.omega_hi})
    if (std::fabs(w) > wmax) return PlanCheck::OutOfRange;
  return PlanCheck::Ok;
}

bool plan_departs(const Plan& next, const Plan* sent, double age, double threshold_v,
                  double threshold_omega) noexcept {
  if (!sent) return true;
  // The first half of the new plan against the old one for the same periods: a receiver
  // leans most on the near periods, and a robot that keeps accelerating as announced then
  // resends only when the old plan runs out (comms.py).
  const long shift = std::lround(std::max(0.0, age) / sent->period);
  const int span = std::max(1, (next.steps + 1) / 2);
  for (int j = 0; j < span; ++j) {
    const Twist2 a = next.at(j);
    const long k = std::min<long>(shift + j, sent->steps);  // at() holds the last period
    const Twist2 b = sent->at(static_cast<int>(k));
    if (std::fabs(a.v - b.v) > threshold_v || std::fabs(a.omega - b.omega) > threshold_omega)
      return true;
  }
  return false;
}

Plan commands_plan(const Twist2* seq, int n, double period) noexcept {
  Plan p;
  p.twist = seq[0];
  p.period = period;
  p.steps = std::max(1, n - 1);
  p.v_lo = p.v_hi = seq[0].v;
  p.omega_lo = p.omega_hi = seq[0].omega;
  int first_v = p.steps, first_w = p.steps;  // first period whose command changes
  for (int j = 0; j + 1 < n; ++j) {
    if (first_v == p.steps && std::fabs(seq[j + 1].v - seq[j].v) > 1e-12) first_v = j;
    if (first_w == p.steps && std::fabs(seq[j + 1].omega - seq[j].omega) > 1e-12) first_w = j;
    p.v_lo = std::min(p.v_lo, seq[j + 1].v);
    p.v_hi = std::max(p.v_hi, seq[j + 1].v);
    p.omega_lo = std::min(p.omega_lo, seq[j + 1].omega);
    p.omega_hi = std::max(p.omega_hi, seq[j + 1].omega);
  }
  // One hold serves both components: the earlier change's.
  p.hold = std::min(std::min(first_v, first_w), p.steps - 1);
  if (p.hold + 1 < n) {
    p.accel = (seq[p.hold + 1].v - seq[p.hold].v) / period;
    p.alpha = (seq[p.hold + 1].omega - seq[p.hold].omega) / period;
  }
  p.lag = period;
  return p;
}

Twist2 script_twist(const std::vector<ScriptSegment>& script, bool loop, double t) noexcept {
  double total = 0.0;
  for (const auto& s : script) total += s.duration;
  if (!(total > 0.0)) return Twist2{};
  double ts = loop ? std::fmod(std::max(0.0, t), total) : t;
  for (const auto& s : script) {
    if (ts < s.duration) return Twist2{s.v, s.omega};
    ts -= s.duration;
  }
  return Twist2{};
}

Plan script_plan(const std::vector<ScriptSegment>& script, bool loop, double t, const Twist2& cmd,
                 const formation::Limits& limits, double period) noexcept {
  Twist2 seq[kLeaderPlanSteps + 1];
  seq[0] = cmd;
  for (int j = 1; j <= kLeaderPlanSteps; ++j)
    seq[j] = SafetyMonitor::clamp(script_twist(script, loop, t + j * period), seq[j - 1], limits,
                                  period);
  return commands_plan(seq, kLeaderPlanSteps + 1, period);
}

Plan held_plan(const Twist2& cmd, double period) noexcept {
  Plan p;
  p.twist = cmd;
  p.v_lo = p.v_hi = cmd.v;
  p.omega_lo = p.omega_hi = cmd.omega;
  p.period = period;
  p.steps = 1;
  p.hold = 0;
  p.lag = period;
  return p;
}

bool LeaderPlan::departs(const Twist2& v, double v_stamp) const noexcept {
  const double tau = v_stamp - stamp_;
  if (tau <= 0.0) return false;  // the plan is the newer: it speaks for itself
  // Rounded, not floored: both stamps are taken at about the same point of the sender's
  // periods, a few milliseconds of jitter either way.
  const long j = std::lround(tau / plan_.period);
  const Twist2 u = plan_.at(static_cast<int>(std::min<long>(j, plan_.steps)));
  return std::fabs(u.v - v.v) > thr_v_ || std::fabs(u.omega - v.omega) > thr_w_;
}

void LeaderPlan::received(const Plan& p, double stamp, double t) noexcept {
  plan_ = p;
  stamp_ = stamp;
  taken_ = t;
  have_ = true;
  state_ = State::Fresh;
  if (vel_stamp_ >= 0.0 && departs(vel_, vel_stamp_)) {
    have_ = false;
    state_ = State::Superseded;
    ++superseded_;
  }
}

void LeaderPlan::velocity(const Twist2& v, double stamp) noexcept {
  vel_ = v;
  vel_stamp_ = stamp;
  if (have_ && departs(v, stamp)) {
    have_ = false;
    state_ = State::Superseded;
    ++superseded_;
  }
}

void LeaderPlan::lost() noexcept {
  if (have_) state_ = State::Lost;
  have_ = false;
}

const Plan* LeaderPlan::usable(double t, double now, double stale_s) noexcept {
  if (!have_) return nullptr;
  if (t - taken_ > stale_s) {
    have_ = false;
    state_ = State::Stale;
    return nullptr;
  }
  plan_.lag = std::max(0.0, now - stamp_);
  return &plan_;
}

}  // namespace robot
