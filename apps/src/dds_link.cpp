#include "robot/dds_link.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <atomic>
#include <mutex>
#include <stdexcept>

#include <dds/dds.h>

#include "RosMsgs.h"
#include "robot/plan_link.hpp"
#include "robot/plan_msg.hpp"
#include "robot/safety.hpp"
#include "robot/sim_clock.hpp"

extern "C" uint64_t formation_dds_type_replies_dropped(void);  // dds_type_lookup_guard.c

namespace robot {

namespace {

dds_duration_t seconds(double s) { return static_cast<dds_duration_t>(s * 1e9); }

void check(dds_entity_t e, const char* what) {
  if (e < 0) throw std::runtime_error(std::string("DDS: ") + what + ": " + dds_strretcode(e));
}

//! [s] CLOCK_REALTIME, or ROS time under robot.clock: ros (sim_clock.hpp).
double realtime_now() { return stamp_now(); }

builtin_interfaces_msg_dds__Time_ stamp_of(double s) {
  builtin_interfaces_msg_dds__Time_ t{};
  t.sec = static_cast<int32_t>(std::floor(s));
  t.nanosec = static_cast<uint32_t>(std::min(999999999.0, std::round((s - std::floor(s)) * 1e9)));
  return t;
}

//! What a robot's writers carry in their user_data QoS: the namespace they speak for.
std::string claim_of(const std::string& ns) { return "formation:ns=" + ns; }

//! The QoS of every per-robot state topic (velocity, and what comes next to it): reliable,
//! transient-local, keep-last 1 (a late joiner gets the last sample at once).
dds_qos_t* state_qos() {
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, seconds(0.05));
  dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
  return q;
}

//! One published per-robot state topic: the state QoS, automatic liveliness, a lifespan,
//! and the robot's claim in user_data.
class Outbox {
 public:
  void open(dds_entity_t participant, const dds_topic_descriptor_t* desc, const std::string& name,
            const CommConfig& cfg, const std::string& ns) {
    topic_ = dds_create_topic(participant, desc, name.c_str(), nullptr, nullptr);
    check(topic_, ("create topic " + name).c_str());
    dds_qos_t* q = state_qos();
    dds_qset_lifespan(q, seconds(cfg.lifespan));
    dds_qset_liveliness(q, DDS_LIVELINESS_AUTOMATIC, seconds(cfg.liveliness_lease));
    const std::string claim = claim_of(ns);
    dds_qset_userdata(q, claim.data(), claim.size());
    writer_ = dds_create_writer(participant, topic_, q, nullptr);
    dds_delete_qos(q);
    check(writer_, ("create writer on " + name).c_str());
  }
  bool write(const void* sample) { return writer_ > 0 && dds_write(writer_, sample) >= 0; }
  bool is_open() const { return writer_ > 0; }
  //! Readers matched now (followers, ROS 2 tools).
  uint32_t matched() const {
    dds_publication_matched_status_t st{};
    if (writer_ <= 0 || dds_get_publication_matched_status(writer_, &st) < 0) return 0;
    return st.current_count;
  }

 private:
  dds_entity_t topic_ = 0, writer_ = 0;
};

//! One subscribed topic, read from ONE writer at a time. The first writer whose sample
//! arrives, and whose user_data carries `claim` if one is required, is accepted; every
//! other writer's samples are refused (`foreign`) until the accepted one loses liveliness
//! or is unmatched (listener callbacks, on a DDS thread: hence the mutex). So a second
//! writer can neither override the accepted one nor keep a dead one alive.
class Inbox {
 public:
  enum class Kind { State, Command };

