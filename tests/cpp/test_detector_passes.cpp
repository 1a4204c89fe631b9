// The stages of one pass (cpp/src/detector/{extent, silhouette, columns, ring_code,
// far_model, range, luma_limbs, azimuth}.cpp), each run on a crop of a synthesised frame
// after the stages before it, and checked against the geometry the crop was made with.
#include <gtest/gtest.h>

#include <cmath>
#include <optional>

#include "detector/impl.hpp"
#include "detector_scenes.hpp"

namespace formation {
struct DetectorStages {
  using Impl = MarkDetector::Impl;
  static Impl& impl(MarkDetector& d) { return *d.impl_; }
};
}  // namespace formation

using namespace formation;
using det::Pass;
using Impl = DetectorStages::Impl;

namespace {

// A mark `d` m straight ahead (its axis on the optical axis), the frame cropped to
// `roi` (the camera moved with the crop), with its colour blobs found.
struct Scene {
  Camera cam;
  cv::Mat img;
  MarkDetector det;
  Impl& im;
  Scene(int id, double d, cv::Rect roi, const MarkSpec& s = MarkSpec())
      : cam(crop_camera(roi)), img(test_scenes::straight_on(Camera(), s, id, d)(roi).clone()), det(cam, s),
        im(DetectorStages::impl(det)) {
    im.img = &img;
    im.classify(img);
    im.find_blobs(im.mask_top, im.tops);
    im.find_blobs(im.mask_bottom, im.bottoms);
  }
  ~Scene() { im.img = nullptr; }
  static Camera crop_camera(cv::Rect roi) {
    Camera c;
    c.cx -= roi.x;
    c.cy -= roi.y;
    c.width = roi.width;
    c.height = roi.height;
    return c;
  }
  bool has_seed() const { return !im.tops.empty() && !im.bottoms.empty(); }
  Pass pass() const { return Pass(im.tops[0], im.bottoms[0], det::Mapping::Joint, false); }
  // The stages of a pass up to and including `last` (0 extent ... 5 luma limbs).
  std::optional<Rejection> run(Pass& p, int last) {
    std::optional<Rejection> why;
    if (!why) why = im.vertical_extent(p);
    if (!why && last >= 1) why = im.silhouette(p);
    if (!why && last >= 2) why = im.lay_columns(p);
    if (!why && last >= 3) why = im.ring_code(p);
    if (!why && last >= 4) why = im.range(p);
    if (!why && last >= 5) why = im.luma_limbs(p);
    return why;
  }
};

const cv::Rect kNear(250, 150, 140, 180);  // holds the mark from 1 m on

}  // namespace

TEST(DetectorPass, SilhouetteFindsBothLimbsAboutTheAxis) {
  for (double d : {1.0, 2.0, 3.0}) {
    Scene sc(140, d, kNear);
    ASSERT_TRUE(sc.has_seed()) << d;
    Pass p = sc.pass();
    ASSERT_FALSE(sc.run(p, 1).has_value()) << d;
    EXPECT_EQ(p.missing_side, -1);
    EXPECT_FALSE(p.no_limbs);
    // The axis is the optical axis: gamma 0 (half a pixel); the limbs are its tangents.
    EXPECT_NEAR(p.gamma, 0.0, 0.5 / sc.cam.fx) << d;
    EXPECT_NEAR(p.delta, std::asin(MarkSpec().radius_m / d), 1.0 / sc.cam.fx) << d;
    EXPECT_NEAR(p.d_width / d, 1.0, 0.05) << d;
  }
}

TEST(DetectorPass, SilhouetteAtTheBorderIsCut) {
  // The crop's right edge 2 px past the mark's right limb at 1.5 m (limb at 35 px).
  const int limb = static_cast<int>(319.5 + 525.0 * std::tan(std::asin(0.1 / 1.5)));
  Scene sc(140, 1.5, cv::Rect(220, 150, limb - 220 + 2, 180));
  ASSERT_TRUE(sc.has_seed());
  Pass p = sc.pass();
  EXPECT_EQ(sc.run(p, 1), Rejection::CutByBorder);
}

