// Teams: the shared plan (its wire form, its use in the prediction), the heading term for
// robots that lead others, and string stability along a column (docs/controller.md,
// "Teams"). Mirrored in Python by tests/python/test_teams.py.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "formation/controller.hpp"
#include "formation/geometry.hpp"
#include "formation/plan.hpp"
#include "formation/predictor.hpp"

using namespace formation;

namespace {

constexpr double kDeg = kPi / 180.0;

Limits default_limits() { return Limits{0.0, 0.6, 1.5, 0.5, 3.0}; }

ControllerConfig default_config() {
  ControllerConfig c;
  c.limits = default_limits();
  return c;
}

Plan ramp_plan() {
  Plan p;
  p.twist = Twist2{0.2, 0.1};
  p.accel = 0.5;
  p.alpha = -1.0;
  p.v_lo = 0.0;
  p.v_hi = 0.3;
  p.omega_lo = -0.05;
  p.omega_hi = 1.5;
  p.period = 0.1;
  p.steps = 10;
  p.lag = 0.1;
  return p;
}

// A column of `robots` followers (l = 0.8 m, phi = 180 deg) behind a head at 0.3 m/s whose
// turn rate and speed come from `head`, exact unicycles and relative poses, each robot's
// velocity and plan received one period late. Returns each follower's RMS slot error [m]
// over 10 s .. T.
template <typename Head>
std::vector<double> column_rms(const ControllerConfig& cfg, int robots, double T, Head head,
                               bool share = true) {
  const double dt = cfg.period;
  const Slot slot{0.8, kPi};
  std::vector<FormationController> ctrls(robots, FormationController(cfg));
  std::vector<Pose2> pose(robots + 1);
  std::vector<Twist2> tw(robots + 1, Twist2{0.3, 0.0}), sent_tw = tw;
  std::vector<Plan> sent_plan(robots + 1);
  std::vector<bool> has_plan(robots + 1, false);
  for (int i = 0; i <= robots; ++i) pose[i] = Pose2{-0.8 * i, 0.0, 0.0};
  std::vector<double> sum(robots, 0.0);
  int count = 0;
  const int n = static_cast<int>(std::lround(T / dt));
  for (int k = 0; k < n; ++k) {
    const Twist2 want = head(k * dt);
    const Limits lim = cfg.limits;
    Twist2 h{tw[0].v + std::max(-lim.a_max * dt, std::min(lim.a_max * dt, want.v - tw[0].v)),
             tw[0].omega + std::max(-lim.alpha_max * dt,
                                    std::min(lim.alpha_max * dt, want.omega - tw[0].omega))};
    std::vector<Twist2> next(robots + 1);
    std::vector<Plan> plans(robots + 1);
    next[0] = h;
    // The head shares its next commands (it knows its script) as a plan: the rate of the
    // next period held, clipped to the range the next 10 commands span.
    Plan& hp = plans[0];
    hp.twist = h;
    hp.v_lo = hp.v_hi = h.v;
    hp.omega_lo = hp.omega_hi = h.omega;
    Twist2 u = h;
    for (int j = 1; j <= 10; ++j) {
      const Twist2 wj = head((k + j) * dt);
      u.v += std::max(-lim.a_max * dt, std::min(lim.a_max * dt, wj.v - u.v));
      u.omega += std::max(-lim.alpha_max * dt, std::min(lim.alpha_max * dt, wj.omega - u.omega));
      if (j == 1) {
        hp.accel = (u.v - h.v) / dt;
        hp.alpha = (u.omega - h.omega) / dt;
      }
      hp.v_lo = std::min(hp.v_lo, u.v);
      hp.v_hi = std::max(hp.v_hi, u.v);
      hp.omega_lo = std::min(hp.omega_lo, u.omega);
      hp.omega_hi = std::max(hp.omega_hi, u.omega);
    }
    hp.period = dt;
    hp.steps = 10;
    for (int i = 1; i <= robots; ++i) {
      const Pose2 rel = relative(pose[i], pose[i - 1]);
      const SlotError e = slot_error(slot, slot_from_relative(rel));
      if (k * dt >= 10.0) sum[i - 1] += e.e_l * e.e_l + (0.8 * e.e_phi) * (0.8 * e.e_phi);
      const StepResult r = ctrls[i - 1].step(rel, sent_tw[i - 1], tw[i], slot,
                                             share && has_plan[i - 1] ? &sent_plan[i - 1] : nullptr,
                                             robots - i);  // generations below robot i
      EXPECT_EQ(r.status, Status::Ok);
      next[i] = r.twist;
      plans[i] = r.plan;
    }
    if (k * dt >= 10.0) ++count;
    for (int i = 0; i <= robots; ++i) {
      sent_tw[i] = next[i];
      sent_plan[i] = plans[i];
      has_plan[i] = plans[i].valid();
      pose[i] = predict(pose[i], next[i], dt);
    }
    tw = next;
  }
  for (double& s : sum) s = std::sqrt(s / count);
  return sum;
}

double cos_ramp(double t, double t0, double len) {
  const double s = std::max(0.0, std::min(1.0, (t - t0) / len));
  return 0.5 - 0.5 * std::cos(kPi * s);
}

}  // namespace

