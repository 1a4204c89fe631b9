// Config validation: every error names the key, the value and the problem.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>

#include <formation/geometry.hpp>

#include "robot/config.hpp"
#include "robot/driver.hpp"
#include "robot/vision.hpp"

using robot::ConfigError;
using robot::parse_config;

namespace {

const std::string kLeader = R"(
robot: {id: 1, role: leader}
leader:
  script:
    - {v: 0.3, omega: 0.0, duration_s: 2}
drive: {driver: "null"}
)";

std::string error_key(const std::string& yaml) {
  try {
    parse_config(yaml, FORMATION_ROBOT_CONFIG_DIR);
  } catch (const ConfigError& e) {
    return e.key();
  }
  return "(no error)";
}

}  // namespace

TEST(Config, LeaderDefaults) {
  auto c = parse_config(kLeader);
  EXPECT_EQ(c.id, 1);
  EXPECT_EQ(c.ns, "robot1");
  EXPECT_EQ(c.role, robot::Role::Leader);
  EXPECT_DOUBLE_EQ(c.period, 0.1);
  ASSERT_EQ(c.script.size(), 1u);
  EXPECT_DOUBLE_EQ(c.script[0].v, 0.3);
  EXPECT_DOUBLE_EQ(c.controller.period, 0.1);
}

TEST(Config, ExampleFilesLoad) {
  auto f = robot::load_config(std::string(FORMATION_ROBOT_CONFIG_DIR) + "/follower.yaml");
  EXPECT_EQ(f.role, robot::Role::Follower);
  EXPECT_EQ(f.leader_ns, "robot1");
  EXPECT_NEAR(f.slot.phi, 150.0 * 3.14159265358979 / 180.0, 1e-9);
  ASSERT_EQ(f.cameras.size(), 1u);
  EXPECT_EQ(f.drive.driver, "odrive_can");
  EXPECT_DOUBLE_EQ(f.min_azimuth_margin, 0.05);
  EXPECT_DOUBLE_EQ(parse_config(robot::to_yaml(f)).min_azimuth_margin, 0.05);
  auto l = robot::load_config(std::string(FORMATION_ROBOT_CONFIG_DIR) + "/leader.yaml");
  EXPECT_EQ(l.script.size(), 4u);
  // The resolved config round-trips through --check's YAML.
  auto again = parse_config(robot::to_yaml(l));
  EXPECT_EQ(again.script.size(), 4u);
  EXPECT_DOUBLE_EQ(again.controller.limits.a_max, l.controller.limits.a_max);
}

TEST(Config, ErrorsNameKeyValueAndProblem) {
  try {
    parse_config(kLeader + "drive_extra: 1\n");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "drive_extra");
    EXPECT_NE(std::string(e.what()).find("unknown key"), std::string::npos);
  }
  try {
    parse_config(R"(
robot: {id: 1, role: leader}
leader: {script: [{v: 0.1, duration_s: 1}]}
drive: {wheel_radius_m: -0.05}
)");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "drive.wheel_radius_m");
    EXPECT_EQ(e.value(), "-0.05");
    EXPECT_NE(e.problem().find("(0, 5]"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("drive.wheel_radius_m = -0.05"), std::string::npos);
  }
}

