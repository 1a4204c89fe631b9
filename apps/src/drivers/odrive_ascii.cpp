//! ODrive over its USB/UART ASCII protocol. Each period: `v <axis> <turns/s> 0` for both
//! axes (a velocity command also feeds the watchdog). At open: velocity control with
//! passthrough input, watchdog timeout set and enabled, then closed-loop control
//! requested, so that the motors stop by themselves if this process dies. At shutdown:
//! zero velocity, then idle.
//!
//! The ODrive answers nothing to `v`, `u` and `w`, so the driver also reads each axis's
//! state and error (`r axis<N>.current_state`, `r axis<N>.error`; firmware 0.6 calls the
//! latter `active_errors`: drive.options.error_property). One group of four queries is in
//! flight at a time, sent with a period's command once the previous group is answered
//! (and, once running, no more often than every kQueryInterval):
//! the queries cost at most one group per period, and a silent ODrive gets no more. A
//! watchdog trip (the axis goes idle with an error) or any other error is then a driver
//! fault, not `ok` (issue 22, item 6); no reply within drive.heartbeat_timeout_s is one
//! too (cable, or a peer that stopped reading).
#include "robot/odrive_ascii.hpp"
#include "robot/sim_clock.hpp"

#include <cstdio>
#include <cstdlib>
#include <ctime>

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
  //! [B] read in one poll: a full group of replies is under 64 B; anything beyond is
  //! noise the next periods drain.
  static constexpr std::size_t kReadBudget = 1024;
  //! [B] longest reply line kept; longer ones are not the ODrive's answers.
  static constexpr std::size_t kMaxLine = 96;
  //! [s] shortest time between two groups of queries once running: at most 25 groups
  //! (about 2.6 kB) per second, under a quarter of a 115200-baud UART, however short the
  //! control period; a 20 Hz loop still reads back every period.
  static constexpr double kQueryInterval = 0.04;

  OdriveAsciiDriver(const DriveConfig& c, std::string error_property)
      : cfg_(c), error_property_(std::move(error_property)) {
    line_.reserve(kMaxLine);
    rx_.reserve(kReadBudget);
    out_.reserve(512);
  }
  const char* name() const noexcept override { return "odrive_ascii"; }

  DriverStatus open() override {
    if (!port_.open(cfg_.port, cfg_.baud)) return DriverStatus::Fail(port_.error());
    port_.discard_input();  // replies to a previous session's queries
    std::string out;
    if (error_seen_ && !cleared_) {
      out += finish("sc", cfg_.checksum);  // clear errors: once per fault episode
      cleared_ = true;
      error_seen_ = false;
      ++clears_sent_;
    }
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
    pending_ = 0;
    answered_ = 0;
    line_.clear();
    skipping_ = false;
    starting_ = true;
    opened_at_ = now();
    for (auto& a : axis_) a = AxisReadback{};
    if (!port_.write_all(out, 0.2)) return fail();
    return DriverStatus::Starting("waiting for both axes to read back closed loop");
  }

  DriverStatus command(const WheelSpeeds& s) override {
    last_ = s;
    const double t = now();
    out_ = velocity(cfg_.axes[0], s.left, cfg_.checksum);
    out_ += velocity(cfg_.axes[1], s.right, cfg_.checksum);
    // The next group of queries, once the last one is answered and not too soon.
    if (pending_ == 0 && (starting_ || t - asked_at_ >= kQueryInterval)) {
      for (int q = 0; q < kQueries; ++q) out_ += query_line(q);
      pending_ = kQueries;
      answered_ = 0;
      asked_at_ = t;
    }
    if (!port_.write_all(out_, SerialPort::kWriteTimeout, cfg_.heartbeat_timeout, t)) return fail();
    return poll();
  }

  DriverStatus poll() override {
    rx_.clear();
    if (!port_.read_some(rx_, kReadBudget)) return fail();
    for (char c : rx_) {
      if (c == '\r') continue;
      if (c != '\n') {
        if (line_.size() < kMaxLine)
          line_ += c;
        else
          skipping_ = true;  // an overlong line: not a reply, dropped up to its end
        continue;
      }
      if (!skipping_) {
        DriverStatus st = take_reply(line_);
        if (!st.ok) return st;
      }
      line_.clear();
      skipping_ = false;
    }
    return health(now());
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

  int emergency_zero(std::string& bytes) const override {
    if (!port_.is_open()) return -1;
    bytes = velocity(cfg_.axes[0], 0.0, cfg_.checksum) + velocity(cfg_.axes[1], 0.0, cfg_.checksum);
    return port_.fd();
  }

  void append_state_json(std::string& out) const override {
    char b[200];
    std::snprintf(b, sizeof b,
                  "{\"left\":%.4f,\"right\":%.4f,\"state\":[%d,%d],\"error\":[%lld,%lld],"
                  "\"clears\":%llu}",
                  last_.left, last_.right, axis_[0].state, axis_[1].state, axis_[0].error,
                  axis_[1].error, static_cast<unsigned long long>(clears_sent_));
    out += b;
  }

 private:
  static constexpr int kQueries = 4;  // state of axes[0], axes[1], then their errors
  struct AxisReadback {
    int state = -1;        // current_state, -1: not read since the open
    long long error = -1;  // error bitmask, -1: not read since the open
  };

  static double now() { return clock_now(); }  // the robot's clock (robot.clock)

  std::string query_property(int q) const {
    const int axis = cfg_.axes[q % 2];
    return "axis" + std::to_string(axis) + "." + (q < 2 ? std::string("current_state") : error_property_);
  }
  std::string query_line(int q) const { return finish("r " + query_property(q), cfg_.checksum); }

  DriverStatus take_reply(std::string& line) {
    // With checksums the ODrive appends ` *<xor>` to its answers too.
    const auto star = line.rfind('*');
    if (star != std::string::npos) line.resize(star);
    while (!line.empty() && line.back() == ' ') line.pop_back();
    // An empty line answers nothing; with no query pending, output is unsolicited.
    if (line.empty() || pending_ == 0) return DriverStatus::Ok();
    const int q = kQueries - pending_;
    --pending_;
    char* end = nullptr;
    const long long v = std::strtoll(line.c_str(), &end, 10);
    if (line.empty() || *end != '\0' || v < 0) {
      std::string shown = line.substr(0, 40);
      std::string e = "ODrive answered `r " + query_property(q) + "` with \"" + shown + "\"";
      if (line.find("invalid property") != std::string::npos && q >= 2)
        e += " (firmware 0.6 names it active_errors: set drive.options.error_property)";
      return DriverStatus::Fail(e);
    }
    AxisReadback& a = axis_[q % 2];
    if (q < 2)
      a.state = static_cast<int>(v);
    else
      a.error = v;
    ++answered_;
    return DriverStatus::Ok();
  }

  DriverStatus health(double t) {
    char b[200];
    if (pending_ > 0 && t - asked_at_ > cfg_.heartbeat_timeout) {
      std::snprintf(b, sizeof b,
                    "no reply to `r %s` for %.2f s (drive.heartbeat_timeout_s): ODrive silent or "
                    "not reading",
                    query_property(kQueries - pending_).c_str(), t - asked_at_);
      return DriverStatus::Fail(b);
    }
    for (const auto& a : axis_)
      if (a.error > 0) error_seen_ = true;
    const bool read_all = axis_[0].error >= 0 && axis_[1].error >= 0 && axis_[0].state >= 0 &&
                          axis_[1].state >= 0;
    if (starting_) {
      if (read_all && axis_[0].error == 0 && axis_[1].error == 0 && axis_[0].state == 8 &&
          axis_[1].state == 8) {
        starting_ = false;
        cleared_ = false;
        error_seen_ = false;
        return DriverStatus::Ok();
      }
      if (t - opened_at_ > cfg_.heartbeat_timeout) {
        std::snprintf(b, sizeof b,
                      "not healthy within %.2f s of opening: axis%d state %d error 0x%llX, "
                      "axis%d state %d error 0x%llX (state 8 = closed loop, -1 = no reply)",
                      cfg_.heartbeat_timeout, cfg_.axes[0], axis_[0].state,
                      static_cast<unsigned long long>(axis_[0].error), cfg_.axes[1],
                      axis_[1].state, static_cast<unsigned long long>(axis_[1].error));
        return DriverStatus::Fail(b);
      }
      return DriverStatus::Starting("waiting for both axes to read back closed loop");
    }
    for (int i = 0; i < 2; ++i) {
      const AxisReadback& a = axis_[i];
      if (a.error > 0) {
        std::snprintf(b, sizeof b, "axis%d.%s = 0x%llX (state %d)", cfg_.axes[i],
                      error_property_.c_str(), static_cast<unsigned long long>(a.error), a.state);
        return DriverStatus::Fail(b);
      }
      if (a.state >= 0 && a.state != 8) {
        std::snprintf(b, sizeof b,
                      "axis%d.current_state = %d: left closed loop (the ODrive's watchdog or an "
                      "error stopped it)",
                      cfg_.axes[i], a.state);
        return DriverStatus::Fail(b);
      }
    }
    return DriverStatus::Ok();
  }

  DriverStatus fail() {
    std::string e = port_.error();
    port_.close();
    return DriverStatus::Fail(e);
  }

  DriveConfig cfg_;
  std::string error_property_;
  SerialPort port_;
  WheelSpeeds last_;
  std::string rx_, line_, out_;  // reserved once
  bool skipping_ = false;
  int pending_ = 0;       // queries of the current group not yet answered
  int answered_ = 0;
  double asked_at_ = 0.0;   // [s] when the current group went out
  double opened_at_ = 0.0;  // [s]
  bool starting_ = false;
  bool error_seen_ = false, cleared_ = false;
  uint64_t clears_sent_ = 0;
  AxisReadback axis_[2];
};

