// The drivers' transport and fault handling (issue 22, items 3, 4, 5 and 6): a serial
// port on a real pseudo-terminal, the SLCAN record buffer under a flood, the CAN driver's
// bounded poll, the DriverSupervisor's fault episodes with a fake driver and clock, and
// the config rules for the watchdogs.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <poll.h>
#include <stdlib.h>
#include <unistd.h>

#include <cstring>
#include <string>
#include <vector>

#include "fake_can.hpp"
#include "robot/can_bus.hpp"
#include "robot/config.hpp"
#include "robot/driver.hpp"
#include "robot/driver_supervisor.hpp"
#include "robot/odrive_can.hpp"
#include "robot/serial_port.hpp"

using namespace robot;
using namespace fake_can;

namespace {

//! A pseudo-terminal: the test holds the master, the port under test opens the slave.
struct Pty {
  int master = -1;
  std::string slave;
  Pty() {
    master = posix_openpt(O_RDWR | O_NOCTTY);
    EXPECT_GE(master, 0);
    EXPECT_EQ(grantpt(master), 0);
    EXPECT_EQ(unlockpt(master), 0);
    slave = ptsname(master);
  }
  ~Pty() {
    if (master >= 0) ::close(master);
  }
  void write_all(const std::string& s) {
    std::size_t done = 0;
    while (done < s.size()) {
      ssize_t n = ::write(master, s.data() + done, s.size() - done);
      ASSERT_GT(n, 0);
      done += static_cast<std::size_t>(n);
    }
  }
};

//! Reads until `want` bytes arrived or `tries` empty polls; false on a port error.
bool read_exactly(SerialPort& p, std::string& got, std::size_t want, int tries = 200) {
  while (got.size() < want && tries-- > 0)
    if (!p.read_some(got, SerialPort::kReadChunk, 0.01)) return false;
  return true;
}

}  // namespace

TEST(SerialPort, EmptyReadOnATtyIsNotEndOfFile) {
  Pty pty;
  SerialPort p;
  ASSERT_TRUE(p.open(pty.slave, 115200)) << p.error();
  ASSERT_TRUE(p.is_tty());
  std::string got;
  EXPECT_TRUE(p.read_some(got)) << p.error();  // nothing waiting: read() returns 0
  EXPECT_TRUE(got.empty());
  char buf[16];
  EXPECT_EQ(p.read_into(buf, sizeof buf), 0);
}

TEST(SerialPort, BurstsOfExactly512And1024BytesAreData) {
  // The old read loop took a full 512-byte read as "more may follow", read again, got 0
  // and called it end of file: a driver fault on a perfectly good link.
  for (std::size_t burst : {511u, 512u, 1024u, 4096u}) {
    Pty pty;
    SerialPort p;
    ASSERT_TRUE(p.open(pty.slave, 115200)) << p.error();
    pty.write_all(std::string(burst, 'x'));
    std::string got;
    ASSERT_TRUE(read_exactly(p, got, burst)) << burst << ": " << p.error();
    EXPECT_EQ(got.size(), burst);
    EXPECT_TRUE(p.read_some(got)) << burst << ": " << p.error();  // and nothing after it
  }
}

TEST(SerialPort, ReadsAreBounded) {
  Pty pty;
  SerialPort p;
  ASSERT_TRUE(p.open(pty.slave, 115200));
  pty.write_all(std::string(3000, 'y'));
  usleep(20000);
  std::string got;
  ASSERT_TRUE(p.read_some(got, 100));
  EXPECT_LE(got.size(), 100u);
  EXPECT_GT(got.size(), 0u);
}

TEST(SerialPort, HangUpIsAnError) {
  Pty pty;
  SerialPort p;
  ASSERT_TRUE(p.open(pty.slave, 115200));
  ::close(pty.master);  // the cable: the other end is gone
  pty.master = -1;
  std::string got;
  EXPECT_FALSE(p.read_some(got));
  EXPECT_NE(p.error().find("hung up"), std::string::npos) << p.error();
}

