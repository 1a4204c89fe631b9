#pragma once
//! @file config.hpp
//! The robot's one YAML file, parsed and validated at start. Every error names the key
//! (dotted path), the value and the problem; main() maps ConfigError to exit code 2.
//! User-facing angles are in degrees and their keys say so (`phi_deg`, `yaw_deg`);
//! everything here is SI (metres, seconds, radians).

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include <formation/controller.hpp>
#include <formation/types.hpp>

namespace robot {

//! A configuration error: `key` is the dotted path (`drive.wheel_radius_m`,
//! `cameras[1].mount.yaw_deg`), `value` what the file said, `problem` what is wrong.
class ConfigError : public std::runtime_error {
 public:
  ConfigError(std::string key, std::string value, std::string problem);
  const std::string& key() const noexcept { return key_; }
  const std::string& value() const noexcept { return value_; }
  const std::string& problem() const noexcept { return problem_; }

 private:
  std::string key_, value_, problem_;
};

enum class Role { Leader, Follower };
enum class LeaderSource { Script, CmdVel };

//! One piece of a leader's scripted path: constant velocity for a duration.
struct ScriptSegment {
  double v = 0.0;           //!< [m/s]
  double omega = 0.0;       //!< [rad/s]
  double duration = 1.0;    //!< [s]
};

//! Where a camera is on the robot, in the robot's body frame.
struct Mount {
  double x = 0.0;    //!< [m] forward of the robot's centre
  double y = 0.0;    //!< [m] left of the centre
  double yaw = 0.0;  //!< [rad] optical axis direction, CCW from the robot's +x
  //! [rad] tilt of the optical axis below the horizontal (positive looks down), from
  //! `mount.pitch_deg`. Unset: the camera_info file's `pitch_deg` / `pitch_rad`, else level.
  //! The detector undoes it (measurements stay horizontal), so it does not enter the
  //! planar mount transform.
  std::optional<double> pitch;
};

struct CameraConfig {
  std::string name;         //!< for logs; defaults to cam<index>
  //! /dev/videoN, a video file, an image pattern (%d or *), or dds:<ROS 2 topic>
  //! (sensor_msgs/Image over DDS, dds_camera.hpp)
  std::string source;
  std::string camera_info;  //!< ROS camera_info or OpenCV FileStorage YAML
  Mount mount;
  int width = 0, height = 0;  //!< [px] requested capture size for /dev/video (0: driver's)
};

struct DriveConfig {
  std::string driver = "null";     //!< null | odrive_ascii | odrive_can (registry name)
  double wheel_radius = 0.05;      //!< [m]
  double wheel_separation = 0.30;  //!< [m] between the wheels' contact points
  double max_wheel_speed = 5.0;    //!< [turns/s] hard clamp before the driver
  double direction[2] = {1.0, -1.0};  //!< sign per wheel (left, right): motor turns per wheel turn
  // Serial (odrive_ascii, and the slcan adapter of odrive_can).
  std::string port;                //!< /dev/ttyACM0, /dev/ttyUSB0, a pty
  int baud = 115200;
  int axes[2] = {0, 1};            //!< ODrive axis (motor) numbers for left, right
  bool checksum = false;           //!< append `*<xor>` to ASCII commands
  double watchdog_timeout = 0.5;   //!< [s] ODrive watchdog set at start (> 0, >= 2 periods)
  // CAN (odrive_can).
  std::string can_interface = "socketcan";  //!< socketcan | slcan
  std::string can_channel = "can0";         //!< interface name, or the adapter's port
  int can_bitrate = 500000;                 //!< [bit/s]
  int node_ids[2] = {0, 1};                 //!< CANSimple node id per wheel (0-63)
  //! [s] > 0: no CAN heartbeat (odrive_can) or no reply to the state queries
  //! (odrive_ascii) for this long is a fault; also the window after an open in which the
  //! axes must confirm closed loop.
  double heartbeat_timeout = 0.5;
  // Error handling, for every driver.
  double error_exit_after = 5.0;  //!< [s] of continuous driver failure before exiting non-zero
  double retry_initial = 0.2;     //!< [s] first reconnect delay; doubles up to retry_max
  double retry_max = 2.0;         //!< [s]
  //! `drive.options`: a free-form mapping for a driver's own settings (a RoboClaw's
  //! address, say), so that a new driver needs no change here. The driver validates it
  //! and names keys as drive.options.<key>.
  YAML::Node options;
};

struct SafetyConfig {
  double leader_lost_timeout = 0.5;  //!< [s] unseen longer than this: ramp to a stop
  double velocity_stale = 2.5;       //!< [s] leader velocity older than this: ramp to a stop
  bool require_leader_velocity = true;  //!< false: assume a still leader when none arrives
  double cmd_vel_timeout = 0.5;      //!< [s] leader role: cmd_vel older than this: ramp to a stop
};

// --- ROS 2 topics and recording (issue 26): apps/src/config_ros.cpp reads these ---
//! The ROS 2 topics published next to the velocity (communication.publish, a list of
//! names; docs/deployment.md, "ROS 2 tools and the robots").
struct RosTopicsConfig {
  bool command = true;      //!< /<ns>/formation/command, TwistStamped, every period
  bool odom = true;         //!< /<ns>/odom, nav_msgs/Odometry from the wheel commands
  bool leader_pose = true;  //!< /<ns>/formation/leader_pose, PoseStamped (follower)
  bool detection = true;    //!< /<ns>/formation/detection, formation_msgs/Detection (follower)
  bool error = true;        //!< /<ns>/formation/error, formation_msgs/FormationError (follower)
  bool state = true;        //!< /<ns>/formation/state, formation_msgs/SafetyState
  bool tf_static = true;    //!< /tf_static, the camera mounts (transient-local)
};
//! The type of /<ns>/cmd_vel (communication.cmd_vel_type): geometry_msgs/msg/Twist, or
//! TwistStamped (ROS 2 Jazzy's default for diff-drive controllers).
enum class CmdVelType { Twist, TwistStamped };

//! recording.*: MCAP files of the robot's ROS 2 channels (apps/src/recorder.cpp).
struct RecordingConfig {
  bool enabled = false;         //!< true when recording.dir is given
  std::string dir;              //!< existing writable directory, absolute after loading
  double max_file_mb = 256.0;   //!< [MiB] a file is closed and the next begun past this size
  double flush_interval = 1.0;  //!< [s] the open chunk is written at least this often
  bool images = false;          //!< also the camera frames, JPEG (CompressedImage)
  int jpeg_quality = 80;        //!< [1, 100] for images
};
// --- end issue 26 ---

struct CommConfig {
  bool enabled = true;
  int domain = 0;                    //!< DDS domain id (ROS_DOMAIN_ID)
  std::string cyclone_config;        //!< optional Cyclone XML file (sets CYCLONEDDS_URI)
  double threshold_v = 0.01;         //!< [m/s] publish when |v - last published| exceeds
  double threshold_omega = 0.02;     //!< [rad/s]
  double republish_interval = 1.0;   //!< [s] republish an unchanged velocity this often
  double lifespan = 2.0;             //!< [s] samples older than this are not delivered
  double liveliness_lease = 1.0;     //!< [s] automatic liveliness lease
  double max_incoming_v = 3.0;       //!< [m/s] incoming |v| beyond this is dropped
  double max_incoming_omega = 6.0;   //!< [rad/s] incoming |omega| beyond this is dropped
  // --- H3 (DDS): stamps and DDS Security (docs/deployment.md, "DDS security") ---
  //! [s] tolerance between the robots' clocks: an incoming header.stamp more than this
  //! ahead of CLOCK_REALTIME, or older than lifespan_s plus this, is dropped.
  double max_stamp_skew = 0.5;
  //! DDS Security (communication.security.*): authentication, access control, encryption.
  //! Files as `formation security init` writes them; all paths absolute after loading.
  struct Security {
    bool enabled = false;
    std::string identity_ca;           //!< CA certificate (PEM) that signed every identity
    std::string identity_certificate;  //!< this robot's certificate (PEM)
    std::string private_key;           //!< this robot's private key (PEM)
    std::string permissions_ca;        //!< CA certificate that signed governance/permissions
    std::string governance;            //!< signed governance document (S/MIME, .p7s)
    std::string permissions;           //!< this robot's signed permissions (S/MIME, .p7s)
    std::string plugin_dir;            //!< where libdds_security_{auth,ac,crypto}.so are
  } security;
  // --- end H3 ---
  // --- H5 (plans): issue 23 ---
  //! Share the controller's plan on rt/<ns>/formation/plan and use the leader's
  //! (communication.share_plan); false: velocity only, as before.
  bool share_plan = true;
  // --- end H5 ---
  RosTopicsConfig publish;                     //!< communication.publish (issue 26)
  CmdVelType cmd_vel_type = CmdVelType::Twist; //!< communication.cmd_vel_type (issue 26)
};

struct LogConfig {
  std::string path = "-";         //!< JSON lines file; "-" is stdout
  double flush_interval = 1.0;    //!< [s]
};

struct RobotConfig {
  std::string source_path;  //!< the YAML file this came from
  int id = 0;
  std::string ns;           //!< namespace, default robot<ID>
  Role role = Role::Follower;
  double period = 0.1;      //!< [s] control period
  double duration = 0.0;    //!< [s] stop after this long (0: run until signalled)
  //! robot.clock: what the period, watchdogs and timeouts run on (sim_clock.hpp):
  //! CLOCK_MONOTONIC, or ROS time from rosgraph_msgs/Clock on rt/clock (use_sim_time).
  enum class Clock { Monotonic, Ros } clock = Clock::Monotonic;

