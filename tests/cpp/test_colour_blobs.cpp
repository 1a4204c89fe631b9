// The detector's single-threaded kernels against references: the vectorised row
// classification (on planes, and straight from BGR rows where the CPU has AVX2) against
// the per-pixel rule, and the run-length labelling against OpenCV's
// connectedComponentsWithStats (SAUF, whose labels are in raster order too).
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "colour_blobs.hpp"

using formation::detail::BlobLabeller;
using formation::detail::BlobStats;
using formation::detail::classify_bgr_row;
using formation::detail::classify_row;

namespace {

// The rule as the detector wrote it before vectorising (ints, branches).
void classify_reference(const uint8_t* bgr, int n, int minc, int dom, uint8_t* mt, uint8_t* mb) {
  for (int x = 0; x < n; ++x, bgr += 6) {
    const int b = bgr[0], g = bgr[1], r = bgr[2];
    const int mx = std::max(b, std::max(g, r)), mn = std::min(b, std::min(g, r));
    const int chroma = mx - mn;
    uint8_t t = 0, u = 0;
    if (chroma >= minc && chroma * 2 >= mx) {
      if (r == mx) t = (r - std::max(g, b)) * 256 >= dom * chroma ? 255 : 0;
      else if (b == mx) u = (b - std::max(g, r)) * 256 >= dom * chroma ? 255 : 0;
    }
    mt[x] = t;
    mb[x] = u;
  }
}

// classify_pixel evaluated at compile time, where undefined behaviour does not compile:
// every pixel whose red is below max(g, b) used to shift a negative int left.
constexpr int classified(uint8_t b, uint8_t g, uint8_t r) {
  uint8_t t = 0, u = 0;
  formation::detail::classify_pixel(b, g, r, 18, 115, &t, &u);
  return (t ? 1 : 0) | (u ? 2 : 0);
}
static_assert(classified(40, 40, 210) == 1, "a red pixel is top colour");
static_assert(classified(170, 60, 20) == 2, "a blue pixel is bottom colour");
static_assert(classified(90, 90, 90) == 0 && classified(0, 255, 0) == 0, "grey and green are neither");

}  // namespace

TEST(ClassifyRow, MatchesThePerPixelRule) {
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> byte(0, 255), small(0, 40);
  for (int trial = 0; trial < 200; ++trial) {
    const int W = 2 + 2 * (trial % 97);  // odd tails of the vector loop too
    const int n = W / 2;
    cv::Mat row(1, W, CV_8UC3);
    for (int i = 0; i < 3 * W; ++i) {
      // Saturated colours, greys, ties between channels (r == b == max) and extremes.
      const int k = trial % 4;
      row.data[i] = static_cast<uint8_t>(k == 0 ? byte(rng) : k == 1 ? 200 + small(rng) : k == 2 ? (i % 3 == 1 ? small(rng) : 180) : (byte(rng) & 0xE0));
    }
    cv::Mat planes[3];
    cv::split(row, planes);
    const int minc = (trial * 7) % 257, dom = (trial * 13) % 257;
    std::vector<uint8_t> mt(n), mb(n), rt(n), rb(n);
    classify_row(planes[0].ptr<uint8_t>(0), planes[1].ptr<uint8_t>(0), planes[2].ptr<uint8_t>(0), mt.data(), mb.data(), n,
                 static_cast<uint16_t>(minc), static_cast<uint16_t>(dom));
    classify_reference(row.ptr<uint8_t>(0), n, minc, dom, rt.data(), rb.data());
    ASSERT_EQ(mt, rt) << "trial " << trial << " minc " << minc << " dom " << dom;
    ASSERT_EQ(mb, rb) << "trial " << trial << " minc " << minc << " dom " << dom;
    // The kernel straight from the interleaved row, where this CPU has one.
    std::fill(mt.begin(), mt.end(), 7);
    std::fill(mb.begin(), mb.end(), 7);
    if (classify_bgr_row(row.ptr<uint8_t>(0), mt.data(), mb.data(), n, static_cast<uint16_t>(minc),
                         static_cast<uint16_t>(dom))) {
      ASSERT_EQ(mt, rt) << "bgr trial " << trial << " minc " << minc << " dom " << dom;
      ASSERT_EQ(mb, rb) << "bgr trial " << trial << " minc " << minc << " dom " << dom;
    }
  }
}

