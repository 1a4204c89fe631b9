//! ODrive over its USB/UART ASCII protocol. Each period: `v <axis> <turns/s> 0` for both
//! axes (a velocity command also feeds the watchdog). At open: velocity control with
//! passthrough input, watchdog timeout set and enabled, then closed-loop control requested, so that the motors stop by themselves
//! if this process dies. At shutdown: zero velocity, then idle.
#include "robot/odrive_ascii.hpp"

#include <cstdio>

#include "robot/driver.hpp"
#include "robot/serial_port.hpp"

namespace robot {

namespace odrive_ascii {

unsigned checksum(const std::string& line) noexcept {
  unsigned c = 0;
  for (unsigned char ch : line) c ^= ch;
  return c & 0xFFu;
}

std::string finish(const std::string& line, bool with_checksum) {
  if (!with_checksum) return line + "\n";
  return line + " *" + std::to_string(checksum(line + " ")) + "\n";
}

std::string velocity(int axis, double turns_s, bool with_checksum) {
  char b[64];
  std::snprintf(b, sizeof b, "v %d %.4f 0", axis, turns_s);
  return finish(b, with_checksum);
}

std::string feed_watchdog(int axis, bool with_checksum) {
  return finish("u " + std::to_string(axis), with_checksum);
}

std::string write_property(int axis, const std::string& property, const std::string& value,
                           bool with_checksum) {
  return finish("w axis" + std::to_string(axis) + "." + property + " " + value, with_checksum);
}

}  // namespace odrive_ascii

namespace {

using namespace odrive_ascii;

class OdriveAsciiDriver final : public MotorDriver {
 public:
  explicit OdriveAsciiDriver(const DriveConfig& c) : cfg_(c) {}
  const char* name() const noexcept override { return "odrive_ascii"; }

  DriverStatus open() override {
    if (!port_.open(cfg_.port, cfg_.baud)) return DriverStatus::Fail(port_.error());
    std::string out;
    for (int axis : cfg_.axes) {
      // Velocity control, setpoint passed through (the app ramps), zero, watchdog, closed loop.
      out += write_property(axis, "controller.config.control_mode", "2", cfg_.checksum);
      out += write_property(axis, "controller.config.input_mode", "1", cfg_.checksum);
      out += velocity(axis, 0.0, cfg_.checksum);
      if (cfg_.watchdog_timeout > 0.0) {
        char b[32];
        std::snprintf(b, sizeof b, "%.3f", cfg_.watchdog_timeout);
        out += write_property(axis, "config.watchdog_timeout", b, cfg_.checksum);
        out += feed_watchdog(axis, cfg_.checksum);
        out += write_property(axis, "config.enable_watchdog", "1", cfg_.checksum);
      }
      out += write_property(axis, "requested_state", "8", cfg_.checksum);  // closed loop
    }
    if (!port_.write_all(out)) return fail();
    return DriverStatus::Ok();
  }

  DriverStatus command(const WheelSpeeds& s) override {
    last_ = s;
    std::string out = velocity(cfg_.axes[0], s.left, cfg_.checksum) +
                      velocity(cfg_.axes[1], s.right, cfg_.checksum);
    if (!port_.write_all(out)) return fail();
    return poll();
  }

  DriverStatus poll() override {
    // The ODrive answers nothing to `v`/`u`/`w`; drain whatever it printed (errors) so
    // that the buffer never fills, and notice a removed device.
    std::string in;
    if (!port_.read_some(in, 0.0)) return fail();
    return DriverStatus::Ok();
  }

  void shutdown() noexcept override {
    if (!port_.is_open()) return;
    std::string out;
    for (int axis : cfg_.axes) {
      out += velocity(axis, 0.0, cfg_.checksum);
      out += write_property(axis, "requested_state", "1", cfg_.checksum);  // idle
    }
    port_.write_all(out, 0.2);
  }

  void close() noexcept override { port_.close(); }

  void append_state_json(std::string& out) const override {
    char b[96];
    std::snprintf(b, sizeof b, "{\"left\":%.4f,\"right\":%.4f}", last_.left, last_.right);
    out += b;
  }

 private:
  DriverStatus fail() {
    std::string e = port_.error();
    port_.close();
    return DriverStatus::Fail(e);
  }
  DriveConfig cfg_;
  SerialPort port_;
  WheelSpeeds last_;
};

}  // namespace

REGISTER_MOTOR_DRIVER("odrive_ascii",
                      [](const DriveConfig& c) { return std::make_unique<OdriveAsciiDriver>(c); });

}  // namespace robot
