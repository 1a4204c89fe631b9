// robot.clock and the dds: camera source (issue 25): parsed, checked, written back, and
// the ROS clock's time as the process's clock.
#include <gtest/gtest.h>

#include <atomic>
#include <string>

#include "robot/config.hpp"
#include "robot/dds_camera.hpp"
#include "robot/sim_clock.hpp"

using robot::ConfigError;
using robot::parse_config;

namespace {

std::string follower(const std::string& robot_extra, const std::string& source,
                     const std::string& comm = "") {
  return "robot: {id: 2, role: follower" + robot_extra + "}\n"
         "follower: {leader_id: 1, slot: {l_m: 0.8, phi_deg: 150}, mark_spec: mark.json}\n"
         "cameras:\n  - {source: \"" + source + "\", camera_info: camera_front.yaml}\n"
         "drive: {driver: \"null\"}\n" + comm;
}

std::string error_of(const std::string& yaml) {
  try {
    parse_config(yaml, FORMATION_ROBOT_CONFIG_DIR);
  } catch (const ConfigError& e) {
    return e.key() + " = " + e.value() + ": " + e.problem();
  }
  return "(no error)";
}

}  // namespace

TEST(SilSources, ClockDefaultsToMonotonicAndRoundTrips) {
  auto c = parse_config(follower("", "dds:/robot2/cam0/image_raw"), FORMATION_ROBOT_CONFIG_DIR);
  EXPECT_EQ(c.clock, robot::RobotConfig::Clock::Monotonic);
  EXPECT_EQ(c.cameras[0].source, "dds:/robot2/cam0/image_raw");  // kept, not made a path
  auto r = parse_config(follower(", clock: ros", "dds:robot2/cam0/image_raw"), FORMATION_ROBOT_CONFIG_DIR);
  EXPECT_EQ(r.clock, robot::RobotConfig::Clock::Ros);
  auto back = parse_config(robot::to_yaml(r), FORMATION_ROBOT_CONFIG_DIR);
  EXPECT_EQ(back.clock, robot::RobotConfig::Clock::Ros);
  EXPECT_EQ(back.cameras[0].source, "dds:robot2/cam0/image_raw");
}

TEST(SilSources, BadValuesNameTheKey) {
  EXPECT_EQ(error_of(follower(", clock: sim", "dds:/a/b")).rfind("robot.clock = sim", 0), 0u);
  for (const char* bad : {"dds:", "dds:/", "dds:/2robot/image", "dds:/a//b", "dds:/a/b/", "dds:/a b"})
    EXPECT_EQ(error_of(follower("", bad)).rfind(std::string("cameras[0].source = ") + bad, 0), 0u)
        << error_of(follower("", bad));
  // Without DDS a follower must also assume a still leader, or that check speaks first.
  const std::string off =
      "communication: {enabled: false}\nsafety: {require_leader_velocity: false}\n";
  const std::string clock_off = error_of(follower(", clock: ros", "dds:/a/b", off));
  EXPECT_EQ(clock_off.rfind("robot.clock = ros: needs communication.enabled", 0), 0u) << clock_off;
  const std::string camera_off = error_of(follower("", "dds:/a/b", off));
  EXPECT_EQ(camera_off.rfind("cameras[0].source = dds:/a/b: needs communication.enabled", 0), 0u)
      << camera_off;
}

TEST(SilSources, TopicsFollowRos2Naming) {
  EXPECT_TRUE(robot::is_dds_source("dds:/x"));
  EXPECT_FALSE(robot::is_dds_source("/dev/video0"));
  EXPECT_EQ(robot::dds_camera_topic("dds:/robot2/cam0/image_raw"), "rt/robot2/cam0/image_raw");
  EXPECT_EQ(robot::dds_camera_topic("dds:robot2/cam0/image_raw"), "rt/robot2/cam0/image_raw");
}

TEST(SilSources, MonotonicClockWithoutARosClock) {
  const double a = robot::clock_now();
  std::atomic<bool> stop{false};
  robot::clock_sleep_until(a + 0.02, stop);
  EXPECT_GE(robot::clock_now(), a + 0.02);
  EXPECT_GT(robot::stamp_now(), 1.6e9);  // CLOCK_REALTIME
}
