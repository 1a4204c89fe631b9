// The values behind the ROS 2 topics that are computed, not copied: odometry from the
// wheel speeds sent (the inverse of wheel_speeds(), then the exact arc of eq. 4), and the
// safety state's reasons.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include <formation/predictor.hpp>

#include "robot/driver.hpp"
#include "robot/ros_topics.hpp"

using robot::DriveConfig;
using robot::WheelOdometry;

TEST(WheelOdometry, InvertsWheelSpeedsAndIntegratesTheArc) {
  DriveConfig d;
  d.wheel_radius = 0.06;
  d.wheel_separation = 0.31;
  d.direction[0] = 1.0;
  d.direction[1] = -1.0;
  WheelOdometry odo(d);
  const formation::Twist2 cmd{0.3, 0.7};
  odo.update(robot::wheel_speeds(cmd.v, cmd.omega, d), 0.0);  // first period: no motion yet
  EXPECT_NEAR(odo.twist().v, 0.3, 1e-12);
  EXPECT_NEAR(odo.twist().omega, 0.7, 1e-12);
  EXPECT_EQ(odo.pose().x, 0.0);
  for (int i = 0; i < 10; ++i) odo.update(robot::wheel_speeds(cmd.v, cmd.omega, d), 0.1);
  // Ten periods of the same twist: one arc of 1 s.
  const formation::Pose2 want = formation::predict(formation::Pose2{}, cmd, 1.0);
  EXPECT_NEAR(odo.pose().x, want.x, 1e-12);
  EXPECT_NEAR(odo.pose().y, want.y, 1e-12);
  EXPECT_NEAR(odo.pose().theta, want.theta, 1e-12);
  // Zero wheels (a stopped or faulted driver): the pose stays after the last period.
  odo.update(robot::WheelSpeeds{}, 0.1);
  const formation::Pose2 held = odo.pose();
  odo.update(robot::WheelSpeeds{}, 0.5);
  EXPECT_EQ(odo.pose().x, held.x);
  EXPECT_EQ(odo.twist().v, 0.0);
  odo.update(robot::WheelSpeeds{}, NAN);  // a bad dt moves nothing
  EXPECT_EQ(odo.pose().y, held.y);
}

TEST(SafetyReason, EveryModeButOkSaysWhy) {
  using robot::SafetyMode;
  EXPECT_STREQ(robot::safety_reason(SafetyMode::Ok, "x"), "");
  for (SafetyMode m : {SafetyMode::Coasting, SafetyMode::LeaderLost, SafetyMode::VelocityStale,
                       SafetyMode::LivelinessLost, SafetyMode::CmdVelTimeout,
                       SafetyMode::Shutdown})
    EXPECT_GT(std::strlen(robot::safety_reason(m, nullptr)), 5u);
  EXPECT_STREQ(robot::safety_reason(SafetyMode::DriverFault, "axis 0: heartbeat lost"),
               "axis 0: heartbeat lost");
}
