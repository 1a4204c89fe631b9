#pragma once
// Internal: one measurement of one candidate (a "pass", docs/mark.md "Passes"): what each
// stage of detector/measure.cpp hands the next. A first pass lays its columns on the
// colour limbs; a second pass on limbs an earlier pass found (`forced`).

#include <cmath>
#include <limits>

#include "detector/constants.hpp"
#include "formation/mark.hpp"

namespace formation::det {

struct Blob;

// How a pass lays its columns' vertical mapping on a far mark (docs/mark.md, "Columns").
enum class Mapping {
  Joint,    // one mapping for all columns (rings under kJointRingPx), the first try
  OwnEdges  // each column's own colour edges: the retry of a far read that failed the code
};

// What the first pass asks for once its luma limbs are known (docs/mark.md, "Passes").
enum class FollowUp {
  None,         // go on to the azimuth
  LumaPair,     // a pass on the luma pair; this pass is not sound without it
  LumaOrKeep,   // a pass on the luma pair; this pass goes on if that fails
  EachSide,     // a pass on each side's limb with the width the rings' distance implies
};

struct Pass {
  Pass(const Blob& top, const Blob& bottom, Mapping m, bool merged_seed, const double* forced_limbs = nullptr,
       bool verified = false)
      : T(top), B(bottom), mapping(m), merged(merged_seed), limbs_verified(verified) {
    if (forced_limbs) {
      forced = true;
      forced_limb[0] = forced_limbs[0];
      forced_limb[1] = forced_limbs[1];
    }
  }
  const Blob& T;  // the seed's colour zones
  const Blob& B;
  const Mapping mapping;
  const bool merged;            // the seed is a stretch of merged zones (seeds.cpp, pass 3)
  bool forced = false;          // a second pass: its limbs are given, not measured
  double forced_limb[2] = {0, 0};  // [rad] left and right limb angles of a second pass
  const bool limbs_verified;    // ... a luma pair that agreed with the rings' distance

  // Extent (extent.cpp): the seed's column, the colour zones' inner edges there [rows],
  // the mark's top and bottom in normalised y and in rows, and its height [px].
  int uc = -1;
  double v_rb = 0, v_bt = 0;
  double contrast_top = 0, contrast_bottom = 0;  // the zones' chroma, where fitted (0: not)
  double yn_rb = 0, yn_top = 0, yn_bot = 0;
  double height_px = 0;
  double v_top_px = 0, v_bot_px = 0;
  bool extent_kept = false;  // a first pass: its extent is recorded when it fails

  // Silhouette (silhouette.cpp): limb angles [rad, image-right positive].
  double g0 = 0, dl0 = 0;          // rough axis direction and half width from the height
  int zn[2][2] = {{0, 0}, {0, 0}};  // [zone][side]: rows with a colour limb edge
  double th_side[2] = {0, 0};
  int missing_side = -1;  // a side without any limb edge (merged with its background)
  bool no_limbs = false;  // no colour limb on either side: the seed's centre stands in
  double gamma = 0, delta = 0;  // axis direction and half the angular width
  double d_width = 0;           // [m] distance from the width

  // Columns (columns.cpp).
  int ncol = 0, nvalid = 0;
  double psi_max = 0;  // [rad] the outermost column's surface angle
  double d = 0;        // [m] distance: from the width, then from the rings' heights (range.cpp)
  bool joint = false;  // one vertical mapping for all columns (far marks)

  // Ring code (ring_code.cpp).
  int id = -1;
  double margin = 0, rms = 0;
  int face_alpha = 0;  // the leak level of the decode that decided the ID
  double v[MarkSpec::kRings] = {};  // the face's ring samples at the registration
  bool far_folded = false;  // the far search chose the registration
  bool far_loose = false;   // ... from a fit short of the margin
  bool far_tight = false;   // the far model explains the read within a near miss's bar
  double far_margin = -1, far_rms = 1;
  // The registration grid's samples, kept for the codeword's own best registration.
  static constexpr int kGrid = 7 * 11;
  double grid_v[kGrid][MarkSpec::kRings];
  double grid_sh[kGrid], grid_sc[kGrid];
  int ng = 0, g_best = -1;
  double best_shift = 0, best_scale = 1.0;
  // Per side, the outer columns (|psi| >= 0.6 psi_max) and how many show the codeword.
  int outer_n[2] = {0, 0}, outer_good[2] = {0, 0};
  bool outer_unsound = false;  // decided on the luma limbs
  bool outer_missed(int side) const { return outer_n[side] == 0 || outer_good[side] * 4 < outer_n[side] * 3; }

  // Range (range.cpp): columns that gave a distance.
  int nd = 0;

  // Luma limbs (luma_limbs.cpp).
  double gam = 0;        // the axis after the luma limbs
  double d_w_luma = -1;  // [m] the width distance of an agreeing luma pair, else -1
  double luma_limb[2] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
  double mismatch = 0;   // width vs range distance, relative
  FollowUp next = FollowUp::None;
};

}  // namespace formation::det