  void open(dds_entity_t participant, const dds_topic_descriptor_t* desc, const std::string& name,
            Kind kind, std::string claim) {
    claim_ = std::move(claim);
    topic_ = dds_create_topic(participant, desc, name.c_str(), nullptr, nullptr);
    check(topic_, ("create topic " + name).c_str());
    // Samples of any writer but the accepted one are dropped before they enter the reader's
    // history (a topic filter on this reader's own topic entity, set before the reader is
    // created, as Cyclone requires): otherwise a foreign writer that sends faster than the
    // leader pushes the leader's samples out of the one-sample history before they are
    // read, and the followers go stale (bench/soak.py found this).
    dds_topic_filter filter{};
    filter.mode = DDS_TOPIC_FILTER_SAMPLEINFO_ARG;
    filter.f.sampleinfo_arg = &Inbox::admit;
    filter.arg = this;
    check(dds_set_topic_filter_extended(topic_, &filter), ("filter topic " + name).c_str());
    dds_qos_t* q;
    if (kind == Kind::State) {
      q = state_qos();
      // Requested lease infinite: matches any offered lease; the writer's own lease decides
      // when its liveliness is lost.
      dds_qset_liveliness(q, DDS_LIVELINESS_AUTOMATIC, DDS_INFINITY);
    } else {
      q = dds_create_qos();
      dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
      dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
      // A few samples deep: every sample of a period is checked (and a bad one counted),
      // the newest valid one is used.
      dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 8);
    }
    dds_listener_t* l = dds_create_listener(this);
    dds_lset_liveliness_changed(l, &Inbox::on_liveliness);
    dds_lset_subscription_matched(l, &Inbox::on_matched);
    reader_ = dds_create_reader(participant, topic_, q, l);
    dds_delete_listener(l);
    dds_delete_qos(q);
    check(reader_, ("create reader on " + name).c_str());
  }
  bool is_open() const { return reader_ > 0; }

