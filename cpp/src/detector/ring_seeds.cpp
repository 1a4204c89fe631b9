// Ring seeds (docs/mark.md, "Seeds"): candidates from the rings themselves, for marks the
// colour passes did not find (a zone too dim for the masks, broken into specks by noise,
// or merged with a wall of its colour). The rings are many horizontal edges close
// together: horizontal-edge energy over a small window, relative to the window's luma
// (so that a dim mark counts as a bright one), marks their region; each region that no
// detection covers is measured with the zones placed where the layout puts them, and
// its extent fitted (extent.cpp, zone_edges_fit).
#include <algorithm>
#include <cmath>

#include "detector/impl.hpp"

namespace formation {
using namespace det;

void MarkDetector::Impl::seed_rings() {
  // The map on 2 x 2 bins of the image: luma L, horizontal-edge energy E (the vertical
  // step over two bins less half the horizontal one, at least 0), their sums over windows
  // of kRingWinRows x kRingWinCols bins, and the mask where the energy is at least
  // kRingEnergy of the luma (plus a floor).
  const int H = img->rows / 2, W = img->cols / 2;
  if (H < kRingWinRows + 2 || W < kRingWinCols + 2) return;
  const size_t n = static_cast<size_t>(H) * W;
  ring_luma_.resize(n);
  ring_energy_.resize(n);
  ring_sum_e_.resize(W);
  ring_sum_l_.resize(W);
  float* __restrict L = ring_luma_.data();
  float* __restrict E = ring_energy_.data();
  for (int y = 0; y < H; ++y) {
    const uint8_t* __restrict p0 = img->ptr<uint8_t>(2 * y);
    const uint8_t* __restrict p1 = img->ptr<uint8_t>(2 * y + 1);
    float* __restrict l = L + static_cast<size_t>(y) * W;
    for (int k = 0; k < W; ++k) {
      const int b = p0[6 * k] + p0[6 * k + 3] + p1[6 * k] + p1[6 * k + 3];
      const int g = p0[6 * k + 1] + p0[6 * k + 4] + p1[6 * k + 1] + p1[6 * k + 4];
      const int r = p0[6 * k + 2] + p0[6 * k + 5] + p1[6 * k + 2] + p1[6 * k + 5];
      l[k] = 0.25f * (0.114f * b + 0.587f * g + 0.299f * r);
    }
  }
  std::fill(E, E + W, 0.0f);
  std::fill(E + (H - 1) * static_cast<size_t>(W), E + n, 0.0f);
  for (int y = 1; y + 1 < H; ++y) {
    const float* __restrict up = L + static_cast<size_t>(y - 1) * W;
    const float* __restrict dn = L + static_cast<size_t>(y + 1) * W;
    const float* __restrict mid = L + static_cast<size_t>(y) * W;
    float* __restrict e = E + static_cast<size_t>(y) * W;
    e[0] = e[W - 1] = 0.0f;
    for (int k = 1; k + 1 < W; ++k) {
      const float v = std::abs(dn[k] - up[k]) - 0.5f * std::abs(mid[k + 1] - mid[k - 1]);
      e[k] = v > 0.0f ? v : 0.0f;
    }
  }
  // Column sums over the window's rows as running sums; then kRingWinCols of them.
  float* __restrict ce = ring_sum_e_.data();
  float* __restrict cl = ring_sum_l_.data();
  std::fill(ce, ce + W, 0.0f);
  std::fill(cl, cl + W, 0.0f);
  const int ry = kRingWinRows / 2;
  static_assert(kRingWinCols == 5, "the row sums below are written out for 5 columns");
  for (int y = 0; y < std::min(ry, H); ++y)
    for (int k = 0; k < W; ++k) ce[k] += E[static_cast<size_t>(y) * W + k], cl[k] += L[static_cast<size_t>(y) * W + k];
  ring_mask_.create(H, W, CV_8U);
  const float floor = kRingLumaFloor * kRingWinRows * kRingWinCols;
  for (int y = 0; y < H; ++y) {
    if (y + ry < H) {
      const float* __restrict e = E + static_cast<size_t>(y + ry) * W;
      const float* __restrict l = L + static_cast<size_t>(y + ry) * W;
      for (int k = 0; k < W; ++k) ce[k] += e[k], cl[k] += l[k];
    }
    uint8_t* __restrict m = ring_mask_.ptr<uint8_t>(y);
    m[0] = m[1] = m[W - 2] = m[W - 1] = 0;
    for (int k = 2; k + 2 < W; ++k) {
      const float se = ce[k - 2] + ce[k - 1] + ce[k] + ce[k + 1] + ce[k + 2];
      const float sl = cl[k - 2] + cl[k - 1] + cl[k] + cl[k + 1] + cl[k + 2];
      m[k] = se > kRingEnergy * (sl + floor) ? 255 : 0;
    }
    if (y - ry >= 0) {
      const float* __restrict e = E + static_cast<size_t>(y - ry) * W;
      const float* __restrict l = L + static_cast<size_t>(y - ry) * W;
      for (int k = 0; k < W; ++k) ce[k] -= e[k], cl[k] -= l[k];
    }
  }
  find_blobs(ring_mask_, ring_blobs_);  // x doubled (masks of every other column); rows too:
  for (Blob& R : ring_blobs_) R.y0 *= 2, R.y1 *= 2, R.cy *= 2;
  std::sort(ring_blobs_.begin(), ring_blobs_.end(), [](const Blob& a, const Blob& b) { return a.area > b.area; });
  const MarkSpec& s = spec;
  int tried = 0;
  ring_seed_ = true;
  for (const Blob& R : ring_blobs_) {
    if (tried >= kRingSeeds) break;
    const int h = R.y1 - R.y0, w = R.x1 - R.x0;
    if (h < 10 || w < 8 || covered(0.5 * (R.x0 + R.x1), 0.5 * (R.y0 + R.y1))) continue;
    const double hm = h / kRingShare;  // the mark's height, roughly
    Blob T = R, B = R;
    T.y0 = static_cast<int>(R.y0 - 0.15 * hm);
    T.y1 = static_cast<int>(R.y0 + 0.05 * hm) + 1;
    B.y1 = static_cast<int>(T.y0 + hm) + 1;
    B.y0 = static_cast<int>(B.y1 - s.bottom_colour * hm);
    if (T.y0 < 0 || B.y1 > img->rows) continue;
    T.cx = B.cx = 0.5 * (R.x0 + R.x1);
    T.cy = 0.5 * (T.y0 + T.y1);
    B.cy = 0.5 * (B.y0 + B.y1);
    ++tried;
    if (debug_) say("ring region [%d,%d]x[%d,%d]", R.x0, R.x1, R.y0, R.y1);
    Detection det;
    if (measure_candidate(T, B, det)) cand.push_back(det);
  }
  ring_seed_ = false;
}

}  // namespace formation
