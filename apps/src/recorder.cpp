#include "robot/recorder.hpp"

#include <csignal>
#include <cstring>
#include <ctime>
#include <map>

#include <pthread.h>

#include <opencv2/imgcodecs.hpp>

#include "robot/mcap_writer.hpp"
#include "robot/ros_msgs.hpp"

namespace robot {

struct Recorder::Writer {
  McapWriter mcap;
  int index = 0;  // files opened so far
};

namespace {

std::string file_stem(const std::string& dir, const std::string& ns) {
  std::string name = ns;
  for (char& c : name)
    if (c == '/') c = '_';
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char when[32];
  std::strftime(when, sizeof when, "%Y%m%dT%H%M%SZ", &tm);
  return dir + "/" + name + "_" + when;
}

}  // namespace

Recorder::Recorder(const RecordingConfig& cfg, const std::string& ns, int cameras,
                   CmdVelType cmd_vel)
    : cfg_(cfg), ns_(ns), cameras_(cfg.images ? cameras : 0), cmd_vel_(cmd_vel),
      w_(std::make_unique<Writer>()) {
  const std::size_t n = kFirstImage + static_cast<std::size_t>(cameras_);
  latched_.resize(n);
  latched_t_.assign(n, 0);
  latched_seq_.assign(n, 0);
  file_stem_ = file_stem(cfg_.dir, ns_);
}

Recorder::~Recorder() { stop(); }

std::string Recorder::topic(uint16_t ch) const {
  const std::string p = "/" + ns_;
  switch (ch) {
    case kVelocity: return p + "/formation/velocity";
    case kCommand: return p + "/formation/command";
    case kCmdVel: return p + "/cmd_vel";
    case kOdom: return p + "/odom";
    case kLeaderPose: return p + "/formation/leader_pose";
    case kDetection: return p + "/formation/detection";
    case kError: return p + "/formation/error";
    case kState: return p + "/formation/state";
    case kTfStatic: return "/tf_static";
    default: return p + "/camera_" + std::to_string(ch - kFirstImage) + "/image/compressed";
  }
}

std::string Recorder::type(uint16_t ch) const {
  switch (ch) {
    case kVelocity:
    case kCommand: return "geometry_msgs/msg/TwistStamped";
    case kCmdVel:
      return cmd_vel_ == CmdVelType::TwistStamped ? "geometry_msgs/msg/TwistStamped"
                                                  : "geometry_msgs/msg/Twist";
    case kOdom: return "nav_msgs/msg/Odometry";
    case kLeaderPose: return "geometry_msgs/msg/PoseStamped";
    case kDetection: return "formation_msgs/msg/Detection";
    case kError: return "formation_msgs/msg/FormationError";
    case kState: return "formation_msgs/msg/SafetyState";
    case kTfStatic: return "tf2_msgs/msg/TFMessage";
    default: return "sensor_msgs/msg/CompressedImage";
  }
}

bool Recorder::open_next(std::string& error) {
  McapWriter& mc = w_->mcap;
  if (mc.is_open() && !mc.close()) {
    std::lock_guard<std::mutex> g(m_);
    if (stats_.error.empty()) stats_.error = mc.error();
  }
  McapWriter::Options opt;
  std::string path;
  for (int attempt = 0;; ++attempt) {  // a name taken (two robots, one dir): the next index
    char idx[16];
    std::snprintf(idx, sizeof idx, "_%03d.mcap", w_->index++);
    path = file_stem_ + idx;
    if (mc.open(path, opt, error)) break;
    if (errno != EEXIST || attempt > 1000) return false;
  }
  std::map<std::string, uint16_t> schema_ids;
  const uint16_t n = static_cast<uint16_t>(kFirstImage + cameras_);
  for (uint16_t ch = 0; ch < n; ++ch) {
    const std::string t = type(ch);
    auto it = schema_ids.find(t);
    if (it == schema_ids.end())
      it = schema_ids.emplace(t, mc.add_schema(t, "ros2msg", ros2msg_schema(t))).first;
    // rosbag2's QoS metadata for the transient-local channels, so a replay keeps it.
    std::map<std::string, std::string> meta;
    if (ch == kTfStatic || ch == kState)
      meta["offered_qos_profiles"] =
          "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n"
          "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
          "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n"
          "  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n"
          "    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n";
    mc.add_channel(it->second, topic(ch), "cdr", meta);
  }
  for (uint16_t ch = 0; ch < n; ++ch)  // every file stands alone: the latched ones again
    if (!latched_[ch].empty())
      mc.write(ch, latched_seq_[ch], latched_t_[ch], latched_t_[ch], latched_[ch].data(),
               latched_[ch].size());
  std::lock_guard<std::mutex> g(m_);
  ++stats_.files;
  stats_.file = path;
  return true;
}

bool Recorder::start(std::string& error) {
  if (!open_next(error)) return false;
  // The thread blocks every signal: stop signals go to the loop's thread (signals.hpp).
  sigset_t all, old;
  sigfillset(&all);
  pthread_sigmask(SIG_SETMASK, &all, &old);
  thread_ = std::thread([this] { run(); });
  pthread_sigmask(SIG_SETMASK, &old, nullptr);
  return true;
}

void Recorder::record(Channel ch, uint32_t sequence, uint64_t t_ns, const CdrWriter& cdr,
                      bool latched) noexcept {
  std::lock_guard<std::mutex> g(m_);
  if (!thread_.joinable() || stopping_ || !stats_.error.empty() ||
      pending_.bytes.size() + pending_.image_bytes + cdr.size() > kMaxPendingBytes) {
    ++stats_.dropped;
    return;
  }
  try {
    pending_.items.push_back({ch, sequence, t_ns, pending_.bytes.size(), cdr.size(), -1, latched});
    pending_.bytes.insert(pending_.bytes.end(), cdr.data().begin(), cdr.data().end());
  } catch (const std::exception&) {
    ++stats_.dropped;
  }
}

void Recorder::record_image(int cam, const cv::Mat& bgr, uint32_t sequence,
                            uint64_t t_ns) noexcept {
  if (cam < 0 || cam >= cameras_ || bgr.empty()) return;
  std::lock_guard<std::mutex> g(m_);
  const std::size_t size = bgr.total() * bgr.elemSize();
  if (!thread_.joinable() || stopping_ || !stats_.error.empty() ||
      pending_.bytes.size() + pending_.image_bytes + size > kMaxPendingBytes) {
    ++stats_.dropped;
    return;
  }
  try {
    pending_.images.push_back(bgr.clone());
    pending_.image_bytes += size;
    pending_.items.push_back({static_cast<uint16_t>(kFirstImage + cam), sequence, t_ns, 0, size,
                              static_cast<int>(pending_.images.size() - 1), false});
  } catch (const std::exception&) {
    ++stats_.dropped;
  }
}

void Recorder::write_one(uint16_t ch, uint32_t seq, uint64_t t, const uint8_t* data,
                         std::size_t n) {
  McapWriter& mc = w_->mcap;
  bool ok = mc.write(ch, seq, t, t, data, n);
  if (ok && mc.bytes() >= static_cast<uint64_t>(cfg_.max_file_mb * 1024.0 * 1024.0)) {
    std::string e;
    ok = open_next(e);
    if (!ok) mc.close();
  }
  std::lock_guard<std::mutex> g(m_);
  if (ok) {
    ++stats_.messages;
  } else {
    ++stats_.dropped;
    if (stats_.error.empty()) stats_.error = mc.error().empty() ? "cannot open the next file"
                                                                : mc.error();
  }
}

void Recorder::write_batch(Batch& b) {
  CdrWriter img(1 << 16);
  CompressedImage ci;
  const std::string frame_prefix = ns_ + "/camera_";
  std::string frame_id;
  std::vector<int> jpeg{cv::IMWRITE_JPEG_QUALITY, cfg_.jpeg_quality};
  for (const Pending& p : b.items) {
    if (!w_->mcap.is_open()) break;
    if (p.image < 0) {
      const uint8_t* data = b.bytes.data() + p.offset;
      if (p.latched) {
        latched_[p.channel].assign(data, data + p.size);
        latched_t_[p.channel] = p.t_ns;
        latched_seq_[p.channel] = p.sequence;
      }
      write_one(p.channel, p.sequence, p.t_ns, data, p.size);
      continue;
    }
    try {
      if (!cv::imencode(".jpg", b.images[static_cast<std::size_t>(p.image)], ci.data, jpeg))
        continue;
    } catch (const cv::Exception&) {
      continue;
    }
    frame_id = frame_prefix + std::to_string(p.channel - kFirstImage);
    ci.header.stamp.sec = static_cast<int32_t>(p.t_ns / 1000000000ull);
    ci.header.stamp.nanosec = static_cast<uint32_t>(p.t_ns % 1000000000ull);
    ci.header.frame_id = const_cast<char*>(frame_id.c_str());
    encode(ci, img);
    write_one(p.channel, p.sequence, p.t_ns, img.data().data(), img.size());
  }
  b.clear();
}

void Recorder::run() {
  Batch local;
  const auto interval = std::chrono::duration<double>(cfg_.flush_interval);
  for (;;) {
    bool last;
    {
      std::unique_lock<std::mutex> lk(m_);
      cv_.wait_for(lk, interval, [&] { return stopping_; });
      std::swap(local, pending_);  // both keep their capacity: no allocation in steady state
      last = stopping_;
    }
    write_batch(local);
    if (w_->mcap.is_open() && !w_->mcap.flush()) {
      std::lock_guard<std::mutex> g(m_);
      if (stats_.error.empty()) stats_.error = w_->mcap.error();
    }
    if (last) break;
  }
  if (w_->mcap.is_open() && !w_->mcap.close()) {
    std::lock_guard<std::mutex> g(m_);
    if (stats_.error.empty()) stats_.error = w_->mcap.error();
  }
}

void Recorder::stop() noexcept {
  {
    std::lock_guard<std::mutex> g(m_);
    stopping_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
  if (w_ && w_->mcap.is_open()) w_->mcap.close();  // start() failed half way, or no thread
}

void Recorder::counts(uint64_t& messages, uint64_t& dropped, uint64_t& files) const {
  std::lock_guard<std::mutex> g(m_);
  messages = stats_.messages;
  dropped = stats_.dropped;
  files = stats_.files;
}

Recorder::Stats Recorder::stats() const {
  std::lock_guard<std::mutex> g(m_);
  return stats_;
}

}  // namespace robot