TEST(DetectorPass, SecondPassTakesTheLimbsItIsGiven) {
  Scene sc(140, 2.0, kNear);
  ASSERT_TRUE(sc.has_seed());
  const double limbs[2] = {-0.04, 0.06};
  Pass p(sc.im.tops[0], sc.im.bottoms[0], det::Mapping::Joint, false, limbs);
  ASSERT_FALSE(sc.run(p, 1).has_value());
  EXPECT_NEAR(p.gamma, 0.01, 1e-15);
  EXPECT_NEAR(p.delta, 0.05, 1e-15);
  EXPECT_EQ(p.zn[0][0] + p.zn[0][1] + p.zn[1][0] + p.zn[1][1], 0);  // no row was scanned
}

TEST(DetectorPass, ColumnsCoverTheFaceSymmetrically) {
  Scene sc(77, 1.5, kNear);
  ASSERT_TRUE(sc.has_seed());
  Pass p = sc.pass();
  ASSERT_FALSE(sc.run(p, 2).has_value());
  ASSERT_GE(p.ncol, 10);
  ASSERT_LE(p.ncol, 36);
  EXPECT_EQ(p.nvalid, p.ncol);  // a clean frame: every line has both colour edges
  const auto& c = sc.im.cols;
  EXPECT_NEAR(c[0].psi, -c[p.ncol - 1].psi, 1e-12);
  EXPECT_NEAR(c[0].psi, -p.psi_max * (1.0 - 1.0 / p.ncol), 1e-12);
  EXPECT_FALSE(p.joint);  // 1.5 m: rings of 6 px
  // Each line's mapping puts the mark's top (Y 0) and bottom (Y 1) where its depth does.
  const MarkSpec s;
  const det::Column& mid = c[p.ncol / 2];
  const double depth = 1.5 - s.radius_m * std::cos(mid.psi);
  EXPECT_NEAR(mid.b, s.height_m / depth, 0.02 * s.height_m / depth);
}

TEST(DetectorPass, FarColumnsShareOneMapping) {
  Scene sc(77, 3.9, cv::Rect(280, 200, 80, 80));
  ASSERT_TRUE(sc.has_seed());
  Pass p = sc.pass();
  ASSERT_FALSE(sc.run(p, 2).has_value());
  EXPECT_TRUE(p.joint);  // rings under kJointRingPx
  // One mapping in the mark's fractions: every line's samples are scaled by its depth,
  // so a / b (the camera's height over the mark's) is the same on every line.
  const det::Column* first = nullptr;
  for (int i = 0; i < p.ncol; ++i) {
    const det::Column& col = sc.im.cols[i];
    if (!col.valid) continue;
    if (!first) first = &col;
    EXPECT_NEAR(col.a / col.b, first->a / first->b, 1e-9);
  }
  // Measured on the columns' own edges instead, they differ.
  Pass own(sc.im.tops[0], sc.im.bottoms[0], det::Mapping::OwnEdges, false);
  ASSERT_FALSE(sc.run(own, 2).has_value());
  EXPECT_FALSE(own.joint);
}

TEST(DetectorPass, RingCodeReadsTheIdOnBothModels) {
  for (int id : {0, 13, 157, 255}) {
    Scene sc(id, 1.5, kNear);
    ASSERT_TRUE(sc.has_seed()) << id;
    Pass p = sc.pass();
    ASSERT_FALSE(sc.run(p, 3).has_value()) << id;
    EXPECT_EQ(p.id, id);
    EXPECT_GE(p.margin, DetectorParameters().min_id_margin);
    EXPECT_LE(p.rms, DetectorParameters().max_id_rms);
    EXPECT_FALSE(p.far_folded);
  }
  // A far mark: the far model reads the same codeword, clearly.
  Scene far(157, 3.5, cv::Rect(280, 200, 80, 80));
  ASSERT_TRUE(far.has_seed());
  Pass p = far.pass();
  ASSERT_FALSE(far.run(p, 3).has_value());
  EXPECT_EQ(p.id, 157);
  int far_id = -1;
  double m = 0, rms = 1;
  far.im.decode_far(p, &far_id, &m, &rms);
  EXPECT_EQ(far_id, 157);
  EXPECT_GE(m, DetectorParameters().min_id_margin);
}

