#include "robot/odrive_can.hpp"
#include "robot/serial_port.hpp"
#include "robot/sim_clock.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace robot {

namespace cansimple {

namespace {
void put_u32(uint8_t* d, uint32_t v) noexcept {
  for (int i = 0; i < 4; ++i) d[i] = static_cast<uint8_t>(v >> (8 * i));
}
void put_f32(uint8_t* d, float f) noexcept {
  uint32_t v;
  std::memcpy(&v, &f, 4);
  put_u32(d, v);
}
}  // namespace

CanFrame set_input_vel(int node, float turns_s, float torque_ff) noexcept {
  CanFrame f;
  f.id = frame_id(node, kSetInputVel);
  f.len = 8;
  put_f32(f.data, turns_s);
  put_f32(f.data + 4, torque_ff);
  return f;
}

CanFrame set_axis_state(int node, uint32_t state) noexcept {
  CanFrame f;
  f.id = frame_id(node, kSetAxisState);
  f.len = 4;
  put_u32(f.data, state);
  return f;
}

CanFrame set_controller_mode(int node, uint32_t control_mode, uint32_t input_mode) noexcept {
  CanFrame f;
  f.id = frame_id(node, kSetControllerMode);
  f.len = 8;
  put_u32(f.data, control_mode);
  put_u32(f.data + 4, input_mode);
  return f;
}

CanFrame clear_errors(int node) noexcept {
  CanFrame f;
  f.id = frame_id(node, kClearErrors);
  f.len = 1;  // firmware 0.6: one `identify` byte (0: do not blink); 0.5 ignores it
  return f;
}

namespace {
CanFrame sdo(int node, uint8_t opcode, uint16_t endpoint) noexcept {
  CanFrame f;
  f.id = frame_id(node, kRxSdo);
  f.len = 8;
  f.data[0] = opcode;
  f.data[1] = static_cast<uint8_t>(endpoint & 0xFF);
  f.data[2] = static_cast<uint8_t>(endpoint >> 8);
  return f;
}
}  // namespace

CanFrame write_endpoint_f32(int node, uint16_t endpoint, float value) noexcept {
  CanFrame f = sdo(node, 1, endpoint);
  put_f32(f.data + 4, value);
  return f;
}

CanFrame write_endpoint_bool(int node, uint16_t endpoint, bool value) noexcept {
  CanFrame f = sdo(node, 1, endpoint);
  f.data[4] = value ? 1 : 0;
  return f;
}

CanFrame read_endpoint(int node, uint16_t endpoint) noexcept { return sdo(node, 0, endpoint); }

bool parse_tx_sdo(const CanFrame& f, SdoReply& r) noexcept {
  if (f.rtr || cmd_of(f.id) != kTxSdo || f.len < 8) return false;
  r.node = node_of(f.id);
  r.endpoint = static_cast<uint16_t>(f.data[1] | f.data[2] << 8);
  r.raw = static_cast<uint32_t>(f.data[4]) | static_cast<uint32_t>(f.data[5]) << 8 |
          static_cast<uint32_t>(f.data[6]) << 16 | static_cast<uint32_t>(f.data[7]) << 24;
  return true;
}

bool parse_heartbeat(const CanFrame& f, Heartbeat& hb) noexcept {
  if (f.rtr || cmd_of(f.id) != kHeartbeat || f.len < 5) return false;
  hb.node = node_of(f.id);
  hb.axis_error = static_cast<uint32_t>(f.data[0]) | static_cast<uint32_t>(f.data[1]) << 8 |
                  static_cast<uint32_t>(f.data[2]) << 16 | static_cast<uint32_t>(f.data[3]) << 24;
  hb.axis_state = f.data[4];
  return true;
}

}  // namespace cansimple

using namespace cansimple;

