// Fuzz target: what a camera hands the detector. Input: byte 0 picks one of two fixed
// cameras (pinhole and level; barrel distortion and pitched 10 deg down), bytes 1-2 the
// frame's width and height (1..192 x 1..144 px, so frames of another size than the
// calibration are covered too), the rest are BGR pixels row by row (tiled when short).
// Contract (detector.hpp): a frame never makes detect() throw or crash; every detection
// has a valid ID, finite positive distance, bearing in (-pi, pi], azimuth in [0, 2 pi),
// quality and azimuth margin in [0, 1], and a box inside the frame.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "formation/camera.hpp"
#include "formation/detector.hpp"
#include "formation/mark.hpp"
#include "formation/types.hpp"
#include "fuzz_common.hpp"

namespace {

constexpr int kMaxWidth = 192, kMaxHeight = 144;  // [px]
constexpr double kPi = 3.14159265358979323846;

formation::Camera camera(bool distorted) {
  formation::Camera c;
  c.fx = c.fy = 131.25;  // [px] the f = 525 px, 640 x 480 camera at a quarter of the size
  c.cx = 79.5;
  c.cy = 59.5;
  c.width = 160;
  c.height = 120;
  if (distorted) {
    c.dist = {-0.25, 0.08, 0.001, -0.001, 0.0};
    c.pitch = 10.0 * kPi / 180.0;
  }
  return c;
}

void check(const formation::Detection& d, const cv::Mat& img) {
  auto bad = [&](const char* what) {
    fuzz::fail("detector_image", std::string("detection breaks the contract: ") + what +
                                     " (id " + std::to_string(d.id) + ", d " + std::to_string(d.distance) +
                                     ", bearing " + std::to_string(d.bearing) + ", azimuth " +
                                     std::to_string(d.azimuth) + ")");
  };
  if (d.id < 0 || d.id > formation::MarkSpec::kMaxId) bad("id out of range");
  if (!(std::isfinite(d.distance) && d.distance > 0)) bad("distance not finite and positive");
  if (!(d.bearing > -kPi && d.bearing <= kPi)) bad("bearing outside (-pi, pi]");
  if (!(d.azimuth >= 0 && d.azimuth < 2 * kPi)) bad("azimuth outside [0, 2 pi)");
  if (!(d.quality >= 0 && d.quality <= 1)) bad("quality outside [0, 1]");
  if (!(d.azimuth_margin >= 0 && d.azimuth_margin <= 1)) bad("azimuth margin outside [0, 1]");
  const cv::Rect frame(0, 0, img.cols, img.rows);
  if (d.box.width <= 0 || d.box.height <= 0 || (d.box & frame) != d.box) bad("box not inside the frame");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 3) return 0;
  static formation::MarkDetector pinhole(camera(false), formation::MarkSpec{});
  static formation::MarkDetector distorted(camera(true), formation::MarkSpec{});
  formation::MarkDetector& det = (data[0] & 1) ? distorted : pinhole;
  const int w = 1 + data[1] % kMaxWidth, h = 1 + data[2] % kMaxHeight;
  const uint8_t* px = data + 3;
  const std::size_t n = size - 3;
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(0, 0, 0));
  if (n > 0) {
    const std::size_t total = img.total() * 3;
    for (std::size_t i = 0; i < total; i += n) std::memcpy(img.data + i, px, std::min(n, total - i));
  }
  std::vector<formation::Detection> out;
  try {
    det.detect(img, out);
  } catch (const std::exception& e) {
    fuzz::fail("detector_image", std::string("detect() threw on image content: ") + e.what());
  }
  for (const auto& d : out) check(d, img);
  return 0;
}
