// Runs the mark detector over a few images a given number of times, and nothing else: a
// fixed workload for counting instructions under an emulator (tools/arm64_insn_count.py),
// where timings mean nothing. The images are decoded before the first pass, so a run with
// REPEATS = 0 is the set-up to subtract.
// Usage: detector_frames CAMERA.yaml MARK.json REPEATS IMAGE...
// Prints the kernel variants that ran, the frames detected and the marks found, then each
// read of the last pass in full precision (to compare builds: aarch64 against x86-64).
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "formation/detector.hpp"
#include "formation/kernels.hpp"

using namespace formation;

int main(int argc, char** argv) {
  if (argc < 5) {
    std::fprintf(stderr, "usage: detector_frames CAMERA.yaml MARK.json REPEATS IMAGE...\n");
    return 2;
  }
  const int repeats = std::atoi(argv[3]);
  std::vector<cv::Mat> images;
  for (int i = 4; i < argc; ++i) {
    images.push_back(cv::imread(argv[i], cv::IMREAD_COLOR));
    if (images.back().empty()) {
      std::fprintf(stderr, "detector_frames: %s: not an image OpenCV can decode\n", argv[i]);
      return 2;
    }
  }
  MarkDetector detector(Camera::from_yaml(argv[1]), MarkSpec::from_json(argv[2]));
  std::vector<Detection> found;
  std::vector<std::vector<Detection>> last(images.size());
  long marks = 0;
  for (int r = 0; r < repeats; ++r)
    for (size_t i = 0; i < images.size(); ++i) {
      detector.detect(images[i], found);
      marks += static_cast<long>(found.size());
      if (r == repeats - 1) last[i] = found;
    }
  std::printf("kernels %s; frames %d marks %ld\n", kernel_variants_line().c_str(),
              repeats * static_cast<int>(images.size()), marks);
  for (size_t i = 0; i < last.size(); ++i)
    for (const Detection& d : last[i])
      std::printf("%s: id %d distance %.17g bearing %.17g azimuth %.17g quality %.17g\n",
                  argv[4 + i], d.id, d.distance, d.bearing, d.azimuth, d.quality);
  return 0;
}
