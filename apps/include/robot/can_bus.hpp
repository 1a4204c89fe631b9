#pragma once
//! @file can_bus.hpp
//! Classic CAN frames over Linux SocketCAN or an SLCAN (Lawicel ASCII) serial adapter
//! such as CANable. Encoding is pure and unit-tested; the transports are thin.

#include <array>
#include <cstddef>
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
  //! Non-blocking: returns true and fills `f` if a frame was waiting. One call does a
  //! bounded amount of work (at most one read of the transport), so a caller that bounds
  //! its calls per period bounds the whole receive path whatever the bus does.
  virtual bool receive(CanFrame& f) = 0;
  //! False after a hard error (adapter unplugged); error() says why.
  virtual bool healthy() const noexcept = 0;
  virtual const std::string& error() const noexcept = 0;
  //! A descriptor to which slcan::encode() bytes can be written as they are (SLCAN), for
  //! the crash handler; -1 otherwise.
  virtual int raw_stream_fd() const noexcept { return -1; }
};

//! `interface` is "socketcan" (channel: can0) or "slcan" (channel: serial port). For SLCAN,
//! `stall_timeout_s` > 0 fails a send once the adapter has not taken queued bytes for that
//! long (SerialPort::write_all).
std::unique_ptr<CanBus> make_can_bus(const std::string& interface, const std::string& channel,
                                     int bitrate, int baud, double stall_timeout_s = 0.0);

namespace slcan {
//! `t<id:3 hex><len><data hex>\r` (or `r<id><len>\r` for a remote frame).
std::string encode(const CanFrame& f);
//! Parses one SLCAN record without its `\r`; false if it is not a standard data frame.
bool decode(const char* record, std::size_t n, CanFrame& f) noexcept;
inline bool decode(const std::string& record, CanFrame& f) noexcept {
  return decode(record.data(), record.size(), f);
}
//! The `S<n>\r` code for a bitrate, or -1 for one SLCAN cannot set.
int bitrate_code(int bitrate) noexcept;

//! Splits an SLCAN byte stream into records. A fixed buffer with a read offset: records
//! are parsed where they lie, the unparsed tail moves to the front only when the buffer
//! is full (at most one partial record), so the work per byte is constant however fast
//! bytes arrive (issue 22, item 4: erasing from the front of a growing string was
//! quadratic under a flood). A run of kCapacity bytes without a terminator is garbage and
//! dropped.
class RecordBuffer {
 public:
  static constexpr std::size_t kCapacity = 4096;  //!< [B] far above a record (<= 30 B)
  //! Where new bytes go, and how many fit; call commit() with what was written there.
  char* space() noexcept;
  std::size_t space_left() const noexcept { return kCapacity - tail_; }
  void commit(std::size_t n) noexcept { tail_ += n; }
  //! The next complete record (without its terminator, `\r`, `\n` or bell); false if none.
  bool next(const char*& record, std::size_t& n) noexcept;
  void clear() noexcept { head_ = tail_ = 0; }
  std::size_t buffered() const noexcept { return tail_ - head_; }
  uint64_t dropped_bytes() const noexcept { return dropped_; }

 private:
  std::array<char, kCapacity> buf_{};
  std::size_t head_ = 0, tail_ = 0;
  uint64_t dropped_ = 0;
};

}  // namespace slcan

}  // namespace robot
