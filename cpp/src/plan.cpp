#include "formation/plan.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace formation {

namespace {

double clamp(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

void put_f32(std::uint8_t* out, double v) noexcept {
  const float f = static_cast<float>(v);
  std::uint32_t u;
  std::memcpy(&u, &f, 4);
  for (int b = 0; b < 4; ++b) out[b] = static_cast<std::uint8_t>(u >> (8 * b));
}

double get_f32(const std::uint8_t* in) noexcept {
  std::uint32_t u = 0;
  for (int b = 0; b < 4; ++b) u |= static_cast<std::uint32_t>(in[b]) << (8 * b);
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

}  // namespace

Twist2 Plan::at(int j) const noexcept {
  j = std::max(0, std::min(j, steps - 1));
  Twist2 u;
  // Every period is clipped, the held ones too: a plan whose first velocity lies outside
  // its own bounds (only a malformed message has one) still predicts within them.
  const int k = std::max(0, j - hold);
  u.v = clamp(twist.v + accel * period * k, v_lo, v_hi);
  u.omega = clamp(twist.omega + alpha * period * k, omega_lo, omega_hi);
  return u;
}

Twist2 Plan::at_time(double t) const noexcept {
  return at(static_cast<int>(std::floor(t / period)));
}

bool Plan::valid() const noexcept {
  return is_finite(twist) && std::isfinite(accel) && std::isfinite(alpha) &&
         std::isfinite(v_lo) && std::isfinite(v_hi) && v_hi >= v_lo && std::isfinite(omega_lo) &&
         std::isfinite(omega_hi) && omega_hi >= omega_lo && std::isfinite(period) &&
         period > 0.0 && steps >= 1 && steps <= 10000 && hold >= 0 && hold < steps &&
         std::isfinite(lag) && lag >= 0.0 &&
         lag < 1e6;
}

void encode_plan(const Plan& plan, std::uint8_t* out) noexcept {
  out[0] = kPlanWireVersion;
  out[1] = static_cast<std::uint8_t>(std::max(0, std::min(plan.steps, 255)));
  out[2] = static_cast<std::uint8_t>(std::max(0, std::min(plan.hold, 255)));
  const double f[9] = {plan.twist.v, plan.twist.omega, plan.accel, plan.alpha, plan.v_lo,
                       plan.v_hi, plan.omega_lo, plan.omega_hi, plan.period};
  for (int k = 0; k < 9; ++k) put_f32(out + 3 + 4 * k, f[k]);
}

bool decode_plan(const std::uint8_t* data, std::size_t size, double lag, Plan* plan) noexcept {
  if (!data || !plan || size != kPlanWireBytes || data[0] != kPlanWireVersion) return false;
  Plan p;
  p.steps = data[1];
  p.hold = data[2];
  double f[9];
  for (int k = 0; k < 9; ++k) f[k] = get_f32(data + 3 + 4 * k);
  p.twist = Twist2{f[0], f[1]};
  p.accel = f[2];
  p.alpha = f[3];
  p.v_lo = f[4];
  p.v_hi = f[5];
  p.omega_lo = f[6];
  p.omega_hi = f[7];
  p.period = f[8];
  p.lag = lag;
  if (!p.valid()) return false;
  *plan = p;
  return true;
}

}  // namespace formation
