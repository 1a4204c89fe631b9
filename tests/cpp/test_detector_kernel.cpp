// The ring decoder's codeword fits (cpp/src/detector_kernel.hpp): every instruction-set
// variant this CPU can run against the scalar loops the detector had before, to the last
// bit, on random reads, including degenerate ones (a zero denominator, a negative gain).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "detector_kernel.hpp"
#include "formation/kernels.hpp"

namespace fk = formation::kernel;

namespace {

constexpr int kCodes = 256, kAlphas = 4;
constexpr double kN = 13;

struct Variant {
  const char* name;
  void (*fit)(const fk::CodeFitArgs&) noexcept;
  void (*far)(const fk::FarFitArgs&) noexcept;
};

std::vector<Variant> variants() {
  std::vector<Variant> v{{"generic", fk::fit_codes_generic, fk::fit_codes_far_generic}};
#if defined(FORMATION_HAVE_X86_CODE_KERNELS)
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx2")) v.push_back({"avx2", fk::fit_codes_avx2, fk::fit_codes_far_avx2});
#endif
  v.push_back({"dispatched", fk::fit_codes, fk::fit_codes_far});
  return v;
}

// The scalar fit as detector.cpp wrote it before the kernels (branches, std::clamp).
double reference_residual(double g, double sv, double svv, double sp, double spp, double svp) {
  if (g <= 0.05) return std::numeric_limits<double>::infinity();
  g = std::clamp(g, 0.5, 1.5);
  const double o = std::clamp((sv - g * sp) / kN, -0.4, 0.4);
  return (svv - 2 * g * svp - 2 * o * sv + g * g * spp + 2 * g * o * sp + kN * o * o) / (g * g);
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void expect_same_bits(const std::vector<double>& got, const std::vector<double>& want, const char* variant, int trial) {
  for (size_t c = 0; c < want.size(); ++c)
    ASSERT_TRUE(same_bits(got[c], want[c])) << variant << " trial " << trial << " code " << c << ": " << got[c]
                                             << " against " << want[c];
}

}  // namespace

TEST(CodeKernels, LeakFitsMatchTheScalarLoopBitForBit) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0), pos(0.0, 13.0);
  std::vector<double> sp(kAlphas * kCodes), spp(kAlphas * kCodes), inv_den(kAlphas * kCodes);
  std::vector<double> sb(kCodes), sn(kCodes), cb(kAlphas), cn(kAlphas);
  for (int trial = 0; trial < 200; ++trial) {
    for (int a = 0; a < kAlphas; ++a) {
      cb[a] = 2.0 * (1.0 - 2.0 * 0.1 * a);
      cn[a] = 2.0 * 0.1 * a;
    }
    for (int i = 0; i < kAlphas * kCodes; ++i) {
      sp[i] = 13.0 * u(rng);
      spp[i] = pos(rng);
      // Some codewords with no fit at all (inv_den 0: gain 0, residual infinite).
      inv_den[i] = (i % 37 == 0) ? 0.0 : 1.0 / (1.0 + 50.0 * pos(rng));
    }
    for (int c = 0; c < kCodes; ++c) {
      sb[c] = 6.0 * u(rng);
      sn[c] = 6.0 * u(rng);
    }
    const double sv = 6.0 * u(rng), svv = pos(rng);
    std::vector<double> want(kCodes, 1e18);
    for (int c = 0; c < kCodes; ++c)
      for (int a = 0; a < kAlphas; ++a) {
        const int i = a * kCodes + c;
        const double svp = sv - cb[a] * sb[c] - cn[a] * sn[c];
        const double r = reference_residual((kN * svp - sp[i] * sv) * inv_den[i], sv, svv, sp[i], spp[i], svp);
        if (r < want[c]) want[c] = r;
      }
    for (const Variant& v : variants()) {
      std::vector<double> got(kCodes, -1.0);
      fk::CodeFitArgs a;
      a.n_codes = kCodes;
      a.n_alphas = kAlphas;
      a.n = kN;
      a.sp = sp.data();
      a.spp = spp.data();
      a.inv_den = inv_den.data();
      a.cb = cb.data();
      a.cn = cn.data();
      a.sb = sb.data();
      a.sn = sn.data();
      a.sv = sv;
      a.svv = svv;
      a.best = got.data();
      v.fit(a);
      expect_same_bits(got, want, v.name, trial);
    }
  }
}

TEST(CodeKernels, FarFitsMatchTheScalarLoopBitForBit) {
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> u(-1.0, 1.0), pos(0.0, 13.0);
  std::vector<double> sp(kCodes), spp(kCodes), svp(kCodes), start(kCodes);
  for (int trial = 0; trial < 200; ++trial) {
    for (int c = 0; c < kCodes; ++c) {
      sp[c] = 13.0 * u(rng);
      // Every 29th codeword with a denominator n spp - sp^2 under 1e-9: skipped.
      spp[c] = (c % 29 == 0) ? sp[c] * sp[c] / kN : sp[c] * sp[c] / kN + pos(rng);
      svp[c] = 13.0 * u(rng);
      start[c] = (c % 3 == 0) ? 1e18 : 0.5 * pos(rng);  // the blur levels before this one
    }
    const double sv = 6.0 * u(rng), svv = pos(rng);
    std::vector<double> want = start;
    for (int c = 0; c < kCodes; ++c) {
      const double den = kN * spp[c] - sp[c] * sp[c];
      if (den < 1e-9) continue;
      const double res = reference_residual((kN * svp[c] - sp[c] * sv) / den, sv, svv, sp[c], spp[c], svp[c]);
      want[c] = std::min(want[c], std::max(0.0, res));
    }
    for (const Variant& v : variants()) {
      std::vector<double> got = start;
      fk::FarFitArgs a;
      a.n_codes = kCodes;
      a.n = kN;
      a.sp = sp.data();
      a.spp = spp.data();
      a.svp = svp.data();
      a.sv = sv;
      a.svv = svv;
      a.best = got.data();
      v.far(a);
      expect_same_bits(got, want, v.name, trial);
    }
  }
}

TEST(CodeKernels, DispatchNamesAVariant) {
  const std::string name = fk::code_kernel_name();
  EXPECT_TRUE(name == "generic" || name == "avx2") << name;
}

TEST(CodeKernels, PublicVariantsNameTheDispatchedOnes) {
  const formation::KernelVariants k = formation::kernel_variants();
  EXPECT_EQ(k.ring_decoder, fk::code_kernel_name());
  EXPECT_TRUE(k.colour_classification == "avx2" || k.colour_classification == "split") << k.colour_classification;
  EXPECT_EQ(k.colour_classification == "avx2", k.ring_decoder == "avx2");  // both need AVX2 alone
  const std::string line = formation::kernel_variants_line();
  EXPECT_NE(line.find("ring decoder " + k.ring_decoder), std::string::npos) << line;
  EXPECT_NE(line.find("controller " + k.controller), std::string::npos) << line;
}
