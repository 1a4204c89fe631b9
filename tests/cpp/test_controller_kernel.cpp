// The controller's candidate loop (cpp/src/controller_kernel.inl): the register-blocked
// rows and the culled separation must give the same costs, bit for bit, as the loop
// they replaced (score_plans_ref_*), in every variant this CPU runs, over random inputs
// with near, far and non-finite neighbours and every row width.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "controller_kernel.hpp"

namespace {

using formation::kernel::kBlock;
using formation::kernel::pad;
using formation::kernel::ScoreArgs;
using ScoreFn = void (*)(const ScoreArgs&) noexcept;

struct Variant {
  const char* name;
  ScoreFn fast, ref;
};

std::vector<Variant> variants() {
  std::vector<Variant> out{{"generic", formation::kernel::score_plans_generic,
                            formation::kernel::score_plans_ref_generic}};
#if defined(FORMATION_HAVE_X86_KERNELS)
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"))
    out.push_back({"avx2", formation::kernel::score_plans_avx2,
                   formation::kernel::score_plans_ref_avx2});
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
      __builtin_cpu_supports("avx512vl"))
    out.push_back({"avx512", formation::kernel::score_plans_avx512,
                   formation::kernel::score_plans_ref_avx512});
#endif
  return out;
}

// Random but realistic tables: speeds of plans, unit arcs, frames, neighbours placed near
// the plans' positions (inside safe), far from them, or between.
struct Problem {
  int steps, n_w, n_a, pa, pw, n_nb;
  std::vector<float> v, dx, dy, wt, fx, fy, fc, fs, sw, nbx, nby;
  float l_d, w_l, w_phi, safe, w_sep, contact, w_contact;

  Problem(std::mt19937& rng, int steps_, int n_a_, int n_w_, int n_nb_, double far_share)
      : steps(steps_), n_w(n_w_), n_a(n_a_), pa(pad(n_a_)), pw(pad(n_w_)), n_nb(n_nb_) {
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    v.resize(steps * pa);
    dx.resize(steps * pw);
    dy.resize(steps * pw);
    wt.resize(steps * pw);
    for (auto& e : v) e = -0.2f + 0.8f * u(rng);
    for (int i = 0; i < steps * pw; ++i) {
      const float h = -1.5f + 3.0f * u(rng);
      dx[i] = 0.1f * std::cos(h);
      dy[i] = 0.1f * std::sin(h);
      wt[i] = 0.05f * u(rng);
    }
    for (int i = 0; i < steps; ++i) {
      const float t = 6.28f * u(rng);
      fc.push_back(std::cos(t));
      fs.push_back(std::sin(t));
      fx.push_back(-2.0f + 4.0f * u(rng));
      fy.push_back(-2.0f + 4.0f * u(rng));
      sw.push_back(i + 1 < steps ? 1.0f / steps : 1.0f + u(rng));
    }
    l_d = 0.5f + u(rng);
    w_l = u(rng);
    w_phi = u(rng);
    safe = 0.65f;
    w_sep = 50.0f;
    contact = 0.5f;
    w_contact = 50000.0f;
    // Neighbours around where the plans go: the follower moves up to ~0.08 m per step.
    for (int i = 0; i < steps; ++i) {
      for (int o = 0; o < n_nb; ++o) {
        const float r = u(rng) < far_share ? 0.8f + 3.0f * u(rng) : 0.6f * u(rng);
        const float b = 6.28f * u(rng), c = 0.04f * (i + 1);
        nbx.push_back(c + r * std::cos(b));
        nby.push_back(r * std::sin(b));
      }
    }
  }

  ScoreArgs args(std::vector<float>& x, std::vector<float>& y, std::vector<float>& cost) {
    x.assign(n_w * pa, -7.0f);
    y.assign(n_w * pa, -7.0f);
    cost.assign(n_w * pa, -7.0f);
    ScoreArgs g;
    g.steps = steps; g.n_w = n_w; g.pa = pa; g.pw = pw;
    g.v = v.data(); g.dx = dx.data(); g.dy = dy.data(); g.wt = wt.data();
    g.fx = fx.data(); g.fy = fy.data(); g.fc = fc.data(); g.fs = fs.data();
    g.step_w = sw.data();
    g.l_d = l_d; g.w_l = w_l; g.w_phi = w_phi;
    g.n_nb = n_nb; g.nb_x = nbx.data(); g.nb_y = nby.data();
    g.safe = safe; g.w_sep = w_sep; g.contact = contact; g.w_contact = w_contact;
    g.x = x.data(); g.y = y.data(); g.cost = cost.data();
    return g;
  }
};

