// The neighbour velocity estimator (formation/neighbours.hpp): a robot's (v, omega) from
// successive sightings, the observer's own motion taken out.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "formation/geometry.hpp"
#include "formation/neighbours.hpp"
#include "formation/predictor.hpp"

using namespace formation;

namespace {
// Drives an observer and one other robot for `steps` periods and returns the estimates.
std::vector<Twist2> drive(NeighbourVelocities& est, Twist2 own, Twist2 other_twist, int steps,
                          double noise, int skip_every = 0) {
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0.0, 1.0);
  Pose2 me{}, other{1.5, -0.5, 2.0};
  std::vector<Twist2> out;
  const double dt = 0.1;
  for (int k = 0; k < steps; ++k) {
    const Pose2 rel = relative(me, other);
    Pose2 seen = rel;
    seen.x += noise * g(rng);
    seen.y += noise * g(rng);
    seen.theta += 3.0 * noise * g(rng);
    Twist2 r{};
    const int id = (skip_every > 0 && k % skip_every == skip_every - 1) ? -1 : 7;
    est.update(k * dt, own, &id, &seen, 1, &r);
    out.push_back(r);
    me = predict(me, own, dt);
    other = predict(other, other_twist, dt);
  }
  return out;
}
}  // namespace

TEST(NeighbourVelocities, OwnMotionIsTakenOutExactly) {
  // Without noise, a turning observer measures a straight robot's (0.3, 0) from the second
  // sighting on, and a turning robot's omega as well.
  NeighbourVelocities est;
  const auto a = drive(est, Twist2{0.2, 0.4}, Twist2{0.3, 0.0}, 10, 0.0);
  EXPECT_TRUE(std::isnan(a[0].v) && std::isnan(a[0].omega));
  for (std::size_t k = 1; k < a.size(); ++k) {
    EXPECT_NEAR(a[k].v, 0.3, 1e-9) << k;
    EXPECT_NEAR(a[k].omega, 0.0, 1e-9) << k;
  }
  NeighbourVelocities est2;
  const auto b = drive(est2, Twist2{0.1, -0.3}, Twist2{0.25, 0.5}, 10, 0.0);
  EXPECT_NEAR(b.back().v, 0.25, 1e-3);
  EXPECT_NEAR(b.back().omega, 0.5, 1e-9);
}

TEST(NeighbourVelocities, NoiseIsSmoothedAndAMissedFrameKeepsTheTrack) {
  NeighbourVelocities est;
  const auto a = drive(est, Twist2{0.2, 0.4}, Twist2{0.3, 0.0}, 60, 0.005, 4);
  int settled = 0;
  double sum = 0.0;
  for (std::size_t k = 10; k < a.size(); ++k) {
    if (std::isnan(a[k].v)) continue;  // the frames it was not read in
    EXPECT_NEAR(a[k].v, 0.3, 0.12) << k;
    sum += a[k].v;
    ++settled;
  }
  EXPECT_GT(settled, 30);
  EXPECT_NEAR(sum / settled, 0.3, 0.03);
}

TEST(NeighbourVelocities, GapsTimeAndBadInput) {
  NeighbourVelocityConfig cfg;
  cfg.max_gap = 0.15;
  NeighbourVelocities est(cfg);
  const int id = 4;
  Pose2 p{1.0, 0.0, 0.0};
  Twist2 out{};
  est.update(0.0, Twist2{}, &id, &p, 1, &out);
  p.x = 1.03;
  est.update(0.1, Twist2{}, &id, &p, 1, &out);
  EXPECT_NEAR(out.v, 0.3, 1e-9);
  p.x = 1.12;                        // seen again 0.2 s later: past max_gap, starts afresh
  est.update(0.3, Twist2{}, &id, &p, 1, &out);
  EXPECT_TRUE(std::isnan(out.v));
  est.update(0.2, Twist2{}, &id, &p, 1, &out);  // time went back: every estimate restarts
  EXPECT_TRUE(std::isnan(out.v));
  Pose2 bad{NAN, 0.0, 0.0};
  est.update(0.3, Twist2{}, &id, &bad, 1, &out);
  EXPECT_TRUE(std::isnan(out.v));
  const int twice[2] = {4, 4};
  const Pose2 two[2] = {{1.0, 0.0, 0.0}, {5.0, 0.0, 0.0}};
  Twist2 o2[2];
  est.update(0.4, Twist2{}, twice, two, 2, o2);  // one robot in two cameras: first counts
  est.update(0.5, Twist2{}, twice, two, 2, o2);
  EXPECT_NEAR(o2[0].v, 0.0, 1e-9);
  EXPECT_TRUE(std::isnan(o2[1].v));
  cfg.smoothing = 0.0;
  EXPECT_THROW(NeighbourVelocities{cfg}, Error);
}
