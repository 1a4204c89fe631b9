// Vertical extent (docs/mark.md, "Extent"): along the seed's central pixel column, the
// inner edges of both colour zones (top colour -> guard, guard -> bottom colour), which
// do not depend on the ID. A zone merged with a brighter background of its colour is
// told by its plateau: the run of samples past the first half crossing that is flat and
// as saturated as print.
#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "detector/impl.hpp"

namespace formation {
using namespace det;

// The zones' inner edges as one fit of the mark's layout to the seed's column profiles:
// the red and blue chroma averaged over the central part of the zones' width, and every
// (red edge, blue edge) pair the seed allows scored by the lesser of the two zones'
// contrasts against the rows between them (both zones must be there). The contrasts are
// tested against the profiles' own noise, so a dim mark counts as much as a bright one.
std::optional<Rejection> MarkDetector::Impl::zone_edges_fit(const Blob& T, const Blob& B, ZoneEdges& e) const {
  const MarkSpec& s = spec;
  const int W = img->cols, Hh = img->rows;
  const double h_seed = B.y1 - T.y0;
  const int uc = static_cast<int>(std::lround(0.5 * (T.cx + B.cx)));
  if (uc < 2 || uc > W - 3) return Rejection::SeedAtBorder;
  const double Yr = s.top_colour, Yb = 1.0 - s.bottom_colour;
  // Heights the seed allows: from its zones' distance and from its widest zone's width
  // (a dim zone's blob is narrower than its mark: up to kLoneTaller times).
  const int wz = std::max(2, std::min(T.x1 - T.x0, B.x1 - B.x0));
  const double h_w = std::max(T.x1 - T.x0, B.x1 - B.x0) * height_per_width();
  const double H_lo = std::max(cfg.min_height_px * 0.8, kExtentHeightLo * std::min(h_seed, h_w));
  const double H_hi = std::max(kExtentHeightHi * h_seed, kLoneTaller * h_w);
  if (H_hi < H_lo) return Rejection::TooSmall;  // every height the seed allows is under the least
  const int v_from = std::max(1, static_cast<int>(T.y0 - Yr * H_hi) - 2);
  const int v_to = std::min(Hh - 2, static_cast<int>(T.y1 + H_hi) + 2);
  if (v_to - v_from < 8) return Rejection::SeedTooShort;
  const int nv = std::min(kExtentRows, v_to - v_from + 1);
  const int hw = std::clamp(static_cast<int>(kExtentColumnShare * wz), 1, std::min(uc - 1, W - 2 - uc));
  // Prefix sums of the profiles: P[i] is the sum over rows [0, i).
  double PR[kExtentRows + 1], PB[kExtentRows + 1];
  float rs[kExtentRows], bs[kExtentRows];
  PR[0] = PB[0] = 0;
  const float inv = 1.0f / (2 * hw + 1);
  for (int i = 0; i < nv; ++i) {
    const uint8_t* p = img->ptr<uint8_t>(v_from + i) + 3 * (uc - hw);
    int ra = 0, ba = 0;
    for (int k = 0; k < 2 * hw + 1; ++k, p += 3) {
      // The zones' colour as the masks define it (zones.cpp), less their chroma floor,
      // which the noise test below replaces: only saturated pixels count (chroma at least
      // half the maximum), so tinted walls, beige stripes and white under coloured light
      // add nothing.
      const int mx = std::max({p[0], p[1], p[2]}), mn = std::min({p[0], p[1], p[2]});
      if (2 * (mx - mn) >= mx) {
        ra += red_chroma(p);
        ba += blue_chroma(p);
      }
    }
    rs[i] = ra * inv;
    bs[i] = ba * inv;
    PR[i + 1] = PR[i] + rs[i];
    PB[i + 1] = PB[i] + bs[i];
  }
  auto mean = [](const double* P, int a, int b) { return (P[b] - P[a]) / (b - a); };  // rows [a, b)
  // Noise of one row of a profile: the robust spread of its row-to-row steps.
  auto noise = [&](const float* x) {
    float d[kExtentRows];
    int n = 0;
    for (int i = 1; i < nv; ++i) d[n++] = std::abs(x[i] - x[i - 1]);
    std::nth_element(d, d + n / 2, d + n);
    return std::max(0.5f, 1.4826f * d[n / 2] / 1.41421356f);
  };
  struct Fit { double score = -1e9, cr = 0, cb = 0; int i_rb = -1, i_bt = -1; };
  // One hypothesis: the red zone ends above row i_rb, the blue one starts at row i_bt.
  auto score = [&](int i_rb, int i_bt, Fit& f) {
    const double H = (i_bt - i_rb) / (Yb - Yr);
    const int g = 1 + static_cast<int>(kExtentEdgeShare * H);
    const int r0 = static_cast<int>(std::lround(i_rb - Yr * H)) + g, r1 = i_rb - g;
    const int b0 = i_bt + g, b1 = static_cast<int>(std::lround(i_bt + (1.0 - Yb) * H)) - g;
    const int n0 = i_rb + g, n1 = i_bt - g;
    if (r0 < 0 || b1 > nv || r1 <= r0 || b1 <= b0 || n1 <= n0) return;
    const double cr = mean(PR, r0, r1) - mean(PR, n0, n1), cb = mean(PB, b0, b1) - mean(PB, n0, n1);
    const double sc = std::min(cr, cb);
    if (sc > f.score) f = {sc, cr, cb, i_rb, i_bt};
  };
  // The red edge near the top zone's bottom, the heights the seed allows.
  const int i_lo = std::max(1, static_cast<int>(T.y0 - v_from)), i_hi = std::min(nv - 2, static_cast<int>(T.y1 + 0.12 * h_seed) + 2 - v_from);
  const int step = std::max(1, static_cast<int>(H_hi / 80));
  Fit best;
  for (int i_rb = i_lo; i_rb <= i_hi; i_rb += step)
    for (int i_bt = i_rb + static_cast<int>((Yb - Yr) * H_lo); i_bt <= std::min(nv - 2, i_rb + static_cast<int>((Yb - Yr) * H_hi)); i_bt += step)
      score(i_rb, i_bt, best);
  if (best.i_rb < 0) return Rejection::NoBottomZone;
  if (step > 1) {
    const Fit coarse = best;
    for (int i_rb = coarse.i_rb - step + 1; i_rb < coarse.i_rb + step; ++i_rb)
      for (int i_bt = coarse.i_bt - step + 1; i_bt < coarse.i_bt + step; ++i_bt) score(i_rb, i_bt, best);
  }
  // Both contrasts must stand out of the profiles' noise: a z-test on the difference of a
  // zone's mean and the inner rows' mean, each row's noise from the profile itself.
  const double H = (best.i_bt - best.i_rb) / (Yb - Yr);
  const double rows_r = std::max(1.0, s.top_colour * H), rows_b = std::max(1.0, s.bottom_colour * H);
  const double rows_in = std::max(1.0, (Yb - Yr) * H);
  const double se_r = noise(rs) * std::sqrt(1.0 / rows_r + 1.0 / rows_in);
  const double se_b = noise(bs) * std::sqrt(1.0 / rows_b + 1.0 / rows_in);
  if (debug_)
    say("extent fit: red %.1f blue %.1f (standard errors %.2f %.2f) rows %d %d", best.cr, best.cb, se_r, se_b,
        best.i_rb + v_from, best.i_bt + v_from);
  if (best.cr < kExtentZ * se_r || best.cr < kExtentMinContrast) return Rejection::NoTopZone;
  if (best.cb < kExtentZ * se_b || best.cb < kExtentMinContrast) return Rejection::NoBottomZone;
  // Sub-pixel edges: the half level between each zone and the rows between, crossed
  // nearest the fit's row.
  const double Hb = H;
  const int g = 1 + static_cast<int>(kExtentEdgeShare * Hb);
  const double in_r = mean(PR, best.i_rb + g, best.i_bt - g), in_b = mean(PB, best.i_rb + g, best.i_bt - g);
  const double zr = mean(PR, std::max(0, static_cast<int>(std::lround(best.i_rb - Yr * Hb)) + g), best.i_rb - g);
  const double zb = mean(PB, best.i_bt + g, std::min(nv, static_cast<int>(std::lround(best.i_bt + (1.0 - Yb) * Hb)) - g));
  // The crossing of `level` nearest row i0 between rows lo and hi: going down from the
  // zone above (dir +1) or up from the zone below (dir -1), at row centres i + 0.5.
  auto crossing = [&](const float* x, int i0, int lo, int hi, double level, int dir) {
    double bestv = -1, bestd = 1e9;
    for (int i = std::max(1, lo); i <= std::min(nv - 1, hi); ++i) {
      const double a = x[i - 1] - level, b = x[i] - level;
      if (!(dir > 0 ? (a >= 0 && b < 0) : (a < 0 && b >= 0))) continue;
      const double v = (i - 1) + a / (a - b) + 0.5;
      if (std::abs(v - i0) < bestd) bestd = std::abs(v - i0), bestv = v;
    }
    return bestv;
  };
  // From the middle of each zone to the middle of the guard and the ring next to it.
  const int zone_half = static_cast<int>(0.5 * s.top_colour * Hb) + 1, inner_reach = static_cast<int>(0.06 * Hb) + 2;
  const double v_rb = crossing(rs, best.i_rb, best.i_rb - zone_half, best.i_rb + inner_reach, 0.5 * (zr + in_r), +1);
  const double v_bt = crossing(bs, best.i_bt, best.i_bt - inner_reach, best.i_bt + zone_half, 0.5 * (zb + in_b), -1);
  if (v_rb < 0) return Rejection::NoTopEdge;
  if (v_bt < 0) return Rejection::NoBottomEdge;
  e.uc = uc;
  e.v_rb = v_rb - 0.5 + v_from;
  e.v_bt = v_bt - 0.5 + v_from;
  e.contrast_top = best.cr;
  e.contrast_bottom = best.cb;
  return std::nullopt;
}

std::optional<Rejection> MarkDetector::Impl::zone_edges(const Blob& T, const Blob& B, ZoneEdges& e) const {
  const MarkSpec& s = spec;
  const double r = s.radius_m, Hm = s.height_m;
  const int W = img->cols, Hh = img->rows;
  const double h_seed = B.y1 - T.y0;
  const int uc = static_cast<int>(std::lround(0.5 * (T.cx + B.cx)));
  if (uc < 2 || uc > W - 3) return Rejection::SeedAtBorder;
  const int v_from = std::max(1, static_cast<int>(T.y0 - 0.25 * h_seed) - 2);
  const int v_to = std::min(Hh - 2, static_cast<int>(T.y0 + 1.35 * h_seed) + 2);
  if (v_to - v_from < 8) return Rejection::SeedTooShort;
  float rs[4096], bs[4096], ls[4096];
  const int nv = std::min(4096, v_to - v_from + 1);
  for (int i = 0; i < nv; ++i) {
    const uint8_t* p = img->ptr<uint8_t>(v_from + i) + 3 * (uc - 1);
    float ra = 0, ba = 0, la = 0;
    for (int k = 0; k < 3; ++k, p += 3) {
      ra += red_chroma(p);
      ba += blue_chroma(p);
      la += luma_of(p);
    }
    rs[i] = ra / 3;
    bs[i] = ba / 3;
    ls[i] = la / 3;
  }
  // A colour plateau: at least the dominance share of the minimum chroma.
  const float min_plateau = static_cast<float>(cfg.min_dominance * cfg.min_chroma);
  // The maximum of one run of plateau samples in [i0, i1]: the last run (lowest) or the
  // first. The mark's red zone is the lowest red above its rings, and its blue the
  // highest below them: a zone that merged with a background of its colour (or of
  // orange, which is red too) brings other runs into the seed's rows.
  // A run counts when its peak is at least half the window's: JPEG's chroma leaves weak
  // blips of colour in the black print.
  auto plateau_run = [&](const float* x, int i0, int i1, bool last, float* peak) {
    float top = 0;
    for (int i = i0; i <= i1; ++i) top = std::max(top, x[i]);
    const float lim = std::max(min_plateau, 0.5f * top);
    int best = -1, cur = -1;
    float pk = 0;
    for (int i = i0; i <= i1 + 1; ++i) {
      if (i <= i1 && x[i] >= lim) {
        if (cur < 0 || x[i] > x[cur]) cur = i;
        continue;
      }
      if (cur < 0) continue;  // end of a run
      best = cur;
      pk = x[cur];
      cur = -1;
      if (!last) break;
    }
    *peak = pk;
    return best;
  };
  float pr = 0;
  const int red_pad = static_cast<int>(0.06 * h_seed) + 1;
  const int ir = plateau_run(rs, std::max(0, T.y0 - red_pad - v_from), std::min(nv - 1, T.y1 + red_pad - v_from), true, &pr);
  if (ir < 0) return Rejection::NoTopZone;
  // The half crossing from a zone's peak towards the rings (dir +1: down from the red
  // peak, -1: up from the blue one), in samples; -1: none before `stop`.
  // A zone merged with a brighter background of its colour (a light blue box right below
  // the mark, a red one behind it): the run's peak is the background's, its half level
  // falls where background meets zone, and the zone's own plateau lies past it (a 1.21 m
  // mark's blue top 7 px low, its code unreadable). The samples right past that
  // crossing that read a quarter of the peak or more, as saturated as print
  // (kPrintSaturation: white print under coloured light is not), are the zone when
  // their median is a zone's chroma (cfg.min_chroma) and 4 of them or more, and half the
  // zone's thickness, lie within 25 % of it: a plateau, where the black print next to a
  // zone holds up to 3 px of its chroma (JPEG's half resolution and the blur; on a
  // 2.16 m mark 16-20 grey levels against the zone's 60, flat). The edge is then the
  // half crossing of that median. A zone with a background no brighter than itself reads
  // as before.
  auto zone_edge = [&](const float* x, int peak_i, float peak, int dir, int stop, auto&& zone_of) {
    int i = peak_i + dir;
    auto cross = [&](float level) {  // on from i: the crossing before the first sample under half
      for (; i != stop; i += dir)
        if (x[i] < 0.5f * level)
          return dir > 0 ? i - 1 + (x[i - 1] - 0.5 * level) / (x[i - 1] - x[i]) : i + (0.5 * level - x[i]) / (x[i + 1] - x[i]);
      return -1.0;
    };
    const double e = cross(peak);
    if (e < 0) return e;
    float run[256];
    int k = 0;
    for (int q = i; q != stop && k < 256 && x[q] >= 0.25f * peak && x[q] >= kPrintSaturation * ls[q]; q += dir) run[k++] = x[q];
    if (k < 4) return e;
    std::nth_element(run, run + k / 2, run + k);
    const float level = run[k / 2];  // the median: the sample next to the crossing is part of the step
    int flat = 0;  // a plateau, not the chroma JPEG bleeds into the black print next to a zone
    for (int n = 0; n < k; ++n) flat += std::abs(run[n] - level) <= 0.25f * level;
    if (flat < 4 || flat < 0.5 * zone_of(e) || level < cfg.min_chroma) return e;
    const double e2 = cross(level);
    if (debug_) say("zone merged with a brighter background: edge %.2f -> %.2f", e + v_from, e2 + v_from);
    return e2 < 0 ? e : e2;
  };
  // The red zone's thickness: from the seed's height, or from the blue zone's width when
  // that is less (a red zone merged with a red box has a tall seed).
  const double h_from_width = (B.x1 - B.x0) * Hm / (2.0 * r);
  double v_rb = zone_edge(rs, ir, pr, +1, nv, [&](double) { return s.top_colour * std::min(h_seed, h_from_width); });
  // The red zone's top edge is not a reference: a red background continues above the
  // mark often. Only its bottom edge (red -> white guard) is.
  if (v_rb < 0) return Rejection::NoTopEdge;
  // Blue: the first strong blue run below the red, where the layout puts it.
  const double Yr = s.top_colour, Yb = 1.0 - s.bottom_colour;
  const int ib0 = static_cast<int>(v_rb + 0.45 * h_seed), ib1 = std::min(nv - 1, static_cast<int>(v_rb + 1.2 * h_seed) + 1);
  float pb = 0;
  const int ib = plateau_run(bs, std::max(0, ib0), ib1, false, &pb);
  if (ib < 0) return Rejection::NoBottomZone;
  // Its thickness from the red edge to the blue one: the blue blob may have merged with
  // what lies below, the seed's height with it.
  double v_bt = zone_edge(bs, ib, pb, -1, static_cast<int>(v_rb), [&](double e) { return s.bottom_colour / (Yb - Yr) * (e - v_rb); });
  if (v_bt < 0) return Rejection::NoBottomEdge;
  e.uc = uc;
  e.v_rb = v_rb + v_from;
  e.v_bt = v_bt + v_from;
  return std::nullopt;
}

// The extent stage of a pass: the zones' edges, the mark's top and bottom through the
// lens and its height; a first pass whose extent failed before in this frame fails again.
std::optional<Rejection> MarkDetector::Impl::vertical_extent(Pass& p) {
  const MarkSpec& s = spec;
  const Blob &T = p.T, &B = p.B;
  if (debug_)
    say("measure: top [%d,%d]x[%d,%d] bottom [%d,%d]x[%d,%d]%s", T.x0, T.x1, T.y0, T.y1, B.x0, B.x1, B.y0, B.y1,
        p.mapping == Mapping::OwnEdges ? " (own edges)" : "");
  ZoneEdges edges;
  if (const std::optional<Rejection> why = ring_seed_ ? zone_edges_fit(T, B, edges) : zone_edges(T, B, edges)) return why;
  const int uc = edges.uc;
  const double v_rb = edges.v_rb, v_bt = edges.v_bt;
  const double Yr = s.top_colour, Yb = 1.0 - s.bottom_colour;
  double tmp, yn_rb, yn_bt;
  cam.undistort_pixel(uc, v_rb, &tmp, &yn_rb);
  cam.undistort_pixel(uc, v_bt, &tmp, &yn_bt);
  p.uc = uc;
  p.v_rb = v_rb;
  p.contrast_top = edges.contrast_top;
  p.contrast_bottom = edges.contrast_bottom;
  p.v_bt = v_bt;
  p.yn_rb = yn_rb;
  if (!(yn_bt > yn_rb)) return Rejection::EdgesOutOfOrder;
  const double yscale = (yn_bt - yn_rb) / (Yb - Yr);
  const double yn_top = yn_rb - Yr * yscale, yn_bot = yn_rb + (1.0 - Yr) * yscale;
  const double height_px = (yn_bot - yn_top) * cam.fy;
  p.yn_top = yn_top;
  p.yn_bot = yn_bot;
  p.height_px = height_px;
  if (debug_) say("extent uc %d red bottom %.2f blue top %.2f height %.2f px", uc, v_rb, v_bt, height_px);
  if (!p.forced) {
    // The same extent as a candidate that failed: the same failure (and the same retry
    // on the columns' own edges, which finds its own failure here). The edges are equal
    // to rounding: each is its crossing's row plus the window's first row.
    const bool own = p.mapping == Mapping::OwnEdges;
    for (const FailedExtent& f : failed_extents_)
      if (f.uc == uc && std::abs(f.v_rb - v_rb) < 1e-9 && std::abs(f.v_bt - v_bt) < 1e-9 && f.merged == p.merged &&
          f.joint_off == own) {
        far_retry_ = f.far_retry;
        return Rejection::RepeatedExtent;
      }
    p.extent_kept = true;
  }
  if (height_px < cfg.min_height_px || height_px * s.ring < cfg.min_ring_px) return Rejection::TooSmall;
  // The mark's top and bottom rows at the seed's column, through the lens: extrapolating
  // the two edges linearly in distorted pixels put a 0.59 m mark's top 1.7 px above the
  // image (through the lens: 1.8 px inside it) and the border test rejected it.
  double xu, yu, uu;
  cam.undistort_pixel(uc, v_rb, &xu, &yu);
  cam.project_normalized(xu, yn_top, &uu, &p.v_top_px);
  cam.undistort_pixel(uc, v_bt, &xu, &yu);
  cam.project_normalized(xu, yn_bot, &uu, &p.v_bot_px);
  return std::nullopt;
}

}  // namespace formation