  //! Takes every waiting sample; calls `visit(sample, newest_stamp)` for each valid one of
  //! the accepted writer (`newest_stamp` [s]: the newest stamp taken from it, -1 none).
  template <class Visit>
  void take(DdsCounters& c, Visit&& visit) {
    if (reader_ <= 0) return;
    constexpr int kMax = 8;
    void* samples[kMax] = {nullptr};
    dds_sample_info_t infos[kMax];
    c.foreign += filtered_.exchange(0, std::memory_order_relaxed);
    for (;;) {
      const dds_return_t n = dds_take(reader_, samples, infos, kMax, kMax);
      if (n <= 0) break;
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        if (!from_accepted(infos[i].publication_handle)) {
          ++c.foreign;
          continue;
        }
        visit(samples[i], newest_stamp_);
      }
      dds_return_loan(reader_, samples, n);
      if (n < kMax) break;
    }
  }

  //! True while a writer is accepted and alive, or before any was; false after it was lost.
  bool alive(uint64_t& lost_count) {
    std::lock_guard<std::mutex> g(m_);
    lost_count += lost_;
    lost_ = 0;
    return accepted_ != 0 || !had_writer_;
  }

 private:
  enum class Match { Ok, Refused, Gone };

  //! The topic filter (Cyclone's receive thread; no DDS calls, no lock): once a writer is
  //! accepted only its samples (and the last ones of the writer just released) enter the
  //! history; before that, all but a refused writer's, so that take() can check claims.
  static bool admit(const dds_sample_info_t* si, void* arg) {
    Inbox* in = static_cast<Inbox*>(arg);
    const dds_instance_handle_t h = si->publication_handle;
    const dds_instance_handle_t acc = in->accepted_a_.load(std::memory_order_acquire);
    const bool ok = acc != 0 ? (h == acc || h == in->released_a_.load(std::memory_order_acquire))
                             : h != in->refused_a_.load(std::memory_order_acquire);
    if (!ok) in->filtered_.fetch_add(1, std::memory_order_relaxed);
    return ok;
  }
  //! Mirrors of the handles for admit(); written under m_ wherever the handles change.
  void mirror() {
    accepted_a_.store(accepted_, std::memory_order_release);
    released_a_.store(released_, std::memory_order_release);
    refused_a_.store(refused_, std::memory_order_release);
  }

  bool from_accepted(dds_instance_handle_t h) {
    {
      std::lock_guard<std::mutex> g(m_);
      if (accepted_ != 0) return h == accepted_;
      if (h == refused_) return false;  // checked once per writer, not per sample
    }
    const Match m = match(h);
    std::lock_guard<std::mutex> g(m_);
    switch (m) {
      case Match::Ok:
        if (accepted_ == 0) {
          if (h != released_) newest_stamp_ = -1.0;
          accepted_ = h;
          had_writer_ = true;
          mirror();
        }
        return h == accepted_;
      case Match::Refused:
        refused_ = h;
        mirror();
        return false;
      case Match::Gone:
        // Not matched any more: never accepted now (a lock on it would never be released).
        // What the writer just released sent before it went is still delivered: the last
        // sample of a leader that stops is its zero.
        return h == released_;
    }
    return false;
  }
  //! Ok: matched now, and its user_data is exactly the claim (if one is required).
  Match match(dds_instance_handle_t h) const {
    dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(reader_, h);
    if (!ep) return Match::Gone;
    bool ok = claim_.empty();
    if (!ok) {
      void* ud = nullptr;
      size_t sz = 0;
      ok = ep->qos && dds_qget_userdata(ep->qos, &ud, &sz) && sz == claim_.size() &&
           std::memcmp(ud, claim_.data(), sz) == 0;
      dds_free(ud);
    }
    dds_builtintopic_free_endpoint(ep);
    return ok ? Match::Ok : Match::Refused;
  }
  void release(dds_instance_handle_t h) {
    std::lock_guard<std::mutex> g(m_);
    if (h == 0 || h != accepted_) return;
    accepted_ = 0;
    released_ = h;
    mirror();
    ++lost_;
  }
  static void on_liveliness(dds_entity_t, const dds_liveliness_changed_status_t st, void* arg) {
    if (st.alive_count_change < 0) static_cast<Inbox*>(arg)->release(st.last_publication_handle);
  }
  static void on_matched(dds_entity_t, const dds_subscription_matched_status_t st, void* arg) {
    if (st.current_count_change < 0) static_cast<Inbox*>(arg)->release(st.last_publication_handle);
  }

  dds_entity_t topic_ = 0, reader_ = 0;
  std::string claim_;  // required user_data of the writer ("": any writer)
  std::mutex m_;
  dds_instance_handle_t accepted_ = 0;  // the one writer read from; 0: none
  dds_instance_handle_t refused_ = 0;   // the last writer whose claim did not hold
  dds_instance_handle_t released_ = 0;  // the last accepted writer, after its loss
  bool had_writer_ = false;
  uint64_t lost_ = 0;                   // releases not yet counted
  double newest_stamp_ = -1.0;          // [s] of the accepted writer (take() thread only)
  std::atomic<dds_instance_handle_t> accepted_a_{0}, released_a_{0}, refused_a_{0};
  std::atomic<uint64_t> filtered_{0};   // samples admit() dropped, not yet counted
};

//! The stamp rule of every stamped input (safety.hpp check_stamp): a refused stamp is
//! counted. `newest` [s]: the newest stamp taken from the accepted writer (-1: none).
bool stamp_fresh(const builtin_interfaces_msg_dds__Time_& st, double now, const CommConfig& cfg,
                 double newest, DdsCounters& c) {
  if (check_stamp(st.sec, st.nanosec, now, cfg.lifespan, cfg.max_stamp_skew, newest) ==
      StampCheck::Ok)
    return true;
  ++c.stamp_rejected;
  return false;
}

