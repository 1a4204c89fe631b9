#include "robot/vision.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <sstream>
#include <thread>

#include <glob.h>
#include <sys/stat.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#ifdef FORMATION_ROBOT_HAS_DETECTOR
#include <formation/detector.hpp>
#endif
#include <formation/geometry.hpp>

namespace robot {

namespace {

//! One image per grab, in order; the last image is held once the sequence ends (a camera
//! that keeps showing the same scene).
class ImageSequence final : public FrameSource {
 public:
  explicit ImageSequence(std::vector<std::string> files) : files_(std::move(files)) {}
  bool grab(cv::Mat& out) override {
    if (files_.empty()) return false;
    const std::string& f = files_[std::min(next_, files_.size() - 1)];
    if (next_ < files_.size()) ++next_;
    out = cv::imread(f, cv::IMREAD_COLOR);
    return !out.empty();
  }
  std::string describe() const override {
    return "image sequence of " + std::to_string(files_.size()) + " (" + files_.front() + " ...)";
  }

 private:
  std::vector<std::string> files_;
  std::size_t next_ = 0;
};

class VideoFile final : public FrameSource {
 public:
  explicit VideoFile(const std::string& path) : path_(path), cap_(path) {}
  bool ok() const { return cap_.isOpened(); }
  bool grab(cv::Mat& out) override {
    if (!ended_ && cap_.read(next_) && !next_.empty()) {
      std::swap(frame_, next_);
    } else {
      ended_ = true;  // read() empties its output at the end: keep the last frame apart
    }
    if (frame_.empty()) return false;
    frame_.copyTo(out);  // at the end of the file the last frame is held
    return true;
  }
  std::string describe() const override { return "video file " + path_; }