TEST(SerialPort, PeerThatStopsReadingFailsTheWriteInBoundedTime) {
  Pty pty;  // the master never reads
  SerialPort p;
  ASSERT_TRUE(p.open(pty.slave, 115200));
  const std::string line(64, 'v');
  int ok_writes = 0;
  bool failed = false;
  for (int i = 0; i < 100000 && !failed; ++i) {
    if (p.write_all(line, 0.02))
      ++ok_writes;
    else
      failed = true;
  }
  EXPECT_TRUE(failed);  // the kernel buffer fills; the write then times out
  EXPECT_NE(p.error().find("peer not reading"), std::string::npos) << p.error();
  EXPECT_GT(ok_writes, 0);
}

TEST(SerialPort, UnsupportedBaudIsRefused) {
  Pty pty;
  SerialPort p;
  EXPECT_FALSE(p.open(pty.slave, 123456));
  EXPECT_NE(p.error().find("unsupported baud 123456"), std::string::npos) << p.error();
}

TEST(SlcanRecords, FloodIsParsedInPlaceAndGarbageDropped) {
  slcan::RecordBuffer rb;
  const std::string rec = "t06D80000204000000000\r";
  std::size_t records = 0, frames = 0;
  // 200,000 records through the buffer, fed in odd-sized pieces that split records.
  std::string stream;
  for (int i = 0; i < 200000; ++i) stream += rec;
  std::size_t pos = 0;
  while (pos < stream.size()) {
    const char* r = nullptr;
    std::size_t n = 0;
    while (rb.next(r, n)) {
      ++records;
      CanFrame f;
      if (slcan::decode(r, n, f)) ++frames;
    }
    char* dst = rb.space();
    const std::size_t take = std::min<std::size_t>({rb.space_left(), 1000, stream.size() - pos});
    std::memcpy(dst, stream.data() + pos, take);
    rb.commit(take);
    pos += take;
  }
  const char* r = nullptr;
  std::size_t n = 0;
  while (rb.next(r, n)) ++records, ++frames;
  EXPECT_EQ(records, 200000u);
  EXPECT_EQ(frames, 200000u);
  EXPECT_EQ(rb.buffered(), 0u);
  // A run of bytes without a terminator never grows the buffer beyond its capacity.
  for (int i = 0; i < 10; ++i) {
    char* dst = rb.space();
    const std::size_t k = rb.space_left();
    std::memset(dst, 'G', k);
    rb.commit(k);
    EXPECT_FALSE(rb.next(r, n));
  }
  EXPECT_LE(rb.buffered(), slcan::RecordBuffer::kCapacity);
  EXPECT_GT(rb.dropped_bytes(), 0u);
}

namespace {

//! A bus that never runs dry: every receive() returns another frame of some other node.
struct FloodBus : FakeCanBus {
  uint64_t received = 0;
  uint64_t limit = 50'000'000;  // the old unbounded loop ends here instead of never
  bool receive(CanFrame& f) override {
    if (received >= limit) return false;
    ++received;
    f = CanFrame{};
    f.id = cansimple::frame_id(20, cansimple::kGetEncoderEstimates);
    f.len = 8;
    return true;
  }
};

}  // namespace

TEST(OdriveCan, PollIsBoundedUnderAFloodAndAFloodIsAFault) {
  DriveConfig cfg;
  cfg.heartbeat_timeout = 0.5;
  FloodBus* bus = nullptr;
  double now = 0.0;
  OdriveCanDriver drv = driver_on(bus, cfg, now);
  ASSERT_TRUE(drv.open().ok);
  DriverStatus st = drv.poll();
  EXPECT_EQ(bus->received, static_cast<uint64_t>(OdriveCanDriver::kMaxFramesPerPoll));
  for (int k = 0; k < 12 && st.ok; ++k) {
    now += 0.05;
    st = drv.poll();
  }
  EXPECT_FALSE(st.ok);
  EXPECT_NE(st.error.find("flooded"), std::string::npos) << st.error;
  EXPECT_LE(bus->received, 13u * OdriveCanDriver::kMaxFramesPerPoll);
}

