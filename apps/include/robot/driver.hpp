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

//! What a driver call reports. Anything but Ok is a fault that the app handles
//! (command zero if possible, log, reconnect with backoff, exit after a while).
struct DriverStatus {
  bool ok = true;
  std::string error;  //!< human-readable, for the log
  static DriverStatus Ok() { return {}; }
  static DriverStatus Fail(std::string e) { return {false, std::move(e)}; }
};

class MotorDriver {
 public:
  virtual ~MotorDriver() = default;
  virtual const char* name() const noexcept = 0;
  //! Connects and enables the motors (closed loop, watchdog). May be called again after a
  //! failure or close() to reconnect.
  virtual DriverStatus open() = 0;
  //! Sends one command. `speeds` has already been checked: finite and within
  //! drive.max_wheel_turns_s. Also feeds any watchdog and checks feedback (heartbeats).
  virtual DriverStatus command(const WheelSpeeds& speeds) = 0;
  //! Reads pending feedback without commanding (called every period even when idle).
  virtual DriverStatus poll() { return DriverStatus::Ok(); }
  //! Best effort: zero speed and disable the motors (CAN axes idle). Never throws.
  virtual void shutdown() noexcept = 0;
  //! Releases the port; open() may follow.
  virtual void close() noexcept = 0;
  //! Appends a short JSON object of driver-specific state for the log (or `null`) to
  //! `out`, which the log reserved once: the loop allocates nothing.
  virtual void append_state_json(std::string& out) const { out += "null"; }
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
