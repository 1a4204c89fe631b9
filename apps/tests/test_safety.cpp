// The safety state machine with a fake clock: the leader vanishes, the command ramps to
// zero within the acceleration limits, and following resumes when it is seen again.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "robot/safety.hpp"

using formation::Limits;
using formation::Twist2;
using robot::SafetyInputs;
using robot::SafetyMode;
using robot::SafetyMonitor;

namespace {
robot::SafetyConfig cfg() {
  robot::SafetyConfig c;
  c.leader_lost_timeout = 0.5;
  c.velocity_stale = 2.5;
  return c;
}
}  // namespace

TEST(Safety, LeaderLostRampsDownWithinLimitsAndResumes) {
  Limits lim;  // a_max 0.5, alpha_max 3
  SafetyMonitor s(robot::Role::Follower, robot::LeaderSource::Script, cfg(), lim);
  const double dt = 0.1;
  double t = 0.0;
  SafetyInputs in{true, true, true};
  EXPECT_EQ(s.update(t, in), SafetyMode::Ok);
  Twist2 cmd{0.6, 1.0};
  // Unseen, within the timeout: coasting (the controller still runs on a prediction).
  in.leader_seen = false;
  in.velocity_received = false;
  t += 0.3;
  EXPECT_EQ(s.update(t, in), SafetyMode::Coasting);
  EXPECT_FALSE(robot::is_stopping(s.mode()));
  t += 0.3;
  EXPECT_EQ(s.update(t, in), SafetyMode::LeaderLost);
  // Whatever the controller asks, the command ramps to zero at a_max / alpha_max.
  int steps = 0;
  while ((cmd.v != 0.0 || cmd.omega != 0.0) && steps < 100) {
    Twist2 next = s.gate(Twist2{0.6, 1.5}, cmd, dt);
    EXPECT_LE(std::fabs(next.v - cmd.v), lim.a_max * dt + 1e-12);
    EXPECT_LE(std::fabs(next.omega - cmd.omega), lim.alpha_max * dt + 1e-12);
    EXPECT_LE(std::fabs(next.v), std::fabs(cmd.v) + 1e-12);
    cmd = next;
    t += dt;
    s.update(t, in);
    ++steps;
  }
  EXPECT_GE(steps, 12);  // 0.6 m/s at 0.05 m/s per period (+1 for rounding)
  EXPECT_LE(steps, 13);
  EXPECT_EQ(cmd.v, 0.0);
  EXPECT_EQ(cmd.omega, 0.0);
  // Seen again (velocity still fresh): following resumes.
  in.leader_seen = true;
  in.velocity_received = true;
  EXPECT_EQ(s.update(t, in), SafetyMode::Ok);
  Twist2 next = s.gate(Twist2{0.6, 0.0}, cmd, dt);
  EXPECT_NEAR(next.v, 0.05, 1e-12);  // accelerating within the window
}

TEST(Safety, StaleVelocityAndLostLivelinessStop) {
  SafetyMonitor s(robot::Role::Follower, robot::LeaderSource::Script, cfg(), Limits{});
  SafetyInputs in{true, true, true};
  EXPECT_EQ(s.update(0.0, in), SafetyMode::Ok);
  in.velocity_received = false;
  EXPECT_EQ(s.update(2.4, in), SafetyMode::Ok);
  EXPECT_EQ(s.update(2.6, in), SafetyMode::VelocityStale);
  in.velocity_received = true;
  EXPECT_EQ(s.update(2.7, in), SafetyMode::Ok);
  in.leader_alive = false;
  EXPECT_EQ(s.update(2.8, in), SafetyMode::LivelinessLost);
  EXPECT_TRUE(robot::is_stopping(s.mode()));
  in.leader_alive = true;
  EXPECT_EQ(s.update(2.9, in), SafetyMode::Ok);
}

TEST(Safety, NeverSeenIsLostAndNoVelocityIsStale) {
  SafetyMonitor s(robot::Role::Follower, robot::LeaderSource::Script, cfg(), Limits{});
  EXPECT_EQ(s.update(0.0, SafetyInputs{false, false, true}), SafetyMode::LeaderLost);
  EXPECT_EQ(s.update(0.1, SafetyInputs{true, false, true}), SafetyMode::VelocityStale);
}