namespace {

//! A driver whose health follows a script: ready after `ready_after` commands since the
//! open, failing after `fail_after` commands since the open (-1: never).
struct ScriptedDriver : MotorDriver {
  int ready_after = 1, fail_after = -1;
  bool open_fails = false;
  int since_open = 0, opens = 0;
  std::vector<WheelSpeeds> commands;
  const char* name() const noexcept override { return "scripted"; }
  DriverStatus open() override {
    ++opens;
    since_open = 0;
    if (open_fails) return DriverStatus::Fail("no port");
    return DriverStatus::Starting("waiting");
  }
  DriverStatus command(const WheelSpeeds& s) override {
    commands.push_back(s);
    ++since_open;
    if (fail_after >= 0 && since_open > fail_after) return DriverStatus::Fail("axis error");
    if (since_open >= ready_after) return DriverStatus::Ok();
    return DriverStatus::Starting("waiting");
  }
  void shutdown() noexcept override {}
  void close() noexcept override {}
};

struct SupervisedRun {
  std::vector<std::string> events;
  double failed_at = -1.0;
  int nonzero_while_not_running = 0;
};

SupervisedRun run_supervisor(ScriptedDriver& d, double error_exit, double seconds, double period = 0.05) {
  DriveConfig cfg;
  cfg.error_exit_after = error_exit;
  cfg.retry_initial = 0.1;
  cfg.retry_max = 0.4;
  SupervisedRun r;
  DriverSupervisor sup(d, cfg, [&](double, const char* e, const std::string&) {
    r.events.push_back(e);
  });
  sup.start(0.0);
  for (double t = period; t < seconds; t += period) {
    const bool running = sup.running();
    const std::size_t before = d.commands.size();
    sup.step(t, WheelSpeeds{1.0, -1.0});
    // What went out while the driver was not running: only zeros.
    for (std::size_t i = before; i < d.commands.size(); ++i)
      if (!running && (d.commands[i].left != 0.0 || d.commands[i].right != 0.0))
        ++r.nonzero_while_not_running;
    if (sup.failed()) {
      r.failed_at = t;
      break;
    }
  }
  return r;
}

}  // namespace

TEST(DriverSupervisor, PersistentFaultEndsInExit3WithinErrorExit) {
  ScriptedDriver d;
  d.ready_after = 1000;  // never healthy
  d.fail_after = 4;      // the driver's own start window
  SupervisedRun r = run_supervisor(d, 2.0, 10.0);
  ASSERT_GE(r.failed_at, 0.0);
  EXPECT_GT(r.failed_at, 2.0);
  EXPECT_LT(r.failed_at, 2.0 + 0.5);
  EXPECT_EQ(r.nonzero_while_not_running, 0);
  EXPECT_LE(d.opens, 8);  // backoff doubles: 0.1, 0.2, 0.4, 0.4 ...
  EXPECT_EQ(r.events.back(), "driver_failed");
}

TEST(DriverSupervisor, RepeatedShortRecoveriesStillEndInExit3) {
  // Healthy for two periods after every reconnect, then the fault again: each open
  // "recovered" before and reset the failure clock, so it never exited.
  ScriptedDriver d;
  d.ready_after = 1;
  d.fail_after = 3;
  SupervisedRun r = run_supervisor(d, 2.0, 20.0);
  ASSERT_GE(r.failed_at, 0.0);
  EXPECT_LT(r.failed_at, 2.0 + 1.0);
  EXPECT_EQ(r.nonzero_while_not_running, 0);
}

TEST(DriverSupervisor, OneFaultAfterALongHealthyRunStartsAfresh) {
  ScriptedDriver d;
  d.ready_after = 1;
  d.fail_after = 100;  // 5 s of health, then a fault, then healthy again after reopening
  SupervisedRun r = run_supervisor(d, 2.0, 6.0);
  EXPECT_LT(r.failed_at, 0.0);
  int recovered = 0;
  for (const auto& e : r.events) recovered += e == "driver_recovered";
  EXPECT_EQ(recovered, 1);
  EXPECT_EQ(r.events.front(), "driver_ready");
}

