#include "robot/driver.hpp"

#include <cmath>
#include <map>

#include <formation/geometry.hpp>

namespace robot {

namespace {
std::map<std::string, DriverFactory>& registry() {
  static std::map<std::string, DriverFactory> r;  // built on first use: any init order works
  return r;
}
}  // namespace

bool register_driver(const std::string& name, DriverFactory factory) {
  registry()[name] = std::move(factory);
  return true;
}

std::vector<std::string> driver_names() {
  std::vector<std::string> out;
  for (const auto& kv : registry()) out.push_back(kv.first);
  return out;
}

std::unique_ptr<MotorDriver> make_driver(const DriveConfig& cfg) {
  auto it = registry().find(cfg.driver);
  if (it == registry().end()) {
    std::string list;
    for (const auto& n : driver_names()) list += (list.empty() ? "" : ", ") + n;
    throw ConfigError("drive.driver", cfg.driver, "unknown driver; known: " + list);
  }
  return it->second(cfg);
}

WheelSpeeds wheel_speeds(double v, double omega, const DriveConfig& cfg) noexcept {
  const double half_b = 0.5 * cfg.wheel_separation;
  const double k = 1.0 / (cfg.wheel_radius * formation::kTwoPi);  // [turns/m]
  return {cfg.direction[0] * (v - omega * half_b) * k, cfg.direction[1] * (v + omega * half_b) * k};
}

int sanitize(WheelSpeeds& w, double max_turns_s) noexcept {
  int changed = 0;
  for (double* x : {&w.left, &w.right}) {
    if (!std::isfinite(*x)) {
      *x = 0.0;
      ++changed;
    } else if (*x > max_turns_s) {
      *x = max_turns_s;
      ++changed;
    } else if (*x < -max_turns_s) {
      *x = -max_turns_s;
      ++changed;
    }
  }
  return changed;
}

}  // namespace robot