TEST(Plan, PeriodsAreClippedAndHeldAfterTheLast) {
  const Plan p = ramp_plan();
  EXPECT_DOUBLE_EQ(p.at(0).v, 0.2);
  EXPECT_DOUBLE_EQ(p.at(0).omega, 0.1);
  EXPECT_NEAR(p.at(1).v, 0.25, 1e-12);
  EXPECT_NEAR(p.at(1).omega, 0.0, 1e-12);
  EXPECT_NEAR(p.at(5).v, 0.3, 1e-12);          // clipped at v_hi
  EXPECT_NEAR(p.at(5).omega, -0.05, 1e-12);    // clipped at omega_lo
  EXPECT_NEAR(p.at(50).v, p.at(9).v, 1e-12);   // held after the last period
  EXPECT_NEAR(p.at(-3).v, 0.2, 1e-12);
  EXPECT_NEAR(p.at_time(0.25).v, p.at(2).v, 1e-12);
  Plan outside = p;  // a malformed first velocity is clipped like every other period
  outside.twist.omega = 0.2;
  outside.omega_hi = 0.05;
  EXPECT_DOUBLE_EQ(outside.at(0).omega, 0.05);
  Plan later = p;  // announced for later: held for `hold` periods, then the ramp
  later.hold = 3;
  EXPECT_DOUBLE_EQ(later.at(3).v, 0.2);
  EXPECT_NEAR(later.at(4).v, 0.25, 1e-12);
}

TEST(Plan, InvalidPlansAreNotValid) {
  EXPECT_TRUE(ramp_plan().valid());
  auto with = [](auto mutate) {
    Plan p = ramp_plan();
    mutate(p);
    return p.valid();
  };
  EXPECT_FALSE(with([](Plan& p) { p.steps = 0; }));
  EXPECT_FALSE(with([](Plan& p) { p.period = 0.0; }));
  EXPECT_FALSE(with([](Plan& p) { p.accel = NAN; }));
  EXPECT_FALSE(with([](Plan& p) { p.v_hi = -1.0; }));
  EXPECT_FALSE(with([](Plan& p) { p.omega_lo = 2.0; }));
  EXPECT_FALSE(with([](Plan& p) { p.lag = -0.1; }));
  EXPECT_FALSE(with([](Plan& p) { p.hold = 10; }));  // hold < steps
  EXPECT_FALSE(with([](Plan& p) { p.hold = -1; }));
  EXPECT_FALSE(with([](Plan& p) { p.twist.v = INFINITY; }));
}

TEST(Plan, WireFormRoundTripsAndRejectsBadBytes) {
  const Plan p = ramp_plan();
  std::uint8_t buf[kPlanWireBytes];
  encode_plan(p, buf);
  Plan q;
  ASSERT_TRUE(decode_plan(buf, sizeof buf, 0.25, &q));
  EXPECT_EQ(q.steps, p.steps);
  EXPECT_EQ(q.hold, p.hold);
  EXPECT_NEAR(q.twist.v, p.twist.v, 1e-7);
  EXPECT_NEAR(q.alpha, p.alpha, 1e-7);
  EXPECT_NEAR(q.omega_hi, p.omega_hi, 1e-7);
  EXPECT_NEAR(q.period, p.period, 1e-8);
  EXPECT_DOUBLE_EQ(q.lag, 0.25);
  Plan untouched = ramp_plan();
  EXPECT_FALSE(decode_plan(buf, sizeof buf - 1, 0.1, &untouched));  // size
  std::uint8_t bad[kPlanWireBytes];
  std::copy(buf, buf + kPlanWireBytes, bad);
  bad[0] = 99;  // version
  EXPECT_FALSE(decode_plan(bad, sizeof bad, 0.1, &untouched));
  std::copy(buf, buf + kPlanWireBytes, bad);
  bad[1] = 0;  // steps 0
  EXPECT_FALSE(decode_plan(bad, sizeof bad, 0.1, &untouched));
  std::copy(buf, buf + kPlanWireBytes, bad);
  const std::uint32_t nan_bits = 0x7fc00000u;  // accel = NaN
  for (int b = 0; b < 4; ++b) bad[3 + 8 + b] = static_cast<std::uint8_t>(nan_bits >> (8 * b));
  EXPECT_FALSE(decode_plan(bad, sizeof bad, 0.1, &untouched));
  EXPECT_DOUBLE_EQ(untouched.accel, ramp_plan().accel);
}

