#include "formation/neighbours.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "formation/geometry.hpp"
#include "formation/predictor.hpp"
#include "formation/types.hpp"

namespace formation {

namespace {
std::string describe(const char* field, double value, const char* problem) {
  return std::string("NeighbourVelocityConfig: ") + field + " = " + std::to_string(value) + ": " +
         problem;
}
}  // namespace

void NeighbourVelocityConfig::validate() const {
  if (!(smoothing > 0.0 && smoothing <= 1.0))
    throw Error(describe("smoothing", smoothing, "must be in (0, 1]"));
  if (!(std::isfinite(max_gap) && max_gap > 0.0))
    throw Error(describe("max_gap", max_gap, "must be finite and > 0 [s]"));
  if (!(std::isfinite(v_limit) && v_limit > 0.0))
    throw Error(describe("v_limit", v_limit, "must be finite and > 0 [m/s]"));
  if (!(std::isfinite(omega_limit) && omega_limit > 0.0))
    throw Error(describe("omega_limit", omega_limit, "must be finite and > 0 [rad/s]"));
}

NeighbourVelocities::NeighbourVelocities(const NeighbourVelocityConfig& config) : config_(config) {
  config_.validate();
}

void NeighbourVelocities::reset() noexcept {
  tracks_.clear();
  started_ = false;
}

void NeighbourVelocities::update(double t, const Twist2& own_motion, const int* ids,
                                 const Pose2* poses, int n, Twist2* out) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (int j = 0; j < n; ++j) out[j] = Twist2{nan, nan};
  if (!std::isfinite(t)) return;
  if (started_ && !(t > last_t_)) tracks_.clear();  // time went back or stood: start afresh
  const double dt = started_ ? t - last_t_ : 0.0;
  started_ = true;
  last_t_ = t;
  // Every stored sighting moves into this robot's present frame: the frame moved by the
  // exact arc of its own velocity since the last call (a robot not seen now keeps its
  // track for max_gap, so a missed frame does not restart it).
  const bool own_ok = std::isfinite(own_motion.v) && std::isfinite(own_motion.omega);
  const Pose2 back = inverse(predict(Pose2{}, own_ok ? own_motion : Twist2{}, dt));
  next_.clear();
  for (Track& tr : tracks_) {
    if (!own_ok || t - tr.t > config_.max_gap + 1e-9) continue;
    tr.pose = compose(back, tr.pose);
    next_.push_back(tr);
  }
  const double a = config_.smoothing;
  const std::size_t kept = next_.size();
  for (int j = 0; j < n; ++j) {
    const Pose2& p = poses[j];
    if (ids[j] < 0 || !std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.theta))
      continue;
    const bool twice = std::any_of(next_.begin() + static_cast<long>(kept), next_.end(),
                                   [&](const Track& tr) { return tr.id == ids[j]; });
    if (twice) continue;  // the same robot in two cameras: the first reading counts
    const auto old = std::find_if(next_.begin(), next_.begin() + static_cast<long>(kept),
                                  [&](const Track& tr) { return tr.id == ids[j]; });
    Track now;
    now.id = ids[j];
    now.t = t;
    now.pose = p;
    now.twist = Twist2{nan, nan};
    if (old != next_.begin() + static_cast<long>(kept) && t - old->t > 1e-9) {
      // Speed along the mean heading, turn rate from the heading change: a unicycle's
      // own (v, omega), the same in every frame.
      const double gap = t - old->t;
      const double turn = wrap_pi(p.theta - old->pose.theta);
      const double mid = old->pose.theta + 0.5 * turn;
      double v = ((p.x - old->pose.x) * std::cos(mid) + (p.y - old->pose.y) * std::sin(mid)) / gap;
      double w = turn / gap;
      v = std::clamp(v, -config_.v_limit, config_.v_limit);
      w = std::clamp(w, -config_.omega_limit, config_.omega_limit);
      if (old->differences >= 1) {
        v = (1.0 - a) * old->twist.v + a * v;
        w = (1.0 - a) * old->twist.omega + a * w;
      }
      now.twist = Twist2{v, w};
      now.differences = old->differences + 1;
      out[j] = now.twist;
      old->id = -1;  // matched: replaced by `now`
    }
    next_.push_back(now);
  }
  // keep the unmatched old tracks and the new sightings
  tracks_.clear();
  for (const Track& tr : next_)
    if (tr.id >= 0) tracks_.push_back(tr);
}

}  // namespace formation
