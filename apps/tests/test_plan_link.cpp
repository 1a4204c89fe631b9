// The plan a robot shares next to its velocity, robot side: the message conversion, the
// checks on an incoming plan, the on-change rule, a leader's announced commands, and which
// received plan a follower may use (fake clocks throughout).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "RosMsgs.h"
#include "robot/plan_link.hpp"
#include "robot/plan_msg.hpp"

using formation::Plan;
using formation::Twist2;
using robot::LeaderPlan;
using robot::PlanCheck;

namespace {

Plan ramp(double v, double accel, double v_hi, int steps = 10, double period = 0.1) {
  Plan p;
  p.twist = Twist2{v, 0.2};
  p.accel = accel;
  p.alpha = -0.5;
  p.v_lo = v;
  p.v_hi = v_hi;
  p.omega_lo = -0.3;
  p.omega_hi = 0.2;
  p.period = period;
  p.steps = steps;
  p.hold = 0;
  return p;
}

robot::CommConfig comm() {
  robot::CommConfig c;  // max_incoming_v 3, max_incoming_omega 6
  return c;
}

}  // namespace

TEST(PlanMsg, RoundTripIsExact) {
  Plan p = ramp(0.123456789, 0.4, 0.5);
  p.hold = 3;
  formation_msgs_msg_dds__Plan_ m{};
  robot::plan_to_msg(p, m);
  EXPECT_EQ(m.v, p.twist.v);  // float64 on the wire: nothing rounded
  EXPECT_EQ(m.steps, 10);
  EXPECT_EQ(m.hold, 3);
  const Plan q = robot::plan_from_msg(m);
  EXPECT_EQ(q.twist.v, p.twist.v);
  EXPECT_EQ(q.twist.omega, p.twist.omega);
  EXPECT_EQ(q.accel, p.accel);
  EXPECT_EQ(q.alpha, p.alpha);
  EXPECT_EQ(q.v_lo, p.v_lo);
  EXPECT_EQ(q.v_hi, p.v_hi);
  EXPECT_EQ(q.omega_lo, p.omega_lo);
  EXPECT_EQ(q.omega_hi, p.omega_hi);
  EXPECT_EQ(q.period, p.period);
  EXPECT_EQ(q.steps, p.steps);
  EXPECT_EQ(q.hold, p.hold);
  EXPECT_EQ(q.lag, 0.0);
  EXPECT_EQ(robot::check_plan(q, comm()), PlanCheck::Ok);
}

TEST(PlanMsg, StepsBeyondTheFieldSaturate) {
  Plan p = ramp(0.1, 0.0, 0.1);
  p.steps = 70000;
  p.hold = -2;
  formation_msgs_msg_dds__Plan_ m{};
  robot::plan_to_msg(p, m);
  EXPECT_EQ(m.steps, 65535);
  EXPECT_EQ(m.hold, 0);
  EXPECT_EQ(robot::check_plan(robot::plan_from_msg(m), comm()), PlanCheck::BadSteps);
}

TEST(PlanCheck, EachBadValueIsNamed) {
  const auto cfg = comm();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  auto with = [](auto f) {
    Plan p = ramp(0.2, 0.5, 0.4);
    f(p);
    return p;
  };
  EXPECT_EQ(robot::check_plan(ramp(0.2, 0.5, 0.4), cfg), PlanCheck::Ok);
  EXPECT_EQ(robot::check_plan(with([&](Plan& p) { p.twist.v = nan; }), cfg), PlanCheck::NonFinite);
  EXPECT_EQ(robot::check_plan(with([&](Plan& p) { p.alpha = inf; }), cfg), PlanCheck::NonFinite);
  EXPECT_EQ(robot::check_plan(with([&](Plan& p) { p.period = nan; }), cfg), PlanCheck::NonFinite);
  EXPECT_EQ(robot::check_plan(with([](Plan& p) { p.steps = 0; }), cfg), PlanCheck::BadSteps);
  EXPECT_EQ(robot::check_plan(with([](Plan& p) { p.hold = 10; }), cfg), PlanCheck::BadSteps);
  EXPECT_EQ(robot::check_plan(with([](Plan& p) { p.steps = 10001; }), cfg), PlanCheck::BadSteps);
  EXPECT_EQ(robot::check_plan(with([](Plan& p) { p.period = 0.0; }), cfg), PlanCheck::BadPeriod);
  EXPECT_EQ(robot::check_plan(with([](Plan& p) { p.period = 1e-300; }), cfg),
            PlanCheck::BadPeriod);
  EXPECT_EQ(robot::check_plan(with([](Plan& p) { p.period = 5.0; }), cfg), PlanCheck::BadPeriod);
  EXPECT_EQ(robot::check_plan(with([](Plan& p) { p.v_lo = 0.5; }), cfg), PlanCheck::BadBounds);
  EXPECT_EQ(robot::check_plan(with([](Plan& p) { p.omega_lo = 1.0; }), cfg), PlanCheck::BadBounds);
  EXPECT_EQ(robot::check_plan(with([](Plan& p) { p.v_hi = 100.0; }), cfg), PlanCheck::OutOfRange);
  EXPECT_EQ(robot::check_plan(with([](Plan& p) { p.omega_lo = -7.0; }), cfg),
            PlanCheck::OutOfRange);
  EXPECT_STREQ(robot::to_string(PlanCheck::BadSteps), "bad_steps");
}

