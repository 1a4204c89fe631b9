// The scenario vocabulary in a robot's config: limits under the simulator's names and the
// leader's path as scenario segments (issue 25, section 3; docs/deployment.md).
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "robot/config.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;
const std::string kLeader =
    "robot: {id: 1, role: leader, period_s: 0.1}\n"
    "limits: {v_min: 0.0, v_max: 0.6, omega_max: 1.5, a_max: 0.5, alpha_max: 3.0}\n";

std::string error_key(const std::string& yaml) {
  try {
    (void)robot::parse_config(yaml);
  } catch (const robot::ConfigError& e) {
    return e.key();
  }
  return "";
}

std::string error_text(const std::string& yaml) {
  try {
    (void)robot::parse_config(yaml);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(LeaderPath, ScenarioSegmentsBecomeTheScript) {
  const auto c = robot::parse_config(
      kLeader +
      "leader:\n  loop: false\n  path:\n"
      "    - {type: line, speed_m_s: 0.3, duration_s: 10}\n"
      "    - {type: line, speed_m_s: 0.2, distance_m: 1.0}\n"
      "    - {type: arc, speed_m_s: 0.3, radius_m: 3.0, angle_deg: 90}\n"
      "    - {type: circle, speed_m_s: 0.3, radius_m: -2.0}\n"
      "    - {type: stop, duration_s: 4}\n"
      "    - {type: twist, speed_m_s: 0.1, omega_deg_s: 10, duration_s: 2}\n"
      "    - {type: sine, speed_m_s: 0.2, omega_amp_deg_s: 20, period_s: 1.0, duration_s: 0.5}\n");
  ASSERT_EQ(c.script.size(), 6u + 5u);  // the sine: one entry per 0.1 s period
  EXPECT_DOUBLE_EQ(c.script[0].v, 0.3);
  EXPECT_DOUBLE_EQ(c.script[0].duration, 10.0);
  EXPECT_DOUBLE_EQ(c.script[1].duration, 5.0);
  EXPECT_NEAR(c.script[2].omega, 0.1, 1e-12);                  // v / radius, left
  EXPECT_NEAR(c.script[2].duration, kPi / 2 * 3.0 / 0.3, 1e-9);
  EXPECT_NEAR(c.script[3].omega, -0.15, 1e-12);                // right, one turn
  EXPECT_NEAR(c.script[3].duration, 2 * kPi * 2.0 / 0.3, 1e-9);
  EXPECT_DOUBLE_EQ(c.script[4].v, 0.0);
  EXPECT_DOUBLE_EQ(c.script[4].duration, 4.0);
  EXPECT_NEAR(c.script[5].omega, 10 * kPi / 180, 1e-12);
  for (int k = 0; k < 5; ++k) {  // in the middle of each period
    const double tau = (k + 0.5) * 0.1;
    EXPECT_NEAR(c.script[6 + k].omega, 20 * kPi / 180 * std::sin(2 * kPi * tau), 1e-12) << k;
    EXPECT_NEAR(c.script[6 + k].duration, 0.1, 1e-12);
  }
  // the scenario's default ramps (docs/simulator.md), not the robot's limits
  EXPECT_DOUBLE_EQ(c.leader_accel, 0.25);
  EXPECT_NEAR(c.leader_alpha, 60 * kPi / 180, 1e-12);
  // --check prints the resolved script and ramps (9 significant digits), which parse back
  // to the same
  const auto back = robot::parse_config(robot::to_yaml(c));
  ASSERT_EQ(back.script.size(), c.script.size());
  for (std::size_t i = 0; i < c.script.size(); ++i) {
    EXPECT_NEAR(back.script[i].omega, c.script[i].omega, 1e-8);
    EXPECT_NEAR(back.script[i].duration, c.script[i].duration, 1e-8 * c.script[i].duration);
  }
  EXPECT_NEAR(back.leader_accel, 0.25, 1e-12);
  EXPECT_NEAR(back.leader_alpha, c.leader_alpha, 1e-9);
}

TEST(LeaderPath, RampsDefaultToTheLimitsWithAScriptAndCanBeSet) {
  const auto s = robot::parse_config(kLeader + "leader: {script: [{v: 0.1, duration_s: 1}]}\n");
  EXPECT_DOUBLE_EQ(s.leader_accel, 0.5);
  EXPECT_DOUBLE_EQ(s.leader_alpha, 3.0);
  const auto p = robot::parse_config(kLeader +
                                     "leader: {accel_m_s2: 0.4, alpha_deg_s2: 90,\n"
                                     "  path: [{type: line, speed_m_s: 0.3, duration_s: 1}]}\n");
  EXPECT_DOUBLE_EQ(p.leader_accel, 0.4);
  EXPECT_NEAR(p.leader_alpha, kPi / 2, 1e-12);
  EXPECT_EQ(error_key(kLeader + "leader: {accel_m_s2: 0.6, script: [{v: 0.1, duration_s: 1}]}\n"),
            "leader.accel_m_s2");  // beyond limits.a_max
}

TEST(LeaderPath, MistakesNameTheSegmentAndKey) {
  const std::string pre = kLeader + "leader:\n  path:\n    - ";
  EXPECT_EQ(error_key(pre + "{type: line, speed_m_s: 0.3, radius_m: 2, duration_s: 1}\n"),
            "leader.path[0].radius_m");
  EXPECT_NE(error_text(pre + "{type: line, speed_m_s: 0.3, radius_m: 2, duration_s: 1}\n")
                .find("is not a key of a line segment"),
            std::string::npos);
  EXPECT_EQ(error_key(pre + "{type: line, speed_m_s: 0.3, distance_m: 1, duration_s: 1}\n"),
            "leader.path[0].distance_m");
  EXPECT_EQ(error_key(pre + "{type: spiral, duration_s: 1}\n"), "leader.path[0].type");
  EXPECT_EQ(error_key(pre + "{type: arc, speed_m_s: 0.3, radius_m: 0, angle_deg: 90}\n"),
            "leader.path[0].radius_m");
  EXPECT_EQ(error_key(pre + "{type: arc, speed_m_s: 0.6, radius_m: 0.2, angle_deg: 90}\n"),
            "leader.path[0]");  // 3 rad/s > omega_max
  EXPECT_EQ(error_key(pre + "{type: line, speed_m_s: 0.9, duration_s: 1}\n"),
            "leader.path[0].speed_m_s");  // > v_max
  EXPECT_EQ(error_key(pre + "{type: sine, speed_m_s: 0.2, omega_amp_deg_s: 100, period_s: 1, "
                            "duration_s: 1}\n"),
            "leader.path[0]");  // 100 deg/s > omega_max
  EXPECT_EQ(error_key(kLeader + "leader: {path: [], script: [{v: 0.1, duration_s: 1}]}\n"),
            "leader.path");
  EXPECT_EQ(error_key(kLeader + "leader: {path: []}\n"), "leader.path");
}

TEST(Limits, TheScenarioNamesAreAccepted) {
  const auto c = robot::parse_config(
      "robot: {id: 1, role: leader}\n"
      "limits: {v_min_m_s: 0.0, v_max_m_s: 0.4, omega_max_rad_s: 1.0, a_max_m_s2: 0.3,\n"
      "  alpha_max_rad_s2: 2.0}\n"
      "leader: {path: [{type: line, speed_m_s: 0.3, duration_s: 1}]}\n");
  EXPECT_DOUBLE_EQ(c.controller.limits.v_max, 0.4);
  EXPECT_DOUBLE_EQ(c.controller.limits.omega_max, 1.0);
  EXPECT_DOUBLE_EQ(c.controller.limits.a_max, 0.3);
  EXPECT_DOUBLE_EQ(c.controller.limits.alpha_max, 2.0);
  EXPECT_EQ(error_key("robot: {id: 1, role: leader}\nlimits: {v_max: 0.4, v_max_m_s: 0.4}\n"
                      "leader: {script: [{v: 0.1, duration_s: 1}]}\n"),
            "limits.v_max_m_s");
  EXPECT_EQ(error_key("robot: {id: 1, role: leader}\nlimits: {v_max_m_s: 0.4, v_min_m_s: 0.5}\n"
                      "leader: {script: [{v: 0.1, duration_s: 1}]}\n"),
            "limits.v_max");
}

}  // namespace
