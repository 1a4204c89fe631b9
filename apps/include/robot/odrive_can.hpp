#pragma once
//! @file odrive_can.hpp
//! ODrive CANSimple: frame id = node_id << 5 | cmd_id (11 bits), little-endian payloads.
//! Framing is pure (unit-tested against known frames); OdriveCanDriver runs the protocol
//! over any CanBus (SocketCAN or SLCAN).

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "robot/can_bus.hpp"
#include "robot/driver.hpp"

namespace robot::cansimple {

enum Cmd : uint32_t {
  kHeartbeat = 0x01,        //!< ODrive -> host: axis_error u32, axis_state u8, ...
  kEstop = 0x02,
  kSetAxisState = 0x07,     //!< u32 requested state
  kGetEncoderEstimates = 0x09,
  kSetControllerMode = 0x0B,  //!< u32 control mode, u32 input mode
  kSetInputVel = 0x0D,      //!< float32 turns/s, float32 torque feed-forward [Nm]
  kClearErrors = 0x18,
};
enum AxisState : uint32_t { kIdle = 1, kClosedLoop = 8 };
enum ControlMode : uint32_t { kVelocityControl = 2 };
enum InputMode : uint32_t { kPassthrough = 1 };

constexpr uint32_t frame_id(int node, uint32_t cmd) noexcept {
  return (static_cast<uint32_t>(node) & 0x3Fu) << 5 | (cmd & 0x1Fu);
}
constexpr int node_of(uint32_t id) noexcept { return static_cast<int>(id >> 5); }
constexpr uint32_t cmd_of(uint32_t id) noexcept { return id & 0x1Fu; }

CanFrame set_input_vel(int node, float turns_s, float torque_ff = 0.0f) noexcept;
CanFrame set_axis_state(int node, uint32_t state) noexcept;
CanFrame set_controller_mode(int node, uint32_t control_mode, uint32_t input_mode) noexcept;
CanFrame clear_errors(int node) noexcept;

struct Heartbeat {
  int node = 0;
  uint32_t axis_error = 0;
  uint8_t axis_state = 0;
};
//! True if `f` is a heartbeat (any node); fills `hb`.
bool parse_heartbeat(const CanFrame& f, Heartbeat& hb) noexcept;

}  // namespace robot::cansimple

namespace robot {

//! Two ODrive axes (one per wheel) on one CAN bus.
//! Faults: a heartbeat with a non-zero axis error, an axis leaving closed loop after it
//! reached it, no heartbeat for drive.heartbeat_timeout_s, or a bus error.
class OdriveCanDriver final : public MotorDriver {
 public:
  using Clock = std::function<double()>;  //!< [s] monotonic
  OdriveCanDriver(const DriveConfig& cfg, std::unique_ptr<CanBus> bus, Clock clock = {});
  const char* name() const noexcept override { return "odrive_can"; }
  DriverStatus open() override;
  DriverStatus command(const WheelSpeeds& s) override;
  DriverStatus poll() override;
  void shutdown() noexcept override;
  void close() noexcept override;
  void append_state_json(std::string& out) const override;

 private:
  struct Axis {
    int node = 0;
    double last_heartbeat = -1.0;  // [s], -1: none yet
    uint32_t error = 0;
    int state = -1;
    bool reached_closed_loop = false;
  };
  DriveConfig cfg_;
  std::unique_ptr<CanBus> bus_;
  Clock clock_;
  Axis axes_[2];
  double opened_at_ = 0.0;
  bool opened_once_ = false;
};

}  // namespace robot