TEST(DetectorPass, RingCodeTurnsDownColouredWhiteRings) {
  Scene sc(77, 1.5, kNear);
  ASSERT_TRUE(sc.has_seed());
  // Tint every white pixel of the ring zone cyan, as bright: a striped poster, not the print.
  const MarkSpec s;
  const double h = 525.0 * s.height_m / (1.5 - s.radius_m);
  const int v0 = static_cast<int>(239.5 - 150 + (s.rings_top() - 0.5) * h), v1 = static_cast<int>(239.5 - 150 + (s.rings_bottom() - 0.5) * h);
  for (int v = v0; v <= v1; ++v)
    for (int u = 0; u < sc.img.cols; ++u) {
      cv::Vec3b& px = sc.img.at<cv::Vec3b>(v, u);
      if (px[1] > 150) px = cv::Vec3b(255, 255, 140);
    }
  Pass p = sc.pass();
  const std::optional<Rejection> why = sc.run(p, 3);
  ASSERT_TRUE(why.has_value());
  EXPECT_EQ(*why, Rejection::ColouredWhite);
}

TEST(DetectorPass, RangeGivesTheDistanceFromTheRingEdges) {
  for (double d : {1.0, 2.0, 3.0}) {
    Scene sc(201, d, kNear);
    ASSERT_TRUE(sc.has_seed()) << d;
    Pass p = sc.pass();
    ASSERT_FALSE(sc.run(p, 4).has_value()) << d;
    EXPECT_GE(p.nd, 3);
    // 1 % within 2 m; at 3 m the rings (1.9 px) of this unblurred, point-sampled frame
    // alias, and 2 %.
    EXPECT_NEAR(p.d / d, 1.0, d < 2.5 ? 0.01 : 0.02) << d;
    // The distance for another axis direction is another one.
    EXPECT_GT(std::abs(sc.im.axis_distance(p, 0.05) - p.d), 1e-4);
  }
}

TEST(DetectorPass, LumaLimbsAgreeWithTheRingsDistance) {
  for (double d : {1.0, 2.0}) {
    Scene sc(42, d, kNear);
    ASSERT_TRUE(sc.has_seed()) << d;
    Pass p = sc.pass();
    ASSERT_FALSE(sc.run(p, 5).has_value()) << d;
    ASSERT_FALSE(std::isnan(p.luma_limb[0]) || std::isnan(p.luma_limb[1])) << d;
    const double dd = std::asin(MarkSpec().radius_m / d);
    EXPECT_NEAR(p.luma_limb[0], -dd, 0.5 / sc.cam.fx) << d;
    EXPECT_NEAR(p.luma_limb[1], dd, 0.5 / sc.cam.fx) << d;
    EXPECT_NEAR(p.gam, 0.0, 0.3 / sc.cam.fx) << d;
    ASSERT_FALSE(sc.im.follow_up(p).has_value());
    EXPECT_EQ(p.next, det::FollowUp::None);
  }
}

TEST(DetectorPass, AzimuthOfACameraStraightOnIsZero) {
  for (int id : {5, 140}) {
    Scene sc(id, 1.5, kNear);
    ASSERT_TRUE(sc.has_seed());
    Pass p = sc.pass();
    ASSERT_FALSE(sc.run(p, 5).has_value());
    ASSERT_FALSE(sc.im.follow_up(p).has_value());
    Detection out;
    ASSERT_FALSE(sc.im.azimuth(p, out).has_value());
    EXPECT_EQ(out.id, id);
    EXPECT_NEAR(det::wrappi(out.azimuth), 0.0, 2.0 * M_PI / 180) << id;
    EXPECT_NEAR(out.bearing, 0.0, 1e-3);
    EXPECT_GT(out.quality, 0.3);
    // The box: the cylinder's silhouette inside the crop.
    EXPECT_NEAR(out.box.x + 0.5 * out.box.width, sc.cam.cx, 1.5);
    EXPECT_NEAR(out.box.height, 525.0 * 0.2 / 1.4, 3.0);
  }
}
