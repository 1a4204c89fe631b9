// Azimuth (docs/mark.md, "Azimuth"): per column, the edge fractions of the coarse and
// fine zones (where their dark part ends); a robust 1-D fit of the layout's fractions over
// the azimuth alpha (a 2 deg grid, then two local refinements), and the margin to the best
// fit 20 deg or more away. Then the detection: its image box from the measured cylinder
// and its quality.
#include <algorithm>
#include <cmath>

#include "detector/impl.hpp"

namespace formation {
using namespace det;

// Column col's edge fractions for the refined distance and axis: its surface angle psi
// (ray-circle intersection), f_coarse and f_fine (-1: none). False when the ray misses.
bool MarkDetector::Impl::edge_fractions(const Pass& p, Column& col) const {
  const MarkSpec& s = spec;
  const double r = s.radius_m, d = p.d, gam = p.gam;
  const double Ax2 = d * std::cos(gam), Ay2 = d * std::sin(gam);
  const double c0 = s.coarse_top(), c1 = c0 + s.coarse_zone, f0 = s.fine_top(), f1 = f0 + s.fine_zone;
  {
    const double ux = std::cos(col.theta), uy = std::sin(col.theta);
    const double proj = ux * Ax2 + uy * Ay2;
    const double disc = r * r - (d * d - proj * proj);
    if (disc < 0) return false;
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
  return true;
}

// The fit's robust cost at azimuth alpha: residuals in units of a cap (1 px, or `cap` of
// the zone on near marks, where a pixel is a small error), squared and truncated at 1;
// *inl (if given): the measurements under the truncation.
double MarkDetector::Impl::azimuth_cost(const Pass& p, double alpha, int* inl, double cap) const {
  const MarkSpec& s = spec;
  constexpr double trunc2 = 1.0;
  auto scaled = [](double frac_err, double zone_h_px, double cp) { return frac_err * zone_h_px / std::max(1.0, cp * zone_h_px); };
  double acc = 0;
  int in = 0;
  for (int c = 0; c < p.ncol; ++c) {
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
}

// Two local refinements (0.25 deg, then 0.03 deg steps) of *a_best at the fit's cap.
void MarkDetector::Impl::refine_azimuth(const Pass& p, double* a_best, double* c_best) const {
  for (double step : {0.25 * kPi / 180, 0.03 * kPi / 180}) {
    const double centre = *a_best;
    for (int k = -8; k <= 8; ++k) {
      const double a = centre + k * step;
      const double cst = azimuth_cost(p, a, nullptr, kFitCap);
      if (cst < *c_best) {
        *c_best = cst;
        *a_best = a;
      }
    }
  }
}

std::optional<Rejection> MarkDetector::Impl::azimuth(Pass& p, Detection& det) {
  const int ncol = p.ncol;
  int nfit = 0;
  for (int c = 0; c < ncol; ++c) {
    Column& col = cols[c];
    col.f_coarse = col.f_fine = -1;
    if (!col.valid) continue;
    if (!edge_fractions(p, col)) {
      col.valid = false;
      continue;
    }
    if (col.f_coarse >= 0 || col.f_fine >= 0) ++nfit;
  }
  if (nfit < std::max(5, static_cast<int>(cfg.min_azimuth_inliers * ncol))) return Rejection::FewAzimuthColumns;
  // The grid steps 2 deg (well inside one zigzag tooth), and the coded pattern's steepest
  // slope moves the edge by 5 % of the zone per degree: the grid scores with twice the
  // fit's cap (kGridCap), under which every column within 1 deg of the truth costs at
  // most a quarter.
  double grid_cost[180];
  for (int k = 0; k < 180; ++k) grid_cost[k] = azimuth_cost(p, kTau * k / 180.0, nullptr, kGridCap);
  const int k1 = static_cast<int>(std::min_element(grid_cost, grid_cost + 180) - grid_cost);
  double best_a = kTau * k1 / 180.0, best_c = azimuth_cost(p, best_a, nullptr, kFitCap);  // the fit's cap from here on
  refine_azimuth(p, &best_a, &best_c);
  // The azimuth's margin: how much worse the best fit 20 deg or more away is (far marks'
  // fine zones are 3-4 px tall, where another part of the pattern can fit as well).
  double second_a = 0, second_c = 1e18;
  for (int k = 0; k < 180; ++k)
    if (std::abs(wrappi(kTau * k / 180.0 - best_a)) >= 20 * kPi / 180 && grid_cost[k] < second_c) {
      second_c = grid_cost[k];
      second_a = kTau * k / 180.0;
    }
  if (second_c < 1e17) {
    second_c = azimuth_cost(p, second_a, nullptr, kFitCap);
    refine_azimuth(p, &second_a, &second_c);
  }
  int inliers = 0;
  azimuth_cost(p, best_a, &inliers, kFitCap);
  if (debug_)
    for (int c = 0; c < ncol; ++c)
      if (cols[c].valid)
        say("col %d psi=%.4f fc=%.4f ff=%.4f zpx=%.2f", c, cols[c].psi, cols[c].f_coarse, cols[c].f_fine, cols[c].zone_px);
  int nmeas = 0;
  for (int c = 0; c < ncol; ++c)
    if (cols[c].valid) nmeas += (cols[c].f_coarse >= 0) + (cols[c].f_fine >= 0);
  const double inlier_frac = nmeas ? static_cast<double>(inliers) / nmeas : 0.0;
  if (inlier_frac < cfg.min_azimuth_inliers) return Rejection::AzimuthInliers;
  det.azimuth_margin = second_c < 1e17 && nmeas ? std::max(0.0, second_c - best_c) / nmeas : 0.0;
  if (debug_) say("final id=%d margin=%.3f rms=%.3f d=%.2f", p.id, p.margin, p.rms, p.d);
  det.id = p.id;
  det.distance = p.d;
  det.bearing = wrappi(-p.gam);
  det.azimuth = wrap2pi(best_a);
  if (!image_box(p, det.box)) return Rejection::EmptyBox;
  det.quality = std::clamp(p.margin / 0.6, 0.0, 1.0) * inlier_frac *
                std::clamp(1.0 - p.mismatch / cfg.max_width_mismatch, 0.0, 1.0);
  if (debug_) say("accept id %d distance %.3f m quality %.2f", det.id, det.distance, det.quality);
  return std::nullopt;
}

// The image box of the cylinder as measured (axis, distance, extent), not of the seed's
// blobs: a zone merged with clutter or with the next robot's zone would widen it, and the
// box decides which overlapping candidates are one mark. False when empty.
bool MarkDetector::Impl::image_box(const Pass& p, cv::Rect& box) const {
  const double r = spec.radius_m, d = p.d, gam = p.gam;
  const double zf = (d - r) * std::cos(gam);  // depth of the front line, where yn_* were read
  const double Yt = p.yn_top * zf, Yb2 = p.yn_bot * zf;
  const double ax = d * std::sin(gam), az = d * std::cos(gam);
  const double pv = std::acos(std::min(1.0, r / d));
  double u0 = 1e9, u1 = -1e9, v0 = 1e9, v1 = -1e9;
  for (int i = 0; i <= 8; ++i) {
    const double q = gam + kPi + pv * (i / 4.0 - 1.0);  // surface angle seen from the axis
    const double px = ax + r * std::sin(q), pz = az + r * std::cos(q);
    if (!(pz > 1e-6)) continue;
    for (const double Y : {Yt, Yb2}) {
      double u, v;
      cam.project_normalized(px / pz, Y / pz, &u, &v);
      if (!std::isfinite(u) || !std::isfinite(v)) continue;
      u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
    }
  }
  if (!(u1 > u0 && v1 > v0)) return false;
  const int bx0 = static_cast<int>(std::floor(u0)), by0 = static_cast<int>(std::floor(v0));
  box = cv::Rect(bx0, by0, static_cast<int>(std::ceil(u1)) - bx0, static_cast<int>(std::ceil(v1)) - by0) &
        cv::Rect(0, 0, img->cols, img->rows);
  return true;
}

}  // namespace formation