TEST(Config, EachKeyIsChecked) {
  EXPECT_EQ(error_key("robot: {role: leader}"), "robot.id");
  EXPECT_EQ(error_key("robot: {id: 300, role: leader}"), "robot.id");
  EXPECT_EQ(error_key("robot: {id: 1, role: boss}"), "robot.role");
  EXPECT_EQ(error_key("robot: {id: 1, role: leader, period_s: 0}"), "robot.period_s");
  EXPECT_EQ(error_key("robot: {id: 1, role: leader}\nleader: {source: script}"), "leader.script");
  EXPECT_EQ(error_key("robot: {id: 1, role: leader}\nleader: {script: [{v: 9, duration_s: 1}]}"),
            "leader.script[0].v");
  EXPECT_EQ(error_key(kLeader + "limits: {v_max: 1, v_min: 2}"), "limits.v_max");
  EXPECT_EQ(error_key(kLeader + "limits: {a_max: .nan}"), "limits.a_max");
  EXPECT_EQ(error_key(kLeader + "limits: {a_max: fast}"), "limits.a_max");
  EXPECT_EQ(error_key(kLeader + "controller: {horizon: 0}"), "controller.horizon");
  EXPECT_EQ(error_key(kLeader + "controller: {refine_samples: 4}"), "controller.refine_samples");
  EXPECT_EQ(error_key(kLeader + "controller: {method: magic}"), "controller.method");
  EXPECT_EQ(error_key(R"(
robot: {id: 1, role: leader}
leader: {script: [{v: 0.1, duration_s: 1}]}
drive: {direction: [1, 0.5]}
)"),
            "drive.direction[1]");
  EXPECT_EQ(error_key(R"(
robot: {id: 1, role: leader}
leader: {script: [{v: 0.1, duration_s: 1}]}
drive: {driver: odrive_ascii}
)"),
            "drive.port");
  EXPECT_EQ(error_key(R"(
robot: {id: 1, role: leader, period_s: 0.3}
leader: {script: [{v: 0.1, duration_s: 1}]}
drive: {driver: odrive_ascii, port: /dev/ttyACM0, watchdog_timeout_s: 0.5}
)"),
            "drive.watchdog_timeout_s");
  EXPECT_EQ(error_key(R"(
robot: {id: 1, role: leader, period_s: 0.3}
leader: {script: [{v: 0.1, duration_s: 1}]}
drive: {driver: odrive_can, heartbeat_timeout_s: 0.5}
)"),
            "drive.heartbeat_timeout_s");
  EXPECT_EQ(error_key(R"(
robot: {id: 1, role: leader}
leader: {script: [{v: 0.1, duration_s: 1}]}
drive: {node_ids: [3, 64]}
)"),
            "drive.node_ids[1]");
  EXPECT_EQ(error_key(R"(
robot: {id: 1, role: leader}
leader: {script: [{v: 0.1, duration_s: 1}]}
drive: {can: {interface: usb}}
)"),
            "drive.can.interface");
  EXPECT_EQ(error_key(kLeader + "communication: {lifespan_s: 0.5, republish_interval_s: 1}"),
            "communication.lifespan_s");
  EXPECT_EQ(error_key("robot: {id: 2, role: follower}"), "follower");
  EXPECT_EQ(error_key("robot: {id: 2, role: follower}\nfollower: {leader_id: 2}"),
            "follower.leader_id");
  EXPECT_EQ(error_key("robot: {id: 2, role: follower}\nfollower: {leader_id: 1, slot: {l_m: 0.8}}"),
            "follower.slot.phi_deg");
  EXPECT_EQ(error_key(R"(
robot: {id: 2, role: follower}
follower: {leader_id: 1, slot: {l_m: 0.8, phi_deg: 180}, mark_spec: mark.json}
cameras: [{source: /dev/video0, camera_info: missing.yaml}]
)"),
            "cameras[0].camera_info");
  EXPECT_EQ(error_key(R"(
robot: {id: 2, role: follower}
follower: {leader_id: 1, slot: {l_m: 0.8, phi_deg: 180}, mark_spec: mark.json}
cameras: [{source: /dev/video0, camera_info: camera_front.yaml, mount: {yaw: 3}}]
)"),
            "cameras[0].mount.yaw");
  EXPECT_EQ(error_key(R"(
robot: {id: 2, role: follower}
follower: {leader_id: 1, slot: {l_m: 0.8, phi_deg: 180}, mark_spec: mark.json}
cameras: []
)"),
            "cameras");
  EXPECT_EQ(error_key(R"(
robot: {id: 2, role: follower}
follower: {leader_id: 1, slot: {l_m: 0.8, phi_deg: 180}, mark_spec: mark.json, min_azimuth_margin: 1.5}
cameras: [{source: /dev/video0, camera_info: camera_front.yaml}]
)"),
            "follower.min_azimuth_margin");
  EXPECT_EQ(error_key("robot: {id: 1, role: leader}\nleader: {source: cmd_vel}\n"
                      "communication: {enabled: false}"),
            "leader.source");
  EXPECT_EQ(error_key(R"(
robot: {id: 2, role: follower}
follower: {leader_id: 1, slot: {l_m: 0.8, phi_deg: 180}, mark_spec: mark.json}
cameras: [{source: /dev/video0, camera_info: camera_front.yaml}]
communication: {enabled: false}
)"),
            "safety.require_leader_velocity");
  EXPECT_EQ(error_key("robot: [1, 2]"), "robot");
  EXPECT_EQ(error_key("robot: {id: 1, role: leader\n"), "(file)");
}

