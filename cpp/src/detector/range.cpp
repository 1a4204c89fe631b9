// Range (docs/mark.md, "Range"): with the codeword known, every luminance edge of the
// ring pattern (guard -> first ring, between rings of different colour, last ring ->
// guard) is at a known fraction of the mark's height; a least-squares line through them
// refines each column's vertical mapping, whose scale gives the depth of that line and so
// its range; the distance to the axis is the trimmed mean over the columns facing the
// camera.
#include <algorithm>
#include <cmath>

#include "detector/impl.hpp"

namespace formation {
using namespace det;

// Column col's mapping refitted through the crossings of its threshold nearest the
// ring edges edgesY (sign +1: dark below); false when under 3 are found.
bool MarkDetector::Impl::refit_column(Column& col, const double* edgesY, const int* edgesSign, int ne) const {
  const double rh = spec.ring;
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
      const double q = i - 1 + l0 / (l0 - l1);
      if (std::abs(q - pred) < best) {
        best = std::abs(q - pred);
        pos = q;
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
  if (n < 3) return false;
  const double den = n * sYY - sY * sY;
  if (den < 1e-12) return false;
  col.b = (n * sYy - sY * sy) / den;
  col.a = (sy - col.b * sY) / n;
  return col.b > 0;
}

std::optional<Rejection> MarkDetector::Impl::range(Pass& p) {
  const MarkSpec& s = spec;
  const double r0 = s.rings_top(), r1 = s.rings_bottom(), rh = s.ring;
  const auto rings = mark_rings(p.id);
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
  for (int c = 0; c < p.ncol; ++c) {
    Column& col = cols[c];
    if (!col.valid) continue;
    if (!refit_column(col, edgesY, edgesSign, ne)) {
      col.valid = false;
      continue;
    }
    col.zone_px = col.b * cam.fy;
    // Depth of this line, then the horizontal range to its surface point.
    col.rho = s.height_m / col.b * std::sqrt(1.0 + col.x_n * col.x_n);
  }
  p.d = axis_distance(p, p.gamma);
  if (p.nd < 3) return Rejection::FewRangeColumns;
  return std::nullopt;
}

// The distance to the axis for axis direction g: per column within 40 deg of the facing
// point, the triangle camera-P-A; the trimmed mean (middle half). 0: under 3 columns
// (p.nd: how many).
double MarkDetector::Impl::axis_distance(Pass& p, double g) const {
  const double r = spec.radius_m;
  double dsum[kMaxColumns];
  int nd = 0;
  for (int c = 0; c < p.ncol; ++c) {
    const Column& col = cols[c];
    if (!col.valid || std::abs(col.psi) > 0.7) continue;
    const double phi = col.theta - g;
    const double disc = r * r - col.rho * col.rho * std::sin(phi) * std::sin(phi);
    if (disc >= 0) dsum[nd++] = col.rho * std::cos(phi) + std::sqrt(disc);
  }
  p.nd = nd;
  if (nd < 3) return 0.0;
  std::sort(dsum, dsum + nd);
  double acc = 0;
  for (int i = nd / 4; i < nd - nd / 4; ++i) acc += dsum[i];
  return acc / (nd - 2 * (nd / 4));
}

}  // namespace formation
