#pragma once
//! @file can_bus.hpp
//! Classic CAN frames over Linux SocketCAN or an SLCAN (Lawicel ASCII) serial adapter
//! such as CANable. Encoding is pure and unit-tested; the transports are thin.

#include <cstdint>
#include <memory>
#include <string>

#include "robot/serial_port.hpp"

namespace robot {

struct CanFrame {
  uint32_t id = 0;      //!< 11-bit standard identifier
  uint8_t len = 0;      //!< 0-8
  uint8_t data[8] = {};
  bool rtr = false;     //!< remote request
};

class CanBus {
 public:
  virtual ~CanBus() = default;
  virtual bool open() = 0;
  virtual void close() noexcept = 0;
  virtual bool send(const CanFrame& f) = 0;
  //! Non-blocking: returns true and fills `f` if a frame was waiting.
  virtual bool receive(CanFrame& f) = 0;
  //! False after a hard error (adapter unplugged); error() says why.
  virtual bool healthy() const noexcept = 0;
  virtual const std::string& error() const noexcept = 0;
};

//! `interface` is "socketcan" (channel: can0) or "slcan" (channel: serial port).
std::unique_ptr<CanBus> make_can_bus(const std::string& interface, const std::string& channel,
                                     int bitrate, int baud);

namespace slcan {
//! `t<id:3 hex><len><data hex>\r` (or `r<id><len>\r` for a remote frame).
std::string encode(const CanFrame& f);
//! Parses one SLCAN record without its `\r`; false if it is not a standard data frame.
bool decode(const std::string& record, CanFrame& f);
//! The `S<n>\r` code for a bitrate, or -1 for one SLCAN cannot set.
int bitrate_code(int bitrate) noexcept;
}  // namespace slcan

}  // namespace robot
