#pragma once
//! @file dds_link.hpp
//! Robot-to-robot messages over Cyclone DDS with ROS 2 wire names and types:
//!  - publishes its own velocity, geometry_msgs/msg/TwistStamped on
//!    rt/<ns>/formation/velocity: reliable, transient-local, keep-last 1, automatic
//!    liveliness, a lifespan; written only when it changed beyond a threshold, or when
//!    republish_interval_s has passed (so that a late joiner within the lifespan gets it);
//!    its writer's user_data says `formation:ns=<ns>`;
//!  - a follower reads its leader's velocity topic, from ONE writer: the first whose
//!    user_data names the leader's namespace, until that writer loses liveliness or goes;
//!    header.stamp must be within communication.max_stamp_skew_s of the robot's clock;
//!  - publishes its plan (formation::Plan) as formation_msgs/msg/Plan on
//!    rt/<ns>/formation/plan with the same QoS, liveliness, lifespan and user_data,
//!    written when it departs from the last plan sent (plan_link.hpp plan_departs), or
//!    when republish_interval_s has passed; a follower reads its leader's plan topic by
//!    the same rules as the velocity (one writer with the claim, stamps in the window),
//!    and refuses plans with bad values (`plans_rejected`);
//!  - a leader in cmd_vel mode reads geometry_msgs/msg/Twist (or TwistStamped, by
//!    communication.cmd_vel_type) on rt/<ns>/cmd_vel (best
//!    effort, so that it matches both reliable and best-effort publishers), from ONE
//!    operator: the first writer, until it loses liveliness or goes.
//! Samples from any other writer are dropped and counted (`foreign`); so are samples that
//! are non-finite or beyond communication.max_incoming_*, or carry a stamp outside the
//! window (`dropped`, `stamp_rejected`). Without DDS Security this identifies writers, it
//! does not authenticate them (docs/deployment.md, "DDS security"). Nothing here blocks:
//! take() is called once per control period.

#include <cstdint>
#include <memory>
#include <string>

#include <formation/plan.hpp>
#include <formation/types.hpp>

#include "robot/config.hpp"

namespace robot {

struct DdsCounters {
  uint64_t published = 0;       //!< velocity samples written
  uint64_t received = 0;        //!< valid samples taken (velocity or cmd_vel)
  uint64_t dropped = 0;         //!< incoming samples rejected (non-finite / out of range)
  uint64_t stamp_rejected = 0;  //!< incoming samples whose header.stamp is outside the window
  uint64_t foreign = 0;         //!< samples from a writer other than the accepted one
  uint64_t liveliness_lost = 0; //!< times the accepted writer (leader, operator) was lost
  //! XTypes type lookup replies dropped unread (dds_type_lookup_guard.c): each is a peer's
  //! type that this process never asked for and must not parse.
  uint64_t type_replies_dropped = 0;
  uint64_t plans_published = 0;  //!< plan samples written
  uint64_t plans_received = 0;   //!< valid plan samples taken from the leader
  uint64_t plans_rejected = 0;   //!< plan samples of the leader's writer with bad values
};

class DdsLink {
 public:
  //! Creates the participant on cfg.domain (CYCLONEDDS_URI from cfg.cyclone_config; DDS
  //! Security from cfg.security) and the velocity writer on rt/<ns>/formation/velocity.
  //! Throws std::runtime_error.
  DdsLink(const CommConfig& cfg, const std::string& ns);
  ~DdsLink();
  DdsLink(const DdsLink&) = delete;
  DdsLink& operator=(const DdsLink&) = delete;

  //! Follower: reads rt/<leader_ns>/formation/velocity from the leader's own writer.
  void subscribe_leader_velocity(const std::string& leader_ns);
  //! Follower: reads rt/<leader_ns>/formation/plan from the leader's own writer.
  void subscribe_leader_plan(const std::string& leader_ns);
  //! Leader: reads rt/<ns>/cmd_vel from one operator.
  void subscribe_cmd_vel(const std::string& ns);

  //! Publishes `t` if it differs from the last published by more than the thresholds, or
  //! if republish_interval_s passed since then. `now` [s] monotonic. True if written.
  bool publish(const formation::Twist2& t, double now);
  //! Takes every waiting sample; true and `out` = the newest valid one if there was any.
  bool take_leader_velocity(formation::Twist2& out);
  bool take_cmd_vel(formation::Twist2& out);
  //! [s, CLOCK_REALTIME] header.stamp of the newest velocity take_leader_velocity() gave
  //! (-1: none yet).
  double leader_velocity_stamp() const noexcept { return leader_velocity_stamp_; }

  //! Publishes `p` (communication.share_plan) if it departs from the last plan sent (as
  //! it predicts for now; plan_link.hpp plan_departs) or if republish_interval_s passed
  //! since then. `now` [s] monotonic. True if written.
  bool publish_plan(const formation::Plan& p, double now);
  //! Takes every waiting plan sample; true and `out`, `stamp` [s, CLOCK_REALTIME] = the
  //! newest valid one if there was any (out.lag is left to the caller).
  bool take_leader_plan(formation::Plan& out, double& stamp);
  //! leader_alive() for the plan topic.
  bool leader_plan_alive();
  //! The reason the last refused plan was refused ("ok": none yet).
  const char* last_plan_reject() const noexcept { return last_plan_reject_; }
  //! True while a reader (a follower, a ROS 2 tool) is matched on this robot's velocity or
  //! plan writer: someone listens.
  bool has_readers() const;
  //! False once the accepted writer of the leader's topic was lost (liveliness or gone),
  //! until the leader's writer is accepted again; true before any was (staleness covers
  //! that case). Another writer on the topic does not keep it true.
  bool leader_alive();

  const DdsCounters& counters() const noexcept;
  //! The DDS participant (dds_entity_t), for the ROS 2 topics next to these (ros_topics.hpp).
  int32_t participant() const noexcept;
  std::string velocity_topic() const { return velocity_topic_; }
  std::string plan_topic() const { return plan_topic_; }

 private:
  bool accept(double v, double omega, const double* others, int n_others);
  struct Impl;
  std::unique_ptr<Impl> impl_;
  CommConfig cfg_;
  std::string ns_, velocity_topic_, plan_topic_;
  mutable DdsCounters counters_;  // type_replies_dropped is refreshed by counters()
  formation::Twist2 last_published_;
  double last_publish_time_ = -1e9;
  bool published_once_ = false;
  bool alive_ = true;
  double leader_velocity_stamp_ = -1.0;
  formation::Plan last_plan_;           // the last plan written
  double last_plan_time_ = -1e9;        // [s] monotonic, when it was written
  bool plan_published_once_ = false;
  const char* last_plan_reject_ = "ok";
};

}  // namespace robot
