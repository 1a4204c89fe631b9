// The detector's stages one at a time (cpp/src/detector/*.cpp), on synthesised frames
// and crops of them: colour zones and blobs, the extent along the seed's column, the
// seed passes, suppression. Each stage is run through MarkDetector::Impl (impl.hpp).
#include <gtest/gtest.h>

#include <cmath>

#include "detector/impl.hpp"
#include "detector/suppress.hpp"
#include "detector_scenes.hpp"

namespace formation {
struct DetectorStages {
  using Impl = MarkDetector::Impl;
  static Impl& impl(MarkDetector& d) { return *d.impl_; }
};
}  // namespace formation

using namespace formation;

namespace {
// A mark 1.5 m straight ahead, the frame cropped to `roi` (the camera moved with the crop).
struct Crop {
  Camera cam;
  cv::Mat img;
};
Crop crop(int id, double d, cv::Rect roi) {
  Camera full;
  const cv::Mat img = test_scenes::straight_on(full, MarkSpec(), id, d);
  Camera c = full;
  c.cx -= roi.x;
  c.cy -= roi.y;
  c.width = roi.width;
  c.height = roi.height;
  return {c, img(roi).clone()};
}
}  // namespace

TEST(DetectorStages, ColourZonesGiveOneBlobPerZone) {
  const Crop k = crop(77, 1.5, cv::Rect(260, 170, 120, 140));
  MarkDetector det(k.cam, MarkSpec());
  auto& im = DetectorStages::impl(det);
  im.img = &k.img;
  im.classify(k.img);
  im.find_blobs(im.mask_top, im.tops);
  im.find_blobs(im.mask_bottom, im.bottoms);
  ASSERT_EQ(im.tops.size(), 1u);
  ASSERT_EQ(im.bottoms.size(), 1u);
  // Both zones over the mark's axis (image column cx), the top one above the bottom one,
  // each a tenth of the mark's height (0.2 m at 1.4 m: 75 px) tall.
  EXPECT_NEAR(im.tops[0].cx, k.cam.cx, 2.0);
  EXPECT_NEAR(im.bottoms[0].cx, k.cam.cx, 2.0);
  EXPECT_LT(im.tops[0].cy, im.bottoms[0].cy);
  const double h = k.cam.fy * 0.2 / 1.4;
  EXPECT_NEAR(im.tops[0].y1 - im.tops[0].y0, 0.1 * h, 2.0);
  im.img = nullptr;
}

TEST(DetectorStages, ExtentFindsTheZonesInnerEdges) {
  const MarkSpec s;
  for (double d : {1.0, 2.0, 3.0}) {
    const Crop k = crop(140, d, cv::Rect(250, 150, 140, 180));
    MarkDetector det(k.cam, s);
    auto& im = DetectorStages::impl(det);
    im.img = &k.img;
    im.classify(k.img);
    im.find_blobs(im.mask_top, im.tops);
    im.find_blobs(im.mask_bottom, im.bottoms);
    ASSERT_FALSE(im.tops.empty() || im.bottoms.empty()) << d;
    DetectorStages::Impl::ZoneEdges e;
    ASSERT_FALSE(im.zone_edges(im.tops[0], im.bottoms[0], e).has_value()) << d;
    // The edges at Y = top_colour and 1 - bottom_colour of the mark's height, which is
    // fy H / (d - r) at the front line, about the camera's row (mid-height).
    const double h = k.cam.fy * s.height_m / (d - s.radius_m);
    EXPECT_NEAR(e.v_rb, k.cam.cy + (s.top_colour - 0.5) * h, 0.6) << d;
    EXPECT_NEAR(e.v_bt, k.cam.cy + (0.5 - s.bottom_colour) * h, 0.6) << d;
    EXPECT_NEAR(e.uc, k.cam.cx, 2.0);  // the blobs' centres, every other column
    // A seed whose column is at the image border is turned down with its reason.
    det::Blob T = im.tops[0], B = im.bottoms[0];
    T.cx = B.cx = 1.0;
    EXPECT_EQ(im.zone_edges(T, B, e), Rejection::SeedAtBorder);
    im.img = nullptr;
  }
}

TEST(DetectorStages, SeedPassesMeasureThePairAndLoneZones) {
  const Crop k = crop(201, 2.0, cv::Rect(250, 150, 140, 180));
  MarkDetector det(k.cam, MarkSpec());
  auto& im = DetectorStages::impl(det);
  ASSERT_EQ(det.detect(k.img).size(), 1u);  // sizes the buffers, counts the blobs
  im.img = &k.img;
  im.cand.clear();
  im.seed_pairs();
  ASSERT_EQ(im.cand.size(), 1u);
  EXPECT_EQ(im.cand[0].id, 201);
  EXPECT_NEAR(im.cand[0].distance, 2.0, 0.02);
  // With the bottom zone's blob gone, the top zone alone seeds the mark.
  im.cand.clear();
  im.bottoms.clear();
  im.seed_pairs();
  ASSERT_EQ(im.cand.size(), 1u);
  EXPECT_EQ(im.cand[0].id, 201);
  // Its bottom zone alone, too (pass 2), once no candidate covers it.
  im.classify(k.img);
  im.find_blobs(im.mask_bottom, im.bottoms);
  im.tops.clear();
  im.cand.clear();
  im.used_bottom.assign(im.bottoms.size(), 0);
  im.seed_lone_bottoms();
  ASSERT_EQ(im.cand.size(), 1u);
  EXPECT_EQ(im.cand[0].id, 201);
  im.img = nullptr;
}

