#pragma once
//! @file fast_math.hpp
//! Branch-free float approximations of atan2 and sin/cos that the compiler vectorises,
//! for the controller's candidate loop (thousands of evaluations per step, where libm
//! calls would dominate). Coefficients are near-minimax fits made for this project with
//! a reweighted least-squares fit (Lawson's iteration) on [0, 1] and [-pi/4, pi/4].
//!
//! Error bounds (measured in tests/cpp/test_fast_math.cpp against libm in double):
//! - fast::atan2: |error| <= 4e-7 rad over all finite inputs (polynomial 3.8e-8 plus float
//!   rounding, at most about one float ulp of pi); atan2(0, 0) = 0.
//! - fast::sincos: |error| <= 2e-7 for |x| <= 100 rad (three-part Cody-Waite reduction);
//!   the controller only needs |x| <= omega_max * horizon * period.

#include <cmath>
#include <cstdint>

namespace formation {
namespace fast {

constexpr float kPiF = 3.14159265358979f;
constexpr float kHalfPiF = 1.57079632679490f;

//! atan2(y, x) in (-pi, pi], float.
inline float atan2(float y, float x) noexcept {
  const float ax = std::fabs(x), ay = std::fabs(y);
  const float mn = ax < ay ? ax : ay;
  const float mx = ax < ay ? ay : ax;
  // mx == 0 only at the origin, where mn == 0 too and t becomes 0.
  const float t = mn / (mx > 0.0f ? mx : 1.0f);
  const float t2 = t * t;
  // atan(t) = t * P(t^2) on [0, 1], 8 odd terms, max error 3.8e-8.
  float p = -0.004054565353340041f;
  p = p * t2 + 0.021862951846570756f;
  p = p * t2 - 0.055912319325751164f;
  p = p * t2 + 0.09642196901566813f;
  p = p * t2 - 0.13908629446446055f;
  p = p * t2 + 0.1994656564907398f;
  p = p * t2 - 0.33329860786788285f;
  p = p * t2 + 0.99999933558032f;
  float r = t * p;
  r = ay > ax ? kHalfPiF - r : r;
  r = x < 0.0f ? kPiF - r : r;
  return std::copysign(r, y);
}

//! sin(x) and cos(x), float.
inline void sincos(float x, float* s, float* c) noexcept {
  // Reduce to r in [-pi/4, pi/4]: x = k * pi/2 + r, with pi/2 split in three floats
  // whose leading parts have few significant bits, so k * part is exact for |k| < 2^15.
  // Round to nearest by truncation of +-0.5 (vectorises; libm's nearbyint is a call).
  const float kx = x * 0.636619772367581f;
  const float k = static_cast<float>(static_cast<std::int32_t>(kx + (kx >= 0.0f ? 0.5f : -0.5f)));
  float r = x - k * 1.5703125f;
  r = r - k * 4.837512969970703125e-4f;
  r = r - k * 7.549789948768648e-8f;
  const float r2 = r * r;
  const float sr = r + r * r2 * (-0.16666650669237082f +
                                 r2 * (0.008331978660350847f + r2 * -0.00019495635913704523f));
  const float cr = 1.0f - 0.5f * r2 +
                   r2 * r2 * (0.04166664686637286f +
                              r2 * (-0.0013887367512561246f + r2 * 2.443845124744587e-05f));
  const std::int32_t q = static_cast<std::int32_t>(k) & 3;
  // Quadrant q: (sin, cos) = (sr, cr), (cr, -sr), (-sr, -cr), (-cr, sr).
  const float ss = (q & 1) ? cr : sr;
  const float cc = (q & 1) ? sr : cr;
  *s = (q & 2) ? -ss : ss;
  *c = ((q + 1) & 2) ? -cc : cc;
}

//! sin(h) / h, float; the series below |h| = 0.5 (remainder h^8 / 9!, under 1e-8
//! relative), sin(h) / h above. Branch-free: both are computed, one is selected.
inline float sinc(float h) noexcept {
  const float h2 = h * h;
  const float series = 1.0f - h2 * (1.0f / 6.0f) * (1.0f - h2 * (1.0f / 20.0f) * (1.0f - h2 * (1.0f / 42.0f)));
  float s, c;
  sincos(h, &s, &c);
  const bool small = std::fabs(h) < 0.5f;
  return small ? series : s / (small ? 1.0f : h);
}

}  // namespace fast
}  // namespace formation
