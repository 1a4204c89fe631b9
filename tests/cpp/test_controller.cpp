// The acceleration-window predictive controller (paper eqs. 6-10): config validation,
// limits as properties over random states, safe fallbacks, no allocation in the step,
// and the Table 1 closed-loop figures with an exact unicycle.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <random>
#include <string>
#include <vector>

#include "formation/controller.hpp"
#include "formation/geometry.hpp"
#include "formation/predictor.hpp"

using namespace formation;

// Counting global allocator: the step must allocate nothing (STYLE.md, issue 2).
static std::atomic<long> g_allocations{0};
void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace {

constexpr double kDeg = kPi / 180.0;

std::string error_of(const ControllerConfig& c) {
  try {
    FormationController ctrl(c);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

struct LoopStats {
  double settle = 0.0;   // [s] from then on |e_l| < 2 cm and |e_phi| < 2 deg
  double rms_l = 0.0;    // [m] over the last half
  double rms_phi = 0.0;  // [rad] over the last half
  double peak_l = 0.0;   // [m] max |e_l| after settling
};

// One follower behind a leader with constant (v, omega), both exact unicycles. The
// follower starts at rest 1 m behind its slot (in the leader's -x direction).
LoopStats closed_loop(const ControllerConfig& cfg, double phi, double leader_omega, double T = 40.0,
                double back = 1.0, const std::vector<Twist2>* leader_profile = nullptr) {
  FormationController ctrl(cfg);
  const double dt = cfg.period;
  const Slot slot{0.8, phi};
  double sx, sy;
  slot_position(slot, &sx, &sy);
  Pose2 L{0, 0, 0}, F{sx - back, sy, 0.0};
  Twist2 lt{0.3, leader_omega}, ft{0, 0};
  const int n = static_cast<int>(std::lround(T / dt));
  std::vector<double> el(n), ep(n);
  for (int k = 0; k < n; ++k) {
    if (leader_profile) lt = (*leader_profile)[k];
    const Pose2 rel = relative(F, L);
    const SlotError e = slot_error(slot, slot_from_relative(rel));
    el[k] = e.e_l;
    ep[k] = e.e_phi;
    const StepResult r = ctrl.step(rel, lt, ft, slot);
    EXPECT_EQ(r.status, Status::Ok);
    ft = r.twist;
    F = predict(F, ft, dt);
    L = predict(L, lt, dt);
  }
  LoopStats out;
  int last_bad = -1;
  for (int k = 0; k < n; ++k)
    if (std::fabs(el[k]) >= 0.02 || std::fabs(ep[k]) >= 2 * kDeg) last_bad = k;
  out.settle = last_bad == n - 1 ? INFINITY : (last_bad + 1) * dt;
  double sl = 0, sp = 0;
  for (int k = n / 2; k < n; ++k) {
    sl += el[k] * el[k];
    sp += ep[k] * ep[k];
  }
  out.rms_l = std::sqrt(sl / (n - n / 2));
  out.rms_phi = std::sqrt(sp / (n - n / 2));
  for (int k = last_bad + 1; k < n; ++k) out.peak_l = std::max(out.peak_l, std::fabs(el[k]));
  return out;
}

}  // namespace

TEST(ControllerConfig, InvalidFieldsAreNamed) {
  auto with = [](auto mutate) {
    ControllerConfig c;
    mutate(c);
    return error_of(c);
  };
  EXPECT_NE(with([](auto& c) { c.period = 0.0; }).find("period"), std::string::npos);
  EXPECT_NE(with([](auto& c) { c.period = NAN; }).find("period"), std::string::npos);
  EXPECT_NE(with([](auto& c) { c.horizon = 0; }).find("horizon"), std::string::npos);
  EXPECT_NE(with([](auto& c) { c.samples_v = 1; }).find("samples_v"), std::string::npos);
  EXPECT_NE(with([](auto& c) { c.samples_omega = 1; }).find("samples_omega"), std::string::npos);
  EXPECT_NE(with([](auto& c) { c.limits.a_max = -1; }).find("a_max"), std::string::npos);
  EXPECT_NE(with([](auto& c) { c.limits.alpha_max = 0; }).find("alpha_max"), std::string::npos);
  EXPECT_NE(with([](auto& c) { c.limits.omega_max = -0.1; }).find("omega_max"), std::string::npos);
  EXPECT_NE(with([](auto& c) { c.limits.v_min = 1.0; }).find("v_max"), std::string::npos);
  EXPECT_NE(with([](auto& c) { c.weight_l = -1; }).find("weight_l"), std::string::npos);
  EXPECT_NE(with([](auto& c) { c.weight_phi = INFINITY; }).find("weight_phi"), std::string::npos);
  EXPECT_NE(with([](auto& c) { c.terminal_weight = -2; }).find("terminal_weight"), std::string::npos);
  EXPECT_NE(with([](auto& c) { c.weight_omega = -1; }).find("weight_omega"), std::string::npos);
  EXPECT_NE(with([](auto& c) { c.refine_levels = -1; }).find("refine_levels"), std::string::npos);
  EXPECT_NE(with([](auto& c) { c.refine_samples = 4; }).find("refine_samples"), std::string::npos);
  EXPECT_EQ(with([](auto&) {}), "");
}

TEST(Controller, LimitsHoldOverRandomStates) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  for (Method method : {Method::Paper, Method::Refined}) {
    for (int m : {1, 3, 10}) {
      ControllerConfig cfg;
      cfg.method = method;
      cfg.horizon = m;
      cfg.limits = Limits{-0.2, 0.6, 1.5, 0.5, 3.0};
      FormationController ctrl(cfg);
      const Limits& lim = cfg.limits;
      for (int trial = 0; trial < 600; ++trial) {
        const double d = 0.05 + 4.0 * U(rng), b = kTwoPi * U(rng);
        const Pose2 leader{d * std::cos(b), d * std::sin(b), kTwoPi * U(rng)};
        const Twist2 lt{-0.5 + 1.5 * U(rng), -2 + 4 * U(rng)};
        const Twist2 own{lim.v_min + (lim.v_max - lim.v_min) * U(rng),
                         lim.omega_max * (2 * U(rng) - 1)};
        const Slot slot{0.2 + 2 * U(rng), kTwoPi * U(rng)};
        const StepResult r = ctrl.step(leader, lt, own, slot);
        ASSERT_EQ(r.status, Status::Ok);
        ASSERT_TRUE(std::isfinite(r.cost));
        ASSERT_GE(r.twist.v, lim.v_min - 1e-12);
        ASSERT_LE(r.twist.v, lim.v_max + 1e-12);
        ASSERT_LE(std::fabs(r.twist.omega), lim.omega_max + 1e-12);
        ASSERT_LE(std::fabs(r.twist.v - own.v), lim.a_max * cfg.period + 1e-12);
        ASSERT_LE(std::fabs(r.twist.omega - own.omega), lim.alpha_max * cfg.period + 1e-12);
      }
    }
  }
}

TEST(Controller, StartOutsideLimitsReturnsWithinAccelerationWindow) {
  ControllerConfig cfg;
  FormationController ctrl(cfg);
  const StepResult r = ctrl.step(Pose2{1, 0, 0}, Twist2{0.3, 0}, Twist2{0.9, 2.5}, Slot{0.8, kPi});
  EXPECT_EQ(r.status, Status::Ok);
  EXPECT_GE(r.twist.v, 0.9 - 0.05 - 1e-12);   // cannot drop more than a_max * delta
  EXPECT_LT(r.twist.v, 0.9);                  // but heads back into [v_min, v_max]
  EXPECT_GE(r.twist.omega, 2.5 - 0.3 - 1e-12);
  EXPECT_LT(r.twist.omega, 2.5);
}

TEST(Controller, NonFiniteInputGivesSafeDeceleration) {
  ControllerConfig cfg;
  FormationController ctrl(cfg);
  const Twist2 own{0.4, -0.8};
  const Pose2 good{1, 0, 0};
  const Slot slot{0.8, kPi};
  for (int which = 0; which < 5; ++which) {
    Pose2 leader = good;
    Twist2 lt{0.3, 0};
    Slot s = slot;
    if (which == 0) leader.x = NAN;
    if (which == 1) leader.theta = INFINITY;
    if (which == 2) lt.omega = NAN;
    if (which == 3) s.phi = NAN;
    if (which == 4) s.l = -1.0;
    const StepResult r = ctrl.step(leader, lt, own, s);
    EXPECT_EQ(r.status, Status::InvalidInput) << which;
    EXPECT_NEAR(r.twist.v, 0.35, 1e-12);      // 0.4 - a_max * delta
    EXPECT_NEAR(r.twist.omega, -0.5, 1e-12);  // -0.8 + alpha_max * delta
    EXPECT_TRUE(std::isfinite(r.cost));
  }
  // Own velocity unknown: decelerate from the last command instead.
  ctrl.step(good, Twist2{0.3, 0}, own, slot);
  const Twist2 last = ctrl.last_command();
  const StepResult r = ctrl.step(good, Twist2{0.3, 0}, Twist2{NAN, 0}, slot);
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_NEAR(r.twist.v, std::max(0.0, last.v - 0.05), 1e-12);
  // Finite but absurd inputs overflow the float search: the same safe stop, no NaN.
  const StepResult big = ctrl.step(Pose2{1e300, -1e300, 0}, Twist2{1e300, 0}, own, slot);
  EXPECT_TRUE(std::isfinite(big.twist.v) && std::isfinite(big.twist.omega));
  EXPECT_TRUE(std::isfinite(big.cost));
}

TEST(Controller, InSlotWithMatchedVelocityStaysPut) {
  // Zero error stays zero: F exactly in its slot, same heading and speed as L.
  for (Method method : {Method::Paper, Method::Refined}) {
    for (int m : {1, 3, 10, 20}) {
      ControllerConfig cfg;
      cfg.method = method;
      cfg.horizon = m;
      FormationController ctrl(cfg);
      const Slot slot{0.8, kPi};
      const Pose2 leader{0.8, 0.0, 0.0};
      const StepResult r = ctrl.step(leader, Twist2{0.3, 0}, Twist2{0.3, 0}, slot);
      EXPECT_EQ(r.status, Status::Ok);
      EXPECT_NEAR(r.twist.v, 0.3, 1e-9) << "m " << m;
      EXPECT_NEAR(r.twist.omega, 0.0, 1e-9) << "m " << m;
      EXPECT_LT(r.cost, 1e-10);
    }
  }
}

TEST(Controller, OneStepMethodWorks) {
  ControllerConfig cfg;
  cfg.horizon = 1;
  cfg.method = Method::Paper;
  FormationController ctrl(cfg);
  const StepResult r = ctrl.step(Pose2{1.5, 0, 0}, Twist2{0.3, 0}, Twist2{0.0, 0}, Slot{0.8, kPi});
  EXPECT_EQ(r.status, Status::Ok);
  EXPECT_NEAR(r.twist.v, 0.05, 1e-9);  // far behind: full acceleration
  EXPECT_EQ(r.evaluations, 441);
}

TEST(Controller, SearchCostMatchesDoublePrecisionPlanCost) {
  // The float32 search reports the cost of the plan it picked; plan_cost recomputes it
  // with libm in double. They agree to float precision, and no grid point beats it.
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  for (Method method : {Method::Paper, Method::Refined}) {
    ControllerConfig cfg;
    cfg.method = method;
    FormationController ctrl(cfg);
    for (int trial = 0; trial < 50; ++trial) {
      const double d = 0.5 + U(rng), b = kTwoPi * U(rng);
      const Pose2 leader{d * std::cos(b), d * std::sin(b), U(rng) - 0.5};
      const Twist2 lt{0.3 * U(rng), 0.6 * U(rng) - 0.3}, own{0.6 * U(rng), 2 * U(rng) - 1};
      const Slot slot{0.8, U(rng) < 0.5 ? 150 * kDeg : 220 * kDeg};
      const StepResult r = ctrl.step(leader, lt, own, slot);
      const double c = ctrl.plan_cost(leader, lt, own, slot, r.accel, r.alpha);
      EXPECT_NEAR(r.cost, c, 1e-5 * c + 1e-9);
      const Twist2 first = ctrl.velocity_at(own, r.accel, r.alpha, 1);
      EXPECT_NEAR(r.twist.v, first.v, 1e-12);
      EXPECT_NEAR(r.twist.omega, first.omega, 1e-12);
      double best_grid = INFINITY;
      for (int i = 0; i < 21; ++i)
        for (int j = 0; j < 21; ++j)
          best_grid = std::min(best_grid, ctrl.plan_cost(leader, lt, own, slot, -0.5 + 0.05 * i,
                                                         -3.0 + 0.3 * j));
      EXPECT_LE(c, best_grid * (1 + 1e-4) + 1e-9);
    }
  }
}

TEST(Controller, VelocitySequenceIsEq10ClippedPerComponent) {
  ControllerConfig cfg;
  cfg.horizon = 5;
  FormationController ctrl(cfg);
  std::vector<Twist2> seq(5);
  ctrl.velocity_sequence(Twist2{0.5, 1.3}, 0.5, 3.0, seq.data());
  // v: 0.55, 0.6, 0.6 ...; omega: 1.6 -> clipped to omega_max 1.5 (not to v: the typo).
  EXPECT_NEAR(seq[0].v, 0.55, 1e-12);
  EXPECT_NEAR(seq[1].v, 0.6, 1e-12);
  EXPECT_NEAR(seq[4].v, 0.6, 1e-12);
  EXPECT_NEAR(seq[0].omega, 1.5, 1e-12);
  EXPECT_NEAR(seq[4].omega, 1.5, 1e-12);
}

TEST(Controller, StepAllocatesNothing) {
  ControllerConfig cfg;
  FormationController ctrl(cfg);
  ctrl.step(Pose2{1, 0, 0}, Twist2{0.3, 0}, Twist2{0, 0}, Slot{0.8, kPi});  // warm up
  const long before = g_allocations.load();
  double sink = 0;
  for (int i = 0; i < 100; ++i) {
    const StepResult r = ctrl.step(Pose2{1.0 + 0.01 * i, 0.1, 0.05}, Twist2{0.3, 0.1},
                                   Twist2{0.2, 0}, Slot{0.8, 150 * kDeg});
    sink += r.twist.v;
    const StepResult bad = ctrl.step(Pose2{NAN, 0, 0}, Twist2{0.3, 0}, Twist2{0.2, 0}, Slot{});
    sink += bad.twist.v;
  }
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_TRUE(std::isfinite(sink));
}

// Table 1 (Exp. 1, 2, 3-2: l = 0.8 m, phi 150 / 150 / 220 deg, leader 0.3 m/s, omega 0 /
// 10 deg/s / 0), follower from rest 1 m behind its slot. The default controller must
// settle within 20 s and then hold |e_l| <= 2 mm and |e_phi| <= 0.2 deg RMS at every m
// from 3 to 20.
TEST(ClosedLoop, Table1RefinedSettlesAndHoldsForEveryHorizon) {
  const double cases[3][2] = {{150, 0}, {150, 10}, {220, 0}};
  for (int m = 3; m <= 20; ++m) {
    ControllerConfig cfg;
    cfg.horizon = m;
    for (const auto& c : cases) {
      const LoopStats r = closed_loop(cfg, c[0] * kDeg, c[1] * kDeg);
      EXPECT_LE(r.settle, 20.0) << "m " << m << " phi " << c[0] << " omega " << c[1];
      EXPECT_LE(r.rms_l, 2e-3) << "m " << m << " phi " << c[0] << " omega " << c[1];
      EXPECT_LE(r.rms_phi, 0.2 * kDeg) << "m " << m << " phi " << c[0] << " omega " << c[1];
    }
  }
}

TEST(ClosedLoop, PaperMethodKeepsItsDeadbandAtLongHorizons) {
  // The method as written, m = 10 and 20: a residual well above the refined figures
  // (the deadband the refinement removes), and m = 1 never settles.
  ControllerConfig cfg;
  cfg.method = Method::Paper;
  cfg.horizon = 10;
  EXPECT_GT(closed_loop(cfg, 150 * kDeg, 0).rms_l, 3e-3);
  cfg.horizon = 20;
  EXPECT_GT(closed_loop(cfg, 150 * kDeg, 0).rms_l, 1e-2);
  cfg.horizon = 1;
  EXPECT_TRUE(std::isinf(closed_loop(cfg, 150 * kDeg, 0).settle));
}

TEST(ClosedLoop, LeaderTurningInStepsIsTrackedWithBoundedError) {
  // Beyond Table 1: omega 0, +0.3, 0, -0.3 rad/s, 10 s each, and a speed change.
  std::vector<Twist2> prof;
  for (int k = 0; k < 600; ++k) {
    const int seg = (k / 100) % 4;
    const double w = seg == 1 ? 0.3 : (seg == 3 ? -0.3 : 0.0);
    prof.push_back(Twist2{k < 400 ? 0.3 : 0.2, w});
  }
  ControllerConfig cfg;
  cfg.horizon = 10;
  const LoopStats r = closed_loop(cfg, 150 * kDeg, 0, 60.0, 1.0, &prof);
  EXPECT_LE(r.settle, 60.0);
  EXPECT_LT(r.rms_l, 0.02);
  EXPECT_LT(r.rms_phi, 3 * kDeg);
}

TEST(ClosedLoop, WeightOmegaStopsSpinningBehindAStoppedLeader) {
  // F 8 cm too close behind a stopped leader, forward-only: with the slot terms alone the
  // best plan turns away to creep back (a spin that swings the slots of F's own
  // followers); a small weight_omega keeps it still, and so does the default heading term.
  auto heading_after = [](double weight_omega, double weight_heading_leaf = 0.0) {
    ControllerConfig cfg;
    cfg.weight_omega = weight_omega;
    cfg.weight_heading_leaf = weight_heading_leaf;
    FormationController ctrl(cfg);
    Pose2 F{0, 0, 0};
    const Pose2 L{0.72, 0, 0};
    Twist2 own{0, 0};
    for (int k = 0; k < 30; ++k) {
      own = ctrl.step(relative(F, L), Twist2{0, 0}, own, Slot{0.8, kPi}).twist;
      F = predict(F, own, cfg.period);
    }
    return std::fabs(F.theta);
  };
  EXPECT_GT(heading_after(0.0), 30 * kDeg);
  EXPECT_LT(heading_after(0.001), 1 * kDeg);
  EXPECT_LT(heading_after(0.0, ControllerConfig{}.weight_heading_leaf), 1 * kDeg);
}
