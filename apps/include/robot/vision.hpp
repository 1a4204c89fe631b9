#pragma once
//! @file vision.hpp
//! The camera stage of the loop: frame sources (a V4L2 device read by its own thread so
//! that the loop always gets the newest frame, a video file, or an image sequence that
//! advances one image per period) and the mark finder, behind small interfaces.

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include <formation/types.hpp>

#include "robot/config.hpp"

namespace robot {

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  //! The newest frame into `out` (reused buffer). False if none is available right now.
  virtual bool grab(cv::Mat& out) = 0;
  virtual std::string describe() const = 0;
};

//! Opens cam.source: /dev/videoN (threaded capture), an image pattern with a printf
//! field (`frames/img_%04d.png`) or a glob (`frames/*.png`, sorted), or a video file.
//! Throws ConfigError (key cameras[i].source) if it cannot.
std::unique_ptr<FrameSource> open_frame_source(const CameraConfig& cam, int index);

//! What --check can know of cam.source without opening a device: a /dev/video path exists
//! and is a character device, an image pattern matches at least one regular file, and
//! anything else is a regular file that OpenCV opens as a video. Throws ConfigError (key
//! cameras[i].source).
void check_frame_source(const CameraConfig& cam, int index);

//! A mark seen by one camera, in that camera's body frame (CONVENTIONS.md).
struct MarkObservation {
  int camera = 0;        //!< index in cfg.cameras
  int id = -1;           //!< decoded robot ID
  double distance = 0;   //!< [m]
  double bearing = 0;    //!< [rad] (-pi, pi]
  double azimuth = 0;    //!< [rad] [0, 2pi)
  double quality = 0;    //!< [0, 1]
  double azimuth_margin = 1;  //!< [0, 1] formation::Detection::azimuth_margin
};

class MarkFinder {
 public:
  virtual ~MarkFinder() = default;
  //! Appends the marks found in `bgr` to `out` (camera index filled by the caller).
  virtual void find(const cv::Mat& bgr, std::vector<MarkObservation>& out) = 0;
  //! [px] the image size of the calibration (frames of another size measure wrongly).
  virtual cv::Size calibrated_size() const = 0;
};

//! The project's MarkDetector for one camera. Throws ConfigError naming `key_prefix`.camera_info
//! or follower.mark_spec when a file does not load. `pitch` [rad] (the mount's pitch_deg),
//! when set, is the camera's pitch; `key_prefix`.mount.pitch_deg is the error when the
//! camera_info file sets a different one.
std::unique_ptr<MarkFinder> make_mark_finder(const std::string& camera_info,
                                             const std::string& mark_spec,
                                             const std::string& key_prefix,
                                             std::optional<double> pitch = std::nullopt);

//! The leader's pose in the robot's body frame from one observation and the camera's
//! mounting: compose(mount, relative_pose_from_mark(d, beta, alpha)).
formation::Pose2 leader_in_robot(const MarkObservation& obs, const Mount& mount) noexcept;

}  // namespace robot
