#pragma once
//! @file serial_port.hpp
//! A raw POSIX serial port (termios): non-blocking reads of a bounded size, writes with a
//! bounded wait, and a check that the far end keeps taking what is written.
//!
//! Why each rule (issue 22, item 6):
//! - On a tty in raw mode with VMIN = VTIME = 0, read() returns 0 when nothing is waiting:
//!   that is not end of file. Only poll()'s POLLHUP / POLLERR (the adapter was pulled, the
//!   pty's other end closed) or a read error is a hang-up.
//! - Every read is bounded (`max_bytes`), so a flood of input costs at most that much work
//!   per call; the caller decides how many calls one control period may make.
//! - A peer that stops reading shows up three ways, whichever comes first: a write that
//!   cannot complete within its timeout (the kernel buffer is full), an output queue
//!   (TIOCOUTQ, real UARTs and USB serial) that has not drained for `stall_timeout_s`, or,
//!   one level up, the protocol's own feedback stopping (ODrive replies, CAN heartbeats).
//!   A pty reports no output queue, so there only the first and the last apply.

#include <cstddef>
#include <string>

namespace robot {

class SerialPort {
 public:
  //! [s] longest a write may wait for room before the peer counts as gone.
  static constexpr double kWriteTimeout = 0.05;
  //! [B] default bound of one read call.
  static constexpr std::size_t kReadChunk = 4096;

  SerialPort() = default;
  ~SerialPort() { close(); }
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;

  //! True for the rates open() can set (termios has no arbitrary rates).
  static bool baud_supported(int baud) noexcept;
  //! The supported rates, for error messages.
  static const char* supported_bauds() noexcept;
  //! Opens `path` raw 8N1 at `baud`. Returns false and sets error() on failure.
  bool open(const std::string& path, int baud);
  void close() noexcept;
  bool is_open() const noexcept { return fd_ >= 0; }
  bool is_tty() const noexcept { return tty_; }
  //! The descriptor, for the crash handler's one last write (-1 when closed).
  int fd() const noexcept { return fd_; }
  //! Drops whatever input is waiting (stale bytes from before a reconnect).
  void discard_input() noexcept;
  //! Writes all of `data` within `timeout_s` in total; false on error, on timeout (the
  //! peer does not read), or when the output queue has not drained for `stall_timeout_s`
  //! (0: that check off). `now_s` is the caller's monotonic time [s] for the stall clock.
  bool write_all(const std::string& data, double timeout_s = kWriteTimeout,
                 double stall_timeout_s = 0.0, double now_s = 0.0);
  //! Appends at most `max_bytes` of what is readable within `timeout_s` (0: no wait) to
  //! `out`; false on a hard error (hang-up, device removed). An empty read is not one.
  bool read_some(std::string& out, std::size_t max_bytes = kReadChunk, double timeout_s = 0.0);
  //! The same into a caller's buffer: bytes read (0: none waiting), or -1 on a hard error.
  long read_into(char* buf, std::size_t cap, double timeout_s = 0.0);
  const std::string& error() const noexcept { return error_; }

 private:
  int fd_ = -1;
  bool tty_ = false;
  double stall_since_ = -1.0;  // [s] output queue non-empty since; -1: drained
  std::string error_;
};

}  // namespace robot
