#pragma once
//! @file recorder.hpp
//! MCAP recording of the robot's ROS 2 channels (recording.*; docs/deployment.md,
//! "Recording"). Profile `ros2`, schemas `ros2msg`, messages `cdr`, the same channels as
//! `formation simulate --mcap`, so one Foxglove layout and `ros2 bag` read both.
//!
//! The loop hands over CDR bytes (record()) and camera frames (record_image()); a thread
//! of the recorder's own writes them: chunks, JPEG encoding, file rotation past
//! recording.max_file_mb. The loop never waits on the disk: it only copies bytes into a
//! buffer under a mutex; past kMaxPendingBytes (a disk that stalls) messages are dropped
//! and counted. The open chunk reaches the file every recording.flush_interval_s, each
//! chunk with one write(2): a process killed at any moment leaves whole records, readable
//! from the start. stop() (the normal shutdown, after the motors stopped) writes the rest
//! and closes the file with its summary: SIGINT and SIGTERM lose nothing.

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "robot/cdr.hpp"
#include "robot/config.hpp"

namespace robot {

class Recorder {
 public:
  //! The channels, in the order their ids are given in every file (images follow).
  enum Channel : uint16_t {
    kVelocity = 0,  //!< /<ns>/formation/velocity      geometry_msgs/msg/TwistStamped
    kCommand,       //!< /<ns>/formation/command       geometry_msgs/msg/TwistStamped
    kCmdVel,        //!< /<ns>/cmd_vel                 Twist or TwistStamped (cmd_vel_type)
    kOdom,          //!< /<ns>/odom                    nav_msgs/msg/Odometry
    kLeaderPose,    //!< /<ns>/formation/leader_pose   geometry_msgs/msg/PoseStamped
    kDetection,     //!< /<ns>/formation/detection     formation_msgs/msg/Detection
    kError,         //!< /<ns>/formation/error         formation_msgs/msg/FormationError
    kState,         //!< /<ns>/formation/state         formation_msgs/msg/SafetyState
    kTfStatic,      //!< /tf_static                    tf2_msgs/msg/TFMessage
    kFirstImage,    //!< /<ns>/camera_<i>/image/compressed sensor_msgs/msg/CompressedImage
  };
  //! [B] bytes waiting for the thread beyond which new messages are dropped.
  static constexpr std::size_t kMaxPendingBytes = 64u << 20;

  struct Stats {
    uint64_t messages = 0;  //!< written to files
    uint64_t dropped = 0;   //!< refused (pending buffer full, or after a write error)
    uint64_t files = 0;     //!< files opened
    std::string file;       //!< the file being written
    std::string error;      //!< the first write error ("" none)
  };

  Recorder(const RecordingConfig& cfg, const std::string& ns, int cameras, CmdVelType cmd_vel);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  //! Opens the first file and starts the thread. False with `error` if the file cannot be
  //! created.
  bool start(std::string& error);
  //! Queues one message: `cdr` as CDR bytes; `sequence` the period index; `t_ns` [ns]
  //! since the Unix epoch (log and publish time). A `latched` message (tf_static, the
  //! state) is also written again at the start of every later file, so each file stands
  //! alone. Never blocks on the disk; never throws.
  void record(Channel ch, uint32_t sequence, uint64_t t_ns, const CdrWriter& cdr,
              bool latched = false) noexcept;
  //! Queues camera `cam`'s frame (BGR, copied), JPEG-encoded on the thread.
  void record_image(int cam, const cv::Mat& bgr, uint32_t sequence, uint64_t t_ns) noexcept;
  //! Writes everything queued, closes the file (summary, footer) and ends the thread.
  void stop() noexcept;
  Stats stats() const;
  //! The counts of stats() alone, for every period's log line (no string copied).
  void counts(uint64_t& messages, uint64_t& dropped, uint64_t& files) const;

  //! Topic and ROS type of a channel (images: kFirstImage + camera index).
  std::string topic(uint16_t ch) const;
  std::string type(uint16_t ch) const;

 private:
  struct Pending {
    uint16_t channel;
    uint32_t sequence;
    uint64_t t_ns;
    std::size_t offset, size;  // in the byte arena
    int image;                 // index into Batch::images, -1: CDR bytes
    bool latched;
  };
  struct Batch {
    std::vector<uint8_t> bytes;
    std::vector<Pending> items;
    std::vector<cv::Mat> images;
    std::size_t image_bytes = 0;  // [B] of the frames in `images`
    void clear() {
      image_bytes = 0;
      bytes.clear();
      items.clear();
      images.clear();
    }
  };
  void run();
  bool open_next(std::string& error);  // thread, and start(): a new file with every channel
  void write_batch(Batch& b);          // thread
  void write_one(uint16_t ch, uint32_t seq, uint64_t t, const uint8_t* data, std::size_t n);

  RecordingConfig cfg_;
  std::string ns_;
  int cameras_;
  CmdVelType cmd_vel_;
  struct Writer;
  std::unique_ptr<Writer> w_;  // the McapWriter, the thread's own after start()
  std::vector<std::vector<uint8_t>> latched_;  // per channel, the last latched message
  std::vector<uint64_t> latched_t_;
  std::vector<uint32_t> latched_seq_;

  mutable std::mutex m_;
  std::condition_variable cv_;
  Batch pending_;  // under m_
  bool stopping_ = false;
  Stats stats_;    // under m_
  std::thread thread_;
  std::string file_stem_;  // dir/<ns>_<date>_<time>
};

}  // namespace robot
