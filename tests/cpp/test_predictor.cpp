// Predictor (paper eqs. 1-5): exact arcs against fine numerical integration, continuity
// across omega = 0 and the series branch of sinc, random property tests.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "formation/geometry.hpp"
#include "formation/predictor.hpp"

using namespace formation;

namespace {

// Classical RK4 on the unicycle of eq. (1), n substeps.
Pose2 integrate_rk4(Pose2 p, const Twist2& u, double dt, int n) {
  const double h = dt / n;
  auto f = [&](double th, double* dx, double* dy) {
    *dx = u.v * std::cos(th);
    *dy = u.v * std::sin(th);
  };
  for (int i = 0; i < n; ++i) {
    double k1x, k1y, k2x, k2y, k3x, k3y, k4x, k4y;
    f(p.theta, &k1x, &k1y);
    f(p.theta + 0.5 * h * u.omega, &k2x, &k2y);
    f(p.theta + 0.5 * h * u.omega, &k3x, &k3y);
    f(p.theta + h * u.omega, &k4x, &k4y);
    p.x += h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x);
    p.y += h / 6.0 * (k1y + 2 * k2y + 2 * k3y + k4y);
    p.theta += h * u.omega;
  }
  p.theta = wrap_pi(p.theta);
  return p;
}

}  // namespace

TEST(Predictor, MatchesFineIntegrationWithin1e9) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  double worst = 0.0;
  for (int trial = 0; trial < 300; ++trial) {
    const Pose2 p{3 * U(rng), 3 * U(rng), 3.1 * U(rng)};
    const Twist2 u{0.8 * U(rng), 2.0 * U(rng)};
    const double dt = 0.05 + 0.5 * std::fabs(U(rng));
    const Pose2 a = predict(p, u, dt);
    const Pose2 b = integrate_rk4(p, u, dt, 2000);
    worst = std::max(worst, std::hypot(a.x - b.x, a.y - b.y));
    EXPECT_NEAR(wrap_pi(a.theta - b.theta), 0.0, 1e-12);
  }
  EXPECT_LT(worst, 1e-9) << "max position error " << worst << " m";
}

TEST(Predictor, StraightLineAtZeroOmegaRestoresDt) {
  // eq. (5) as intended: x += v dt cos(theta) (the paper's eq. 5 drops dt).
  const Pose2 p{1.0, 2.0, 0.3};
  const Pose2 q = predict(p, Twist2{0.5, 0.0}, 0.2);
  EXPECT_NEAR(q.x, 1.0 + 0.5 * 0.2 * std::cos(0.3), 1e-15);
  EXPECT_NEAR(q.y, 2.0 + 0.5 * 0.2 * std::sin(0.3), 1e-15);
  EXPECT_DOUBLE_EQ(q.theta, 0.3);
}

TEST(Predictor, ContinuousAcrossZeroOmega) {
  const Pose2 p{0.0, 0.0, 1.0};
  const Pose2 z = predict(p, Twist2{0.4, 0.0}, 0.1);
  for (double w : {1e-15, 1e-12, 1e-9, 1e-6, 1e-4}) {
    for (double s : {-1.0, 1.0}) {
      const Pose2 q = predict(p, Twist2{0.4, s * w}, 0.1);
      // Displacement changes to first order in omega: |d| ~ v dt^2 omega / 2.
      const double bound = 0.4 * 0.01 * w + 1e-16;
      EXPECT_NEAR(q.x, z.x, bound) << "omega " << s * w;
      EXPECT_NEAR(q.y, z.y, bound) << "omega " << s * w;
    }
  }
}

TEST(Predictor, SincSeriesBranchMatchesClosedForm) {
  // Both sides of the 1e-3 switch agree with sin(h)/h computed in long double.
  for (double h : {0.0, 1e-12, 1e-8, 1e-5, 9.999e-4, 1e-3, 1.0001e-3, 0.01, 0.5, 3.0, -2e-4}) {
    const long double hl = h;
    const double ref = h == 0.0 ? 1.0 : static_cast<double>(std::sin(hl) / hl);
    EXPECT_NEAR(sinc(h), ref, 2.3e-16) << "h = " << h;
  }
  EXPECT_EQ(sinc(0.0), 1.0);
}

TEST(Predictor, BackwardsPredictionInvertsForward) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    const Pose2 p{U(rng), U(rng), 3 * U(rng)};
    const Twist2 u{U(rng), 3 * U(rng)};
    const Pose2 q = predict(predict(p, u, 0.3), u, -0.3);
    EXPECT_NEAR(q.x, p.x, 1e-12);
    EXPECT_NEAR(q.y, p.y, 1e-12);
    EXPECT_NEAR(wrap_pi(q.theta - p.theta), 0.0, 1e-12);
  }
}

TEST(Predictor, ArcStaysOnItsCircle) {
  // Constant (v, omega) moves on a circle of radius v / omega about a fixed centre.
  const Twist2 u{0.3, 0.5};
  const Pose2 p{0.0, 0.0, 0.0};
  const double r = u.v / u.omega;  // centre at (0, r)
  Pose2 q = p;
  for (int i = 0; i < 100; ++i) {
    q = predict(q, u, 0.1);
    EXPECT_NEAR(std::hypot(q.x, q.y - r), r, 1e-12);
  }
}

TEST(Predictor, RolloutEqualsRepeatedPredict) {
  std::vector<Twist2> seq = {{0.1, 0.0}, {0.2, 0.3}, {0.3, -0.7}, {0.0, 1.0}, {0.5, 0.0}};
  std::vector<Pose2> out(seq.size());
  const Pose2 start{0.5, -0.2, 2.0};
  const Pose2 last = rollout(start, seq.data(), seq.size(), 0.1, out.data());
  Pose2 p = start;
  for (std::size_t i = 0; i < seq.size(); ++i) {
    p = predict(p, seq[i], 0.1);
    EXPECT_DOUBLE_EQ(out[i].x, p.x);
    EXPECT_DOUBLE_EQ(out[i].y, p.y);
    EXPECT_DOUBLE_EQ(out[i].theta, p.theta);
  }
  EXPECT_DOUBLE_EQ(last.x, p.x);
}

TEST(Predictor, RandomInputsStayFiniteAndWrapped) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (int trial = 0; trial < 10000; ++trial) {
    const Pose2 p{100 * U(rng), 100 * U(rng), 10 * U(rng)};
    const Twist2 u{5 * U(rng), 20 * U(rng)};
    const Pose2 q = predict(p, u, 2 * std::fabs(U(rng)));
    ASSERT_TRUE(is_finite(q));
    ASSERT_GT(q.theta, -kPi);
    ASSERT_LE(q.theta, kPi);
    // Never further than the path length.
    ASSERT_LE(std::hypot(q.x - p.x, q.y - p.y), std::fabs(u.v) * 2 + 1e-12);
  }
}