OdriveCanDriver::OdriveCanDriver(const DriveConfig& cfg, std::unique_ptr<CanBus> bus, Clock clock,
                                 WatchdogEndpoints watchdog)
    : cfg_(cfg), bus_(std::move(bus)), clock_(std::move(clock)), watchdog_(watchdog) {
  if (!clock_) clock_ = [] { return clock_now(); };  // the robot's clock (robot.clock)
  for (int i = 0; i < 2; ++i) axes_[i].node = cfg_.node_ids[i];
}

DriverStatus OdriveCanDriver::open() {
  if (!bus_->open()) return DriverStatus::Fail(bus_->error());
  opened_at_ = clock_();
  starting_ = true;
  saturated_since_ = -1.0;
  const bool clear = error_seen_ && !cleared_;
  for (auto& a : axes_) {
    a.last_heartbeat = -1.0;
    a.error = 0;
    a.state = -1;
    a.timeout_ok = a.enable_ok = false;
    // An axis error was logged with the fault; clear it once, then ask for closed loop.
    if (clear) {
      if (!bus_->send(clear_errors(a.node))) return DriverStatus::Fail(bus_->error());
      ++clears_sent_;
    }
    // Velocity control with the setpoint passed through (the ramp is ours), zero, then
    // closed loop.
    if (!bus_->send(set_controller_mode(a.node, kVelocityControl, kPassthrough)) ||
        !bus_->send(set_input_vel(a.node, 0.0f)))
      return DriverStatus::Fail(bus_->error());
    // The ODrive's own watchdog, then read it back: the open is confirmed only with it.
    if (watchdog_.timeout >= 0) {
      const auto t_ep = static_cast<uint16_t>(watchdog_.timeout);
      const auto e_ep = static_cast<uint16_t>(watchdog_.enable);
      if (!bus_->send(write_endpoint_f32(a.node, t_ep, static_cast<float>(cfg_.watchdog_timeout))) ||
          !bus_->send(write_endpoint_bool(a.node, e_ep, true)) ||
          !bus_->send(read_endpoint(a.node, t_ep)) || !bus_->send(read_endpoint(a.node, e_ep)))
        return DriverStatus::Fail(bus_->error());
    }
    if (!bus_->send(set_axis_state(a.node, kClosedLoop))) return DriverStatus::Fail(bus_->error());
  }
  if (clear) {
    cleared_ = true;
    error_seen_ = false;
  }
  return DriverStatus::Starting("waiting for both axes' heartbeats in closed loop");
}

DriverStatus OdriveCanDriver::command(const WheelSpeeds& s) {
  const double v[2] = {s.left, s.right};
  for (int i = 0; i < 2; ++i)
    if (!bus_->send(set_input_vel(axes_[i].node, static_cast<float>(v[i]))))
      return DriverStatus::Fail(bus_->error());
  return poll();
}

DriverStatus OdriveCanDriver::poll() {
  CanFrame f;
  Heartbeat hb;
  const double now = clock_();
  int frames = 0;
  while (frames < kMaxFramesPerPoll && bus_->receive(f)) {
    ++frames;
    SdoReply sr;
    if (watchdog_.timeout >= 0 && parse_tx_sdo(f, sr)) {
      for (auto& a : axes_) {
        if (a.node != sr.node) continue;
        if (sr.endpoint == watchdog_.timeout) {
          float v;
          std::memcpy(&v, &sr.raw, 4);
          a.timeout_ok = std::fabs(v - static_cast<float>(cfg_.watchdog_timeout)) < 1e-4f;
        } else if (sr.endpoint == watchdog_.enable) {
          a.enable_ok = (sr.raw & 0xFFu) == 1u;
        }
      }
      continue;
    }
    if (!parse_heartbeat(f, hb)) continue;
    for (auto& a : axes_) {
      if (a.node != hb.node) continue;
      a.last_heartbeat = now;
      a.error = hb.axis_error;
      a.state = hb.axis_state;
    }
  }
  if (!bus_->healthy()) return DriverStatus::Fail(bus_->error());
  if (frames < kMaxFramesPerPoll)
    saturated_since_ = -1.0;
  else if (saturated_since_ < 0.0)
    saturated_since_ = now;
  return health(now);
}