//! DDS Security plugins and documents as participant QoS properties (the DDS Security
//! specification's names, which Cyclone reads at participant creation).
void set_security(dds_qos_t* q, const CommConfig::Security& s) {
  auto file = [](const std::string& p) { return "file:" + p; };
  const std::string dir = s.plugin_dir + "/";
  dds_qset_prop(q, "dds.sec.auth.library.path", (dir + "libdds_security_auth.so").c_str());
  dds_qset_prop(q, "dds.sec.auth.library.init", "init_authentication");
  dds_qset_prop(q, "dds.sec.auth.library.finalize", "finalize_authentication");
  dds_qset_prop(q, "dds.sec.crypto.library.path", (dir + "libdds_security_crypto.so").c_str());
  dds_qset_prop(q, "dds.sec.crypto.library.init", "init_crypto");
  dds_qset_prop(q, "dds.sec.crypto.library.finalize", "finalize_crypto");
  dds_qset_prop(q, "dds.sec.access.library.path", (dir + "libdds_security_ac.so").c_str());
  dds_qset_prop(q, "dds.sec.access.library.init", "init_access_control");
  dds_qset_prop(q, "dds.sec.access.library.finalize", "finalize_access_control");
  dds_qset_prop(q, "dds.sec.auth.identity_ca", file(s.identity_ca).c_str());
  dds_qset_prop(q, "dds.sec.auth.identity_certificate", file(s.identity_certificate).c_str());
  dds_qset_prop(q, "dds.sec.auth.private_key", file(s.private_key).c_str());
  dds_qset_prop(q, "dds.sec.access.permissions_ca", file(s.permissions_ca).c_str());
  dds_qset_prop(q, "dds.sec.access.governance", file(s.governance).c_str());
  dds_qset_prop(q, "dds.sec.access.permissions", file(s.permissions).c_str());
}

builtin_interfaces_msg_dds__Time_ realtime_stamp() { return stamp_of(realtime_now()); }

uint16_t to_u16(int n) { return static_cast<uint16_t>(std::max(0, std::min(n, 65535))); }

}  // namespace

void plan_to_msg(const formation::Plan& p, formation_msgs_msg_dds__Plan_& m) noexcept {
  m.v = p.twist.v;
  m.omega = p.twist.omega;
  m.accel = p.accel;
  m.alpha = p.alpha;
  m.v_lo = p.v_lo;
  m.v_hi = p.v_hi;
  m.omega_lo = p.omega_lo;
  m.omega_hi = p.omega_hi;
  m.period = p.period;
  m.steps = to_u16(p.steps);
  m.hold = to_u16(p.hold);
}

formation::Plan plan_from_msg(const formation_msgs_msg_dds__Plan_& m) noexcept {
  formation::Plan p;
  p.twist = formation::Twist2{m.v, m.omega};
  p.accel = m.accel;
  p.alpha = m.alpha;
  p.v_lo = m.v_lo;
  p.v_hi = m.v_hi;
  p.omega_lo = m.omega_lo;
  p.omega_hi = m.omega_hi;
  p.period = m.period;
  p.steps = m.steps;
  p.hold = m.hold;
  p.lag = 0.0;
  return p;
}

// A new per-robot topic next to the velocity (a leader's plan, say) is: its type in
// apps/idl/RosMsgs.idl with a std_msgs Header; an Outbox here, opened in the constructor
// on rt/<ns>/formation/<name>; an Inbox, opened with Inbox::Kind::State and
// claim_of(leader_ns); and a take_*() whose visitor calls stamp_fresh() and checks the
// values, as take_leader_velocity() does. QoS, liveliness, the one accepted writer and
// the stamp window then follow, and `formation security init` already lets robot <ns>
// publish rt/<ns>/formation/*.
struct DdsLink::Impl {
  dds_entity_t participant = 0;
  Outbox velocity, plan;  // plan: communication.share_plan (H5, issue 23)
  Inbox leader_velocity, leader_plan, cmd_vel;
  std::string frame_id;
};

