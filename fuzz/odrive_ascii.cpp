// Fuzz target: what an ODrive (or whatever sits on the cable) answers the robot's ASCII
// driver (apps/src/drivers/odrive_ascii.cpp), through the real driver and SerialPort on a
// pseudo-terminal. Byte 0 sets the chunk size in which the bytes arrive (1..64); the rest
// is the stream, played into the pty one chunk per driver call (command or poll, in
// turn), each chunk read before the call. After a fault the driver is opened again, as
// the driver supervisor does.
//
// Contract: whatever comes back, the driver throws nothing, and what it writes to the
// ODrive stays well-formed: whole lines of the commands it knows (`v`, `u`, `w`, `r`,
// `sc`), every velocity finite and within drive.max_wheel_turns_s.
#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <memory>
#include <string>

#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include "fuzz_common.hpp"
#include "robot/config.hpp"
#include "robot/driver.hpp"

namespace {

constexpr std::size_t kMaxInput = 16 * 1024;  // [B]

struct Pty {
  int master = -1, slave = -1;  // the slave stays open here too: poll() on it says when
                                // bytes written to the master are readable by the driver
  std::string path;
  Pty() {
    if (::openpty(&master, &slave, nullptr, nullptr, nullptr) != 0) fuzz::fail("odrive_ascii", "openpty failed");
    termios t{};
    for (int fd : {master, slave}) {
      ::tcgetattr(fd, &t);
      ::cfmakeraw(&t);
      ::tcsetattr(fd, TCSANOW, &t);
    }
    ::fcntl(master, F_SETFL, ::fcntl(master, F_GETFL) | O_NONBLOCK);
    path = ::ttyname(slave);
  }
};

class Output {
 public:
  explicit Output(double max_speed) : max_(max_speed) {}
  //! Reads what the driver wrote and checks every complete line.
  void drain(int master) {
    char b[4096];
    for (;;) {
      const ssize_t n = ::read(master, b, sizeof b);
      if (n <= 0) break;
      for (ssize_t i = 0; i < n; ++i) {
        if (b[i] != '\n') {
          line_ += b[i];
          if (line_.size() > 200) fuzz::fail("odrive_ascii", "the driver wrote a line over 200 bytes");
          continue;
        }
        check(line_);
        line_.clear();
      }
    }
  }
  void clear() { line_.clear(); }

 private:
  void check(const std::string& l) const {
    auto bad = [&](const char* why) { fuzz::fail("odrive_ascii", std::string(why) + ": \"" + l + "\""); };
    if (l.rfind("v ", 0) == 0) {
      int axis = -1;
      double speed = NAN, torque = NAN;
      if (std::sscanf(l.c_str(), "v %d %lf %lf", &axis, &speed, &torque) != 3) bad("malformed velocity command");
      if (!std::isfinite(speed) || std::fabs(speed) > max_ + 1e-9) bad("velocity not finite or over max_wheel_turns_s");
    } else if (!(l.rfind("u ", 0) == 0 || l.rfind("w axis", 0) == 0 || l.rfind("r axis", 0) == 0 || l == "sc")) {
      bad("a line the driver has no business writing");
    }
  }
  double max_;
  std::string line_;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  if (size > kMaxInput) return -1;
  static Pty pty;
  static const bool trace = std::getenv("FUZZ_TRACE") != nullptr;  // each call's status on stderr
  robot::DriveConfig cfg;
  cfg.driver = "odrive_ascii";
  cfg.port = pty.path;
  cfg.max_wheel_speed = 5.0;
  Output out(cfg.max_wheel_speed);
  const std::size_t chunk = 1 + data[0] % 64;
  std::unique_ptr<robot::MotorDriver> drv;
  try {
    drv = robot::make_driver(cfg);
    robot::DriverStatus st = drv->open();
    out.drain(pty.master);
    std::size_t pos = 1;
    for (int k = 0; pos < size && k < 4096; ++k) {
      if (!st.ok) {
        drv->close();
        st = drv->open();
        out.drain(pty.master);
        if (!st.ok) break;
      }
      const std::size_t n = std::min(chunk, size - pos);
      if (::write(pty.master, data + pos, n) != static_cast<ssize_t>(n)) fuzz::fail("odrive_ascii", "pty write failed");
      pos += n;
      // The bytes cross the pty asynchronously: wait until the driver can read them.
      pollfd p{pty.slave, POLLIN, 0};
      ::poll(&p, 1, 100);
      st = (k % 2) ? drv->command({0.5, -0.5}) : drv->poll();
      out.drain(pty.master);
      if (trace) std::fprintf(stderr, "call %d: %s %s\n", k, !st.ok ? "Fail" : st.ready ? "Ok" : "Starting", st.error.c_str());
    }
    drv->shutdown();
    drv->close();
  } catch (const std::exception& e) {
    fuzz::fail("odrive_ascii", std::string("the driver threw: ") + e.what());
  }
  out.drain(pty.master);
  // Whatever the driver left unread must not reach the next input.
  tcflush(pty.slave, TCIOFLUSH);
  return 0;
}
