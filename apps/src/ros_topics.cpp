#include "robot/ros_topics.hpp"

#include <cmath>

#include <dds/dds.h>

#include <formation/geometry.hpp>
#include <formation/predictor.hpp>

#include "RosMsgs.h"
#include "robot/dds_link.hpp"
#include "robot/recorder.hpp"
#include "robot/ros_msgs.hpp"

namespace robot {

using formation::Pose2;
using formation::Twist2;

const char* safety_reason(SafetyMode mode, const char* driver_error) noexcept {
  switch (mode) {
    case SafetyMode::Ok: return "";
    case SafetyMode::Coasting: return "leader unseen: following its predicted pose";
    case SafetyMode::LeaderLost: return "leader unseen beyond safety.leader_lost_timeout_s";
    case SafetyMode::VelocityStale: return "no leader velocity for safety.velocity_stale_s";
    case SafetyMode::LivelinessLost: return "the leader's DDS writer lost liveliness";
    case SafetyMode::CmdVelTimeout: return "no cmd_vel for safety.cmd_vel_timeout_s";
    case SafetyMode::DriverFault: return driver_error ? driver_error : "driver fault";
    case SafetyMode::Shutdown: return "stopped";
  }
  return "";
}

void WheelOdometry::update(const WheelSpeeds& w, double dt) noexcept {
  if (std::isfinite(dt) && dt > 0.0) pose_ = formation::predict(pose_, twist_, dt);
  // Inverse of wheel_speeds(): wheel surface speeds [m/s] from motor turns/s and signs.
  const double k = 2.0 * formation::kPi * drive_.wheel_radius;
  const double ul = w.left / drive_.direction[0] * k;
  const double ur = w.right / drive_.direction[1] * k;
  twist_.v = 0.5 * (ul + ur);
  twist_.omega = (ur - ul) / drive_.wheel_separation;
}

namespace {

builtin_interfaces_msg_dds__Time_ to_stamp(double realtime) {
  builtin_interfaces_msg_dds__Time_ t{};
  double sec = std::floor(realtime);
  t.sec = static_cast<int32_t>(sec);
  t.nanosec = static_cast<uint32_t>(std::min(999999999.0, std::round((realtime - sec) * 1e9)));
  return t;
}

uint64_t to_ns(const builtin_interfaces_msg_dds__Time_& t) {
  return static_cast<uint64_t>(t.sec) * 1000000000ull + t.nanosec;
}

geometry_msgs_msg_dds__Quaternion_ yaw_quaternion(double yaw) {
  geometry_msgs_msg_dds__Quaternion_ q{};
  q.z = std::sin(0.5 * yaw);
  q.w = std::cos(0.5 * yaw);
  return q;
}

char* c_str(const std::string& s) { return const_cast<char*>(s.c_str()); }

//! One writer with the QoS of its kind; 0 when it could not be created.
struct Writer {
  dds_entity_t w = 0;
  bool open(dds_entity_t participant, const dds_topic_descriptor_t* desc,
            const std::string& name, bool latched, int depth) {
    const dds_entity_t topic = dds_create_topic(participant, desc, name.c_str(), nullptr, nullptr);
    if (topic < 0) return false;
    dds_qos_t* q = dds_create_qos();
    // max_blocking_time 0: a write never waits for a slow reader (keep-last never needs to).
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, 0);
    dds_qset_durability(q, latched ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, depth);
    w = dds_create_writer(participant, topic, q, nullptr);
    dds_delete_qos(q);
    if (w < 0) w = 0;
    return w > 0;
  }
};

}  // namespace

