// Identity-mark detector (paper section IV, Fig. 5): colour zones -> candidates ->
// per-column profiles along the cylinder's vertical lines -> ring code, distance,
// bearing, azimuth. The maths is in docs/mark.md; section numbers below refer to it.
#include "formation/detector.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>

#include "detector/impl.hpp"
#include "detector/suppress.hpp"
#include "detector_kernel.hpp"
#include "formation/types.hpp"

namespace formation {
using kernel::bounded_fit_residual;  // detector_kernel.hpp: the codeword fit of both ring models

// Silhouette, columns, code, distance and azimuth of one candidate (sections 3-6).
bool MarkDetector::Impl::measure(const Blob& T, const Blob& B, Detection& det, const double* forced, bool limbs_verified) {
  const MarkSpec& s = spec;
  const double r = s.radius_m, Hm = s.height_m;
  // The extent (section 4) of a first pass, once measured: a failure is kept for the
  // candidates after it (failed_extents_).
  FailedExtent extent{-1, 0.0, 0.0, merged_seed_, joint_off_, false};
  const StageScope scope(*this, Stage::Extent);
  auto reject = [&](Rejection why) {
    ++rejects[why];
    if (extent.uc >= 0 && why != Rejection::RepeatedExtent) {
      extent.far_retry = far_retry_;
      failed_extents_.push_back(extent);
    }
    if (debug_)
      say("reject %s: top [%d,%d]x[%d,%d] bottom [%d,%d]x[%d,%d]%s", to_string(why), T.x0, T.x1, T.y0, T.y1, B.x0,
                   B.x1, B.y0, B.y1, forced ? " (second pass)" : "");
    return false;
  };
  // --- Vertical extent (section 4) along the seed's central pixel column: the inner
  // edges of both colour zones (red -> black, black -> blue) do not depend on the ID. ---
  const int W = img->cols, Hh = img->rows;
  if (debug_)
    say("measure: top [%d,%d]x[%d,%d] bottom [%d,%d]x[%d,%d]%s", T.x0, T.x1, T.y0, T.y1, B.x0, B.x1, B.y0, B.y1,
                 joint_off_ ? " (own edges)" : "");
  ZoneEdges edges;
  if (const std::optional<Rejection> why = zone_edges(T, B, edges)) return reject(*why);
  const int uc = edges.uc;
  double v_rb = edges.v_rb, v_bt = edges.v_bt;
  const float min_plateau = plateau_chroma();
  const double Yr = s.top_colour, Yb = 1.0 - s.bottom_colour;
  double tmp, yn_rb, yn_bt;
  cam.undistort_pixel(uc, v_rb, &tmp, &yn_rb);
  cam.undistort_pixel(uc, v_bt, &tmp, &yn_bt);
  if (!(yn_bt > yn_rb)) return reject(Rejection::EdgesOutOfOrder);
  const double yscale = (yn_bt - yn_rb) / (Yb - Yr);
  const double yn_top = yn_rb - Yr * yscale, yn_bot = yn_rb + (1.0 - Yr) * yscale;
  const double height_px = (yn_bot - yn_top) * cam.fy;
  if (debug_) say("extent uc %d red bottom %.2f blue top %.2f height %.2f px", uc, v_rb, v_bt, height_px);
  if (!forced) {
    // The same extent as a candidate that failed: the same failure (and the same retry
    // on the columns' own edges, which finds its own failure here). The edges are equal
    // to rounding: each is its crossing's row plus the window's first row.
    for (const FailedExtent& f : failed_extents_)
      if (f.uc == uc && std::abs(f.v_rb - v_rb) < 1e-9 && std::abs(f.v_bt - v_bt) < 1e-9 && f.merged == merged_seed_ &&
          f.joint_off == joint_off_) {
        far_retry_ = f.far_retry;
        return reject(Rejection::RepeatedExtent);
      }
    extent.uc = uc;
    extent.v_rb = v_rb;
    extent.v_bt = v_bt;
  }
  if (height_px < cfg.min_height_px || height_px * s.ring < cfg.min_ring_px) return reject(Rejection::TooSmall);
  // The mark's top and bottom rows at the seed's column, through the lens: extrapolating
  // the two edges linearly in distorted pixels put a 0.59 m mark's top 1.7 px above the
  // image (through the lens: 1.8 px inside it) and the border test below rejected it.
  double v_top_px, v_bot_px;
  {
    double xu, yu, uu;
    cam.undistort_pixel(uc, v_rb, &xu, &yu);
    cam.project_normalized(xu, yn_top, &uu, &v_top_px);
    cam.undistort_pixel(uc, v_bt, &xu, &yu);
    cam.project_normalized(xu, yn_bot, &uu, &v_bot_px);
  }

  enter(Stage::Silhouette);
  // --- Silhouette (section 4): limb edges in the rows of both colour zones; the tangent
  // lines are symmetric about the axis direction. ---
  const double w_exp = height_px * 2.0 * r / Hm;
  // Rough geometry for the limb rows: a zone's row at the limb differs from its row at
  // the centre when the camera is above or below it (the rings image as arcs).
  double xc_n, yc_n;
  cam.undistort_pixel(uc, 0.5 * (v_rb + v_bt), &xc_n, &yc_n);
  const double g0 = std::atan(xc_n);
  const double d0 = Hm * cam.fy / height_px / std::cos(g0) + r;
  if (!(d0 > 1.05 * r)) return reject(Rejection::TooSmall);
  const double dl0 = std::asin(r / d0);
  const double zc0 = (d0 - r) * std::cos(g0);
  const double tl0 = std::sqrt(d0 * d0 - r * r);
  double zs[2][2][256];  // [zone][side][row]: limb angle
  int zn[2][2] = {{0, 0}, {0, 0}};
  auto rows_of = [&](double va, double vb, int zone) {
    const bool red = zone == 0;
    int a0 = static_cast<int>(std::ceil(va + 0.6)), b0 = static_cast<int>(std::floor(vb - 0.6));
    if (a0 > b0) a0 = b0 = static_cast<int>(std::lround(0.5 * (va + vb)));
    const bool smooth = vb - va >= 4.5;
    for (int v = std::max(0, a0); v <= std::min(Hh - 1, b0) && zn[zone][0] < 256 && zn[zone][1] < 256; ++v) {
      double xn, yn;
      cam.undistort_pixel(uc, v, &xn, &yn);
      for (int k = 0; k < 2; ++k) {
        const double th = g0 + (k ? dl0 : -dl0);
        const double yl = yn * zc0 / (tl0 * std::cos(th));
        double u_s, v_s;
        cam.project_normalized(std::tan(th), yl, &u_s, &v_s);
        if (!std::isfinite(u_s) || !std::isfinite(v_s)) continue;
        const int vr = static_cast<int>(std::lround(v_s));
        if (vr < 0 || vr >= Hh) continue;
        const double win = 0.3 * w_exp + 2;
        const double e = k == 0 ? row_edge(vr, u_s - win, std::min(u_s + win, double(uc)), +1, red, smooth)
                                : row_edge(vr, std::max(u_s - win, double(uc)), u_s + win, -1, red, smooth);
        if (std::isnan(e)) continue;
        double xa, ya;
        cam.undistort_pixel(e, vr, &xa, &ya);
        if (!std::isfinite(xa)) continue;
        zs[zone][k][zn[zone][k]++] = std::atan(xa);
      }
    }
  };
  if (!forced) {
    rows_of(v_top_px, v_rb, 0);
    rows_of(v_bt, v_bot_px, 1);
  }
  auto median = [](double* v, int n) {
    std::nth_element(v, v + n / 2, v + n);
    return v[n / 2];
  };
  // Per side: both zones agree, or one zone merged with a background of its colour
  // (its edge moves out or vanishes): take the inner one.
  double th_side[2];
  int missing_side = -1;  // a side without any limb edge (merged with its background)
  // No limb edge on either side: both zones merged with backgrounds of their colours, or
  // their chroma is too weak at the limbs (dim light, far marks). The silhouette is then
  // the seed's centre and the width its height implies, and the candidate stands only if
  // the luma limbs find both ends of its ring pattern where the rings' distance puts
  // them, and its outer columns carry the codeword (section 6).
  bool no_limbs = false;
  for (int k = 0; k < 2 && !forced; ++k) {
    const bool h0 = zn[0][k] > 0, h1 = zn[1][k] > 0;
    if (!h0 && !h1) {
      if (missing_side >= 0) {
        no_limbs = true;
        break;
      }
      missing_side = k;
      continue;
    }
    const double m0 = h0 ? median(zs[0][k], zn[0][k]) : 0, m1 = h1 ? median(zs[1][k], zn[1][k]) : 0;
    if (h0 && h1) {
      if (std::abs(m0 - m1) < 1.2 / cam.fx) th_side[k] = (m0 * zn[0][k] + m1 * zn[1][k]) / (zn[0][k] + zn[1][k]);
      else th_side[k] = k == 0 ? std::max(m0, m1) : std::min(m0, m1);
    } else {
      th_side[k] = h0 ? m0 : m1;
    }
  }
  if (forced) {
    th_side[0] = forced[0];
    th_side[1] = forced[1];
  } else if (no_limbs) {
    missing_side = -1;
    th_side[0] = g0 - dl0;
    th_side[1] = g0 + dl0;
  } else if (missing_side >= 0) {
    // Provisional: the other limb and the rough width; the second pass fixes it.
    th_side[missing_side] = th_side[1 - missing_side] + (missing_side ? 2.0 : -2.0) * dl0;
  }
  const double th_l = th_side[0], th_r = th_side[1];
  const double gamma = 0.5 * (th_l + th_r);      // axis direction, image-right positive
  const double delta = 0.5 * (th_r - th_l);      // half the angular width
  if (!(delta > 1e-3 && delta < 1.2)) return reject(Rejection::SilhouetteWidth);
  const double d_width = r / std::sin(delta);
  // Border: a limb at the image edge means the mark is cut. A limb 2 px inside still has
  // the background beyond it that its edge needs (marks with the right limb 2.4-2.5 px
  // from the border, 0.65-1.2 m away, read within 0.01 % of distance once let through).
  {
    double u_l, u_r, vv;
    cam.project_normalized(std::tan(th_l), yn_rb, &u_l, &vv);
    cam.project_normalized(std::tan(th_r), yn_rb, &u_r, &vv);
    if (debug_) say("border u %.2f %.2f v %.2f %.2f", u_l, u_r, v_top_px, v_bot_px);
    if (!(u_l >= 2.0 && u_r <= W - 3.0 && v_top_px >= 1.5 && v_bot_px <= Hh - 2.5)) return reject(Rejection::CutByBorder);  // NaN too
  }

  enter(Stage::Columns);
  // --- Columns (section 3): vertical lines of the cylinder at surface angles psi. ---
  double d = d_width;
  const double width_px = 2.0 * std::tan(delta) * cam.fx;
  const double psi_vis = std::acos(std::min(1.0, r / d));
  const double psi_max = std::min(65.0 * kPi / 180, psi_vis - 10.0 * kPi / 180);
  if (psi_max < 0.3) return reject(Rejection::NarrowFace);
  int ncol = std::clamp(static_cast<int>(width_px * 0.8), 10, 36);
  // Samples every ~0.4 px on small marks; near marks need less than a pixel's precision.
  const int nsamp = std::clamp(static_cast<int>(height_px * 1.3 / std::max(0.4, height_px / 160.0)), 60, kMaxSamples);
  // Axis position in the (forward, right) plane.
  const double Ax = d * std::cos(gamma), Ay = d * std::sin(gamma);
  const double y_lo = yn_top - 0.06 * (yn_bot - yn_top), y_hi = yn_bot + 0.06 * (yn_bot - yn_top);
  // Samples of the mark itself (the same on every line: each is scaled by its depth).
  const int i_in0 = static_cast<int>(std::ceil((yn_top - y_lo) / (y_hi - y_lo) * (nsamp - 1)));
  const int i_in1 = static_cast<int>(std::floor((yn_bot - y_lo) / (y_hi - y_lo) * (nsamp - 1)));
  int nvalid = 0;
  double col_er[kMaxColumns], col_eb[kMaxColumns];  // the colour edges [samples]
  // A column's vertical mapping y_n = a + b Y from its colour edges at samples er, eb.
  auto map_edges = [&](Column& col, double er, double eb) {
    const double yr = col.y0 + er * col.dy, yb = col.y0 + eb * col.dy;
    col.b = (yb - yr) / (Yb - Yr);
    col.a = yr - col.b * Yr;
  };
  for (int c = 0; c < ncol; ++c) {
    Column& col = cols[c];
    col.valid = false;
    col.fit_rms = 1;
    col.psi = -psi_max + 2.0 * psi_max * (c + 0.5) / ncol;
    const double px = Ax - r * std::cos(gamma - col.psi), py = Ay - r * std::sin(gamma - col.psi);
    col.theta = std::atan2(py, px);
    col.x_n = py / px;
    col.n = nsamp;
    // y_n scales with 1 / depth along the cylinder: off-centre lines are farther, and
    // when the camera is above or below a near mark its zones image as arcs.
    const double zr = (Ax - r * std::cos(gamma)) / px;
    col.y0 = y_lo * zr;
    col.dy = (y_hi - y_lo) * zr / (nsamp - 1);
    // The line reaches 6 % of the height past both ends of the mark; a near mark whose
    // top or bottom is within that of the image border has those samples outside the
    // image (a 0.69 m mark 5 px above the bottom lost every central line, and with them
    // its azimuth). Nothing is read there: they repeat the last sample inside the image.
    int first = -1, last = -1;  // the samples inside the image
    for (int i = 0; i < nsamp; ++i) {
      double u, v;
      cam.project_normalized(col.x_n, col.y0 + i * col.dy, &u, &v);
      if (sample(u, v, &col.lum[i], &col.red[i], &col.blue[i])) {
        if (first < 0) first = i;
        last = i;
      } else if (first >= 0) {
        break;  // left the image
      }
    }
    if (first < 0 || first > i_in0 || last < i_in1) continue;
    for (float* x : {col.lum, col.red, col.blue}) {
      std::fill(x, x + first, x[first]);
      std::fill(x + last + 1, x + nsamp, x[last]);
    }
    // Colour edges (ID-independent): red -> dark at Y = top_colour, dark -> blue at
    // Y = 1 - bottom_colour. Half-plateau crossings.
    auto idx = [&](double yn) { return (yn * zr - col.y0) / col.dy; };
    const double span = yn_bot - yn_top;
    const int ir0 = std::max(0, static_cast<int>(idx(yn_top + 0.015 * span)));
    const int ir1 = std::min(nsamp - 1, static_cast<int>(idx(yn_top + (Yr - 0.015) * span)));
    const int ib0 = std::max(0, static_cast<int>(idx(yn_top + (Yb + 0.015) * span)));
    const int ib1 = std::min(nsamp - 1, static_cast<int>(idx(yn_top + 0.985 * span)));
    if (ir1 <= ir0 || ib1 <= ib0) continue;
    float pr = 0, pb = 0;
    for (int i = ir0; i <= ir1; ++i) pr = std::max(pr, col.red[i]);
    for (int i = ib0; i <= ib1; ++i) pb = std::max(pb, col.blue[i]);
    if (pr < min_plateau || pb < min_plateau) continue;
    // Red: scan down from the red plateau's maximum to the first sample below half.
    int imax = ir0;
    for (int i = ir0; i <= ir1; ++i) if (col.red[i] > col.red[imax]) imax = i;
    double er = -1;
    const int lim_r = std::min(nsamp - 1, static_cast<int>(idx(yn_top + (Yr + 0.08) * span)));
    for (int i = imax + 1; i <= lim_r; ++i)
      if (col.red[i] < 0.5f * pr) {
        er = i - 1 + (col.red[i - 1] - 0.5 * pr) / (col.red[i - 1] - col.red[i]);
        break;
      }
    int jmax = ib1;
    for (int i = ib0; i <= ib1; ++i) if (col.blue[i] > col.blue[jmax]) jmax = i;
    double eb = -1;
    const int lim_b = std::max(0, static_cast<int>(idx(yn_top + (Yb - 0.08) * span)));
    for (int i = jmax - 1; i >= lim_b; --i)
      if (col.blue[i] < 0.5f * pb) {
        eb = i + (0.5 * pb - col.blue[i]) / (col.blue[i + 1] - col.blue[i]);
        break;
      }
    if (er < 0 || eb < 0 || eb <= er) continue;
    col_er[c] = er;
    col_eb[c] = eb;
    map_edges(col, er, eb);
    col.valid = true;
    ++nvalid;
  }
  if (nvalid < std::max(5, ncol / 3)) return reject(Rejection::FewColumns);
  // Far marks (rings under kJointRingPx): one vertical mapping for all columns. Every
  // line's samples are the mark's at the same fractions of its height (each line is
  // scaled by its depth), so the colour edges of all columns fall on one sample position,
  // and the columns' own edges scatter about it by the chroma's half resolution, a pixel
  // or more: each column's rings then sit at another offset, which smears the
  // column-averaged ring profile the code is read from. The edges' mean within
  // kJointWindow samples of their median replaces them. On 30,000 cached frames (seeds
  // 2025-2027) +7 / +17 / +33 unoccluded marks read within 4 m (71-118 new reads, 36-43
  // lost), and fewer far azimuths over 20 deg off (27 -> 12); one wrong ID (a 4.7 m mark 13
  // read as 229), which the luma-pair test of section 6 now stops.
  const bool joint = !joint_off_ && height_px * s.ring < kJointRingPx;
  // A far read that fails on this mapping is measured once more on the columns' own
  // edges (measure_candidate()).
  auto far_reject = [&]() {
    if (joint) far_retry_ = true;
    return reject(Rejection::CodeUnread);
  };
  if (joint) {
    double tmp_e[kMaxColumns];
    auto trimmed = [&](const double* e) {
      int n = 0;
      for (int c = 0; c < ncol; ++c) if (cols[c].valid) tmp_e[n++] = e[c];
      std::nth_element(tmp_e, tmp_e + n / 2, tmp_e + n);
      const double med = tmp_e[n / 2];
      double sum = 0;
      int k = 0;
      for (int i = 0; i < n; ++i) if (std::abs(tmp_e[i] - med) <= kJointWindow) { sum += tmp_e[i]; ++k; }
      return sum / k;
    };
    const double er = trimmed(col_er), eb = trimmed(col_eb);
    for (int c = 0; c < ncol; ++c)
      if (cols[c].valid) map_edges(cols[c], er, eb);
  }

  enter(Stage::RingCode);
  // --- Ring code (section 5). ---
  const double r0 = s.rings_top(), r1 = s.rings_bottom(), rh = s.ring;
  auto lum_at = [&](const Column& col, double Y) -> double {
    const double t = (col.a + col.b * Y - col.y0) / col.dy;
    if (t < 0 || t > col.n - 1.001) return std::numeric_limits<double>::quiet_NaN();
    const int i = static_cast<int>(t);
    const double f = t - i;
    return col.lum[i] + f * (col.lum[i + 1] - col.lum[i]);
  };
  // Levels per column over the rings and guards.
  for (int c = 0; c < ncol; ++c) {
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
      --nvalid;
    }
  }
  if (nvalid < std::max(5, ncol / 3)) return reject(Rejection::LowContrast);
  // Mean normalised ring samples over the central columns, with a small shift search
  // (the colour edges are good to about half a pixel only).
  const double Yc = 0.5 * (r0 + r1);
  // Ring samples at a registration: shift [rings] and scale about the ring zone's centre,
  // relative to the columns' current mappings.
  // The rings' sample positions are linear in the ring index on every column, so a column
  // is inside the image for all of them when it is for the first and the last; and two
  // divisions per column instead of per sample (they were a third of this function's time).
  auto read_rings = [&](double shift, double scale, double* v, int c_from, int c_to) {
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
  };
  // The chroma of the rings flagged in `white`: per ring, the column mean of max - min of
  // B, G and R over the luma at its centre; the median over those rings (-1: none). The
  // print's white is grey under any light (section 5, the neutral-white test).
  auto white_chroma = [&](const bool* white) -> double {
    double q[MarkSpec::kRings];
    int nq = 0;
    for (int i = 0; i < MarkSpec::kRings; ++i) {
      if (!white[i]) continue;
      double sc = 0, sl = 0;
      for (int cc = 0; cc < ncol; ++cc) {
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
  };
  // Registration: the colour edges fix the rings to about half a pixel and their span to a
  // few per cent (JPEG halves the chroma resolution); search shift and scale for the
  // largest ring contrast, then fold them into every column's mapping.
  // The grid: shift +-0.4 ring in 0.08, scale steps of 1.2 % (+-3.6 % here; far marks
  // also try larger ones below).
  auto for_each_registration = [](int g_from, int g_to, int g_step, auto&& f, int s_half = 5, int s_min = 0) {
    for (int gi = g_from; gi <= g_to; gi += g_step)
      for (int si = -s_half; si <= s_half; ++si)
        if (std::abs(si) >= s_min) f(0.08 * si, 1.0 + 0.012 * gi);
  };
  // Codeword fits at several registrations: the best (its index, or -1) and its margin to
  // the best *other* codeword at any of them, so a search cannot buy a weaker margin.
  struct RegFit { int id; double r1, r2, sh, sc; };
  auto best_fit = [](const RegFit* regs, int nr, double* margin) {
    int bi = -1;
    for (int i = 0; i < nr; ++i)
      if (regs[i].id >= 0 && (bi < 0 || regs[i].r1 < regs[bi].r1)) bi = i;
    if (bi < 0) return -1;
    double second = 1e9;
    for (int i = 0; i < nr; ++i) second = std::min(second, regs[i].id != regs[bi].id ? regs[i].r1 : regs[i].r2);
    *margin = second - regs[bi].r1;
    return bi;
  };
  auto fold_registration = [&](double shift, double scale) {
    for (int c = 0; c < ncol; ++c) {
      Column& col = cols[c];
      col.a += col.b * (Yc * (1.0 - scale) + shift * rh);
      col.b *= scale;
    }
  };
  double best_shift = 0, best_energy = -1, best_scale = 1.0;
  double v[MarkSpec::kRings];
  // Every registration's samples are kept: once the contrast has picked one and the ID is
  // decoded there, the registration that codeword fits best is chosen from them (below).
  constexpr int kGrid = 7 * 11;
  double grid_v[kGrid][MarkSpec::kRings];
  double grid_sh[kGrid], grid_sc[kGrid];
  int ng = 0, g_best = -1;
  for_each_registration(-3, 3, 1, [&](double sh, double sc) {
    if (read_rings(sh, sc, grid_v[ng], 0, ncol) == 0) return;
    double e = 0;
    for (double x : grid_v[ng]) e += std::abs(x);
    grid_sh[ng] = sh;
    grid_sc[ng] = sc;
    if (e > best_energy) {
      best_energy = e;
      g_best = ng;
    }
    ++ng;
  });
  if (best_energy < 0) return reject(Rejection::NoRegistration);
  // Maximum-likelihood decoding over the codebook (detector/ring_decoder.hpp).
  auto decode = [&](const double* vv, double* margin, double* rms_out, int* alpha_out = nullptr) {
    return dec_.decode(vv, margin, rms_out, alpha_out);
  };
  // The far-mark model (see its use below): at the current registration and shifted by
  // +-0.08 ring, each codeword's best fit over the blur levels; the best codeword over
  // all, and its margin to the best other one at any of the three.
  auto decode_far = [&](int* out_id, double* out_margin, double* out_rms) {
    constexpr int n = MarkSpec::kRings;
    constexpr int kHi = n - kLoRings;
    // The region above the guard is the dark top colour (luma about 0.8 of the way from
    // white to black); below the rings, the fine zone's always-white margin.
    constexpr double d_above = 0.8;
    RegFit regs[3];
    int nr = 0;
    double id_best[MarkSpec::kMaxId + 1];
    for (int si = -1; si <= 1; ++si) {
      const double sh = 0.08 * si;
      double vv[n];
      if (read_rings(sh, 1.0, vv, 0, ncol) == 0) continue;
      auto mapY = [&](double Y) { return Y + sh * rh; };
      // W[b][k][j]: coverage of read k by ring j (j = n: the region above the guard),
      // averaged over four of the columns the reads come from, spread over the face.
      double W[kSigmas][n][n + 1] = {};
      int nw = 0;
      const int stride = std::max(1, ncol / 4);
      for (int c = 0; c < ncol; c += stride) {
        const Column& col = cols[c];
        if (!col.valid || std::abs(col.psi) > 0.8) continue;
        bool inside = true;
        for (int k = 0; k < n && inside; ++k) inside = !std::isnan(lum_at(col, mapY(r0 + (k + 0.5) * rh)));
        if (!inside) continue;
        // Image rows along this line: linear over the ring zone (a far mark is ~25 px).
        const double Ya = mapY(r0 - s.guard_top), Yb = mapY(r1);
        double ua, va, ub, vb;
        cam.project_normalized(col.x_n, col.a + col.b * Ya, &ua, &va);
        cam.project_normalized(col.x_n, col.a + col.b * Yb, &ub, &vb);
        const double dv = (vb - va) / (Yb - Ya);
        double edge[n + 1];
        for (int j = 0; j <= n; ++j) edge[j] = va + (mapY(r0 + j * rh) - Ya) * dv;
        for (int k = 0; k < n; ++k) {
          const double vk = va + (mapY(r0 + (k + 0.5) * rh) - Ya) * dv;
          const int row0 = static_cast<int>(std::floor(vk));
          const double f = vk - row0;
          const int j0 = std::max(0, k - 3), j1 = std::min(n - 1, k + 3);  // kEdgeHalf reaches ~3 rings
          for (int b = 0; b < kSigmas; ++b)
            for (int rr = 0; rr < 2; ++rr) {
              const double w = rr ? f : 1.0 - f, row = row0 + rr;
              // Each ring edge's response once (ring j's coverage is the difference of its
              // two edges', and neighbouring rings share one).
              double e_lo = edge_cdf(b, row - edge[j0]);
              for (int j = j0; j <= j1; ++j) {
                const double e_hi = edge_cdf(b, row - edge[j + 1]);
                W[b][k][j] += w * (e_lo - e_hi);
                e_lo = e_hi;
              }
              W[b][k][n] += w * (1.0 - edge_cdf(b, row - va));
            }
        }
        ++nw;
      }
      if (nw == 0) continue;
      double sv = 0, svv = 0;
      for (int k = 0; k < n; ++k) {
        sv += vv[k];
        svv += vv[k] * vv[k];
      }
      for (double& x : id_best) x = 1e18;
      for (int b = 0; b < kSigmas; ++b) {
        // Read k predicts pred_k = base_k - L_k(lo) - H_k(hi): base from the region
        // above, L and H twice the coverage by the black rings of the code's upper
        // (0-6) and lower (7-12) halves. The sums the fit needs come from per-half tables;
        // only L_k H_k couples the halves, and only where both reach (k = 4..9).
        constexpr int kLo = 1 << kLoRings, kHiN = 1 << kHi;
        constexpr int kc0 = kLoRings - 3, kc1 = kLoRings + 2;  // rings 3 away: W's reach
        double L[kLo][n], H[kHiN][n], base[n];
        double sL[kLo], vL[kLo], aL[kLo], sH[kHiN], vH[kHiN], aH[kHiN];
        double sb = 0, vb = 0, bb = 0;
        for (int k = 0; k < n; ++k) {
          for (int j = 0; j <= n; ++j) W[b][k][j] /= nw;
          base[k] = 1.0 - 2.0 * d_above * W[b][k][n];
          sb += base[k];
          vb += vv[k] * base[k];
          bb += base[k] * base[k];
          L[0][k] = H[0][k] = 0;
        }
        for (int m = 1; m < kLo; ++m)
          for (int k = 0; k < n; ++k) L[m][k] = L[m & (m - 1)][k] + 2.0 * W[b][k][__builtin_ctz(m)];
        for (int m = 1; m < kHiN; ++m)
          for (int k = 0; k < n; ++k) H[m][k] = H[m & (m - 1)][k] + 2.0 * W[b][k][kLoRings + __builtin_ctz(m)];
        auto sums = [&](const double* X, double* sx, double* vx, double* ax) {
          *sx = *vx = *ax = 0;
          for (int k = 0; k < n; ++k) {
            *sx += X[k];
            *vx += vv[k] * X[k];
            *ax += X[k] * X[k] - 2.0 * base[k] * X[k];
          }
        };
        for (int m = 0; m < kLo; ++m) sums(L[m], &sL[m], &vL[m], &aL[m]);
        for (int m = 0; m < kHiN; ++m) sums(H[m], &sH[m], &vH[m], &aH[m]);
        double c_sp[kCodes], c_spp[kCodes], c_svp[kCodes];
        for (int cid = 0; cid < kCodes; ++cid) {
          const int lo = dec_.code_mask(cid) & (kLo - 1), hi = dec_.code_mask(cid) >> kLoRings;
          double cross = 0;
          for (int k = kc0; k <= kc1; ++k) cross += L[lo][k] * H[hi][k];
          c_sp[cid] = sb - sL[lo] - sH[hi];
          c_svp[cid] = vb - vL[lo] - vH[hi];
          c_spp[cid] = bb + aL[lo] + aH[hi] + 2.0 * cross;
        }
        kernel::FarFitArgs fa;
        fa.n_codes = kCodes;
        fa.n = n;
        fa.sp = c_sp;
        fa.spp = c_spp;
        fa.svp = c_svp;
        fa.sv = sv;
        fa.svv = svv;
        fa.best = id_best;
        kernel::fit_codes_far(fa);
      }
      RegFit rg{-1, 1e9, 1e9, sh, 1.0};
      for (int cid = 0; cid <= MarkSpec::kMaxId; ++cid) {
        const double r = std::sqrt(id_best[cid] / n);
        if (r < rg.r1) {
          rg.r2 = rg.r1;
          rg.r1 = r;
          rg.id = cid;
        } else if (r < rg.r2) {
          rg.r2 = r;
        }
      }
      if (rg.id >= 0) regs[nr++] = rg;
    }
    const int bi = best_fit(regs, nr, out_margin);
    if (bi < 0) return;
    *out_id = regs[bi].id;
    *out_rms = regs[bi].r1;
  };
  auto code_rms = [&](const double* vv, int cid) { return dec_.code_rms(vv, cid); };
  best_shift = grid_sh[g_best];
  best_scale = grid_sc[g_best];
  fold_registration(best_shift, best_scale);  // from here on the mappings are registered
  std::copy(grid_v[g_best], grid_v[g_best] + MarkSpec::kRings, v);
  double margin = 0, rms = 0;
  int face_alpha = 0;  // the leak level of the decode that decided the ID
  int id = decode(v, &margin, &rms, &face_alpha);
  bool far_folded = false;  // the far search below chose the registration
  bool far_loose = false;   // ... from a fit short of the margin (the far model must be clearer)
  // A frame ring (black in every codeword) that reads white: the rings lie half a ring or
  // more off, where a codeword one ring off can fit (below).
  const bool frame_white = std::max(v[0], v[MarkSpec::kRings - 1]) > kFrameWhite;
  if ((id < 0 || margin < cfg.min_id_margin || rms > cfg.max_id_rms || frame_white) && height_px * s.ring < kFarRingPx) {
    // Far marks (rings under 2.5 px): the colour edges register the rings to a few per
    // cent only, and the largest contrast can pick a wrong registration. Decode at every
    // registration of the grid and keep the best fit; its margin is to the best other
    // codeword at any registration, so the search cannot buy a read with a weaker margin.
    // A read whose frame ring reads white (over kFrameWhite) goes here too, whatever its
    // margin: that margin is to the other codewords at one registration only. A 3.91 m
    // mark 157 (1001101111101) read as 197 (1011011111101) at the largest contrast, with
    // margin 0.212 and rms 0.198, its start ring at +0.86, and the far model agreed
    // (margin 0.257, rms 0.200; seed 2038 frame 1454). The search reads it as 157 at
    // scale +9.6 % (far model 0.259, rms 0.087). On the 12 fresh seeds 2028-2039 (30,000
    // frames): 32 more marks read within 5 m, 12 of them within 4 m, one lost (at 4.28 m);
    // with 0.5 for the bar, 16 more (8 within 4 m).
    RegFit regs[10 * 21];
    // Far clutter is turned down before the search when the rings that read bright here
    // are not the print's neutral white (the test of the decoded white rings below, on the
    // rings with v > 0): most far candidates that fail the code are striped boxes and
    // posters in the zones' colours (a red-and-black box over a blue floor), and the
    // search decoded all 210 registrations on each, then again on the retry of section 4.
    // On 3,000 cached frames (seeds 2030, 2031) it stops 427 of the 505 far searches on
    // clutter; the 252 far reads there had 0.01-0.20 (median 0.09) against the bar's 0.45.
    // Every row of the eight fresh seeds 2028-2035 reads the same; 11 % fewer instructions.
    {
      bool bright[MarkSpec::kRings];
      for (int k = 0; k < MarkSpec::kRings; ++k) bright[k] = v[k] > 0;
      const double bc = white_chroma(bright);
      if (debug_) say("far entry: bright-ring chroma %.3f height %.1f px", bc, height_px);
      if (bc > kMaxWhiteChroma) return reject(Rejection::ColouredWhite);
    }
    // The best fit over the first grids whose margin fell short (r2 - r1): only for the
    // layout without a coarse zone, whose far reads the far model checks as well.
    const bool loose_ok = s.coarse_zone == 0;
    RegFit loose{-1, 0.0, 0.0, 0.0, 1.0};
    int nr = 0;
    // Adds the registrations of scale steps [g_from, g_to] (every g_step) to those decoded
    // so far, at shifts up to 0.4 ring, or (wide) at 0.48-0.8 ring; 1 when the best fit
    // over all of them is a read (folded in), 0 when it is not, -1 when the folded read
    // disagrees.
    auto far_search = [&](int g_from, int g_to, int g_step, bool wide = false) -> int {
      for_each_registration(g_from, g_to, g_step, [&](double sh, double sc) {
        double vv[MarkSpec::kRings], m, rr;
        if (read_rings(sh, sc, vv, 0, ncol) == 0) return;
        const int i = decode(vv, &m, &rr);
        regs[nr++] = {i, rr, rr + m, sh, sc};
      }, wide ? 10 : 5, wide ? 6 : 0);
      double g_margin = 0;
      const int bi = best_fit(regs, nr, &g_margin);
      if (bi < 0) return 0;
      if (debug_)
        say("far grid to %+.1f %%: id %d margin %.3f rms %.3f at %.2f %.3f", 1.2 * g_to, regs[bi].id, g_margin,
                     regs[bi].r1, regs[bi].sh, regs[bi].sc);
      if (g_margin < cfg.min_id_margin || regs[bi].r1 > cfg.max_id_rms) {
        // Short of the margin, but not of half of it: kept for the far model (below).
        if (loose_ok && !wide && g_margin >= 0.5 * cfg.min_id_margin && regs[bi].r1 <= cfg.max_id_rms && g_margin > loose.r2 - loose.r1)
          loose = {regs[bi].id, regs[bi].r1, regs[bi].r1 + g_margin, regs[bi].sh, regs[bi].sc};
        return 0;
      }
      fold_registration(regs[bi].sh, regs[bi].sc);
      far_folded = true;
      read_rings(0.0, 1.0, v, 0, ncol);
      id = decode(v, &margin, &rms, &face_alpha);
      if (id != regs[bi].id) return -1;
      margin = std::min(margin, g_margin);
      return 1;
    };
    int got = far_search(-3, 3, 1);  // the grid above
    // Then larger scales: the colour edges' span shrinks with distance (their zones are
    // 2-3 px of half-resolution chroma there): against the truth on 1,000 cached rooms, by
    // a median of 2.3 % at 3-3.5 m, 3.6 % at 3.5-4 m and 5.2 % at 4-4.5 m, and 4.7, 7.2 and
    // 11.4 % at the 10th percentile, beyond the grid's 3.6 %. Scales +4.8, +9.6 and
    // +14.4 % join the registrations the margin counts: on 3,000 cached rooms 3,282 marks
    // read within 4 m instead of 3,228.
    // (Smaller scales as well read fewer, 3,264 against 3,276 out to +-9.6 %: the extra
    // registrations cost more margin on true reads than they find.)
    if (got == 0) got = far_search(4, 12, 4);
    // Then shifts out to +-0.8 ring: each colour edge of a far mark is good to a pixel of
    // the half-resolution chroma, so the rings can be a whole ring (1.2 px at 3.7 m) off
    // where the edges put them, and some right reads had a frame ring reading white at
    // every shift above. These registrations join the others (the margin counts all) and
    // read at the full margin only: as near misses for the far model (below) they let a
    // wrong ID through (a 3.7 m mark 13 read as 229 at shift 0.8, far margin 0.20, rms
    // 0.07). On 20,000 cached frames (seeds 2025, 2026) 33 more marks read within 4 m.
    if (got == 0) got = far_search(-3, 3, 1, true);
    if (got == 0) got = far_search(4, 12, 4, true);
    if (got < 0) return far_reject();
    if (got == 0 && loose.id >= 0) {
      // No registration reads with the full margin, but one came within half of it: on
      // far marks those are mostly right reads (1.2-1.5 px per ring, where the leak
      // model's misfit leaves right codewords margins of 0.06-0.12 and its grid only
      // brackets the true registration), which the far model then explains tightly:
      // margin 0.2-0.4 at rms 0.02-0.1 on 3,000 cached rooms. So such a read goes on,
      // and stands only if the far model confirms it with more than its usual margin
      // (kLooseFarMargin, kLooseFarRms below). Clutter got there too (a poster of broad
      // black and white bands read as ID 90 with far margin 0.57 and rms 0.04), and the
      // checks after the code stop it: on 30,000 cached frames (seeds 2025-2027) 278 more
      // marks read within 4 m (3.5-4 m: 87.7 -> 92.2 % on seed 2025), no wrong ID and no
      // false detection; none either at a far bar of 0.12 and rms 0.15 (seeds 2025-2026,
      // 9 more reads). (Keeping fits down to a quarter of the margin read fewer: more
      // registrations compete.)
      fold_registration(loose.sh, loose.sc);
      far_folded = true;
      far_loose = true;
      read_rings(0.0, 1.0, v, 0, ncol);
      id = decode(v, &margin, &rms, &face_alpha);
      if (id != loose.id) return far_reject();
      margin = std::min(margin, loose.r2 - loose.r1);
    }
  }
  if (debug_) {
    std::string line = format("decode id=%d margin=%.3f rms=%.3f shift=%.2f scale=%.3f v:", id, margin, rms, best_shift, best_scale);
    for (double x : v) line += format(" %.2f", x);
    say_line(line);
  }
  double far_margin = -1, far_rms = 1;  // the far model's fit (far marks only)
  bool far_tight = false;  // ... within the bar of a near miss (kLooseFarMargin, kLooseFarRms)
  if (height_px * s.ring < kFarRingPx && s.coarse_zone == 0) {
    // Far marks: a second model must agree. Under 2.5 px a ring's read depends on where
    // it falls on the pixel rows (centred on a row it keeps its contrast, across two it
    // loses half), which the uniform leak above cannot follow: it leaves rms ~0.1 and
    // margins of 0.08-0.12 on right reads. This model predicts each read from the rings'
    // coverage of the two rows it is interpolated from, under 1 px pixels and a Gaussian
    // blur (kSigmaPx), at the registration and +-0.08 ring: rms 0.04 and twice the margin
    // (0.44 against 0.22 on a 2.65 m mark). It fits clutter better too (alone, it passed
    // 57 non-mark candidates at min_id_margin where the leak model passed 33), so neither
    // decides alone: a far read needs both on the same codeword, this one's margin >=
    // min_id_margin and the leak model's >= half of it (with 15 registrations: 12 such
    // candidates; on 3,000 cached rooms 3,228 marks read instead of 3,215). It models
    // the top colour right above the guard: the layouts with a coarse zone (zigzag,
    // triangle) have an azimuth edge there, and decode with the leak model alone (with
    // the model regardless, they read 209 and 208 instead of 211 of 233 random marks).
    if (id < 0 || margin < 0.5 * cfg.min_id_margin || rms > cfg.max_id_rms) return far_reject();
    int far_id = -1;
    decode_far(&far_id, &far_margin, &far_rms);
    far_tight = far_margin >= kLooseFarMargin && far_rms <= kLooseFarRms;
    if (debug_) say("far model id=%d margin=%.3f rms=%.3f", far_id, far_margin, far_rms);
    if (far_id != id || far_margin < cfg.min_id_margin || far_rms > cfg.max_id_rms) return far_reject();
    // The far model must be clearer for a near miss (far_loose), and at the smallest rings
    // (under 1.2 px, 4 m and beyond) whatever the path: a 4.22 m mark 58 (rings
    // 1100100001011, 1.10 px) read as 138 (1001000001011) at far margin 0.132 (seed 2035,
    // frame 1514), its first rings one ring off.
    const bool far_clear = far_loose || height_px * s.ring < kTightPitchPx;
    if (far_clear && far_margin < kLooseFarMargin) return far_reject();
    if (far_loose && far_rms > kLooseFarRms) return far_reject();
    // The guards either side of the rings are white and 0.64 ring tall: the rings read a
    // ring further out (read_rings at a shift of -1 and +1) sample them at their middle,
    // blurred with the first or last ring and the colour zone beyond. When one reads as
    // black as a black ring, the rings lie a ring off, and the far model must explain the
    // read tightly (its bar for a near miss).
    // A 3.48 m mark 58 (1100100001011), whose dim red zone bled a ring into its black first
    // rings in the half-resolution chroma, read as 138 (1001000001011) with margin 0.309,
    // the far model agreeing with margin 0.195 but rms 0.154; the pitch above its first
    // ring read -0.92 (seed 2040 frame 70). On right far reads of the fresh seeds
    // 2028-2040 that pitch reads a median of +0.11 (the one below the last ring +0.59),
    // and under -0.8 on 0.2 % of them, none within 4 m outside the bar. With both rules,
    // on those 13 seeds (33,000 frames): 33 more marks read within 5 m, 13 of them within
    // 4 m; 6 lost, one within 4 m (3.68 m); no wrong ID (2 before).
    if (!far_tight) {
      double up[MarkSpec::kRings], dn[MarkSpec::kRings];
      const bool up_ok = read_rings(-1.0, 1.0, up, 0, ncol) > 0, dn_ok = read_rings(1.0, 1.0, dn, 0, ncol) > 0;
      if (debug_) say("guards: %.2f above, %.2f below", up_ok ? up[0] : 0.0, dn_ok ? dn[MarkSpec::kRings - 1] : 0.0);
      if ((up_ok && up[0] < kGuardDark) || (dn_ok && dn[MarkSpec::kRings - 1] < kGuardDark)) return far_reject();
    }
    // The registration, and the margin the later checks use, stay the leak model's: the
    // far model's best registration is loosely held by long runs of one colour (a 2.7 m
    // mark 213 folded to it read 3.7 % near and 130 deg off in azimuth).
  } else if (id < 0 || margin < cfg.min_id_margin || rms > cfg.max_id_rms) {
    return reject(Rejection::CodeUnread);
  }
  // The code's white rings must read white, as white as the guards the samples were
  // normalised with (+1): a striped poster fits a codeword's shape with all its rings
  // dark (white rings near 0, black near -0.8); a mark's whites read 0.5-1 even at 4 m.
  // White minus black >= 0.9: 0.8 gained 12 reads in 3,000 cached rooms (single rings
  // of ID 254 at 3 m read +-0.45 under blur) but let a wrong ID through in the 10,000
  // frames: a 4.0 m mark 177 registered a ring off read as 157 (margin 0.16, rms 0.196,
  // white 0.41, black -0.42, its black start ring at +0.80).
  {
    const auto c = mark_rings(id);
    double w = 0, k = 0;
    int nw = 0, nk = 0;
    for (int i = 0; i < MarkSpec::kRings; ++i) {
      if (c[i]) { k += v[i]; ++nk; }
      else { w += v[i]; ++nw; }
    }
    w /= std::max(1, nw);
    k /= std::max(1, nk);
    // Or, under blur that takes single rings down (the leak model fitted alpha 0.2-0.3):
    // the whites >= 0.2 and white minus black >= 0.6 and >= 0.9 of what the codeword's
    // model predicts at its fitted leak, with both frame rings (black in every codeword)
    // reading dark (<= 0), which a read registered a ring off does not (the wrong 157
    // above had its start ring at +0.80; the 153 posters reach 0.6 of their model's
    // contrast). On 3,000 cached rooms: 3,297 marks read within 4 m instead of 3,282.
    const det::LeakModel& mm = dec_.model(id, face_alpha);
    double pw = 0, pk = 0;
    for (int i = 0; i < MarkSpec::kRings; ++i) (c[i] ? pk : pw) += mm.pred[i];
    pw /= std::max(1, nw);
    pk /= std::max(1, nk);
    const bool blurred_ok = w >= 0.2 && w - k >= 0.6 && w - k >= 0.9 * (pw - pk) && v[0] <= 0 && v[MarkSpec::kRings - 1] <= 0;
    if (debug_) say("levels white %.2f black %.2f (model %.2f %.2f)", w, k, pw, pk);
    // Or, on a far mark, the phase-aware model explains the read tightly (rms <= 0.1)
    // and clearly (margin >= 0.2): where the leak model's registration is half a ring off
    // (its frame rings then read white), the samples say little about the levels, and 24
    // of 120 missed marks at 3.5-4 m were right reads stopped here. The misread this test
    // was made for fits poorly (the 4 m '157' above; a 4.3 m mark read as 197 with the far
    // model's margin 0.25 had its rms 0.18). On the 20,000 cached frames of seeds 2025 and
    // 2026: 50 more marks within 4 m, no wrong ID (none either at margin 0.12, rms 0.14).
    // The bar is that of a far read registered short of the margin (0.15, 0.12; it was
    // 0.2, 0.1): 11 more on those frames.
    if ((w < 0.3 || w - k < 0.9) && !blurred_ok && !far_tight) return reject(Rejection::WhiteLevels);
    // And neutral: the print's white rings are grey under any light, while a striped box
    // or poster has coloured 'white' stripes (a blue box with black stripes read as ID
    // 153, whose rings are a period of four). Per white ring, the column mean of the
    // chroma (max - min of B, G, R) over the luma; the median of those is 0.08 on marks
    // (max 0.22 in 2,000 reads with +-10 % white balance, far ones with JPEG's chroma
    // bleeding in) and 0.64-0.90 on the blue-striped posters read as 153 in the 10,000
    // frames. Over 0.45: not the print (it assumes a white-balanced camera).
    bool white[MarkSpec::kRings];
    for (int i = 0; i < MarkSpec::kRings; ++i) white[i] = !c[i];
    const double wc = white_chroma(white);
    if (debug_) say("white chroma %.3f", wc);
    if (wc > kMaxWhiteChroma) return reject(Rejection::ColouredWhite);
  }
  // Both halves of the face must agree on their own.
  {
    double vh[MarkSpec::kRings], mh, rh2;
    if (read_rings(0.0, 1.0, vh, 0, ncol / 2) > 0 && decode(vh, &mh, &rh2) != id) return reject(Rejection::LeftHalfDisagrees);
    if (read_rings(0.0, 1.0, vh, ncol / 2, ncol) > 0 && decode(vh, &mh, &rh2) != id) return reject(Rejection::RightHalfDisagrees);
  }
  if (!far_folded) {
    // The ID is decided; now the geometry. The largest contrast is not the best
    // registration for a codeword with long runs of one colour: a 2.96 m mark 213 (rings
    // 1011111111111) compressed by 3.6 % and moved 0.4 ring fitted at rms 0.10 and read
    // 92 deg off in azimuth, where the unmoved samples fit it at 0.075 and give the
    // azimuth to 0.2 deg. So the decoded codeword picks the registration of the grid it
    // fits best (maximum likelihood, given the ID), if the face decodes to the same ID
    // there. Only the geometry uses it: deciding the ID there too read 18 more of 4,452
    // marks, but one 4.7 m mark as another ID (the search buys the wrong codeword a fit).
    int g_ml = g_best;
    double r_ml = code_rms(grid_v[g_best], id);
    for (int g = 0; g < ng; ++g) {
      if (g == g_best) continue;
      const double rg = code_rms(grid_v[g], id);
      if (rg < r_ml - 1e-9) {
        r_ml = rg;
        g_ml = g;
      }
    }
    double m2 = 0, rms2 = 0;
    int alpha2 = 0;
    if (g_ml != g_best && decode(grid_v[g_ml], &m2, &rms2, &alpha2) == id) {
      face_alpha = alpha2;
      // Relative to the registration folded in: scale sc2 / sc1, shift (sh2 - sh1) / sc1.
      fold_registration((grid_sh[g_ml] - best_shift) / best_scale, grid_sc[g_ml] / best_scale);
      best_shift = grid_sh[g_ml];
      best_scale = grid_sc[g_ml];
      std::copy(grid_v[g_ml], grid_v[g_ml] + MarkSpec::kRings, v);
    }
  }
  const auto rings = mark_rings(id);
  // Per-column levels from the decoded codeword's model: the threshold halfway between
  // the modelled white and black, not between the extremes of the (blurred) samples.
  {
    const det::LeakModel& mdl = dec_.model(id, face_alpha);
    for (int c = 0; c < ncol; ++c) {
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
  }

  // A second pass with trusted limbs: the outer columns on both sides must show this
  // codeword too, or the limb (and the bearing) is not sound.
  // Without colour limbs the columns lie about the seed's centre, which a zone fading at
  // the limbs (dim light, one side shaded) moves by a few pixels: the outer columns on one
  // side then fall off the mark (a 3.3 m mark, seed 4 px right of its axis: 4 of 5 fit
  // on the left, 0 of 5 on the right). Such a candidate is not rejected here but measured
  // again on its luma limbs, if both agree with the rings' distance (below); so is a
  // second pass whose trusted limb was off.
  // Per side, the outer columns (|psi| >= 0.6 psi_max) and how many show the codeword.
  int outer_n[2] = {0, 0}, outer_good[2] = {0, 0};
  for (int c = 0; c < ncol; ++c) {
    const Column& col = cols[c];
    const int side = col.psi <= -0.6 * psi_max ? 0 : col.psi >= 0.6 * psi_max ? 1 : -1;
    if (side < 0) continue;
    ++outer_n[side];
    outer_good[side] += col.valid && col.fit_rms < 0.3;
  }
  auto outer_missed = [&](int side) { return outer_n[side] == 0 || outer_good[side] * 4 < outer_n[side] * 3; };
  if (debug_)
    say("outer columns fit: %d/%d left, %d/%d right", outer_good[0], outer_n[0], outer_good[1], outer_n[1]);
  bool outer_unsound = false;
  if ((forced && !limbs_verified) || no_limbs) outer_unsound = outer_missed(0) || outer_missed(1);  // decided on the luma limbs (below)

  enter(Stage::Range);
  // --- Refined vertical mapping from the ring edges (section 6). ---
  // Known luminance transitions: guard->start, between rings of different colour, stop->guard.
  double edgesY[MarkSpec::kRings + 1];
  int edgesSign[MarkSpec::kRings + 1];  // +1: dark below (light -> dark going down)
  int ne = 0;
  edgesY[ne] = r0;
  edgesSign[ne++] = +1;
  for (int k = 0; k + 1 < MarkSpec::kRings; ++k)
    if (rings[k] != rings[k + 1]) {
      edgesY[ne] = r0 + (k + 1) * rh;
      edgesSign[ne++] = rings[k + 1] ? +1 : -1;
    }
  edgesY[ne] = r1;
  edgesSign[ne++] = -1;
  for (int c = 0; c < ncol; ++c) {
    Column& col = cols[c];
    if (!col.valid) continue;
    double sY = 0, sy = 0, sYY = 0, sYy = 0;
    int n = 0;
    for (int e = 0; e < ne; ++e) {
      const double pred = (col.a + col.b * edgesY[e] - col.y0) / col.dy;
      const double w = 0.5 * rh * col.b / col.dy;
      const int i0 = std::max(1, static_cast<int>(pred - w)), i1 = std::min(col.n - 1, static_cast<int>(pred + w) + 1);
      double best = 1e9, pos = -1;
      for (int i = i0; i <= i1; ++i) {
        const double l0 = col.lum[i - 1] - col.thr, l1 = col.lum[i] - col.thr;
        const bool cross = edgesSign[e] > 0 ? (l0 >= 0 && l1 < 0) : (l0 < 0 && l1 >= 0);
        if (!cross) continue;
        const double p = i - 1 + l0 / (l0 - l1);
        if (std::abs(p - pred) < best) {
          best = std::abs(p - pred);
          pos = p;
        }
      }
      if (pos < 0) continue;
      const double y = col.y0 + pos * col.dy;
      sY += edgesY[e];
      sy += y;
      sYY += edgesY[e] * edgesY[e];
      sYy += edgesY[e] * y;
      ++n;
    }
    if (n < 3) {
      col.valid = false;
      continue;
    }
    const double den = n * sYY - sY * sY;
    if (den < 1e-12) {
      col.valid = false;
      continue;
    }
    col.b = (n * sYy - sY * sy) / den;
    col.a = (sy - col.b * sY) / n;
    if (!(col.b > 0)) {
      col.valid = false;
      continue;
    }
    col.zone_px = col.b * cam.fy;
    // Depth of this line, then the horizontal range to its surface point.
    col.rho = Hm / col.b * std::sqrt(1.0 + col.x_n * col.x_n);
  }
  // The distance to the axis for axis direction g: per column within 40 deg of the facing
  // point, the triangle camera-P-A; the trimmed mean (middle half). 0: under 3 columns.
  int nd = 0;
  auto axis_distance = [&](double g) {
    double dsum[kMaxColumns];
    nd = 0;
    for (int c = 0; c < ncol; ++c) {
      const Column& col = cols[c];
      if (!col.valid || std::abs(col.psi) > 0.7) continue;
      const double phi = col.theta - g;
      const double disc = r * r - col.rho * col.rho * std::sin(phi) * std::sin(phi);
      if (disc >= 0) dsum[nd++] = col.rho * std::cos(phi) + std::sqrt(disc);
    }
    if (nd < 3) return 0.0;
    std::sort(dsum, dsum + nd);
    double acc = 0;
    for (int i = nd / 4; i < nd - nd / 4; ++i) acc += dsum[i];
    return acc / (nd - 2 * (nd / 4));
  };
  d = axis_distance(gamma);
  if (nd < 3) return reject(Rejection::FewRangeColumns);

  enter(Stage::LumaLimbs);
  // --- Limbs in luma (section 6): the silhouette above came from the colour zones, whose
  // edges JPEG's half-resolution chroma shifts and a background of the same colour hides.
  // With the ID and the distance known, the limbs are where the decoded ring pattern
  // ends: along vertical lines stepped outwards across each expected limb, the pattern's
  // gain (least squares against the codeword model) falls from its plateau to zero; its
  // half crossing is the limb, in full-resolution luma and whatever the background. ---
  double gam = gamma;
  double d_w_luma = -1;  // the width distance from the luma limbs, when both were found
  // The luma limbs (NaN where not found); the second pass below trusts them too.
  double luma_limb[2] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
  if (d > 1.02 * r) {
    const double dd = std::asin(r / d);
    const det::LeakModel& mdl = dec_.model(id, face_alpha);
    // y_n = a + b Y on every line, with a / b the same for all (camera height over Hm).
    double q[kMaxColumns];
    int nq = 0;
    for (int c = 0; c < ncol; ++c)
      if (cols[c].valid && cols[c].b > 0) q[nq++] = cols[c].a / cols[c].b;
    double contrast[kMaxColumns];
    int nc = 0;
    for (int c = 0; c < ncol; ++c)
      if (cols[c].valid && std::abs(cols[c].psi) < 0.7) contrast[nc++] = 0.5 * (cols[c].hi - cols[c].lo);
    if (nq >= 3 && nc >= 3) {
      const double qa = median(q, nq), g_mid = median(contrast, nc);
      const double width_px = 2.0 * std::tan(dd) * cam.fx;
      const double step = 0.25 / cam.fx;  // [rad] about a quarter pixel
      const int nstep = std::clamp(static_cast<int>((3.0 + 0.25 * width_px) / 0.25), 8, 120);
      double* limb = luma_limb;
      double notch[2] = {0, 0};  // the notch of each limb's profile (below), 0 without one
      // A step to a flat level inside each limb (NaN: none), the limb if the pair says so.
      double alt_limb[2];
      // The scan's lines take their depth (and so their ring rows) from an axis: near a
      // limb the rows move fast with the surface depth, so an axis a few pixels off (a
      // colour zone merged with its background) bends the predicted rows away from the
      // rings and the pattern's gain fades before the limb (11 px off put one limb 2 px
      // inside: 0.15-0.19 deg of bearing). So when the limbs move the axis by more than
      // a pixel, scan again about the moved axis.
      auto scan_limbs = [&](double g_axis) {
        limb[0] = limb[1] = std::numeric_limits<double>::quiet_NaN();
        notch[0] = notch[1] = 0;
        alt_limb[0] = alt_limb[1] = std::numeric_limits<double>::quiet_NaN();
        for (int k = 0; k < 2; ++k) {
          const double out_sign = k == 0 ? -1.0 : 1.0;
          const double th0 = g_axis + out_sign * dd;
          double gain[2 * 120 + 1];
          // Lines step outwards; the profile ends at the first line that leaves the image
          // (a limb near the border still has the samples past it that the test below needs).
          int ns = 2 * nstep + 1;
          for (int j = 0; j < ns; ++j) {
            bool ok = true;
            const double th = th0 + out_sign * (j - nstep) * step;
            const double xn = std::tan(th);
            // Depth of the line: where the ray meets the cylinder (inside the limb), or
            // its closest approach to the axis (outside; the background is not modelled).
            const double proj = d * std::cos(th - g_axis);
            const double disc = r * r - (d * d - proj * proj);
            const double t_hit = disc > 0 ? proj - std::sqrt(disc) : proj;
            const double bl = Hm / (t_hit * std::cos(th)), al = qa * bl;
            double sv = 0, svp = 0;
            for (int kk = 0; kk < MarkSpec::kRings && ok; ++kk) {
              double u, v;
              cam.project_normalized(xn, al + bl * (r0 + (kk + 0.5) * rh), &u, &v);
              float L = 0;
              ok = sample_luma(u, v, &L);
              sv += L;
              svp += L * mdl.pred[kk];
            }
            if (!ok) {
              ns = j;
              break;
            }
            gain[j] = (MarkSpec::kRings * svp - mdl.sp * sv) * mdl.inv_den;
          }
          if (debug_) {
            std::string line = format("limb %d g_mid %.1f:", k, g_mid);
            for (int j = 0; j < ns; j += 2) line += format(" %.0f", gain[j]);
            say_line(line);
          }
          // The pattern's level before a drop at line j: the mean gain 0.75-1.75 px before it.
          auto level_before = [&](int j) {
            double lv = 0;
            for (int i = j - 7; i <= j - 3; ++i) lv += gain[i] / 5;
            return lv;
          };
          // The limb is the sharp drop (about a pixel wide: blur and pixel coverage) from the
          // pattern to the background; shading towards the limb only makes a slow slope.
          // The steepest 1-px drop with the pattern before it and next to nothing after.
          double best_drop = 0, echo_drop = 0;
          int bj = -1, bj_echo = -1;
          for (int j = 8; j + 10 < ns; ++j) {
            const double drop = gain[j - 2] - gain[j + 2];
            if (drop <= best_drop && drop <= echo_drop) continue;
            const double before = level_before(j);
            double after = 0;
            for (int i = j + 3; i <= j + 10; ++i) after = std::max(after, std::abs(gain[i]));
            if (drop > best_drop && before > 0.3 * g_mid && after < 0.4 * before && drop > 0.3 * before) {
              best_drop = drop;
              bj = j;
            }
            // The same from the face's level (0.6 of its median gain) down to an echo of up
            // to 0.65 of it, with a looser slope (below).
            if (drop > echo_drop && before > 0.6 * g_mid && after < 0.65 * before && drop > 0.2 * before) {
              echo_drop = drop;
              bj_echo = j;
            }
          }
          // A wider step down to a flat non-zero level, with its steepest 1-px drop in
          // lines [j_lo, j_hi): the plateau 1.25-2.25 px before, the level 1.5-3.5 px
          // after, flat to 15 % of the step from 2 px on, the step over half the plateau
          // and its steepest drop over a quarter of it. Its line, or -1.
          auto step_to_floor = [&](int j_lo, int j_hi, double* lv, double* fl) {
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
          };
          // The half crossing of level hf in lines [from, to], as a limb angle (NaN: none);
          // its line to *jc if given.
          auto crossing = [&](int from, int to, double hf, int* jc = nullptr) {
            for (int j = std::max(from, 1); j <= to && j < ns; ++j)
              if (gain[j] < hf) {
                const double f = (gain[j - 1] - hf) / (gain[j - 1] - gain[j]);
                if (jc) *jc = j;
                return th0 + out_sign * (j - 1 + f - nstep) * step;
              }
            return std::numeric_limits<double>::quiet_NaN();
          };
          // Then the half crossing of the local level before the drop (unbiased for a
          // blurred step, as the steepest point is not under JPEG and noise).
          double level = 0, floor_level = 0;
          int from = bj - 3, to = bj + 6;
          if (bj < 0) {
            // None: the background may echo the pattern. A wall above the floor line and the
            // floor below correlate with a code of white upper rings (a 2.2 m mark 171 fell
            // from 117 to a flat 37 over 2.5 px; both colour limbs lay 2-3 px inside, the
            // bearing 0.18 deg off). Then the limb is a wider step down to a flat non-zero
            // level (step_to_floor); the limb is its half crossing.
            bj = step_to_floor(10, ns, &level, &floor_level);
            if (bj < 0) continue;
            from = bj - 6;
            to = bj + 8;
          } else {
            level = level_before(bj);
            // The same step 2.5 px or more inside the drop: the limb may be there, with
            // a background a few pixels wide beyond it that echoes the pattern before the
            // drop (a 1.82 m mark: 57 down to a flat 22, 5 px on to 0). The luma pair
            // decides (pick_limbs).
            double lv = 0, fl = 0;
            const int ja = step_to_floor(10, bj - 4, &lv, &fl);
            if (ja >= 0) alt_limb[k] = crossing(ja - 6, ja + 8, 0.5 * (lv + fl));
          }
          const double half = 0.5 * (level + floor_level);
          int j = 0;
          limb[k] = crossing(from, to, half, &j);
          // A drop from the face's level to an echo of it, and the drop found above 3 px or
          // more further out, from under half the face's level: the rings of another mark
          // behind, showing past this limb, echo the pattern. When the drop found lies over
          // 3 px outside the colour limb and the inner one within 1.5 px of it, the inner
          // one is the limb (a 0.73 m mark 15 beside a 1.84 m mark 54 that showed 3.6 px
          // past its limb: the limb 4.2 px out, the bearing 0.19 deg off; 0.02 now, seed
          // 2036 frames 1060-1063). On the nine fresh seeds 2028-2036: 39 bearings within
          // 3 m moved, all but those four by at most 0.018 deg; the max within 3 m 0.191 ->
          // 0.070 deg; one more read, none lost.
          if (!std::isnan(limb[k]) && !forced && !no_limbs && missing_side != k && level < 0.5 * g_mid && bj_echo >= 0 && bj_echo <= bj - 12) {
            const double out_px = out_sign * (limb[k] - th_side[k]) * cam.fx;
            const double lv = level_before(bj_echo);
            double fl = 0;
            for (int i = bj_echo + 3; i <= bj_echo + 6; ++i) fl += gain[i] / 4;
            int je = 0;
            const double le = crossing(bj_echo - 3, bj_echo + 6, 0.5 * (lv + fl), &je);
            const double in_px = out_sign * (le - th_side[k]) * cam.fx;
            if (debug_) say("limb %d: echo? out %.2f px, inner drop %.2f px (level %.1f echo %.1f)", k, out_px, in_px, lv, fl);
            if (out_px > 3.0 && std::abs(in_px) < 1.5) {
              limb[k] = le;
              j = je;
              level = lv;
              floor_level = fl;
            }
          }
          // (A step within 2.5 px of the limb is its own shading or part of its drop: taken
          // for the limb, one 1.3 px inside moved a 2.35 m mark's bearing by 0.09 deg.)
          if (!(std::abs(alt_limb[k] - limb[k]) >= 10 * step)) alt_limb[k] = std::numeric_limits<double>::quiet_NaN();
          if (!std::isnan(limb[k])) {
            // The notch: how far the gain comes back, within 2 px, from its lowest
            // point in the 1.5 px past the crossing (or from the background's level
            // 2.5-4.5 px past it, if that is lower), over the step. A blurred limb
            // falls and stays down. The scan's own ring rows make a notch when its axis
            // is off: each line's depth comes from the ray's hit on the cylinder about
            // that axis, which changes like a square root near the predicted tangent, so
            // with the axis a pixel or two away from this limb the predicted rows jump
            // off the rings inside the true limb (a 0.70 m mark, axis 1.6 px off: 45,
            // 38, 7, 15, 24, 29, then a flat 20), and the crossing lands there, 2 px
            // inside. About the true axis that profile reads 50, 44, 28, 22, 21, 21.
            if (j + 18 < ns) {
              int jm = j;
              for (int i = j + 1; i <= j + 6; ++i)
                if (gain[i] < gain[jm]) jm = i;
              double back = gain[jm], floor_after = 0;
              for (int i = jm + 1; i <= jm + 8 && i < ns; ++i) back = std::max(back, gain[i]);
              for (int i = j + 10; i <= j + 18; ++i) floor_after += gain[i] / 9;
              notch[k] = (back - std::min(gain[jm], floor_after)) / std::max(level - floor_after, 1e-9);
              if (debug_) say("limb %d notch %.2f (low %.1f, back %.1f, floor %.1f, level %.1f)", k, notch[k], gain[jm], back, floor_after, level);
            }
          }
        }
      };
      // A luma pair's half width dl agrees with d: 0.5 px + 1 % of the width (the limbs
      // are good to 0.1-0.2 px, d to 0.5 %; 0.75 px + 2 % let a shaded limb 2.5 px out
      // through as agreeing: 0.14 deg of bearing, 4 deg of azimuth).
      auto pair_agrees = [&](double dl) { return std::abs(dl - dd) * cam.fx < 0.5 + 0.01 * width_px; };
      // A luma limb th on side k lies on its colour limb: within 3 px + 5 % of the width
      // inside it or 2 px + 2 % outside. JPEG's half-resolution chroma widens the colour
      // zones, so a good luma limb is on or inside its colour limb, and one well outside
      // is a background edge (4 px out at 1.9 and 2.3 m moved the axis by 0.4-0.8 deg and
      // the azimuth by 8-19 deg with one tolerance for both).
      auto on_colour_limb = [&](int k, double th) {
        const double out_px = (k == 0 ? th_side[0] - th : th - th_side[1]) * cam.fx;
        return out_px < 2.0 + 0.02 * width_px && -out_px < 3.0 + 0.05 * width_px;
      };
      // Which limbs to trust: sets gam (and d_w_luma when both agree with the width), or
      // returns the reject code.
      auto pick_limbs = [&]() -> int {
        bool hl = !std::isnan(limb[0]), hr = !std::isnan(limb[1]);
        // A first pass on colour limbs with no luma limb at all, and the outer columns of a
        // side missed the codeword (outer_missed): nothing verifies that side's colour limb, nor the axis and the
        // bearing, and no luma limb can lay a second pass on. A 2.73 m mark 154 whose red
        // zone merged with a red box behind it had both colour limbs 15 px left (all six
        // outer columns on the left on the background) and no luma limb: it read 1.5 deg
        // off in bearing, a detection matching no mark (seed 2040, frame 1760). Now
        // another candidate of the mark reads it 0.001 deg off. (With one luma limb the
        // verified second pass below takes over: a 0.80 m mark whose blue zone merged
        // with a blue wall, its right colour limb 30 px out, reads 0.02 deg off there.)
        // On the 13 fresh seeds 2028-2040 (33,000 frames): no false detection (1 before),
        // 2 reads lost within 4 m (a 3.06 m read 1.4 deg off in bearing, and a 2.98 m one
        // 0.025 deg off), 4 moved, by at most 0.11 deg of azimuth.
        if (!forced && !no_limbs && !hl && !hr && (outer_missed(0) || outer_missed(1))) {
          if (debug_) say("no luma limb, and outer columns that miss the code");
          return code_of(Rejection::LumaLimbsContradict);
        }
        if (hl && hr) {
          // A pair that disagrees with d, but would agree with one side's inner step to a
          // flat level (scan_limbs): that side's drop was a background echoing the pattern
          // for a few pixels beyond the limb, and the step is the limb. (A 1.82 m mark on
          // a fresh seed, 2031, read 0.154 deg off without it, on its colour axis.) On
          // 30,000 cached frames (seeds 2025-2027): 17 more marks read within 4 m (pairs
          // that contradicted d), no read lost, 31 bearings moved, 22 of them closer, the
          // others by at most 0.027 deg.
          if (!pair_agrees(0.5 * (limb[1] - limb[0])) && !forced && !no_limbs && !merged_seed_) {
            int ka = -1;
            double ea = 0;
            for (int k = 0; k < 2; ++k) {
              // On its colour limb, as a lone luma limb must be (below): a scan about an
              // axis far off makes steps of its own (a 2.0 m mark's inner step 7 px
              // inside its colour limb paired with a background edge 10 px out).
              if (std::isnan(alt_limb[k]) || missing_side == k || !on_colour_limb(k, alt_limb[k])) continue;
              const double dl_k = 0.5 * (k == 1 ? alt_limb[1] - limb[0] : limb[1] - alt_limb[0]);
              const double e = std::abs(dl_k - dd);
              if (pair_agrees(dl_k) && (ka < 0 || e < ea)) {
                ea = e;
                ka = k;
              }
            }
            if (ka >= 0) {
              if (debug_) say("limb %d: the inner step %.5f, not %.5f", ka, alt_limb[ka], limb[ka]);
              limb[ka] = alt_limb[ka];
            }
          }
          const double dl = 0.5 * (limb[1] - limb[0]);
          if (dl > 1e-3) d_w_luma = r / std::sin(dl);
          // Both ends of the ring pattern found, and its width says another distance: the
          // rings were registered with the wrong scale (then the ID is suspect too: a 3.6 m
          // mark read as another ID at 4.3 m had luma limbs 3.56 m apart), or the mark is
          // cut or occluded. Not sound either way, unless the colour silhouette confirms the
          // rings' distance closely: then one luma limb is on a background edge (10 px out
          // at 2.2 m beside a correct one) and is dropped below.
          const bool colour_sound = !forced && !no_limbs && !merged_seed_ && missing_side < 0 &&
                                    std::abs(d_width / d - 1.0) < 0.25 * cfg.max_width_mismatch;
          // A far mark whose luma limbs both lie over a pixel outside its colour limbs,
          // and 10 % or more wider than the rings' distance says: the chroma faded at
          // both limbs (JPEG's widens them otherwise), so the colour silhouette is narrow,
          // and so is the colour extent that registered the rings. The scale is then
          // suspect, and so is the ID: a 4.7 m mark 13 with both 12 % short read as 229
          // (the pair of section 4). On 30,000 cached frames it cost 5 reads.
          if (joint && d_w_luma > 0 && std::min(th_side[0] - limb[0], limb[1] - th_side[1]) * cam.fx > 1.0 &&
              std::abs(d_w_luma / d - 1.0) > 0.10) {
            if (debug_) say("luma pair outside both colour limbs, d_w %.3f d %.3f", d_w_luma, d);
            return code_of(Rejection::FarLimbsWide);
          }
          if ((!(d_w_luma > 0) || std::abs(d_w_luma / d - 1.0) > cfg.max_width_mismatch) && !colour_sound) {
            if (debug_) say("luma limbs %.5f %.5f (colour %.5f %.5f) d_w %.3f d %.3f", limb[0], limb[1], th_l, th_r, d_w_luma, d);
            return code_of(Rejection::LumaLimbsContradict);
          }
          // Both limbs agree with the distance (pair_agrees): the axis is their middle.
          if (d_w_luma > 0 && pair_agrees(dl)) {
            gam = 0.5 * (limb[0] + limb[1]);
          } else {
            // They disagree (a background edge next to one limb): keep the one closer to
            // its colour limb, as if it were the only one.
            d_w_luma = -1;
            const bool left = std::abs(limb[0] - th_side[0]) < std::abs(limb[1] - th_side[1]);
            hl = left;
            hr = !left;
            // In a second pass the trusted side and the width set both limbs: a luma pair
            // that contradicts them leaves no way to tell the occluded side (an occluder's
            // edge makes the colour and the luma limb agree there). Not sound.
            if (forced) return code_of(Rejection::SecondPassContradicts);
          }
        }
        if (hl != hr && missing_side < 0 && std::abs(d_width / d - 1.0) <= cfg.max_width_mismatch) {
          // One luma limb (the other side's background carries a pattern, or a dark
          // background hides a dark limb) on a sound colour silhouette: it and the width
          // d implies beat both colour limbs, if it agrees with its colour limb to a few
          // pixels (on_colour_limb). (An unsound silhouette goes to the verified second pass
          // below.)
          const int k = hl ? 0 : 1;
          if (on_colour_limb(k, limb[k])) gam = k == 0 ? limb[0] + dd : limb[1] - dd;
        }
        if (debug_) say("luma limbs %.5f %.5f (colour %.5f %.5f) gamma %.5f -> %.5f d_w %.3f", limb[0], limb[1], th_l, th_r, gamma, gam, d_w_luma);
        return 0;
      };
      // The result of a scan and pick, to keep while another is tried (its limbs' notches
      // too: the notch test below must see the limbs it acts on).
      struct Picked {
        double limb[2], gam, d_w_luma, notch[2];
      };
      auto picked = [&]() { return Picked{{limb[0], limb[1]}, gam, d_w_luma, {notch[0], notch[1]}}; };
      auto restore = [&](const Picked& p) {
        limb[0] = p.limb[0];
        limb[1] = p.limb[1];
        gam = p.gam;
        d_w_luma = p.d_w_luma;
        notch[0] = p.notch[0];
        notch[1] = p.notch[1];
      };
      // The limbs scanned about axis g, and which of them to trust (pick_limbs).
      auto scan_and_pick = [&](double g) {
        scan_limbs(g);
        gam = gamma;
        d_w_luma = -1;
        return pick_limbs();
      };
      int rc = scan_and_pick(gamma);
      if (rc == code_of(Rejection::LumaLimbsContradict) && !std::isnan(limb[0]) && !std::isnan(limb[1])) {
        // The luma pair contradicts d and the colour silhouette cannot tell which limb is
        // off. The scan's axis may be: a zone merged with a neighbour's on one side moves
        // it by a few pixels, and the other side's scan then runs on a neighbour's or a
        // background's pattern (a 1.9 m mark whose right limb scan ran on into another
        // mark: pair 2.18 m). Scan again about each luma limb with the half width d
        // implies, and go on only if both limbs then agree with d closely. On 30,000
        // cached frames: 6 more marks read within 4 m, no other read changed.
        const double l0 = limb[0], l1 = limb[1];
        for (int k = 0; k < 2 && rc; ++k) {
          const double g_k = k == 0 ? l0 + dd : l1 - dd;
          if (debug_) say("scan about limb %d: %.5f", k, g_k);
          rc = scan_and_pick(g_k);
          if (rc == 0 && !(d_w_luma > 0)) rc = code_of(Rejection::LumaLimbsContradict);
        }
      }
      if (rc) return reject(static_cast<Rejection>(rc - 1));
      if (std::abs(gam - gamma) * cam.fx > 1.0) {
        // The limbs moved the axis: scan again about it, and keep the first result unless
        // the second also refines the axis.
        const Picked first = picked();
        if (debug_) say("scan again about %.5f", gam);
        if (scan_and_pick(gam) != 0 || gam == gamma) restore(first);
      }
      if (d_w_luma > 0 && width_px >= kNotchWidthPx && (notch[0] > kNotch) != (notch[1] > kNotch)) {
        // One limb notched (above): the scan's axis lies away from that limb, and the
        // pair's middle cannot show it (scanned about an axis 1 px off, that 0.70 m mark's
        // limbs put their middle back on it: both move with the axis). Step the axis
        // towards the notched limb, half a pixel at a time up to 3 px, and take the first
        // scan whose limbs both agree with d without a notch; stop where the notch stops
        // shrinking (a background with a pattern of its own, not the axis), and keep
        // these limbs if no scan is clean. On 30,000 cached frames (seeds 2025-2027) it
        // moved 33 bearings within 3 m, 29 of them closer (0.137 -> 0.033 deg on that
        // mark; 0.044-0.078 -> 0.001-0.029 deg on 16 others within 1.6 m) and 4 by
        // 0.004-0.016 deg farther, for no measurable time.
        const Picked first = picked();
        const int k = notch[0] > kNotch ? 0 : 1;
        const double towards = k == 0 ? -1.0 : 1.0;
        double last = notch[k];
        bool clean = false;
        for (int s = 1; s <= 6 && !clean; ++s) {
          const double g_s = first.gam + towards * 0.5 * s / cam.fx;
          if (debug_) say("notched: scan about %.5f", g_s);
          const int rc_s = scan_and_pick(g_s);
          clean = rc_s == 0 && d_w_luma > 0 && notch[0] <= kNotch && notch[1] <= kNotch;
          if (notch[k] >= last) break;  // not the axis: the background's own structure
          last = notch[k];
        }
        if (!clean) restore(first);
      }
    }
  }
  // The seed's centre is no axis; a merged seed's zones are no silhouette.
  if ((no_limbs || merged_seed_) && d_w_luma < 0) return reject(Rejection::NoSilhouette);
  // A pass on the luma limbs (a second one, verified by them: every test of a pass, the ID
  // included, runs again on its columns); into det when it holds.
  auto on_luma_limbs = [&]() {
    const double limbs[2] = {luma_limb[0], luma_limb[1]};
    Detection dk;
    if (debug_) say("again on the luma limbs %.5f %.5f", limbs[0], limbs[1]);
    if (!measure(T, B, dk, limbs, true)) return false;
    det = dk;
    return true;
  };
  if (outer_unsound) {
    // The columns (about the seed's centre, or a second pass's trusted limb) missed the
    // mark on one side. When both luma limbs agree with the rings' distance they are the
    // silhouette: measure again on them. On 30,000 cached frames (seeds 2025-2027): 98
    // more marks read within 4 m (7 of them from second passes), no wrong ID and no false
    // detection; every bad azimuth among them (3 beyond 3.9 m) is flagged by its
    // azimuth margin.
    return (d_w_luma > 0 && on_luma_limbs()) || reject(Rejection::OuterColumnsMissed);
  }
  enter(Stage::Range);
  if (gam != gamma) {
    // The distance again with the refined axis.
    const double d2 = axis_distance(gam);
    if (d2 > 0) d = d2;
  }
  const double mismatch = std::abs((d_w_luma > 0 && gam != gamma ? d_w_luma : d_width) / d - 1.0);
  if (!forced && d_w_luma > 0 && gam != gamma && std::abs(d_width / d - 1.0) > cfg.max_width_mismatch) {
    // Both luma limbs agree with the rings' distance, but the colour silhouette the
    // columns were laid on does not (a blue box against the bottom zone and a dark one
    // behind the top: colour limbs 6.6 m apart on a 2.6 m mark). The columns then cover
    // only the middle of the face, +-20 deg, where the azimuth pattern is ambiguous (one
    // read 143 deg off). Measure again on the luma limbs; keep this pass if that fails.
    std::copy(cols.begin(), cols.begin() + ncol, cols_first_.begin());
    if (on_luma_limbs()) return true;
    std::copy(cols_first_.begin(), cols_first_.begin() + ncol, cols.begin());
  }
  if (debug_) say("cand uc=%d d_width=%.3f d=%.3f gamma=%.4f nd=%d limbs=%d,%d forced=%d", uc, d_width, d, gamma, nd,
                          zn[0][0] + zn[1][0], zn[0][1] + zn[1][1], forced != nullptr);
  if (!forced && gam == gamma && (mismatch > 0.5 * cfg.max_width_mismatch || missing_side >= 0)) {
    // The silhouette disagrees with the height (or one limb is missing): one colour zone
    // merged with a background of its colour on one side, or the mark is cut or
    // occluded. The distance from the rings is sound; trust one limb at a time, with the
    // width that distance implies, and keep a pass only when every column decodes (the
    // outer ones sample the background if the trusted limb was the wrong one). Between
    // half the tolerance and the tolerance, the first measurement stands if neither
    // second pass does.
    const bool unsound = mismatch > cfg.max_width_mismatch || missing_side >= 0;
    if (!(d > 1.02 * r)) return reject(Rejection::RangeUnsound);
    const double dd = std::asin(r / d);
    Detection best;
    bool ok = false;
    std::copy(cols.begin(), cols.begin() + ncol, cols_first_.begin());
    for (int k = 0; k < 2; ++k) {
      // The side's luma limb when it was found (the end of the ring pattern, whatever
      // the background), else its colour limb.
      const bool luma = !std::isnan(luma_limb[k]);
      if (k == missing_side && !luma) continue;
      const double lk = luma ? luma_limb[k] : th_side[k];
      const double g_k = k == 0 ? lk + dd : lk - dd;
      const double limbs[2] = {g_k - dd, g_k + dd};
      Detection dk;
      if (measure(T, B, dk, limbs) && (!ok || dk.quality > best.quality)) {
        best = dk;
        ok = true;
      }
    }
    if (ok) {
      det = best;
      return true;
    }
    if (unsound) return reject(Rejection::RangeUnsound);
    std::copy(cols_first_.begin(), cols_first_.begin() + ncol, cols.begin());  // the first pass's
    // A suspect silhouette whose second passes failed keeps its first measurement only
    // on a clear read: a 3.6 m mark behind an occluder, squeezed by a registration at the
    // edge of the search, passed as another ID at 4.3 m with margin 0.122.
    if (margin < 1.5 * cfg.min_id_margin) return reject(Rejection::RangeUnsound);
  }

  enter(Stage::Azimuth);
  // --- Azimuth (section 7): edge fractions in both zones, robust 1-D fit over alpha. ---
  const double Ax2 = d * std::cos(gam), Ay2 = d * std::sin(gam);
  const double c0 = s.coarse_top(), c1 = c0 + s.coarse_zone, f0 = s.fine_top(), f1 = f0 + s.fine_zone;
  int nfit = 0;
  for (int c = 0; c < ncol; ++c) {
    Column& col = cols[c];
    col.f_coarse = col.f_fine = -1;
    if (!col.valid) continue;
    // Surface angle of this line for the refined distance: ray-circle intersection.
    {
      const double ux = std::cos(col.theta), uy = std::sin(col.theta);
      const double proj = ux * Ax2 + uy * Ay2;
      const double disc = r * r - (d * d - proj * proj);
      if (disc < 0) {
        col.valid = false;
        continue;
      }
      const double rho = proj - std::sqrt(disc);
      const double qx = rho * ux - Ax2, qy = rho * uy - Ay2;  // axis -> surface point
      const double vx = -std::cos(gam), vy = -std::sin(gam);  // axis -> camera
      const double rx = -std::sin(gam), ry = std::cos(gam);   // viewer's right
      col.psi = std::atan2(qx * rx + qy * ry, qx * vx + qy * vy);
    }
    auto idx = [&](double Y) { return (col.a + col.b * Y - col.y0) / col.dy; };
    // Coarse: dark hangs from the top colour; first dark -> light crossing going down.
    if (s.coarse_zone > 0) {
      const int i0 = std::max(1, static_cast<int>(idx(c0 + 0.3 * s.edge_margin * s.coarse_zone)));
      const int i1 = std::min(col.n - 1, static_cast<int>(idx(c1 + 0.6 * s.guard_top)));
      for (int i = i0; i <= i1; ++i) {
        const double l0 = col.lum[i - 1] - col.thr, l1 = col.lum[i] - col.thr;
        if (l0 < 0 && l1 >= 0) {
          const double y = col.y0 + (i - 1 + l0 / (l0 - l1)) * col.dy;
          col.f_coarse = ((y - col.a) / col.b - c0) / s.coarse_zone;
          break;
        }
      }
    }
    // Fine: dark stands on the bottom colour; first light -> dark crossing going up.
    {
      const int i1 = std::min(col.n - 1, static_cast<int>(idx(f1 - 0.3 * s.edge_margin * s.fine_zone)));
      const int i0 = std::max(1, static_cast<int>(idx(f0 - 0.6 * s.guard_bottom)));
      for (int i = i1; i > i0; --i) {
        const double l1 = col.lum[i] - col.thr, l0 = col.lum[i - 1] - col.thr;
        if (l1 < 0 && l0 >= 0) {
          const double y = col.y0 + (i - 1 + l0 / (l0 - l1)) * col.dy;
          col.f_fine = (f1 - (y - col.a) / col.b) / s.fine_zone;
          break;
        }
      }
    }
    if (col.f_coarse >= 0 || col.f_fine >= 0) ++nfit;
  }
  if (nfit < std::max(5, static_cast<int>(cfg.min_azimuth_inliers * ncol))) return reject(Rejection::FewAzimuthColumns);
  // Residuals in units of a cap: 1 px, or 5 % of the zone on near marks (where the
  // edges are many pixels long and a pixel is a small error); truncated at 1.
  // The grid below steps 2 deg, and the coded pattern's steepest slope (15 deg) moves the
  // edge by 5 % of the zone per degree: with the fit's cap a near mark's true azimuth,
  // up to 1 deg from the nearest grid point, has its columns at the truncation there, and
  // a wrong azimuth where a third of them fit by chance costs less (a 0.71 m mark at
  // 317 deg: the grid's best 75 deg off with 16 of 36 inliers, 0.2 of its cost at the
  // truth after refinement). The grid therefore scores with twice the cap, under which
  // every column within 1 deg of the truth costs at most a quarter.
  const double trunc2 = 1.0;
  auto scaled = [](double frac_err, double zone_h_px, double cap) { return frac_err * zone_h_px / std::max(1.0, cap * zone_h_px); };
  auto cost = [&](double alpha, int* inl, double cap) {
    double acc = 0;
    int in = 0;
    for (int c = 0; c < ncol; ++c) {
      const Column& col = cols[c];
      if (!col.valid) continue;
      const double a = alpha + col.psi;
      if (col.f_coarse >= 0) {
        const double e = scaled(col.f_coarse - coarse_fraction(s, a), s.coarse_zone * col.zone_px, cap);
        const double e2 = std::min(e * e, trunc2);
        acc += e2;
        in += e2 < trunc2 ? 1 : 0;
      }
      if (col.f_fine >= 0) {
        const double e = scaled(col.f_fine - fine_at(a), s.fine_zone * col.zone_px, cap);
        const double e2 = std::min(e * e, trunc2);
        acc += e2;
        in += e2 < trunc2 ? 1 : 0;
      }
    }
    if (inl) *inl = in;
    return acc;
  };
  // Coarse grid (2 deg: well inside one zigzag tooth), then two local refinements.
  double grid_cost[180];
  for (int k = 0; k < 180; ++k) grid_cost[k] = cost(kTau * k / 180.0, nullptr, kGridCap);
  auto refine = [&](double* a_best, double* c_best) {
    for (double step : {0.25 * kPi / 180, 0.03 * kPi / 180}) {
      const double centre = *a_best;
      for (int k = -8; k <= 8; ++k) {
        const double a = centre + k * step;
        const double cst = cost(a, nullptr, kFitCap);
        if (cst < *c_best) {
          *c_best = cst;
          *a_best = a;
        }
      }
    }
  };
  const int k1 = static_cast<int>(std::min_element(grid_cost, grid_cost + 180) - grid_cost);
  double best_a = kTau * k1 / 180.0, best_c = cost(best_a, nullptr, kFitCap);  // the fit's cap from here on
  refine(&best_a, &best_c);
  // The azimuth's margin: how much worse the best fit 20 deg or more away is. Far marks'
  // fine zones are 3-4 px tall, where the coded pattern's smallest spread under a shift
  // (0.09 of the zone) is a third of a pixel, so another part of the pattern can fit as
  // well: reads more than 6 deg off had margins under 0.05 (18 of 25 in 3,000 cached
  // rooms, all beyond 3 m), reads within 6 deg a median of 0.25.
  double second_a = 0, second_c = 1e18;
  for (int k = 0; k < 180; ++k)
    if (std::abs(wrappi(kTau * k / 180.0 - best_a)) >= 20 * kPi / 180 && grid_cost[k] < second_c) {
      second_c = grid_cost[k];
      second_a = kTau * k / 180.0;
    }
  if (second_c < 1e17) {
    second_c = cost(second_a, nullptr, kFitCap);
    refine(&second_a, &second_c);
  }
  int inliers = 0;
  cost(best_a, &inliers, kFitCap);
  if (debug_) for (int c = 0; c < ncol; ++c) if (cols[c].valid) say("col %d psi=%.4f fc=%.4f ff=%.4f zpx=%.2f", c, cols[c].psi, cols[c].f_coarse, cols[c].f_fine, cols[c].zone_px);
  int nmeas = 0;
  for (int c = 0; c < ncol; ++c)
    if (cols[c].valid) nmeas += (cols[c].f_coarse >= 0) + (cols[c].f_fine >= 0);
  const double inlier_frac = nmeas ? static_cast<double>(inliers) / nmeas : 0.0;
  if (inlier_frac < cfg.min_azimuth_inliers) return reject(Rejection::AzimuthInliers);
  det.azimuth_margin = second_c < 1e17 && nmeas ? std::max(0.0, second_c - best_c) / nmeas : 0.0;

  if (debug_) say("final id=%d margin=%.3f rms=%.3f d=%.2f", id, margin, rms, d);
  det.id = id;
  det.distance = d;
  det.bearing = wrappi(-gam);
  det.azimuth = wrap2pi(best_a);
  // The image box of the cylinder as measured (axis, distance, extent), not of the seed's
  // blobs: a zone merged with clutter or with the next robot's zone would widen it, and
  // the box decides which overlapping candidates are one mark.
  {
    const double zf = (d - r) * std::cos(gam);  // depth of the front line, where yn_* were read
    const double Yt = yn_top * zf, Yb2 = yn_bot * zf;
    const double ax = d * std::sin(gam), az = d * std::cos(gam);
    const double pv = std::acos(std::min(1.0, r / d));
    double u0 = 1e9, u1 = -1e9, v0 = 1e9, v1 = -1e9;
    for (int i = 0; i <= 8; ++i) {
      const double p = gam + kPi + pv * (i / 4.0 - 1.0);  // surface angle seen from the axis
      const double px = ax + r * std::sin(p), pz = az + r * std::cos(p);
      if (!(pz > 1e-6)) continue;
      for (const double Y : {Yt, Yb2}) {
        double u, v;
        cam.project_normalized(px / pz, Y / pz, &u, &v);
        if (!std::isfinite(u) || !std::isfinite(v)) continue;
        u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
      }
    }
    if (!(u1 > u0 && v1 > v0)) return reject(Rejection::EmptyBox);
    const int bx0 = static_cast<int>(std::floor(u0)), by0 = static_cast<int>(std::floor(v0));
    det.box = cv::Rect(bx0, by0, static_cast<int>(std::ceil(u1)) - bx0, static_cast<int>(std::ceil(v1)) - by0) &
              cv::Rect(0, 0, img->cols, img->rows);
  }
  det.quality = std::clamp(margin / 0.6, 0.0, 1.0) * inlier_frac *
                std::clamp(1.0 - mismatch / cfg.max_width_mismatch, 0.0, 1.0);
  if (debug_) say("accept id %d distance %.3f m quality %.2f", det.id, det.distance, det.quality);
  return true;
}

void MarkDetector::Impl::detect(const cv::Mat& bgr, std::vector<Detection>& out) {
  out.clear();
  if (bgr.empty() || bgr.rows < 8 || bgr.cols < 8) return;
  img = &bgr;
  failed_extents_.clear();
  enter(Stage::ColourZones);
  classify(bgr);
  if (debug_) {
    sink_->image(Stage::ColourZones, "top", mask_top);
    sink_->image(Stage::ColourZones, "bottom", mask_bottom);
  }
  enter(Stage::Blobs);
  find_blobs(mask_top, tops);
  find_blobs(mask_bottom, bottoms);
  if (debug_) {
    for (const Blob& b : tops) say("top blob [%d,%d]x[%d,%d] area %d", b.x0, b.x1, b.y0, b.y1, b.area);
    for (const Blob& b : bottoms) say("bottom blob [%d,%d]x[%d,%d] area %d", b.x0, b.x1, b.y0, b.y1, b.area);
  }
  enter(Stage::Seeds);
  cand.clear();
  for (const SeedPass pass : kSeedPasses) {
    say("seed pass %s", pass_name(pass));
    switch (pass) {
      case SeedPass::Pairs: seed_pairs(); break;
      case SeedPass::LoneBottoms: seed_lone_bottoms(); break;
      case SeedPass::MergedZones: seed_merged_zones(); break;
    }
  }
  enter(Stage::Suppression);
  det::suppress(cand, out);
  for (const Detection& d : out) say("detection id %d distance %.4f m bearing %.5f azimuth %.4f", d.id, d.distance, d.bearing, d.azimuth);
  enter(Stage::kCount);
  img = nullptr;
}

MarkDetector::MarkDetector(const Camera& camera, const MarkSpec& spec, const DetectorParameters& parameters) {
  camera.validate();
  spec.validate();
  parameters.validate();
  impl_ = std::make_unique<Impl>(camera, spec, parameters);
  if (std::getenv("FORMATION_MARK_DEBUG") != nullptr) set_debug(debug_to_stderr());
}
MarkDetector::~MarkDetector() = default;
MarkDetector::MarkDetector(MarkDetector&&) noexcept = default;
MarkDetector& MarkDetector::operator=(MarkDetector&&) noexcept = default;

void MarkDetector::detect(const cv::Mat& bgr, std::vector<Detection>& out) {
  if (!bgr.empty() && bgr.type() != CV_8UC3)
    throw Error("image: expected 8-bit BGR (CV_8UC3), got type " + std::to_string(bgr.type()));
  const auto t0 = std::chrono::steady_clock::now();
  impl_->stage_times_.fill(0.0);
  if (impl_->sink_) impl_->sink_->begin_frame(impl_->frame_);
  ++impl_->frame_;
  impl_->detect(bgr, out);
  impl_->last_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::vector<Detection> MarkDetector::detect(const cv::Mat& bgr) {
  std::vector<Detection> out;
  detect(bgr, out);
  return out;
}

const Camera& MarkDetector::camera() const noexcept { return impl_->cam; }
const MarkSpec& MarkDetector::spec() const noexcept { return impl_->spec; }
const DetectorParameters& MarkDetector::parameters() const noexcept { return impl_->cfg; }
double MarkDetector::last_time() const noexcept { return impl_->last_time; }
const std::array<double, kStageCount>& MarkDetector::last_stage_times() const noexcept { return impl_->stage_times_; }
const RejectionCounts& MarkDetector::reject_counts() const noexcept { return impl_->rejects; }
void MarkDetector::set_debug(std::shared_ptr<DetectorDebug> sink) {
  impl_->sink_ = std::move(sink);
  impl_->debug_ = impl_->sink_ != nullptr;
}

}  // namespace formation
