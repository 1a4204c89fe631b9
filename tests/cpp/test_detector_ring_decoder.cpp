// The ring decoder's near model (cpp/src/detector/ring_decoder.hpp) on synthesised ring
// profiles: every codeword decodes to itself under gain, offset, blur leak and noise, and
// the margin is the error detection that turns a damaged profile down.
#include <gtest/gtest.h>

#include <random>

#include "detector/ring_decoder.hpp"
#include "formation/mark.hpp"

using namespace formation;

namespace {
// Ring samples of codeword id as the columns read them: +1 white, -1 black, a fraction
// `leak` of each neighbour mixed in, then gain and offset.
std::array<double, MarkSpec::kRings> profile(int id, double leak, double gain, double offset) {
  const auto rings = mark_rings(id);  // 1: black
  std::array<double, MarkSpec::kRings> v{};
  for (int k = 0; k < MarkSpec::kRings; ++k) {
    const double l = k > 0 ? rings[k - 1] : 0.0, r = k + 1 < MarkSpec::kRings ? rings[k + 1] : 0.0;
    v[k] = offset + gain * (1.0 - 2.0 * ((1 - 2 * leak) * rings[k] + leak * (l + r)));
  }
  return v;
}
}  // namespace

TEST(RingDecoder, EveryCodewordDecodesToItself) {
  const det::RingDecoder dec;
  for (int id = 0; id <= MarkSpec::kMaxId; ++id) {
    for (double leak : {0.0, 0.2}) {
      const auto v = profile(id, leak, 0.8, 0.1);
      double margin = 0, rms = 1;
      int alpha = -1;
      ASSERT_EQ(dec.decode(v.data(), &margin, &rms, &alpha), id) << "leak " << leak;
      EXPECT_LT(rms, 1e-6);
      // A clean profile clears about min_id_margin (0.12): the closest pair under the
      // leak model (149 at leak 0) has 0.119.
      EXPECT_GT(margin, 0.11) << id;
      EXPECT_EQ(alpha, static_cast<int>(leak / det::kAlphaStep + 0.5));
      EXPECT_LT(dec.code_rms(v.data(), id), 1e-6);
    }
  }
}

TEST(RingDecoder, NoiseKeepsTheIdAndADamagedRingLosesTheMargin) {
  const det::RingDecoder dec;
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.08);
  int damaged_passed = 0;
  for (int id = 0; id <= MarkSpec::kMaxId; id += 5) {
    auto v = profile(id, 0.1, 1.0, 0.0);
    for (double& x : v) x += noise(rng);
    double margin = 0, rms = 0;
    EXPECT_EQ(dec.decode(v.data(), &margin, &rms), id);
    // One inner ring read as its opposite: no codeword fits it within max_id_rms with the
    // margin min_id_margin (the CRC's distance), or it decodes to the true ID still.
    auto w = profile(id, 0.1, 1.0, 0.0);
    w[6] = -w[6];
    const int got = dec.decode(w.data(), &margin, &rms);
    if (got != id && margin >= 0.12 && rms <= 0.20) ++damaged_passed;
  }
  EXPECT_EQ(damaged_passed, 0);
}

TEST(RingDecoder, ModelsAreTheCodewords) {
  const det::RingDecoder dec;
  for (int id : {0, 77, 255}) {
    const auto rings = mark_rings(id);
    for (int k = 0; k < MarkSpec::kRings; ++k) {
      EXPECT_EQ((dec.code_mask(id) >> k) & 1u, rings[k] ? 1u : 0u);
      EXPECT_DOUBLE_EQ(dec.model(id, 0).pred[k], rings[k] ? -1.0 : 1.0);
    }
  }
}
