// Ring code, azimuth zones and the texture layout (CONVENTIONS.md: column u sees azimuth
// 2*pi*(u + 0.5)/W, row 0 on top).
#include <gtest/gtest.h>

#include <cmath>

#include "formation/mark.hpp"
#include "formation/types.hpp"

using namespace formation;

TEST(MarkCode, EveryIdRoundTrips) {
  for (int id = 0; id <= MarkSpec::kMaxId; ++id) EXPECT_EQ(mark_decode_rings(mark_rings(id)), id);
}

TEST(MarkCode, EverySingleRingErrorIsDetected) {
  for (int id = 0; id <= MarkSpec::kMaxId; ++id)
    for (int k = 0; k < MarkSpec::kRings; ++k) {
      auto r = mark_rings(id);
      r[k] ^= 1;
      EXPECT_EQ(mark_decode_rings(r), -1) << "id " << id << " ring " << k;
    }
}

TEST(MarkCode, FramingRingsAreBlack) {
  for (int id = 0; id <= MarkSpec::kMaxId; ++id) {
    const auto r = mark_rings(id);
    EXPECT_EQ(r.front(), 1);
    EXPECT_EQ(r.back(), 1);
  }
}

TEST(MarkCode, OutOfRangeThrows) {
  EXPECT_THROW(mark_rings(-1), Error);
  EXPECT_THROW(mark_rings(256), Error);
}

TEST(MarkSpec, DefaultsValidateAndZonesSumToOne) {
  MarkSpec s;
  EXPECT_NO_THROW(s.validate());
  s.ring = 0.05;
  EXPECT_THROW(s.validate(), Error);
}

TEST(MarkZones, FractionsStayInsideTheMargins) {
  for (auto design : {AzimuthDesign::Triangle, AzimuthDesign::Zigzag}) {
    MarkSpec s;
    s.azimuth_design = design;
    for (int k = 0; k < 3600; ++k) {
      const double a = 2 * M_PI * k / 3600.0;
      EXPECT_GE(coarse_fraction(s, a), s.edge_margin - 1e-12);
      EXPECT_LE(coarse_fraction(s, a), 1 - s.edge_margin + 1e-12);
      EXPECT_GE(fine_fraction(s, a), s.edge_margin - 1e-12);
      EXPECT_LE(fine_fraction(s, a), 1 - s.edge_margin + 1e-12);
    }
  }
}

TEST(MarkZones, AzimuthWrapsAtZeroAndTwoPi) {
  MarkSpec s;
  EXPECT_NEAR(fine_fraction(s, 1e-9), fine_fraction(s, 2 * M_PI + 1e-9), 1e-9);
  EXPECT_NEAR(coarse_fraction(s, -1e-3), coarse_fraction(s, 2 * M_PI - 1e-3), 1e-9);
}

TEST(MarkTexture, LayoutFollowsTheConventions) {
  MarkSpec s = MarkSpec::for_design(AzimuthDesign::Zigzag);  // the layout with a coarse zone
  s.texture_width_px = 720;
  s.texture_height_px = 400;
  const cv::Mat t = render_mark_texture(s, 37);
  ASSERT_EQ(t.rows, 400);
  ASSERT_EQ(t.cols, 720);
  ASSERT_EQ(t.type(), CV_8UC3);
  // Row 0 is the top colour, the last row the bottom colour.
  const cv::Vec3b top = t.at<cv::Vec3b>(0, 100), bottom = t.at<cv::Vec3b>(399, 100);
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(top[c], s.top_bgr[c]);
    EXPECT_EQ(bottom[c], s.bottom_bgr[c]);
  }
  // Rings: constant along each row, black where the code says 1.
  const auto rings = mark_rings(37);
  for (int k = 0; k < MarkSpec::kRings; ++k) {
    const int row = static_cast<int>((s.rings_top() + (k + 0.5) * s.ring) * 400);
    for (int u = 0; u < 720; u += 37) EXPECT_EQ(t.at<cv::Vec3b>(row, u)[1], rings[k] ? 0 : 255) << k;
  }
  // Coarse zone: the dark part grows with the column's azimuth.
  auto dark_rows = [&](int u) {
    int n = 0;
    for (int v = static_cast<int>(s.coarse_top() * 400); v < static_cast<int>((s.coarse_top() + s.coarse_zone) * 400); ++v)
      n += t.at<cv::Vec3b>(v, u)[1] < 128;
    return n;
  };
  EXPECT_LT(dark_rows(10), dark_rows(360));
  EXPECT_LT(dark_rows(360), dark_rows(710));
}

TEST(MarkSpec, CodedDesignIsTheDefaultAndNeedsNoCoarseZone) {
  const MarkSpec s;
  EXPECT_EQ(s.azimuth_design, AzimuthDesign::Coded);
  EXPECT_EQ(s.coarse_zone, 0.0);
  EXPECT_NO_THROW(s.validate());
  // Its rings took the coarse zone's and guard's height.
  EXPECT_NEAR(s.ring, MarkSpec::for_design(AzimuthDesign::Zigzag).ring * 0.61 / 0.52, 1e-12);
  MarkSpec z = MarkSpec::for_design(AzimuthDesign::Zigzag);
  z.coarse_zone = 0.0;
  z.ring = s.ring;
  try {
    z.validate();
    FAIL() << "a zigzag mark without a coarse zone must not validate";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("MarkSpec.coarse_zone"), std::string::npos) << e.what();
  }
  EXPECT_EQ(parse_azimuth_design("coded"), AzimuthDesign::Coded);
  EXPECT_STREQ(azimuth_design_name(AzimuthDesign::Triangle), "triangle");
  EXPECT_THROW(parse_azimuth_design("sawtooth"), Error);
}

TEST(MarkSpec, CodedFineZoneIsContinuousAndSpansTheMargins) {
  const MarkSpec s;
  double lo = 1, hi = 0, prev = fine_fraction(s, 0.0);
  for (int i = 1; i <= 36000; ++i) {
    const double f = fine_fraction(s, 2 * M_PI * i / 36000.0);
    EXPECT_LT(std::abs(f - prev), 0.76 / 15 / 100 + 1e-9) << i;  // steepest slope: 15 deg
    lo = std::min(lo, f);
    hi = std::max(hi, f);
    prev = f;
  }
  EXPECT_NEAR(lo, s.edge_margin, 1e-3);
  EXPECT_NEAR(hi, 1 - s.edge_margin, 1e-3);
}
