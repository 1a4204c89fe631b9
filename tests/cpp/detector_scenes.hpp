#pragma once
// Synthesised frames for the detector's tests (header-only, test code).
#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>

#include "formation/camera.hpp"
#include "formation/mark.hpp"

namespace test_scenes {

// A flat-lit mark of the given ID as the camera sees it straight on: each image column
// samples the texture at the azimuth its ray meets the cylinder (level camera at the
// mark's mid-height, pinhole).
inline cv::Mat straight_on(const formation::Camera& c, const formation::MarkSpec& s, int id, double d) {
  const cv::Mat tex = formation::render_mark_texture(s, id);
  cv::Mat img(c.height, c.width, CV_8UC3, cv::Scalar(125, 130, 120));
  for (int u = 0; u < c.width; ++u) {
    const double x = (u - c.cx) / c.fx;  // ray (1, x) in (forward, right)
    const double b = -2 * d, a = 1 + x * x, cc = d * d - s.radius_m * s.radius_m;
    const double disc = b * b - 4 * a * cc;
    if (disc < 0) continue;
    const double t = (-b - std::sqrt(disc)) / (2 * a);
    const double px = t - d, py = t * x;  // from the axis: the camera is at azimuth 0
    double az = std::atan2(-py, px) + M_PI;
    az = std::fmod(az + 2 * M_PI, 2 * M_PI);
    const int tu = std::min(tex.cols - 1, static_cast<int>(az / (2 * M_PI) * tex.cols));
    for (int v = 0; v < c.height; ++v) {
      const double z = -(v - c.cy) / c.fy * t;  // height above the camera
      const double Y = 0.5 - z / s.height_m;      // fraction of the mark from its top
      if (Y < 0 || Y >= 1) continue;
      img.at<cv::Vec3b>(v, u) = tex.at<cv::Vec3b>(static_cast<int>(Y * tex.rows), tu);
    }
  }
  return img;
}

}  // namespace test_scenes