TEST(Teams, StepResultCarriesThePlanItChose) {
  FormationController ctrl(default_config());
  const Slot slot{0.8, 150 * kDeg};
  const StepResult r = ctrl.step(Pose2{1.0, 0.3, 0.1}, Twist2{0.3, 0.1}, Twist2{0.25, 0.0}, slot);
  ASSERT_EQ(r.status, Status::Ok);
  ASSERT_TRUE(r.plan.valid());
  EXPECT_EQ(r.plan.steps, 10);
  EXPECT_DOUBLE_EQ(r.plan.lag, 0.1);
  EXPECT_DOUBLE_EQ(r.plan.twist.v, r.twist.v);
  EXPECT_DOUBLE_EQ(r.plan.twist.omega, r.twist.omega);
  // The plan's later periods are the controller's own eq. (10) sequence.
  std::vector<Twist2> seq(10);
  ctrl.velocity_sequence(Twist2{0.25, 0.0}, r.accel, r.alpha, seq.data());
  for (int j = 1; j < 10; ++j) {
    EXPECT_NEAR(r.plan.at(j).v, seq[j].v, 1e-9) << j;
    EXPECT_NEAR(r.plan.at(j).omega, seq[j].omega, 1e-9) << j;
  }
  const StepResult bad = ctrl.step(Pose2{NAN, 0, 0}, Twist2{}, Twist2{}, slot);
  EXPECT_FALSE(bad.plan.valid());
}

TEST(Teams, ConstantPlanEqualsVelocityOnly) {
  FormationController a(default_config()), b(default_config());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 50; ++trial) {
    const Pose2 leader{1.0 + 0.5 * u(rng), 0.5 * u(rng), 0.5 * u(rng)};
    const Twist2 lt{0.3 + 0.2 * u(rng), 0.3 * u(rng)}, own{0.3 + 0.2 * u(rng), 0.3 * u(rng)};
    const Slot slot{0.8, (180 + 40 * u(rng)) * kDeg};
    Plan p;
    p.twist = lt;
    p.v_lo = p.v_hi = lt.v;
    p.omega_lo = p.omega_hi = lt.omega;
    p.steps = 3;
    const StepResult r1 = a.step(leader, lt, own, slot);
    const StepResult r2 = b.step(leader, Twist2{9.0, 9.0}, own, slot, &p);  // the plan wins
    EXPECT_NEAR(r1.twist.v, r2.twist.v, 1e-6);
    EXPECT_NEAR(r1.twist.omega, r2.twist.omega, 1e-6);
  }
}

TEST(Teams, InvalidPlanIsInvalidInputAndBrakes) {
  FormationController ctrl(default_config());
  Plan p = ramp_plan();
  p.alpha = NAN;
  const StepResult r =
      ctrl.step(Pose2{1, 0, 0}, Twist2{0.3, 0}, Twist2{0.4, 0.2}, Slot{0.8, kPi}, &p, true);
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_NEAR(r.twist.v, 0.35, 1e-12);
  EXPECT_NEAR(r.twist.omega, 0.0, 1e-12);
}

TEST(Teams, LimitsHoldWithPlansAndHeadingTermOverRandomStates) {
  FormationController ctrl(default_config());
  const Limits lim = default_limits();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 300; ++trial) {
    const Twist2 own{0.3 + 0.3 * u(rng), 1.5 * u(rng)};
    Plan p = ramp_plan();
    p.twist = Twist2{0.3 + 0.3 * u(rng), u(rng)};
    p.accel = 0.5 * u(rng);
    p.alpha = 3.0 * u(rng);
    p.lag = 0.3 * (1 + u(rng));
    const StepResult r = ctrl.step(Pose2{3 * u(rng), 3 * u(rng), kPi * u(rng)}, p.twist, own,
                                   Slot{0.5 + std::fabs(u(rng)), kPi * (1 + u(rng))}, &p,
                                   trial % 2 == 0);
    ASSERT_EQ(r.status, Status::Ok);
    ASSERT_TRUE(std::isfinite(r.twist.v) && std::isfinite(r.twist.omega));
    EXPECT_LE(std::fabs(r.twist.v - own.v), lim.a_max * 0.1 + 1e-9);
    EXPECT_LE(std::fabs(r.twist.omega - own.omega), lim.alpha_max * 0.1 + 1e-9);
    EXPECT_GE(r.twist.v, lim.v_min - 1e-9);
    EXPECT_LE(r.twist.v, lim.v_max + 1e-9);
    EXPECT_LE(std::fabs(r.twist.omega), lim.omega_max + 1e-9);
  }
}