TEST(DriverSupervisor, NoCommandBeforeTheMotorsConfirm) {
  ScriptedDriver d;
  d.ready_after = 5;
  SupervisedRun r = run_supervisor(d, 2.0, 1.0);
  EXPECT_LT(r.failed_at, 0.0);
  ASSERT_GE(d.commands.size(), 6u);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(d.commands[i].left, 0.0) << i;
  EXPECT_EQ(d.commands.back().left, 1.0);
  EXPECT_EQ(r.nonzero_while_not_running, 0);
}

TEST(DriveConfig, ZeroWatchdogAndHeartbeatTimeoutsAreRefused) {
  const std::string base = "robot: {id: 1, role: leader}\nleader: {source: script, script: [{v: 0.1, duration_s: 1}]}\n";
  auto refuses = [&](const std::string& drive, const std::string& key) {
    try {
      (void)parse_config(base + drive);
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.key(), key) << e.what();
      return;
    }
    ADD_FAILURE() << "accepted: " << drive;
  };
  refuses("drive: {driver: odrive_ascii, port: /dev/ttyACM0, watchdog_timeout_s: 0}",
          "drive.watchdog_timeout_s");
  refuses("drive: {driver: odrive_can, heartbeat_timeout_s: 0}", "drive.heartbeat_timeout_s");
  refuses("drive: {driver: odrive_ascii, port: /dev/ttyACM0, heartbeat_timeout_s: 0}",
          "drive.heartbeat_timeout_s");
}

TEST(Cansimple, EndpointWritesAndReadBack) {
  // Node 3 RxSdo (0x04): id 0x064; opcode 1 (write), endpoint 0x1234 LE, 0, float32 0.5.
  CanFrame w = cansimple::write_endpoint_f32(3, 0x1234, 0.5f);
  EXPECT_EQ(slcan::encode(w), "t064801341200" "0000003F\r");
  EXPECT_EQ(slcan::encode(cansimple::write_endpoint_bool(3, 0x1235, true)),
            "t064801351200" "01000000\r");
  EXPECT_EQ(slcan::encode(cansimple::read_endpoint(3, 0x1234)), "t064800341200" "00000000\r");
  CanFrame r;
  ASSERT_TRUE(slcan::decode("t0658" "00341200" "0000003F", r));  // TxSdo 0x05
  cansimple::SdoReply sr;
  ASSERT_TRUE(cansimple::parse_tx_sdo(r, sr));
  EXPECT_EQ(sr.node, 3);
  EXPECT_EQ(sr.endpoint, 0x1234);
  EXPECT_EQ(sr.raw, 0x3F000000u);
}

TEST(OdriveCan, WatchdogOverCanMustReadBackBeforeTheMotorsMove) {
  DriveConfig cfg = two_axis_drive();
  cfg.watchdog_timeout = 0.5;
  FakeCanBus* bus = nullptr;
  double now = 0.0;
  OdriveCanDriver drv = driver_on(bus, cfg, now, {271, 272});
  ASSERT_TRUE(drv.open().ok);
  int writes = 0, reads = 0;
  for (const auto& f : bus->sent)
    if (cansimple::cmd_of(f.id) == cansimple::kRxSdo) (f.data[0] == 1 ? writes : reads)++;
  EXPECT_EQ(writes, 4);  // timeout and enable, both axes
  EXPECT_EQ(reads, 4);
  bus->inbox.push_back(heartbeat(3, 0, 8));
  bus->inbox.push_back(heartbeat(4, 0, 8));
  DriverStatus st = drv.poll();
  EXPECT_TRUE(st.ok && !st.ready) << "heartbeats alone do not confirm the watchdog";
  uint32_t half;
  const float h = 0.5f;
  std::memcpy(&half, &h, 4);
  for (int node : {3, 4}) {
    bus->inbox.push_back(tx_sdo(node, 271, half));
    bus->inbox.push_back(tx_sdo(node, 272, 1));
  }
  st = drv.poll();
  EXPECT_TRUE(st.ok && st.ready) << st.error;

  // A reconnect whose read-back is wrong fails at the end of the start window.
  ASSERT_TRUE(drv.open().ok);
  bus->inbox.push_back(heartbeat(3, 0, 8));
  bus->inbox.push_back(heartbeat(4, 0, 8));
  bus->inbox.push_back(tx_sdo(3, 271, 0));  // watchdog timeout 0: not what was written
  bus->inbox.push_back(tx_sdo(3, 272, 1));
  now += 0.6;
  st = drv.poll();
  EXPECT_FALSE(st.ok);
  EXPECT_NE(st.error.find("watchdog not confirmed"), std::string::npos) << st.error;
}