TEST(PlanDeparts, KeepingToThePlanSendsNothing) {
  const double tv = 0.01, tw = 0.02;
  const Plan sent = ramp(0.0, 0.5, 0.4);  // 0 -> 0.4 m/s at 0.5 m/s^2, 10 periods of 0.1 s
  EXPECT_TRUE(robot::plan_departs(sent, nullptr, 0.0, tv, tw));  // nothing sent yet
  EXPECT_FALSE(robot::plan_departs(sent, &sent, 0.0, tv, tw));
  // k periods later, the robot's new plan is the old one moved on by k periods.
  auto moved_on = [&](int k) {
    Plan next = sent;
    next.twist = sent.at(k);
    next.v_lo = next.twist.v;
    next.omega_hi = next.twist.omega;
    return next;
  };
  for (int k = 1; k <= 5; ++k)
    EXPECT_FALSE(robot::plan_departs(moved_on(k), &sent, 0.1 * k + 0.004, tv, tw)) << k;
  // At k = 6 the first half of the new plan reaches past the old plan's end (held there),
  // where the new one keeps turning: resent.
  EXPECT_TRUE(robot::plan_departs(moved_on(6), &sent, 0.6, tv, tw));
  // A change of course departs at once.
  Plan other = sent;
  other.accel = 0.2;
  EXPECT_TRUE(robot::plan_departs(other, &sent, 0.0, tv, tw));
  // A change after the first half (periods 0..4 of 10) does not.
  Plan late = sent;
  late.v_hi = 0.45;  // differs from period 9 on
  EXPECT_FALSE(robot::plan_departs(late, &sent, 0.0, tv, tw));
}

TEST(LeaderPlans, CommandsPlanReproducesADelayedRamp) {
  // Constant 0.2 m/s for 3 periods, then +0.05 per period up to 0.4 (clipped), omega 0.
  Twist2 seq[11];
  for (int j = 0; j <= 10; ++j) seq[j] = Twist2{std::min(0.4, 0.2 + 0.05 * std::max(0, j - 3)), 0.0};
  const Plan p = robot::commands_plan(seq, 11, 0.1);
  EXPECT_TRUE(p.valid());
  EXPECT_EQ(p.steps, 10);
  EXPECT_EQ(p.hold, 3);
  EXPECT_NEAR(p.accel, 0.5, 1e-9);
  EXPECT_EQ(p.alpha, 0.0);
  for (int j = 0; j <= 10; ++j) {
    EXPECT_NEAR(p.at(j).v, seq[j].v, 1e-12) << j;
    EXPECT_NEAR(p.at(j).omega, 0.0, 1e-12) << j;
  }
  // Nothing changes: hold steps-1, no rates.
  Twist2 still[11];
  for (auto& s : still) s = Twist2{0.3, 0.1};
  const Plan q = robot::commands_plan(still, 11, 0.1);
  EXPECT_EQ(q.hold, 9);
  EXPECT_EQ(q.accel, 0.0);
  EXPECT_NEAR(q.at(20).omega, 0.1, 1e-12);
}

