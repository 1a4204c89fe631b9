// Fuzz target: what an SLCAN adapter sends back (Lawicel ASCII), through the robot's own
// receive path: slcan::RecordBuffer splits the byte stream into records, slcan::decode
// reads each, and OdriveCanDriver (CANSimple) acts on the frames. Byte 0 sets the chunk
// size in which bytes arrive (1..64, as reads from the serial port deliver them) and
// byte 1 how far the driver's clock moves per call (0..310 ms: a late period included); the
// rest is the stream. After a fault the driver is closed and opened again, as the app's
// driver supervisor does.
// The bus below is SlcanBus::receive with the serial port replaced by the input.
//
// Contract:
// - decode: a frame it accepts has an 11-bit id and len <= 8, and encode() of it decodes
//   to the same frame;
// - the driver: Ok (ready) only while both axes' newest heartbeat since the open is no
//   older than heartbeat_timeout_s and shows no axis error and closed loop
//   (odrive_can.hpp); an unhealthy axis is never reported ready.
#include <cstdint>
#include <cstring>
#include <deque>
#include <memory>
#include <string>

#include "fuzz_common.hpp"
#include "robot/can_bus.hpp"
#include "robot/config.hpp"
#include "robot/odrive_can.hpp"

namespace {

struct Stream {
  const uint8_t* data = nullptr;
  std::size_t size = 0, pos = 0, chunk = 1;
};

struct Seen {
  double t = -1.0;  // [s] of the newest heartbeat, -1: none since the open
  uint32_t error = 0;
  int state = -1;
};

// SlcanBus's receive() over the fuzz input: at most one "read" (one chunk) per call.
class StreamBus final : public robot::CanBus {
 public:
  //! Notes every heartbeat it hands the driver in `seen` (per wheel), at time `*now`.
  StreamBus(Stream& s, const robot::DriveConfig& cfg, const double* now, Seen* seen)
      : s_(s), cfg_(cfg), now_(now), seen_(seen) {}
  bool open() override { return true; }
  void close() noexcept override {}
  bool send(const robot::CanFrame&) override { return true; }
  bool receive(robot::CanFrame& f) override {
    bool read_once = false;
    for (;;) {
      const char* rec = nullptr;
      std::size_t n = 0;
      while (rx_.next(rec, n)) {
        if (!robot::slcan::decode(rec, n, f)) continue;
        check_frame(f);
        robot::cansimple::Heartbeat hb;
        if (robot::cansimple::parse_heartbeat(f, hb))
          for (int i = 0; i < 2; ++i)
            if (hb.node == cfg_.node_ids[i]) seen_[i] = {*now_, hb.axis_error, hb.axis_state};
        return true;
      }
      if (read_once || s_.pos >= s_.size) return false;
      read_once = true;
      char* dst = rx_.space();
      const std::size_t room = rx_.space_left();
      if (room == 0) fuzz::fail("slcan_stream", "RecordBuffer has no space after space()");
      std::size_t got = s_.chunk;
      if (got > room) got = room;
      if (got > s_.size - s_.pos) got = s_.size - s_.pos;
      std::memcpy(dst, s_.data + s_.pos, got);
      s_.pos += got;
      rx_.commit(got);
    }
  }
  bool healthy() const noexcept override { return true; }
  const std::string& error() const noexcept override { return error_; }

 private:
  static void check_frame(const robot::CanFrame& f) {
    if (f.id > 0x7FF || f.len > 8) fuzz::fail("slcan_stream", "decode accepted id " + std::to_string(f.id) +
                                                                  " len " + std::to_string(f.len));
    const std::string again = robot::slcan::encode(f);
    robot::CanFrame g;
    if (again.empty() || again.back() != '\r' || !robot::slcan::decode(again.data(), again.size() - 1, g))
      fuzz::fail("slcan_stream", "encode() of a decoded frame does not decode: " + again);
    if (g.id != f.id || g.len != f.len || g.rtr != f.rtr ||
        (!f.rtr && std::memcmp(g.data, f.data, f.len) != 0))
      fuzz::fail("slcan_stream", "decode(encode(frame)) differs from the frame: " + again);
  }
  Stream& s_;
  const robot::DriveConfig& cfg_;
  const double* now_;
  Seen* seen_;
  robot::slcan::RecordBuffer rx_;
  std::string error_;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 2) return 0;
  Stream s;
  s.chunk = 1 + data[0] % 64;
  const double dt = 0.01 * (data[1] % 32);  // [s] per driver call
  s.data = data + 2;
  s.size = size - 2;
  robot::DriveConfig cfg;
  cfg.driver = "odrive_can";
  double now = 100.0;  // [s]
  Seen seen[2];
  auto bus = std::make_unique<StreamBus>(s, cfg, &now, seen);
  robot::OdriveCanDriver drv(cfg, std::move(bus), [&now] { return now; });
  if (!drv.open().ok) return 0;
  for (int k = 0; k < 4096 && s.pos < s.size; ++k) {
    now += dt;
    const robot::DriverStatus st = (k % 2) ? drv.command({0.5, -0.5}) : drv.poll();
    if (!st.ok) {
      // What the app's driver supervisor does: close, wait the backoff, open again.
      drv.close();
      now += cfg.retry_initial;
      seen[0] = seen[1] = Seen{};
      if (!drv.open().ok) return 0;
      continue;
    }
    if (st.ready)
      for (int i = 0; i < 2; ++i) {
        const Seen& a = seen[i];
        if (a.t < 0 || now - a.t > cfg.heartbeat_timeout || a.error != 0 ||
            a.state != static_cast<int>(robot::cansimple::kClosedLoop))
          fuzz::fail("slcan_stream", "driver Ok while axis " + std::to_string(i) + " is not healthy (last heartbeat " +
                                         (a.t < 0 ? std::string("none") : std::to_string(now - a.t) + " s ago") +
                                         ", error " + std::to_string(a.error) + ", state " + std::to_string(a.state) + ")");
      }
  }
  return 0;
}