// `leads` counts the generations below a robot: 1 takes weight_heading_near, 2 or more
// weight_heading, with the same reference; 0 the leaf's term.
TEST(Teams, HeadingWeightFollowsTheGenerationsBelow) {
  ControllerConfig cfg = default_config();
  cfg.weight_heading = 0.05;
  cfg.weight_heading_near = 0.01;
  FormationController ctrl(cfg);
  ControllerConfig same = cfg;
  same.weight_heading_near = same.weight_heading;
  FormationController ctrl_same(same);
  const Pose2 leader{0.8, 0.05, 0.2};
  const Twist2 lt{0.3, 0.2}, own{0.28, 0.0};
  const Slot slot{0.8, kPi};
  auto cost = [&](const FormationController& c, int leads) {
    return c.plan_cost(leader, lt, own, slot, 0.1, 0.5, nullptr, leads);
  };
  EXPECT_NE(cost(ctrl, 1), cost(ctrl, 2));
  EXPECT_DOUBLE_EQ(cost(ctrl, 2), cost(ctrl, 7));
  EXPECT_DOUBLE_EQ(cost(ctrl_same, 1), cost(ctrl_same, 2));
  EXPECT_DOUBLE_EQ(cost(ctrl, 0), cost(ctrl, -3));
  EXPECT_NE(cost(ctrl, 0), cost(ctrl, 1));
  // The grid search sees the same terms: a different weight, a different command.
  EXPECT_NE(ctrl.step(leader, lt, own, slot, nullptr, 1).twist.omega,
            ctrl.step(leader, lt, own, slot, nullptr, 2).twist.omega);
}

// The heading reference is the heading of a robot in its slot of a rigid turn: a leading
// follower exactly in its slot in a steady turn, at the matched velocity, stays there.
TEST(Teams, HeadingTermIsExactInASteadyTurn) {
  ControllerConfig cfg = default_config();
  const double v = 0.3, w = 0.1, l = 0.8;  // leader on a 3 m circle; slot straight behind
  // The leader at the origin heading +x turns about (0, R); the follower sits straight
  // behind it, heading along its own circle (radius sqrt(R^2 + l^2)).
  const double R = v / w, Rf = std::sqrt(R * R + l * l);
  FormationController ctrl(cfg);
  Pose2 L{0, 0, 0}, F{-l, 0.0, -std::atan2(l, R)};
  Twist2 ft{w * Rf, w};
  double worst = 0.0;
  for (int k = 0; k < 300; ++k) {
    const Pose2 rel = relative(F, L);
    const SlotError e = slot_error(Slot{l, kPi}, slot_from_relative(rel));
    worst = std::max(worst, std::hypot(e.e_l, l * e.e_phi));
    const StepResult r = ctrl.step(rel, Twist2{v, w}, ft, Slot{l, kPi}, nullptr, 2);
    ASSERT_EQ(r.status, Status::Ok);
    ft = r.twist;
    F = predict(F, ft, 0.1);
    L = predict(L, Twist2{v, w}, 0.1);
  }
  EXPECT_LT(worst, 0.002);
}

// String stability: along a column behind a head that stops twice, errors do not grow from
// the first follower to the last, and every follower holds its slot within 20 mm.
TEST(Teams, ColumnBehindAStoppingHeadHoldsTogether) {
  auto head = [](double t) {
    return Twist2{0.3 * (1 - cos_ramp(t, 14, 2) + cos_ramp(t, 20, 2) - cos_ramp(t, 34, 2) +
                         cos_ramp(t, 40, 2)),
                  0.0};
  };
  const std::vector<double> rms = column_rms(default_config(), 6, 50.0, head);
  for (std::size_t i = 0; i < rms.size(); ++i) EXPECT_LT(rms[i], 0.02) << "follower " << i + 1;
}

// A column behind a head that turns on slow ramps: errors stay bounded along the column
// (no growth beyond 1.5x from the first to the last), where the velocity-only predictive
// controller without the heading term lets them grow tenfold.
TEST(Teams, ColumnBehindATurningHeadDoesNotAmplify) {
  auto head = [](double t) {
    const double w = 0.1;
    return Twist2{0.3, w * (cos_ramp(t, 10, 10) - cos_ramp(t, 25, 10))};
  };
  const std::vector<double> fixed = column_rms(default_config(), 6, 50.0, head);
  EXPECT_LE(fixed.back(), 1.5 * fixed.front() + 0.005);
  ControllerConfig before = default_config();
  before.weight_heading = 0.0;
  before.weight_heading_leaf = 0.0;
  const std::vector<double> grows = column_rms(before, 6, 50.0, head, false);
  EXPECT_GT(grows.back(), 10.0 * grows.front());
}
