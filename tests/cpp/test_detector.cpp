// Detector robustness: bad frames never crash and give nothing; a synthetic mark pasted
// as a flat-lit cylinder is found with its ID.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <opencv2/imgproc.hpp>

#include "formation/detector.hpp"
#include "formation/types.hpp"

using namespace formation;

namespace {
// Renders a mark (level camera, pinhole) by projecting every pixel ray onto the cylinder.
cv::Mat render(const Camera& c, const MarkSpec& s, int id, double d, double bearing, double azimuth) {
  const cv::Mat tex = render_mark_texture(s, id);
  cv::Mat img(c.height, c.width, CV_8UC3, cv::Scalar(120, 130, 125));
  const double Ax = d * std::cos(bearing), Ay = d * std::sin(bearing);  // forward, left
  const double cam_h = s.base_height_m + 0.5 * s.height_m + 0.03;
  // Robot heading so that the camera is seen at `azimuth`.
  const double to_cam = std::atan2(-Ay, -Ax);
  const double theta = to_cam - azimuth;
  for (int v = 0; v < c.height; ++v)
    for (int u = 0; u < c.width; ++u) {
      double acc[3] = {0, 0, 0};
      int hits = 0;
      for (int sy = 0; sy < 3; ++sy)
        for (int sx = 0; sx < 3; ++sx) {
          const double x = (u + (sx - 1) / 3.0 - c.cx) / c.fx, y = (v + (sy - 1) / 3.0 - c.cy) / c.fy;
          // Ray (forward 1, left -x, up -y).
          const double dx = 1, dy = -x;
          const double b = -2 * (Ax * dx + Ay * dy), a = dx * dx + dy * dy;
          const double cc = Ax * Ax + Ay * Ay - s.radius_m * s.radius_m;
          const double disc = b * b - 4 * a * cc;
          if (disc < 0) continue;
          const double t = (-b - std::sqrt(disc)) / (2 * a);
          const double z = cam_h - y * t;
          if (z < s.base_height_m || z > s.base_height_m + s.height_m) continue;
          const double px = t * dx - Ax, py = t * dy - Ay;
          double az = std::atan2(py, px) - theta;
          az = std::fmod(az, 2 * M_PI);
          if (az < 0) az += 2 * M_PI;
          const int tu = std::min(tex.cols - 1, static_cast<int>(az / (2 * M_PI) * tex.cols));
          const int tv = std::min(tex.rows - 1, static_cast<int>((s.base_height_m + s.height_m - z) / s.height_m * tex.rows));
          const cv::Vec3b p = tex.at<cv::Vec3b>(tv, tu);
          for (int k = 0; k < 3; ++k) acc[k] += p[k];
          ++hits;
        }
      if (hits) {
        cv::Vec3b& q = img.at<cv::Vec3b>(v, u);
        for (int k = 0; k < 3; ++k) q[k] = cv::saturate_cast<uint8_t>((acc[k] + (9 - hits) * q[k]) / 9.0 * 0.9);
      }
    }
  cv::GaussianBlur(img, img, cv::Size(0, 0), 0.6);
  return img;
}
}  // namespace

TEST(Detector, FindsARenderedMark) {
  Camera c;
  MarkSpec s;
  MarkDetector det(c, s);
  for (double az : {0.3, 2.0, 4.5}) {
    const cv::Mat img = render(c, s, 77, 1.8, 0.1, az);
    const auto out = det.detect(img);
    ASSERT_EQ(out.size(), 1u) << az;
    EXPECT_EQ(out[0].id, 77);
    EXPECT_NEAR(out[0].distance, 1.8, 0.018);
    EXPECT_NEAR(out[0].bearing, 0.1, 0.1 * M_PI / 180 * 2);
    double e = std::remainder(out[0].azimuth - az, 2 * M_PI);
    EXPECT_LT(std::abs(e), 3 * M_PI / 180) << az;
  }
}

TEST(Detector, MarkCutByTheBorderIsNotReported) {
  Camera c;
  MarkSpec s;
  MarkDetector det(c, s);
  // Bearing at the edge of the field of view: half the mark is outside the frame.
  const double edge = std::atan(c.cx / c.fx);
  const cv::Mat img = render(c, s, 12, 1.5, edge, 1.0);
  for (const auto& d : det.detect(img)) EXPECT_EQ(d.id, 12);  // never a wrong one
  const cv::Mat half = img(cv::Rect(0, 0, 330, 480)).clone();
  EXPECT_NO_THROW(det.detect(half));
}

TEST(Detector, BadFramesGiveNothing) {
  Camera c;
  MarkSpec s;
  MarkDetector det(c, s);
  EXPECT_TRUE(det.detect(cv::Mat()).empty());
  EXPECT_TRUE(det.detect(cv::Mat(1, 1, CV_8UC3, cv::Scalar(0, 0, 255))).empty());
  EXPECT_TRUE(det.detect(cv::Mat(480, 640, CV_8UC3, cv::Scalar(0, 0, 255))).empty());
  EXPECT_TRUE(det.detect(cv::Mat(480, 640, CV_8UC3, cv::Scalar(255, 0, 0))).empty());
  EXPECT_THROW(det.detect(cv::Mat(48, 64, CV_8UC1)), Error);
}

TEST(Detector, FuzzRandomImagesAndSizes) {
  Camera c;
  MarkSpec s;
  MarkDetector det(c, s);
  std::mt19937 rng(7);
  for (int i = 0; i < 60; ++i) {
    const int h = 1 + rng() % 700, w = 1 + rng() % 900;
    cv::Mat img(h, w, CV_8UC3);
    if (i % 3 == 0) {
      cv::randu(img, 0, 256);
    } else if (i % 3 == 1) {  // colour blocks in the bands' colours
      img.setTo(cv::Scalar(rng() % 256, rng() % 256, rng() % 256));
      for (int k = 0; k < 20; ++k) {
        const cv::Rect r(rng() % w, rng() % h, 1 + rng() % 80, 1 + rng() % 30);
        cv::Scalar col = k % 2 ? cv::Scalar(40, 40, 210) : cv::Scalar(170, 60, 20);
        if (k % 5 == 0) col = cv::Scalar(0, 0, 0);
        cv::rectangle(img, r, col, cv::FILLED);
      }
    } else {  // stripes
      for (int y = 0; y < h; ++y) img.row(y).setTo((y / (1 + rng() % 4)) % 2 ? cv::Scalar(250, 250, 250) : cv::Scalar(10, 10, 10));
    }
    EXPECT_NO_THROW({
      const auto out = det.detect(img);
      EXPECT_TRUE(out.empty()) << "frame " << i;
    });
  }
}
