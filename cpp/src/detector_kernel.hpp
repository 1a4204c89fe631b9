#pragma once
// The ring decoder's codeword fits (docs/mark.md section 5), compiled once per instruction
// set and chosen at run time like the controller's candidate loop (x86-64: AVX2 or the
// SSE2 baseline; other architectures: their baseline, e.g. NEON on aarch64). The fits are
// the detector's hottest loop: a far mark's registration search decodes up to 210 times,
// each 256 codewords at 4 leak levels, and the search runs on every far candidate that
// does not decode at once, clutter included (well over a hundred decodes per frame on
// the speed benchmark's rooms). No AVX-512 variant: the loop is bound by the division, whose
// throughput per element is the same on 512-bit registers, which lower the clock of some
// Xeons besides.
//
// Every variant is built with -ffp-contract=off and evaluates the same expressions in
// the same order, so all of them give the same results to the last bit (on x86-64 the
// scalar code's, which the detector had before; tests/cpp/test_detector_kernel.cpp): the
// instruction set never changes a read.

#include <limits>

namespace formation {
namespace kernel {

//! Codeword tables are padded to a multiple of this (two AVX registers of doubles).
constexpr int kCodeBlock = 8;

//! The codeword fit of both ring models (section 5): least squares v ~ g pred + o over n
//! reads, given the sums of v, v^2, pred, pred^2 and v pred and the unbounded gain g.
//! Gain and offset are held near the levels the reads were normalised with (white +1,
//! black -1): a free fit lets a codeword with a few matching rings explain a clean read
//! almost as well as the right one (tiny gain, large offset), which collapses the margin.
//! The misfit is relative to the contrast; infinity when the gain is not positive.
//! Branch-free (selects, not jumps), so that the kernels' loops vectorise.
inline double bounded_fit_residual(double g, double n, double sv, double svv, double sp, double spp,
                                   double svp) {
  const bool none = g <= 0.05;
  g = g < 0.5 ? 0.5 : (1.5 < g ? 1.5 : g);
  double o = (sv - g * sp) / n;
  o = o < -0.4 ? -0.4 : (0.4 < o ? 0.4 : o);
  const double r = (svv - 2 * g * svp - 2 * o * sv + g * g * spp + 2 * g * o * sp + n * o * o) / (g * g);
  return none ? std::numeric_limits<double>::infinity() : r;
}

// The leak model's fits of every codeword to one set of ring reads. For leak level a and
// codeword c, the reads' product with the prediction is
//   svp = sv - cb[a] sb[c] - cn[a] sn[c]
// (sb: the reads over c's black rings, sn: over their neighbours), and the fit's gain is
// (n svp - sp sv) inv_den for the prediction's sums sp, spp and inv_den = 1 / (n spp - sp^2).
struct CodeFitArgs {
  int n_codes = 0;                  // a multiple of kCodeBlock (padding: inv_den 0)
  int n_alphas = 0;
  double n = 0;                     // reads per set
  const double* sp = nullptr;       // [alpha * n_codes + code]
  const double* spp = nullptr;
  const double* inv_den = nullptr;
  const double* cb = nullptr;       // [alpha]
  const double* cn = nullptr;
  const double* sb = nullptr;       // [code]
  const double* sn = nullptr;
  double sv = 0, svv = 0;
  double* best = nullptr;           // out [code]: the least residual over the leak levels
                                    // (1e18 when none fits)
};

// The far model's fits (one blur level): per codeword the prediction's sums sp, spp and
// its product with the reads svp; the fit's gain is (n svp - sp sv) / (n spp - sp^2), and
// a codeword whose denominator is under 1e-9 is skipped. best[c] keeps the least residual
// (clipped at 0) over the calls.
struct FarFitArgs {
  int n_codes = 0;  // a multiple of kCodeBlock
  double n = 0;
  const double* sp = nullptr;  // [code]
  const double* spp = nullptr;
  const double* svp = nullptr;
  double sv = 0, svv = 0;
  double* best = nullptr;      // in/out [code]
};

#define FORMATION_DECLARE_CODE_KERNELS(suffix)              \
  void fit_codes_##suffix(const CodeFitArgs& a) noexcept; \
  void fit_codes_far_##suffix(const FarFitArgs& a) noexcept;

FORMATION_DECLARE_CODE_KERNELS(generic)
#if defined(__x86_64__) && defined(__GNUC__)
#define FORMATION_HAVE_X86_CODE_KERNELS 1
FORMATION_DECLARE_CODE_KERNELS(avx2)
#endif

//! The variants for this CPU.
void fit_codes(const CodeFitArgs& a) noexcept;
void fit_codes_far(const FarFitArgs& a) noexcept;
//! Its name: "avx2" or "generic".
const char* code_kernel_name() noexcept;

}  // namespace kernel
}  // namespace formation
