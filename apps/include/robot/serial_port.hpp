#pragma once
//! @file serial_port.hpp
//! A raw POSIX serial port (termios), non-blocking reads, writes with a bounded wait.

#include <cstddef>
#include <string>

namespace robot {

class SerialPort {
 public:
  SerialPort() = default;
  ~SerialPort() { close(); }
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;

  //! Opens `path` raw 8N1 at `baud`. Returns false and sets error() on failure.
  bool open(const std::string& path, int baud);
  void close() noexcept;
  bool is_open() const noexcept { return fd_ >= 0; }
  //! Writes all of `data` within `timeout_s`; false on error or timeout (the peer is gone).
  bool write_all(const std::string& data, double timeout_s = 0.05);
  //! Appends whatever is readable within `timeout_s` (0: no wait) to `out`; false on a
  //! hard error (hang-up, device removed).
  bool read_some(std::string& out, double timeout_s = 0.0);
  const std::string& error() const noexcept { return error_; }

 private:
  int fd_ = -1;
  std::string error_;
};

}  // namespace robot