DdsLink::DdsLink(const CommConfig& cfg, const std::string& ns)
    : impl_(std::make_unique<Impl>()), cfg_(cfg), ns_(ns) {
  if (!cfg_.cyclone_config.empty())
    ::setenv("CYCLONEDDS_URI", ("file://" + cfg_.cyclone_config).c_str(), 1);
  dds_qos_t* pq = dds_create_qos();
  if (cfg_.security.enabled) set_security(pq, cfg_.security);
  impl_->participant = dds_create_participant(static_cast<dds_domainid_t>(cfg_.domain), pq,
                                              nullptr);
  dds_delete_qos(pq);
  check(impl_->participant, cfg_.security.enabled
                                ? "create participant (DDS Security: check the communication."
                                  "security files, and the Cyclone log for the reason)"
                                : "create participant");
  velocity_topic_ = "rt/" + ns_ + "/formation/velocity";
  impl_->frame_id = ns_ + "/base_link";
  impl_->velocity.open(impl_->participant, &geometry_msgs_msg_dds__TwistStamped__desc,
                       velocity_topic_, cfg_, ns_);
  if (cfg_.share_plan) {
    plan_topic_ = "rt/" + ns_ + "/formation/plan";
    impl_->plan.open(impl_->participant, &formation_msgs_msg_dds__Plan__desc, plan_topic_, cfg_,
                     ns_);
  }
}

DdsLink::~DdsLink() {
  if (impl_->participant > 0) dds_delete(impl_->participant);  // deletes every child entity
}

void DdsLink::subscribe_leader_velocity(const std::string& leader_ns) {
  impl_->leader_velocity.open(impl_->participant, &geometry_msgs_msg_dds__TwistStamped__desc,
                              "rt/" + leader_ns + "/formation/velocity", Inbox::Kind::State,
                              claim_of(leader_ns));
}

void DdsLink::subscribe_leader_plan(const std::string& leader_ns) {
  impl_->leader_plan.open(impl_->participant, &formation_msgs_msg_dds__Plan__desc,
                          "rt/" + leader_ns + "/formation/plan", Inbox::Kind::State,
                          claim_of(leader_ns));
}

void DdsLink::subscribe_cmd_vel(const std::string& ns) {
  // Any writer may be the operator (a ROS 2 teleop carries no claim); the first one holds.
  // communication.cmd_vel_type: Twist, or TwistStamped (Jazzy's diff-drive default).
  impl_->cmd_vel.open(impl_->participant,
                      cfg_.cmd_vel_type == CmdVelType::TwistStamped
                          ? &geometry_msgs_msg_dds__TwistStamped__desc
                          : &geometry_msgs_msg_dds__Twist__desc,
                      "rt/" + ns + "/cmd_vel", Inbox::Kind::Command, "");
}

bool DdsLink::publish(const formation::Twist2& t, double now) {
  const bool changed = !published_once_ ||
                       std::fabs(t.v - last_published_.v) > cfg_.threshold_v ||
                       std::fabs(t.omega - last_published_.omega) > cfg_.threshold_omega;
  const bool due = now - last_publish_time_ >= cfg_.republish_interval;
  if (!changed && !due) return false;
  geometry_msgs_msg_dds__TwistStamped_ m{};
  m.header.stamp = realtime_stamp();
  m.header.frame_id = const_cast<char*>(impl_->frame_id.c_str());
  m.twist.linear.x = t.v;
  m.twist.angular.z = t.omega;
  if (!impl_->velocity.write(&m)) return false;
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
  bool got = false;
  const double now = realtime_now();
  impl_->leader_velocity.take(counters_, [&](const void* s, double& newest) {
    const auto* m = static_cast<const geometry_msgs_msg_dds__TwistStamped_*>(s);
    const auto& st = m->header.stamp;
    if (!stamp_fresh(st, now, cfg_, newest, counters_)) return;
    const auto& tw = m->twist;
    const double others[4] = {tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y};
    if (!accept(tw.linear.x, tw.angular.z, others, 4)) return;
    newest = stamp_seconds(st.sec, st.nanosec);
    leader_velocity_stamp_ = newest;
    out.v = tw.linear.x;
    out.omega = tw.angular.z;
    got = true;
    ++counters_.received;
  });
  return got;
}

