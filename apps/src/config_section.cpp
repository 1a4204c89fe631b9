#include "config_section.hpp"

#include <cmath>
#include <sstream>

namespace robot {
namespace config_yaml {

std::string show(const YAML::Node& n) {
  if (!n.IsDefined() || n.IsNull()) return "";
  if (n.IsScalar()) return n.Scalar();
  YAML::Emitter e;
  e << YAML::Flow << n;
  return e.c_str();
}

std::string join(const std::string& prefix, const std::string& key) {
  return prefix.empty() ? key : prefix + "." + key;
}

Section::Section(YAML::Node node, std::string path)
    : node_(std::move(node)), path_(std::move(path)) {
  if (node_.IsDefined() && !node_.IsNull() && !node_.IsMap())
    throw ConfigError(path_.empty() ? "(top level)" : path_, show(node_), "must be a mapping");
}

bool Section::has(const std::string& k) const {
  return node_.IsDefined() && !node_.IsNull() && node_[k].IsDefined() && !node_[k].IsNull();
}

YAML::Node Section::raw(const std::string& k) {
  seen_.insert(k);
  if (!has(k)) return YAML::Node(YAML::NodeType::Null);
  return node_[k];
}

double Section::number(const std::string& k, double def, double lo, double hi, bool lo_open) {
  if (!has(k)) {
    seen(k);
    return check(k, def, "", lo, hi, lo_open);
  }
  YAML::Node n = raw(k);
  if (!n.IsScalar()) throw ConfigError(key(k), show(n), "must be a number");
  double v;
  try {
    v = n.as<double>();
  } catch (const YAML::Exception&) {
    throw ConfigError(key(k), show(n), "must be a number");
  }
  return check(k, v, show(n), lo, hi, lo_open);
}

double Section::required_number(const std::string& k, double lo, double hi, bool lo_open) {
  if (!has(k)) throw ConfigError(key(k), "", "is required");
  return number(k, 0.0, lo, hi, lo_open);
}

int Section::integer(const std::string& k, int def, int lo, int hi) {
  if (!has(k)) {
    seen(k);
    return def;
  }
  YAML::Node n = raw(k);
  long long v;
  try {
    v = n.as<long long>();
  } catch (const YAML::Exception&) {
    throw ConfigError(key(k), show(n), "must be an integer");
  }
  if (v < lo || v > hi)
    throw ConfigError(key(k), show(n),
                      "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return static_cast<int>(v);
}

bool Section::boolean(const std::string& k, bool def) {
  if (!has(k)) {
    seen(k);
    return def;
  }
  YAML::Node n = raw(k);
  try {
    return n.as<bool>();
  } catch (const YAML::Exception&) {
    throw ConfigError(key(k), show(n), "must be true or false");
  }
}

std::string Section::string(const std::string& k, const std::string& def) {
  if (!has(k)) {
    seen(k);
    return def;
  }
  YAML::Node n = raw(k);
  if (!n.IsScalar()) throw ConfigError(key(k), show(n), "must be a string");
  return n.Scalar();
}

std::string Section::choice(const std::string& k, const std::string& def,
                            const std::vector<std::string>& allowed) {
  std::string v = string(k, def);
  for (const auto& a : allowed)
    if (v == a) return v;
  std::string list;
  for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
  throw ConfigError(key(k), v, "must be one of: " + list);
}

void Section::pair(const std::string& k, double out[2], double lo, double hi) {
  if (!has(k)) {
    seen(k);
    return;
  }
  YAML::Node n = raw(k);
  if (!n.IsSequence() || n.size() != 2)
    throw ConfigError(key(k), show(n), "must be a list of two numbers [left, right]");
  for (int i = 0; i < 2; ++i) {
    double v;
    try {
      v = n[i].as<double>();
    } catch (const YAML::Exception&) {
      throw ConfigError(key(k) + "[" + std::to_string(i) + "]", show(n[i]), "must be a number");
    }
    if (!std::isfinite(v) || v < lo || v > hi)
      throw ConfigError(key(k) + "[" + std::to_string(i) + "]", show(n[i]),
                        "must be in [" + fmt(lo) + ", " + fmt(hi) + "]");
    out[i] = v;
  }
}

void Section::int_pair(const std::string& k, int out[2], int lo, int hi) {
  double d[2] = {double(out[0]), double(out[1])};
  pair(k, d, lo, hi);
  for (int i = 0; i < 2; ++i) {
    if (d[i] != std::floor(d[i]))
      throw ConfigError(key(k) + "[" + std::to_string(i) + "]", fmt(d[i]), "must be an integer");
    out[i] = static_cast<int>(d[i]);
  }
}

void Section::done() const {
  if (!node_.IsDefined() || node_.IsNull()) return;
  for (const auto& kv : node_) {
    std::string k = kv.first.as<std::string>();
    if (!seen_.count(k)) throw ConfigError(key(k), show(kv.second), "unknown key (a typo?)");
  }
}

std::string Section::fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

double Section::check(const std::string& k, double v, const std::string& shown, double lo,
                      double hi, bool lo_open) {
  std::string val = shown.empty() ? fmt(v) : shown;
  if (!std::isfinite(v)) throw ConfigError(key(k), val, "must be finite");
  if ((lo_open ? v <= lo : v < lo) || v > hi) {
    std::string range = std::string(lo_open ? "(" : "[") + fmt(lo) + ", " + fmt(hi) + "]";
    if (lo_open && lo == 0.0 && std::isinf(hi)) throw ConfigError(key(k), val, "must be > 0");
    if (!lo_open && lo == 0.0 && std::isinf(hi)) throw ConfigError(key(k), val, "must be >= 0");
    throw ConfigError(key(k), val, "must be in " + range);
  }
  return v;
}

}  // namespace config_yaml
}  // namespace robot