struct RosOutputs::Impl {
  RosTopicsConfig pub;  // all false when DDS is off
  const RobotConfig& cfg;
  DdsLink* dds;
  Recorder* rec;
  bool follower;
  WheelOdometry odo;
  CdrWriter cdr{4096};
  // Frame ids and names, built once: the messages point into them.
  std::string base, odom_frame, leader_frame, leader_ns;
  std::vector<std::string> cam_frames;
  Writer command, odom, leader_pose, detection, error, state, tf_static;
  // The messages, filled in place every period.
  geometry_msgs_msg_dds__TwistStamped_ m_twist{};
  geometry_msgs_msg_dds__PoseStamped_ m_pose{};
  nav_msgs_msg_dds__Odometry_ m_odom{};
  formation_msgs_msg_dds__Detection_ m_det{};
  formation_msgs_msg_dds__FormationError_ m_err{};
  formation_msgs_msg_dds__SafetyState_ m_state{};
  std::vector<geometry_msgs_msg_dds__TransformStamped_> tfs;
  tf2_msgs_msg_dds__TFMessage_ m_tf{};
  // The state topic: on change, and every republish_interval_s.
  SafetyMode last_mode = SafetyMode::Ok;
  bool last_motors = false, state_sent = false;
  double last_state_t = -1e9;
  bool tf_sent = false;
  double last_t = 0.0;
  bool have_last_t = false;

  Impl(const RobotConfig& c, DdsLink* d, Recorder* r)
      : cfg(c), dds(d), rec(r), follower(c.role == Role::Follower), odo(c.drive) {
    base = c.ns + "/base_link";
    odom_frame = c.ns + "/odom";
    leader_ns = c.leader_ns;
    leader_frame = c.leader_ns + "/base_link";
    for (std::size_t i = 0; i < c.cameras.size(); ++i)
      cam_frames.push_back(c.ns + "/camera_" + std::to_string(i));
    m_twist.header.frame_id = c_str(base);
    m_pose.header.frame_id = c_str(base);
    m_odom.header.frame_id = c_str(odom_frame);
    m_odom.child_frame_id = c_str(base);
    m_err.header.frame_id = c_str(leader_frame);
    m_err.leader = c_str(leader_ns);
    m_err.l_desired = c.slot.l;
    m_err.phi_desired = c.slot.phi;
    m_state.header.frame_id = c_str(base);
    m_state.mode = c_str(std::string());  // replaced before any use
    // Every camera mount: planar (x, y, yaw), z 0; the camera frame is level by definition
    // (docs/conventions.md, "Camera"), so the pitch is not part of it.
    tfs.resize(follower ? c.cameras.size() : 0);
    for (std::size_t i = 0; i < tfs.size(); ++i) {
      auto& t = tfs[i];
      t = geometry_msgs_msg_dds__TransformStamped_{};
      t.header.frame_id = c_str(base);
      t.child_frame_id = c_str(cam_frames[i]);
      t.transform.translation.x = c.cameras[i].mount.x;
      t.transform.translation.y = c.cameras[i].mount.y;
      t.transform.rotation = yaw_quaternion(c.cameras[i].mount.yaw);
    }
    m_tf.transforms._length = m_tf.transforms._maximum = static_cast<uint32_t>(tfs.size());
    m_tf.transforms._buffer = tfs.empty() ? nullptr : tfs.data();
    m_tf.transforms._release = false;
  }

  void open_writers(std::string& unavailable) {
    if (!dds) {
      pub = RosTopicsConfig{false, false, false, false, false, false, false};
      return;
    }
    pub = cfg.comm.publish;
    if (!follower) pub.leader_pose = pub.detection = pub.error = false;
    if (tfs.empty()) pub.tf_static = false;
    const dds_entity_t p = dds->participant();
    const std::string rt = "rt/" + cfg.ns;
    auto open = [&](bool& on, Writer& w, const dds_topic_descriptor_t* desc,
                    const std::string& name, bool latched, int depth) {
      if (on && !w.open(p, desc, name, latched, depth)) {
        on = false;
        unavailable += (unavailable.empty() ? "" : " ") + name;
      }
    };
    open(pub.command, command, &geometry_msgs_msg_dds__TwistStamped__desc,
         rt + "/formation/command", false, 1);
    open(pub.odom, odom, &nav_msgs_msg_dds__Odometry__desc, rt + "/odom", false, 1);
    open(pub.leader_pose, leader_pose, &geometry_msgs_msg_dds__PoseStamped__desc,
         rt + "/formation/leader_pose", false, 1);
    // A few deep: several marks per period, each its own sample.
    open(pub.detection, detection, &formation_msgs_msg_dds__Detection__desc,
         rt + "/formation/detection", false, 16);
    open(pub.error, error, &formation_msgs_msg_dds__FormationError__desc,
         rt + "/formation/error", false, 1);
    open(pub.state, state, &formation_msgs_msg_dds__SafetyState__desc, rt + "/formation/state",
         true, 1);
    open(pub.tf_static, tf_static, &tf2_msgs_msg_dds__TFMessage__desc, "rt/tf_static", true, 1);
  }
};

