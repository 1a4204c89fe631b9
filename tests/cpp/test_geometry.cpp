// l-phi geometry and the camera measurement model: wrap points, inverses, round trips.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "formation/geometry.hpp"

using namespace formation;

TEST(Wrap, PiRangeIsHalfOpenBelow) {
  EXPECT_DOUBLE_EQ(wrap_pi(kPi), kPi);
  EXPECT_DOUBLE_EQ(wrap_pi(-kPi), kPi);
  EXPECT_NEAR(wrap_pi(3 * kPi), kPi, 1e-12);
  EXPECT_NEAR(wrap_pi(-3 * kPi + 1e-9), -kPi + 1e-9, 1e-9);
  EXPECT_DOUBLE_EQ(wrap_pi(0.0), 0.0);
  EXPECT_NEAR(wrap_pi(2 * kPi + 0.1), 0.1, 1e-12);
  EXPECT_TRUE(std::isnan(wrap_pi(NAN)));
}

TEST(Wrap, TwoPiRangeIsHalfOpenAbove) {
  EXPECT_DOUBLE_EQ(wrap_2pi(0.0), 0.0);
  EXPECT_DOUBLE_EQ(wrap_2pi(kTwoPi), 0.0);
  EXPECT_NEAR(wrap_2pi(-1e-3), kTwoPi - 1e-3, 1e-12);
  // A tiny negative angle must not round up to exactly 2 pi.
  const double w = wrap_2pi(-1e-18);
  EXPECT_GE(w, 0.0);
  EXPECT_LT(w, kTwoPi);
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> U(-100, 100);
  for (int i = 0; i < 10000; ++i) {
    const double a = U(rng);
    const double b = wrap_2pi(a), c = wrap_pi(a);
    ASSERT_GE(b, 0.0);
    ASSERT_LT(b, kTwoPi);
    ASSERT_GT(c, -kPi);
    ASSERT_LE(c, kPi);
    ASSERT_NEAR(std::remainder(b - a, kTwoPi), 0.0, 1e-9);
    ASSERT_NEAR(std::remainder(c - a, kTwoPi), 0.0, 1e-9);
  }
}

TEST(Geometry, PaperSlotsBehindLeftAndBehindRight) {
  // CONVENTIONS: phi = pi straight behind; 150 deg behind-left; 220 deg behind-right.
  const Pose2 leader_ahead{1.0, 0.0, 0.0};  // L 1 m ahead of F, same heading
  EXPECT_NEAR(slot_from_relative(leader_ahead).phi, kPi, 1e-12);
  EXPECT_NEAR(slot_from_relative(leader_ahead).l, 1.0, 1e-12);
  double x, y;
  slot_position(Slot{0.8, 150.0 * kPi / 180.0}, &x, &y);
  EXPECT_LT(x, 0.0);  // behind
  EXPECT_GT(y, 0.0);  // left
  slot_position(Slot{0.8, 220.0 * kPi / 180.0}, &x, &y);
  EXPECT_LT(x, 0.0);
  EXPECT_LT(y, 0.0);  // right
}

TEST(Geometry, SlotRoundTripAtWrapPoints) {
  for (double phi : {0.0, 1e-12, 1e-6, kPi / 2, kPi, 1.5 * kPi, kTwoPi - 1e-6, kTwoPi - 1e-12}) {
    for (double h : {-3.0, -0.5, 0.0, 0.7, 3.1}) {
      const Slot s{0.8, phi};
      const Pose2 leader = inverse(follower_in_leader(s, h));  // L in F's frame
      const Slot back = slot_from_relative(leader);
      EXPECT_NEAR(back.l, 0.8, 1e-12);
      EXPECT_NEAR(slot_error(s, back).e_phi, 0.0, 1e-9) << "phi " << phi << " h " << h;
      EXPECT_GE(back.phi, 0.0);
      EXPECT_LT(back.phi, kTwoPi);
    }
  }
}

TEST(Geometry, SlotErrorWrapsAcrossZero) {
  const Slot desired{0.8, 0.01};
  const Slot measured{0.7, kTwoPi - 0.01};
  const SlotError e = slot_error(desired, measured);
  EXPECT_NEAR(e.e_l, 0.1, 1e-12);
  EXPECT_NEAR(e.e_phi, 0.02, 1e-12);  // not -2 pi + 0.02
  EXPECT_NEAR(slot_error(measured, desired).e_phi, -0.02, 1e-12);
}

TEST(Geometry, ComposeInverseRelative) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> U(-3, 3);
  for (int i = 0; i < 1000; ++i) {
    const Pose2 a{U(rng), U(rng), U(rng)}, b{U(rng), U(rng), U(rng)};
    const Pose2 r = relative(a, b);
    const Pose2 b2 = compose(a, r);
    ASSERT_NEAR(b2.x, b.x, 1e-12);
    ASSERT_NEAR(b2.y, b.y, 1e-12);
    ASSERT_NEAR(wrap_pi(b2.theta - b.theta), 0.0, 1e-12);
    const Pose2 id = compose(a, inverse(a));
    ASSERT_NEAR(id.x, 0.0, 1e-12);
    ASSERT_NEAR(id.y, 0.0, 1e-12);
    ASSERT_NEAR(id.theta, 0.0, 1e-12);
  }
}

TEST(Geometry, MarkMeasurementRoundTrip) {
  // relative_pose_from_mark(d, beta, alpha) = (d cos beta, d sin beta, wrap(beta + pi - alpha))
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int i = 0; i < 1000; ++i) {
    const Pose2 leader{3 * U(rng), 3 * U(rng), 3.1 * U(rng)};
    if (std::hypot(leader.x, leader.y) < 1e-3) continue;
    const MarkMeasurement m = mark_from_relative(leader);
    const Pose2 back = relative_pose_from_mark(m.distance, m.bearing, m.azimuth);
    ASSERT_NEAR(back.x, leader.x, 1e-12);
    ASSERT_NEAR(back.y, leader.y, 1e-12);
    ASSERT_NEAR(wrap_pi(back.theta - leader.theta), 0.0, 1e-12);
    // alpha = phi (CONVENTIONS).
    ASSERT_NEAR(m.azimuth, slot_from_relative(leader).phi, 1e-12);
  }
  const Pose2 p = relative_pose_from_mark(2.0, 0.0, kPi);  // L ahead, F behind it: same heading
  EXPECT_NEAR(p.x, 2.0, 1e-15);
  EXPECT_NEAR(p.theta, 0.0, 1e-15);
  const Pose2 q = relative_pose_from_mark(2.0, 0.0, 0.0);  // F in front of L: facing each other
  EXPECT_NEAR(std::fabs(q.theta), kPi, 1e-15);
}