//! drive.options for odrive_ascii: `error_property` (default `error`, firmware 0.5;
//! `active_errors` on 0.6). Anything else is refused, naming the key.
std::string error_property_option(const DriveConfig& c) {
  std::string prop = "error";
  if (!c.options || !c.options.IsMap()) return prop;
  for (const auto& kv : c.options) {
    const std::string key = kv.first.as<std::string>();
    if (key != "error_property")
      throw ConfigError("drive.options." + key, YAML::Dump(kv.second),
                        "unknown key for driver odrive_ascii (known: error_property)");
    if (!kv.second.IsScalar())
      throw ConfigError("drive.options.error_property", YAML::Dump(kv.second),
                        "must be a property name such as error or active_errors");
    prop = kv.second.as<std::string>();
    const bool ok = !prop.empty() && prop.size() <= 64 &&
                    prop.find_first_not_of("abcdefghijklmnopqrstuvwxyz_.0123456789") ==
                        std::string::npos;
    if (!ok)
      throw ConfigError("drive.options.error_property", prop,
                        "must be a property name such as error or active_errors");
  }
  return prop;
}

}  // namespace

REGISTER_MOTOR_DRIVER("odrive_ascii", [](const DriveConfig& c) {
  // Refused here, so --check says what the run would find only at open().
  if (!SerialPort::baud_supported(c.baud))
    throw ConfigError("drive.baud", std::to_string(c.baud),
                      std::string("not a rate the serial port can set: ") +
                          SerialPort::supported_bauds());
  return std::make_unique<OdriveAsciiDriver>(c, error_property_option(c));
});

}  // namespace robot