RosOutputs::RosOutputs(const RobotConfig& cfg, DdsLink* dds, Recorder* rec)
    : impl_(std::make_unique<Impl>(cfg, dds, rec)) {
  impl_->open_writers(unavailable_);
}

RosOutputs::~RosOutputs() = default;

std::string RosOutputs::published_line() const {
  const RosTopicsConfig& p = impl_->pub;
  std::string s;
  auto add = [&](bool on, const char* n) {
    if (on) s += (s.empty() ? "" : " ") + std::string(n);
  };
  add(p.command, "command");
  add(p.odom, "odom");
  add(p.leader_pose, "leader_pose");
  add(p.detection, "detection");
  add(p.error, "error");
  add(p.state, "state");
  add(p.tf_static, "tf_static");
  return s.empty() ? "none" : s;
}

namespace {

//! Writes `m` on `w` if `on`, and records it on `ch` if recording; counts DDS writes.
template <class Msg>
void emit(bool on, const Writer& w, Recorder* rec, Recorder::Channel ch, const Msg& m,
          uint32_t seq, uint64_t t_ns, CdrWriter& cdr, uint64_t& written, uint64_t& failed,
          bool latched = false) {
  if (on) {
    if (dds_write(w.w, &m) >= 0)
      ++written;
    else
      ++failed;
  }
  if (rec) {
    encode(m, cdr);
    rec->record(ch, seq, t_ns, cdr, latched);
  }
}

}  // namespace

