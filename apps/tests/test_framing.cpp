// Driver framing against known frames (FIELD_NOTES, ODrive docs), and the CANSimple
// protocol state machine over a fake bus with a fake clock.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "fake_can.hpp"
#include "robot/can_bus.hpp"
#include "robot/driver.hpp"
#include "robot/odrive_ascii.hpp"
#include "robot/odrive_can.hpp"

using namespace robot;
using namespace fake_can;

TEST(Cansimple, KnownSetInputVelFrame) {
  // Node 3 Set_Input_Vel(2.5 turns/s): id 0x06D, data 00 00 20 40 00 00 00 00.
  CanFrame f = cansimple::set_input_vel(3, 2.5f);
  EXPECT_EQ(f.id, 0x06Du);
  ASSERT_EQ(f.len, 8);
  const uint8_t want[8] = {0x00, 0x00, 0x20, 0x40, 0, 0, 0, 0};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(f.data[i], want[i]) << i;
  EXPECT_EQ(slcan::encode(f), "t06D80000204000000000\r");
}

TEST(Cansimple, AxisStateAndIds) {
  CanFrame f = cansimple::set_axis_state(1, cansimple::kClosedLoop);
  EXPECT_EQ(f.id, (1u << 5) | 0x07u);
  EXPECT_EQ(slcan::encode(f), "t0274" "08000000\r");
  EXPECT_EQ(cansimple::frame_id(63, 0x1F), 0x7FFu);
  EXPECT_EQ(cansimple::node_of(0x06D), 3);
  EXPECT_EQ(cansimple::cmd_of(0x06D), 0x0Du);
  EXPECT_EQ(slcan::encode(cansimple::clear_errors(2)), "t058100\r");
}

TEST(Cansimple, HeartbeatParse) {
  CanFrame f;
  ASSERT_TRUE(slcan::decode("t0218" "01000000" "08" "000000", f));  // node 1, error 1, state 8
  cansimple::Heartbeat hb;
  ASSERT_TRUE(cansimple::parse_heartbeat(f, hb));
  EXPECT_EQ(hb.node, 1);
  EXPECT_EQ(hb.axis_error, 1u);
  EXPECT_EQ(hb.axis_state, 8);
  EXPECT_FALSE(cansimple::parse_heartbeat(cansimple::set_input_vel(1, 0.0f), hb));
}

TEST(Slcan, DecodeRejectsGarbage) {
  CanFrame f;
  EXPECT_FALSE(slcan::decode("", f));
  EXPECT_FALSE(slcan::decode("z", f));
  EXPECT_FALSE(slcan::decode("t06D9", f));      // length 9
  EXPECT_FALSE(slcan::decode("t06D2AA", f));    // short data
  EXPECT_FALSE(slcan::decode("tXYZ0", f));
  EXPECT_FALSE(slcan::decode("T0000006D0", f)); // extended frames are not ODrive's
  EXPECT_TRUE(slcan::decode("r06D0", f));
  EXPECT_TRUE(f.rtr);
  EXPECT_EQ(slcan::bitrate_code(500000), 6);
  EXPECT_EQ(slcan::bitrate_code(1000000), 8);
  EXPECT_EQ(slcan::bitrate_code(123), -1);
}

TEST(OdriveAscii, KnownLines) {
  EXPECT_EQ(odrive_ascii::velocity(0, 1.5), "v 0 1.5000 0\n");
  EXPECT_EQ(odrive_ascii::velocity(1, -0.25), "v 1 -0.2500 0\n");
  EXPECT_EQ(odrive_ascii::feed_watchdog(1), "u 1\n");
  EXPECT_EQ(odrive_ascii::write_property(0, "requested_state", "8"),
            "w axis0.requested_state 8\n");
  // Checksum: XOR of every byte before the '*'.
  unsigned x = 0;
  for (char c : std::string("v 0 1.5000 0 ")) x ^= static_cast<unsigned char>(c);
  EXPECT_EQ(odrive_ascii::velocity(0, 1.5, true), "v 0 1.5000 0 *" + std::to_string(x) + "\n");
}

TEST(Wheels, KinematicsAndSigns) {
  DriveConfig d;
  d.wheel_radius = 0.1;
  d.wheel_separation = 0.4;
  d.direction[0] = 1;
  d.direction[1] = -1;
  const double turn = 2.0 * M_PI * 0.1;  // [m] per wheel turn
  WheelSpeeds w = wheel_speeds(0.5, 0.0, d);
  EXPECT_NEAR(w.left, 0.5 / turn, 1e-12);
  EXPECT_NEAR(w.right, -0.5 / turn, 1e-12);
  w = wheel_speeds(0.0, 1.0, d);  // turning left: right wheel forward, left backwards
  EXPECT_NEAR(w.left, -0.2 / turn, 1e-12);
  EXPECT_NEAR(w.right, -0.2 / turn, 1e-12);  // forward, times direction -1
}

TEST(Wheels, SanitizeBlocksNonFiniteAndOutOfRange) {
  WheelSpeeds w{NAN, 7.0};
  EXPECT_EQ(sanitize(w, 5.0), 2);
  EXPECT_EQ(w.left, 0.0);
  EXPECT_EQ(w.right, 5.0);
  w = {-INFINITY, -9.0};
  EXPECT_EQ(sanitize(w, 5.0), 2);
  EXPECT_EQ(w.left, 0.0);
  EXPECT_EQ(w.right, -5.0);
  w = {1.0, -1.0};
  EXPECT_EQ(sanitize(w, 5.0), 0);
}

