#pragma once
//! @file mark.hpp
//! The artificial identity mark of paper section IV (Fig. 4): a printed rectangle wrapped
//! around a vertical cylinder of radius r on the robot's axis. Zones, top to bottom:
//!
//!   top colour  | coarse azimuth | guard | 13 rings: start, 11 code bits, stop | guard |
//!   fine azimuth | bottom colour
//!
//! The colour zones find the mark. The rings (constant around the circumference) carry
//! the ID from every azimuth: 8 data bits + a CRC-3, framed by two black rings.
//! The azimuth zones hold a dark region whose height fraction at a column is a known
//! function of the column's azimuth (paper: one triangle over 360 deg; improved: the
//! coarse triangle plus a K-period zigzag in the fine zone). Maths: docs/mark.md.
//! Texture layout (column u sees azimuth 2*pi*(u + 0.5)/W, row 0 on top): CONVENTIONS.md.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace formation {

//! How the fine azimuth zone is printed.
enum class AzimuthDesign {
  Triangle = 0,  //!< the paper's design: one triangle over 360 deg (in both zones)
  Zigzag = 1,    //!< improved: coarse triangle + fine zigzag with `fine_periods` teeth
  //! improved, default: coarse triangle + a zigzag of 16 slopes of 15, 22.5 or 30 deg in
  //! an order in which every 90 deg window is unique (mark.cpp, kCodedSlopes), so the
  //! fine zone alone tells its own teeth apart: no whole-tooth flips.
  Coded = 2,
};

//! "triangle", "zigzag" or "coded".
const char* azimuth_design_name(AzimuthDesign d) noexcept;
//! The inverse; throws formation::Error "azimuth_design: expected ..., got ...".
AzimuthDesign parse_azimuth_design(const std::string& name);

//! Geometry and layout of the mark: not one robot, every ID shares it.
struct MarkSpec {
  double radius_m = 0.10;       //!< [m] cylinder radius (the texture spans 2*pi*r)
  double height_m = 0.20;       //!< [m] height of the printed texture
  double base_height_m = 0.30;  //!< [m] floor to the texture's bottom edge when mounted
  int texture_width_px = 2513;  //!< [px] W, spans the circumference
  int texture_height_px = 800;  //!< [px] H, spans height_m

  AzimuthDesign azimuth_design = AzimuthDesign::Coded;
  int fine_periods = 8;  //!< [-] zigzag periods over 360 deg (Zigzag design only)

  // Zone heights as fractions of height_m, top to bottom (they sum to 1). The defaults are
  // the coded design's layout: its fine zone needs no coarse zone, whose height goes to
  // the rings (0.047 instead of 0.04: 17 % more range). for_design() gives the others'.
  double top_colour = 0.10;     //!< [-] top colour zone
  double coarse_zone = 0.0;     //!< [-] coarse azimuth zone (dark hangs from the top colour); 0: none
  double guard_top = 0.03;      //!< [-] white guard above the rings
  double ring = 0.61 / 13;      //!< [-] one ring (13 of them)
  double guard_bottom = 0.03;   //!< [-] white guard below the rings
  double fine_zone = 0.13;      //!< [-] fine azimuth zone (dark stands on the bottom colour)
  double bottom_colour = 0.10;  //!< [-] bottom colour zone
  double edge_margin = 0.12;    //!< [-] the azimuth edge stays in [m, 1-m] of its zone

  std::array<int, 3> top_bgr{{25, 25, 150}};     //!< printed top colour (deep red), BGR 0-255; luma 24 %
  std::array<int, 3> bottom_bgr{{150, 50, 15}};  //!< printed bottom colour (blue), BGR; luma 20 %

  static constexpr int kDataBits = 8;   //!< 256 IDs: 0..255
  static constexpr int kCrcBits = 3;    //!< CRC-3, polynomial x^3 + x + 1
  static constexpr int kRings = 13;     //!< start + 11 code + stop
  static constexpr int kMaxId = (1 << kDataBits) - 1;

  //! The zone heights by their sidecar names (the "zones" object), top to bottom.
  struct ZoneField {
    const char* name;
    double MarkSpec::*field;
  };
  static const std::array<ZoneField, 7>& zone_fields() noexcept;

  //! The default mark of a design: the layout above for Coded; for Zigzag and Triangle
  //! the layout with a coarse zone of 0.09 and rings of 0.04.
  static MarkSpec for_design(AzimuthDesign design);
  //! Throws formation::Error naming the first invalid field.
  void validate() const;
  //! Reads the JSON sidecar written by `formation mark generate` (keys as the fields
  //! above; azimuth_design "triangle" or "zigzag"). Throws "path: key: problem".
  static MarkSpec from_json(const std::string& path);

  // Derived layout, as fractions of the height from the top (0) to the bottom (1).
  double rings_top() const noexcept { return top_colour + coarse_zone + guard_top; }
  double rings_bottom() const noexcept { return rings_top() + kRings * ring; }
  double fine_top() const noexcept { return rings_bottom() + guard_bottom; }
  double coarse_top() const noexcept { return top_colour; }
};

//! Ring colours for `id`, top to bottom: 1 = black, 0 = white (start and stop are 1).
//! Code bits: the 8 ID bits (MSB first), then CRC-3 of them, XOR 0b101 0101 0101 so
//! that ID 0 is not a run of black. Throws formation::Error when id is out of range.
std::array<uint8_t, MarkSpec::kRings> mark_rings(int id);
//! The inverse: the ID whose rings are `rings`, or -1 when the CRC or framing fails.
int mark_decode_rings(const std::array<uint8_t, MarkSpec::kRings>& rings) noexcept;

//! Dark fraction [0, 1] of the coarse zone at surface azimuth a [rad] (from its top).
double coarse_fraction(const MarkSpec& spec, double a) noexcept;
//! Dark fraction [0, 1] of the fine zone at surface azimuth a [rad] (from its bottom).
double fine_fraction(const MarkSpec& spec, double a) noexcept;

//! The unwrapped texture of mark `id`, texture_height_px x texture_width_px, BGR uint8,
//! exactly the pixels of mark_N.png. Column u covers azimuth [2 pi u/W, 2 pi (u+1)/W);
//! pixels on an edge are area-averaged (4 x 4 supersampling).
cv::Mat render_mark_texture(const MarkSpec& spec, int id);

}  // namespace formation