TEST(Config, DriveOptionsPassThroughForNewDrivers) {
  auto c = parse_config(kLeader);
  EXPECT_FALSE(c.drive.options.IsDefined() && c.drive.options.IsMap());
  auto d = parse_config(R"(
robot: {id: 1, role: leader}
leader: {script: [{v: 0.1, duration_s: 1}]}
drive: {driver: "null", options: {address: 128, crc: true}}
)");
  ASSERT_TRUE(d.drive.options.IsMap());
  EXPECT_EQ(d.drive.options["address"].as<int>(), 128);
  EXPECT_NE(robot::to_yaml(d).find("address: 128"), std::string::npos);
  EXPECT_EQ(error_key(R"(
robot: {id: 1, role: leader}
leader: {script: [{v: 0.1, duration_s: 1}]}
drive: {options: [1, 2]}
)"),
            "drive.options");
}

TEST(Config, UnknownDriverNamesTheKey) {
  auto c = parse_config(kLeader);
  c.drive.driver = "roboclaw";
  try {
    robot::make_driver(c.drive);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "drive.driver");
    EXPECT_NE(std::string(e.what()).find("odrive_can"), std::string::npos);  // lists known
  }
}

namespace {
std::string follower_with_mount(const std::string& mount) {
  return "robot: {id: 2, role: follower}\n"
         "follower: {leader_id: 1, slot: {l_m: 0.8, phi_deg: 180}, mark_spec: mark.json}\n"
         "cameras: [{source: /dev/video0, camera_info: camera_front.yaml, mount: " + mount + "}]\n";
}
}  // namespace

TEST(Config, CameraMountPitch) {
  const std::string dir = FORMATION_ROBOT_CONFIG_DIR;
  auto level = parse_config(follower_with_mount("{x_m: 0.1}"), dir);
  EXPECT_FALSE(level.cameras[0].mount.pitch.has_value());
  EXPECT_EQ(robot::to_yaml(level).find("pitch_deg"), std::string::npos);
  auto c = parse_config(follower_with_mount("{x_m: 0.1, yaw_deg: 0, pitch_deg: 12}"), dir);
  ASSERT_TRUE(c.cameras[0].mount.pitch.has_value());
  EXPECT_NEAR(*c.cameras[0].mount.pitch, 12.0 * formation::kPi / 180.0, 1e-12);
  auto again = parse_config(robot::to_yaml(c), dir);  // --check's YAML keeps it
  ASSERT_TRUE(again.cameras[0].mount.pitch.has_value());
  EXPECT_NEAR(*again.cameras[0].mount.pitch, *c.cameras[0].mount.pitch, 1e-12);
  for (const char* bad : {"{pitch_deg: 80}", "{pitch_deg: -95}", "{pitch_deg: steep}", "{pitch_deg: .nan}"})
    EXPECT_EQ(error_key(follower_with_mount(bad)), "cameras[0].mount.pitch_deg") << bad;
  try {
    parse_config(follower_with_mount("{pitch_deg: 80}"), dir);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.value(), "80");
    EXPECT_NE(e.problem().find("(-80, 80)"), std::string::npos) << e.problem();
  }
}

#ifdef FORMATION_ROBOT_HAS_DETECTOR
TEST(Config, MountPitchAndCameraInfoPitchMustAgree) {
  const std::string dir = FORMATION_ROBOT_CONFIG_DIR;
  std::string text;
  {
    std::ifstream in(dir + "/camera_front.yaml");
    std::stringstream ss;
    ss << in.rdbuf();
    text = ss.str();
  }
  const std::string pitched = ::testing::TempDir() + "camera_pitched.yaml";
  std::ofstream(pitched) << text << "\npitch_deg: 5\n";
  const double deg = formation::kPi / 180.0;
  EXPECT_NO_THROW(robot::make_mark_finder(pitched, dir + "/mark.json", "cameras[0]"));
  EXPECT_NO_THROW(robot::make_mark_finder(pitched, dir + "/mark.json", "cameras[0]", 5.0 * deg));
  EXPECT_NO_THROW(robot::make_mark_finder(dir + "/camera_front.yaml", dir + "/mark.json", "cameras[0]", 10.0 * deg));
  try {
    robot::make_mark_finder(pitched, dir + "/mark.json", "cameras[0]", 10.0 * deg);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "cameras[0].mount.pitch_deg");
    EXPECT_NE(e.problem().find("set it in one place"), std::string::npos) << e.problem();
  }
}
#endif

