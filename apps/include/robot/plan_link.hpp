#pragma once
//! @file plan_link.hpp
//! The plan a robot shares next to its velocity (formation::Plan, cpp/include/formation/
//! plan.hpp), robot side: the checks on an incoming plan, when to send one (on change, as
//! the simulator's python/formation/sim/comms.py does), what a leader announces (its
//! script's next commands, or its cmd_vel command held), and which received plan a
//! follower may use. Pure: time is an argument, nothing here touches DDS (dds_link.cpp
//! carries the messages, formation_msgs/msg/Plan on rt/<ns>/formation/plan).

#include <cstdint>
#include <vector>

#include <formation/plan.hpp>
#include <formation/types.hpp>

#include "robot/config.hpp"

namespace robot {

//! The verdict on an incoming plan's values.
enum class PlanCheck {
  Ok = 0,
  NonFinite = 1,   //!< a field is NaN or infinite
  BadSteps = 2,    //!< steps outside [1, kMaxPlanSteps], or hold outside [0, steps)
  BadPeriod = 3,   //!< period outside [kMinPlanPeriod, kMaxPlanPeriod]
  BadBounds = 4,   //!< v_lo > v_hi or omega_lo > omega_hi
  OutOfRange = 5,  //!< a speed beyond max_incoming_v or a turn rate beyond max_incoming_omega
};
const char* to_string(PlanCheck c) noexcept;

//! Longest plan accepted: formation::Plan::valid()'s bound.
constexpr int kMaxPlanSteps = 10000;
//! [s] shortest and longest period accepted: robot.period_s's range, widened. The lower
//! bound also keeps a plan's period index (lag / period) within an int.
constexpr double kMinPlanPeriod = 0.001;
constexpr double kMaxPlanPeriod = 2.0;

//! Checks an incoming plan (its lag is the receiver's, not checked here). Every speed
//! (v, v_lo, v_hi) within communication.max_incoming_v and every turn rate within
//! max_incoming_omega, as for an incoming velocity; accel and alpha only finite (the
//! plan clips its velocities to the bounds).
PlanCheck check_plan(const formation::Plan& p, const CommConfig& cfg) noexcept;

//! The on-change rule (comms.py Network._plan_changed): true when `next` departs by more
//! than `threshold_v` [m/s] or `threshold_omega` [rad/s], at some period of its first half,
//! from what `sent` (sent `age` [s] ago, held after its end) says for the same periods;
//! true when nothing was sent (`sent` nullptr). A robot that keeps doing what it announced
//! sends nothing new.
bool plan_departs(const formation::Plan& next, const formation::Plan* sent, double age,
                  double threshold_v, double threshold_omega) noexcept;

//! Periods a leader's plan covers (as a follower's plan covers its horizon; the
//! simulator's LeaderAgent.PLAN_STEPS).
constexpr int kLeaderPlanSteps = 10;

//! A leader's plan from its own next commands: seq[0] the command of this period, seq[j]
//! the one j periods later (n >= 2 entries; the plan covers n - 1 periods). Per component
//! the first change among them is announced (held until it starts, `hold`, then its rate),
//! clipped to the range the commands span, as LeaderAgent.plan does in the simulator: a
//! ramp to a new velocity is exact even when it starts later in the horizon.
formation::Plan commands_plan(const formation::Twist2* seq, int n, double period) noexcept;

//! The scripted velocity at `t` [s] since the start (`loop`: the script repeats; after a
//! script that does not loop: zero).
formation::Twist2 script_twist(const std::vector<ScriptSegment>& script, bool loop,
                               double t) noexcept;

//! A scripted leader's plan at `t` [s]: `cmd` (this period's command), then the script's
//! next kLeaderPlanSteps commands through the same gate as the loop's (limits'
//! acceleration window over `period`).
formation::Plan script_plan(const std::vector<ScriptSegment>& script, bool loop, double t,
                            const formation::Twist2& cmd, const formation::Limits& limits,
                            double period) noexcept;

//! A leader that knows only its current command (cmd_vel): that command, one period.
formation::Plan held_plan(const formation::Twist2& cmd, double period) noexcept;

//! What a follower knows of its leader's plan, and whether it may use it: the newest
//! valid plan from the leader's accepted writer, while it is fresh (taken within the
//! staleness of the velocity, safety.velocity_stale_s) and not outdated by the leader's
//! newer velocity.
class LeaderPlan {
 public:
  //! `threshold_v` [m/s], `threshold_omega` [rad/s]: how far the leader's velocity may be
  //! from what its plan says (communication.threshold_*, the sender's on-change rule).
  LeaderPlan(double threshold_v, double threshold_omega) noexcept
      : thr_v_(threshold_v), thr_w_(threshold_omega) {}

  enum class State {
    None = 0,        //!< no plan taken yet (or dropped since)
    Fresh = 1,       //!< usable
    Stale = 2,       //!< none taken for longer than the staleness
    Superseded = 3,  //!< a newer velocity departs from it: the leader changed course
    Lost = 4,        //!< the leader's plan writer lost liveliness or went
  };

  //! A plan that passed the checks, stamped `stamp` [s, CLOCK_REALTIME], taken at `t`
  //! [s, monotonic]. A stamp older than the newest velocity's is checked against that
  //! velocity at once.
  void received(const formation::Plan& p, double stamp, double t) noexcept;
  //! The leader's newest velocity `v`, stamped `stamp`. A plan older than it is kept only
  //! while it says the same for the velocity's period, within the thresholds: a leader
  //! keeping to its plan need not resend it; one that changed course sends a new plan,
  //! and until that arrives the old one is wrong.
  void velocity(const formation::Twist2& v, double stamp) noexcept;
  //! The leader's plan writer was lost: the plan is dropped.
  void lost() noexcept;
  //! The plan to use at monotonic `t` [s] and CLOCK_REALTIME `now` [s], with lag = now -
  //! stamp (at least 0): nullptr when there is none, when it is superseded, or when it
  //! was taken more than `stale_s` [s] ago.
  const formation::Plan* usable(double t, double now, double stale_s) noexcept;

  State state() const noexcept { return state_; }
  //! Plans dropped because a newer velocity departed from them.
  uint64_t superseded() const noexcept { return superseded_; }
  //! [s, CLOCK_REALTIME] stamp of the plan held (meaningful when one is held).
  double stamp() const noexcept { return stamp_; }

 private:
  bool departs(const formation::Twist2& v, double v_stamp) const noexcept;

  formation::Plan plan_;
  bool have_ = false;
  double stamp_ = 0.0, taken_ = 0.0;
  formation::Twist2 vel_;
  double vel_stamp_ = -1.0;  // -1: no velocity yet
  double thr_v_, thr_w_;
  State state_ = State::None;
  uint64_t superseded_ = 0;
};

const char* to_string(LeaderPlan::State s) noexcept;

}  // namespace robot
