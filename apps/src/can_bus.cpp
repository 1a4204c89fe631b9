#include "robot/can_bus.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>

#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>
#include <linux/can.h>
#include <linux/can/raw.h>

namespace robot {

namespace slcan {

std::string encode(const CanFrame& f) {
  char b[32];
  int n = std::snprintf(b, sizeof b, "%c%03X%u", f.rtr ? 'r' : 't',
                        static_cast<unsigned>(f.id & 0x7FFu), static_cast<unsigned>(f.len));
  if (!f.rtr)
    for (int i = 0; i < f.len && i < 8; ++i)
      n += std::snprintf(b + n, sizeof b - n, "%02X", static_cast<unsigned>(f.data[i]));
  b[n++] = '\r';
  return std::string(b, static_cast<std::size_t>(n));
}

namespace {
int hex(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}
}  // namespace

bool decode(const char* r, std::size_t n, CanFrame& f) noexcept {
  if (n < 5 || (r[0] != 't' && r[0] != 'r')) return false;
  uint32_t id = 0;
  for (int i = 1; i <= 3; ++i) {
    int h = hex(r[i]);
    if (h < 0) return false;
    id = id << 4 | static_cast<uint32_t>(h);
  }
  // Three hex digits reach 0xFFF; a standard identifier has 11 bits. Beyond it, node_of()
  // would read node ids over 63 (found by fuzz/slcan_stream.cpp).
  if (id > 0x7FFu) return false;
  int len = hex(r[4]);
  if (len < 0 || len > 8) return false;
  f = CanFrame{};
  f.id = id;
  f.len = static_cast<uint8_t>(len);
  f.rtr = r[0] == 'r';
  if (f.rtr) return true;
  if (n < 5u + 2u * static_cast<unsigned>(len)) return false;
  for (int i = 0; i < len; ++i) {
    int hi = hex(r[5 + 2 * i]), lo = hex(r[6 + 2 * i]);
    if (hi < 0 || lo < 0) return false;
    f.data[i] = static_cast<uint8_t>(hi << 4 | lo);
  }
  return true;
}

char* RecordBuffer::space() noexcept {
  if (head_ > 0) {
    // Compaction. Callers ask for space once next() found no record, so what moves is at
    // most one partial record.
    std::memmove(buf_.data(), buf_.data() + head_, tail_ - head_);
    tail_ -= head_;
    head_ = 0;
  } else if (tail_ == kCapacity) {  // kCapacity bytes without a terminator: not SLCAN
    dropped_ += tail_;
    tail_ = 0;
  }
  return buf_.data() + tail_;
}

bool RecordBuffer::next(const char*& record, std::size_t& n) noexcept {
  for (std::size_t i = head_; i < tail_; ++i) {
    const char c = buf_[i];
    if (c == '\r' || c == '\n' || c == '\a') {
      record = buf_.data() + head_;
      n = i - head_;
      head_ = i + 1;
      if (head_ == tail_) head_ = tail_ = 0;  // the record's bytes stay valid until the next write
      return true;
    }
  }
  return false;
}

int bitrate_code(int bitrate) noexcept {
  switch (bitrate) {
    case 10000: return 0;
    case 20000: return 1;
    case 50000: return 2;
    case 100000: return 3;
    case 125000: return 4;
    case 250000: return 5;
    case 500000: return 6;
    case 800000: return 7;
    case 1000000: return 8;
    default: return -1;
  }
}

}  // namespace slcan

namespace {

double mono_s() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

class SlcanBus final : public CanBus {
 public:
  SlcanBus(std::string port, int bitrate, int baud, double stall_timeout_s)
      : port_name_(std::move(port)), bitrate_(bitrate), baud_(baud),
        stall_timeout_(stall_timeout_s) {}
  bool open() override {
    healthy_ = false;
    if (!port_.open(port_name_, baud_)) return set_error(port_.error());
    int code = slcan::bitrate_code(bitrate_);
    if (code < 0) return set_error("slcan: unsupported bitrate " + std::to_string(bitrate_));
    // Close any open channel, set the bitrate, open it (Lawicel: C, S<n>, O).
    std::string init = "C\rS" + std::to_string(code) + "\rO\r";
    // Bytes from before this open (a previous session, a flood) are stale.
    port_.discard_input();
    rx_.clear();
    if (!port_.write_all(init, 0.2)) return set_error(port_.error());
    healthy_ = true;
    return true;
  }
  void close() noexcept override {
    if (port_.is_open()) port_.write_all("C\r", 0.05);
    port_.close();
  }
  bool send(const CanFrame& f) override {
    if (!port_.write_all(slcan::encode(f), SerialPort::kWriteTimeout, stall_timeout_, mono_s())) {
      healthy_ = false;
      return set_error(port_.error());
    }
    return true;
  }
  bool receive(CanFrame& f) override {
    if (!port_.is_open()) return false;
    bool read_once = false;
    for (;;) {
      const char* rec = nullptr;
      std::size_t n = 0;
      while (rx_.next(rec, n))
        if (slcan::decode(rec, n, f)) return true;
      // Acknowledgements ("z", "", bell) and extended frames were skipped. One read per
      // call at most: the caller's limit on calls is the limit on work.
      if (read_once) return false;
      read_once = true;
      char* dst = rx_.space();
      long got = port_.read_into(dst, rx_.space_left());
      if (got < 0) {
        healthy_ = false;
        set_error(port_.error());
        return false;
      }
      if (got == 0) return false;
      rx_.commit(static_cast<std::size_t>(got));
    }
  }
  bool healthy() const noexcept override { return healthy_; }
  const std::string& error() const noexcept override { return error_; }
  int raw_stream_fd() const noexcept override { return port_.fd(); }