// --- H3 (DDS): communication.max_stamp_skew_s and communication.security ---
TEST(Config, StampSkewAndSecurityKeys) {
  auto c = parse_config(kLeader);
  EXPECT_DOUBLE_EQ(c.comm.max_stamp_skew, 0.5);
  EXPECT_FALSE(c.comm.security.enabled);
  EXPECT_EQ(error_key(kLeader + "communication: {max_stamp_skew_s: 0}\n"),
            "communication.max_stamp_skew_s");
  EXPECT_EQ(error_key(kLeader + "communication: {max_stamp_skew_s: -1}\n"),
            "communication.max_stamp_skew_s");
  // Enabled: every file is required and must exist; the first missing one is named.
  EXPECT_EQ(error_key(kLeader + "communication: {security: {enabled: true}}\n"),
            "communication.security.identity_ca");
  const std::string mark = std::string(FORMATION_ROBOT_CONFIG_DIR) + "/mark.json";
  std::string all = "communication:\n  security:\n    enabled: true\n";
  for (const char* k : {"identity_ca", "identity_certificate", "private_key", "permissions_ca",
                        "governance", "permissions"})
    all += std::string("    ") + k + ": " + mark + "\n";
  auto s = parse_config(kLeader + all);  // the plugins of this machine's Cyclone DDS
  EXPECT_TRUE(s.comm.security.enabled);
  EXPECT_EQ(s.comm.security.governance, mark);
  EXPECT_EQ(error_key(kLeader + all + "    plugin_dir: /nonexistent\n"),
            "communication.security.plugin_dir");
  std::string missing = all;
  missing.replace(missing.find(mark), mark.size(), "/nonexistent/ca.pem");
  EXPECT_EQ(error_key(kLeader + missing), "communication.security.identity_ca");
  EXPECT_EQ(error_key(kLeader + all + "    identity: x\n"), "communication.security.identity");
  // Disabled, the paths are not needed; the block round-trips through --check's YAML.
  auto d = parse_config(kLeader + "communication: {security: {enabled: false}}\n");
  EXPECT_EQ(parse_config(robot::to_yaml(d)).comm.security.enabled, false);
}
// --- end H3 ---

// --- H2: what the parser refuses for issue 22, items 7 and 8 (the end-to-end cases are in
// tests/python/test_robot_cli.py) ---

TEST(Config, KeysGivenTwiceAreRefused) {
  EXPECT_EQ(error_key(kLeader + "limits: {v_max: 0.5, v_max: 9.0}\n"), "limits.v_max");
  EXPECT_EQ(error_key(kLeader + "drive: {driver: odrive_ascii}\n"), "drive");  // kLeader has one
  EXPECT_EQ(error_key(kLeader + "log:\n  path: a\n  path: b\n"), "log.path");
}

TEST(Config, NamespacesAreRos2Names) {
  const auto leader_ns = [](const std::string& ns) {
    return error_key("robot: {id: 1, role: leader, namespace: '" + ns + "'}\n"
                     "leader: {script: [{v: 0.1, duration_s: 1}]}\n");
  };
  for (const char* bad : {"a#b", "a:b", "..", "a b", "9a", "a__b", "/a", "a/", "a//b", ""})
    EXPECT_EQ(leader_ns(bad), "robot.namespace") << bad;
  EXPECT_EQ(leader_ns("rob\xC3\xB4t"), "robot.namespace");
  // 255 characters of DDS topic name, the longest being rt/<ns>/formation/leader_pose.
  EXPECT_EQ(leader_ns(std::string(231, 'a')), "robot.namespace");
  EXPECT_EQ(leader_ns(std::string(230, 'a')), "(no error)");
  EXPECT_EQ(leader_ns("team_a/robot1"), "(no error)");
}

TEST(Config, ImagePatternsTakeOneNumberField) {
  const auto with_source = [](const std::string& source) {
    return error_key("robot: {id: 2, role: follower}\n"
                     "follower: {leader_id: 1, slot: {l_m: 1, phi_deg: 180}, mark_spec: mark.json}\n"
                     "cameras: [{source: '" + source + "', camera_info: camera_front.yaml}]\n");
  };
  for (const char* bad : {"f/%s.png", "f/%n.png", "f/%d%d.png", "f/%x.png", "f/%-4d.png", "f/%04d%%.png"})
    EXPECT_EQ(with_source(bad), "cameras[0].source") << bad;
  for (const char* good : {"f/%d.png", "f/%04d.png", "f/%4d.png", "f/*.png", "/dev/video0"})
    EXPECT_EQ(with_source(good), "(no error)") << good;
}