TEST(OdriveCan, ProtocolWithFakeBusAndClock) {
  const DriveConfig cfg = two_axis_drive();
  FakeCanBus* bus = nullptr;
  double now = 10.0;
  OdriveCanDriver drv = driver_on(bus, cfg, now);

  DriverStatus st = drv.open();
  // Opened, not yet confirmed: an open() is not a recovery (issue 22, item 3).
  ASSERT_TRUE(st.ok);
  EXPECT_FALSE(st.ready);
  // Velocity control + passthrough, zero, then closed loop, for each axis.
  ASSERT_EQ(bus->sent.size(), 6u);
  EXPECT_EQ(slcan::encode(bus->sent[0]), "t06B80200000001000000\r");  // node 3, 0x0B: 2, 1
  EXPECT_EQ(bus->sent[1].id, 0x06Du);
  EXPECT_EQ(bus->sent[2].id, cansimple::frame_id(3, cansimple::kSetAxisState));
  EXPECT_EQ(bus->sent[2].data[0], 8);
  EXPECT_EQ(bus->sent[5].id, cansimple::frame_id(4, cansimple::kSetAxisState));

  // One axis heard: still starting.
  bus->inbox.push_back(heartbeat(3, 0, 8));
  st = drv.poll();
  EXPECT_TRUE(st.ok && !st.ready) << st.error;
  bus->inbox.push_back(heartbeat(4, 0, 8));
  bus->sent.clear();
  st = drv.command({0.0, 0.0});
  EXPECT_TRUE(st.ok && st.ready) << st.error;
  ASSERT_TRUE(drv.command({2.5, -1.0}).ok);
  ASSERT_EQ(bus->sent.size(), 4u);
  EXPECT_EQ(bus->sent[2].id, 0x06Du);
  EXPECT_EQ(slcan::encode(bus->sent[2]), "t06D80000204000000000\r");

  // Heartbeats keep it healthy; their absence for > timeout is a fault.
  now += 0.4;
  bus->inbox.push_back(heartbeat(3, 0, 8));
  bus->inbox.push_back(heartbeat(4, 0, 8));
  EXPECT_TRUE(drv.poll().ok);
  now += 0.6;
  st = drv.poll();
  EXPECT_FALSE(st.ok);
  EXPECT_NE(st.error.find("no heartbeat"), std::string::npos);

  // Reopen after a lost heartbeat: no error was reported, so nothing to clear.
  bus->sent.clear();
  ASSERT_TRUE(drv.open().ok);
  EXPECT_EQ(bus->sent[0].id, cansimple::frame_id(3, cansimple::kSetControllerMode));
  EXPECT_EQ(drv.clears_sent(), 0u);
  bus->inbox.push_back(heartbeat(3, 0, 8));
  bus->inbox.push_back(heartbeat(4, 0, 8));
  ASSERT_TRUE(drv.poll().ready);

  // An axis error is a fault.
  bus->inbox.push_back(heartbeat(3, 0, 8));
  bus->inbox.push_back(heartbeat(4, 0x40, 8));
  st = drv.poll();
  EXPECT_FALSE(st.ok);
  EXPECT_NE(st.error.find("axis error"), std::string::npos);
  // The next open clears it first.
  bus->sent.clear();
  ASSERT_TRUE(drv.open().ok);
  EXPECT_EQ(bus->sent[0].id, cansimple::frame_id(3, cansimple::kClearErrors));
  EXPECT_EQ(drv.clears_sent(), 2u);  // one per axis

  // Leaving closed loop is a fault.
  bus->inbox.push_back(heartbeat(3, 0, 8));
  bus->inbox.push_back(heartbeat(4, 0, 8));
  EXPECT_TRUE(drv.poll().ready);
  bus->inbox.push_back(heartbeat(3, 0, 1));
  EXPECT_FALSE(drv.poll().ok);

  // Shutdown: zero velocity, then idle, for both axes.
  bus->sent.clear();
  drv.shutdown();
  ASSERT_EQ(bus->sent.size(), 4u);
  EXPECT_EQ(bus->sent[0].id, cansimple::frame_id(3, cansimple::kSetInputVel));
  EXPECT_EQ(bus->sent[1].id, cansimple::frame_id(3, cansimple::kSetAxisState));
  EXPECT_EQ(bus->sent[1].data[0], 1);
}

TEST(SocketCan, FailsCleanlyWithoutKernelCan) {
  // This machine has no AF_CAN (errno 97); on a robot with can0 this opens. Either way
  // open() must return, with an error that says why when it fails.
  auto bus = make_can_bus("socketcan", "formation_no_such_can", 500000, 0);
  EXPECT_FALSE(bus->open());
  EXPECT_FALSE(bus->error().empty());
  EXPECT_FALSE(bus->healthy());
  DriveConfig cfg;
  OdriveCanDriver drv(cfg, std::move(bus));
  EXPECT_FALSE(drv.open().ok);
}