TEST(DriveConfig, BaudsTheSerialPortCannotSetAreRefusedAtCheck) {
  // A rate termios has no flag for used to become 115200 silently; now --check names it.
  const std::string base = "robot: {id: 1, role: leader}\nleader: {source: script, script: [{v: 0.1, duration_s: 1}]}\n";
  for (const std::string drive :
       {"drive: {driver: odrive_ascii, port: /dev/ttyACM0, baud: 250000}",
        "drive: {driver: odrive_can, can: {interface: slcan, channel: /dev/ttyACM0}, baud: 250000}"}) {
    RobotConfig cfg = parse_config(base + drive);
    try {
      (void)make_driver(cfg.drive);
      ADD_FAILURE() << "accepted: " << drive;
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.key(), "drive.baud") << e.what();
    }
  }
}

TEST(DriverSupervisor, ZeroErrorExitStillLetsAHealthyDriverStart) {
  // drive.error_exit_s: 0 means "exit at the first fault", not "exit while the axes
  // confirm at start-up".
  ScriptedDriver d;
  d.ready_after = 3;
  SupervisedRun r = run_supervisor(d, 0.0, 1.0);
  EXPECT_LT(r.failed_at, 0.0);
  ScriptedDriver f;
  f.ready_after = 1;
  f.fail_after = 5;
  r = run_supervisor(f, 0.0, 2.0);
  EXPECT_GE(r.failed_at, 0.0);  // and the first fault ends it
  EXPECT_LT(r.failed_at, 0.5);
}

TEST(OdriveCan, ClearErrorsOnlyForAnErrorSeenSinceTheLastHealthyStart) {
  // A heartbeat from before Clear_Errors still shows the old error; once the axes are
  // healthy that is forgotten, so a later fault without an error clears nothing.
  const DriveConfig cfg = two_axis_drive();
  FakeCanBus* bus = nullptr;
  double now = 0.0;
  OdriveCanDriver drv = driver_on(bus, cfg, now);
  ASSERT_TRUE(drv.open().ok);
  bus->inbox.push_back(heartbeat(3, 0, 8));
  bus->inbox.push_back(heartbeat(4, 0x40, 1));
  EXPECT_TRUE(drv.poll().ok);  // starting: an error is not yet a verdict
  now += 0.6;
  EXPECT_FALSE(drv.poll().ok);  // the window ended with the error
  ASSERT_TRUE(drv.open().ok);   // clears once
  EXPECT_EQ(drv.clears_sent(), 2u);
  bus->inbox.push_back(heartbeat(4, 0x40, 1));  // sent before the clear reached it
  EXPECT_TRUE(drv.poll().ok);
  bus->inbox.push_back(heartbeat(3, 0, 8));
  bus->inbox.push_back(heartbeat(4, 0, 8));
  EXPECT_TRUE(drv.poll().ready);
  now += 1.0;  // heartbeats stop: a fault without an axis error
  EXPECT_FALSE(drv.poll().ok);
  ASSERT_TRUE(drv.open().ok);
  EXPECT_EQ(drv.clears_sent(), 2u);  // nothing new to clear
}
