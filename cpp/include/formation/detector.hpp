#pragma once
//! @file detector.hpp
//! Finds identity marks (mark.hpp) in a raw BGR image and measures each: ID, distance,
//! bearing and azimuth (paper section IV, Fig. 5). Frames: docs/conventions.md, camera
//! body frame (x forward along the optical axis, y left, z up). The stages, their files
//! and the parameters are described in docs/mark.md.

#include <array>
#include <cstdint>
#include <memory>
#include <string>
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

//! The detector's public parameters. Each field's trade-off is in docs/mark.md
//! ("Parameters"); every other constant is in cpp/src/detector/constants.hpp.
struct DetectorParameters {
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
  //! Smallest ring pitch [px] decoded at all: below it the blur merges rings and a
  //! misread becomes likely (the coded mark's rings are 1.1 px at 4.5 m with f = 525 px).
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
  //! The fields as YAML (one `name: value` line each, OpenCV FileStorage syntax).
  std::string to_yaml() const;
  //! Parameters from YAML text: fields left out keep their defaults; an unknown key or a
  //! value out of range throws formation::Error naming it.
  static DetectorParameters from_yaml(const std::string& text);
  //! The field names, in declaration order (for bindings and serialisation).
  static const std::vector<std::string>& field_names();
};

//! Why a candidate was turned down: one value per test of the pipeline (docs/mark.md,
//! "Rejections"). Counted per reason since construction (MarkDetector::reject_counts).
enum class Rejection : int {
  SeedAtBorder,         //!< extent: the seed's central column is at the image border
  SeedTooShort,         //!< extent: the seed's column window is under 8 rows
  NoTopZone,            //!< extent: no top-colour plateau in the seed's column
  NoTopEdge,            //!< extent: the top zone has no lower edge
  NoBottomZone,         //!< extent: no bottom-colour plateau below the top zone
  NoBottomEdge,         //!< extent: the bottom zone has no upper edge
  EdgesOutOfOrder,      //!< extent: the bottom zone's edge is not below the top zone's
  RepeatedExtent,       //!< extent: the same extent failed already in this frame
  TooSmall,             //!< extent: under min_height_px, rings under min_ring_px, or too near
  SilhouetteWidth,      //!< silhouette: implausible angular width
  CutByBorder,          //!< silhouette: a limb or an end of the mark at the image border
  NarrowFace,           //!< columns: too little of the cylinder faces the camera
  FewColumns,           //!< columns: too few columns with both colour edges
  LowContrast,          //!< ring code: too few columns with ring contrast
  NoRegistration,       //!< ring code: no registration samples the rings inside the image
  CodeUnread,           //!< ring code: no codeword fits clearly (margin, rms)
  ColouredWhite,        //!< ring code: the white rings are coloured: not the print
  WhiteLevels,          //!< ring code: the white and black rings' levels do not fit the print
  LeftHalfDisagrees,    //!< ring code: the left half of the face decodes another ID
  RightHalfDisagrees,   //!< ring code: the right half of the face decodes another ID
  FewRangeColumns,      //!< range: under 3 columns give a distance
  LumaLimbsContradict,  //!< luma limbs: the pair contradicts the rings' distance
  SecondPassContradicts,//!< luma limbs: a second pass's limbs contradict its trusted side
  FarLimbsWide,         //!< luma limbs: a far mark's limbs are wide of its colour limbs
  NoSilhouette,         //!< luma limbs: no limb found for a seed that has no silhouette
  OuterColumnsMissed,   //!< luma limbs: the outer columns missed the mark on one side
  RangeUnsound,         //!< range: width and height distances disagree, no pass holds
  FewAzimuthColumns,    //!< azimuth: too few columns with zone edges
  AzimuthInliers,       //!< azimuth: under min_azimuth_inliers of the edges fit
  EmptyBox,             //!< output: the mark's image box is empty
  kCount
};
constexpr int kRejectionCount = static_cast<int>(Rejection::kCount);
//! The enumerator's name, e.g. "CodeUnread".
const char* to_string(Rejection r);