TEST(Config, CycloneConfigMustBeCycloneXml) {
  const std::string dir = ::testing::TempDir();
  const auto with_xml = [&](const std::string& text) {
    const std::string path = dir + "/h2_cyclone_test.xml";
    std::ofstream(path) << text;
    return error_key(kLeader + "communication: {cyclone_config: " + path + "}\n");
  };
  EXPECT_EQ(with_xml(""), "communication.cyclone_config");
  EXPECT_EQ(with_xml("<Foo/>"), "communication.cyclone_config");
  EXPECT_EQ(with_xml("<CycloneDDS><Domain></CycloneDDS>"), "communication.cyclone_config");
  EXPECT_EQ(with_xml("<CycloneDDS/>trailing"), "communication.cyclone_config");
  EXPECT_EQ(with_xml("<!DOCTYPE x [<!ENTITY a 'b'>]><CycloneDDS/>"), "communication.cyclone_config");
  EXPECT_EQ(with_xml("<?xml version=\"1.0\"?>\n<!-- c -->\n<CycloneDDS a=\"x>y\"><D><![CDATA[<]]></D>"
                     "</CycloneDDS>\n"),
            "(no error)");
  EXPECT_EQ(error_key(kLeader + "communication: {cyclone_config: " + dir + "}\n"),
            "communication.cyclone_config");  // a directory
}
TEST(Config, AtMost16Cameras) {
  std::string cams = "cameras:\n";
  for (int i = 0; i < 17; ++i) cams += "  - {source: /dev/video0, camera_info: camera_front.yaml}\n";
  EXPECT_EQ(error_key("robot: {id: 2, role: follower}\n"
                      "follower: {leader_id: 1, slot: {l_m: 1, phi_deg: 180}, mark_spec: mark.json}\n" +
                      cams),
            "cameras");
}
// --- end H2 ---

// Issue 26: which ROS 2 topics are published, cmd_vel's type, and the recording section.
TEST(RosConfig, PublishListCmdVelTypeAndRecording) {
  const std::string base = "robot: {id: 1, role: leader}\nleader: {script: [{v: 0.1, duration_s: 1}]}\n";
  robot::RobotConfig c = robot::parse_config(base);
  EXPECT_TRUE(c.comm.publish.odom && c.comm.publish.tf_static && c.comm.publish.detection);
  EXPECT_EQ(c.comm.cmd_vel_type, robot::CmdVelType::Twist);
  EXPECT_FALSE(c.recording.enabled);
  c = robot::parse_config(base + "communication: {publish: [odom, state], cmd_vel_type: twist_stamped}\n");
  EXPECT_TRUE(c.comm.publish.odom && c.comm.publish.state);
  EXPECT_FALSE(c.comm.publish.command || c.comm.publish.tf_static || c.comm.publish.error);
  EXPECT_EQ(c.comm.cmd_vel_type, robot::CmdVelType::TwistStamped);
  auto error_of = [&](const std::string& extra) -> std::string {
    try {
      robot::parse_config(base + extra);
    } catch (const robot::ConfigError& e) {
      return e.what();
    }
    return "(no error)";
  };
  EXPECT_EQ(error_of("communication: {publish: [odom, tf]}\n"),
            "config error: communication.publish[1] = tf: must be one of: command, odom, "
            "leader_pose, detection, error, state, tf_static");
  EXPECT_EQ(error_of("communication: {publish: [odom, odom]}\n"),
            "config error: communication.publish[1] = odom: is listed twice");
  EXPECT_EQ(error_of("communication: {publish: odom}\n").rfind(
                "config error: communication.publish = odom: must be a list", 0),
            0u);
  EXPECT_EQ(error_of("communication: {cmd_vel_type: Twist}\n"),
            "config error: communication.cmd_vel_type = Twist: must be one of: twist, "
            "twist_stamped");
  EXPECT_EQ(error_of("recording: {dir: /nonexistent/formation}\n"),
            "config error: recording.dir = /nonexistent/formation: directory not found");
  EXPECT_EQ(error_of("recording: {enabled: true}\n"),
            "config error: recording.dir = (missing): is required when recording.enabled");
  EXPECT_EQ(error_of("recording: {dir: /tmp, max_file_mb: 0}\n"),
            "config error: recording.max_file_mb = 0: must be in [0.05, 1e+06]");
  EXPECT_EQ(error_of("recording: {dir: /tmp, imagez: true}\n"),
            "config error: recording.imagez = true: unknown key (a typo?)");
  c = robot::parse_config(base + "recording: {dir: /tmp, max_file_mb: 2, images: true}\n");
  EXPECT_TRUE(c.recording.enabled && c.recording.images);
  EXPECT_EQ(c.recording.dir, "/tmp");
  const std::string y = robot::to_yaml(c);  // --check shows them
  EXPECT_NE(y.find("cmd_vel_type: twist"), std::string::npos);
  EXPECT_NE(y.find("publish: [command, odom, leader_pose, detection, error, state, tf_static]"),
            std::string::npos);
  EXPECT_NE(y.find("max_file_mb: 2"), std::string::npos);
}
