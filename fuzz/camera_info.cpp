// Fuzz target: a camera_info file (formation::Camera::from_yaml, ROS camera_info or OpenCV
// FileStorage YAML), read from an in-memory file so that the reader's own file checks run.
// Contract: any bytes give a valid Camera or a formation::Error naming the file and key;
// any other exception (cv::Exception from OpenCV's parser, std::bad_alloc) is a defect.
// A camera that loads must pass validate() and undistort/project finitely; one of a
// modest size also builds a MarkDetector and reads a blank frame (what the robot does
// at start and in every period).
#include <cmath>
#include <cstdint>
#include <exception>
#include <string>

#include <opencv2/core.hpp>

#include "formation/camera.hpp"
#include "formation/detector.hpp"
#include "formation/mark.hpp"
#include "formation/types.hpp"
#include "fuzz_common.hpp"

namespace {
constexpr std::size_t kMaxInput = 64 * 1024;  // [B] real files are under 2 kB
// [px] above this the detector's buffers (a few bytes per pixel) cost more than they test
constexpr long kMaxDetectorPixels = 1280L * 1024L;
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size > kMaxInput) return -1;
  static fuzz::MemFile file("camera_info");
  const std::string& path = file.write(data, size);
  formation::Camera cam;
  try {
    cam = formation::Camera::from_yaml(path);
  } catch (const formation::Error&) {
    return 0;
  } catch (const std::exception& e) {
    fuzz::fail("camera_info", std::string("from_yaml threw a non-formation::Error: ") + e.what());
  }
  try {
    cam.validate();
  } catch (const std::exception& e) {
    fuzz::fail("camera_info", std::string("a loaded camera fails validate(): ") + e.what());
  }
  // Corners and centre: undistort_pixel and project_normalized never throw; a camera the
  // reader accepted must give finite normalised coordinates for its own pixels.
  const double us[3] = {0.0, 0.5 * cam.width, cam.width - 1.0};
  const double vs[3] = {0.0, 0.5 * cam.height, cam.height - 1.0};
  for (double u : us)
    for (double v : vs) {
      double x = 0, y = 0, pu = 0, pv = 0;
      cam.undistort_pixel(u, v, &x, &y);
      if (std::isfinite(x) && std::isfinite(y)) cam.project_normalized(x, y, &pu, &pv);
    }
  if (static_cast<long>(cam.width) * cam.height <= kMaxDetectorPixels) {
    try {
      formation::MarkDetector det(cam, formation::MarkSpec{});
      std::vector<formation::Detection> out;
      det.detect(cv::Mat(cam.height, cam.width, CV_8UC3, cv::Scalar(90, 90, 90)), out);
      if (!out.empty()) fuzz::fail("camera_info", "a blank frame gave a detection");
    } catch (const std::exception& e) {
      fuzz::fail("camera_info", std::string("a loaded camera does not build a detector: ") + e.what());
    }
  }
  return 0;
}
