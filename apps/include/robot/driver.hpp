#pragma once
//! @file driver.hpp
//! Motor drivers behind one interface. A driver turns wheel speeds [turns/s] into its
//! wire protocol. Drivers register themselves by name (REGISTER_MOTOR_DRIVER in their own
//! .cpp file), so adding RoboClaw or VESC is one new file in apps/src/drivers/.

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "robot/config.hpp"

namespace robot {

//! Speeds of the two motors, after direction signs [turns/s].
struct WheelSpeeds {
  double left = 0.0;   //!< [turns/s]
  double right = 0.0;  //!< [turns/s]
};

//! What a driver call reports.
//! - Ok: the link works and the motors are confirmed healthy (CAN: both axes' heartbeats
//!   fresh, no axis error, closed loop; ASCII: the same read back): commands go through.
//! - Starting: the link is open but the motors have not confirmed yet (just opened,
//!   waiting for heartbeats or replies). The app sends only zero. An open() is never a
//!   recovery by itself (issue 22, item 3).
//! - Fail: a fault that the app handles (zero if possible, idle, reconnect with backoff,
//!   exit 3 once faults have lasted drive.error_exit_s).
struct DriverStatus {
  bool ok = true;     //!< false: Fail
  bool ready = true;  //!< with ok: false while Starting
  std::string error;  //!< human-readable, for the log: the fault, or what Starting waits for
  static DriverStatus Ok() { return {}; }
  static DriverStatus Starting(std::string waiting_for) {
    return {true, false, std::move(waiting_for)};
  }
  static DriverStatus Fail(std::string e) { return {false, false, std::move(e)}; }
};

class MotorDriver {
 public:
  virtual ~MotorDriver() = default;
  virtual const char* name() const noexcept = 0;
  //! Connects and asks for the motors enabled (closed loop, watchdog). Returns Starting
  //! (or Fail); a driver without feedback may return Ok. May be called again after a
  //! failure or close() to reconnect.
  virtual DriverStatus open() = 0;
  //! Sends one command. `speeds` has already been checked: finite and within
  //! drive.max_wheel_turns_s; while the driver is Starting the app sends only zero. Also
  //! feeds any watchdog and checks feedback (heartbeats, replies): returns Ok once the
  //! motors confirm they are healthy. Bounded work whatever the link delivers.
  virtual DriverStatus command(const WheelSpeeds& speeds) = 0;
  //! Reads pending feedback without commanding.
  virtual DriverStatus poll() { return DriverStatus::Ok(); }
  //! Best effort: zero speed and disable the motors (CAN axes idle). Never throws.
  virtual void shutdown() noexcept = 0;
  //! Releases the port; open() may follow.
  virtual void close() noexcept = 0;
  //! Appends a short JSON object of driver-specific state for the log (or `null`) to
  //! `out`, which the log reserved once: the loop allocates nothing.
  virtual void append_state_json(std::string& out) const { out += "null"; }
  //! For the crash handler (signals.hpp, arm_emergency_stop): the open file descriptor
  //! and the bytes that, written to it as they are with one write(2), command zero on
  //! every axis. -1 if this driver has no such link (SocketCAN: one frame per write).
  virtual int emergency_zero(std::string& bytes) const {
    (void)bytes;
    return -1;
  }
};

using DriverFactory = std::function<std::unique_ptr<MotorDriver>(const DriveConfig&)>;

//! Registers a factory under `name`; returns true (for static registration).
bool register_driver(const std::string& name, DriverFactory factory);
//! Builds the driver named by cfg.driver; throws ConfigError (key drive.driver) if unknown.
std::unique_ptr<MotorDriver> make_driver(const DriveConfig& cfg);
std::vector<std::string> driver_names();

//! (v, omega) -> motor speeds [turns/s] with the differential-drive kinematics and the
//! direction signs: wheel = (v -+ omega * b / 2) / r / (2 pi), left takes the minus.
WheelSpeeds wheel_speeds(double v, double omega, const DriveConfig& cfg) noexcept;

//! The last gate before any driver: a non-finite value becomes 0 and anything beyond
//! max_wheel_turns_s is clamped. Returns the number of values it had to change.
int sanitize(WheelSpeeds& w, double max_turns_s) noexcept;

#define FORMATION_CONCAT_(a, b) a##b
#define FORMATION_CONCAT(a, b) FORMATION_CONCAT_(a, b)
//! In a driver's .cpp: REGISTER_MOTOR_DRIVER("roboclaw", [](const DriveConfig& c) {...});
#define REGISTER_MOTOR_DRIVER(name, factory) \
  static const bool FORMATION_CONCAT(registered_driver_, __LINE__) = \
      ::robot::register_driver(name, factory)

}  // namespace robot