//! Candidates rejected per reason, since the detector was constructed.
struct RejectionCounts {
  std::array<int, kRejectionCount> n{};
  int operator[](Rejection r) const { return n[static_cast<int>(r)]; }
  int& operator[](Rejection r) { return n[static_cast<int>(r)]; }
  int total() const;
};

//! The stages of one detect() call (docs/mark.md names each stage's file).
enum class Stage : int {
  ColourZones,   //!< per-pixel colour classification (every other column)
  Blobs,         //!< connected components of both colour masks
  Seeds,         //!< pairing zones into candidates (pairs, lone zones, merged zones)
  Extent,        //!< the mark's vertical extent along the seed's central column
  Silhouette,    //!< the limbs in the colour zones' rows
  Columns,       //!< sampling vertical lines of the cylinder
  RingCode,      //!< registration and codeword decoding
  Range,         //!< distance from the columns' heights
  LumaLimbs,     //!< the limbs from the end of the ring pattern, second passes
  Azimuth,       //!< the zones' edge fractions fitted over the azimuth
  Suppression,   //!< one detection per mark
  kCount
};
constexpr int kStageCount = static_cast<int>(Stage::kCount);
//! The enumerator's name in snake case, e.g. "ring_code".
const char* to_string(Stage s);

//! A debug sink: per-stage text and images of every detect() call. Off by default (no
//! sink set: nothing is formatted). Calls come from the thread that runs detect().
class DetectorDebug {
 public:
  virtual ~DetectorDebug() = default;
  //! Called at the start of each detect() call, with its number (0, 1, ...).
  virtual void begin_frame(long frame) { (void)frame; }
  //! One line of text of stage `stage` (no trailing newline).
  virtual void text(Stage stage, const std::string& line) = 0;
  //! An image of stage `stage` (CV_8UC1 or CV_8UC3), named within the frame.
  virtual void image(Stage stage, const std::string& name, const cv::Mat& img) { (void)stage, (void)name, (void)img; }
};
//! A sink that writes DIR/frame_NNNNNN.txt (one `stage: text` line each) and
//! DIR/frame_NNNNNN_<stage>_<name>.pgm (masks, 0 / 1 as black / white) or .ppm (colour).
//! Throws formation::Error if DIR cannot be created.
std::shared_ptr<DetectorDebug> debug_to_directory(const std::string& dir);
//! A sink that prints `stage: text` lines to stderr (what FORMATION_MARK_DEBUG=1 sets).
std::shared_ptr<DetectorDebug> debug_to_stderr();

//! One detector holds one set of scratch buffers (sized in the constructor), so calls on
//! one detector must not overlap: use one detector per thread, or take turns (the Python
//! binding holds a per-detector lock across detect(), which runs without the GIL).
class MarkDetector {
 public:
  //! Validates all three (formation::Error) and sizes all buffers for camera.width x height.
  MarkDetector(const Camera& camera, const MarkSpec& spec, const DetectorParameters& parameters = {});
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
  const DetectorParameters& parameters() const noexcept;
  //! [s] time spent in the last detect() call, stages summed.
  double last_time() const noexcept;
  //! [s] time of each stage in the last detect() call (exclusive: they sum to about
  //! last_time()), indexed by Stage.
  const std::array<double, kStageCount>& last_stage_times() const noexcept;
  //! Candidates rejected per reason since construction: a tuning aid.
  const RejectionCounts& reject_counts() const noexcept;
  //! Sets (or with nullptr clears) the debug sink. Not while detect() runs.
  void set_debug(std::shared_ptr<DetectorDebug> sink);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  friend struct DetectorStages;  // the per-stage unit tests (tests/cpp/test_detector_stages.cpp)
};

}  // namespace formation
