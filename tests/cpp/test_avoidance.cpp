// Collision avoidance inside the predictive search: the separation term of step()'s
// `neighbours` (docs/controller.md, "Collision avoidance"). Mirrored in Python by
// tests/python/test_avoidance.py.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "formation/controller.hpp"
#include "formation/geometry.hpp"
#include "formation/predictor.hpp"

using namespace formation;

namespace {

ControllerConfig config() {
  ControllerConfig c;
  c.limits = Limits{0.0, 0.6, 1.5, 0.5, 3.0};
  return c;
}

// A follower whose slot lies straight through a robot parked between it and its leader
// (exact poses, the leader driving on at 0.3 m/s): returns the closest it came to the
// parked robot's centre over `seconds`.
double closest_approach(bool avoid, double seconds) {
  FormationController ctrl(config());
  Pose2 F{0.0, 0.0, 0.0}, L{2.4, 0.0, 0.0};
  const Pose2 parked{1.0, 0.0, 0.0};
  Twist2 ft{0.3, 0.0};
  const Twist2 lt{0.3, 0.0};
  double closest = 1e9;
  for (int k = 0; k < static_cast<int>(std::lround(seconds / 0.1)); ++k) {
    const Pose2 rel = relative(F, L);
    const Neighbour nb{relative(F, parked), Twist2{}};
    const StepResult r = ctrl.step(rel, lt, ft, Slot{0.8, kPi}, nullptr, 0, avoid ? &nb : nullptr,
                                   avoid ? 1 : 0);
    EXPECT_EQ(r.status, Status::Ok);
    ft = r.twist;
    F = predict(F, ft, 0.1);
    L = predict(L, lt, 0.1);
    closest = std::min(closest, std::hypot(F.x - parked.x, F.y - parked.y));
  }
  return closest;
}

}  // namespace

TEST(Avoidance, AFollowerGoesAroundARobotInItsWayAndWithoutNeighboursRunsIntoIt) {
  EXPECT_LT(closest_approach(false, 12.0), 0.3);   // straight through its centre
  EXPECT_GT(closest_approach(true, 12.0), 0.5);    // the discs (0.5 m) never touch
}

TEST(Avoidance, TheChosenPlansCostIsPlanCostWithTheSameNeighbours) {
  ControllerConfig cfg = config();
  cfg.refine_levels = 0;  // the grid's own points: plan_cost is evaluated on exactly them
  FormationController ctrl(cfg);
  const Pose2 leader{0.9, 0.1, 0.05};
  const Twist2 lt{0.3, 0.1}, own{0.3, 0.0};
  const Slot slot{0.8, kPi};
  const std::vector<Neighbour> nb = {{Pose2{0.4, 0.35, 0.0}, Twist2{0.3, 0.0}},
                                     {Pose2{0.2, -0.5, 0.3}, Twist2{0.1, 0.2}}};
  const StepResult r = ctrl.step(leader, lt, own, slot, nullptr, 0, nb.data(), 2);
  ASSERT_EQ(r.status, Status::Ok);
  const double c = ctrl.plan_cost(leader, lt, own, slot, r.accel, r.alpha, nullptr, 0, nb.data(), 2);
  EXPECT_NEAR(r.cost, c, 1e-4 * (1.0 + c));
  const double free = ctrl.plan_cost(leader, lt, own, slot, r.accel, r.alpha);
  EXPECT_GT(c, free);  // the first neighbour is inside safe_distance: the term is paid
}

TEST(Avoidance, NonFiniteOrFarNeighboursChangeNothing) {
  FormationController a(config()), b(config());
  const Pose2 leader{0.9, 0.1, 0.05};
  const Twist2 lt{0.3, 0.1}, own{0.3, 0.0};
  const Slot slot{0.8, kPi};
  const std::vector<Neighbour> nb = {{Pose2{NAN, 0.0, 0.0}, Twist2{}},
                                     {Pose2{6.0, 6.0, 0.0}, Twist2{}}};
  const StepResult r1 = a.step(leader, lt, own, slot);
  const StepResult r2 = b.step(leader, lt, own, slot, nullptr, 0, nb.data(), 2);
  EXPECT_EQ(r2.status, Status::Ok);
  EXPECT_DOUBLE_EQ(r1.twist.v, r2.twist.v);
  EXPECT_DOUBLE_EQ(r1.twist.omega, r2.twist.omega);
}

TEST(Avoidance, WeightZeroIgnoresNeighboursAndBadFieldsAreNamed) {
  ControllerConfig cfg = config();
  cfg.weight_separation = 0.0;
  FormationController ctrl(cfg);
  const Neighbour nb{Pose2{0.3, 0.0, 0.0}, Twist2{}};
  const StepResult r1 = ctrl.step(Pose2{0.9, 0, 0}, Twist2{0.3, 0}, Twist2{0.3, 0}, Slot{0.8, kPi});
  const StepResult r2 =
      ctrl.step(Pose2{0.9, 0, 0}, Twist2{0.3, 0}, Twist2{0.3, 0}, Slot{0.8, kPi}, nullptr, 0, &nb, 1);
  EXPECT_DOUBLE_EQ(r1.twist.v, r2.twist.v);
  cfg.safe_distance = -1.0;
  try {
    cfg.validate();
    FAIL() << "a negative safe_distance was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("safe_distance"), std::string::npos);
  }
}
