// The far-mark ring model (docs/mark.md, "Ring code"): under kFarRingPx a ring's read
// depends on where it falls on the pixel rows (centred on a row it keeps its contrast,
// across two it loses half), which the near model's uniform leak cannot follow. This
// model predicts each read from the rings' coverage of the two rows it is interpolated
// from, under 1 px pixels and a Gaussian blur (kSigmaPx), at the registration and
// +-0.08 ring, and fits every codeword (kernel::fit_codes_far).
#include <algorithm>
#include <cmath>

#include "detector/impl.hpp"
#include "detector_kernel.hpp"

namespace formation {
using namespace det;

// Coverage of read k by ring j (j = n: the region above the guard) at shift sh, averaged
// over four of the columns the reads come from, spread over the face: W[sigma][k][j].
// Returns the columns used.
int MarkDetector::Impl::far_coverage(const Pass& p, double sh, double W[kSigmas][MarkSpec::kRings][MarkSpec::kRings + 1]) const {
  constexpr int n = MarkSpec::kRings;
  const MarkSpec& s = spec;
  const double r0 = s.rings_top(), r1 = s.rings_bottom(), rh = s.ring;
  auto mapY = [&](double Y) { return Y + sh * rh; };
  int nw = 0;
  const int stride = std::max(1, p.ncol / 4);
  for (int c = 0; c < p.ncol; c += stride) {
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
  return nw;
}

// Each codeword's best squared misfit over the blur levels into id_best, for reads vv and
// the coverage W (summed over nw columns).
void MarkDetector::Impl::far_fit(const double* vv, double W[kSigmas][MarkSpec::kRings][MarkSpec::kRings + 1], int nw,
                                 double* id_best) const {
  constexpr int n = MarkSpec::kRings;
  constexpr int kHi = n - kLoRings;
  // The region above the guard is the dark top colour (luma about 0.8 of the way from
  // white to black); below the rings, the fine zone's always-white margin.
  constexpr double d_above = 0.8;
  double sv = 0, svv = 0;
  for (int k = 0; k < n; ++k) {
    sv += vv[k];
    svv += vv[k] * vv[k];
  }
  for (int cid = 0; cid <= MarkSpec::kMaxId; ++cid) id_best[cid] = 1e18;
  for (int b = 0; b < kSigmas; ++b) {
    // Read k predicts pred_k = base_k - L_k(lo) - H_k(hi): base from the region above,
    // L and H twice the coverage by the black rings of the code's upper (0-6) and lower
    // (7-12) halves. The sums the fit needs come from per-half tables; only L_k H_k
    // couples the halves, and only where both reach (k = 4..9).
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
}

// At the current registration and shifted by +-0.08 ring, each codeword's best fit over
// the blur levels; the best codeword over all, and its margin to the best other one at
// any of the three. *out_id stays -1 when nothing fits.
void MarkDetector::Impl::decode_far(const Pass& p, int* out_id, double* out_margin, double* out_rms) const {
  constexpr int n = MarkSpec::kRings;
  RegFit regs[3];
  int nr = 0;
  double id_best[MarkSpec::kMaxId + 1];
  for (int si = -1; si <= 1; ++si) {
    const double sh = 0.08 * si;
    double vv[n];
    if (read_rings(sh, 1.0, vv, 0, p.ncol) == 0) continue;
    double W[kSigmas][n][n + 1] = {};
    const int nw = far_coverage(p, sh, W);
    if (nw == 0) continue;
    far_fit(vv, W, nw, id_best);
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
}

}  // namespace formation