DriverStatus OdriveCanDriver::health(double now) {
  char b[200];
  if (saturated_since_ >= 0.0 && now - saturated_since_ > cfg_.heartbeat_timeout) {
    std::snprintf(b, sizeof b,
                  "CAN input flooded: over %d frames every period for %.2f s (heartbeats "
                  "cannot be trusted)",
                  kMaxFramesPerPoll, now - saturated_since_);
    return DriverStatus::Fail(b);
  }
  for (const auto& a : axes_)
    if (a.error != 0) error_seen_ = true;
  if (starting_) {
    bool all_healthy = true;
    const Axis* lagging = nullptr;
    for (const auto& a : axes_) {
      const bool watchdog_set = watchdog_.timeout < 0 || (a.timeout_ok && a.enable_ok);
      const bool healthy = a.last_heartbeat >= 0.0 && a.error == 0 &&
                           a.state == static_cast<int>(kClosedLoop) && watchdog_set;
      if (!healthy && !lagging) lagging = &a;
      all_healthy = all_healthy && healthy;
    }
    if (all_healthy) {
      starting_ = false;
      cleared_ = false;     // healthy again: a later error may be cleared once more
      error_seen_ = false;  // what a heartbeat from before the clear still showed
      return DriverStatus::Ok();
    }
    // Right after Clear_Errors a heartbeat sent before it may still show the old error:
    // errors do not fail the start at once, only the start window does.
    if (now - opened_at_ > cfg_.heartbeat_timeout) {
      if (lagging->last_heartbeat < 0.0)
        std::snprintf(b, sizeof b, "node %d: no heartbeat within %.2f s of opening",
                      lagging->node, cfg_.heartbeat_timeout);
      else if (lagging->error == 0 && lagging->state == static_cast<int>(kClosedLoop))
        std::snprintf(b, sizeof b,
                      "node %d: watchdog not confirmed within %.2f s (read back: timeout %s, "
                      "enable %s; check drive.options.*_endpoint against the firmware)",
                      lagging->node, cfg_.heartbeat_timeout, lagging->timeout_ok ? "ok" : "wrong or none",
                      lagging->enable_ok ? "ok" : "wrong or none");
      else
        std::snprintf(b, sizeof b,
                      "node %d: not healthy within %.2f s of opening: axis error 0x%08X, "
                      "state %d (8 = closed loop)",
                      lagging->node, cfg_.heartbeat_timeout, lagging->error, lagging->state);
      return DriverStatus::Fail(b);
    }
    std::snprintf(b, sizeof b, "waiting for node %d: %s", lagging->node,
                  lagging->last_heartbeat < 0.0 ? "no heartbeat yet" : "not in closed loop yet");
    return DriverStatus::Starting(b);
  }
  for (const auto& a : axes_) {
    if (a.error != 0) {
      std::snprintf(b, sizeof b, "node %d: axis error 0x%08X (state %d)", a.node, a.error, a.state);
      return DriverStatus::Fail(b);
    }
    if (a.state != static_cast<int>(kClosedLoop)) {
      std::snprintf(b, sizeof b, "node %d: left closed loop, axis state %d", a.node, a.state);
      return DriverStatus::Fail(b);
    }
    const double since = now - a.last_heartbeat;
    if (since > cfg_.heartbeat_timeout) {
      std::snprintf(b, sizeof b, "node %d: no heartbeat for %.2f s", a.node, since);
      return DriverStatus::Fail(b);
    }
  }
  return DriverStatus::Ok();
}

void OdriveCanDriver::shutdown() noexcept {
  for (const auto& a : axes_) {
    bus_->send(set_input_vel(a.node, 0.0f));
    bus_->send(set_axis_state(a.node, kIdle));
  }
}

