// Body of the codeword fits; included by detector_kernel_{generic,avx2}.cpp, each compiled
// with its own instruction set. FORMATION_KERNEL_SUFFIX names the variant.
#include "detector_kernel.hpp"

#define FORMATION_CAT2(a, b) a##b
#define FORMATION_CAT(a, b) FORMATION_CAT2(a, b)

namespace formation {
namespace kernel {

void FORMATION_CAT(fit_codes_, FORMATION_KERNEL_SUFFIX)(const CodeFitArgs& a) noexcept {
  // Locals first: the double stores below could otherwise alias a's own fields.
  const int nc = a.n_codes, na = a.n_alphas;
  const double n = a.n, sv = a.sv, svv = a.svv;
  const double* __restrict sb = a.sb;
  const double* __restrict sn = a.sn;
  double* __restrict best = a.best;
  for (int c = 0; c < nc; ++c) best[c] = 1e18;
  for (int ai = 0; ai < na; ++ai) {
    const double cb = a.cb[ai], cn = a.cn[ai];
    const double* __restrict sp = a.sp + ai * nc;
    const double* __restrict spp = a.spp + ai * nc;
    const double* __restrict inv_den = a.inv_den + ai * nc;
#pragma GCC ivdep
    for (int c = 0; c < nc; ++c) {
      const double svp = sv - cb * sb[c] - cn * sn[c];
      const double r = bounded_fit_residual((n * svp - sp[c] * sv) * inv_den[c], n, sv, svv, sp[c], spp[c], svp);
      best[c] = r < best[c] ? r : best[c];
    }
  }
}

void FORMATION_CAT(fit_codes_far_, FORMATION_KERNEL_SUFFIX)(const FarFitArgs& a) noexcept {
  const int nc = a.n_codes;
  const double n = a.n, sv = a.sv, svv = a.svv;
  const double* __restrict sp = a.sp;
  const double* __restrict spp = a.spp;
  const double* __restrict svp = a.svp;
  double* __restrict best = a.best;
#pragma GCC ivdep
  for (int c = 0; c < nc; ++c) {
    const double den = n * spp[c] - sp[c] * sp[c];
    // A skipped codeword divides by 1 (its result is not kept): no division by zero.
    const bool skip = den < 1e-9;
    double r = bounded_fit_residual((n * svp[c] - sp[c] * sv) / (skip ? 1.0 : den), n, sv, svv, sp[c], spp[c], svp[c]);
    r = r > 0.0 ? r : 0.0;
    best[c] = skip ? best[c] : (r < best[c] ? r : best[c]);
  }
}

}  // namespace kernel
}  // namespace formation

#undef FORMATION_KERNEL_SUFFIX
