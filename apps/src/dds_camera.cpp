#include "robot/dds_camera.hpp"

#include <cstring>

#include <dds/dds.h>
#include <opencv2/imgproc.hpp>

#include "RosMsgs.h"

namespace robot {

bool is_dds_source(const std::string& s) noexcept { return s.rfind("dds:", 0) == 0; }

std::string dds_camera_topic(const std::string& source) {
  std::string name = source.substr(4);
  if (!name.empty() && name[0] == '/') name.erase(0, 1);
  return "rt/" + name;
}

void check_dds_source(const std::string& key, const std::string& source) {
  std::string name = source.substr(4);
  if (!name.empty() && name[0] == '/') name.erase(0, 1);
  // ROS 2 topic names: letters, digits, '_' and '/' separators, no empty token, no token
  // starting with a digit, no trailing '/'.
  bool ok = !name.empty() && name.size() <= 200 && name.back() != '/';
  bool token_start = true;
  for (char ch : name) {
    if (!ok) break;
    if (ch == '/') {
      ok = !token_start;
      token_start = true;
      continue;
    }
    const bool alpha = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || ch == '_';
    const bool digit = ch >= '0' && ch <= '9';
    ok = alpha || (digit && !token_start);
    token_start = false;
  }
  if (!ok)
    throw ConfigError(key, source,
                      "dds: needs a ROS 2 topic name, e.g. dds:/robot2/camera/image_raw (letters, "
                      "digits, '_', tokens separated by '/', none starting with a digit)");
}

namespace {

class DdsCamera final : public FrameSource {
 public:
  DdsCamera(std::string topic, dds_entity_t topic_entity, dds_entity_t reader)
      : topic_(std::move(topic)), topic_entity_(topic_entity), reader_(reader) {}
  ~DdsCamera() override {
    if (reader_ > 0) dds_delete(reader_);
    if (topic_entity_ > 0) dds_delete(topic_entity_);
  }

  bool grab(cv::Mat& out) override {
    void* samples[1] = {nullptr};
    dds_sample_info_t info;
    bool got = false;
    // Everything waiting, newest last: keep-last 1 leaves at most one, a burst is drained.
    for (;;) {
      const dds_return_t n = dds_take(reader_, samples, &info, 1, 1);
      if (n <= 0) break;
      if (info.valid_data) {
        if (convert(*static_cast<const sensor_msgs_msg_dds__Image_*>(samples[0]), out))
          got = true;
        else
          ++refused_;
      }
      dds_return_loan(reader_, samples, n);
    }
    if (got) ++frames_;
    return got;
  }

  std::string describe() const override {
    return "DDS sensor_msgs/Image on " + topic_ + " (" + std::to_string(frames_) + " frames, " +
           std::to_string(refused_) + " refused)";
  }

 private:
  //! The image into `out` as BGR; false for an encoding it does not read or sizes that do
  //! not add up (rows of `step` bytes, `height` of them, in `data`).
  static bool convert(const sensor_msgs_msg_dds__Image_& m, cv::Mat& out) {
    int channels = 0, code = -1;
    if (!m.encoding) return false;
    if (std::strcmp(m.encoding, "bgr8") == 0) {
      channels = 3;
    } else if (std::strcmp(m.encoding, "rgb8") == 0) {
      channels = 3;
      code = cv::COLOR_RGB2BGR;
    } else if (std::strcmp(m.encoding, "mono8") == 0) {
      channels = 1;
      code = cv::COLOR_GRAY2BGR;
    } else {
      return false;
    }
    constexpr uint32_t kMaxSide = 16384;
    if (m.width == 0 || m.height == 0 || m.width > kMaxSide || m.height > kMaxSide) return false;
    const uint64_t row = static_cast<uint64_t>(m.width) * static_cast<uint64_t>(channels);
    if (m.step < row || static_cast<uint64_t>(m.step) * m.height > m.data._length) return false;
    const cv::Mat view(static_cast<int>(m.height), static_cast<int>(m.width),
                       channels == 3 ? CV_8UC3 : CV_8UC1, m.data._buffer,
                       static_cast<std::size_t>(m.step));
    if (code < 0)
      view.copyTo(out);  // the loan is returned after this: the frame must be copied
    else
      cv::cvtColor(view, out, code);
    return true;
  }

  std::string topic_;
  dds_entity_t topic_entity_, reader_;
  uint64_t frames_ = 0, refused_ = 0;
};

}  // namespace

std::unique_ptr<FrameSource> open_dds_camera(const CameraConfig& cam, int index,
                                             int32_t participant) {
  const std::string key = "cameras[" + std::to_string(index) + "].source";
  const std::string name = dds_camera_topic(cam.source);
  const dds_entity_t topic =
      dds_create_topic(participant, &sensor_msgs_msg_dds__Image__desc, name.c_str(), nullptr, nullptr);
  if (topic < 0)
    throw ConfigError(key, cam.source, std::string("DDS topic: ") + dds_strretcode(topic));
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
  dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
  const dds_entity_t reader = dds_create_reader(participant, topic, q, nullptr);
  dds_delete_qos(q);
  if (reader < 0) {
    dds_delete(topic);
    throw ConfigError(key, cam.source, std::string("DDS reader: ") + dds_strretcode(reader));
  }
  return std::make_unique<DdsCamera>(name, topic, reader);
}

}  // namespace robot
