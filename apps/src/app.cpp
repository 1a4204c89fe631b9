#include "robot/app.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include <formation/controller.hpp>
#include <formation/neighbours.hpp>
#include <formation/geometry.hpp>
#include <formation/kernels.hpp>
#include <formation/predictor.hpp>

#include "robot/dds_camera.hpp"
#include "robot/dds_link.hpp"
#include "robot/driver.hpp"
#include "robot/driver_supervisor.hpp"
#include "robot/json_line.hpp"
#include "robot/plan_link.hpp"
#include "robot/recorder.hpp"
#include "robot/ros_topics.hpp"
#include "robot/safety.hpp"
#include "robot/signals.hpp"
#include "robot/sim_clock.hpp"
#include "robot/vision.hpp"

namespace robot {

using formation::Pose2;
using formation::Twist2;

namespace {

double mono_now() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

//! The leader's pose after one more period, in the follower's frame, when it was not seen:
//! both robots are assumed to keep their velocities (paper eq. 4 for each).
Pose2 coast(const Pose2& rel, const Twist2& leader, const Twist2& own, double dt) {
  const Pose2 own_motion = formation::predict(Pose2{}, own, dt);
  const Pose2 leader_motion = formation::predict(Pose2{}, leader, dt);
  return formation::compose(formation::inverse(own_motion), formation::compose(rel, leader_motion));
}

struct Camera {
  std::unique_ptr<FrameSource> source;
  std::unique_ptr<MarkFinder> finder;
  cv::Mat frame;
  bool size_checked = false;
};

class LogFile {
 public:
  bool open(const std::string& path) {
    if (path == "-") {
      f_ = stdout;
      return true;
    }
    f_ = std::fopen(path.c_str(), "a");
    own_ = f_ != nullptr;
    return own_;
  }
  ~LogFile() { close(); }
  void write(const std::string& s) {
    if (f_) std::fwrite(s.data(), 1, s.size(), f_);
  }
  void flush() {
    if (f_) std::fflush(f_);
  }
  void close() {
    flush();
    if (own_ && f_) std::fclose(f_);
    f_ = nullptr;
    own_ = false;
  }