// The costs of all n_w x n_a plans, bit for bit (padding lanes are not compared). A NaN
// matches any NaN: which operand's NaN an addition returns (its sign, its payload)
// depends on the operand order the compiler picks, and a NaN plan is never chosen.
void expect_same(const Problem& p, const std::vector<float>& a, const std::vector<float>& b,
                 const char* variant, int trial) {
  int bad = 0;
  for (int j = 0; j < p.n_w; ++j)
    for (int k = 0; k < p.n_a; ++k) {
      const float x = a[j * p.pa + k], y = b[j * p.pa + k];
      const bool same = std::memcmp(&x, &y, sizeof x) == 0 || (std::isnan(x) && std::isnan(y));
      if (!same && bad++ < 3)
        ADD_FAILURE() << variant << " trial " << trial << " steps " << p.steps << " n_a "
                      << p.n_a << " n_w " << p.n_w << " n_nb " << p.n_nb << " plan (" << j
                      << ", " << k << "): " << x << " vs reference " << y;
    }
  EXPECT_EQ(bad, 0);
}

void run(Problem& p, const Variant& var, int trial) {
  std::vector<float> x1, y1, c1, x2, y2, c2;
  var.fast(p.args(x1, y1, c1));
  var.ref(p.args(x2, y2, c2));
  expect_same(p, c1, c2, var.name, trial);
}

TEST(ControllerKernel, EveryRowWidthMatchesReferenceBitForBit) {
  std::mt19937 rng(11);
  for (const Variant& var : variants()) {
    int trial = 0;
    // Widths 1..5 vectors (the fixed paths and the general one), odd sizes padded.
    for (int n_a : {5, 8, 9, 16, 21, 24, 31, 32, 33, 40})
      for (int n_w : {1, 5, 21})
        for (int steps : {1, 3, 10}) {
          Problem p(rng, steps, n_a, n_w, 0, 0.0);
          run(p, var, trial++);
        }
  }
}

TEST(ControllerKernel, CulledNeighboursMatchReferenceBitForBit) {
  std::mt19937 rng(12);
  for (const Variant& var : variants()) {
    int trial = 0;
    for (int n_nb : {1, 3, 8})
      for (double far_share : {0.0, 0.5, 1.0})
        for (int n_a : {5, 21, 33})
          for (int rep = 0; rep < 4; ++rep) {
            Problem p(rng, 10, n_a, n_a, n_nb, far_share);
            run(p, var, trial++);
          }
  }
}

// Neighbours exactly at the culling boundary, on the lanes, non-finite, and weights that
// overflow float (where 0 * inf would not be 0, so nothing may be skipped).
TEST(ControllerKernel, EdgeCasesMatchReferenceBitForBit) {
  std::mt19937 rng(13);
  const float kInf = INFINITY, kNaN = NAN;
  for (const Variant& var : variants()) {
    int trial = 0;
    for (int n_a : {5, 21}) {
      for (int c = 0; c < 6; ++c) {
        Problem p(rng, 10, n_a, 5, 3, 0.5);
        if (c == 0) p.w_contact = kInf;
        if (c == 1) p.nbx[4] = kNaN;
        if (c == 2) p.nby[7] = kInf;
        if (c == 3) { p.safe = 0.0f; p.contact = 0.0f; }
        if (c == 4) p.contact = p.safe;
        if (c == 5) p.v[3] = kNaN;  // one plan's positions NaN from step 0
        run(p, var, trial++);
      }
      // Neighbours at distance safe (+- an ulp) and at the culling margin safe (1 + 2^-10)
      // (+- 1e-6) from one plan's position, all lanes of the rows at that position (equal
      // speeds: the box is a point).
      for (int rep = 0; rep < 40; ++rep) {
        // One step: the positions after it are v * (dx, dy).
        Problem p(rng, 1, n_a, 5, 2, 0.0);
        for (float& e : p.v) e = p.v[0];
        const int j = rep % 5;
        const float px = p.v[0] * p.dx[j], py = p.v[0] * p.dy[j];
        const float b = 0.3f * rep;
        for (int o = 0; o < 2; ++o) {
          const float r = rep % 2 ? std::nextafter(p.safe, o ? 1.0f : 0.0f)
                                  : p.safe * 1.0009765625f * (1.0f + 1e-6f * (rep % 3 - 1));
          p.nbx[o] = px + r * std::cos(b + o);
          p.nby[o] = py + r * std::sin(b + o);
        }
        run(p, var, trial++);
      }
    }
  }
}

}  // namespace