void OdriveCanDriver::close() noexcept { bus_->close(); }

int OdriveCanDriver::emergency_zero(std::string& bytes) const {
  const int fd = bus_->raw_stream_fd();
  if (fd < 0) return -1;
  bytes.clear();
  for (const auto& a : axes_) bytes += slcan::encode(set_input_vel(a.node, 0.0f));
  return fd;
}

void OdriveCanDriver::append_state_json(std::string& out) const {
  char b[200];
  std::snprintf(b, sizeof b,
                "{\"nodes\":[%d,%d],\"state\":[%d,%d],\"error\":[%u,%u],\"hb_age\":[%.3f,%.3f]}",
                axes_[0].node, axes_[1].node, axes_[0].state, axes_[1].state, axes_[0].error,
                axes_[1].error,
                axes_[0].last_heartbeat < 0 ? -1.0 : clock_() - axes_[0].last_heartbeat,
                axes_[1].last_heartbeat < 0 ? -1.0 : clock_() - axes_[1].last_heartbeat);
  out += b;
}

namespace {

//! drive.options for odrive_can: watchdog_timeout_endpoint and enable_watchdog_endpoint
//! (both or neither, 0-65535). Without them: a loud warning, since nothing then sets the
//! ODrive's own watchdog.
OdriveCanDriver::WatchdogEndpoints watchdog_options(const DriveConfig& c) {
  OdriveCanDriver::WatchdogEndpoints w;
  if (c.options && c.options.IsMap()) {
    for (const auto& kv : c.options) {
      const std::string key = kv.first.as<std::string>();
      int* dst = key == "watchdog_timeout_endpoint" ? &w.timeout
                 : key == "enable_watchdog_endpoint" ? &w.enable
                                                     : nullptr;
      if (!dst)
        throw ConfigError("drive.options." + key, YAML::Dump(kv.second),
                          "unknown key for driver odrive_can (known: watchdog_timeout_endpoint, "
                          "enable_watchdog_endpoint)");
      long v = -1;
      try {
        v = kv.second.IsScalar() ? kv.second.as<long>() : -1;
      } catch (const YAML::Exception&) {
        v = -1;
      }
      if (v < 0 || v > 65535)
        throw ConfigError("drive.options." + key, YAML::Dump(kv.second),
                          "must be an endpoint id 0-65535 from the firmware's flat_endpoints.json");
      *dst = static_cast<int>(v);
    }
  }
  if ((w.timeout < 0) != (w.enable < 0))
    throw ConfigError(w.timeout < 0 ? "drive.options.watchdog_timeout_endpoint"
                                    : "drive.options.enable_watchdog_endpoint",
                      "", "is needed too: give both watchdog endpoints or neither");
  if (w.timeout < 0)
    std::fprintf(stderr,
                 "formation-robot: warning: drive.driver odrive_can does not set the ODrive's own "
                 "watchdog (drive.options.watchdog_timeout_endpoint and enable_watchdog_endpoint "
                 "unset, firmware 0.6 only): set axis.config.watchdog_timeout and "
                 "enable_watchdog with odrivetool, or the motors keep their last speed if this "
                 "process dies (docs/deployment.md, section 9)\n");
  return w;
}

}  // namespace

REGISTER_MOTOR_DRIVER("odrive_can", [](const DriveConfig& c) {
  if (c.can_interface == "slcan" && !SerialPort::baud_supported(c.baud))
    throw ConfigError("drive.baud", std::to_string(c.baud),
                      std::string("not a rate the SLCAN adapter's serial port can set: ") +
                          SerialPort::supported_bauds());
  const auto watchdog = watchdog_options(c);
  return std::make_unique<OdriveCanDriver>(
      c, make_can_bus(c.can_interface, c.can_channel, c.can_bitrate, c.baud, c.heartbeat_timeout),
      OdriveCanDriver::Clock{}, watchdog);
});

}  // namespace robot
