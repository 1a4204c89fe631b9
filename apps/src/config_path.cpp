#include "config_path.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

namespace robot {
namespace config_yaml {

namespace {
constexpr double kInf = INFINITY;
constexpr double kDeg = M_PI / 180.0;
constexpr double kTwoPi = 2.0 * M_PI;
//! The most script entries a path may make (a sine segment makes one per control period:
//! 100000 are 83 minutes at 0.05 s), which keeps the script's memory small.
constexpr std::size_t kMaxScriptEntries = 100000;

//! One limit under either of its two names.
double either(Section& l, const char* robot_name, const char* scenario_name, double def, double lo,
              double hi, bool lo_open) {
  if (l.has(robot_name) && l.has(scenario_name))
    throw ConfigError(l.key(scenario_name), show(l.raw(scenario_name)),
                      std::string("and limits.") + robot_name + " are the same limit: give one");
  l.seen(robot_name);
  l.seen(scenario_name);
  const char* k = l.has(scenario_name) ? scenario_name : robot_name;
  return l.number(k, def, lo, hi, lo_open);
}

//! Each segment type's keys, as the scenario loader has them (docs/simulator.md).
const std::vector<std::string>& keys_of(const std::string& kind) {
  static const std::vector<std::pair<std::string, std::vector<std::string>>> table = {
      {"stop", {"type", "duration_s"}},
      {"line", {"type", "speed_m_s", "duration_s", "distance_m"}},
      {"arc", {"type", "speed_m_s", "radius_m", "angle_deg"}},
      {"circle", {"type", "speed_m_s", "radius_m", "turns"}},
      {"twist", {"type", "speed_m_s", "omega_deg_s", "duration_s"}},
      {"sine", {"type", "speed_m_s", "omega_deg_s", "omega_amp_deg_s", "period_s", "duration_s"}},
  };
  for (const auto& [k, keys] : table)
    if (k == kind) return keys;
  static const std::vector<std::string> none;
  return none;
}

//! A key of another segment type is named as such, not as a typo.
void only_keys_of(Section& r, const std::string& kind) {
  const auto& keys = keys_of(kind);
  for (const auto& kv : r.node()) {
    const std::string k = kv.first.as<std::string>();
    bool ok = false;
    for (const auto& a : keys) ok = ok || a == k;
    if (ok) continue;
    std::string list;
    for (const auto& a : keys) list += (list.empty() ? "" : ", ") + a;
    throw ConfigError(r.key(k), show(kv.second),
                      std::string("is not a key of ") + (kind == "arc" ? "an " : "a ") + kind +
                          " segment (its keys: " + list + ")");
  }
}

ScriptSegment checked(const ScriptSegment& s, Section& r, const formation::Limits& lim) {
  if (s.v > lim.v_max + 1e-12 || s.v < lim.v_min - 1e-12)
    throw ConfigError(r.key("speed_m_s"), Section::fmt(s.v),
                      "is outside the limits [" + Section::fmt(lim.v_min) + ", " +
                          Section::fmt(lim.v_max) + "] m/s");
  if (std::abs(s.omega) > lim.omega_max + 1e-12)
    throw ConfigError(r.path(), Section::fmt(s.omega / kDeg) + " deg/s",
                      "turn rate beyond limits.omega_max (" + Section::fmt(lim.omega_max) +
                          " rad/s): a wider radius or a lower speed");
  return s;
}
}  // namespace

void read_limits(Section& top, RobotConfig& c) {
  Section l = top.sub("limits");
  formation::Limits& lim = c.controller.limits;
  lim.v_min = either(l, "v_min", "v_min_m_s", lim.v_min, -10.0, 10.0, false);
  lim.v_max = either(l, "v_max", "v_max_m_s", lim.v_max, -10.0, 10.0, false);
  if (lim.v_max <= lim.v_min)
    throw ConfigError("limits.v_max", Section::fmt(lim.v_max),
                      "must be greater than limits.v_min (" + Section::fmt(lim.v_min) + ")");
  lim.omega_max = either(l, "omega_max", "omega_max_rad_s", lim.omega_max, 0.0, 50.0, true);
  lim.a_max = either(l, "a_max", "a_max_m_s2", lim.a_max, 0.0, 50.0, true);
  lim.alpha_max = either(l, "alpha_max", "alpha_max_rad_s2", lim.alpha_max, 0.0, 200.0, true);
  l.done();
}

std::vector<ScriptSegment> read_path(const YAML::Node& segs, const std::string& key,
                                     const formation::Limits& lim, double period) {
  if (!segs.IsSequence() || segs.size() == 0)
    throw ConfigError(key, show(segs),
                      "must be a non-empty list of segments (type: line, arc, circle, stop, "
                      "twist or sine)");
  std::vector<ScriptSegment> out;
  for (std::size_t i = 0; i < segs.size(); ++i) {
    Section r(segs[i], key + "[" + std::to_string(i) + "]");
    const std::string kind =
        r.choice("type", "", {"line", "arc", "circle", "stop", "twist", "sine"});
    only_keys_of(r, kind);
    ScriptSegment s;
    if (kind == "stop") {
      s.duration = r.required_number("duration_s", 0.0, kInf, true);
    } else if (kind == "line") {
      s.v = r.required_number("speed_m_s", 0.0, kInf, true);
      if (r.has("distance_m") && r.has("duration_s"))
        throw ConfigError(r.key("distance_m"), show(r.raw("distance_m")),
                          "and duration_s both say how long the line is: give one");
      s.duration = r.has("distance_m") ? r.required_number("distance_m", 0.0, kInf, true) / s.v
                                       : r.required_number("duration_s", 0.0, kInf, true);
    } else if (kind == "arc" || kind == "circle") {
      s.v = r.required_number("speed_m_s", 0.0, kInf, true);
      const double radius = r.required_number("radius_m", -kInf, kInf);
      if (std::abs(radius) < 1e-6)
        throw ConfigError(r.key("radius_m"), Section::fmt(radius),
                          "must not be 0 (> 0 turns left, < 0 right)");
      const double sweep = kind == "arc" ? r.required_number("angle_deg", 0.0, kInf, true) * kDeg
                                         : r.number("turns", 1.0, 0.0, kInf, true) * kTwoPi;
      s.omega = s.v / radius;
      s.duration = sweep * std::abs(radius) / s.v;
    } else if (kind == "twist") {
      s.duration = r.required_number("duration_s", 0.0, kInf, true);
      s.v = r.number("speed_m_s", 0.0, 0.0, kInf);
      s.omega = r.number("omega_deg_s", 0.0, -kInf, kInf) * kDeg;
    } else {  // sine: omega + amp sin(2 pi tau / period_s), one entry per control period
      const double duration = r.required_number("duration_s", 0.0, kInf, true);
      const double v = r.number("speed_m_s", 0.0, 0.0, kInf);
      const double omega = r.number("omega_deg_s", 0.0, -kInf, kInf) * kDeg;
      const double amp = r.required_number("omega_amp_deg_s", -kInf, kInf) * kDeg;
      const double sine_period = r.required_number("period_s", 0.0, kInf, true);
      r.done();
      checked(ScriptSegment{v, std::abs(omega) + std::abs(amp), duration}, r, lim);
      const double steps = std::max(1.0, std::round(duration / period));
      if (out.size() + steps > kMaxScriptEntries)
        throw ConfigError(r.key("duration_s"), Section::fmt(duration),
                          "makes the path longer than " + std::to_string(kMaxScriptEntries) +
                              " control periods: split the run or lengthen robot.period_s");
      const int n = static_cast<int>(steps);
      for (int k = 0; k < n; ++k) {
        const double tau = (k + 0.5) * duration / n;
        out.push_back(ScriptSegment{v, omega + amp * std::sin(kTwoPi * tau / sine_period),
                                    duration / n});
      }
      continue;
    }
    r.done();
    if (out.size() >= kMaxScriptEntries)
      throw ConfigError(r.path(), "", "the path has more than " +
                                          std::to_string(kMaxScriptEntries) + " segments");
    out.push_back(checked(s, r, lim));
  }
  return out;
}

}  // namespace config_yaml
}  // namespace robot
