// The float approximations used by the controller's candidate loop: stated error bounds.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "formation/fast_math.hpp"

using namespace formation;

TEST(FastMath, Atan2ErrorBelow4e7EverywhereIncludingAxes) {
  double worst = 0.0;
  const int n = 2000;
  for (int i = 0; i <= n; ++i) {
    for (int j = 0; j <= n; ++j) {
      const float x = -2.0f + 4.0f * i / n, y = -2.0f + 4.0f * j / n;
      const double ref = (x == 0.0f && y == 0.0f) ? 0.0 : std::atan2(double(y), double(x));
      double e = std::fabs(double(fast::atan2(y, x)) - ref);
      e = std::min(e, std::fabs(e - 2 * M_PI));  // +-pi are the same angle
      worst = std::max(worst, e);
    }
  }
  EXPECT_LT(worst, 4e-7);
  EXPECT_EQ(fast::atan2(0.0f, 0.0f), 0.0f);
  EXPECT_NEAR(fast::atan2(1e-30f, 1.0f), 0.0, 1e-20);
  EXPECT_NEAR(fast::atan2(1.0f, 1e-30f), M_PI / 2, 1e-7);
  EXPECT_NEAR(fast::atan2(-1.0f, -1.0f), -3 * M_PI / 4, 4e-7);
}

TEST(FastMath, Atan2ScaleInvariantOnRandomInputs) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> U(-1, 1);
  std::uniform_real_distribution<float> E(-20, 20);
  for (int i = 0; i < 200000; ++i) {
    const float s = std::pow(10.0f, E(rng));
    const float x = U(rng) * s, y = U(rng) * s;
    if (x == 0.0f && y == 0.0f) continue;
    double e = std::fabs(double(fast::atan2(y, x)) - std::atan2(double(y), double(x)));
    e = std::min(e, std::fabs(e - 2 * M_PI));
    ASSERT_LT(e, 4e-7) << x << " " << y;
  }
}

TEST(FastMath, SincosErrorBelow2e7Within100Rad) {
  double worst = 0.0;
  for (int i = -1000000; i <= 1000000; ++i) {
    const float x = 100.0f * i / 1000000;
    float s, c;
    fast::sincos(x, &s, &c);
    worst = std::max(worst, std::fabs(double(s) - std::sin(double(x))));
    worst = std::max(worst, std::fabs(double(c) - std::cos(double(x))));
  }
  EXPECT_LT(worst, 2e-7);
}

TEST(FastMath, SincMatchesOnBothBranches) {
  for (int i = -4000; i <= 4000; ++i) {
    const float h = 0.001f * i;
    const double ref = h == 0.0f ? 1.0 : std::sin(double(h)) / double(h);
    ASSERT_NEAR(fast::sinc(h), ref, 2e-7) << h;
  }
}