void RosOutputs::period(const PeriodOutput& p) noexcept {
  Impl& s = *impl_;
  const auto stamp = to_stamp(p.realtime);
  const uint64_t t_ns = to_ns(stamp);
  const auto seq = static_cast<uint32_t>(p.k);
  auto out = [&](bool on, const Writer& w, Recorder::Channel ch, const auto& m,
                 bool latched = false) {
    emit(on, w, s.rec, ch, m, seq, t_ns, s.cdr, written_, failed_, latched);
  };

  if (!s.tf_sent) {  // once: transient-local keeps it for late joiners
    for (auto& t : s.tfs) t.header.stamp = stamp;
    if (!s.tfs.empty()) out(s.pub.tf_static, s.tf_static, Recorder::kTfStatic, s.m_tf, true);
    s.tf_sent = true;
  }

  // The velocity shared, as DdsLink sent it this period (recorded only: DdsLink writes it).
  s.m_twist.header.stamp = stamp;
  s.m_twist.twist = geometry_msgs_msg_dds__Twist_{};
  s.m_twist.twist.linear.x = p.cmd.v;
  s.m_twist.twist.angular.z = p.cmd.omega;
  if (p.velocity_published && s.rec) {
    encode(s.m_twist, s.cdr);
    s.rec->record(Recorder::kVelocity, seq, t_ns, s.cdr);
  }
  out(s.pub.command, s.command, Recorder::kCommand, s.m_twist);

  if (p.cmd_vel && s.rec) {  // the operator's command, as received
    geometry_msgs_msg_dds__TwistStamped_ in{};
    in.header.stamp = stamp;
    in.header.frame_id = s.m_twist.header.frame_id;
    in.twist.linear.x = p.cmd_vel->v;
    in.twist.angular.z = p.cmd_vel->omega;
    if (s.cfg.comm.cmd_vel_type == CmdVelType::TwistStamped)
      encode(in, s.cdr);
    else
      encode(in.twist, s.cdr);
    s.rec->record(Recorder::kCmdVel, seq, t_ns, s.cdr);
  }

  s.odo.update(p.wheels, s.have_last_t ? p.t - s.last_t : 0.0);
  s.last_t = p.t;
  s.have_last_t = true;
  const Pose2& op = s.odo.pose();
  s.m_odom.header.stamp = stamp;
  s.m_odom.pose.pose.position.x = op.x;
  s.m_odom.pose.pose.position.y = op.y;
  s.m_odom.pose.pose.orientation = yaw_quaternion(op.theta);
  s.m_odom.twist.twist.linear.x = s.odo.twist().v;
  s.m_odom.twist.twist.angular.z = s.odo.twist().omega;
  out(s.pub.odom, s.odom, Recorder::kOdom, s.m_odom);

  if (p.detections)
    for (const auto& o : *p.detections) {
      s.m_det.header.stamp = stamp;
      s.m_det.header.frame_id =
          o.camera >= 0 && static_cast<std::size_t>(o.camera) < s.cam_frames.size()
              ? c_str(s.cam_frames[static_cast<std::size_t>(o.camera)])
              : c_str(s.base);
      s.m_det.camera = static_cast<uint8_t>(o.camera);
      s.m_det.id = o.id;
      s.m_det.distance = o.distance;
      s.m_det.bearing = o.bearing;
      s.m_det.azimuth = o.azimuth;
      s.m_det.quality = o.quality;
      out(s.pub.detection, s.detection, Recorder::kDetection, s.m_det);
    }

  if (p.leader) {
    const Pose2& l = *p.leader;
    s.m_pose.header.stamp = stamp;
    s.m_pose.pose.position.x = l.x;
    s.m_pose.pose.position.y = l.y;
    s.m_pose.pose.orientation = yaw_quaternion(l.theta);
    out(s.pub.leader_pose, s.leader_pose, Recorder::kLeaderPose, s.m_pose);
    // eq. (6): e_l = l_d - l, e_phi = wrap(phi_d - phi), (l, phi) of this robot seen
    // from the leader.
    const formation::Slot now = formation::slot_from_relative(l);
    s.m_err.header.stamp = stamp;
    s.m_err.l = now.l;
    s.m_err.phi = now.phi;
    s.m_err.e_l = s.cfg.slot.l - now.l;
    s.m_err.e_phi = formation::wrap_pi(s.cfg.slot.phi - now.phi);
    out(s.pub.error, s.error, Recorder::kError, s.m_err);
  }

  const bool changed = !s.state_sent || p.mode != s.last_mode || p.motors_enabled != s.last_motors;
  if (changed || p.t - s.last_state_t >= s.cfg.comm.republish_interval) {
    s.m_state.header.stamp = stamp;
    s.m_state.mode = const_cast<char*>(to_string(p.mode));
    s.m_state.reason = const_cast<char*>(p.reason ? p.reason : "");
    s.m_state.motors_enabled = p.motors_enabled;
    out(s.pub.state, s.state, Recorder::kState, s.m_state, true);
    s.state_sent = true;
    s.last_mode = p.mode;
    s.last_motors = p.motors_enabled;
    s.last_state_t = p.t;
  }
}

void RosOutputs::stop(const PeriodOutput& p) noexcept {
  PeriodOutput q = p;
  q.mode = SafetyMode::Shutdown;
  q.reason = safety_reason(SafetyMode::Shutdown, nullptr);
  q.motors_enabled = false;
  q.detections = nullptr;
  q.leader = nullptr;
  q.cmd_vel = nullptr;
  period(q);
}

}  // namespace robot
