#pragma once
// The controller's candidate loop, compiled once per instruction set and chosen at run
// time (x86-64: AVX2+FMA when the CPU has it, else the SSE2 baseline; other
// architectures: their baseline, e.g. NEON on aarch64). Internal to the core.

namespace formation {
namespace kernel {

// Scores constant-acceleration plans that share one angular-acceleration lane: one
// linear-acceleration candidate per float lane (lanes padded to a multiple of 8).
struct GridArgs {
  int steps = 0;              // horizon m
  int lanes = 0;              // multiple of 8
  const float* v_seq = nullptr;   // [step][lane] v(k+i)
  const float* arc_dx = nullptr;  // [step * arc_stride] unit-speed displacement of this omega lane
  const float* arc_dy = nullptr;
  int arc_stride = 1;
  const float* lx = nullptr;  // [step] leader pose in F's frame at k+i
  const float* ly = nullptr;
  const float* lc = nullptr;  // cos, sin of the leader's heading at k+i
  const float* ls = nullptr;
  const float* step_w = nullptr;  // [step] weight of the term in eq. (8)
  float l_d = 0, ud_c = 1, ud_s = 0, w_l = 1, w_phi = 1;
  float* x = nullptr;  // [lane] scratch
  float* y = nullptr;
  float* cost = nullptr;  // [lane] result
};

// The speeds of eq. (10) per linear-acceleration lane and the unit-speed arcs per
// angular-acceleration lane, for a tensor grid of plans.
struct PlanArgs {
  int steps = 0;
  int n_a = 0, lanes_a = 0;  // linear accelerations, padded count
  int n_w = 0, stride_w = 0; // angular accelerations, row stride of the arc tables
  const float* accels = nullptr;  // [n_a] [m/s^2]
  const float* alphas = nullptr;  // [n_w] [rad/s^2]
  const float* v_lo = nullptr;    // [step] velocity box of period k+i (see controller.cpp)
  const float* v_hi = nullptr;
  const float* w_lo = nullptr;
  const float* w_hi = nullptr;
  float v0 = 0, w0 = 0, dt = 0;
  float* v_seq = nullptr;   // out [step][lanes_a]
  float* arc_dx = nullptr;  // out [step][stride_w]
  float* arc_dy = nullptr;
  float* head = nullptr;    // scratch [n_w]
};

void score_lanes_generic(const GridArgs& g) noexcept;
void fill_plans_generic(const PlanArgs& p) noexcept;
#if defined(__x86_64__) && defined(__GNUC__)
#define FORMATION_HAVE_AVX2_KERNEL 1
void score_lanes_avx2(const GridArgs& g) noexcept;
void fill_plans_avx2(const PlanArgs& p) noexcept;
#endif

// The best variants for this CPU (resolved once).
void score_lanes(const GridArgs& g) noexcept;
void fill_plans(const PlanArgs& p) noexcept;
// Name of the variant score_lanes uses ("avx2+fma" or "generic").
const char* kernel_name() noexcept;

}  // namespace kernel
}  // namespace formation