 private:
  std::string path_;
  cv::VideoCapture cap_;
  cv::Mat frame_, next_;
  bool ended_ = false;
};

//! A live camera: a thread reads frames as fast as the device delivers them; grab() takes
//! the newest one (the loop never works on a frame queued in the driver's buffers).
class LiveCamera final : public FrameSource {
 public:
  LiveCamera(const std::string& dev, int width, int height) : dev_(dev) {
    cap_.open(dev, cv::CAP_V4L2);
    if (!cap_.isOpened()) return;
    if (width > 0) cap_.set(cv::CAP_PROP_FRAME_WIDTH, width);
    if (height > 0) cap_.set(cv::CAP_PROP_FRAME_HEIGHT, height);
    cap_.set(cv::CAP_PROP_BUFFERSIZE, 1);
    thread_ = std::thread([this] { run(); });
  }
  ~LiveCamera() override {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  bool ok() const { return cap_.isOpened(); }
  bool grab(cv::Mat& out) override {
    std::lock_guard<std::mutex> lk(mu_);
    if (!fresh_) return false;  // no new frame since the last grab
    std::swap(out, latest_);
    fresh_ = false;
    return true;
  }
  std::string describe() const override { return "V4L2 device " + dev_; }

 private:
  void run() {
    cv::Mat f;
    while (!stop_) {
      if (!cap_.read(f) || f.empty()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
        continue;
      }
      std::lock_guard<std::mutex> lk(mu_);
      std::swap(f, latest_);
      fresh_ = true;
    }
  }
  std::string dev_;
  cv::VideoCapture cap_;
  std::thread thread_;
  std::mutex mu_;
  cv::Mat latest_;
  bool fresh_ = false;
  std::atomic<bool> stop_{false};
};

bool is_regular_file(const std::string& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

//! The files of an image pattern, in order. A number field (`%d`, `%0Nd`, `%Nd`, checked
//! by the config) is filled in here: the user's text is never a printf format (`%s` or
//! `%n` in it crashed). Only regular files count: a FIFO would block the read.
std::vector<std::string> expand_pattern(const std::string& pattern, const std::string& key) {
  std::vector<std::string> files;
  const std::size_t pc = pattern.find('%');
  if (pc != std::string::npos) {
    std::size_t j = pc + 1;
    const bool zero = j < pattern.size() && pattern[j] == '0';
    if (zero) ++j;
    int width = 0;
    if (j < pattern.size() && pattern[j] >= '1' && pattern[j] <= '9') width = pattern[j++] - '0';
    if (j >= pattern.size() || pattern[j] != 'd' || pattern.find('%', j) != std::string::npos)
      throw ConfigError(key, pattern, "an image pattern takes one number field, %d or %0Nd");
    const std::string prefix = pattern.substr(0, pc), suffix = pattern.substr(j + 1);
    // Sequences may start at 0 or 1; two misses in a row end one.
    constexpr int kMaxImages = 1000000;
    for (int i = 0, misses = 0; misses < 2 && i < kMaxImages; ++i) {
      std::string number = std::to_string(i);
      if (static_cast<int>(number.size()) < width)
        number.insert(0, static_cast<std::size_t>(width) - number.size(), zero ? '0' : ' ');
      std::string name = prefix + number + suffix;
      if (is_regular_file(name)) {
        files.push_back(std::move(name));
        misses = 0;
      } else if (!files.empty() || i > 1) {
        ++misses;
      }
    }
    return files;
  }
  glob_t g{};
  if (::glob(pattern.c_str(), 0, nullptr, &g) == 0)
    for (std::size_t i = 0; i < g.gl_pathc; ++i)
      if (is_regular_file(g.gl_pathv[i])) files.emplace_back(g.gl_pathv[i]);
  globfree(&g);
  std::sort(files.begin(), files.end());
  return files;
}

bool is_pattern(const std::string& s) {
  return s.find('%') != std::string::npos || s.find_first_of("*?[") != std::string::npos;
}

bool is_device(const std::string& s) { return s.rfind("/dev/video", 0) == 0; }

#ifdef FORMATION_ROBOT_HAS_DETECTOR
class DetectorFinder final : public MarkFinder {
 public:
  explicit DetectorFinder(formation::MarkDetector det) : det_(std::move(det)) {}
  cv::Size calibrated_size() const override {
    return {det_.camera().width, det_.camera().height};
  }
  void find(const cv::Mat& bgr, std::vector<MarkObservation>& out) override {
    det_.detect(bgr, dets_);
    for (const auto& d : dets_) {
      MarkObservation o;
      o.id = d.id;
      o.distance = d.distance;
      o.bearing = d.bearing;
      o.azimuth = d.azimuth;
      o.quality = d.quality;
      o.azimuth_margin = d.azimuth_margin;
      out.push_back(o);
    }
  }

 private:
  formation::MarkDetector det_;
  std::vector<formation::Detection> dets_;
};
#endif

}  // namespace

std::unique_ptr<FrameSource> open_frame_source(const CameraConfig& cam, int index) {
  const std::string key = "cameras[" + std::to_string(index) + "].source";
  const std::string& s = cam.source;
  if (is_device(s)) {
    auto c = std::make_unique<LiveCamera>(s, cam.width, cam.height);
    if (!c->ok()) throw ConfigError(key, s, "cannot open the camera device");
    return c;
  }
  if (is_pattern(s)) {
    auto files = expand_pattern(s, key);
    if (files.empty()) throw ConfigError(key, s, "the image pattern matches no file");
    return std::make_unique<ImageSequence>(std::move(files));
  }
  // A FIFO or device here would block OpenCV's open: only a regular file is a video file.
  if (!is_regular_file(s)) throw ConfigError(key, s, "no such video file (nor a /dev/video device or an image pattern)");
  auto v = std::make_unique<VideoFile>(s);
  if (!v->ok()) throw ConfigError(key, s, "cannot open as a video file, device or image pattern");
  return v;
}

void check_frame_source(const CameraConfig& cam, int index) {
  const std::string key = "cameras[" + std::to_string(index) + "].source";
  const std::string& s = cam.source;
  if (is_device(s)) {
    struct stat st {};
    if (::stat(s.c_str(), &st) != 0) throw ConfigError(key, s, "no such camera device");
    if (!S_ISCHR(st.st_mode)) throw ConfigError(key, s, "is not a camera (character) device");
    return;
  }
  if (is_pattern(s)) {
    if (expand_pattern(s, key).empty()) throw ConfigError(key, s, "the image pattern matches no file");
    return;
  }
  if (!is_regular_file(s)) throw ConfigError(key, s, "no such video file (nor a /dev/video device or an image pattern)");
  cv::VideoCapture cap(s);
  if (!cap.isOpened()) throw ConfigError(key, s, "OpenCV cannot open it as a video file");
}

std::unique_ptr<MarkFinder> make_mark_finder(const std::string& camera_info,
                                             const std::string& mark_spec,
                                             const std::string& key_prefix,
                                             std::optional<double> pitch) {
#ifndef FORMATION_ROBOT_HAS_DETECTOR
  (void)mark_spec;
  (void)pitch;
  throw ConfigError(key_prefix + ".camera_info", camera_info,
                    "this build of formation-robot has no mark detector (formation_core)");
#else
  formation::Camera cam;
  try {
    cam = formation::Camera::from_yaml(camera_info);
  } catch (const std::exception& e) {
    throw ConfigError(key_prefix + ".camera_info", camera_info, e.what());
  }
  if (pitch) {
    // One place for the pitch: the mount, or the camera_info file, or both agreeing.
    if (cam.pitch != 0.0 && std::abs(cam.pitch - *pitch) > 1e-9) {
      std::ostringstream v, p;
      v << *pitch * 180.0 / formation::kPi;
      p << "disagrees with the pitch in " << camera_info << " (" << cam.pitch * 180.0 / formation::kPi
        << " deg): set it in one place";
      throw ConfigError(key_prefix + ".mount.pitch_deg", v.str(), p.str());
    }
    cam.pitch = *pitch;
  }
  formation::MarkSpec spec;
  try {
    spec = formation::MarkSpec::from_json(mark_spec);
  } catch (const std::exception& e) {
    throw ConfigError("follower.mark_spec", mark_spec, e.what());
  }
  try {
    return std::make_unique<DetectorFinder>(formation::MarkDetector(cam, spec));
  } catch (const std::exception& e) {
    throw ConfigError(key_prefix + ".camera_info", camera_info, e.what());
  }
#endif
}

formation::Pose2 leader_in_robot(const MarkObservation& o, const Mount& m) noexcept {
  const formation::Pose2 in_camera =
      formation::relative_pose_from_mark(o.distance, o.bearing, o.azimuth);
  return formation::compose(formation::Pose2{m.x, m.y, m.yaw}, in_camera);
}

}  // namespace robot
