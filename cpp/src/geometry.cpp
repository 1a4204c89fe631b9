#include "formation/geometry.hpp"

#include <cmath>

namespace formation {

double wrap_pi(double a) noexcept {
  if (!std::isfinite(a)) return a;
  if (a > -kPi && a <= kPi) return a;
  double r = std::fmod(a + kPi, kTwoPi);  // (-2pi, 2pi)
  if (r <= 0.0) r += kTwoPi;              // (0, 2pi]
  return r - kPi;                         // (-pi, pi]
}

double wrap_2pi(double a) noexcept {
  if (!std::isfinite(a)) return a;
  if (a >= 0.0 && a < kTwoPi) return a;
  double r = std::fmod(a, kTwoPi);
  if (r < 0.0) r += kTwoPi;
  // fmod of a tiny negative number plus 2pi can round up to exactly 2pi.
  if (r >= kTwoPi) r = 0.0;
  return r;
}

Pose2 relative(const Pose2& a, const Pose2& b) noexcept {
  const double c = std::cos(a.theta), s = std::sin(a.theta);
  const double dx = b.x - a.x, dy = b.y - a.y;
  return Pose2{c * dx + s * dy, -s * dx + c * dy, wrap_pi(b.theta - a.theta)};
}

Pose2 compose(const Pose2& a, const Pose2& b) noexcept {
  const double c = std::cos(a.theta), s = std::sin(a.theta);
  return Pose2{a.x + c * b.x - s * b.y, a.y + s * b.x + c * b.y, wrap_pi(a.theta + b.theta)};
}

Pose2 inverse(const Pose2& a) noexcept {
  const double c = std::cos(a.theta), s = std::sin(a.theta);
  return Pose2{-(c * a.x + s * a.y), s * a.x - c * a.y, wrap_pi(-a.theta)};
}

Slot slot_from_relative(const Pose2& leader) noexcept {
  // F's centre (the origin of F's frame) expressed in L's frame.
  const Pose2 f = inverse(leader);
  return Slot{std::hypot(f.x, f.y), wrap_2pi(std::atan2(f.y, f.x))};
}

void slot_position(const Slot& slot, double* x, double* y) noexcept {
  *x = slot.l * std::cos(slot.phi);
  *y = slot.l * std::sin(slot.phi);
}

Pose2 follower_in_leader(const Slot& slot, double relative_heading) noexcept {
  Pose2 p;
  slot_position(slot, &p.x, &p.y);
  p.theta = wrap_pi(relative_heading);
  return p;
}

SlotError slot_error(const Slot& desired, const Slot& measured) noexcept {
  return SlotError{desired.l - measured.l, wrap_pi(desired.phi - measured.phi)};
}

Pose2 relative_pose_from_mark(double distance, double bearing, double azimuth) noexcept {
  // L's centre lies at bearing beta in F's frame; F's centre lies at azimuth alpha in L's
  // frame. The line between the centres has direction theta_F + beta seen from F and
  // theta_L + alpha seen from L, and the two differ by pi: theta_L - theta_F = beta + pi - alpha.
  return Pose2{distance * std::cos(bearing), distance * std::sin(bearing),
               wrap_pi(bearing + kPi - azimuth)};
}

MarkMeasurement mark_from_relative(const Pose2& leader) noexcept {
  const Slot s = slot_from_relative(leader);
  MarkMeasurement m;
  m.distance = std::hypot(leader.x, leader.y);
  m.bearing = wrap_pi(std::atan2(leader.y, leader.x));
  m.azimuth = s.phi;
  return m;
}

const char* to_string(Status s) noexcept {
  switch (s) {
    case Status::Ok: return "ok";
    case Status::InvalidInput: return "invalid_input";
  }
  return "unknown";
}

}  // namespace formation