TEST(LeaderPlans, ScriptPlanAnnouncesTheTurnThroughTheGate) {
  formation::Limits lim;
  lim.v_min = 0.0;
  lim.v_max = 0.5;
  lim.omega_max = 1.0;
  lim.a_max = 0.5;
  lim.alpha_max = 2.0;
  const std::vector<robot::ScriptSegment> script = {{0.3, 0.0, 2.0}, {0.3, 0.5, 2.0}};
  // At t = 1.8 s, going straight at 0.3: the turn starts 4 periods (of 0.05 s) later and
  // ramps at alpha_max (0.1 rad/s per period) up to 0.5.
  const Plan p = robot::script_plan(script, false, 1.8, Twist2{0.3, 0.0}, lim, 0.05);
  EXPECT_TRUE(p.valid());
  EXPECT_EQ(p.hold, 3);
  EXPECT_NEAR(p.alpha, 2.0, 1e-9);
  EXPECT_NEAR(p.omega_hi, 0.5, 1e-12);
  EXPECT_NEAR(p.at(3).omega, 0.0, 1e-12);
  EXPECT_NEAR(p.at(4).omega, 0.1, 1e-9);
  EXPECT_NEAR(p.at(9).omega, 0.5, 1e-9);
  EXPECT_NEAR(p.at(9).v, 0.3, 1e-12);
  EXPECT_EQ(robot::script_twist(script, false, 4.5).v, 0.0);  // after the script: stop
  EXPECT_EQ(robot::script_twist(script, true, 4.5).v, 0.3);   // looped
  const Plan h = robot::held_plan(Twist2{0.2, -0.1}, 0.1);
  EXPECT_TRUE(h.valid());
  EXPECT_EQ(h.steps, 1);
  EXPECT_EQ(h.at(7).omega, -0.1);
}

TEST(LeaderPlan, FreshStaleSupersededLost) {
  LeaderPlan lp(0.01, 0.02);
  EXPECT_EQ(lp.usable(0.0, 1000.0, 2.5), nullptr);
  EXPECT_EQ(lp.state(), LeaderPlan::State::None);
  const Plan sent = ramp(0.0, 0.5, 0.4);
  lp.received(sent, 1000.0, 0.0);
  const Plan* p = lp.usable(0.05, 1000.07, 2.5);
  ASSERT_NE(p, nullptr);
  EXPECT_NEAR(p->lag, 0.07, 1e-9);
  EXPECT_EQ(lp.usable(0.0, 999.0, 2.5)->lag, 0.0);  // a stamp ahead of this clock: lag 0
  // The leader's velocity as the plan says, three periods on (a few ms late): kept.
  lp.velocity(sent.at(3), 1000.303);
  ASSERT_NE(lp.usable(0.3, 1000.31, 2.5), nullptr);
  // Not what it says: the leader changed course; the old plan is dropped until a new one.
  lp.velocity(Twist2{0.0, 0.0}, 1000.4);
  EXPECT_EQ(lp.usable(0.4, 1000.41, 2.5), nullptr);
  EXPECT_EQ(lp.state(), LeaderPlan::State::Superseded);
  EXPECT_EQ(lp.superseded(), 1u);
  // A plan older than the newest velocity, arriving late and departing from it: not used.
  lp.received(sent, 1000.0, 0.45);
  EXPECT_EQ(lp.usable(0.45, 1000.46, 2.5), nullptr);
  EXPECT_EQ(lp.superseded(), 2u);
  // A newer plan is used; after the staleness it is not.
  lp.received(ramp(0.0, 0.0, 0.0), 1000.5, 0.5);
  ASSERT_NE(lp.usable(2.9, 1002.9, 2.5), nullptr);
  EXPECT_EQ(lp.usable(3.1, 1003.1, 2.5), nullptr);
  EXPECT_EQ(lp.state(), LeaderPlan::State::Stale);
  lp.received(ramp(0.0, 0.0, 0.0), 1003.1, 3.1);
  lp.lost();
  EXPECT_EQ(lp.usable(3.2, 1003.2, 2.5), nullptr);
  EXPECT_EQ(lp.state(), LeaderPlan::State::Lost);
}

namespace {
const std::string kScriptLeader =
    "robot: {id: 1, role: leader}\nleader: {script: [{v: 0.1, duration_s: 1}]}\n";
std::string config_error_key(const std::string& yaml) {
  try {
    (void)robot::parse_config(yaml);
  } catch (const robot::ConfigError& e) {
    return e.key();
  }
  return "";
}
}  // namespace

