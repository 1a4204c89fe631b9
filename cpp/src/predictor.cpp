#include "formation/predictor.hpp"

#include <cmath>

#include "formation/geometry.hpp"

namespace formation {

double sinc(double h) noexcept {
  // Series below 1e-3: the remainder h^6/5040 is under 2e-22, far below double epsilon,
  // and it avoids sin(h)/h losing digits (and dividing by zero) near h = 0.
  const double h2 = h * h;
  if (std::fabs(h) < 1e-3) return 1.0 - h2 / 6.0 * (1.0 - h2 / 20.0);
  return std::sin(h) / h;
}

Pose2 predict(const Pose2& pose, const Twist2& twist, double dt) noexcept {
  // eq. (4) in chord form: the arc of angle omega*dt has chord length
  // v*dt*sinc(omega*dt/2) along the mean heading theta + omega*dt/2. Equal to the
  // paper's (v/omega)(sin(theta + omega dt) - sin theta) for omega != 0 and to the
  // straight line v*dt*cos(theta) (eq. (5) with its missing dt restored) at omega = 0.
  const double half = 0.5 * twist.omega * dt;
  const double chord = twist.v * dt * sinc(half);
  const double mid = pose.theta + half;
  Pose2 out;
  out.x = pose.x + chord * std::cos(mid);
  out.y = pose.y + chord * std::sin(mid);
  out.theta = wrap_pi(pose.theta + twist.omega * dt);
  return out;
}

Pose2 rollout(const Pose2& pose, const Twist2* twists, std::size_t n, double dt,
              Pose2* out) noexcept {
  Pose2 p = pose;
  for (std::size_t i = 0; i < n; ++i) {
    p = predict(p, twists[i], dt);
    if (out) out[i] = p;
  }
  return p;
}

}  // namespace formation
