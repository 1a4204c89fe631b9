// Seeds (docs/mark.md, "Seeds"): candidates from the colour blobs, in three passes
// (MarkDetector::Impl::kSeedPasses): pairs of zones, lone zones, and zones merged with
// backgrounds of their colours. Each seed is measured (measure_candidate) at once.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <vector>

#include "detector/impl.hpp"

namespace formation {
using namespace det;

bool MarkDetector::Impl::covered(double x, double y) const {
  for (const Detection& d : cand)
    if (x >= d.box.x && x <= d.box.x + d.box.width && y >= d.box.y && y <= d.box.y + d.box.height) return true;
  return false;
}

// The first colour run in column u (3 px averaged, at least the plateau chroma),
// scanning rows from `from` to `to` (either way): *row is where it starts, or for red
// (scanning up) the row below its lowest one, the zone's bottom edge.
bool MarkDetector::Impl::partner_run(int u, int from, int to, bool red, int* row) const {
  const float min_plateau = plateau_chroma();
  if (u < 1 || u > img->cols - 2) return false;
  from = std::clamp(from, 0, img->rows - 1);
  to = std::clamp(to, 0, img->rows - 1);
  const int step = to < from ? -1 : 1;
  for (int v = from; v != to + step; v += step) {
    const uint8_t* p = img->ptr<uint8_t>(v) + 3 * (u - 1);
    int c = 0;
    for (int k = 0; k < 3; ++k, p += 3) c += red ? red_chroma(p) : blue_chroma(p);
    if (c >= 3 * min_plateau) {
      *row = red ? v + 1 : v;
      return true;
    }
  }
  return false;
}

// Whether column u's luma between rows v0 and v1 alternates like rings: a contrast of 25
// grey levels or more (as a column needs) and 4 or more crossings of its middle level
// (guard -> start ring ... stop ring -> guard makes at least 4 for every codeword).
bool MarkDetector::Impl::rings_between(int u, int v0, int v1) const {
  float L[512];
  const int n = std::min(512, v1 - v0 + 1);
  if (n < 8 || u < 1 || u > img->cols - 2 || v0 < 0 || v0 + n > img->rows) return false;
  float lo = 1e9f, hi = -1e9f;
  for (int i = 0; i < n; ++i) {
    const uint8_t* p = img->ptr<uint8_t>(v0 + i) + 3 * (u - 1);
    float y = 0;
    for (int k = 0; k < 3; ++k, p += 3) y += luma_of(p);
    L[i] = y / 3;
    lo = std::min(lo, L[i]);
    hi = std::max(hi, L[i]);
  }
  if (hi - lo < 25) return false;
  const float mid = 0.5f * (lo + hi), hyst = 0.1f * (hi - lo);
  int crossings = 0, state = 0;
  for (int i = 0; i < n; ++i) {
    const int now = L[i] > mid + hyst ? 1 : L[i] < mid - hyst ? -1 : state;
    if (state != 0 && now != state) ++crossings;
    state = now;
  }
  return crossings >= 4;
}

// A lone zone Z (the top one, or the bottom one) whose expected partner height h comes
// from its width: the other zone where a colour run in Z's central column starts (blue,
// below a top zone) or ends (red, above a bottom zone), if that makes the mark
// kLoneNarrow-kLoneTaller times as tall as h says, the run spans a quarter width either
// side and the rows between alternate like rings. True when that candidate measured.
bool MarkDetector::Impl::partner_from_run(const Blob& Z, bool top_zone, double h) {
  const MarkSpec& s = spec;
  const int dir = top_zone ? 1 : -1;  // from Z towards its partner, in rows
  const int u = static_cast<int>(std::lround(Z.cx));
  const int from = top_zone ? Z.y1 + 1 : Z.y0 - 1;
  const int to = top_zone ? static_cast<int>(Z.y0 + kLoneTaller * h) + 1 : static_cast<int>(Z.y1 - kLoneTaller * h) - 1;
  int e = -1;
  if (!partner_run(u, from, to, !top_zone, &e)) return false;
  const double h2 = top_zone ? (e - Z.y1) / (1.0 - s.top_colour - s.bottom_colour) : (Z.y1 - e) / (1.0 - s.top_colour);
  if (!(h2 >= kLoneNarrow * h && h2 <= kLoneTaller * h)) return false;
  const int q = static_cast<int>(0.25 * h2 / height_per_width());
  for (const int uq : {u - q, u + q}) {
    int eq = -1;
    if (!partner_run(uq, e - 2 * dir, e + 3 * dir, !top_zone, &eq) || std::abs(eq - e) > 2) return false;
  }
  if (!(top_zone ? rings_between(u, Z.y1, e) : rings_between(u, e, Z.y0))) return false;
  Blob P = Z;
  if (top_zone) {
    P.y0 = e;
    P.y1 = static_cast<int>(e + s.bottom_colour * h2) + 1;
  } else {
    P.y1 = e;
    P.y0 = static_cast<int>(e - s.top_colour * h2);
  }
  P.cy = 0.5 * (P.y0 + P.y1);
  if (debug_) say("lone %s: partner run at %d, %.2f times the width's height", top_zone ? "top" : "bottom", e, h2 / h);
  if (top_zone ? P.y1 > img->rows : P.y0 < 0) return false;
  Detection det;
  if (!(top_zone ? measure_candidate(Z, P, det) : measure_candidate(P, Z, det))) return false;
  cand.push_back(det);
  return true;
}

// Seed pass 1: every top zone with every bottom zone below it whose size and place fit a
// mark; a top zone that pairs with none is seeded alone (its partner from a colour run
// in its central column, else placed where its width says).
void MarkDetector::Impl::seed_pairs() {
  const MarkSpec& s = spec;
  const double centre_gap = 1.0 - 0.5 * s.top_colour - 0.5 * s.bottom_colour;
  const double h_per_w = height_per_width();
  used_bottom.assign(bottoms.size(), 0);
  pair_measured.assign(tops.size() * bottoms.size(), 0);
  for (size_t ti = 0; ti < tops.size(); ++ti) {
    const Blob& T = tops[ti];
    const int tw = T.x1 - T.x0;
    bool paired = false;
    for (size_t j = 0; j < bottoms.size(); ++j) {
      const Blob& B = bottoms[j];
      if (B.cy <= T.cy) continue;
      const int bw = B.x1 - B.x0;
      const double h_est = (B.cy - T.cy) / centre_gap;  // [px] mark height
      if (h_est < cfg.min_height_px) continue;
      if (std::abs(B.cx - T.cx) > 0.35 * std::max(tw, bw)) continue;
      if (tw > 1.6 * bw + 4 || bw > 1.6 * tw + 4) continue;
      const double th = T.y1 - T.y0, bh = B.y1 - B.y0;
      if (th > 2.0 * s.top_colour * h_est + 3 || bh > 2.0 * s.bottom_colour * h_est + 3) continue;
      // Width vs height: 2r/H times the height, loosely (perspective, limb shading).
      const double w_exp = h_est * 2.0 * s.radius_m / s.height_m;
      const double w = 0.5 * (tw + bw);
      if (w < 0.45 * w_exp - 3 || w > 1.6 * w_exp + 4) continue;
      // A pairing that fails leaves both zones free for the lone-zone seeds below: a zone
      // whose partner merged with the background often pairs with clutter first.
      Detection det;
      pair_measured[ti * bottoms.size() + j] = 1;
      if (measure_candidate(T, B, det)) {
        cand.push_back(det);
        paired = true;
        used_bottom[j] = 1;
      }
    }
    // A lone top zone (its bottom zone merged with a background of the same colour, or
    // too dim for the blobs): a bottom zone where a blue run in the central column puts
    // it (if that makes the mark taller than its blob's width says), else where the width
    // says it should be.
    if (!paired && tw >= 8 && (T.y1 - T.y0) * 3 <= tw && !covered(T.cx, T.cy)) {
      const double h = tw * h_per_w;
      if (partner_from_run(T, true, h)) continue;
      Blob B = T;
      B.y1 = static_cast<int>(T.y0 + h);
      B.y0 = static_cast<int>(B.y1 - s.bottom_colour * h);
      B.cy = 0.5 * (B.y0 + B.y1);
      Detection det;
      if (measure_candidate(T, B, det)) cand.push_back(det);
    }
  }
}

// Seed pass 2: a bottom zone no pair used, seeded alone as a lone top zone is.
void MarkDetector::Impl::seed_lone_bottoms() {
  const MarkSpec& s = spec;
  const double h_per_w = height_per_width();
  for (size_t j = 0; j < bottoms.size(); ++j) {
    const Blob& B = bottoms[j];
    const int bw = B.x1 - B.x0;
    if (used_bottom[j] || bw < 8 || (B.y1 - B.y0) * 3 > bw || covered(B.cx, B.cy)) continue;
    const double h = bw * h_per_w;
    if (partner_from_run(B, false, h)) continue;  // as for a lone top zone
    Blob T = B;
    T.y0 = static_cast<int>(B.y1 - h);
    T.y1 = static_cast<int>(T.y0 + s.top_colour * h) + 1;
    T.cy = 0.5 * (T.y0 + T.y1);
    if (T.y0 < 0) continue;
    Detection det;
    if (measure_candidate(T, B, det)) cand.push_back(det);
  }
}

// Seed pass 3:
// Zones merged on both sides (the red zone with a red box behind, the blue one with a
// blue floor; or with the zones of the next robot in the image): the blobs' shapes
// pass no test above, but the mark is where a top and a bottom blob overlap in x. Each
// stretch of such an overlap that no detection covers yet is a seed, its height the
// one its width implies, at each of the lowest red-run ends in its central column.
void MarkDetector::Impl::seed_merged_zones() {
  const MarkSpec& s = spec;
  const double h_per_w = height_per_width();
  const float min_plateau = plateau_chroma();
  merged_seed_ = true;
  // Seeds already tried: the same top blob over several bottom blobs (a striped box
  // is one blue blob per stripe) gives the same overlap and red-run end again.
  int tried[kMergedSeeds + kRestSeeds][3], ntried = 0, nrest = 0;
  auto seeds_left = [&]() { return ntried - nrest < kMergedSeeds; };
  // Red-run ends (red -> not red going down) in column u over T's rows, lowest first,
  // up to 3. A run counts when it has a sample as saturated as print (kPrintSaturation):
  // white print under coloured light reaches the plateau chroma, and each white ring
  // ended a run (a 1.52 m mark on an orange wall had its red zone's edge sixth, past the
  // three tried).
  auto red_run_ends = [&](const Blob& T, int u, int* ends) {
    int ne = 0;
    const int ya = std::max(1, T.y0), yb = std::min(img->rows - 2, T.y1 + 1);
    int run_end = -1;
    bool run_print = false;
    for (int v = yb; v >= ya - 1 && ne < 3; --v) {
      const uint8_t* px = img->ptr<uint8_t>(v) + 3 * u;
      const int c = v >= ya ? red_chroma(px) : 0;
      if (c >= min_plateau) {
        if (run_end < 0) run_end = v + 1, run_print = false;
        run_print = run_print || c >= kPrintSaturation * luma_of(px);
        continue;
      }
      if (run_end >= 0 && run_print) ends[ne++] = run_end;
      run_end = -1;
    }
    return ne;
  };
  // One seed: the stretch [x0, x1] of blobs T and B, its red zone ending at row `end`,
  // height h. kSeedFound: measured and kept; kSeedStop: a detection already covers it,
  // or no seeds are left; kSeedNext: outside the image, tried before, or failed. A rest
  // seed (what a mark found in the stretch leaves free) draws on its own budget: a rest
  // that held no mark once took the last seed of a 2.47 m mark merged with a wall.
  enum { kSeedNext, kSeedFound, kSeedStop };
  auto merged_seed = [&](const Blob& T, const Blob& B, int x0, int x1, int end, double h, bool rest) {
    if (rest ? nrest >= kRestSeeds : !seeds_left()) return kSeedStop;
    Blob Tm = T, Bm = B;
    Tm.x0 = Bm.x0 = x0;
    Tm.x1 = Bm.x1 = x1;
    Tm.cx = Bm.cx = 0.5 * (x0 + x1);
    Tm.y1 = end;
    Tm.y0 = static_cast<int>(end - s.top_colour * h);
    Bm.y1 = static_cast<int>(Tm.y0 + h);
    Bm.y0 = static_cast<int>(Bm.y1 - s.bottom_colour * h);
    if (Tm.y0 < 0 || Bm.y1 > img->rows) return kSeedNext;
    Tm.cy = 0.5 * (Tm.y0 + Tm.y1);
    Bm.cy = 0.5 * (Bm.y0 + Bm.y1);
    if (covered(Tm.cx, 0.5 * (Tm.cy + Bm.cy))) return kSeedStop;
    for (int q = 0; q < ntried; ++q)
      if (std::abs(tried[q][0] - x0) <= 2 && std::abs(tried[q][1] - x1) <= 2 && std::abs(tried[q][2] - end) <= 2) return kSeedNext;
    tried[ntried][0] = x0, tried[ntried][1] = x1, tried[ntried][2] = end;
    ++ntried;
    nrest += rest;
    Detection det;
    if (!measure(Tm, Bm, det)) return kSeedNext;
    cand.push_back(det);
    return kSeedFound;
  };
  // Seeds the part of the stretch of blobs T and B that existing detections leave free
  // (trimmed on either side; [*x0, *x1]) at its central column's red-run ends, with the
  // height its width implies. kSeedStop too when that part is too narrow or too low.
  auto seed_stretch = [&](const Blob& T, const Blob& B, bool rest, int* x0, int* x1) -> int {
    *x0 = std::max(T.x0, B.x0), *x1 = std::min(T.x1, B.x1);
    for (const Detection& d : cand) {
      const int d0 = d.box.x, d1 = d.box.x + d.box.width;
      if (d1 <= *x0 || d0 >= *x1) continue;
      if (d0 - *x0 >= *x1 - d1) *x1 = std::min(*x1, d0);
      else *x0 = std::max(*x0, d1);
    }
    const int uc = (*x0 + *x1) / 2;
    const double h = (*x1 - *x0) * h_per_w;
    if (*x1 - *x0 < 8 || h < cfg.min_height_px || uc < 2 || uc > img->cols - 3) return kSeedStop;
    int ends[3];
    const int ne = red_run_ends(T, uc, ends);
    int got = kSeedNext;
    for (int e = 0; e < ne && got == kSeedNext; ++e) got = merged_seed(T, B, *x0, *x1, ends[e], h, rest);
    return got;
  };
  for (size_t ti = 0; ti < tops.size(); ++ti) {
    const Blob& T = tops[ti];
    for (size_t j = 0; j < bottoms.size(); ++j) {
      const Blob& B = bottoms[j];
      if (!seeds_left()) break;
      if (pair_measured[ti * bottoms.size() + j]) continue;  // a regular pair, measured above
      if (std::min(T.x1, B.x1) - std::max(T.x0, B.x0) < 8 || B.y1 <= T.y0 + 8) continue;
      int x0, x1;
      const int got = seed_stretch(T, B, false, &x0, &x1);
      if (got == kSeedFound) {
        // Two robots side by side make one stretch (their zones merged, and with a red
        // box behind both), whose seed finds one of them (a 2.06 m mark beside a 1.52 m
        // one, four frames of one scene): what that mark leaves free seeds once more.
        seed_stretch(T, B, true, &x0, &x1);
        continue;
      }
      if (got == kSeedStop || !seeds_left()) continue;
      const int w = x1 - x0;
      // A zone merged sideways with a box of its colour as well (a 1.67 m mark's blue
      // zone with a blue stripe of the box beside it): the stretch is both, and the
      // height its width implies is the two together. The blue blob's top row jumps
      // where the mark ends (8 px there), so each piece of the stretch between jumps
      // of over 2 px, 8 px wide or more, seeds once more: at the first red-run end of
      // its central column that lies, from the piece's top row, the height its width
      // implies to 20 %, with that height.
      std::vector<int> top_row(w + 1, -1);
      for (int u = x0; u <= x1; ++u)
        for (int v = std::max(0, B.y0); v <= std::min(img->rows - 1, B.y1); ++v)
          if (blue_chroma(img->ptr<uint8_t>(v) + 3 * u) >= min_plateau) {
            top_row[u - x0] = v;
            break;
          }
      for (int p0 = 0; p0 <= w && seeds_left();) {
        int p1 = p0;
        if (top_row[p0] >= 0)
          while (p1 < w && top_row[p1 + 1] >= 0 && std::abs(top_row[p1 + 1] - top_row[p1]) <= 2) ++p1;
        const int pw = p1 - p0, q0 = p0;
        p0 = p1 + 1;
        if (top_row[q0] < 0 || pw < 8 || pw >= w - 4) continue;  // no blue, too narrow, or the whole stretch
        const int pu = x0 + (q0 + p1) / 2, t_row = top_row[(q0 + p1) / 2];
        const double hw = pw * h_per_w;
        int pends[3];
        const int pne = red_run_ends(T, pu, pends);
        for (int e = 0; e < pne; ++e) {
          const double hv = (t_row - pends[e]) / (1.0 - s.top_colour - s.bottom_colour);
          if (!(hv >= 0.8 * hw && hv <= 1.25 * hw) || hv < cfg.min_height_px) continue;
          merged_seed(T, B, x0 + q0, x0 + p1, pends[e], hv, false);
          break;
        }
      }
    }
  }
  merged_seed_ = false;
}

}  // namespace formation