  // Follower.
  int leader_id = -1;
  std::string leader_ns;    //!< default robot<leader_id>
  formation::Slot slot;
  std::string mark_spec;    //!< MarkSpec sidecar JSON (geometry shared by every mark)
  //! A leader read whose azimuth margin is below this gives its position only; its
  //! heading then comes from the previous estimate (docs/mark.md, section 7).
  double min_azimuth_margin = 0.05;
  std::vector<CameraConfig> cameras;

  // Leader.
  LeaderSource leader_source = LeaderSource::Script;
  std::vector<ScriptSegment> script;
  bool script_loop = true;
  //! [m/s^2], [rad/s^2] the scripted leader's command moves towards its script's velocity
  //! at most this fast (leader.accel_m_s2, alpha_deg_s2: the scenario's ramps), and its
  //! plan says so; defaults: the limits with a script, the scenario's defaults with a path.
  double leader_accel = 0.5;
  double leader_alpha = 3.0;

  formation::ControllerConfig controller;  //!< controller.limits are the robot's limits
  //! controller.leads: generations of followers below this robot (the heading term of
  //! FormationController::step: 0 leads nobody, 1 leaders of leaves, >= 2 deeper). The
  //! default, kLeadsAuto: 1 while a reader is matched on its velocity or plan writer over
  //! DDS, else 0 (a robot cannot see deeper: set the number for a tree deeper than two;
  //! formation sil writes it from the scenario).
  static constexpr int kLeadsAuto = -1;
  int leads = kLeadsAuto;
  //! avoidance: the controller's separation term (docs/controller.md, "Collision
  //! avoidance") over the robots in view; its distances and weight are in `controller`.
  struct Avoidance {
    bool enabled = false;
    double horizon_s = 1.0;  //!< the simulator's key, read for one vocabulary; unused here
  } avoidance;
  DriveConfig drive;
  SafetyConfig safety;
  CommConfig comm;
  LogConfig log;
  RecordingConfig recording;  //!< issue 26
  bool dry_run = false;     //!< set by --dry-run: null driver
};

//! Parses and validates; throws ConfigError. Relative paths are resolved against the
//! directory of `path`.
RobotConfig load_config(const std::string& path);
//! Same from a YAML string (`base_dir` resolves relative paths).
RobotConfig parse_config(const std::string& yaml_text, const std::string& base_dir = ".");
//! The resolved config as YAML (every default filled in), for --check.
std::string to_yaml(const RobotConfig& cfg);
//! Throws ConfigError (key log.path) unless `path` is "-" (stdout), /dev/null, a regular
//! file this process may append to, or a new file in a directory it may write. Checked
//! after --log has overridden the file, before the run (and by --check).
void check_log_path(const std::string& path);

const char* to_string(Role r) noexcept;

}  // namespace robot
