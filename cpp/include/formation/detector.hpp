#pragma once
//! @file detector.hpp
//! Finds identity marks (mark.hpp) in a raw BGR image and measures each: ID, distance,
//! bearing and azimuth (paper section IV, Fig. 5). Frames: CONVENTIONS.md, camera body
//! frame (x forward along the optical axis, y left, z up).

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "formation/camera.hpp"
#include "formation/mark.hpp"

namespace formation {

//! One mark found in a frame.
struct Detection {
  int id = -1;           //!< robot ID decoded from the rings (CRC checked)
  double distance = 0;   //!< [m] horizontal, camera optical centre to the mark axis
  double bearing = 0;    //!< [rad] direction of the mark axis in the camera frame, (-pi, pi]
  double azimuth = 0;    //!< [rad] direction of the camera seen from the mark's robot, [0, 2pi)
  cv::Rect box;          //!< [px] the mark's bounding box in the raw image
  double quality = 0;    //!< [0, 1] decoding margin x fit consistency; 1 is best
  //! [0, 1] how much better the azimuth fits than any azimuth 20 deg or more away (mean
  //! per edge measurement). Under 0.05 the azimuth may be another part of the pattern:
  //! far marks (beyond 3 m) only; use such reads for ID, distance and bearing.
  double azimuth_margin = 0;
};

//! Tuning. Each field's trade-off is documented in docs/mark.md ("Tuning").
struct DetectorConfig {
  //! Minimum saturation (max - min channel) of a colour-zone pixel [grey levels 0-255].
  //! Lower finds marks in dim light but lets more clutter through to the (cheap) checks.
  int min_chroma = 18;
  //! Minimum dominance of the zone's channel over the others, as a fraction of chroma.
  double min_dominance = 0.45;
  //! Smallest mark accepted, apparent height [px]. ~19 px is 5.5 m at f = 525 px.
  double min_height_px = 16.0;
  //! Minimum normalised margin between the best and second-best codeword [-].
  //! Higher rejects more far marks, lower risks a wrong ID.
  double min_id_margin = 0.12;
  //! Largest RMS misfit of the best codeword, relative to the ring contrast [-].
  double max_id_rms = 0.20;
  //! Smallest ring pitch [px] decoded at all (the coded mark's 0.61 / 13 x 0.2 m rings are 1.1 px at
  //! 4.5 m with f = 525 px; the other designs' 0.04 x 0.2 m at 3.8 m):
  //! below it the blur merges rings and a misread becomes likely.
  double min_ring_px = 1.1;
  //! Largest tolerated disagreement between the width and the height distances [-].
  //! Marks cut by the border or occluded fail this and are dropped.
  double max_width_mismatch = 0.12;
  //! Minimum fraction of usable columns in the azimuth fit [-].
  double min_azimuth_inliers = 0.5;

  //! Throws formation::Error naming the first field out of range: min_chroma in
  //! [0, 255], min_dominance and min_azimuth_inliers in [0, 1], min_id_margin >= 0, the
  //! other fields > 0 (all finite).
  void validate() const;
};

//! One detector holds one set of scratch buffers (sized in the constructor), so calls on
//! one detector must not overlap: use one detector per thread, or take turns (the Python
//! binding holds a per-detector lock across detect(), which runs without the GIL).
class MarkDetector {
 public:
  //! Validates all three (formation::Error) and sizes all buffers for camera.width x height.
  MarkDetector(const Camera& camera, const MarkSpec& spec, const DetectorConfig& config = {});
  ~MarkDetector();
  MarkDetector(MarkDetector&&) noexcept;
  MarkDetector& operator=(MarkDetector&&) noexcept;

  //! Detects marks in a BGR uint8 image (CV_8UC3, any size; continuous or not).
  //! Never throws on image content: a bad or empty frame gives no detections.
  //! Throws formation::Error only for a wrong type (not CV_8UC3).
  void detect(const cv::Mat& bgr, std::vector<Detection>& out);
  std::vector<Detection> detect(const cv::Mat& bgr);

  const Camera& camera() const noexcept;
  const MarkSpec& spec() const noexcept;
  const DetectorConfig& config() const noexcept;
  //! [s] time spent in the last detect() call, stages summed.
  double last_time() const noexcept;
  //! Candidates rejected per reason (the `reject(n)` calls in detector.cpp), since
  //! construction: a tuning aid.
  const std::array<int, 32>& reject_counts() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace formation
