//! The null driver: accepts every command, moves nothing (--dry-run, simulation, tests).
#include "robot/driver.hpp"

#include <cstdio>

namespace robot {
namespace {

class NullDriver final : public MotorDriver {
 public:
  const char* name() const noexcept override { return "null"; }
  DriverStatus open() override { return DriverStatus::Ok(); }
  DriverStatus command(const WheelSpeeds& s) override {
    last_ = s;
    return DriverStatus::Ok();
  }
  void shutdown() noexcept override { last_ = {}; }
  void close() noexcept override {}
  void append_state_json(std::string& out) const override {
    char b[96];
    std::snprintf(b, sizeof b, "{\"left\":%.6g,\"right\":%.6g}", last_.left, last_.right);
    out += b;
  }

 private:
  WheelSpeeds last_;
};

}  // namespace

REGISTER_MOTOR_DRIVER("null", [](const DriveConfig&) { return std::make_unique<NullDriver>(); });

}  // namespace robot
