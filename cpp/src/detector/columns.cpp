// Columns (docs/mark.md, "Columns"): vertical lines of the cylinder at surface angles
// psi across the visible face, each sampled into luma and red / blue chroma profiles,
// and each given a vertical mapping y_n = a + b Y from its two colour edges (ID-free).
#include <algorithm>
#include <cmath>

#include "detector/impl.hpp"

namespace formation {
using namespace det;

namespace {
// A column's vertical mapping y_n = a + b Y from its colour edges at samples er, eb.
void map_edges(Column& col, double er, double eb, double Yr, double Yb) {
  const double yr = col.y0 + er * col.dy, yb = col.y0 + eb * col.dy;
  col.b = (yb - yr) / (Yb - Yr);
  col.a = yr - col.b * Yr;
}
}  // namespace

// Samples column `col` (its x_n, y0, dy, n set) and finds its colour edges; false when it
// leaves the image over the mark or has no clear edge. zr: its depth scale.
bool MarkDetector::Impl::sample_column(const Pass& p, Column& col, double zr, int i_in0, int i_in1, double* er_out,
                                       double* eb_out) const {
  const MarkSpec& s = spec;
  const double Yr = s.top_colour, Yb = 1.0 - s.bottom_colour;
  const double yn_top = p.yn_top, yn_bot = p.yn_bot;
  const int nsamp = col.n;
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
  if (first < 0 || first > i_in0 || last < i_in1) return false;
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
  if (ir1 <= ir0 || ib1 <= ib0) return false;
  // A zone is there at the plateau chroma, or at half the contrast the extent measured
  // for it where it was fitted (a dim mark's zones read a few grey levels).
  const float min_plateau = plateau_chroma();
  const float min_r = p.contrast_top > 0 ? std::min(min_plateau, static_cast<float>(0.5 * p.contrast_top)) : min_plateau;
  const float min_b = p.contrast_bottom > 0 ? std::min(min_plateau, static_cast<float>(0.5 * p.contrast_bottom)) : min_plateau;
  float pr = 0, pb = 0;
  for (int i = ir0; i <= ir1; ++i) pr = std::max(pr, col.red[i]);
  for (int i = ib0; i <= ib1; ++i) pb = std::max(pb, col.blue[i]);
  if (pr < min_r || pb < min_b) return false;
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
  if (er < 0 || eb < 0 || eb <= er) return false;
  *er_out = er;
  *eb_out = eb;
  return true;
}

std::optional<Rejection> MarkDetector::Impl::lay_columns(Pass& p) {
  const MarkSpec& s = spec;
  const double r = s.radius_m;
  const double Yr = s.top_colour, Yb = 1.0 - s.bottom_colour;
  const double yn_top = p.yn_top, yn_bot = p.yn_bot, height_px = p.height_px, gamma = p.gamma;
  p.d = p.d_width;
  const double d = p.d;
  const double width_px = 2.0 * std::tan(p.delta) * cam.fx;
  const double psi_vis = std::acos(std::min(1.0, r / d));
  const double psi_max = std::min(65.0 * kPi / 180, psi_vis - 10.0 * kPi / 180);
  p.psi_max = psi_max;
  if (psi_max < 0.3) return Rejection::NarrowFace;
  const int ncol = std::clamp(static_cast<int>(width_px * 0.8), 10, 36);
  p.ncol = ncol;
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
    if (!sample_column(p, col, zr, i_in0, i_in1, &col_er[c], &col_eb[c])) continue;
    map_edges(col, col_er[c], col_eb[c], Yr, Yb);
    col.valid = true;
    ++nvalid;
  }
  p.nvalid = nvalid;
  if (nvalid < std::max(5, ncol / 3)) return Rejection::FewColumns;
  // Far marks (rings under kJointRingPx): one vertical mapping for all columns. Every
  // line's samples are the mark's at the same fractions of its height (each line is
  // scaled by its depth), so the colour edges of all columns fall on one sample position,
  // and the columns' own edges scatter about it by the chroma's half resolution, a pixel
  // or more: each column's rings then sit at another offset, which smears the
  // column-averaged ring profile the code is read from. The edges' mean within
  // kJointWindow samples of their median replaces them (docs/mark_decisions.md).
  p.joint = p.mapping == Mapping::Joint && height_px * s.ring < kJointRingPx;
  if (p.joint) {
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
      if (cols[c].valid) map_edges(cols[c], er, eb, Yr, Yb);
  }
  return std::nullopt;
}

// The debug image of a pass's columns: the seed's neighbourhood (a seed's height around
// it), each column's sampled line drawn on it, green where it has both colour edges,
// red where not, the seed's column blue. Only with a debug sink.
void MarkDetector::Impl::debug_columns(const Pass& p) {
  const int h = std::max(8, p.B.y1 - p.T.y0);
  const cv::Rect roi = cv::Rect(std::min(p.T.x0, p.B.x0) - h, p.T.y0 - h / 2, std::max(p.T.x1, p.B.x1) - std::min(p.T.x0, p.B.x0) + 2 * h, 2 * h) &
                       cv::Rect(0, 0, img->cols, img->rows);
  if (roi.empty()) return;
  cv::Mat out = (*img)(roi).clone();
  auto dot = [&](double u, double v, const cv::Vec3b& c) {
    const int x = static_cast<int>(std::lround(u)) - roi.x, y = static_cast<int>(std::lround(v)) - roi.y;
    if (x >= 0 && y >= 0 && x < out.cols && y < out.rows) out.at<cv::Vec3b>(y, x) = c;
  };
  for (int c = 0; c < p.ncol; ++c) {
    const Column& col = cols[c];
    const cv::Vec3b colour = col.valid ? cv::Vec3b(0, 220, 0) : cv::Vec3b(0, 0, 230);
    for (int i = 0; i < col.n; i += 2) {
      double u, v;
      cam.project_normalized(col.x_n, col.y0 + i * col.dy, &u, &v);
      dot(u, v, colour);
    }
  }
  for (int v = roi.y; v < roi.y + roi.height; ++v) dot(p.uc, v, cv::Vec3b(230, 0, 0));
  sink_->image(Stage::Columns, format("pass%02d", debug_passes_++), out);
}

}  // namespace formation