// Every byte triple the rule can see, through both paths: 2^24 pixels in rows of 4096.
TEST(ClassifyRow, BgrKernelMatchesOnEveryColour) {
  const int n = 2048;
  cv::Mat row(1, 2 * n, CV_8UC3, cv::Scalar(0, 0, 0));
  std::vector<uint8_t> mt(n), mb(n), rt(n), rb(n);
  uint8_t probe_t, probe_b;
  if (!classify_bgr_row(row.ptr<uint8_t>(0), &probe_t, &probe_b, 0, 40, 60)) GTEST_SKIP() << "no BGR kernel on this CPU";
  for (const auto& [minc, dom] : {std::pair<int, int>{40, 64}, {0, 0}, {256, 256}, {1, 255}}) {
    for (int base = 0; base < (1 << 24); base += n) {
      for (int i = 0; i < n; ++i) {
        const int c = base + i;
        uint8_t* px = row.ptr<uint8_t>(0) + 6 * i;
        px[0] = static_cast<uint8_t>(c), px[1] = static_cast<uint8_t>(c >> 8), px[2] = static_cast<uint8_t>(c >> 16);
      }
      classify_bgr_row(row.ptr<uint8_t>(0), mt.data(), mb.data(), n, static_cast<uint16_t>(minc), static_cast<uint16_t>(dom));
      classify_reference(row.ptr<uint8_t>(0), n, minc, dom, rt.data(), rb.data());
      ASSERT_EQ(mt, rt) << "colours from " << base << " minc " << minc << " dom " << dom;
      ASSERT_EQ(mb, rb) << "colours from " << base << " minc " << minc << " dom " << dom;
    }
  }
}

TEST(BlobLabeller, MatchesOpenCvOnRandomMasks) {
  std::mt19937 rng(11);
  BlobLabeller lab;
  std::vector<BlobStats> out;
  cv::Mat labels, stats, centroids;
  for (int trial = 0; trial < 60; ++trial) {
    const int H = 1 + trial % 37, W = 1 + (trial * 5) % 53;
    cv::Mat mask = cv::Mat::zeros(H, W, CV_8U);
    // Sparse specks, dense noise (many merges: U and spiral shapes) and rectangles.
    std::uniform_real_distribution<double> u01(0, 1);
    const double p = trial % 3 == 0 ? 0.08 : trial % 3 == 1 ? 0.55 : 0.0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) mask.at<uint8_t>(y, x) = u01(rng) < p ? 255 : 0;
    if (trial % 3 == 2)
      for (int k = 0; k < 6; ++k) {
        const int x0 = static_cast<int>(u01(rng) * W), y0 = static_cast<int>(u01(rng) * H);
        cv::rectangle(mask, cv::Rect(x0, y0, 1 + static_cast<int>(u01(rng) * 12), 1 + static_cast<int>(u01(rng) * 6)), 255, cv::FILLED);
      }
    lab.label(mask, out);
    const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S, cv::CCL_SAUF);
    ASSERT_EQ(static_cast<int>(out.size()), n - 1) << "trial " << trial;
    for (int i = 1; i < n; ++i) {
      const int* s = stats.ptr<int>(i);
      const BlobStats& b = out[i - 1];
      ASSERT_EQ(b.x0, s[cv::CC_STAT_LEFT]) << "trial " << trial << " blob " << i;
      ASSERT_EQ(b.y0, s[cv::CC_STAT_TOP]);
      ASSERT_EQ(b.x1 - b.x0, s[cv::CC_STAT_WIDTH]);
      ASSERT_EQ(b.y1 - b.y0, s[cv::CC_STAT_HEIGHT]);
      ASSERT_EQ(b.area, s[cv::CC_STAT_AREA]);
      ASSERT_NEAR(b.cx, centroids.at<double>(i, 0), 1e-9);
      ASSERT_NEAR(b.cy, centroids.at<double>(i, 1), 1e-9);
    }
  }
}

TEST(BlobLabeller, DiagonalTouchIsConnectedAndEmptyMaskHasNone) {
  BlobLabeller lab;
  std::vector<BlobStats> out;
  cv::Mat mask = cv::Mat::zeros(4, 20, CV_8U);
  lab.label(mask, out);
  EXPECT_TRUE(out.empty());
  mask.at<uint8_t>(0, 9) = mask.at<uint8_t>(1, 10) = mask.at<uint8_t>(2, 9) = 255;  // a zigzag
  mask.at<uint8_t>(3, 19) = 255;                                                    // a lone pixel
  lab.label(mask, out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].area, 3);
  EXPECT_EQ(out[0].x0, 9);
  EXPECT_EQ(out[0].x1, 11);
  EXPECT_EQ(out[0].y1, 3);
  EXPECT_EQ(out[1].area, 1);
  EXPECT_DOUBLE_EQ(out[1].cx, 19.0);
}
