// Luma limbs (docs/mark.md, "Luma limbs"): the silhouette came from the colour zones,
// whose edges JPEG's half-resolution chroma shifts and a background of the same colour
// hides. With the ID and the distance known, the limbs are where the decoded ring
// pattern ends: along vertical lines stepped outwards across each expected limb, the
// pattern's gain (least squares against the codeword's model) falls from its plateau to
// zero; its half crossing is the limb, in full-resolution luma and whatever the
// background. Which limbs to trust, and the rescans about a moved axis, follow. The cases
// behind each rule are in docs/mark_decisions.md.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "detector/impl.hpp"

namespace formation {
using namespace det;

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

// The pattern's gain along the lines of one side's scan, outwards from the inside.
struct MarkDetector::Impl::GainProfile {
  double gain[2 * 120 + 1];
  int ns = 0;          // lines read (the profile ends at the first that leaves the image)
  double th0 = 0;      // [rad] the expected limb
  double out_sign = 0; // -1 left, +1 right
  double step = 0;     // [rad] between lines
  int nstep = 0;       // lines inside the expected limb

  // The pattern's level before a drop at line j: the mean gain 0.75-1.75 px before it.
  double level_before(int j) const {
    double lv = 0;
    for (int i = j - 7; i <= j - 3; ++i) lv += gain[i] / 5;
    return lv;
  }
  // A wider step down to a flat non-zero level, with its steepest 1-px drop in lines
  // [j_lo, j_hi): the plateau 1.25-2.25 px before, the level 1.5-3.5 px after, flat to 15 %
  // of the step from 2 px on, the step over half the plateau and its steepest drop over a
  // quarter of it. Its line, or -1.
  int step_to_floor(int j_lo, int j_hi, double g_mid, double* lv, double* fl) const {
    double best = 0;
    int jb = -1;
    for (int j = std::max(j_lo, 10); j < j_hi && j + 14 < ns; ++j) {
      const double drop = gain[j - 2] - gain[j + 2];
      if (drop <= best) continue;
      double before = 0, after = 0, dev = 0;
      for (int i = j - 9; i <= j - 5; ++i) before += gain[i] / 5;
      for (int i = j + 6; i <= j + 14; ++i) after += gain[i] / 9;
      for (int i = j + 8; i <= j + 14; ++i) dev = std::max(dev, std::abs(gain[i] - after));
      const double stp = before - after;
      if (before > 0.3 * g_mid && stp > 0.5 * before && dev < 0.15 * stp && drop > 0.25 * stp) {
        best = drop;
        jb = j;
        *lv = before;
        *fl = after;
      }
    }
    return jb;
  }
  // The half crossing of level hf in lines [from, to], as a limb angle (NaN: none); its
  // line to *jc if given.
  double crossing(int from, int to, double hf, int* jc = nullptr) const {
    for (int j = std::max(from, 1); j <= to && j < ns; ++j)
      if (gain[j] < hf) {
        const double f = (gain[j - 1] - hf) / (gain[j - 1] - gain[j]);
        if (jc) *jc = j;
        return th0 + out_sign * (j - 1 + f - nstep) * step;
      }
    return kNaN;
  }
};

// What every scan of one pass shares, and what the last scan found besides the limbs
// (Pass::luma_limb).
struct MarkDetector::Impl::LimbScan {
  double dd = 0;        // [rad] half the angular width the rings' distance implies
  double qa = 0;        // a / b of the columns' mappings (camera height over Hm)
  double g_mid = 0;     // the median half contrast of the central columns
  double width_px = 0;  // [px] the width dd implies
  double step = 0;      // [rad] between scan lines: about a quarter pixel
  int nstep = 0;
  const det::LeakModel* mdl = nullptr;
  double notch[2] = {0, 0};     // each limb's notch (below), 0 without one
  double alt_limb[2] = {0, 0};  // a step to a flat level inside each limb (NaN: none)
};

// The gain profile of side k's scan about axis g_axis.
void MarkDetector::Impl::limb_profile(const Pass& p, const LimbScan& ls, int k, double g_axis, GainProfile& gp) const {
  const double r = spec.radius_m, Hm = spec.height_m, r0 = spec.rings_top(), rh = spec.ring, d = p.d;
  gp.out_sign = k == 0 ? -1.0 : 1.0;
  gp.th0 = g_axis + gp.out_sign * ls.dd;
  gp.step = ls.step;
  gp.nstep = ls.nstep;
  gp.ns = 2 * ls.nstep + 1;
  for (int j = 0; j < gp.ns; ++j) {
    bool ok = true;
    const double th = gp.th0 + gp.out_sign * (j - ls.nstep) * ls.step;
    const double xn = std::tan(th);
    // Depth of the line: where the ray meets the cylinder (inside the limb), or its
    // closest approach to the axis (outside; the background is not modelled).
    const double proj = d * std::cos(th - g_axis);
    const double disc = r * r - (d * d - proj * proj);
    const double t_hit = disc > 0 ? proj - std::sqrt(disc) : proj;
    const double bl = Hm / (t_hit * std::cos(th)), al = ls.qa * bl;
    double sv = 0, svp = 0;
    for (int kk = 0; kk < MarkSpec::kRings && ok; ++kk) {
      double u, v;
      cam.project_normalized(xn, al + bl * (r0 + (kk + 0.5) * rh), &u, &v);
      float L = 0;
      ok = sample_luma(u, v, &L);
      sv += L;
      svp += L * ls.mdl->pred[kk];
    }
    if (!ok) {
      gp.ns = j;
      break;
    }
    gp.gain[j] = (MarkSpec::kRings * svp - ls.mdl->sp * sv) * ls.mdl->inv_den;
  }
  if (debug_) {
    std::string line = format("limb %d g_mid %.1f:", k, ls.g_mid);
    for (int j = 0; j < gp.ns; j += 2) line += format(" %.0f", gp.gain[j]);
    say_line(line);
  }
}

// Both limbs scanned about axis g_axis into p.luma_limb (NaN where none), with their
// notches and inner steps into ls.
void MarkDetector::Impl::scan_limbs(Pass& p, LimbScan& ls, double g_axis) const {
  double* limb = p.luma_limb;
  limb[0] = limb[1] = kNaN;
  ls.notch[0] = ls.notch[1] = 0;
  ls.alt_limb[0] = ls.alt_limb[1] = kNaN;
  const double g_mid = ls.g_mid;
  GainProfile gp;
  for (int k = 0; k < 2; ++k) {
    limb_profile(p, ls, k, g_axis, gp);
    const double* gain = gp.gain;
    const int ns = gp.ns;
    // The limb is the sharp drop (about a pixel wide: blur and pixel coverage) from the
    // pattern to the background; shading towards the limb only makes a slow slope. The
    // steepest 1-px drop with the pattern before it and next to nothing after; and the
    // same from the face's level (0.6 of its median gain) down to an echo of up to 0.65
    // of it, with a looser slope.
    double best_drop = 0, echo_drop = 0;
    int bj = -1, bj_echo = -1;
    for (int j = 8; j + 10 < ns; ++j) {
      const double drop = gain[j - 2] - gain[j + 2];
      if (drop <= best_drop && drop <= echo_drop) continue;
      const double before = gp.level_before(j);
      double after = 0;
      for (int i = j + 3; i <= j + 10; ++i) after = std::max(after, std::abs(gain[i]));
      if (drop > best_drop && before > 0.3 * g_mid && after < 0.4 * before && drop > 0.3 * before) {
        best_drop = drop;
        bj = j;
      }
      if (drop > echo_drop && before > 0.6 * g_mid && after < 0.65 * before && drop > 0.2 * before) {
        echo_drop = drop;
        bj_echo = j;
      }
    }
    // Then the half crossing of the local level before the drop (unbiased for a blurred
    // step, as the steepest point is not under JPEG and noise).
    double level = 0, floor_level = 0;
    int from = bj - 3, to = bj + 6;
    if (bj < 0) {
      // None: the background may echo the pattern (a wall above the floor line and the
      // floor below correlate with a code of white upper rings). Then the limb is a wider
      // step down to a flat non-zero level.
      bj = gp.step_to_floor(10, ns, g_mid, &level, &floor_level);
      if (bj < 0) continue;
      from = bj - 6;
      to = bj + 8;
    } else {
      level = gp.level_before(bj);
      // The same step 2.5 px or more inside the drop: the limb may be there, with a
      // background a few pixels wide beyond it that echoes the pattern before the drop.
      // The luma pair decides (pick_limbs).
      double lv = 0, fl = 0;
      const int ja = gp.step_to_floor(10, bj - 4, g_mid, &lv, &fl);
      if (ja >= 0) ls.alt_limb[k] = gp.crossing(ja - 6, ja + 8, 0.5 * (lv + fl));
    }
    const double half = 0.5 * (level + floor_level);
    int j = 0;
    limb[k] = gp.crossing(from, to, half, &j);
    // A drop from the face's level to an echo of it, and the drop found above 3 px or
    // more further out, from under half the face's level: the rings of another mark
    // behind, showing past this limb, echo the pattern. When the drop found lies over
    // 3 px outside the colour limb and the inner one within 1.5 px of it, the inner one
    // is the limb.
    if (!std::isnan(limb[k]) && !p.forced && !p.no_limbs && p.missing_side != k && level < 0.5 * g_mid && bj_echo >= 0 &&
        bj_echo <= bj - 12) {
      const double out_px = gp.out_sign * (limb[k] - p.th_side[k]) * cam.fx;
      const double lv = gp.level_before(bj_echo);
      double fl = 0;
      for (int i = bj_echo + 3; i <= bj_echo + 6; ++i) fl += gain[i] / 4;
      int je = 0;
      const double le = gp.crossing(bj_echo - 3, bj_echo + 6, 0.5 * (lv + fl), &je);
      const double in_px = gp.out_sign * (le - p.th_side[k]) * cam.fx;
      if (debug_) say("limb %d: echo? out %.2f px, inner drop %.2f px (level %.1f echo %.1f)", k, out_px, in_px, lv, fl);
      if (out_px > 3.0 && std::abs(in_px) < 1.5) {
        limb[k] = le;
        j = je;
        level = lv;
        floor_level = fl;
      }
    }
    // (A step within 2.5 px of the limb is its own shading or part of its drop.)
    if (!(std::abs(ls.alt_limb[k] - limb[k]) >= 10 * ls.step)) ls.alt_limb[k] = kNaN;
    if (!std::isnan(limb[k]) && j + 18 < ns) {
      // The notch: how far the gain comes back, within 2 px, from its lowest point in the
      // 1.5 px past the crossing (or from the background's level 2.5-4.5 px past it, if
      // that is lower), over the step. A blurred limb falls and stays down; the scan's
      // own ring rows make a notch when its axis is off.
      int jm = j;
      for (int i = j + 1; i <= j + 6; ++i)
        if (gain[i] < gain[jm]) jm = i;
      double back = gain[jm], floor_after = 0;
      for (int i = jm + 1; i <= jm + 8 && i < ns; ++i) back = std::max(back, gain[i]);
      for (int i = j + 10; i <= j + 18; ++i) floor_after += gain[i] / 9;
      ls.notch[k] = (back - std::min(gain[jm], floor_after)) / std::max(level - floor_after, 1e-9);
      if (debug_)
        say("limb %d notch %.2f (low %.1f, back %.1f, floor %.1f, level %.1f)", k, ls.notch[k], gain[jm], back, floor_after, level);
    }
  }
}

// A luma pair's half width dl agrees with the rings' distance: 0.5 px + 1 % of the width
// (the limbs are good to 0.1-0.2 px, d to 0.5 %).
bool MarkDetector::Impl::pair_agrees(const LimbScan& ls, double dl) const {
  return std::abs(dl - ls.dd) * cam.fx < 0.5 + 0.01 * ls.width_px;
}

// A luma limb th on side k lies on its colour limb: within 3 px + 5 % of the width inside
// it or 2 px + 2 % outside. JPEG's half-resolution chroma widens the colour zones, so a
// good luma limb is on or inside its colour limb, and one well outside is a background
// edge.
bool MarkDetector::Impl::on_colour_limb(const Pass& p, const LimbScan& ls, int k, double th) const {
  const double out_px = (k == 0 ? p.th_side[0] - th : th - p.th_side[1]) * cam.fx;
  return out_px < 2.0 + 0.02 * ls.width_px && -out_px < 3.0 + 0.05 * ls.width_px;
}

// Which of the scanned limbs to trust: sets p.gam (and p.d_w_luma when both agree with
// the width), or returns why the pass is not sound.
std::optional<Rejection> MarkDetector::Impl::pick_limbs(Pass& p, LimbScan& ls) const {
  double* limb = p.luma_limb;
  const double r = spec.radius_m, d = p.d, dd = ls.dd;
  bool hl = !std::isnan(limb[0]), hr = !std::isnan(limb[1]);
  // A first pass on colour limbs with no luma limb at all, and the outer columns of a
  // side missed the codeword: nothing verifies that side's colour limb, nor the axis and
  // the bearing, and no luma limb can lay a second pass on.
  if (!p.forced && !p.no_limbs && !hl && !hr && (p.outer_missed(0) || p.outer_missed(1))) {
    if (debug_) say("no luma limb, and outer columns that miss the code");
    return Rejection::LumaLimbsContradict;
  }
  if (hl && hr) {
    // A pair that disagrees with d, but would agree with one side's inner step to a flat
    // level: that side's drop was a background echoing the pattern for a few pixels
    // beyond the limb, and the step is the limb (if on its colour limb: a scan about an
    // axis far off makes steps of its own).
    if (!pair_agrees(ls, 0.5 * (limb[1] - limb[0])) && !p.forced && !p.no_limbs && !p.merged) {
      int ka = -1;
      double ea = 0;
      for (int k = 0; k < 2; ++k) {
        if (std::isnan(ls.alt_limb[k]) || p.missing_side == k || !on_colour_limb(p, ls, k, ls.alt_limb[k])) continue;
        const double dl_k = 0.5 * (k == 1 ? ls.alt_limb[1] - limb[0] : limb[1] - ls.alt_limb[0]);
        const double e = std::abs(dl_k - dd);
        if (pair_agrees(ls, dl_k) && (ka < 0 || e < ea)) {
          ea = e;
          ka = k;
        }
      }
      if (ka >= 0) {
        if (debug_) say("limb %d: the inner step %.5f, not %.5f", ka, ls.alt_limb[ka], limb[ka]);
        limb[ka] = ls.alt_limb[ka];
      }
    }
    const double dl = 0.5 * (limb[1] - limb[0]);
    if (dl > 1e-3) p.d_w_luma = r / std::sin(dl);
    // Both ends of the ring pattern found, and its width says another distance: the
    // rings were registered with the wrong scale (then the ID is suspect too), or the
    // mark is cut or occluded. Not sound either way, unless the colour silhouette
    // confirms the rings' distance closely: then one luma limb is on a background edge
    // and is dropped below.
    const bool colour_sound = !p.forced && !p.no_limbs && !p.merged && p.missing_side < 0 &&
                              std::abs(p.d_width / d - 1.0) < 0.25 * cfg.max_width_mismatch;
    // A far mark whose luma limbs both lie over a pixel outside its colour limbs, and
    // 10 % or more wider than the rings' distance says: the colour extent that
    // registered the rings was narrow too, so the scale and the ID are suspect.
    if (p.joint && p.d_w_luma > 0 && std::min(p.th_side[0] - limb[0], limb[1] - p.th_side[1]) * cam.fx > 1.0 &&
        std::abs(p.d_w_luma / d - 1.0) > 0.10) {
      if (debug_) say("luma pair outside both colour limbs, d_w %.3f d %.3f", p.d_w_luma, d);
      return Rejection::FarLimbsWide;
    }
    if ((!(p.d_w_luma > 0) || std::abs(p.d_w_luma / d - 1.0) > cfg.max_width_mismatch) && !colour_sound) {
      if (debug_)
        say("luma limbs %.5f %.5f (colour %.5f %.5f) d_w %.3f d %.3f", limb[0], limb[1], p.th_side[0], p.th_side[1],
            p.d_w_luma, d);
      return Rejection::LumaLimbsContradict;
    }
    if (p.d_w_luma > 0 && pair_agrees(ls, dl)) {
      p.gam = 0.5 * (limb[0] + limb[1]);  // both agree with the distance: the axis is their middle
    } else {
      // They disagree (a background edge next to one limb): keep the one closer to its
      // colour limb, as if it were the only one.
      p.d_w_luma = -1;
      const bool left = std::abs(limb[0] - p.th_side[0]) < std::abs(limb[1] - p.th_side[1]);
      hl = left;
      hr = !left;
      // In a second pass the trusted side and the width set both limbs: a luma pair that
      // contradicts them leaves no way to tell the occluded side. Not sound.
      if (p.forced) return Rejection::SecondPassContradicts;
    }
  }
  if (hl != hr && p.missing_side < 0 && std::abs(p.d_width / d - 1.0) <= cfg.max_width_mismatch) {
    // One luma limb on a sound colour silhouette: it and the width d implies beat both
    // colour limbs, if it agrees with its colour limb to a few pixels. (An unsound
    // silhouette goes to a second pass.)
    const int k = hl ? 0 : 1;
    if (on_colour_limb(p, ls, k, limb[k])) p.gam = k == 0 ? limb[0] + dd : limb[1] - dd;
  }
  if (debug_)
    say("luma limbs %.5f %.5f (colour %.5f %.5f) gamma %.5f -> %.5f d_w %.3f", limb[0], limb[1], p.th_side[0],
        p.th_side[1], p.gamma, p.gam, p.d_w_luma);
  return std::nullopt;
}

// The limbs scanned about axis g, and which of them to trust.
std::optional<Rejection> MarkDetector::Impl::scan_and_pick(Pass& p, LimbScan& ls, double g) const {
  scan_limbs(p, ls, g);
  p.gam = p.gamma;
  p.d_w_luma = -1;
  return pick_limbs(p, ls);
}

// When the limbs moved the axis by over a pixel, the scan again about it (its rows follow
// the axis); when one limb is notched, the axis stepped towards it (notch_steps).
void MarkDetector::Impl::rescan_moved_axis(Pass& p, LimbScan& ls) const {
  struct Picked {
    double limb[2], gam, d_w_luma, notch[2];
  };
  auto picked = [&]() { return Picked{{p.luma_limb[0], p.luma_limb[1]}, p.gam, p.d_w_luma, {ls.notch[0], ls.notch[1]}}; };
  auto restore = [&](const Picked& q) {
    p.luma_limb[0] = q.limb[0];
    p.luma_limb[1] = q.limb[1];
    p.gam = q.gam;
    p.d_w_luma = q.d_w_luma;
    ls.notch[0] = q.notch[0];
    ls.notch[1] = q.notch[1];
  };
  if (std::abs(p.gam - p.gamma) * cam.fx > 1.0) {
    // Keep the first result unless the second also refines the axis.
    const Picked first = picked();
    if (debug_) say("scan again about %.5f", p.gam);
    if (scan_and_pick(p, ls, p.gam) || p.gam == p.gamma) restore(first);
  }
  if (p.d_w_luma > 0 && ls.width_px >= kNotchWidthPx && (ls.notch[0] > kNotch) != (ls.notch[1] > kNotch)) {
    // One limb notched: the scan's axis lies away from that limb, and the pair's middle
    // cannot show it (both limbs move with the axis). Step the axis towards the notched
    // limb, half a pixel at a time up to 3 px, and take the first scan whose limbs both
    // agree with d without a notch; stop where the notch stops shrinking (a background
    // with a pattern of its own, not the axis), and keep these limbs if no scan is clean.
    const Picked first = picked();
    const int k = ls.notch[0] > kNotch ? 0 : 1;
    const double towards = k == 0 ? -1.0 : 1.0;
    double last = ls.notch[k];
    bool clean = false;
    for (int s = 1; s <= 6 && !clean; ++s) {
      const double g_s = first.gam + towards * 0.5 * s / cam.fx;
      if (debug_) say("notched: scan about %.5f", g_s);
      const bool ok = !scan_and_pick(p, ls, g_s);
      clean = ok && p.d_w_luma > 0 && ls.notch[0] <= kNotch && ls.notch[1] <= kNotch;
      if (ls.notch[k] >= last) break;  // not the axis: the background's own structure
      last = ls.notch[k];
    }
    if (!clean) restore(first);
  }
}

std::optional<Rejection> MarkDetector::Impl::luma_limbs(Pass& p) {
  const double r = spec.radius_m, d = p.d;
  p.gam = p.gamma;
  p.d_w_luma = -1;
  if (!(d > 1.02 * r)) return std::nullopt;
  LimbScan ls;
  ls.dd = std::asin(r / d);
  ls.mdl = &dec_.model(p.id, p.face_alpha);
  // y_n = a + b Y on every line, with a / b the same for all (camera height over Hm).
  double q[kMaxColumns];
  int nq = 0;
  for (int c = 0; c < p.ncol; ++c)
    if (cols[c].valid && cols[c].b > 0) q[nq++] = cols[c].a / cols[c].b;
  double contrast[kMaxColumns];
  int nc = 0;
  for (int c = 0; c < p.ncol; ++c)
    if (cols[c].valid && std::abs(cols[c].psi) < 0.7) contrast[nc++] = 0.5 * (cols[c].hi - cols[c].lo);
  if (nq < 3 || nc < 3) return std::nullopt;
  ls.qa = median_of(q, nq);
  ls.g_mid = median_of(contrast, nc);
  ls.width_px = 2.0 * std::tan(ls.dd) * cam.fx;
  ls.step = 0.25 / cam.fx;
  ls.nstep = std::clamp(static_cast<int>((3.0 + 0.25 * ls.width_px) / 0.25), 8, 120);
  std::optional<Rejection> why = scan_and_pick(p, ls, p.gamma);
  if (why == Rejection::LumaLimbsContradict && !std::isnan(p.luma_limb[0]) && !std::isnan(p.luma_limb[1])) {
    // The luma pair contradicts d and the colour silhouette cannot tell which limb is
    // off. The scan's axis may be (a zone merged with a neighbour's on one side moves it
    // by a few pixels): scan again about each luma limb with the half width d implies,
    // and go on only if both limbs then agree with d closely.
    const double l0 = p.luma_limb[0], l1 = p.luma_limb[1];
    for (int k = 0; k < 2 && why; ++k) {
      const double g_k = k == 0 ? l0 + ls.dd : l1 - ls.dd;
      if (debug_) say("scan about limb %d: %.5f", k, g_k);
      why = scan_and_pick(p, ls, g_k);
      if (!why && !(p.d_w_luma > 0)) why = Rejection::LumaLimbsContradict;
    }
  }
  if (why) return why;
  rescan_moved_axis(p, ls);
  return std::nullopt;
}

}  // namespace formation
