// Body of the candidate loop; included by controller_kernel_{generic,avx2}.cpp, each
// compiled with its own instruction set. FORMATION_KERNEL_NAME names the function.
#include <cmath>

#include "controller_kernel.hpp"
#include "formation/fast_math.hpp"

namespace formation {
namespace kernel {

void FORMATION_KERNEL_NAME(const GridArgs& g) noexcept {
  // Locals first: the float stores below could otherwise alias g's float fields.
  float* __restrict x = g.x;
  float* __restrict y = g.y;
  float* __restrict cost = g.cost;
  const int lanes = g.lanes, steps = g.steps;
  const long stride = g.arc_stride;
  const float* __restrict arc_dx = g.arc_dx;
  const float* __restrict arc_dy = g.arc_dy;
  const float* __restrict v_seq = g.v_seq;
  for (int k = 0; k < lanes; ++k) { x[k] = 0.0f; y[k] = 0.0f; cost[k] = 0.0f; }
  const float l_d = g.l_d, uc = g.ud_c, us = g.ud_s, w_l = g.w_l, w_phi = g.w_phi;
  for (int i = 0; i < steps; ++i) {
    const float* __restrict v = v_seq + static_cast<long>(i) * lanes;
    const float dx = arc_dx[i * stride];
    const float dy = arc_dy[i * stride];
    const float lx = g.lx[i], ly = g.ly[i], lc = g.lc[i], ls = g.ls[i], wi = g.step_w[i];
    // Blocks of exactly 8 lanes: the inner loop becomes one AVX (or two SSE) operation
    // per line, with no remainder loop (lanes are padded to a multiple of 8).
    for (int k0 = 0; k0 < lanes; k0 += 8) {
    for (int k = k0; k < k0 + 8; ++k) {
      // Follower: exact arcs (eq. 4), linear in the speed for a given heading sequence.
      const float xf = x[k] + v[k] * dx;
      const float yf = y[k] + v[k] * dy;
      x[k] = xf;
      y[k] = yf;
      // F's centre in L's body frame at k+i.
      const float rx = xf - lx, ry = yf - ly;
      const float qx = lc * rx + ls * ry;
      const float qy = lc * ry - ls * rx;
      const float l = std::sqrt(qx * qx + qy * qy);
      const float e_l = l_d - l;
      // e_phi = wrap(phi_d - phi): the signed angle from q to the desired direction u_d.
      const float e_phi = fast::atan2(qx * us - qy * uc, qx * uc + qy * us);
      cost[k] += wi * (w_l * e_l * e_l + w_phi * e_phi * e_phi);
    }
    }
  }
}

void FORMATION_FILL_NAME(const PlanArgs& p) noexcept {
  // Everything read into locals first: the stores below are floats and could otherwise
  // alias p's own float fields, which stops the vectoriser.
  const int steps = p.steps, n_a = p.n_a, lanes_a = p.lanes_a, n_w = p.n_w;
  const long stride_w = p.stride_w;
  const float v0 = p.v0, w0 = p.w0, dt = p.dt;
  const float* __restrict accels = p.accels;
  const float* __restrict alphas = p.alphas;
  for (int i = 0; i < steps; ++i) {
    const float t = dt * static_cast<float>(i + 1);
    const float lo = p.v_lo[i], hi = p.v_hi[i];
    float* __restrict v = p.v_seq + static_cast<long>(i) * lanes_a;
    for (int k = 0; k < lanes_a; ++k) {
      // eq. (10), clipped; padding lanes repeat the last acceleration.
      const float a = accels[k < n_a ? k : n_a - 1];
      const float u = v0 + a * t;
      v[k] = u < lo ? lo : (u > hi ? hi : u);
    }
  }
  float* __restrict head = p.head;
  for (int j = 0; j < n_w; ++j) head[j] = 0.0f;
  for (int i = 0; i < steps; ++i) {
    const float t = dt * static_cast<float>(i + 1);
    const float lo = p.w_lo[i], hi = p.w_hi[i];
    float* __restrict dx = p.arc_dx + i * stride_w;
    float* __restrict dy = p.arc_dy + i * stride_w;
    for (int j = 0; j < n_w; ++j) {
      const float u = w0 + alphas[j] * t;
      const float w = u < lo ? lo : (u > hi ? hi : u);
      // eq. (4) as a chord: dt * sinc(w dt / 2) along the mean heading of the period.
      const float half = 0.5f * w * dt;
      float s, c;
      fast::sincos(head[j] + half, &s, &c);
      const float chord = dt * fast::sinc(half);
      dx[j] = chord * c;
      dy[j] = chord * s;
      head[j] += 2.0f * half;
    }
  }
}

}  // namespace kernel
}  // namespace formation
