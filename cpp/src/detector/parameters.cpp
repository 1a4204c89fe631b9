// DetectorParameters: validation and a flat YAML form (docs/mark.md, "Parameters").
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "formation/detector.hpp"
#include "formation/types.hpp"

namespace formation {
namespace {

[[noreturn]] void bad(const std::string& field, const std::string& what) {
  throw Error("DetectorParameters: " + field + ": " + what);
}

void check_range(const char* field, double v, double lo, double hi, bool lo_open) {
  if (!std::isfinite(v) || v < lo || (lo_open && v == lo) || v > hi) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "expected %s%g, %g], got %g", lo_open ? "(" : "[", lo, hi, v);
    bad(field, buf);
  }
}

// Calls f(name, pointer) for each double field, in declaration order (min_chroma, the
// one integer, is handled on its own).
template <typename P, typename F>
void for_each_real(P& p, F&& f) {
  f("min_dominance", &p.min_dominance);
  f("min_height_px", &p.min_height_px);
  f("min_id_margin", &p.min_id_margin);
  f("max_id_rms", &p.max_id_rms);
  f("min_ring_px", &p.min_ring_px);
  f("max_width_mismatch", &p.max_width_mismatch);
  f("min_azimuth_inliers", &p.min_azimuth_inliers);
}

std::string trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t\r"), b = s.find_last_not_of(" \t\r");
  return a == std::string::npos ? std::string() : s.substr(a, b - a + 1);
}

}  // namespace

void DetectorParameters::validate() const {
  if (min_chroma < 0 || min_chroma > 255) bad("min_chroma", "expected 0-255 grey levels, got " + std::to_string(min_chroma));
  constexpr double kInf = std::numeric_limits<double>::max();
  check_range("min_dominance", min_dominance, 0.0, 1.0, false);
  check_range("min_height_px", min_height_px, 0.0, kInf, true);
  check_range("min_id_margin", min_id_margin, 0.0, kInf, false);
  check_range("max_id_rms", max_id_rms, 0.0, kInf, true);
  check_range("min_ring_px", min_ring_px, 0.0, kInf, true);
  check_range("max_width_mismatch", max_width_mismatch, 0.0, kInf, true);
  check_range("min_azimuth_inliers", min_azimuth_inliers, 0.0, 1.0, false);
}

const std::vector<std::string>& DetectorParameters::field_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n{"min_chroma"};
    DetectorParameters p;
    for_each_real(p, [&](const char* name, double*) { n.push_back(name); });
    return n;
  }();
  return names;
}

std::string DetectorParameters::to_yaml() const {
  std::ostringstream os;
  os.precision(17);
  os << "min_chroma: " << min_chroma << "\n";
  for_each_real(*this, [&](const char* name, const double* v) { os << name << ": " << *v << "\n"; });
  return os.str();
}

DetectorParameters DetectorParameters::from_yaml(const std::string& text) {
  DetectorParameters p;
  std::istringstream is(text);
  std::string line;
  std::vector<std::string> seen;
  int lineno = 0;
  while (std::getline(is, line)) {
    ++lineno;
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    line = trim(line);
    if (line.empty() || line == "---" || line.rfind("%YAML", 0) == 0) continue;
    const size_t colon = line.find(':');
    if (colon == std::string::npos) bad("line " + std::to_string(lineno), "expected `name: value`, got '" + line + "'");
    const std::string key = trim(line.substr(0, colon)), value = trim(line.substr(colon + 1));
    for (const std::string& k : seen)
      if (k == key) bad(key, "given twice");
    seen.push_back(key);
    char* end = nullptr;
    const double v = std::strtod(value.c_str(), &end);
    if (value.empty() || end == value.c_str() || *end != '\0') bad(key, "expected a number, got '" + value + "'");
    bool known = false;
    if (key == "min_chroma") {
      if (v != std::floor(v) || !(std::abs(v) < 1e9)) bad(key, "expected an integer, got '" + value + "'");
      p.min_chroma = static_cast<int>(v);
      known = true;
    }
    for_each_real(p, [&](const char* name, double* field) {
      if (key == name) {
        *field = v;
        known = true;
      }
    });
    if (!known) bad(key, "unknown parameter (known: min_chroma, min_dominance, min_height_px, min_id_margin, "
                         "max_id_rms, min_ring_px, max_width_mismatch, min_azimuth_inliers)");
  }
  p.validate();
  return p;
}

}  // namespace formation
