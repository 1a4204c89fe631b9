// Fuzz target: a mark sidecar JSON (formation::MarkSpec::from_json), read from an
// in-memory file. Contract: any bytes give a valid MarkSpec or a formation::Error naming
// the file and key; any other exception is a defect. A spec that loads must build a
// MarkDetector (what a follower does at start) and read a frame without throwing.
#include <cstdint>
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
constexpr std::size_t kMaxInput = 64 * 1024;  // [B] real sidecars are under 1 kB

formation::Camera small_camera() {
  formation::Camera c;
  c.fx = c.fy = 131.25;  // [px] the 640 x 480, f = 525 px camera at a quarter of the size
  c.cx = 79.5;
  c.cy = 59.5;
  c.width = 160;
  c.height = 120;
  return c;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size > kMaxInput) return -1;
  static fuzz::MemFile file("mark_sidecar");
  const std::string& path = file.write(data, size);
  formation::MarkSpec spec;
  try {
    spec = formation::MarkSpec::from_json(path);
  } catch (const formation::Error&) {
    return 0;
  } catch (const std::exception& e) {
    fuzz::fail("mark_sidecar", std::string("from_json threw a non-formation::Error: ") + e.what());
  }
  try {
    spec.validate();
    static const formation::Camera cam = small_camera();
    formation::MarkDetector det(cam, spec);
    std::vector<formation::Detection> out;
    cv::Mat frame(cam.height, cam.width, CV_8UC3, cv::Scalar(0, 0, 0));
    // The spec's top colour over its bottom colour: the colour zones that seed a candidate,
    // so the detector goes on to use the spec's layout.
    frame(cv::Rect(70, 20, 20, 30)).setTo(cv::Scalar(spec.top_bgr[0], spec.top_bgr[1], spec.top_bgr[2]));
    frame(cv::Rect(70, 70, 20, 30)).setTo(cv::Scalar(spec.bottom_bgr[0], spec.bottom_bgr[1], spec.bottom_bgr[2]));
    det.detect(frame, out);
  } catch (const std::exception& e) {
    fuzz::fail("mark_sidecar", std::string("a loaded spec does not build a detector: ") + e.what());
  }
  return 0;
}
