#include "config_ros.hpp"

#include <cerrno>
#include <cstring>

#include <sys/stat.h>
#include <unistd.h>

namespace robot {
namespace config_yaml {

const char* const kRosTopicNames[7] = {"command",   "odom",  "leader_pose", "detection",
                                       "error",     "state", "tf_static"};

namespace {

bool* topic_flag(RosTopicsConfig& t, const std::string& name) {
  if (name == "command") return &t.command;
  if (name == "odom") return &t.odom;
  if (name == "leader_pose") return &t.leader_pose;
  if (name == "detection") return &t.detection;
  if (name == "error") return &t.error;
  if (name == "state") return &t.state;
  if (name == "tf_static") return &t.tf_static;
  return nullptr;
}

std::string topic_list() {
  std::string s;
  for (const char* n : kRosTopicNames) s += (s.empty() ? "" : ", ") + std::string(n);
  return s;
}

}  // namespace

void read_ros_topics(Section& comm, CommConfig& cc) {
  if (comm.has("publish")) {
    const YAML::Node n = comm.raw("publish");
    const std::string key = comm.key("publish");
    if (!n.IsSequence())
      throw ConfigError(key, show(n), "must be a list of topic names (" + topic_list() + ")");
    cc.publish = RosTopicsConfig{};
    for (const char* name : kRosTopicNames) *topic_flag(cc.publish, name) = false;
    for (std::size_t i = 0; i < n.size(); ++i) {
      const std::string k = key + "[" + std::to_string(i) + "]";
      if (!n[i].IsScalar()) throw ConfigError(k, show(n[i]), "must be a topic name");
      bool* flag = topic_flag(cc.publish, n[i].Scalar());
      if (!flag) throw ConfigError(k, n[i].Scalar(), "must be one of: " + topic_list());
      if (*flag) throw ConfigError(k, n[i].Scalar(), "is listed twice");
      *flag = true;
    }
  } else {
    comm.seen("publish");
  }
  const std::string t = comm.choice("cmd_vel_type", "twist", {"twist", "twist_stamped"});
  cc.cmd_vel_type = t == "twist" ? CmdVelType::Twist : CmdVelType::TwistStamped;
}

RecordingConfig read_recording(Section rec, const std::string& base_dir) {
  RecordingConfig r;
  std::string dir = rec.string("dir", "");
  if (!dir.empty() && dir[0] != '/' && !base_dir.empty() && base_dir != ".")
    dir = base_dir + "/" + dir;
  r.dir = dir;
  r.enabled = rec.boolean("enabled", !dir.empty());
  // At least 0.05 MiB: a file begins with every schema and channel (about 8 kB).
  r.max_file_mb = rec.number("max_file_mb", r.max_file_mb, 0.05, 1e6);
  r.flush_interval = rec.number("flush_interval_s", r.flush_interval, 0.0, 60.0, true);
  r.images = rec.boolean("images", r.images);
  r.jpeg_quality = rec.integer("jpeg_quality", r.jpeg_quality, 1, 100);
  rec.done();
  if (!r.enabled) return r;
  if (dir.empty()) throw ConfigError(rec.key("dir"), "", "is required when recording.enabled");
  struct stat st {};
  if (::stat(dir.c_str(), &st) != 0)
    throw ConfigError(rec.key("dir"), dir, errno == ENOENT ? "directory not found"
                                                            : std::strerror(errno));
  if (!S_ISDIR(st.st_mode)) throw ConfigError(rec.key("dir"), dir, "is not a directory");
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    throw ConfigError(rec.key("dir"), dir, std::string("cannot write: ") + std::strerror(errno));
  return r;
}

void emit_ros_topics(YAML::Emitter& e, const CommConfig& cc) {
  RosTopicsConfig t = cc.publish;
  e << YAML::Key << "publish" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (const char* name : kRosTopicNames)
    if (*topic_flag(t, name)) e << name;
  e << YAML::EndSeq;
  e << YAML::Key << "cmd_vel_type" << YAML::Value
    << (cc.cmd_vel_type == CmdVelType::Twist ? "twist" : "twist_stamped");
}

void emit_recording(YAML::Emitter& e, const RecordingConfig& r) {
  e << YAML::Key << "recording" << YAML::Value << YAML::BeginMap << YAML::Key << "enabled"
    << YAML::Value << r.enabled << YAML::Key << "dir" << YAML::Value << r.dir << YAML::Key
    << "max_file_mb" << YAML::Value << r.max_file_mb << YAML::Key << "flush_interval_s"
    << YAML::Value << r.flush_interval << YAML::Key << "images" << YAML::Value << r.images
    << YAML::Key << "jpeg_quality" << YAML::Value << r.jpeg_quality << YAML::EndMap;
}

}  // namespace config_yaml
}  // namespace robot
