#include "robot/serial_port.hpp"

#include <cerrno>
#include <cstring>

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

namespace robot {

namespace {
speed_t baud_flag(int baud) {
  switch (baud) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 460800: return B460800;
    case 921600: return B921600;
    case 1000000: return B1000000;
    case 2000000: return B2000000;
    default: return B115200;
  }
}
}  // namespace

bool SerialPort::open(const std::string& path, int baud) {
  close();
  fd_ = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) {
    error_ = "open " + path + ": " + std::strerror(errno);
    return false;
  }
  termios tio{};
  if (tcgetattr(fd_, &tio) == 0) {
    cfmakeraw(&tio);
    tio.c_cflag |= CLOCAL | CREAD;
    tio.c_cc[VMIN] = 0;
    tio.c_cc[VTIME] = 0;
    cfsetispeed(&tio, baud_flag(baud));
    cfsetospeed(&tio, baud_flag(baud));
    tcsetattr(fd_, TCSANOW, &tio);
  }  // not a tty (a plain file, in tests): write as is
  error_.clear();
  return true;
}

void SerialPort::close() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

bool SerialPort::write_all(const std::string& data, double timeout_s) {
  if (fd_ < 0) {
    error_ = "port not open";
    return false;
  }
  std::size_t done = 0;
  int waits = 0;
  while (done < data.size()) {
    ssize_t n = ::write(fd_, data.data() + done, data.size() - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno != EAGAIN) {
      error_ = std::string("write: ") + std::strerror(errno);
      return false;
    }
    pollfd p{fd_, POLLOUT, 0};
    int r = ::poll(&p, 1, static_cast<int>(timeout_s * 1000.0) + 1);
    if (r <= 0 || ++waits > 3) {
      error_ = "write: timed out (peer not reading)";
      return false;
    }
    if (p.revents & (POLLERR | POLLHUP | POLLNVAL)) {
      error_ = "write: port hung up";
      return false;
    }
  }
  return true;
}

bool SerialPort::read_some(std::string& out, double timeout_s) {
  if (fd_ < 0) {
    error_ = "port not open";
    return false;
  }
  pollfd p{fd_, POLLIN, 0};
  int r = ::poll(&p, 1, static_cast<int>(timeout_s * 1000.0));
  if (r < 0) return errno == EINTR;
  if (r == 0) return true;
  if (p.revents & POLLIN) {
    char buf[512];
    for (;;) {
      ssize_t n = ::read(fd_, buf, sizeof buf);
      if (n > 0) {
        out.append(buf, static_cast<std::size_t>(n));
        if (n < static_cast<ssize_t>(sizeof buf)) break;
        continue;
      }
      if (n < 0 && (errno == EAGAIN || errno == EINTR)) break;
      error_ = n == 0 ? "read: end of file" : std::string("read: ") + std::strerror(errno);
      return false;
    }
    return true;
  }
  if (p.revents & (POLLERR | POLLHUP | POLLNVAL)) {
    error_ = "read: port hung up";
    return false;
  }
  return true;
}

}  // namespace robot