 private:
  bool set_error(std::string e) {
    error_ = std::move(e);
    return false;
  }
  std::string port_name_;
  int bitrate_, baud_;
  double stall_timeout_;  // [s] output queue not draining this long: the adapter is stuck
  SerialPort port_;
  slcan::RecordBuffer rx_;
  std::string error_;
  bool healthy_ = false;
};

class SocketCanBus final : public CanBus {
 public:
  explicit SocketCanBus(std::string ifname) : ifname_(std::move(ifname)) {}
  ~SocketCanBus() override { close(); }
  bool open() override {
    close();
    healthy_ = false;
    fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (fd_ < 0) return set_error(std::string("socket(AF_CAN): ") + std::strerror(errno));
    ifreq ifr{};
    std::snprintf(ifr.ifr_name, IFNAMSIZ, "%s", ifname_.c_str());
    if (::ioctl(fd_, SIOCGIFINDEX, &ifr) < 0) {
      set_error("CAN interface " + ifname_ + ": " + std::strerror(errno));
      close();
      return false;
    }
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0) {
      set_error("bind " + ifname_ + ": " + std::strerror(errno));
      close();
      return false;
    }
    healthy_ = true;
    return true;
  }
  void close() noexcept override {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  bool send(const CanFrame& f) override {
    can_frame k{};
    k.can_id = (f.id & CAN_SFF_MASK) | (f.rtr ? CAN_RTR_FLAG : 0);
    k.can_dlc = f.len;
    std::memcpy(k.data, f.data, 8);
    if (::write(fd_, &k, sizeof k) != static_cast<ssize_t>(sizeof k)) {
      if (errno != EAGAIN && errno != ENOBUFS) healthy_ = false;
      return set_error(std::string("CAN write: ") + std::strerror(errno));
    }
    return true;
  }
  bool receive(CanFrame& f) override {
    if (fd_ < 0) return false;
    can_frame k{};
    ssize_t n = ::read(fd_, &k, sizeof k);
    if (n != static_cast<ssize_t>(sizeof k)) {
      if (n < 0 && errno != EAGAIN && errno != EINTR) {
        healthy_ = false;
        set_error(std::string("CAN read: ") + std::strerror(errno));
      }
      return false;
    }
    if (k.can_id & CAN_EFF_FLAG) return false;
    f = CanFrame{};
    f.id = k.can_id & CAN_SFF_MASK;
    f.rtr = (k.can_id & CAN_RTR_FLAG) != 0;
    f.len = k.can_dlc > 8 ? 8 : k.can_dlc;
    std::memcpy(f.data, k.data, 8);
    return true;
  }
  bool healthy() const noexcept override { return healthy_; }
  const std::string& error() const noexcept override { return error_; }

 private:
  bool set_error(std::string e) {
    error_ = std::move(e);
    return false;
  }
  std::string ifname_;
  int fd_ = -1;
  bool healthy_ = false;
  std::string error_;
};

}  // namespace

std::unique_ptr<CanBus> make_can_bus(const std::string& interface, const std::string& channel,
                                     int bitrate, int baud, double stall_timeout_s) {
  if (interface == "slcan")
    return std::make_unique<SlcanBus>(channel, bitrate, baud, stall_timeout_s);
  return std::make_unique<SocketCanBus>(channel);
}

}  // namespace robot
