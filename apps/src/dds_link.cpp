#include "robot/dds_link.hpp"

#include <cmath>
#include <cstdlib>
#include <ctime>
#include <stdexcept>

#include <dds/dds.h>

#include "RosMsgs.h"

extern "C" uint64_t formation_dds_type_replies_dropped(void);  // dds_type_lookup_guard.c

namespace robot {

struct DdsLink::Impl {
  dds_entity_t participant = 0;
  dds_entity_t velocity_topic = 0, velocity_writer = 0;
  dds_entity_t leader_topic = 0, leader_reader = 0;
  dds_entity_t cmd_topic = 0, cmd_reader = 0;
  std::string frame_id;
};

namespace {
dds_duration_t seconds(double s) { return static_cast<dds_duration_t>(s * 1e9); }
void check(dds_entity_t e, const char* what) {
  if (e < 0) throw std::runtime_error(std::string("DDS: ") + what + ": " + dds_strretcode(e));
}
}  // namespace

DdsLink::DdsLink(const CommConfig& cfg, const std::string& ns)
    : impl_(std::make_unique<Impl>()), cfg_(cfg), ns_(ns) {
  if (!cfg_.cyclone_config.empty())
    ::setenv("CYCLONEDDS_URI", ("file://" + cfg_.cyclone_config).c_str(), 1);
  impl_->participant = dds_create_participant(static_cast<dds_domainid_t>(cfg_.domain), nullptr,
                                              nullptr);
  check(impl_->participant, "create participant");
  velocity_topic_ = "rt/" + ns_ + "/formation/velocity";
  impl_->frame_id = ns_ + "/base_link";
  impl_->velocity_topic = dds_create_topic(impl_->participant,
                                           &geometry_msgs_msg_dds__TwistStamped__desc,
                                           velocity_topic_.c_str(), nullptr, nullptr);
  check(impl_->velocity_topic, "create velocity topic");
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, seconds(0.05));
  dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
  dds_qset_lifespan(q, seconds(cfg_.lifespan));
  dds_qset_liveliness(q, DDS_LIVELINESS_AUTOMATIC, seconds(cfg_.liveliness_lease));
  impl_->velocity_writer = dds_create_writer(impl_->participant, impl_->velocity_topic, q, nullptr);
  dds_delete_qos(q);
  check(impl_->velocity_writer, "create velocity writer");
}

DdsLink::~DdsLink() {
  if (impl_->participant > 0) dds_delete(impl_->participant);  // deletes every child entity
}

void DdsLink::subscribe_leader_velocity(const std::string& leader_ns) {
  std::string name = "rt/" + leader_ns + "/formation/velocity";
  impl_->leader_topic = dds_create_topic(impl_->participant,
                                         &geometry_msgs_msg_dds__TwistStamped__desc, name.c_str(),
                                         nullptr, nullptr);
  check(impl_->leader_topic, "create leader velocity topic");
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, seconds(0.05));
  dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
  // Requested lease infinite: matches any offered lease; the writer's own lease decides
  // when its liveliness is lost.
  dds_qset_liveliness(q, DDS_LIVELINESS_AUTOMATIC, DDS_INFINITY);
  impl_->leader_reader = dds_create_reader(impl_->participant, impl_->leader_topic, q, nullptr);
  dds_delete_qos(q);
  check(impl_->leader_reader, "create leader velocity reader");
}

void DdsLink::subscribe_cmd_vel(const std::string& ns) {
  std::string name = "rt/" + ns + "/cmd_vel";
  impl_->cmd_topic = dds_create_topic(impl_->participant, &geometry_msgs_msg_dds__Twist__desc,
                                      name.c_str(), nullptr, nullptr);
  check(impl_->cmd_topic, "create cmd_vel topic");
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
  dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  // A few samples deep: every sample of a period is checked (and a bad one counted), the
  // newest valid one is used.
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 8);
  impl_->cmd_reader = dds_create_reader(impl_->participant, impl_->cmd_topic, q, nullptr);
  dds_delete_qos(q);
  check(impl_->cmd_reader, "create cmd_vel reader");
}

