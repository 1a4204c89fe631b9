#pragma once
// The controller's candidate loop, compiled once per instruction set and chosen at run
// time (x86-64: AVX-512, AVX2+FMA or the SSE2 baseline; other architectures: their
// baseline, e.g. NEON on aarch64). Internal to the core.

namespace formation {
namespace kernel {

//! Per-axis tables are padded to a multiple of this (one AVX register of floats).
constexpr int kBlock = 8;

//! n rounded up to a multiple of kBlock.
constexpr int pad(int n) { return (n + kBlock - 1) / kBlock * kBlock; }

// A tensor grid of constant-acceleration plans: n_a linear x n_w angular accelerations.
// fill_plans tabulates the speeds of eq. (10) per linear acceleration and the unit-speed
// arcs of eq. (4) per angular acceleration; every plan is one (row j, lane k) pair.
struct PlanArgs {
  int steps = 0;                  // horizon m
  int n_a = 0, n_w = 0;
  const float* accels = nullptr;  // [pad(n_a)] [m/s^2], padding repeats the last value
  const float* alphas = nullptr;  // [pad(n_w)] [rad/s^2], likewise
  const float* v_lo = nullptr;    // [step] velocity box of period k+i (controller.cpp)
  const float* v_hi = nullptr;
  const float* w_lo = nullptr;
  const float* w_hi = nullptr;
  float v0 = 0, w0 = 0, dt = 0;
  // Per-row terms (they depend on the angular acceleration only), with weights already
  // scaled by the step weights' caller: w_omega * (omega - omega_l)^2 and
  // w_heading * wrap(theta - theta_ref)^2, theta_ref = the leader's heading plus the
  // heading of the slot's motion in a rigid turn at the candidate's own rate
  // (controller.cpp, "heading reference").
  float w_omega = 0, w_heading = 0;
  const float* omega_l = nullptr;  // [step] leader's angular speed during period k+i [rad/s]
  const float* lead_v = nullptr;   // [step] leader's speed during period k+i [m/s]
  const float* lead_th = nullptr;  // [step] leader's heading at k+i in F's frame [rad]
  float slot_x = 0, slot_y = 0;    // the slot in the leader's frame [m]
  float own_mix = 1;               // share of the candidate's own rate in the reference's
  float* v = nullptr;     // out [step][pad(n_a)] speed of period k+i
  float* dx = nullptr;    // out [step][pad(n_w)] displacement of period k+i per unit speed
  float* dy = nullptr;
  float* wt = nullptr;    // out [step][pad(n_w)] the per-row terms above
  float* head = nullptr;  // scratch [pad(n_w)]
};

// Scores the plans of fill_plans: cost of eq. (8) for plan (j, k) at cost[j * pa + k].
struct ScoreArgs {
  int steps = 0, n_w = 0;
  int pa = 0, pw = 0;         // pad(n_a), pad(n_w): row strides of v and dx, dy
  const float* v = nullptr;   // [step][pa]
  const float* dx = nullptr;  // [step][pw]
  const float* dy = nullptr;
  const float* wt = nullptr;  // [step][pw] per-row term added to every lane
  // Per step k+i, the frame of the desired direction: cos and sin of theta_L + phi_d
  // (theta_L the leader's heading in F's frame) and the leader's position in that frame.
  // The follower's centre p there is q' = R(-(theta_L + phi_d)) p - f: |q'| = l and
  // atan2(-q'_y, q'_x) = wrap(phi_d - phi) = e_phi.
  const float* fx = nullptr;
  const float* fy = nullptr;
  const float* fc = nullptr;
  const float* fs = nullptr;
  const float* step_w = nullptr;  // [step] weight of the term in eq. (8)
  float l_d = 0, w_l = 1, w_phi = 1;
  // Separation from n_nb neighbours: nb_x/nb_y [step][n_nb] their predicted centres in F's
  // frame; each period adds w_sep * max(0, safe - d)^2 per neighbour, d the distance.
  int n_nb = 0;
  const float* nb_x = nullptr;
  const float* nb_y = nullptr;
  float safe = 0, w_sep = 0;
  float contact = 0, w_contact = 0;  // past `contact` the intrusion also pays w_contact
  float* x = nullptr;     // scratch [n_w * pa]
  float* y = nullptr;
  float* cost = nullptr;  // out [n_w * pa]
};

// score_plans_ref_* is the loop before its rows were register-blocked and its far
// neighbours culled, kept for tests/cpp/test_controller_kernel.cpp: score_plans_* must
// match it bit for bit in each variant (same operations in the same order per lane).
#define FORMATION_DECLARE_KERNELS(suffix)                    \
  void fill_plans_##suffix(const PlanArgs& p) noexcept;      \
  void score_plans_##suffix(const ScoreArgs& g) noexcept;    \
  void score_plans_ref_##suffix(const ScoreArgs& g) noexcept;

FORMATION_DECLARE_KERNELS(generic)
#if defined(__x86_64__) && defined(__GNUC__)
#define FORMATION_HAVE_X86_KERNELS 1
FORMATION_DECLARE_KERNELS(avx2)
FORMATION_DECLARE_KERNELS(avx512)
#endif
#undef FORMATION_DECLARE_KERNELS

// The best variants for this CPU (resolved once at load time).
void fill_plans(const PlanArgs& p) noexcept;
void score_plans(const ScoreArgs& g) noexcept;
// Name of the variant in use: "avx512", "avx2+fma" or "generic".
const char* kernel_name() noexcept;

}  // namespace kernel
}  // namespace formation