bool DdsLink::publish_plan(const formation::Plan& p, double now) {
  if (!impl_->plan.is_open()) return false;
  const bool changed = plan_departs(p, plan_published_once_ ? &last_plan_ : nullptr,
                                    now - last_plan_time_, cfg_.threshold_v,
                                    cfg_.threshold_omega);
  const bool due = now - last_plan_time_ >= cfg_.republish_interval;
  if (!changed && !due) return false;
  formation_msgs_msg_dds__Plan_ m{};
  m.header.stamp = realtime_stamp();
  m.header.frame_id = const_cast<char*>(impl_->frame_id.c_str());
  plan_to_msg(p, m);
  if (!impl_->plan.write(&m)) return false;
  last_plan_ = p;
  last_plan_time_ = now;
  plan_published_once_ = true;
  ++counters_.plans_published;
  return true;
}

bool DdsLink::take_leader_plan(formation::Plan& out, double& stamp) {
  bool got = false;
  const double now = realtime_now();
  impl_->leader_plan.take(counters_, [&](const void* s, double& newest) {
    const auto* m = static_cast<const formation_msgs_msg_dds__Plan_*>(s);
    const auto& st = m->header.stamp;
    if (!stamp_fresh(st, now, cfg_, newest, counters_)) return;
    const formation::Plan p = plan_from_msg(*m);
    const PlanCheck c = check_plan(p, cfg_);
    if (c != PlanCheck::Ok) {
      ++counters_.plans_rejected;
      last_plan_reject_ = to_string(c);
      return;
    }
    newest = stamp_seconds(st.sec, st.nanosec);
    out = p;
    stamp = newest;
    got = true;
    ++counters_.plans_received;
  });
  return got;
}

bool DdsLink::leader_plan_alive() {
  if (!impl_->leader_plan.is_open()) return true;
  uint64_t lost = 0;  // the leader's loss is counted once, on its velocity topic
  return impl_->leader_plan.alive(lost);
}

bool DdsLink::has_readers() const {
  return impl_->velocity.matched() + impl_->plan.matched() > 0;
}

bool DdsLink::take_cmd_vel(formation::Twist2& out) {
  bool got = false;
  const bool stamped = cfg_.cmd_vel_type == CmdVelType::TwistStamped;
  impl_->cmd_vel.take(counters_, [&](const void* s, double&) {
    // The header of a TwistStamped command is not checked: a teleop's clock is not the
    // robot's, and cmd_vel_timeout_s already bounds how long a command lasts.
    const auto* m = stamped ? &static_cast<const geometry_msgs_msg_dds__TwistStamped_*>(s)->twist
                            : static_cast<const geometry_msgs_msg_dds__Twist_*>(s);
    const double others[4] = {m->linear.y, m->linear.z, m->angular.x, m->angular.y};
    if (!accept(m->linear.x, m->angular.z, others, 4)) return;
    out.v = m->linear.x;
    out.omega = m->angular.z;
    got = true;
    ++counters_.received;
  });
  if (impl_->cmd_vel.is_open()) {
    uint64_t lost = 0;
    (void)impl_->cmd_vel.alive(lost);  // the operator's loss frees the seat; counted
    counters_.liveliness_lost += lost;
  }
  return got;
}

int32_t DdsLink::participant() const noexcept { return impl_->participant; }

const DdsCounters& DdsLink::counters() const noexcept {
  counters_.type_replies_dropped = formation_dds_type_replies_dropped();
  return counters_;
}

bool DdsLink::leader_alive() {
  if (!impl_->leader_velocity.is_open()) return true;
  alive_ = impl_->leader_velocity.alive(counters_.liveliness_lost);
  return alive_;
}

}  // namespace robot
