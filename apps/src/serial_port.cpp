#include "robot/serial_port.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>

#include <fcntl.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

namespace robot {

namespace {

//! The termios flag for `baud`, or B0 for a rate termios cannot set.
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
    default: return B0;
  }
}

int poll_ms(double timeout_s) {
  if (!(timeout_s > 0.0)) return 0;
  return static_cast<int>(std::ceil(timeout_s * 1000.0));
}

constexpr short kHangup = POLLERR | POLLHUP | POLLNVAL;

double mono_s() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace

bool SerialPort::baud_supported(int baud) noexcept { return baud_flag(baud) != B0; }

const char* SerialPort::supported_bauds() noexcept {
  return "9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600, 1000000, 2000000";
}

bool SerialPort::open(const std::string& path, int baud) {
  close();
  const speed_t speed = baud_flag(baud);
  if (speed == B0) {
    error_ = "open " + path + ": unsupported baud " + std::to_string(baud) + " (" +
             supported_bauds() + ")";
    return false;
  }
  fd_ = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) {
    error_ = "open " + path + ": " + std::strerror(errno);
    return false;
  }
  termios tio{};
  tty_ = tcgetattr(fd_, &tio) == 0;
  if (tty_) {
    cfmakeraw(&tio);
    tio.c_cflag |= CLOCAL | CREAD;
    tio.c_cc[VMIN] = 0;
    tio.c_cc[VTIME] = 0;
    cfsetispeed(&tio, speed);
    cfsetospeed(&tio, speed);
    if (tcsetattr(fd_, TCSANOW, &tio) != 0) {
      error_ = "configure " + path + ": " + std::strerror(errno);
      close();
      return false;
    }
  }  // not a tty (a plain file, in tests): read and write as is
  stall_since_ = -1.0;
  error_.clear();
  return true;
}

void SerialPort::close() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  tty_ = false;
}

void SerialPort::discard_input() noexcept {
  if (fd_ < 0) return;
  if (tty_) tcflush(fd_, TCIFLUSH);
  char sink[1024];
  // What arrived between the flush and now, bounded: a flooding peer cannot keep us here.
  for (int i = 0; i < 64 && ::read(fd_, sink, sizeof sink) > 0; ++i) {
  }
}

bool SerialPort::write_all(const std::string& data, double timeout_s, double stall_timeout_s,
                           double now_s) {
  if (fd_ < 0) {
    error_ = "port not open";
    return false;
  }
  if (tty_ && stall_timeout_s > 0.0) {
    // What the previous writes left in the output queue. A UART or USB serial link drains
    // a period's few dozen bytes in milliseconds; a queue that stays non-empty means the
    // far end has stopped taking data.
    int queued = 0;
    if (::ioctl(fd_, TIOCOUTQ, &queued) == 0 && queued > 0) {
      if (stall_since_ < 0.0) stall_since_ = now_s;
      if (now_s - stall_since_ > stall_timeout_s) {
        error_ = "write: " + std::to_string(queued) + " bytes not taken for " +
                 std::to_string(now_s - stall_since_) + " s (peer not reading)";
        return false;
      }
    } else {
      stall_since_ = -1.0;
    }
  }
  std::size_t done = 0;
  const double give_up = mono_s() + timeout_s;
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
    // The kernel buffer is full: wait for room, within what is left of the timeout.
    const double left = give_up - mono_s();
    if (left <= 0.0) {
      error_ = "write: timed out with " + std::to_string(data.size() - done) +
               " bytes left (peer not reading)";
      return false;
    }
    pollfd p{fd_, POLLOUT, 0};
    int r = ::poll(&p, 1, poll_ms(left));
    if (r < 0 && errno != EINTR) {
      error_ = std::string("write: poll: ") + std::strerror(errno);
      return false;
    }
    if (r > 0 && (p.revents & kHangup)) {
      error_ = "write: port hung up";
      return false;
    }
  }
  return true;
}

long SerialPort::read_into(char* buf, std::size_t cap, double timeout_s) {
  if (fd_ < 0) {
    error_ = "port not open";
    return -1;
  }
  if (cap == 0) return 0;
  pollfd p{fd_, POLLIN, 0};
  int r = ::poll(&p, 1, poll_ms(timeout_s));
  if (r < 0) {
    if (errno == EINTR) return 0;
    error_ = std::string("read: poll: ") + std::strerror(errno);
    return -1;
  }
  if (r == 0) return 0;
  if (p.revents & POLLIN) {
    ssize_t n = ::read(fd_, buf, cap);
    if (n > 0) return static_cast<long>(n);
    if (n < 0 && (errno == EAGAIN || errno == EINTR)) return 0;
    if (n < 0) {
      error_ = std::string("read: ") + std::strerror(errno);
      return -1;
    }
    // n == 0: on a raw tty that is "nothing waiting", not end of file; a hang-up is what
    // poll() says it is.
    if (!(p.revents & kHangup)) return 0;
  }
  if (p.revents & kHangup) {
    error_ = "read: port hung up";
    return -1;
  }
  return 0;
}

bool SerialPort::read_some(std::string& out, std::size_t max_bytes, double timeout_s) {
  char buf[1024];
  std::size_t got = 0;
  double wait = timeout_s;
  while (got < max_bytes) {
    const std::size_t want = std::min(sizeof buf, max_bytes - got);
    long n = read_into(buf, want, wait);
    if (n < 0) return false;
    if (n == 0) break;
    out.append(buf, static_cast<std::size_t>(n));
    got += static_cast<std::size_t>(n);
    wait = 0.0;  // only the first read waits
  }
  return true;
}

}  // namespace robot
