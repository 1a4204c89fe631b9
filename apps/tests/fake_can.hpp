// Test doubles for the CAN driver tests (test_framing.cpp, test_drivers.cpp): a bus that
// records what is sent and replays queued frames, the frames an ODrive answers with, and
// an OdriveCanDriver on such a bus with a clock the test moves by hand.
#pragma once

#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "robot/can_bus.hpp"
#include "robot/config.hpp"
#include "robot/odrive_can.hpp"

namespace fake_can {

using robot::CanFrame;

//! A bus that records every frame sent and receives the frames queued in `inbox`, in order.
struct FakeCanBus : robot::CanBus {
  std::vector<CanFrame> sent;
  std::deque<CanFrame> inbox;
  bool ok = true;
  std::string err = "unplugged";
  bool open() override { return ok; }
  void close() noexcept override {}
  bool send(const CanFrame& f) override {
    if (!ok) return false;
    sent.push_back(f);
    return true;
  }
  bool receive(CanFrame& f) override {
    if (inbox.empty()) return false;
    f = inbox.front();
    inbox.pop_front();
    return true;
  }
  bool healthy() const noexcept override { return ok; }
  const std::string& error() const noexcept override { return err; }
};

//! The heartbeat an ODrive axis on `node` sends: its axis error and axis state.
inline CanFrame heartbeat(int node, uint32_t err, uint8_t state) {
  CanFrame f;
  f.id = robot::cansimple::frame_id(node, robot::cansimple::kHeartbeat);
  f.len = 8;
  for (int i = 0; i < 4; ++i) f.data[i] = static_cast<uint8_t>(err >> (8 * i));
  f.data[4] = state;
  return f;
}

//! The TxSdo reply of `node` to a read of endpoint `ep`: the raw 32-bit value.
inline CanFrame tx_sdo(int node, uint16_t ep, uint32_t raw) {
  CanFrame f;
  f.id = robot::cansimple::frame_id(node, robot::cansimple::kTxSdo);
  f.len = 8;
  f.data[1] = static_cast<uint8_t>(ep & 0xFF);
  f.data[2] = static_cast<uint8_t>(ep >> 8);
  for (int i = 0; i < 4; ++i) f.data[4 + i] = static_cast<uint8_t>(raw >> (8 * i));
  return f;
}

//! Two axes on nodes 3 and 4, a heartbeat due every 0.5 s: the drive the fake-bus tests run.
inline robot::DriveConfig two_axis_drive() {
  robot::DriveConfig cfg;
  cfg.node_ids[0] = 3;
  cfg.node_ids[1] = 4;
  cfg.heartbeat_timeout = 0.5;
  return cfg;
}

//! An OdriveCanDriver on a new `Bus` (left in `bus` for the test) whose clock reads `now`.
template <class Bus>
robot::OdriveCanDriver driver_on(Bus*& bus, const robot::DriveConfig& cfg, const double& now,
                                 robot::OdriveWatchdogEndpoints watchdog = {}) {
  auto owned = std::make_unique<Bus>();
  bus = owned.get();
  return robot::OdriveCanDriver(cfg, std::move(owned), [&now] { return now; }, watchdog);
}

}  // namespace fake_can
