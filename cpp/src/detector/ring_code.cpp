// Ring code (docs/mark.md, "Ring code"): per-column levels over the rings, the
// registration of the rings against the colour edges, maximum-likelihood decoding over
// the codebook (ring_decoder.cpp; far marks also far_model.cpp), the checks that a read is
// the print (white levels, neutral white, both halves), the codeword's own registration
// and the per-column levels of its model. The reasons for each bar are in
// docs/mark_decisions.md.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "detector/impl.hpp"

namespace formation {
using namespace det;

namespace {
// Registration grid: shift +-0.4 ring in 0.08 (s_half 5), or 0.48-0.8 ring (s_half 10,
// s_min 6); scale steps of 1.2 % from g_from to g_to.
template <class F>
void for_each_registration(int g_from, int g_to, int g_step, F&& f, int s_half = 5, int s_min = 0) {
  for (int gi = g_from; gi <= g_to; gi += g_step)
    for (int si = -s_half; si <= s_half; ++si)
      if (std::abs(si) >= s_min) f(0.08 * si, 1.0 + 0.012 * gi);
}
}  // namespace

double MarkDetector::Impl::lum_at(const Column& col, double Y) {
  const double t = (col.a + col.b * Y - col.y0) / col.dy;
  if (t < 0 || t > col.n - 1.001) return std::numeric_limits<double>::quiet_NaN();
  const int i = static_cast<int>(t);
  const double f = t - i;
  return col.lum[i] + f * (col.lum[i + 1] - col.lum[i]);
}

// The rings' sample positions are linear in the ring index on every column, so a column
// is inside the image for all of them when it is for the first and the last; and two
// divisions per column instead of per sample.
int MarkDetector::Impl::read_rings(double shift, double scale, double* v, int c_from, int c_to) const {
  const double r0 = spec.rings_top(), rh = spec.ring, Yc = 0.5 * (r0 + spec.rings_bottom());
  for (int k = 0; k < MarkSpec::kRings; ++k) v[k] = 0;
  int n = 0;
  const double y_first = Yc + (r0 + 0.5 * rh - Yc) * scale + shift * rh, y_step = rh * scale;
  for (int c = c_from; c < c_to; ++c) {
    const Column& col = cols[c];
    if (!col.valid || std::abs(col.psi) > 0.8) continue;
    const double inv_dy = 1.0 / col.dy, inv_half = 2.0 / (col.hi - col.lo);
    const double t0 = (col.a + col.b * y_first - col.y0) * inv_dy, dt = col.b * y_step * inv_dy;
    const double t_end = t0 + (MarkSpec::kRings - 1) * dt, t_max = col.n - 1.001;
    if (!(t0 >= 0 && t0 <= t_max && t_end >= 0 && t_end <= t_max)) continue;
    for (int k = 0; k < MarkSpec::kRings; ++k) {
      const double t = t0 + k * dt;
      const int i = static_cast<int>(t);
      const double L = col.lum[i] + (t - i) * (col.lum[i + 1] - col.lum[i]);
      v[k] += (L - col.thr) * inv_half;
    }
    ++n;
  }
  if (n == 0) return 0;
  for (int k = 0; k < MarkSpec::kRings; ++k) v[k] /= n;
  return n;
}

// Per ring flagged in `white`, the column mean of max - min of B, G and R over the luma
// at its centre; the median over those rings (-1: none). The print's white is grey
// under any light.
double MarkDetector::Impl::white_chroma(const Pass& p, const bool* white) const {
  const int W = img->cols, Hh = img->rows;
  const double r0 = spec.rings_top(), rh = spec.ring;
  double q[MarkSpec::kRings];
  int nq = 0;
  for (int i = 0; i < MarkSpec::kRings; ++i) {
    if (!white[i]) continue;
    double sc = 0, sl = 0;
    for (int cc = 0; cc < p.ncol; ++cc) {
      const Column& col = cols[cc];
      if (!col.valid) continue;
      double u, vv;
      cam.project_normalized(col.x_n, col.a + col.b * (r0 + (i + 0.5) * rh), &u, &vv);
      const int iu = static_cast<int>(std::lround(u)), iv = static_cast<int>(std::lround(vv));
      if (!(iu >= 0 && iv >= 0 && iu < W && iv < Hh)) continue;
      const uint8_t* px = img->ptr<uint8_t>(iv) + 3 * iu;
      sc += std::max({px[0], px[1], px[2]}) - std::min({px[0], px[1], px[2]});
      sl += 0.114 * px[0] + 0.587 * px[1] + 0.299 * px[2];
    }
    if (sl > 0) q[nq++] = sc / sl;
  }
  if (nq == 0) return -1.0;
  std::nth_element(q, q + nq / 2, q + nq);
  return q[nq / 2];
}

void MarkDetector::Impl::fold_registration(const Pass& p, double shift, double scale) {
  const double rh = spec.ring, Yc = 0.5 * (spec.rings_top() + spec.rings_bottom());
  for (int c = 0; c < p.ncol; ++c) {
    Column& col = cols[c];
    col.a += col.b * (Yc * (1.0 - scale) + shift * rh);
    col.b *= scale;
  }
}

Rejection MarkDetector::Impl::far_reject(const Pass& p) {
  if (p.joint) far_retry_ = true;  // measured once more on the columns' own edges
  return Rejection::CodeUnread;
}

// Levels per column over the rings and guards: a column without contrast is dropped.
std::optional<Rejection> MarkDetector::Impl::ring_levels(Pass& p) {
  const MarkSpec& s = spec;
  const double r0 = s.rings_top(), r1 = s.rings_bottom();
  for (int c = 0; c < p.ncol; ++c) {
    Column& col = cols[c];
    if (!col.valid) continue;
    double lo = 1e9, hi = -1e9;
    const int i0 = std::max(0, static_cast<int>((col.a + col.b * (r0 - 0.6 * s.guard_top) - col.y0) / col.dy));
    const int i1 = std::min(col.n - 1, static_cast<int>((col.a + col.b * (r1 + 0.6 * s.guard_bottom) - col.y0) / col.dy));
    for (int i = i0; i <= i1; ++i) {
      lo = std::min(lo, static_cast<double>(col.lum[i]));
      hi = std::max(hi, static_cast<double>(col.lum[i]));
    }
    col.lo = lo;
    col.hi = hi;
    col.thr = 0.5 * (lo + hi);
    if (hi - lo < 25) {
      col.valid = false;
      --p.nvalid;
    }
  }
  if (p.nvalid < std::max(5, p.ncol / 3)) return Rejection::LowContrast;
  return std::nullopt;
}

// Registration: the colour edges fix the rings to about half a pixel and their span to a
// few per cent (JPEG halves the chroma resolution); the grid's largest ring contrast is
// folded into every column's mapping and decoded there. Every registration's samples are
// kept for the codeword's own registration (codeword_registration).
std::optional<Rejection> MarkDetector::Impl::register_rings(Pass& p) {
  double best_energy = -1;
  p.ng = 0;
  p.g_best = -1;
  for_each_registration(-3, 3, 1, [&](double sh, double sc) {
    if (read_rings(sh, sc, p.grid_v[p.ng], 0, p.ncol) == 0) return;
    double e = 0;
    for (double x : p.grid_v[p.ng]) e += std::abs(x);
    p.grid_sh[p.ng] = sh;
    p.grid_sc[p.ng] = sc;
    if (e > best_energy) {
      best_energy = e;
      p.g_best = p.ng;
    }
    ++p.ng;
  });
  if (best_energy < 0) return Rejection::NoRegistration;
  p.best_shift = p.grid_sh[p.g_best];
  p.best_scale = p.grid_sc[p.g_best];
  fold_registration(p, p.best_shift, p.best_scale);  // from here on the mappings are registered
  std::copy(p.grid_v[p.g_best], p.grid_v[p.g_best] + MarkSpec::kRings, p.v);
  p.id = dec_.decode(p.v, &p.margin, &p.rms, &p.face_alpha);
  return std::nullopt;
}

// Far marks (rings under kFarRingPx) whose read at the largest contrast fails: the colour
// edges register the rings to a few per cent only. Decode at every registration of wider
// and wider grids and keep the best fit; its margin is to the best other codeword at any
// registration, so the search cannot buy a read with a weaker margin.
std::optional<Rejection> MarkDetector::Impl::far_registration(Pass& p) {
  const MarkSpec& s = spec;
  // Far clutter is turned down before the search when the rings that read bright here
  // are not the print's neutral white: most far candidates that fail the code are
  // striped boxes and posters in the zones' colours.
  {
    bool bright[MarkSpec::kRings];
    for (int k = 0; k < MarkSpec::kRings; ++k) bright[k] = p.v[k] > 0;
    const double bc = white_chroma(p, bright);
    if (debug_) say("far entry: bright-ring chroma %.3f height %.1f px", bc, p.height_px);
    if (bc > kMaxWhiteChroma) return Rejection::ColouredWhite;
  }
  // The best fit over the first grids whose margin fell short (r2 - r1): only for the
  // layout without a coarse zone, whose far reads the far model checks as well.
  const bool loose_ok = s.coarse_zone == 0;
  RegFit loose{-1, 0.0, 0.0, 0.0, 1.0};
  RegFit regs[10 * 21];
  int nr = 0;
  // Adds the registrations of scale steps [g_from, g_to] (every g_step) to those decoded
  // so far, at shifts up to 0.4 ring, or (wide) at 0.48-0.8 ring; 1 when the best fit
  // over all of them is a read (folded in), 0 when it is not, -1 when the folded read
  // disagrees.
  auto search = [&](int g_from, int g_to, int g_step, bool wide = false) -> int {
    for_each_registration(g_from, g_to, g_step, [&](double sh, double sc) {
      double vv[MarkSpec::kRings], m, rr;
      if (read_rings(sh, sc, vv, 0, p.ncol) == 0) return;
      const int i = dec_.decode(vv, &m, &rr);
      regs[nr++] = {i, rr, rr + m, sh, sc};
    }, wide ? 10 : 5, wide ? 6 : 0);
    double g_margin = 0;
    const int bi = best_fit(regs, nr, &g_margin);
    if (bi < 0) return 0;
    if (debug_)
      say("far grid to %+.1f %%: id %d margin %.3f rms %.3f at %.2f %.3f", 1.2 * g_to, regs[bi].id, g_margin,
          regs[bi].r1, regs[bi].sh, regs[bi].sc);
    if (g_margin < cfg.min_id_margin || regs[bi].r1 > cfg.max_id_rms) {
      // Short of the margin, but not of half of it: kept for the far model.
      if (loose_ok && !wide && g_margin >= 0.5 * cfg.min_id_margin && regs[bi].r1 <= cfg.max_id_rms && g_margin > loose.r2 - loose.r1)
        loose = {regs[bi].id, regs[bi].r1, regs[bi].r1 + g_margin, regs[bi].sh, regs[bi].sc};
      return 0;
    }
    fold_registration(p, regs[bi].sh, regs[bi].sc);
    p.far_folded = true;
    read_rings(0.0, 1.0, p.v, 0, p.ncol);
    p.id = dec_.decode(p.v, &p.margin, &p.rms, &p.face_alpha);
    if (p.id != regs[bi].id) return -1;
    p.margin = std::min(p.margin, g_margin);
    return 1;
  };
  // The grid of register_rings, then larger scales (the colour edges' span shrinks with
  // distance), then shifts out to +-0.8 ring (each colour edge of a far mark is good to a
  // pixel of the half-resolution chroma), then both.
  int got = search(-3, 3, 1);
  if (got == 0) got = search(4, 12, 4);
  if (got == 0) got = search(-3, 3, 1, true);
  if (got == 0) got = search(4, 12, 4, true);
  if (got < 0) return far_reject(p);
  if (got == 0 && loose.id >= 0) {
    // No registration reads with the full margin, but one came within half of it: such
    // a read goes on, and stands only if the far model confirms it with more than its
    // usual margin (kLooseFarMargin, kLooseFarRms; check_far_read).
    fold_registration(p, loose.sh, loose.sc);
    p.far_folded = true;
    p.far_loose = true;
    read_rings(0.0, 1.0, p.v, 0, p.ncol);
    p.id = dec_.decode(p.v, &p.margin, &p.rms, &p.face_alpha);
    if (p.id != loose.id) return far_reject(p);
    p.margin = std::min(p.margin, loose.r2 - loose.r1);
  }
  return std::nullopt;
}

// A far read (rings under kFarRingPx, layouts without a coarse zone) stands only if the
// phase-aware far model (far_model.cpp) reads the same codeword clearly, and neither
// guard reads as black as a ring (the rings would lie a ring off).
std::optional<Rejection> MarkDetector::Impl::check_far_read(Pass& p) {
  if (p.id < 0 || p.margin < 0.5 * cfg.min_id_margin || p.rms > cfg.max_id_rms) return far_reject(p);
  int far_id = -1;
  decode_far(p, &far_id, &p.far_margin, &p.far_rms);
  p.far_tight = p.far_margin >= kLooseFarMargin && p.far_rms <= kLooseFarRms;
  if (debug_) say("far model id=%d margin=%.3f rms=%.3f", far_id, p.far_margin, p.far_rms);
  if (far_id != p.id || p.far_margin < cfg.min_id_margin || p.far_rms > cfg.max_id_rms) return far_reject(p);
  // The far model must be clearer for a near miss (far_loose), and at the smallest rings
  // (under kTightPitchPx, 4 m and beyond) whatever the path.
  const bool far_clear = p.far_loose || p.height_px * spec.ring < kTightPitchPx;
  if (far_clear && p.far_margin < kLooseFarMargin) return far_reject(p);
  if (p.far_loose && p.far_rms > kLooseFarRms) return far_reject(p);
  // The guards either side of the rings are white and 0.64 ring tall: the rings read a
  // ring further out sample them at their middle. When one reads as black as a black
  // ring (kGuardDark), the rings lie a ring off, and the far model must explain the
  // read tightly. The registration stays the leak model's.
  if (!p.far_tight) {
    double up[MarkSpec::kRings], dn[MarkSpec::kRings];
    const bool up_ok = read_rings(-1.0, 1.0, up, 0, p.ncol) > 0, dn_ok = read_rings(1.0, 1.0, dn, 0, p.ncol) > 0;
    if (debug_) say("guards: %.2f above, %.2f below", up_ok ? up[0] : 0.0, dn_ok ? dn[MarkSpec::kRings - 1] : 0.0);
    if ((up_ok && up[0] < kGuardDark) || (dn_ok && dn[MarkSpec::kRings - 1] < kGuardDark)) return far_reject(p);
  }
  return std::nullopt;
}

// The read is the print: its white rings read white (as white as the guards the samples
// were normalised with), or as white as the codeword's blurred model predicts, or the
// far model explains it tightly; they are neutral grey; and both halves of the face
// decode the same ID on their own.
std::optional<Rejection> MarkDetector::Impl::check_levels(Pass& p) {
  const double* v = p.v;
  const auto c = mark_rings(p.id);
  double w = 0, k = 0;
  int nw = 0, nk = 0;
  for (int i = 0; i < MarkSpec::kRings; ++i) {
    if (c[i]) { k += v[i]; ++nk; }
    else { w += v[i]; ++nw; }
  }
  w /= std::max(1, nw);
  k /= std::max(1, nk);
  // Under blur that takes single rings down: the whites >= 0.2 and white minus black
  // >= 0.6 and >= 0.9 of what the codeword's model predicts at its fitted leak, with
  // both frame rings (black in every codeword) reading dark.
  const det::LeakModel& mm = dec_.model(p.id, p.face_alpha);
  double pw = 0, pk = 0;
  for (int i = 0; i < MarkSpec::kRings; ++i) (c[i] ? pk : pw) += mm.pred[i];
  pw /= std::max(1, nw);
  pk /= std::max(1, nk);
  const bool blurred_ok = w >= 0.2 && w - k >= 0.6 && w - k >= 0.9 * (pw - pk) && v[0] <= 0 && v[MarkSpec::kRings - 1] <= 0;
  if (debug_) say("levels white %.2f black %.2f (model %.2f %.2f)", w, k, pw, pk);
  if ((w < 0.3 || w - k < 0.9) && !blurred_ok && !p.far_tight) return Rejection::WhiteLevels;
  // Neutral: a striped box or poster has coloured 'white' stripes (kMaxWhiteChroma; it
  // assumes a white-balanced camera).
  bool white[MarkSpec::kRings];
  for (int i = 0; i < MarkSpec::kRings; ++i) white[i] = !c[i];
  const double wc = white_chroma(p, white);
  if (debug_) say("white chroma %.3f", wc);
  if (wc > kMaxWhiteChroma) return Rejection::ColouredWhite;
  // Both halves of the face must agree on their own.
  double vh[MarkSpec::kRings], mh, rh2;
  if (read_rings(0.0, 1.0, vh, 0, p.ncol / 2) > 0 && dec_.decode(vh, &mh, &rh2) != p.id) return Rejection::LeftHalfDisagrees;
  if (read_rings(0.0, 1.0, vh, p.ncol / 2, p.ncol) > 0 && dec_.decode(vh, &mh, &rh2) != p.id) return Rejection::RightHalfDisagrees;
  return std::nullopt;
}

// The ID is decided; the largest contrast is not the best registration for a codeword
// with long runs of one colour. The decoded codeword picks the registration of the grid
// it fits best (maximum likelihood, given the ID), if the face decodes to the same ID
// there. Only the geometry uses it.
void MarkDetector::Impl::codeword_registration(Pass& p) {
  int g_ml = p.g_best;
  double r_ml = dec_.code_rms(p.grid_v[p.g_best], p.id);
  for (int g = 0; g < p.ng; ++g) {
    if (g == p.g_best) continue;
    const double rg = dec_.code_rms(p.grid_v[g], p.id);
    if (rg < r_ml - 1e-9) {
      r_ml = rg;
      g_ml = g;
    }
  }
  double m2 = 0, rms2 = 0;
  int alpha2 = 0;
  if (g_ml != p.g_best && dec_.decode(p.grid_v[g_ml], &m2, &rms2, &alpha2) == p.id) {
    p.face_alpha = alpha2;
    // Relative to the registration folded in: scale sc2 / sc1, shift (sh2 - sh1) / sc1.
    fold_registration(p, (p.grid_sh[g_ml] - p.best_shift) / p.best_scale, p.grid_sc[g_ml] / p.best_scale);
    p.best_shift = p.grid_sh[g_ml];
    p.best_scale = p.grid_sc[g_ml];
    std::copy(p.grid_v[g_ml], p.grid_v[g_ml] + MarkSpec::kRings, p.v);
  }
}

// Per-column levels from the decoded codeword's model: the threshold halfway between the
// modelled white and black, not between the extremes of the (blurred) samples; then how
// many outer columns on each side show the codeword.
void MarkDetector::Impl::column_levels(Pass& p) {
  const double r0 = spec.rings_top(), rh = spec.ring;
  const det::LeakModel& mdl = dec_.model(p.id, p.face_alpha);
  for (int c = 0; c < p.ncol; ++c) {
    Column& col = cols[c];
    if (!col.valid) continue;
    const double half = 0.5 * (col.hi - col.lo);
    double vv[MarkSpec::kRings], sv = 0, svp = 0;
    bool ok = true;
    for (int k = 0; k < MarkSpec::kRings && ok; ++k) {
      const double L = lum_at(col, r0 + (k + 0.5) * rh);
      ok = !std::isnan(L);
      vv[k] = (L - col.thr) / half;
      sv += vv[k];
      svp += vv[k] * mdl.pred[k];
    }
    if (!ok) continue;
    const double n = MarkSpec::kRings;
    const double g = (n * svp - mdl.sp * sv) * mdl.inv_den;
    const double o = (sv - g * mdl.sp) / n;
    if (!(g > 0.2)) continue;
    double e2 = 0;
    for (int k = 0; k < MarkSpec::kRings; ++k) e2 += (vv[k] - g * mdl.pred[k] - o) * (vv[k] - g * mdl.pred[k] - o);
    col.fit_rms = std::sqrt(e2 / n) / g;
    col.thr += half * o;
    col.hi = col.thr + half * g;
    col.lo = col.thr - half * g;
  }
  // The outer columns on both sides must show this codeword too, or the limb (and the
  // bearing) is not sound. A pass on the seed's centre (no colour limbs) or on an
  // unverified second pass's limb is not rejected here but decided on its luma limbs.
  for (int c = 0; c < p.ncol; ++c) {
    const Column& col = cols[c];
    const int side = col.psi <= -0.6 * p.psi_max ? 0 : col.psi >= 0.6 * p.psi_max ? 1 : -1;
    if (side < 0) continue;
    ++p.outer_n[side];
    p.outer_good[side] += col.valid && col.fit_rms < 0.3;
  }
  if (debug_)
    say("outer columns fit: %d/%d left, %d/%d right", p.outer_good[0], p.outer_n[0], p.outer_good[1], p.outer_n[1]);
  if ((p.forced && !p.limbs_verified) || p.no_limbs) p.outer_unsound = p.outer_missed(0) || p.outer_missed(1);
}

std::optional<Rejection> MarkDetector::Impl::ring_code(Pass& p) {
  if (auto why = ring_levels(p)) return why;
  if (auto why = register_rings(p)) return why;
  const bool far = p.height_px * spec.ring < kFarRingPx;
  // A frame ring (black in every codeword) that reads white: the rings lie half a ring or
  // more off, where a codeword one ring off can fit: the far search decides.
  const bool frame_white = std::max(p.v[0], p.v[MarkSpec::kRings - 1]) > kFrameWhite;
  if ((p.id < 0 || p.margin < cfg.min_id_margin || p.rms > cfg.max_id_rms || frame_white) && far)
    if (auto why = far_registration(p)) return why;
  if (debug_) {
    std::string line = format("decode id=%d margin=%.3f rms=%.3f shift=%.2f scale=%.3f v:", p.id, p.margin, p.rms,
                              p.best_shift, p.best_scale);
    for (double x : p.v) line += format(" %.2f", x);
    say_line(line);
  }
  if (far && spec.coarse_zone == 0) {
    if (auto why = check_far_read(p)) return why;
  } else if (p.id < 0 || p.margin < cfg.min_id_margin || p.rms > cfg.max_id_rms) {
    return Rejection::CodeUnread;
  }
  if (auto why = check_levels(p)) return why;
  if (!p.far_folded) codeword_registration(p);
  column_levels(p);
  return std::nullopt;
}

}  // namespace formation