TEST(Safety, CmdVelTimeoutForALeader) {
  SafetyMonitor s(robot::Role::Leader, robot::LeaderSource::CmdVel, cfg(), Limits{});
  EXPECT_EQ(s.update(0.0, SafetyInputs{false, false, true}), SafetyMode::CmdVelTimeout);
  EXPECT_EQ(s.update(0.1, SafetyInputs{false, true, true}), SafetyMode::Ok);
  EXPECT_EQ(s.update(0.5, SafetyInputs{false, false, true}), SafetyMode::Ok);
  EXPECT_EQ(s.update(0.7, SafetyInputs{false, false, true}), SafetyMode::CmdVelTimeout);
}

TEST(Safety, GateNeverPassesNonFiniteOrOutOfRange) {
  Limits lim;
  lim.v_min = -0.2;
  SafetyMonitor s(robot::Role::Leader, robot::LeaderSource::Script, cfg(), lim);
  s.update(0.0, SafetyInputs{});
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-50.0, 50.0);
  const double specials[] = {NAN, INFINITY, -INFINITY, 1e300, -1e300};
  Twist2 last{};
  for (int i = 0; i < 20000; ++i) {
    Twist2 d{u(rng), u(rng)};
    if (i % 7 == 0) d.v = specials[i % 5];
    if (i % 11 == 0) d.omega = specials[(i / 11) % 5];
    Twist2 bad_last = last;
    if (i % 13 == 0) bad_last.v = NAN;
    const double dt = (i % 17 == 0) ? NAN : 0.1;
    Twist2 c = s.gate(d, bad_last, dt);
    ASSERT_TRUE(std::isfinite(c.v) && std::isfinite(c.omega)) << i;
    ASSERT_LE(c.v, lim.v_max);
    ASSERT_GE(c.v, lim.v_min);
    ASSERT_LE(std::fabs(c.omega), lim.omega_max);
    if (std::isfinite(bad_last.v) && std::isfinite(dt)) {
      ASSERT_LE(std::fabs(c.v - last.v), lim.a_max * dt + 1e-9);
      ASSERT_LE(std::fabs(c.omega - last.omega), lim.alpha_max * dt + 1e-9);
    }
    last = c;
  }
}

// header.stamp against the robot's clock: the outside probe's sec 0 and 2^31-1 were both
// taken as fresh; now only stamps within the lifespan and the skew tolerance pass.
TEST(Safety, StampsOutsideTheWindowAreRefused) {
  using robot::StampCheck;
  const double now = 1.8e9 + 0.25, max_age = 2.0, skew = 0.5;
  auto check = [&](int32_t sec, uint32_t ns, double newest = -1.0) {
    return robot::check_stamp(sec, ns, now, max_age, skew, newest);
  };
  EXPECT_EQ(check(1800000000, 0), StampCheck::Ok);                   // 0.25 s old
  EXPECT_EQ(check(1800000000, 700000000), StampCheck::Ok);           // 0.45 s ahead
  EXPECT_EQ(check(0, 0), StampCheck::Zero);
  EXPECT_EQ(check(0, 1), StampCheck::TooOld);
  EXPECT_EQ(check(2147483647, 0), StampCheck::Future);
  EXPECT_EQ(check(2147483647, 999999999), StampCheck::Future);
  EXPECT_EQ(check(1800000000, 1000000000), StampCheck::BadNanosec);
  EXPECT_EQ(check(1800000001, 0), StampCheck::Future);               // 0.75 s ahead
  EXPECT_EQ(check(1799999997, 800000000), StampCheck::Ok);           // 2.45 s old: within
  EXPECT_EQ(check(1799999997, 700000000), StampCheck::TooOld);       // 2.55 s old
  EXPECT_EQ(check(-5, 0), StampCheck::TooOld);
  // Older than what that writer already sent: a replay of a recorded sample.
  EXPECT_EQ(check(1800000000, 0, 1800000000.1), StampCheck::Reordered);
  EXPECT_EQ(check(1800000000, 100000000, 1800000000.1), StampCheck::Ok);  // equal: a republish
  EXPECT_STREQ(robot::to_string(StampCheck::Future), "future");
}
