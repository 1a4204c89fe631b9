// The identity mark: ring code, azimuth zones, texture and the JSON sidecar.
#include "formation/mark.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <opencv2/core.hpp>

#include "file_storage.hpp"
#include "formation/types.hpp"

namespace formation {
namespace {

constexpr double kTau = 6.283185307179586476925286766559;
// XOR mask over the 11 code bits: ID 0 becomes an alternating pattern, not all white.
constexpr uint32_t kCodeMask = 0x555;

uint32_t crc3(uint32_t data8) noexcept {
  // CRC-3, polynomial x^3 + x + 1 (0b1011), MSB first, zero initial value.
  uint32_t reg = data8 << 3;
  for (int bit = 10; bit >= 3; --bit)
    if (reg & (1u << bit)) reg ^= 0xBu << (bit - 3);
  return reg & 0x7u;
}

[[noreturn]] void fail(const std::string& where, const std::string& what) {
  throw Error(where + ": " + what);
}

}  // namespace

const std::array<MarkSpec::ZoneField, 7>& MarkSpec::zone_fields() noexcept {
  static const std::array<ZoneField, 7> fields{{{"top_colour", &MarkSpec::top_colour},
                                                {"coarse_zone", &MarkSpec::coarse_zone},
                                                {"guard_top", &MarkSpec::guard_top},
                                                {"ring", &MarkSpec::ring},
                                                {"guard_bottom", &MarkSpec::guard_bottom},
                                                {"fine_zone", &MarkSpec::fine_zone},
                                                {"bottom_colour", &MarkSpec::bottom_colour}}};
  return fields;
}

MarkSpec MarkSpec::for_design(AzimuthDesign design) {
  MarkSpec s;
  s.azimuth_design = design;
  if (design != AzimuthDesign::Coded) {
    s.coarse_zone = 0.09;
    s.ring = 0.04;
  }
  return s;
}

void MarkSpec::validate() const {
  auto positive = [](double v, const char* name) {
    if (!(std::isfinite(v) && v > 0)) fail(std::string("MarkSpec.") + name, "must be > 0");
  };
  positive(radius_m, "radius_m");
  positive(height_m, "height_m");
  if (!std::isfinite(base_height_m) || base_height_m < 0)
    fail("MarkSpec.base_height_m", "must be >= 0");
  // Upper bounds: a mark is a print on a robot, and every pixel of the texture is
  // allocated (a 2e9-pixel width passed the checks). [m], [px]
  constexpr double kMaxMetres = 10.0;
  constexpr int kMaxTexturePx = 20000;
  if (radius_m > kMaxMetres) fail("MarkSpec.radius_m", "must be <= 10 m");
  if (height_m > kMaxMetres) fail("MarkSpec.height_m", "must be <= 10 m");
  if (base_height_m > kMaxMetres) fail("MarkSpec.base_height_m", "must be <= 10 m");
  if (texture_width_px < 64 || texture_width_px > kMaxTexturePx)
    fail("MarkSpec.texture_width_px", "must be 64..20000");
  if (texture_height_px < 2 * kRings || texture_height_px > kMaxTexturePx)
    fail("MarkSpec.texture_height_px", "must be " + std::to_string(2 * kRings) + "..20000");
  if (fine_periods < 1 || fine_periods > 64) fail("MarkSpec.fine_periods", "must be 1..64");
  positive(top_colour, "top_colour");
  if (azimuth_design == AzimuthDesign::Coded) {
    if (!(std::isfinite(coarse_zone) && coarse_zone >= 0)) fail("MarkSpec.coarse_zone", "must be >= 0");
  } else {
    if (!(std::isfinite(coarse_zone) && coarse_zone > 0))
      fail("MarkSpec.coarse_zone", std::string("must be > 0 for the ") + azimuth_design_name(azimuth_design) +
                                       " design (it reads the coarse zone)");
  }
  positive(guard_top, "guard_top");
  positive(ring, "ring");
  positive(guard_bottom, "guard_bottom");
  positive(fine_zone, "fine_zone");
  positive(bottom_colour, "bottom_colour");
  const double sum = top_colour + coarse_zone + guard_top + kRings * ring + guard_bottom +
                     fine_zone + bottom_colour;
  if (std::abs(sum - 1.0) > 1e-6) {
    std::ostringstream os;
    os << "zone fractions must sum to 1, got " << sum;
    fail("MarkSpec", os.str());
  }
  if (!(edge_margin >= 0 && edge_margin < 0.4)) fail("MarkSpec.edge_margin", "must be in [0, 0.4)");
  for (int c : top_bgr)
    if (c < 0 || c > 255) fail("MarkSpec.top_bgr", "channels must be 0..255");
  for (int c : bottom_bgr)
    if (c < 0 || c > 255) fail("MarkSpec.bottom_bgr", "channels must be 0..255");
}

MarkSpec MarkSpec::from_json(const std::string& path) {
  const cv::FileStorage fs = detail::open_file_storage(path, detail::StorageFormat::Json);
  MarkSpec s;
  // The design first: it sets the default layout, which "zones" may then override.
  cv::FileNode design = fs["azimuth_design"];
  if (!design.empty()) {
    if (!design.isString()) fail(path, "azimuth_design: expected a string");
    try {
      s = MarkSpec::for_design(parse_azimuth_design(static_cast<std::string>(design)));
    } catch (const Error& e) {
      fail(path, e.what());
    }
  }
  auto num = [&](const char* key, double& dst, bool required) {
    cv::FileNode n = fs[key];
    if (n.empty()) {
      if (required) fail(path, std::string(key) + ": missing");
      return;
    }
    if (!n.isReal() && !n.isInt()) fail(path, std::string(key) + ": expected a number");
    dst = static_cast<double>(n);
  };
  auto integer = [&](const char* key, int& dst, bool required) {
    double v = dst;
    num(key, v, required);
    if (v != std::floor(v)) fail(path, std::string(key) + ": expected an integer");
    // Cast only what an int holds (a larger double to int is undefined behaviour).
    if (!(std::abs(v) <= 1e9)) fail(path, std::string(key) + ": out of range");
    dst = static_cast<int>(v);
  };
  auto bgr = [&](const char* key, std::array<int, 3>& dst) {
    cv::FileNode n = fs[key];
    if (n.empty()) return;
    if (!n.isSeq() || n.size() != 3) fail(path, std::string(key) + ": expected [b, g, r]");
    for (int i = 0; i < 3; ++i) {
      if (!n[i].isInt() && !n[i].isReal()) fail(path, std::string(key) + ": expected three numbers 0..255");
      dst[i] = static_cast<int>(n[i]);
    }
  };
  num("radius_m", s.radius_m, true);
  num("height_m", s.height_m, true);
  num("base_height_m", s.base_height_m, true);
  integer("texture_width_px", s.texture_width_px, true);
  integer("texture_height_px", s.texture_height_px, true);
  integer("fine_periods", s.fine_periods, false);
  cv::FileNode zones = fs["zones"];
  if (!zones.empty()) {
    // FileNode::operator[] on anything but a mapping throws cv::Exception (an assertion),
    // and a non-number casts to 0: both are the file's mistake, named here.
    if (!zones.isMap()) fail(path, "zones: expected a mapping of zone fractions");
    for (const auto& z : MarkSpec::zone_fields()) {
      cv::FileNode n = zones[z.name];
      if (n.empty()) fail(path, std::string("zones.") + z.name + ": missing");
      if (!n.isReal() && !n.isInt()) fail(path, std::string("zones.") + z.name + ": expected a number");
      s.*z.field = static_cast<double>(n);
    }
  }
  num("edge_margin", s.edge_margin, false);
  bgr("top_bgr", s.top_bgr);
  bgr("bottom_bgr", s.bottom_bgr);
  try {
    s.validate();
  } catch (const Error& e) {
    fail(path, e.what());
  }
  return s;
}

std::array<uint8_t, MarkSpec::kRings> mark_rings(int id) {
  if (id < 0 || id > MarkSpec::kMaxId) {
    std::ostringstream os;
    os << "id: must be 0.." << MarkSpec::kMaxId << ", got " << id;
    throw Error(os.str());
  }
  const uint32_t code = ((static_cast<uint32_t>(id) << 3) | crc3(id)) ^ kCodeMask;
  std::array<uint8_t, MarkSpec::kRings> r{};
  r[0] = 1;
  r[MarkSpec::kRings - 1] = 1;
  for (int i = 0; i < 11; ++i) r[1 + i] = (code >> (10 - i)) & 1u;
  return r;
}

int mark_decode_rings(const std::array<uint8_t, MarkSpec::kRings>& r) noexcept {
  if (r[0] != 1 || r[MarkSpec::kRings - 1] != 1) return -1;
  uint32_t code = 0;
  for (int i = 0; i < 11; ++i) code = (code << 1) | (r[1 + i] ? 1u : 0u);
  code ^= kCodeMask;
  const uint32_t id = code >> 3;
  return crc3(id) == (code & 7u) ? static_cast<int>(id) : -1;
}

double coarse_fraction(const MarkSpec& s, double a) noexcept {
  double t = a / kTau;
  t -= std::floor(t);
  return s.edge_margin + (1.0 - 2.0 * s.edge_margin) * t;
}

namespace {
// The coded zigzag: slopes (deg) alternately rising and falling from azimuth 0 (low).
// Chosen by search among orders of 15 / 22.5 / 30 deg slopes (mean 22.5 deg, as steep on
// average as 8 teeth) to maximise, over every azimuth and every wrong shift of 7 deg or
// more, the smallest spread (std over a +-45 deg window of columns) of the difference
// between the true and the shifted pattern: 0.090 of the zone; 0 for the uniform zigzag
// at 45 deg shifts. The spread ignores a constant vertical offset of the edge, so a
// biased edge cannot turn one tooth into another.
constexpr double kCodedSlopes[16] = {15, 30, 30, 15, 22.5, 15, 30, 30, 30, 30, 15, 22.5, 15, 15, 22.5, 22.5};
}  // namespace

const char* azimuth_design_name(AzimuthDesign d) noexcept {
  switch (d) {
    case AzimuthDesign::Triangle: return "triangle";
    case AzimuthDesign::Zigzag: return "zigzag";
    case AzimuthDesign::Coded: return "coded";
  }
  return "?";
}

AzimuthDesign parse_azimuth_design(const std::string& name) {
  if (name == "triangle") return AzimuthDesign::Triangle;
  if (name == "zigzag") return AzimuthDesign::Zigzag;
  if (name == "coded") return AzimuthDesign::Coded;
  throw Error("azimuth_design: expected \"coded\", \"zigzag\" or \"triangle\", got \"" + name + "\"");
}

double fine_fraction(const MarkSpec& s, double a) noexcept {
  if (s.azimuth_design == AzimuthDesign::Triangle) return coarse_fraction(s, a);
  if (s.azimuth_design == AzimuthDesign::Coded) {
    // Every slope starts at a multiple of 7.5 deg: the slope of a 7.5 deg cell is a table
    // lookup (the detector's azimuth fit calls this ~10^4 times per mark).
    struct Cells {
      int slope[48];
      double start[16];
      Cells() {
        double st = 0;
        for (int i = 0, c = 0; i < 16; ++i) {
          start[i] = st;
          for (int k = 0; k < static_cast<int>(kCodedSlopes[i] / 7.5); ++k) slope[c++] = i;
          st += kCodedSlopes[i];
        }
      }
    };
    static const Cells cells;
    double deg = a * (360.0 / kTau);
    deg -= 360.0 * std::floor(deg / 360.0);
    const int i = cells.slope[std::clamp(static_cast<int>(deg / 7.5), 0, 47)];
    const double t = std::clamp((deg - cells.start[i]) / kCodedSlopes[i], 0.0, 1.0);
    const double tri = i % 2 == 0 ? t : 1.0 - t;
    return s.edge_margin + (1.0 - 2.0 * s.edge_margin) * tri;
  }
  double t = s.fine_periods * a / kTau;
  t -= std::floor(t);
  const double tri = 1.0 - std::abs(2.0 * t - 1.0);  // 0 at the tooth's ends, 1 mid-tooth
  return s.edge_margin + (1.0 - 2.0 * s.edge_margin) * tri;
}

cv::Mat render_mark_texture(const MarkSpec& s, int id) {
  s.validate();
  const auto rings = mark_rings(id);
  const int W = s.texture_width_px, H = s.texture_height_px;
  cv::Mat tex(H, W, CV_8UC3);
  constexpr int kSub = 4;
  const double c0 = s.coarse_top(), c1 = c0 + s.coarse_zone;
  const double r0 = s.rings_top(), r1 = s.rings_bottom();
  const double f0 = s.fine_top(), f1 = f0 + s.fine_zone;
  const double b0 = 1.0 - s.bottom_colour;
  // Per column: the dark boundaries of both azimuth zones at kSub sub-columns.
  std::vector<double> coarse_edge(static_cast<size_t>(W) * kSub), fine_edge(coarse_edge.size());
  for (int u = 0; u < W * kSub; ++u) {
    const double a = kTau * (u + 0.5) / (static_cast<double>(W) * kSub);
    coarse_edge[u] = c0 + s.coarse_zone * coarse_fraction(s, a);
    fine_edge[u] = f1 - s.fine_zone * fine_fraction(s, a);
  }
  // Reflectance class of a point: 0 white, 1 black, 2 top colour, 3 bottom colour.
  auto cls = [&](double y, int su) -> int {
    if (y < c0) return 2;
    if (y >= b0) return 3;
    if (y < c1) return y < coarse_edge[su] ? 1 : 0;
    if (y >= f0 && y < f1) return y >= fine_edge[su] ? 1 : 0;
    if (y >= r0 && y < r1) {
      int k = static_cast<int>((y - r0) / s.ring);
      if (k >= MarkSpec::kRings) k = MarkSpec::kRings - 1;
      return rings[k] ? 1 : 0;
    }
    return 0;
  };
  const double colours[4][3] = {
      {255, 255, 255}, {0, 0, 0},
      {double(s.top_bgr[0]), double(s.top_bgr[1]), double(s.top_bgr[2])},
      {double(s.bottom_bgr[0]), double(s.bottom_bgr[1]), double(s.bottom_bgr[2])}};
  for (int v = 0; v < H; ++v) {
    cv::Vec3b* row = tex.ptr<cv::Vec3b>(v);
    double ys[kSub];
    for (int j = 0; j < kSub; ++j) ys[j] = (v + (j + 0.5) / kSub) / H;
    for (int u = 0; u < W; ++u) {
      int count[4] = {0, 0, 0, 0};
      for (int i = 0; i < kSub; ++i)
        for (int j = 0; j < kSub; ++j) ++count[cls(ys[j], u * kSub + i)];
      for (int ch = 0; ch < 3; ++ch) {
        double acc = 0;
        for (int k = 0; k < 4; ++k) acc += count[k] * colours[k][ch];
        row[u][ch] = cv::saturate_cast<uint8_t>(acc / (kSub * kSub));
      }
    }
  }
  return tex;
}

}  // namespace formation