TEST(DetectorStages, SuppressionKeepsTheBestOfOverlappingBoxes) {
  auto make = [](int id, cv::Rect box, double q) {
    Detection d;
    d.id = id;
    d.box = box;
    d.quality = q;
    return d;
  };
  std::vector<Detection> cand = {make(1, {0, 0, 20, 40}, 0.5), make(2, {5, 0, 20, 40}, 0.9),
                                 make(3, {100, 0, 20, 40}, 0.2), make(4, {118, 0, 20, 40}, 0.3)};
  std::vector<Detection> out;
  det::suppress(cand, out);
  // 2 beats 1 (75 % overlap); 4 and 3 overlap by 10 %, under kSameMarkOverlap: both stay.
  ASSERT_EQ(out.size(), 3u);
  EXPECT_EQ(out[0].id, 2);
  EXPECT_EQ(out[1].id, 4);
  EXPECT_EQ(out[2].id, 3);
}

// A dim mark (a quarter of the exposure) under a chroma floor set above its zones'
// chroma: the colour masks miss it, and the ring pass (ring_seeds.cpp) finds it from the
// rings alone, with the extent fitted to the layout (extent.cpp, zone_edges_fit), whose
// test scales with the image instead.
TEST(DetectorStages, RingSeedsFindADimMarkTheColourPassesMiss) {
  DetectorParameters params;
  params.min_chroma = 60;
  for (double d : {1.0, 2.0}) {
    Crop k = crop(93, d, cv::Rect(230, 130, 180, 220));
    k.img.convertTo(k.img, -1, 0.25, 0.0);
    MarkDetector det(k.cam, MarkSpec(), params);
    auto& im = DetectorStages::impl(det);
    ASSERT_EQ(det.detect(k.img).size(), 1u) << d;  // sizes the buffers
    im.img = &k.img;
    im.classify(k.img);
    im.find_blobs(im.mask_top, im.tops);
    im.find_blobs(im.mask_bottom, im.bottoms);
    EXPECT_TRUE(im.tops.empty() && im.bottoms.empty()) << d << ": the zones fail the masks";
    im.cand.clear();
    im.seed_rings();
    ASSERT_EQ(im.cand.size(), 1u) << d;
    EXPECT_EQ(im.cand[0].id, 93);
    EXPECT_NEAR(im.cand[0].distance, d, 0.02 * d);
    im.img = nullptr;
  }
}

// The fitted extent finds the zones' inner edges as the blob-driven one does, from seeds
// placed only roughly (the ring pass's), in full light and at a fifth of it.
TEST(DetectorStages, FittedExtentFindsTheEdgesFromARoughSeed) {
  const MarkSpec s;
  for (double gain : {1.0, 0.2})
    for (double d : {1.0, 2.0, 3.0}) {
      Crop k = crop(140, d, cv::Rect(250, 150, 140, 180));
      k.img.convertTo(k.img, -1, gain, 0.0);
      MarkDetector det(k.cam, s);
      auto& im = DetectorStages::impl(det);
      im.img = &k.img;
      const double h = k.cam.fy * s.height_m / (d - s.radius_m);
      const double top = k.cam.cy - 0.5 * h;
      // A seed 15 % too short and 5 % of the height low, as the ring regions give.
      det::Blob T, B;
      T.x0 = B.x0 = static_cast<int>(k.cam.cx - 0.3 * h);
      T.x1 = B.x1 = static_cast<int>(k.cam.cx + 0.3 * h);
      T.cx = B.cx = k.cam.cx;
      T.y0 = static_cast<int>(top - 0.05 * h);
      T.y1 = static_cast<int>(top + 0.15 * h);
      B.y1 = static_cast<int>(T.y0 + 0.85 * h);
      B.y0 = static_cast<int>(B.y1 - 0.1 * h);
      T.cy = 0.5 * (T.y0 + T.y1);
      B.cy = 0.5 * (B.y0 + B.y1);
      DetectorStages::Impl::ZoneEdges e;
      ASSERT_FALSE(im.zone_edges_fit(T, B, e).has_value()) << d << " gain " << gain;
      EXPECT_NEAR(e.v_rb, k.cam.cy + (s.top_colour - 0.5) * h, 0.8) << d << " gain " << gain;
      EXPECT_NEAR(e.v_bt, k.cam.cy + (0.5 - s.bottom_colour) * h, 0.8) << d << " gain " << gain;
      EXPECT_GT(e.contrast_top, 0.0);
      EXPECT_GT(e.contrast_bottom, 0.0);
      // Where there is no mark (the seed moved off it, onto the background), no extent.
      det::Blob T2 = T, B2 = B;
      T2.x0 = B2.x0 = 0;
      T2.x1 = B2.x1 = 12;
      T2.cx = B2.cx = 6;
      EXPECT_TRUE(im.zone_edges_fit(T2, B2, e).has_value()) << d;
      // Tints are not zones: the same mark faded to an eighth of its saturation (beige and
      // greyish blue, as on a striped poster) has no zone of either colour.
      cv::Mat faded = k.img.clone();
      for (int y = 0; y < faded.rows; ++y)
        for (int x = 0; x < faded.cols; ++x) {
          cv::Vec3b& q = faded.at<cv::Vec3b>(y, x);
          const double g = 0.114 * q[0] + 0.587 * q[1] + 0.299 * q[2];
          for (int c = 0; c < 3; ++c) q[c] = cv::saturate_cast<uchar>(0.875 * g + 0.125 * q[c]);
        }
      im.img = &faded;
      EXPECT_TRUE(im.zone_edges_fit(T, B, e).has_value()) << d << " gain " << gain;
      im.img = nullptr;
    }
}
