// The ring decoder's near model: tables and the codeword fit (ring_decoder.hpp).
#include "detector/ring_decoder.hpp"

#include <algorithm>
#include <cmath>

#include "detector_kernel.hpp"

namespace formation::det {

static_assert(kCodes % kernel::kCodeBlock == 0, "the codeword tables need no padding");

RingDecoder::RingDecoder() {
  for (int id = 0; id <= MarkSpec::kMaxId; ++id) {
    codebook_.push_back(mark_rings(id));
    uint16_t mask = 0;
    for (int k = 0; k < MarkSpec::kRings; ++k) mask |= static_cast<uint16_t>(codebook_.back()[k] ? 1u << k : 0u);
    code_mask_.push_back(mask);
  }
  // Predicted normalised ring samples of every codeword for a few blur leak levels.
  models_.resize(codebook_.size() * kAlphas);
  for (size_t id = 0; id < codebook_.size(); ++id)
    for (int ai = 0; ai < kAlphas; ++ai) {
      const double alpha = kAlphaStep * ai;
      const auto& c = codebook_[id];
      LeakModel& m = models_[id * kAlphas + ai];
      double sp = 0, spp = 0;
      for (int k = 0; k < MarkSpec::kRings; ++k) {
        const double left = k > 0 ? c[k - 1] : 0.0, right = k + 1 < MarkSpec::kRings ? c[k + 1] : 0.0;
        m.pred[k] = 1.0 - 2.0 * ((1 - 2 * alpha) * c[k] + alpha * (left + right));
        sp += m.pred[k];
        spp += m.pred[k] * m.pred[k];
      }
      m.sp = sp;
      m.spp = spp;
      const double den = MarkSpec::kRings * spp - sp * sp;
      m.inv_den = den > 1e-9 ? 1.0 / den : 0.0;
    }
  fit_sp_.resize(kAlphas * kCodes);
  fit_spp_.resize(kAlphas * kCodes);
  fit_inv_den_.resize(kAlphas * kCodes);
  for (int ai = 0; ai < kAlphas; ++ai) {
    const double alpha = kAlphaStep * ai;
    fit_cb_[ai] = 2.0 * (1.0 - 2.0 * alpha);
    fit_cn_[ai] = 2.0 * alpha;
    for (int id = 0; id < kCodes; ++id) {
      const LeakModel& m = models_[id * kAlphas + ai];
      fit_sp_[ai * kCodes + id] = m.sp;
      fit_spp_[ai * kCodes + id] = m.spp;
      fit_inv_den_[ai * kCodes + id] = m.inv_den;
    }
  }
}

// The leak model's fit of codeword cid at leak level ai, given the reads' sums sv, svv and
// their product svp with its prediction.
double RingDecoder::leak_residual(int cid, int ai, double svp, double sv, double svv) const {
  constexpr double n = MarkSpec::kRings;
  const LeakModel& mdl = models_[cid * kAlphas + ai];
  return kernel::bounded_fit_residual((n * svp - mdl.sp * sv) * mdl.inv_den, n, sv, svv, mdl.sp, mdl.spp, svp);
}

int RingDecoder::decode(const double* vv, double* margin, double* rms_out, int* alpha_out) const {
  constexpr int n = MarkSpec::kRings;
  double sv = 0, svv = 0;
  for (int k = 0; k < n; ++k) {
    sv += vv[k];
    svv += vv[k] * vv[k];
  }
  // sum_k v_k pred_k = sv - 2 (1 - 2 alpha) B - 2 alpha N, where B sums the samples over
  // the codeword's black rings and N sums each black ring's neighbours' samples: both
  // from tables over the code's upper and lower ring halves (4 lookups per codeword
  // instead of 13 products per codeword and leak level).
  double tb_lo[1 << kLoRings], tb_hi[1 << (n - kLoRings)], tn_lo[1 << kLoRings], tn_hi[1 << (n - kLoRings)];
  double w[n];
  for (int k = 0; k < n; ++k) w[k] = (k > 0 ? vv[k - 1] : 0.0) + (k + 1 < n ? vv[k + 1] : 0.0);
  tb_lo[0] = tn_lo[0] = tb_hi[0] = tn_hi[0] = 0;
  for (int m = 1; m < (1 << kLoRings); ++m) {
    const int k = __builtin_ctz(m);
    tb_lo[m] = tb_lo[m & (m - 1)] + vv[k];
    tn_lo[m] = tn_lo[m & (m - 1)] + w[k];
  }
  for (int m = 1; m < (1 << (n - kLoRings)); ++m) {
    const int k = kLoRings + __builtin_ctz(m);
    tb_hi[m] = tb_hi[m & (m - 1)] + vv[k];
    tn_hi[m] = tn_hi[m & (m - 1)] + w[k];
  }
  double sb[kCodes], sn[kCodes], id_best[kCodes];
  for (int id = 0; id < kCodes; ++id) {
    const uint16_t mask = code_mask_[id];
    const int lo = mask & ((1 << kLoRings) - 1), hi = mask >> kLoRings;
    sb[id] = tb_lo[lo] + tb_hi[hi];
    sn[id] = tn_lo[lo] + tn_hi[hi];
  }
  kernel::CodeFitArgs fa;
  fa.n_codes = kCodes;
  fa.n_alphas = kAlphas;
  fa.n = n;
  fa.sp = fit_sp_.data();
  fa.spp = fit_spp_.data();
  fa.inv_den = fit_inv_den_.data();
  fa.cb = fit_cb_;
  fa.cn = fit_cn_;
  fa.sb = sb;
  fa.sn = sn;
  fa.sv = sv;
  fa.svv = svv;
  fa.best = id_best;
  kernel::fit_codes(fa);
  double best = 1e18, second = 1e18;
  int best_id = -1;
  for (int id = 0; id < kCodes; ++id) {
    if (id_best[id] < best) {
      second = best;
      best = id_best[id];
      best_id = id;
    } else if (id_best[id] < second) {
      second = id_best[id];
    }
  }
  // The winner's leak level (the first that fits it best, as the fits were scanned).
  int best_alpha = 0;
  if (alpha_out && best_id >= 0) {
    double b = 1e18;
    for (int ai = 0; ai < kAlphas; ++ai) {
      const double svp = sv - fit_cb_[ai] * sb[best_id] - fit_cn_[ai] * sn[best_id];
      const double res = leak_residual(best_id, ai, svp, sv, svv);
      if (res < b) {
        b = res;
        best_alpha = ai;
      }
    }
  }
  best = std::max(best, 0.0);
  second = std::max(second, 0.0);
  *rms_out = std::sqrt(best / n);
  *margin = std::sqrt(second / n) - std::sqrt(best / n);
  if (alpha_out) *alpha_out = best_alpha;
  return best_id;
}

double RingDecoder::code_rms(const double* vv, int cid) const {
  constexpr int n = MarkSpec::kRings;
  double sv = 0, svv = 0;
  for (int k = 0; k < n; ++k) {
    sv += vv[k];
    svv += vv[k] * vv[k];
  }
  double bestr = 1e18;
  for (int ai = 0; ai < kAlphas; ++ai) {
    const double* pred = models_[cid * kAlphas + ai].pred;
    double svp = 0;
    for (int k = 0; k < n; ++k) svp += vv[k] * pred[k];
    bestr = std::min(bestr, leak_residual(cid, ai, svp, sv, svv));
  }
  return std::sqrt(std::max(0.0, bestr) / n);
}

}  // namespace formation::det
