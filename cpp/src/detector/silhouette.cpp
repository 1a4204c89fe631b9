// Silhouette (docs/mark.md, "Silhouette"): the limbs of the cylinder in the rows of both
// colour zones. The tangent lines are symmetric about the axis direction, so the two
// limbs give the axis (gamma) and the angular half width (delta), hence a distance from
// the width. A first pass measures them; a second pass is given them.
#include <algorithm>
#include <cmath>

#include "detector/impl.hpp"

namespace formation {
using namespace det;

// Limb angles along the rows [va, vb] of one zone (0: top, 1: bottom), both sides, into
// zs[zone][side][...]. A zone's row at the limb differs from its row at the centre when
// the camera is above or below it (the rings image as arcs).
void MarkDetector::Impl::limb_rows(const Pass& p, double va, double vb, int zone, double zs[2][2][256], int zn[2][2]) const {
  const int Hh = img->rows, uc = p.uc;
  const bool red = zone == 0;
  const double w_exp = p.height_px * 2.0 * spec.radius_m / spec.height_m;
  const double d0 = spec.height_m * cam.fy / p.height_px / std::cos(p.g0) + spec.radius_m;
  const double zc0 = (d0 - spec.radius_m) * std::cos(p.g0);
  const double tl0 = std::sqrt(d0 * d0 - spec.radius_m * spec.radius_m);
  int a0 = static_cast<int>(std::ceil(va + 0.6)), b0 = static_cast<int>(std::floor(vb - 0.6));
  if (a0 > b0) a0 = b0 = static_cast<int>(std::lround(0.5 * (va + vb)));
  const bool smooth = vb - va >= 4.5;
  for (int v = std::max(0, a0); v <= std::min(Hh - 1, b0) && zn[zone][0] < 256 && zn[zone][1] < 256; ++v) {
    double xn, yn;
    cam.undistort_pixel(uc, v, &xn, &yn);
    for (int k = 0; k < 2; ++k) {
      const double th = p.g0 + (k ? p.dl0 : -p.dl0);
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
}

std::optional<Rejection> MarkDetector::Impl::silhouette(Pass& p) {
  const double r = spec.radius_m, Hm = spec.height_m;
  const int W = img->cols, Hh = img->rows;
  // Rough geometry for the limb rows, from the height alone.
  double xc_n, yc_n;
  cam.undistort_pixel(p.uc, 0.5 * (p.v_rb + p.v_bt), &xc_n, &yc_n);
  p.g0 = std::atan(xc_n);
  const double d0 = Hm * cam.fy / p.height_px / std::cos(p.g0) + r;
  if (!(d0 > 1.05 * r)) return Rejection::TooSmall;
  p.dl0 = std::asin(r / d0);
  double zs[2][2][256];  // [zone][side][row]: limb angle
  int (&zn)[2][2] = p.zn;
  if (!p.forced) {
    limb_rows(p, p.v_top_px, p.v_rb, 0, zs, zn);
    limb_rows(p, p.v_bt, p.v_bot_px, 1, zs, zn);
  }
  // Per side: both zones agree, or one zone merged with a background of its colour
  // (its edge moves out or vanishes): take the inner one.
  double* th_side = p.th_side;
  int& missing_side = p.missing_side;
  // No limb edge on either side: both zones merged with backgrounds of their colours, or
  // their chroma is too weak at the limbs (dim light, far marks). The silhouette is then
  // the seed's centre and the width its height implies, and the candidate stands only if
  // the luma limbs find both ends of its ring pattern where the rings' distance puts
  // them, and its outer columns carry the codeword (docs/mark.md, "Luma limbs").
  for (int k = 0; k < 2 && !p.forced; ++k) {
    const bool h0 = zn[0][k] > 0, h1 = zn[1][k] > 0;
    if (!h0 && !h1) {
      if (missing_side >= 0) {
        p.no_limbs = true;
        break;
      }
      missing_side = k;
      continue;
    }
    const double m0 = h0 ? median_of(zs[0][k], zn[0][k]) : 0, m1 = h1 ? median_of(zs[1][k], zn[1][k]) : 0;
    if (h0 && h1) {
      if (std::abs(m0 - m1) < 1.2 / cam.fx) th_side[k] = (m0 * zn[0][k] + m1 * zn[1][k]) / (zn[0][k] + zn[1][k]);
      else th_side[k] = k == 0 ? std::max(m0, m1) : std::min(m0, m1);
    } else {
      th_side[k] = h0 ? m0 : m1;
    }
  }
  if (p.forced) {
    th_side[0] = p.forced_limb[0];
    th_side[1] = p.forced_limb[1];
  } else if (p.no_limbs) {
    missing_side = -1;
    th_side[0] = p.g0 - p.dl0;
    th_side[1] = p.g0 + p.dl0;
  } else if (missing_side >= 0) {
    // Provisional: the other limb and the rough width; the second pass fixes it.
    th_side[missing_side] = th_side[1 - missing_side] + (missing_side ? 2.0 : -2.0) * p.dl0;
  }
  const double th_l = th_side[0], th_r = th_side[1];
  p.gamma = 0.5 * (th_l + th_r);  // axis direction, image-right positive
  p.delta = 0.5 * (th_r - th_l);  // half the angular width
  if (!(p.delta > 1e-3 && p.delta < 1.2)) return Rejection::SilhouetteWidth;
  p.d_width = r / std::sin(p.delta);
  // Border: a limb at the image edge means the mark is cut. A limb 2 px inside still has
  // the background beyond it that its edge needs (marks with the right limb 2.4-2.5 px
  // from the border, 0.65-1.2 m away, read within 0.01 % of distance once let through).
  double u_l, u_r, vv;
  cam.project_normalized(std::tan(th_l), p.yn_rb, &u_l, &vv);
  cam.project_normalized(std::tan(th_r), p.yn_rb, &u_r, &vv);
  if (debug_) say("border u %.2f %.2f v %.2f %.2f", u_l, u_r, p.v_top_px, p.v_bot_px);
  if (!(u_l >= 2.0 && u_r <= W - 3.0 && p.v_top_px >= 1.5 && p.v_bot_px <= Hh - 2.5)) return Rejection::CutByBorder;  // NaN too
  return std::nullopt;
}

}  // namespace formation