TEST(PlanConfig, LeadsAndSharePlanKeys) {
  constexpr int kAuto = robot::RobotConfig::kLeadsAuto;
  const auto c = robot::parse_config(kScriptLeader);
  EXPECT_EQ(c.leads, kAuto);
  EXPECT_TRUE(c.comm.share_plan);
  EXPECT_EQ(robot::parse_config(kScriptLeader + "controller: {leads: true}\n").leads, 1);
  EXPECT_EQ(robot::parse_config(kScriptLeader + "controller: {leads: false}\n").leads, 0);
  EXPECT_EQ(robot::parse_config(kScriptLeader + "controller: {leads: 3}\n").leads, 3);
  EXPECT_EQ(config_error_key(kScriptLeader + "controller: {leads: -1}\n"), "controller.leads");
  EXPECT_FALSE(
      robot::parse_config(kScriptLeader + "communication: {share_plan: false}\n").comm.share_plan);
  EXPECT_EQ(config_error_key(kScriptLeader + "controller: {leads: sometimes}\n"),
            "controller.leads");
  EXPECT_EQ(config_error_key(kScriptLeader + "communication: {share_plan: 3}\n"),
            "communication.share_plan");
  // --check prints them, and what it prints parses to the same.
  const auto back = robot::parse_config(robot::to_yaml(
      robot::parse_config(kScriptLeader + "controller: {leads: false}\n"
                          "communication: {share_plan: false}\n")));
  EXPECT_EQ(back.leads, 0);
  EXPECT_FALSE(back.comm.share_plan);
}

TEST(ControllerConfig, EveryControllerOptionAndAvoidanceWithTheSimulatorsNames) {
  const auto c = robot::parse_config(
      kScriptLeader +
      "controller: {m: 12, weight_omega: 0.02, weight_heading: 0.05, weight_heading_near: 0.02,\n"
      "  weight_heading_leaf: 0.0, heading_own_rate: 0.5, heading_band: 0.2, leads: 2}\n"
      "avoidance: {enabled: true, safe_distance_m: 0.7, weight: 40, horizon_s: 1.0}\n");
  EXPECT_EQ(c.controller.horizon, 12);
  EXPECT_DOUBLE_EQ(c.controller.weight_omega, 0.02);
  EXPECT_DOUBLE_EQ(c.controller.weight_heading, 0.05);
  EXPECT_DOUBLE_EQ(c.controller.weight_heading_near, 0.02);
  EXPECT_DOUBLE_EQ(c.controller.weight_heading_leaf, 0.0);
  EXPECT_DOUBLE_EQ(c.controller.heading_own_rate, 0.5);
  EXPECT_DOUBLE_EQ(c.controller.heading_band, 0.2);
  EXPECT_EQ(c.leads, 2);
  EXPECT_TRUE(c.avoidance.enabled);
  EXPECT_DOUBLE_EQ(c.controller.safe_distance, 0.7);
  EXPECT_DOUBLE_EQ(c.controller.weight_separation, 40.0);
  // --check's YAML reads back to the same
  const auto back = robot::parse_config(robot::to_yaml(c));
  EXPECT_EQ(back.controller.horizon, 12);
  EXPECT_DOUBLE_EQ(back.controller.weight_omega, 0.02);
  EXPECT_EQ(back.leads, 2);
  EXPECT_TRUE(back.avoidance.enabled);
  EXPECT_DOUBLE_EQ(back.controller.safe_distance, 0.7);
  // named errors
  EXPECT_EQ(config_error_key(kScriptLeader + "controller: {m: 5, horizon: 5}\n"), "controller.m");
  EXPECT_EQ(config_error_key(kScriptLeader + "controller: {weight_omega: -1}\n"),
            "controller.weight_omega");
  EXPECT_EQ(config_error_key(kScriptLeader +
                             "avoidance: {safe_distance_m: 0.4, contact_distance_m: 0.45}\n"),
            "avoidance.contact_distance_m");
  // unsaid, the contact distance follows a safe distance set below its default
  EXPECT_DOUBLE_EQ(
      robot::parse_config(kScriptLeader + "avoidance: {safe_distance_m: 0.4}\n").controller.contact_distance,
      0.4);
  EXPECT_EQ(config_error_key(kScriptLeader + "avoidance: {enable: true}\n"), "avoidance.enable");
}
