// Body of the candidate loop; included by controller_kernel_{generic,avx2,avx512}.cpp,
// each compiled with its own instruction set. FORMATION_KERNEL_SUFFIX names the variant.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "controller_kernel.hpp"
#include "formation/fast_math.hpp"

#define FORMATION_CAT2(a, b) a##b
#define FORMATION_CAT(a, b) FORMATION_CAT2(a, b)

namespace formation {
namespace kernel {

namespace {
constexpr float kTwoPi = 6.28318530717958647692f;
constexpr float kInvTwoPi = 0.15915494309189533577f;
//! [m/s] below this the slot's direction of motion is taken along the leader's heading
//! (a stopped leader: the follower keeps the leader's heading rather than spinning).
constexpr float kRefMinSpeed = 0.02f;
}  // namespace

void FORMATION_CAT(fill_plans_, FORMATION_KERNEL_SUFFIX)(const PlanArgs& p) noexcept {
  // Locals first: the float stores below could otherwise alias p's own float fields,
  // which stops the vectoriser.
  const int steps = p.steps, n_a = p.n_a, n_w = p.n_w;
  const float v0 = p.v0, w0 = p.w0, dt = p.dt, w_omega = p.w_omega, w_heading = p.w_heading;
  const float slot_x = p.slot_x, slot_y = p.slot_y, own_mix = p.own_mix;
  const float* __restrict accels = p.accels;
  const float* __restrict alphas = p.alphas;
  float* __restrict vs = p.v;
  float* __restrict dxs = p.dx;
  float* __restrict dys = p.dy;
  float* __restrict head = p.head;
  // Per-axis tables are computed over whole blocks (rows of pa = pad(n_a), pw = pad(n_w)
  // entries, the padding repeating the last acceleration): a vector loop with no scalar
  // remainder, which for the 5-point refinement grids would be the whole loop.
  const int pa = pad(n_a);
  const int pw = pad(n_w);
  // eq. (10): speeds per linear acceleration, each clipped to its box.
  for (int i = 0; i < steps; ++i) {
    const float t = dt * static_cast<float>(i + 1);
    const float lo = p.v_lo[i], hi = p.v_hi[i];
#pragma GCC ivdep
    for (int k = 0; k < pa; ++k) {
      const float u = v0 + accels[k] * t;
      vs[i * pa + k] = u < lo ? lo : (u > hi ? hi : u);
    }
  }
  // eq. (4) as a chord: dt * sinc(w dt / 2) along the mean heading of the period, per
  // angular acceleration. This trig is n_w * m evaluations, shared by all n_a plans.
  for (int j = 0; j < pw; ++j) head[j] = 0.0f;
  for (int i = 0; i < steps; ++i) {
    const float t = dt * static_cast<float>(i + 1);
    const float lo = p.w_lo[i], hi = p.w_hi[i];
    const float omega_l = p.omega_l[i], lead_v = p.lead_v[i], lead_th = p.lead_th[i];
    // Fixed blocks of kBlock: a known trip count that the compiler turns into straight
    // vector code, without the run-time guards that sent this loop to its scalar copy.
    for (int j0 = 0; j0 < pw; j0 += kBlock) {
      float* __restrict hb = head + j0;
      float* __restrict bx = dxs + i * pw + j0;
      float* __restrict by = dys + i * pw + j0;
      float* __restrict bt = p.wt + i * pw + j0;
      const float* __restrict al = alphas + j0;
#pragma GCC ivdep
      for (int jj = 0; jj < kBlock; ++jj) {
        const float u = w0 + al[jj] * t;
        const float w = u < lo ? lo : (u > hi ? hi : u);
        const float half = 0.5f * w * dt;
        float s, c;
        fast::sincos(hb[jj] + half, &s, &c);
        const float chord = dt * fast::sinc(half);
        bx[jj] = chord * c;
        by[jj] = chord * s;
        hb[jj] += 2.0f * half;
        // Heading reference: in a rigid turn at rate w the slot moves at
        // (v_L - w y_s, w x_s) in the leader's frame; a robot in its slot heads that way.
        const float w_ref = own_mix * w + (1.0f - own_mix) * omega_l;
        const float fwd = lead_v - w_ref * slot_y;
        const float ref_x = fwd > kRefMinSpeed ? fwd : kRefMinSpeed;
        float dth = hb[jj] - lead_th - fast::atan2(w_ref * slot_x, ref_x);
        dth -= kTwoPi * std::floor(dth * kInvTwoPi + 0.5f);
        bt[jj] = w_omega * (w - omega_l) * (w - omega_l) + w_heading * dth * dth;
      }
    }
  }
}

namespace {

// Separation culling. A neighbour adds w_sep * max(0, safe - d)^2 + w_contact *
// max(0, contact - d)^2 to a lane: exactly +0 when d >= safe >= contact (or d is NaN),
// and cost + 0 is the cost unchanged (costs are sums of non-negative terms, never -0).
// So a neighbour that no plan can come within safe of at step i is skipped there without
// changing a bit. Every plan's position after step i lies in |x| <= X_i, |y| <= Y_i with
// X_i = (X_{i-1} + max|v_i| max|dx_i|) (1 + 2^-18): the factor covers the lanes' own two
// roundings per step and this bound's three. A neighbour whose gaps gx = |ox| - X_i,
// gy = |oy| - Y_i (each >= 0) have gx^2 + gy^2 > (safe (1 + 2^-10))^2 is then, in float
// and whatever the rounding or FMA contraction of a lane's d, at d >= safe from every
// lane: each operation errs by a relative 2^-24 at most. The test costs one comparison
// per neighbour and step for the whole grid; far neighbours cost next to nothing.
constexpr int kMaxCullSteps = 1000;  // the horizon's upper bound (ControllerConfig)
constexpr int kMaxCullNeighbours = 64;  // one bit each in a step's mask

inline std::uint32_t abs_bits(float x) noexcept {
  std::uint32_t b;
  std::memcpy(&b, &x, sizeof b);
  return b & 0x7fffffffu;
}

inline float from_bits(std::uint32_t b) noexcept {
  float x;
  std::memcpy(&x, &b, sizeof x);
  return x;
}

// keep[i]: bit o set when neighbour o may come within safe of some plan at step i.
// Returns false (cull nothing) when the masks do not apply.
inline bool cull_masks(const ScoreArgs& g, unsigned long long* keep) noexcept {
  const int steps = g.steps, n_nb = g.n_nb, pa = g.pa, pw = g.pw, n_w = g.n_w;
  if (n_nb <= 0 || n_nb > kMaxCullNeighbours || steps > kMaxCullSteps) return false;
  // safe >= 1e-15: squares near safe^2 are normal floats (relative rounding) and the
  // margin dwarfs any subnormal rounding of a bound.
  if (!(g.safe >= 1e-15f && g.contact <= g.safe)) return false;
  const float s = g.safe * 1.0009765625f, safe2 = s * s;
  if (!std::isfinite(safe2)) return false;
  const unsigned long long all = n_nb == 64 ? ~0ull : (1ull << n_nb) - 1ull;
  float bx = 0.0f, by = 0.0f;
  for (int i = 0; i < steps; ++i) {
    // Maxima of |v|, |dx|, |dy| as integers: the bits of non-negative floats order as
    // the floats do, and an integer max reduction vectorises (a float one, with its NaN
    // rules, stays a compare and branch per entry). A NaN entry wins the max and makes
    // the bound NaN: nothing is culled from that step on.
    std::uint32_t vb = 0, xb = 0, yb = 0;
    for (int k = 0; k < pa; ++k) vb = std::max(vb, abs_bits(g.v[i * pa + k]));
    for (int j = 0; j < n_w; ++j) {
      xb = std::max(xb, abs_bits(g.dx[i * pw + j]));
      yb = std::max(yb, abs_bits(g.dy[i * pw + j]));
    }
    const float vm = from_bits(vb), xm = from_bits(xb), ym = from_bits(yb);
    bx = (bx + vm * xm) * 1.000003814697265625f;  // 1 + 2^-18
    by = (by + vm * ym) * 1.000003814697265625f;
    const float ws = g.step_w[i] * g.w_sep, wc = g.step_w[i] * g.w_contact;
    keep[i] = all;
    if (!(std::isfinite(ws) && std::isfinite(wc) && std::isfinite(bx) && std::isfinite(by)))
      continue;  // 0 * inf is not 0: nothing may be skipped
    for (int o = 0; o < n_nb; ++o) {
      float gx = std::fabs(g.nb_x[i * n_nb + o]) - bx;
      float gy = std::fabs(g.nb_y[i * n_nb + o]) - by;
      gx = gx > 0.0f ? gx : 0.0f;
      gy = gy > 0.0f ? gy : 0.0f;
      if (gx * gx + gy * gy > safe2) keep[i] &= ~(1ull << o);
    }
  }
  return true;
}

// Step i's separation over a row of n lanes (the reference loop's arithmetic, unchanged)
// from the neighbours in keep (keep == nullptr: all of them).
inline void separation(const ScoreArgs& g, const unsigned long long* keep, int i, float wi,
                       const float* __restrict xr, const float* __restrict yr,
                       float* __restrict cr, int n) noexcept {
  const float safe = g.safe, contact = g.contact, ws = wi * g.w_sep, wc = wi * g.w_contact;
  const float* nx = g.nb_x + i * g.n_nb;
  const float* ny = g.nb_y + i * g.n_nb;
  unsigned long long todo = keep ? keep[i] : 0ull;
  for (int o = 0; keep ? todo != 0ull : o < g.n_nb; ++o) {
    if (keep) {
      o = __builtin_ctzll(todo);
      todo &= todo - 1ull;
    }
    const float ox = nx[o], oy = ny[o];
#pragma GCC ivdep
    for (int k = 0; k < n; ++k) {
      const float ddx = xr[k] - ox, ddy = yr[k] - oy;
      const float d = std::sqrt(ddx * ddx + ddy * ddy);
      const float in = safe - d > 0.0f ? safe - d : 0.0f;
      const float touch = contact - d > 0.0f ? contact - d : 0.0f;
      cr[k] += ws * in * in + wc * touch * touch;
    }
  }
}

// The terms of one step shared by all plans.
struct StepTerms {
  float fx, fy, fc, fs, wi, l_d, w_l, w_phi;
};

inline StepTerms step_terms(const ScoreArgs& g, int i) noexcept {
  return {g.fx[i], g.fy[i], g.fc[i], g.fs[i], g.step_w[i], g.l_d, g.w_l, g.w_phi};
}

// One plan-step of one lane: the follower's arc, the slot error terms and the per-row
// term ot, added to its cost (the reference loop's arithmetic, unchanged).
inline void lane_step(float& x, float& y, float& cost, float v, float dx, float dy, float ot,
                      const StepTerms& s) noexcept {
  // Follower: exact arcs (eq. 4), linear in the speed for a given heading sequence.
  const float xf = x + v * dx;
  const float yf = y + v * dy;
  x = xf;
  y = yf;
  // F's centre in the frame of the desired direction at k+i (one rotation and an
  // offset: the leader's frame turned by phi_d).
  const float qx = s.fc * xf + s.fs * yf - s.fx;
  const float qy = s.fc * yf - s.fs * xf - s.fy;
  const float l = std::sqrt(qx * qx + qy * qy);
  const float e_l = s.l_d - l;
  // e_phi = wrap(phi_d - phi): the signed angle from q to the desired direction.
  const float e_phi = fast::atan2(-qy, qx);
  cost += s.wi * (s.w_l * e_l * e_l + s.w_phi * e_phi * e_phi + ot);
}

// R rows of L = NV * kBlock lanes each (pa == L) rolled through all steps together, in
// local arrays of a fixed size: the compiler unrolls the lanes into straight vector
// code, and the R rows' independent chains (sqrt, division, polynomial) interleave, which
// a single 1-vector row (the 5-point refinement grids) leaves latency-bound.
template <int NV, int R>
void score_rows_fixed(const ScoreArgs& g, const unsigned long long* keep, int j0) noexcept {
  constexpr int L = NV * kBlock;
  alignas(64) float xs[R][L], ys[R][L], cs[R][L];
  for (int r = 0; r < R; ++r)
    for (int k = 0; k < L; ++k) { xs[r][k] = 0.0f; ys[r][k] = 0.0f; cs[r][k] = 0.0f; }
  const int pw = g.pw;
  for (int i = 0; i < g.steps; ++i) {
    const float* __restrict v = g.v + i * L;
    const StepTerms st = step_terms(g, i);
    float dx[R], dy[R], ot[R];
    for (int r = 0; r < R; ++r) {
      dx[r] = g.dx[i * pw + j0 + r];
      dy[r] = g.dy[i * pw + j0 + r];
      ot[r] = g.wt[i * pw + j0 + r];
    }
#pragma GCC ivdep
    for (int k = 0; k < L; ++k) {
#pragma GCC unroll 8
      for (int r = 0; r < R; ++r) lane_step(xs[r][k], ys[r][k], cs[r][k], v[k], dx[r], dy[r], ot[r], st);
    }
    if (keep ? keep[i] != 0ull : g.n_nb > 0)
      for (int r = 0; r < R; ++r) separation(g, keep, i, st.wi, xs[r], ys[r], cs[r], L);
  }
  for (int r = 0; r < R; ++r) {
    float* __restrict cr = g.cost + (j0 + r) * L;
    for (int k = 0; k < L; ++k) cr[k] = cs[r][k];
  }
}

// Rows j0.. of width NV vectors, R at a time, the remainder one by one.
template <int NV, int R>
void score_fixed(const ScoreArgs& g, const unsigned long long* keep) noexcept {
  int j = 0;
  for (; j + R <= g.n_w; j += R) score_rows_fixed<NV, R>(g, keep, j);
  for (; j < g.n_w; ++j) score_rows_fixed<NV, 1>(g, keep, j);
}

}  // namespace

void FORMATION_CAT(score_plans_, FORMATION_KERNEL_SUFFIX)(const ScoreArgs& g) noexcept {
  const int pa = g.pa, n_w = g.n_w;
  unsigned long long keep_store[kMaxCullSteps];
  const unsigned long long* keep = cull_masks(g, keep_store) ? keep_store : nullptr;
  // Rows of 1-4 vectors (the 5-point refinement grids: 1, the default 21-point grid: 3)
  // take the fixed-size path, 1-vector rows five at a time (a refinement level's five
  // rows together: 6 % fewer instructions than one by one); other widths the same
  // arithmetic over the scratch rows.
  switch (pa) {
    case 1 * kBlock: score_fixed<1, 5>(g, keep); return;
    case 2 * kBlock: score_fixed<2, 1>(g, keep); return;
    case 3 * kBlock: score_fixed<3, 1>(g, keep); return;
    case 4 * kBlock: score_fixed<4, 1>(g, keep); return;
    default: break;
  }
  for (int j = 0; j < n_w; ++j) {
    float* __restrict xr = g.x + j * pa;
    float* __restrict yr = g.y + j * pa;
    float* __restrict cr = g.cost + j * pa;
    for (int k = 0; k < pa; ++k) { xr[k] = 0.0f; yr[k] = 0.0f; cr[k] = 0.0f; }
    for (int i = 0; i < g.steps; ++i) {
      const float* __restrict v = g.v + i * pa;
      const StepTerms st = step_terms(g, i);
      const float dx = g.dx[i * g.pw + j], dy = g.dy[i * g.pw + j], ot = g.wt[i * g.pw + j];
#pragma GCC ivdep
      for (int k = 0; k < pa; ++k) lane_step(xr[k], yr[k], cr[k], v[k], dx, dy, ot, st);
      if (keep ? keep[i] != 0ull : g.n_nb > 0) separation(g, keep, i, st.wi, xr, yr, cr, pa);
    }
  }
}

// The loop as it was before the register-blocked rows and the culled separation: the
// reference the tests compare score_plans with, bit for bit, in every variant.
void FORMATION_CAT(score_plans_ref_, FORMATION_KERNEL_SUFFIX)(const ScoreArgs& g) noexcept {
  float* __restrict x = g.x;
  float* __restrict y = g.y;
  float* __restrict cost = g.cost;
  const int pa = g.pa, pw = g.pw, n_w = g.n_w, steps = g.steps;
  const int lanes = n_w * pa;
  for (int c = 0; c < lanes; ++c) { x[c] = 0.0f; y[c] = 0.0f; cost[c] = 0.0f; }
  const float l_d = g.l_d, w_l = g.w_l, w_phi = g.w_phi;
  // Row-major over plans: a row (the plans sharing angular acceleration j) is rolled
  // through all steps before the next, so its setup is paid once, not once per step.
  for (int j = 0; j < n_w; ++j) {
    float* __restrict xr = x + j * pa;
    float* __restrict yr = y + j * pa;
    float* __restrict cr = cost + j * pa;
    for (int i = 0; i < steps; ++i) {
      const float* __restrict v = g.v + i * pa;
      // The unit-speed arc of this row's period k+i and the leader at k+i.
      const float dx = g.dx[i * pw + j], dy = g.dy[i * pw + j], ot = g.wt[i * pw + j];
      const float fx = g.fx[i], fy = g.fy[i], fc = g.fc[i], fs = g.fs[i], wi = g.step_w[i];
      // pa is a multiple of kBlock: no scalar remainder. ivdep: the arrays never overlap
      // (GCC would otherwise version the loop on more alias checks than it allows).
#pragma GCC ivdep
      for (int k = 0; k < pa; ++k) {
        // Follower: exact arcs (eq. 4), linear in the speed for a given heading sequence.
        const float xf = xr[k] + v[k] * dx;
        const float yf = yr[k] + v[k] * dy;
        xr[k] = xf;
        yr[k] = yf;
        // F's centre in the frame of the desired direction at k+i (one rotation and an
        // offset: the leader's frame turned by phi_d).
        const float qx = fc * xf + fs * yf - fx;
        const float qy = fc * yf - fs * xf - fy;
        const float l = std::sqrt(qx * qx + qy * qy);
        const float e_l = l_d - l;
        // e_phi = wrap(phi_d - phi): the signed angle from q to the desired direction.
        const float e_phi = fast::atan2(-qy, qx);
        cr[k] += wi * (w_l * e_l * e_l + w_phi * e_phi * e_phi + ot);
      }
      // Separation, one neighbour at a time over the row (no neighbours: no work).
      for (int o = 0; o < g.n_nb; ++o) {
        const float ox = g.nb_x[i * g.n_nb + o], oy = g.nb_y[i * g.n_nb + o];
        const float safe = g.safe, contact = g.contact, ws = wi * g.w_sep, wc = wi * g.w_contact;
#pragma GCC ivdep
        for (int k = 0; k < pa; ++k) {
          const float ddx = xr[k] - ox, ddy = yr[k] - oy;
          const float d = std::sqrt(ddx * ddx + ddy * ddy);
          const float in = safe - d > 0.0f ? safe - d : 0.0f;
          const float touch = contact - d > 0.0f ? contact - d : 0.0f;
          cr[k] += ws * in * in + wc * touch * touch;
        }
      }
    }
  }
}

}  // namespace kernel
}  // namespace formation
