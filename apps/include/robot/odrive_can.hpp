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
  kRxSdo = 0x04,            //!< firmware 0.6: u8 opcode (0 read, 1 write), u16 endpoint, u8 0, value
  kTxSdo = 0x05,            //!< firmware 0.6, the answer to a read: u8 0, u16 endpoint, u8 0, value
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
//! RxSdo writes and reads of one endpoint (firmware 0.6; ids from its flat_endpoints.json).
CanFrame write_endpoint_f32(int node, uint16_t endpoint, float value) noexcept;
CanFrame write_endpoint_bool(int node, uint16_t endpoint, bool value) noexcept;
CanFrame read_endpoint(int node, uint16_t endpoint) noexcept;

//! An endpoint value read back (TxSdo): the raw 4 value bytes, little-endian.
struct SdoReply {
  int node = 0;
  uint16_t endpoint = 0;
  uint32_t raw = 0;
};
bool parse_tx_sdo(const CanFrame& f, SdoReply& r) noexcept;

struct Heartbeat {
  int node = 0;
  uint32_t axis_error = 0;
  uint8_t axis_state = 0;
};
//! True if `f` is a heartbeat (any node); fills `hb`.
bool parse_heartbeat(const CanFrame& f, Heartbeat& hb) noexcept;

}  // namespace robot::cansimple

namespace robot {

//! Endpoint ids of the ODrive's watchdog settings (firmware 0.6), or both -1: not set.
struct OdriveWatchdogEndpoints {
  int timeout = -1;  //!< axis0.config.watchdog_timeout (float32)
  int enable = -1;   //!< axis0.config.enable_watchdog (bool)
};

//! Two ODrive axes (one per wheel) on one CAN bus.
//!
//! After open() the driver is Starting: it has asked for closed loop and reports Ok only
//! once both axes have sent a heartbeat since the open that shows no axis error and the
//! closed-loop state. If that does not happen within drive.heartbeat_timeout_s of the
//! open, the open has failed (the reason names the axis). Once Running, any of these is
//! a fault: a heartbeat with a non-zero axis error, an axis out of closed loop, no
//! heartbeat for drive.heartbeat_timeout_s, more traffic than one period may read for as
//! long (a flooded bus delays heartbeats past any timeout), or a bus error.
//!
//! The ODrive's own watchdog over CAN: CANSimple has no message for it on firmware 0.5.
//! On 0.6, with `drive.options: {watchdog_timeout_endpoint: N, enable_watchdog_endpoint:
//! M}` (the ids of axis0.config.watchdog_timeout and axis0.config.enable_watchdog in the
//! firmware's flat_endpoints.json), every open writes drive.watchdog_timeout_s and
//! enables it on both axes, reads both back, and the driver stays Starting until both
//! axes have answered with those values. Without the options the factory warns on
//! stderr at --check and at start: the watchdog must then be set with odrivetool.
//!
//! Clear_Errors goes out at most once per fault episode: on the first open after an axis
//! reported an error, and not again until the axes have been healthy (a persistent error
//! is not cleared over and over, issue 22, item 3).
class OdriveCanDriver final : public MotorDriver {
 public:
  using Clock = std::function<double()>;  //!< [s] monotonic
  //! Frames one poll may read: a saturated 1 Mbit/s bus carries about 8000 frames/s, so
  //! this keeps up with it at periods up to 0.1 s and bounds a flood's cost per period.
  static constexpr int kMaxFramesPerPoll = 1024;

  using WatchdogEndpoints = OdriveWatchdogEndpoints;
  OdriveCanDriver(const DriveConfig& cfg, std::unique_ptr<CanBus> bus, Clock clock = {},
                  WatchdogEndpoints watchdog = {});
  const char* name() const noexcept override { return "odrive_can"; }
  DriverStatus open() override;
  DriverStatus command(const WheelSpeeds& s) override;
  DriverStatus poll() override;
  void shutdown() noexcept override;
  void close() noexcept override;
  void append_state_json(std::string& out) const override;
  int emergency_zero(std::string& bytes) const override;
  //! Clear_Errors frames sent so far (for the log and the tests).
  uint64_t clears_sent() const noexcept { return clears_sent_; }

 private:
  struct Axis {
    int node = 0;
    double last_heartbeat = -1.0;  // [s], -1: none since the open
    uint32_t error = 0;
    int state = -1;
    bool watchdog_confirmed = false;  // both settings read back as written, since the open
    bool timeout_ok = false, enable_ok = false;
  };
  DriverStatus health(double now);
  DriveConfig cfg_;
  std::unique_ptr<CanBus> bus_;
  Clock clock_;
  WatchdogEndpoints watchdog_;
  Axis axes_[2];
  double opened_at_ = 0.0;     // [s]
  bool starting_ = false;      // opened, not yet confirmed healthy
  bool error_seen_ = false;    // an axis reported an error that was not yet cleared
  bool cleared_ = false;       // Clear_Errors sent since the axes were last healthy
  double saturated_since_ = -1.0;  // [s] polls hitting kMaxFramesPerPoll since; -1: none
  uint64_t clears_sent_ = 0;
};

}  // namespace robot
