#include "config_controller.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <string>

namespace robot {
namespace config_yaml {

namespace {
constexpr double kInf = INFINITY;

//! controller.leads: auto | true | false | a number of generations of followers below.
int read_leads(Section& k) {
  if (!k.has("leads")) {
    k.seen("leads");
    return RobotConfig::kLeadsAuto;
  }
  const YAML::Node n = k.raw("leads");
  k.seen("leads");
  const std::string s = n.IsScalar() ? n.Scalar() : show(n);
  if (s == "auto") return RobotConfig::kLeadsAuto;
  if (s == "true") return 1;
  if (s == "false") return 0;
  char* end = nullptr;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (!s.empty() && end && *end == '\0' && v >= 0 && v <= 1000) return static_cast<int>(v);
  throw ConfigError(k.key("leads"), s,
                    "must be auto, true (1), false (0) or the number of generations of "
                    "followers below this robot (0-1000)");
}
}  // namespace

void read_controller(Section& top, RobotConfig& c) {
  Section k = top.sub("controller");
  auto& cc = c.controller;
  cc.period = c.period;
  // `m` is the simulator's name for the horizon (controller specs such as refined:m=10)
  if (k.has("m") && k.has("horizon"))
    throw ConfigError(k.key("m"), show(k.raw("m")), "and controller.horizon are the same: give one");
  cc.horizon = k.has("m") ? k.integer("m", cc.horizon, 1, 200) : k.integer("horizon", cc.horizon, 1, 200);
  k.seen("m");
  k.seen("horizon");
  cc.samples_v = k.integer("samples_v", cc.samples_v, 2, 201);
  cc.samples_omega = k.integer("samples_omega", cc.samples_omega, 2, 201);
  cc.method = k.choice("method", "refined", {"refined", "paper"}) == "paper"
                  ? formation::Method::Paper
                  : formation::Method::Refined;
  cc.weight_l = k.number("weight_l", cc.weight_l, 0.0, kInf);
  cc.weight_phi = k.number("weight_phi", cc.weight_phi, 0.0, kInf);
  cc.phi_as_arc = k.boolean("phi_as_arc", cc.phi_as_arc);
  cc.terminal_weight = k.number("terminal_weight", cc.terminal_weight, 0.0, kInf);
  cc.weight_omega = k.number("weight_omega", cc.weight_omega, 0.0, kInf);
  cc.refine_levels = k.integer("refine_levels", cc.refine_levels, 0, 20);
  cc.refine_samples = k.integer("refine_samples", cc.refine_samples, 3, 51);
  cc.weight_heading = k.number("weight_heading", cc.weight_heading, 0.0, kInf);
  cc.weight_heading_near = k.number("weight_heading_near", cc.weight_heading_near, 0.0, kInf);
  cc.weight_heading_leaf = k.number("weight_heading_leaf", cc.weight_heading_leaf, 0.0, kInf);
  cc.heading_own_rate = k.number("heading_own_rate", cc.heading_own_rate, 0.0, kInf);
  cc.heading_band = k.number("heading_band", cc.heading_band, 0.0, kInf);
  c.leads = read_leads(k);
  if (cc.refine_samples % 2 == 0)
    throw ConfigError(k.key("refine_samples"), std::to_string(cc.refine_samples), "must be odd");
  k.done();

  // avoidance: the scenario's section, with the same keys and defaults
  Section a = top.sub("avoidance");
  c.avoidance.enabled = a.boolean("enabled", c.avoidance.enabled);
  cc.safe_distance = a.number("safe_distance_m", cc.safe_distance, 0.0, 100.0);
  // Unsaid, the contact distance follows a safe distance set below it (as in the simulator)
  cc.contact_distance = a.number("contact_distance_m",
                                 std::min(cc.contact_distance, cc.safe_distance), 0.0, 100.0);
  cc.weight_separation = a.number("weight", cc.weight_separation, 0.0, kInf);
  // horizon_s is the simulator's filter around desai/dwa; the core's search (the only
  // controllers here) predicts over its own m periods. Read so a scenario's section loads.
  c.avoidance.horizon_s = a.number("horizon_s", c.avoidance.horizon_s, 0.0, 100.0, true);
  if (cc.contact_distance > cc.safe_distance)
    throw ConfigError(a.key("contact_distance_m"), Section::fmt(cc.contact_distance),
                      "must be at most avoidance.safe_distance_m (" +
                          Section::fmt(cc.safe_distance) + ")");
  a.done();
  try {
    cc.validate();
  } catch (const std::exception& e) {
    throw ConfigError("controller", "", e.what());
  }
}

void write_controller(YAML::Emitter& e, const RobotConfig& c) {
  using YAML::BeginMap;
  using YAML::EndMap;
  using YAML::Key;
  using YAML::Value;
  const auto& k = c.controller;
  e << Key << "controller" << Value << BeginMap << Key << "horizon" << Value << k.horizon << Key
    << "samples_v" << Value << k.samples_v << Key << "samples_omega" << Value << k.samples_omega
    << Key << "method" << Value << (k.method == formation::Method::Paper ? "paper" : "refined")
    << Key << "weight_l" << Value << k.weight_l << Key << "weight_phi" << Value << k.weight_phi
    << Key << "phi_as_arc" << Value << k.phi_as_arc << Key << "terminal_weight" << Value
    << k.terminal_weight << Key << "weight_omega" << Value << k.weight_omega << Key
    << "refine_levels" << Value << k.refine_levels << Key << "refine_samples" << Value
    << k.refine_samples << Key << "weight_heading" << Value << k.weight_heading << Key
    << "weight_heading_near" << Value << k.weight_heading_near << Key << "weight_heading_leaf"
    << Value << k.weight_heading_leaf << Key << "heading_own_rate" << Value << k.heading_own_rate
    << Key << "heading_band" << Value << k.heading_band << Key << "leads" << Value;
  if (c.leads == RobotConfig::kLeadsAuto)
    e << "auto";
  else
    e << c.leads;
  e << EndMap;
  e << Key << "avoidance" << Value << BeginMap << Key << "enabled" << Value << c.avoidance.enabled
    << Key << "safe_distance_m" << Value << k.safe_distance << Key << "contact_distance_m" << Value
    << k.contact_distance << Key << "weight" << Value << k.weight_separation << Key << "horizon_s"
    << Value << c.avoidance.horizon_s << EndMap;
}

}  // namespace config_yaml
}  // namespace robot