 private:
  FILE* f_ = nullptr;
  bool own_ = false;
};

//! A plan's fields in the JSON line (H5, issue 23).
void plan_json(JsonLine& j, const formation::Plan& p) {
  j.num("v", p.twist.v);
  j.num("omega", p.twist.omega);
  j.num("accel", p.accel);
  j.num("alpha", p.alpha);
  j.num("v_lo", p.v_lo);
  j.num("v_hi", p.v_hi);
  j.num("omega_lo", p.omega_lo);
  j.num("omega_hi", p.omega_hi);
  j.num("period", p.period);
  j.integer("steps", p.steps);
  j.integer("hold", p.hold);
}

//! Message stamps: CLOCK_REALTIME, or ROS time under robot.clock: ros.
double realtime_now() { return stamp_now(); }

//! How long a robot on robot.clock: ros waits for the first rt/clock message at start.
constexpr double kFirstClockTimeout = 30.0;  // [s] real time: the simulator may start later

}  // namespace

void check_resources(const RobotConfig& cfg) {
  (void)make_driver(cfg.drive);  // names the key for an unknown driver, even for a dry run
  formation::FormationController ctrl(cfg.controller);
  check_log_path(cfg.log.path);  // H2: what the run would find only when it opens them
  if (cfg.role == Role::Follower)
    for (std::size_t i = 0; i < cfg.cameras.size(); ++i) {
      (void)make_mark_finder(cfg.cameras[i].camera_info, cfg.mark_spec,
                             "cameras[" + std::to_string(i) + "]", cfg.cameras[i].mount.pitch);
      // A dds: source is a topic: the config checked its name; nothing to open here.
      if (!is_dds_source(cfg.cameras[i].source)) check_frame_source(cfg.cameras[i], static_cast<int>(i));
    }
}

int run(const RobotConfig& cfg, const std::atomic<bool>& stop) {
  const bool follower = cfg.role == Role::Follower;
  DriveConfig drive_cfg = cfg.drive;
  if (cfg.dry_run) drive_cfg.driver = "null";

  // Setup: everything that can fail on a file or device fails here, before any motion.
  LogFile log;
  if (!log.open(cfg.log.path)) {
    std::fprintf(stderr, "formation-robot: cannot open log %s: %s\n", cfg.log.path.c_str(),
                 std::strerror(errno));
    return kExitRuntime;
  }
  std::unique_ptr<MotorDriver> driver = make_driver(drive_cfg);
  std::vector<Camera> cams;  // opened after DDS: a dds: camera reads on its participant
  formation::FormationController ctrl(cfg.controller);
  std::unique_ptr<DdsLink> dds;
  if (cfg.comm.enabled) {
    try {
      dds = std::make_unique<DdsLink>(cfg.comm, cfg.ns);
      if (follower) dds->subscribe_leader_velocity(cfg.leader_ns);
      if (follower && cfg.comm.share_plan) dds->subscribe_leader_plan(cfg.leader_ns);
      if (!follower && cfg.leader_source == LeaderSource::CmdVel) dds->subscribe_cmd_vel(cfg.ns);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "formation-robot: %s\n", e.what());
      return kExitRuntime;
    }
  }
  if (follower) {
    for (std::size_t i = 0; i < cfg.cameras.size(); ++i) {
      Camera c;
      c.finder = make_mark_finder(cfg.cameras[i].camera_info, cfg.mark_spec,
                                  "cameras[" + std::to_string(i) + "]", cfg.cameras[i].mount.pitch);
      c.source = is_dds_source(cfg.cameras[i].source)
                     ? open_dds_camera(cfg.cameras[i], static_cast<int>(i), dds->participant())
                     : open_frame_source(cfg.cameras[i], static_cast<int>(i));
      cams.push_back(std::move(c));
    }
  }
  // robot.clock: ros: from here on the loop, the driver's timeouts and the stamps run on
  // the simulator's time (sim_clock.hpp); the run starts with its first message.
  std::unique_ptr<RosClock> ros_clock;
  if (cfg.clock == RobotConfig::Clock::Ros) {
    try {
      ros_clock = std::make_unique<RosClock>(dds->participant());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "formation-robot: %s\n", e.what());
      return kExitRuntime;
    }
    std::fprintf(stderr, "formation-robot: robot.clock is ros: waiting for rt/clock\n");
    if (!ros_clock->wait_first(stop, kFirstClockTimeout)) {
      if (stop.load()) return kExitOk;
      std::fprintf(stderr, "formation-robot: robot.clock is ros, but no rosgraph_msgs/Clock came on "
                           "rt/clock within %.0f s (is the simulator running on this DDS domain?)\n",
                   kFirstClockTimeout);
      return kExitRuntime;
    }
  }
  // ROS 2 topics and the MCAP recording (issue 26): the same messages to both.
  std::unique_ptr<Recorder> rec;
  if (cfg.recording.enabled) {
    rec = std::make_unique<Recorder>(cfg.recording, cfg.ns, static_cast<int>(cams.size()),
                                     cfg.comm.cmd_vel_type);
    std::string error;
    if (!rec->start(error)) {
      std::fprintf(stderr, "formation-robot: recording.dir: cannot create %s\n", error.c_str());
      return kExitRuntime;
    }
  }
  RosOutputs ros(cfg, dds.get(), rec.get());
  SafetyMonitor safety(cfg.role, cfg.leader_source, cfg.safety, cfg.controller.limits);

  JsonLine j;
  auto event = [&](double t, const char* what, const std::string& detail) {
    j.begin();
    j.num("t", t);
    j.str("event", what);
    j.str("detail", detail);
    j.end();
    log.write(j.text());
    log.flush();
    std::fprintf(stderr, "formation-robot: %s: %s\n", what, detail.c_str());
  };

  const double t_start = clock_now();
  const double period = cfg.period;
  event(0.0, "start",
        std::string(to_string(cfg.role)) + " " + cfg.ns + ", driver " + driver->name() +
            (dds ? ", velocity on " + dds->velocity_topic() : ", DDS off") +
            (dds ? "; ROS topics: " + ros.published_line() : "") +
            (rec ? "; recording to " + rec->stats().file : "") +
            (ros_clock ? "; clock: ros (rt/clock)" : "") + "; kernels: " +
            formation::kernel_variants_line());
  if (!ros.unavailable().empty())  // DDS Security permissions, say: the rest runs on
    event(0.0, "ros_topic_unavailable", ros.unavailable());

  // Driver faults, reconnects and the exit after drive.error_exit_s: DriverSupervisor
  // (driver_supervisor.hpp has the rules). Never an exit at once.
  DriverSupervisor drv(*driver, drive_cfg, event);
  drv.start(0.0);

  std::vector<MarkObservation> obs;  // buffers sized once: the loop allocates nothing
  obs.reserve(16);
  std::vector<char> got(cams.size(), 0);
  // Collision avoidance: the robots in view (their poses in this robot's frame and the
  // velocities they are taken to keep) for the controller's separation term.
  formation::NeighbourVelocities neighbour_velocities;
  std::vector<int> nb_ids;
  std::vector<Pose2> nb_poses;
  std::vector<Twist2> nb_twists;
  std::vector<double> nb_quality;
  std::vector<formation::Neighbour> neighbours;
  nb_ids.reserve(16);
  nb_poses.reserve(16);
  nb_twists.reserve(16);
  nb_quality.reserve(16);
  neighbours.reserve(16);
  Twist2 last_cmd, leader_twist;
  formation::Limits leader_ramps = cfg.controller.limits;  // a scripted leader's
  leader_ramps.a_max = cfg.leader_accel;
  leader_ramps.alpha_max = cfg.leader_alpha;
  LeaderPlan leader_plan(cfg.comm.threshold_v, cfg.comm.threshold_omega);  // H5, issue 23
  Pose2 leader_rel;
  bool have_rel = false, have_leader_twist = false;
  uint64_t k = 0, overruns = 0, sanitized = 0, ctrl_invalid = 0, azimuth_ambiguous = 0;
  SafetyMode prev_mode = safety.mode();
  double deadline = t_start;
  double prev_start = t_start;
  int exit_code = kExitOk;
  std::string end_reason = "signal";
  double last_flush = 0.0;

  while (!stop.load()) {
    const double t0 = mono_now();       // stage timings: real time, whatever the clock
    const double c0 = clock_now();      // the robot's time (robot.clock)
    const double rt0 = realtime_now();  // every ROS header's stamp this period
    const double t = c0 - t_start;
    const double late = c0 - deadline;  // [s] how far behind schedule this period starts
    if (cfg.duration > 0.0 && t >= cfg.duration) {
      end_reason = "duration";
      break;
    }

    // 1. The newest frame of every camera.
    int frames = 0;
    std::fill(got.begin(), got.end(), 0);
    for (std::size_t i = 0; i < cams.size(); ++i)
      if (cams[i].source->grab(cams[i].frame)) {
        got[i] = 1;
        ++frames;
        if (rec && cfg.recording.images)  // copied; JPEG-encoded on the recorder's thread
          rec->record_image(static_cast<int>(i), cams[i].frame, static_cast<uint32_t>(k),
                            static_cast<uint64_t>(std::llround(rt0 * 1e9)));
      }
    const double t1 = mono_now();

    // 2. Marks, and the leader's among them (best quality wins across cameras).
    obs.clear();
    for (std::size_t i = 0; i < cams.size(); ++i) {
      if (!got[i]) continue;
      if (!cams[i].size_checked) {  // once: a camera running at another resolution than
        cams[i].size_checked = true;  // its calibration gives wrong distances
        const cv::Size want = cams[i].finder->calibrated_size();
        if (cams[i].frame.cols != want.width || cams[i].frame.rows != want.height)
          event(t, "camera_size_mismatch",
                cfg.cameras[i].name + ": frames are " + std::to_string(cams[i].frame.cols) + "x" +
                    std::to_string(cams[i].frame.rows) + ", camera_info is " +
                    std::to_string(want.width) + "x" + std::to_string(want.height) +
                    " (set cameras[" + std::to_string(i) + "].width/height or recalibrate)");
      }
      const std::size_t before = obs.size();
      cams[i].finder->find(cams[i].frame, obs);
      for (std::size_t n = before; n < obs.size(); ++n) obs[n].camera = static_cast<int>(i);
    }
    const MarkObservation* best = nullptr;
    for (const auto& o : obs)
      if (o.id == cfg.leader_id && (!best || o.quality > best->quality)) best = &o;
    const bool seen = follower && best != nullptr;
    const double t2 = mono_now();

    // 3. Messages: the leader's velocity (follower) or cmd_vel (leader).
    SafetyInputs in;
    in.leader_seen = seen;
    Twist2 incoming;
    const formation::Plan* plan_in = nullptr;  // the leader's plan, when usable
    bool got_cmd_vel = false;
    if (dds) {
      if (follower && dds->take_leader_velocity(incoming)) {
        leader_twist = incoming;
        have_leader_twist = true;
        in.velocity_received = true;
        leader_plan.velocity(incoming, dds->leader_velocity_stamp());
      }
      if (follower && cfg.comm.share_plan) {
        formation::Plan p;
        double stamp = 0.0;
        if (dds->take_leader_plan(p, stamp)) leader_plan.received(p, stamp, t);
        if (!dds->leader_plan_alive()) leader_plan.lost();
        plan_in = leader_plan.usable(t, realtime_now(), cfg.safety.velocity_stale);
      }
      if (!follower && cfg.leader_source == LeaderSource::CmdVel && dds->take_cmd_vel(incoming)) {
        leader_twist = incoming;  // for a leader: the teleop's command
        in.velocity_received = true;
        got_cmd_vel = true;
      }
      in.leader_alive = dds->leader_alive();
    }
    const double t3 = mono_now();

    // 4. Safety, then the controller (follower) or the path (leader), then the gate.
    SafetyMode mode = safety.update(t, in);
    if (!drv.running()) mode = SafetyMode::DriverFault;
    if (mode != prev_mode) {
      event(t, "mode", std::string(to_string(prev_mode)) + " -> " + to_string(mode));
      prev_mode = mode;
    }
    Twist2 desired;
    formation::StepResult r;
    bool stepped = false;
    // Between sightings the leader moves as its plan says for the period just gone (the
    // simulator's FollowerGroup.step), else at its last velocity.
    Twist2 lead_last = have_leader_twist ? leader_twist : Twist2{};
    if (plan_in)
      lead_last = plan_in->at(static_cast<int>(
          std::floor(std::max(plan_in->lag - period, 0.0) / plan_in->period + 1e-9)));
    const int leads = cfg.leads != RobotConfig::kLeadsAuto ? cfg.leads
                      : (dds && dds->has_readers())     ? 1
                                                        : 0;
    neighbours.clear();
    if (follower && cfg.avoidance.enabled) {
      // One reading per robot (the best across cameras), velocities from successive
      // sightings (formation/neighbours.hpp), the leader with its received velocity.
      nb_ids.clear();
      nb_poses.clear();
      nb_quality.clear();
      for (const auto& o : obs) {
        if (o.id == cfg.id || o.id < 0) continue;
        const Pose2 p = leader_in_robot(o, cfg.cameras[o.camera].mount);
        std::size_t q = 0;
        while (q < nb_ids.size() && nb_ids[q] != o.id) ++q;
        if (q == nb_ids.size()) {
          nb_ids.push_back(o.id);
          nb_poses.push_back(p);
          nb_quality.push_back(o.quality);
        } else if (o.quality > nb_quality[q]) {  // seen by two cameras: the better reading
          nb_poses[q] = p;
          nb_quality[q] = o.quality;
        }
      }
      nb_twists.resize(nb_ids.size());
      neighbour_velocities.update(t, last_cmd, nb_ids.data(), nb_poses.data(),
                                  static_cast<int>(nb_ids.size()), nb_twists.data());
      const double common_v = have_leader_twist ? leader_twist.v : 0.0;
      for (std::size_t q = 0; q < nb_ids.size(); ++q) {
        Twist2 tw = nb_twists[q];
        if (nb_ids[q] == cfg.leader_id && have_leader_twist)
          tw = leader_twist;
        else if (!std::isfinite(tw.v) || !std::isfinite(tw.omega))
          tw = Twist2{common_v, 0.0};  // first sighting: the team's common motion
        neighbours.push_back(formation::Neighbour{nb_poses[q], tw});
      }
    }
    if (follower) {
      if (seen) {
        const Pose2 m = leader_in_robot(*best, cfg.cameras[best->camera].mount);
        if (best->azimuth_margin >= cfg.min_azimuth_margin) {
          leader_rel = m;
          have_rel = true;
        } else {
          // Another part of the mark's azimuth pattern fits about as well (a far mark):
          // the position is sound, the heading is not. Keep the heading coasted from the
          // last estimate; with none yet, wait for a sound read.
          ++azimuth_ambiguous;
          if (have_rel) {
            const Pose2 c = coast(leader_rel, lead_last, last_cmd, period);
            leader_rel = Pose2{m.x, m.y, c.theta};
          }
        }
      } else if (have_rel) {
        leader_rel = coast(leader_rel, lead_last, last_cmd, period);
      }
      if (!is_stopping(mode) && have_rel) {
        const Twist2 lt = have_leader_twist ? leader_twist : Twist2{};
        r = ctrl.step(leader_rel, lt, last_cmd, cfg.slot, plan_in, leads,
                      neighbours.empty() ? nullptr : neighbours.data(),
                      static_cast<int>(neighbours.size()));
        stepped = true;
        if (r.status != formation::Status::Ok) ++ctrl_invalid;
        desired = r.twist;
      }
    } else if (cfg.leader_source == LeaderSource::Script) {
      // towards the script's velocity at the leader's own ramps (leader.accel_m_s2, ...)
      desired = SafetyMonitor::clamp(script_twist(cfg.script, cfg.script_loop, t), last_cmd,
                                     leader_ramps, period);
    } else {
      desired = leader_twist;
    }
    Twist2 cmd = safety.gate(desired, last_cmd, period);
    if (!drv.running()) cmd = Twist2{};  // a failed or starting driver: not under control
    const double t4 = mono_now();

    // 5. Wheels and driver (sanitised: nothing non-finite or beyond the limit goes out).
    WheelSpeeds w = wheel_speeds(cmd.v, cmd.omega, drive_cfg);
    sanitized += static_cast<uint64_t>(sanitize(w, drive_cfg.max_wheel_speed));
    const bool was_running = drv.running();
    (void)drv.step(t, w);
    if (was_running && !drv.running()) cmd = Twist2{};  // faulted this period: zero went out
    if (drv.failed()) {
      exit_code = kExitDriver;
      end_reason = "driver";
      break;
    }
    const double t5 = mono_now();

    // 6. Share the plan (first: it should not arrive after the velocity it comes with)
    // and the velocity actually commanded. A follower shares its controller's plan only
    // while it does what the plan says; a leader its script's next commands, or its
    // cmd_vel command held.
    bool published = false, plan_sent = false, have_plan_out = false;
    formation::Plan plan_out;
    if (dds && cfg.comm.share_plan) {
      if (follower) {
        have_plan_out = stepped && r.status == formation::Status::Ok && drv.running() &&
                        std::fabs(cmd.v - r.plan.twist.v) <= cfg.comm.threshold_v &&
                        std::fabs(cmd.omega - r.plan.twist.omega) <= cfg.comm.threshold_omega;
        if (have_plan_out) plan_out = r.plan;
      } else if (drv.running()) {
        have_plan_out = true;
        plan_out = cfg.leader_source == LeaderSource::Script
                       ? script_plan(cfg.script, cfg.script_loop, t, cmd, leader_ramps, period)
                       : held_plan(cmd, period);
      }
      if (have_plan_out) plan_sent = dds->publish_plan(plan_out, t);
    }
    if (dds) published = dds->publish(cmd, t);
    {
      PeriodOutput po;
      po.k = k;
      po.t = t;
      po.realtime = rt0;
      po.cmd = cmd;
      po.wheels = drv.running() ? w : WheelSpeeds{};
      po.motors_enabled = drv.running();
      po.mode = mode;
      po.reason = safety_reason(mode, drv.error().c_str());
      po.detections = follower ? &obs : nullptr;
      po.leader = follower && have_rel ? &leader_rel : nullptr;
      po.velocity_published = published;
      po.cmd_vel = got_cmd_vel ? &leader_twist : nullptr;
      ros.period(po);
    }
    const double t6 = mono_now();

    // 7. One JSON line.
    j.begin();
    j.num("t", t);
    j.integer("k", static_cast<long long>(k));
    j.num("dt", c0 - prev_start);
    j.num("late_ms", 1e3 * late);
    j.str("mode", to_string(mode));
    j.open_object("stage_ms");
    j.num("grab", 1e3 * (t1 - t0));
    j.num("detect", 1e3 * (t2 - t1));
    j.num("comm", 1e3 * (t3 - t2));
    j.num("control", 1e3 * (t4 - t3));
    j.num("driver", 1e3 * (t5 - t4));
    j.num("publish", 1e3 * (t6 - t5));
    j.num("total", 1e3 * (t6 - t0));
    j.close_object();
    if (follower) {
      j.integer("frames", frames);
      j.open_array("detections");
      for (const auto& o : obs) {
        j.open_object();
        j.integer("cam", o.camera);
        j.integer("id", o.id);
        j.num("d", o.distance);
        j.num("bearing", o.bearing);
        j.num("azimuth", o.azimuth);
        j.num("q", o.quality);
        j.num("am", o.azimuth_margin);
        j.close_object();
      }
      j.close_array();
      j.open_object("leader");
      j.boolean("seen", seen);
      j.num("unseen_s", safety.unseen_for(t));
      if (have_rel) {
        j.num("x", leader_rel.x);
        j.num("y", leader_rel.y);
        j.num("theta", leader_rel.theta);
      }
      j.num("v", have_leader_twist ? leader_twist.v : NAN);
      j.num("omega", have_leader_twist ? leader_twist.omega : NAN);
      j.boolean("alive", in.leader_alive);
      j.close_object();
      if (dds && cfg.comm.share_plan) {
        j.open_object("plan_in");
        j.boolean("used", plan_in != nullptr);
        j.str("state", to_string(leader_plan.state()));
        if (plan_in) {
          j.num("lag", plan_in->lag);
          plan_json(j, *plan_in);
        }
        j.close_object();
      }
      j.boolean("leads", leads > 0);
      j.integer("generations_below", leads);
      if (cfg.avoidance.enabled) j.integer("neighbours", static_cast<long long>(neighbours.size()));
      if (stepped) {
        j.open_object("control");
        j.str("status", formation::to_string(r.status));
        j.num("cost", r.cost);
        j.num("v", r.twist.v);
        j.num("omega", r.twist.omega);
        j.num("solve_ms", 1e3 * r.solve_time);
        j.close_object();
      }
    } else {
      j.open_object("desired");
      j.num("v", desired.v);
      j.num("omega", desired.omega);
      j.close_object();
    }
    j.open_object("cmd");
    j.num("v", cmd.v);
    j.num("omega", cmd.omega);
    j.close_object();
    if (have_plan_out) {
      j.open_object("plan_out");
      j.boolean("sent", plan_sent);
      plan_json(j, plan_out);
      j.close_object();
    }
    j.open_object("wheels");
    j.num("left", w.left);
    j.num("right", w.right);
    j.close_object();
    j.open_object("driver");
    j.str("name", driver->name());
    j.boolean("ok", drv.running());
    if (!drv.running()) j.str("error", drv.error());
    j.key("state");
    driver->append_state_json(j.buffer());
    j.close_object();
    if (dds) {
      const auto& c = dds->counters();
      j.open_object("dds");
      j.boolean("published", published);
      j.integer("n_published", static_cast<long long>(c.published));
      j.integer("n_received", static_cast<long long>(c.received));
      j.integer("n_dropped", static_cast<long long>(c.dropped));
      j.integer("n_liveliness_lost", static_cast<long long>(c.liveliness_lost));
      j.integer("n_type_replies_dropped", static_cast<long long>(c.type_replies_dropped));
      j.integer("n_stamp_rejected", static_cast<long long>(c.stamp_rejected));
      j.integer("n_foreign", static_cast<long long>(c.foreign));
      j.integer("n_plans_published", static_cast<long long>(c.plans_published));
      j.integer("n_plans_received", static_cast<long long>(c.plans_received));
      j.integer("n_plans_rejected", static_cast<long long>(c.plans_rejected));
      j.integer("n_plans_superseded", static_cast<long long>(leader_plan.superseded()));
      if (c.plans_rejected) j.str("plan_reject", dds->last_plan_reject());
      j.integer("n_ros_written", static_cast<long long>(ros.written()));
      j.integer("n_ros_failed", static_cast<long long>(ros.failed()));
      j.close_object();
    }
    if (rec) {
      uint64_t n = 0, dropped = 0, files = 0;
      rec->counts(n, dropped, files);
      j.open_object("rec");
      j.integer("n_messages", static_cast<long long>(n));
      j.integer("n_dropped", static_cast<long long>(dropped));
      j.integer("files", static_cast<long long>(files));
      j.close_object();
    }
    j.integer("overruns", static_cast<long long>(overruns));
    j.integer("sanitized", static_cast<long long>(sanitized));
    j.integer("ctrl_invalid", static_cast<long long>(ctrl_invalid));
    j.integer("azimuth_ambiguous", static_cast<long long>(azimuth_ambiguous));
    j.integer("driver_faults", static_cast<long long>(drv.faults()));
    j.end();
    log.write(j.text());
    if (t - last_flush >= cfg.log.flush_interval) {
      log.flush();
      last_flush = t;
    }

    last_cmd = cmd;
    prev_start = c0;
    ++k;
    // Next period on the monotonic clock; a late period is counted, the schedule skips
    // ahead instead of bursting to catch up.
    deadline += period;
    const double after = clock_now();
    if (after > deadline) {
      while (deadline <= after) {
        deadline += period;
        ++overruns;
      }
    }
    clock_sleep_until(deadline, stop);
  }

  // Stop: zero, axes idle, flush.
  const double t_end = clock_now() - t_start;
  drv.stop();  // zero, axes idle, link closed
  bool stop_published = false;
  if (dds) stop_published = dds->publish(Twist2{}, 1e12);  // followers see the leader stop
  {
    PeriodOutput po;  // the final state, recorded and published: motors off
    po.k = k;
    po.t = t_end;
    po.realtime = realtime_now();
    po.velocity_published = stop_published;
    ros.stop(po);
  }
  Recorder::Stats rs;
  if (rec) {
    rec->stop();  // everything queued reaches the file, then its summary
    rs = rec->stats();
  }
  j.begin();
  j.num("t", t_end);
  j.str("event", "stop");
  j.str("detail", end_reason);
  if (end_reason == "signal" && stop_signal() != 0) j.str("signal", signal_name(stop_signal()));
  j.integer("periods", static_cast<long long>(k));
  j.integer("overruns", static_cast<long long>(overruns));
  if (rec) {
    j.open_object("rec");
    j.integer("n_messages", static_cast<long long>(rs.messages));
    j.integer("n_dropped", static_cast<long long>(rs.dropped));
    j.integer("files", static_cast<long long>(rs.files));
    j.str("file", rs.file);
    if (!rs.error.empty()) j.str("error", rs.error);
    j.close_object();
  }
  j.open_object("cmd");
  j.num("v", 0.0);
  j.num("omega", 0.0);
  j.close_object();
  // A stop signal other than SIGINT/SIGTERM ends the process by that signal after this.
  j.integer("exit_code", end_reason == "signal" ? exit_status_after_stop(stop_signal()) : exit_code);
  j.end();
  log.write(j.text());
  log.close();
  return exit_code;
}

}  // namespace robot