bool DdsLink::publish(const formation::Twist2& t, double now) {
  const bool changed = !published_once_ ||
                       std::fabs(t.v - last_published_.v) > cfg_.threshold_v ||
                       std::fabs(t.omega - last_published_.omega) > cfg_.threshold_omega;
  const bool due = now - last_publish_time_ >= cfg_.republish_interval;
  if (!changed && !due) return false;
  geometry_msgs_msg_dds__TwistStamped_ m{};
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  m.header.stamp.sec = static_cast<int32_t>(ts.tv_sec);
  m.header.stamp.nanosec = static_cast<uint32_t>(ts.tv_nsec);
  m.header.frame_id = const_cast<char*>(impl_->frame_id.c_str());
  m.twist.linear.x = t.v;
  m.twist.angular.z = t.omega;
  if (dds_write(impl_->velocity_writer, &m) < 0) return false;
  last_published_ = t;
  last_publish_time_ = now;
  published_once_ = true;
  ++counters_.published;
  return true;
}

bool DdsLink::accept(double v, double omega, const double* others, int n) {
  bool ok = std::isfinite(v) && std::isfinite(omega) && std::fabs(v) <= cfg_.max_incoming_v &&
            std::fabs(omega) <= cfg_.max_incoming_omega;
  for (int i = 0; i < n; ++i) ok = ok && std::isfinite(others[i]);
  if (!ok) ++counters_.dropped;
  return ok;
}

bool DdsLink::take_leader_velocity(formation::Twist2& out) {
  if (impl_->leader_reader <= 0) return false;
  constexpr int kMax = 8;
  void* samples[kMax] = {nullptr};
  dds_sample_info_t infos[kMax];
  bool got = false;
  for (;;) {
    dds_return_t n = dds_take(impl_->leader_reader, samples, infos, kMax, kMax);
    if (n <= 0) break;
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const auto* m = static_cast<const geometry_msgs_msg_dds__TwistStamped_*>(samples[i]);
      const auto& tw = m->twist;
      const double others[4] = {tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y};
      if (!accept(tw.linear.x, tw.angular.z, others, 4)) continue;
      out.v = tw.linear.x;
      out.omega = tw.angular.z;
      got = true;
      ++counters_.received;
    }
    dds_return_loan(impl_->leader_reader, samples, n);
    if (n < kMax) break;
  }
  return got;
}

bool DdsLink::take_cmd_vel(formation::Twist2& out) {
  if (impl_->cmd_reader <= 0) return false;
  constexpr int kMax = 8;
  void* samples[kMax] = {nullptr};
  dds_sample_info_t infos[kMax];
  bool got = false;
  for (;;) {
    dds_return_t n = dds_take(impl_->cmd_reader, samples, infos, kMax, kMax);
    if (n <= 0) break;
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const auto* m = static_cast<const geometry_msgs_msg_dds__Twist_*>(samples[i]);
      const double others[4] = {m->linear.y, m->linear.z, m->angular.x, m->angular.y};
      if (!accept(m->linear.x, m->angular.z, others, 4)) continue;
      out.v = m->linear.x;
      out.omega = m->angular.z;
      got = true;
      ++counters_.received;
    }
    dds_return_loan(impl_->cmd_reader, samples, n);
    if (n < kMax) break;
  }
  return got;
}

const DdsCounters& DdsLink::counters() const noexcept {
  counters_.type_replies_dropped = formation_dds_type_replies_dropped();
  return counters_;
}

bool DdsLink::leader_alive() {
  if (impl_->leader_reader <= 0) return true;
  dds_liveliness_changed_status_t st{};
  if (dds_get_liveliness_changed_status(impl_->leader_reader, &st) < 0) return alive_;
  if (st.alive_count > 0) had_writer_ = true;
  bool alive = !had_writer_ || st.alive_count > 0;
  if (alive_ && !alive) ++counters_.liveliness_lost;
  alive_ = alive;
  return alive_;
}

}  // namespace robot
