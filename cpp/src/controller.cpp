#include "formation/controller.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

#include "controller_kernel.hpp"
#include "formation/fast_math.hpp"
#include "formation/geometry.hpp"
#include "formation/predictor.hpp"

namespace formation {

namespace {

//! How much more an intrusion past contact_distance costs than one into safe_distance:
//! enough that a plan that touches loses to any that does not, short of metres of slot
//! error (ControllerConfig::contact_distance).
constexpr double kContactFactor = 1000.0;

template <typename T>
std::string describe(const char* field, T value, const char* problem) {
  std::ostringstream os;
  os << "ControllerConfig." << field << " = " << value << ": " << problem;
  return os.str();
}

double clamp(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

// The box velocity k+i may lie in: the limits, widened towards the start velocity when it
// lies outside them, so that a robot started beyond a limit returns into it at the
// highest acceleration rather than jumping (the acceleration window always wins).
void velocity_box(double x0, double x_lo, double x_hi, double rate_dt_i, double* lo,
                  double* hi) {
  *lo = std::min(x_lo, x0 + rate_dt_i);
  *hi = std::max(x_hi, x0 - rate_dt_i);
}

}  // namespace

const char* to_string(Method m) noexcept {
  switch (m) {
    case Method::Paper: return "paper";
    case Method::Refined: return "refined";
  }
  return "unknown";
}

void Limits::validate() const {
  auto check = [](const char* field, double value, bool ok, const char* problem) {
    if (!ok) {
      std::ostringstream os;
      os << "Limits." << field << " = " << value << ": " << problem;
      throw Error(os.str());
    }
  };
  check("v_min", v_min, std::isfinite(v_min), "must be finite");
  check("v_max", v_max, std::isfinite(v_max), "must be finite");
  check("v_max", v_max, v_max >= v_min, "must be >= v_min");
  check("omega_max", omega_max, std::isfinite(omega_max) && omega_max >= 0.0,
        "must be finite and >= 0");
  check("a_max", a_max, std::isfinite(a_max) && a_max > 0.0, "must be finite and > 0");
  check("alpha_max", alpha_max, std::isfinite(alpha_max) && alpha_max > 0.0,
        "must be finite and > 0");
}

void ControllerConfig::validate() const {
  if (!(std::isfinite(period) && period > 0.0))
    throw Error(describe("period", period, "must be finite and > 0 [s]"));
  if (horizon < 1 || horizon > 1000)
    throw Error(describe("horizon", horizon, "must be in [1, 1000] periods"));
  if (samples_v < 2 || samples_v > 1001)
    throw Error(describe("samples_v", samples_v, "must be in [2, 1001]"));
  if (samples_omega < 2 || samples_omega > 1001)
    throw Error(describe("samples_omega", samples_omega, "must be in [2, 1001]"));
  limits.validate();
  if (method != Method::Paper && method != Method::Refined)
    throw Error(describe("method", static_cast<int>(method), "unknown method"));
  if (!(std::isfinite(weight_l) && weight_l >= 0.0))
    throw Error(describe("weight_l", weight_l, "must be finite and >= 0"));
  if (!(std::isfinite(weight_phi) && weight_phi >= 0.0))
    throw Error(describe("weight_phi", weight_phi, "must be finite and >= 0"));
  if (weight_l + weight_phi <= 0.0)
    throw Error(describe("weight_l + weight_phi", weight_l + weight_phi, "must be > 0"));
  if (!(std::isfinite(terminal_weight) && terminal_weight >= 0.0))
    throw Error(describe("terminal_weight", terminal_weight, "must be finite and >= 0"));
  if (!(std::isfinite(weight_omega) && weight_omega >= 0.0))
    throw Error(describe("weight_omega", weight_omega, "must be finite and >= 0"));
  if (!(std::isfinite(weight_heading) && weight_heading >= 0.0))
    throw Error(describe("weight_heading", weight_heading, "must be finite and >= 0"));
  if (!(std::isfinite(weight_heading_leaf) && weight_heading_leaf >= 0.0))
    throw Error(describe("weight_heading_leaf", weight_heading_leaf, "must be finite and >= 0"));
  if (!(std::isfinite(weight_heading_near) && weight_heading_near >= 0.0))
    throw Error(describe("weight_heading_near", weight_heading_near, "must be finite and >= 0"));
  if (!(std::isfinite(safe_distance) && safe_distance >= 0.0))
    throw Error(describe("safe_distance", safe_distance, "must be finite and >= 0 [m]"));
  if (!(std::isfinite(contact_distance) && contact_distance >= 0.0 &&
        contact_distance <= safe_distance))
    throw Error(describe("contact_distance", contact_distance,
                         "must be finite, >= 0 and <= safe_distance [m]"));
  if (!(std::isfinite(weight_separation) && weight_separation >= 0.0))
    throw Error(describe("weight_separation", weight_separation, "must be finite and >= 0"));
  if (!(std::isfinite(heading_band) && heading_band > 0.0))
    throw Error(describe("heading_band", heading_band, "must be finite and > 0 [m]"));
  if (!(std::isfinite(heading_own_rate) && heading_own_rate >= 0.0 && heading_own_rate <= 1.0))
    throw Error(describe("heading_own_rate", heading_own_rate, "must be in [0, 1]"));
  if (refine_levels < 0 || refine_levels > 20)
    throw Error(describe("refine_levels", refine_levels, "must be in [0, 20]"));
  if (refine_samples < 3 || refine_samples > 101 || refine_samples % 2 == 0)
    throw Error(describe("refine_samples", refine_samples, "must be odd and in [3, 101]"));
}

FormationController::FormationController(const ControllerConfig& config) : config_(config) {
  config_.validate();
  if (config_.method == Method::Paper) {
    config_.weight_l = 1.0;
    config_.weight_phi = 1.0;
    config_.phi_as_arc = false;
    config_.terminal_weight = 1.0;
    config_.weight_omega = 0.0;
    config_.weight_heading = 0.0;
    config_.weight_heading_leaf = 0.0;
    config_.weight_heading_near = 0.0;
    config_.refine_levels = 0;
  }
  const int m = config_.horizon;
  const int pa_max = kernel::pad(std::max(config_.samples_v, config_.refine_samples));
  const int pw_max = kernel::pad(std::max(config_.samples_omega, config_.refine_samples));
  frame_x_.assign(m, 0.0f);
  frame_y_.assign(m, 0.0f);
  frame_c_.assign(m, 0.0f);
  frame_s_.assign(m, 0.0f);
  leader_v_.assign(m, 0.0f);
  leader_w_.assign(m, 0.0f);
  leader_th_.assign(m, 0.0f);
  step_w_.assign(m, 0.0f);
  // eq. (8): the terminal term plus the mean of the m - 1 intermediate ones.
  for (int i = 0; i + 1 < m; ++i) step_w_[i] = static_cast<float>(1.0 / (m - 1));
  step_w_[m - 1] = static_cast<float>(config_.terminal_weight);
  box_v_lo_.assign(m, 0.0f);
  box_v_hi_.assign(m, 0.0f);
  box_w_lo_.assign(m, 0.0f);
  box_w_hi_.assign(m, 0.0f);
  head_.assign(pw_max, 0.0f);
  plan_v_.assign(static_cast<std::size_t>(m) * pa_max, 0.0f);
  plan_dx_.assign(static_cast<std::size_t>(m) * pw_max, 0.0f);
  plan_dy_.assign(static_cast<std::size_t>(m) * pw_max, 0.0f);
  plan_wt_.assign(static_cast<std::size_t>(m) * pw_max, 0.0f);
  acc_x_.assign(static_cast<std::size_t>(pw_max) * pa_max, 0.0f);
  acc_y_.assign(static_cast<std::size_t>(pw_max) * pa_max, 0.0f);
  acc_cost_.assign(static_cast<std::size_t>(pw_max) * pa_max, 0.0f);
  // Per-axis grids padded to whole blocks, the padding repeating the last value.
  grid_a_.assign(kernel::pad(config_.samples_v), static_cast<float>(config_.limits.a_max));
  grid_w_.assign(kernel::pad(config_.samples_omega), static_cast<float>(config_.limits.alpha_max));
  for (int k = 0; k < config_.samples_v; ++k)
    grid_a_[k] = static_cast<float>(config_.limits.a_max *
                                    (-1.0 + 2.0 * k / (config_.samples_v - 1)));
  for (int k = 0; k < config_.samples_omega; ++k)
    grid_w_[k] = static_cast<float>(config_.limits.alpha_max *
                                    (-1.0 + 2.0 * k / (config_.samples_omega - 1)));
  ref_a_.assign(kernel::pad(config_.refine_samples), 0.0f);
  ref_w_.assign(kernel::pad(config_.refine_samples), 0.0f);
}

Twist2 FormationController::velocity_at(const Twist2& own_twist, double accel, double alpha,
                                        int i) const noexcept {
  // eq. (10): v(k+i) = v(k) + dv/dt * delta * i, each component clipped to its own limit
  // (the paper clips omega against v, a typo).
  const Limits& lim = config_.limits;
  const double dt = config_.period;
  double lo, hi;
  Twist2 u;
  velocity_box(own_twist.v, lim.v_min, lim.v_max, lim.a_max * dt * i, &lo, &hi);
  u.v = clamp(own_twist.v + accel * dt * i, lo, hi);
  velocity_box(own_twist.omega, -lim.omega_max, lim.omega_max, lim.alpha_max * dt * i, &lo, &hi);
  u.omega = clamp(own_twist.omega + alpha * dt * i, lo, hi);
  return u;
}

void FormationController::velocity_sequence(const Twist2& own_twist, double accel,
                                            double alpha, Twist2* out) const noexcept {
  for (int i = 1; i <= config_.horizon; ++i) out[i - 1] = velocity_at(own_twist, accel, alpha, i);
}

double FormationController::plan_cost(const Pose2& leader, const Twist2& leader_twist,
                                      const Twist2& own_twist, const Slot& slot, double accel,
                                      double alpha, const Plan* leader_plan, int leads,
                                      const Neighbour* neighbours,
                                      int n_neighbours) const noexcept {
  const int m = config_.horizon;
  const double dt = config_.period;
  const double s = config_.phi_as_arc ? slot.l : 1.0;
  const bool paper = config_.method == Method::Paper;
  double w_heading = 0.0, own_mix = 0.0;
  heading_terms(leads, &w_heading, &own_mix);
  if (paper) w_heading = 0.0;
  {
    const SlotError e0 = slot_error(slot, slot_from_relative(leader));
    const double e2 = e0.e_l * e0.e_l + (slot.l * e0.e_phi) * (slot.l * e0.e_phi);
    const double b2 = config_.heading_band * config_.heading_band;
    w_heading *= b2 / (b2 + e2);
  }
  const double phi_d = wrap_2pi(slot.phi);
  const double x_s = slot.l * std::cos(phi_d), y_s = slot.l * std::sin(phi_d);
  double cost = 0.0;
  Pose2 f{}, l = leader;
  std::vector<Pose2> nb;
  for (int o = 0; o < n_neighbours && neighbours && config_.weight_separation > 0.0; ++o)
    if (is_finite(neighbours[o].pose) && is_finite(neighbours[o].twist)) nb.push_back(neighbours[o].pose);
  for (int i = 1; i <= m; ++i) {
    const Twist2 u = velocity_at(own_twist, accel, alpha, i);
    const Twist2 ul =
        leader_plan ? leader_plan->at_time(leader_plan->lag + (i - 0.5) * dt) : leader_twist;
    f = predict(f, u, dt);
    l = predict(l, ul, dt);
    const Slot meas = slot_from_relative(relative(f, l));
    const SlotError e = slot_error(slot, meas);
    const double dw = u.omega - ul.omega;
    // The heading term (see the kernel): the slot's direction of motion in a rigid turn.
    const double w_ref = own_mix * u.omega + (1.0 - own_mix) * ul.omega;
    const double dth = wrap_pi(f.theta - l.theta -
                               std::atan2(w_ref * x_s, std::max(ul.v - w_ref * y_s, 0.02)));
    const double term = config_.weight_l * e.e_l * e.e_l +
                        config_.weight_phi * (s * e.e_phi) * (s * e.e_phi) +
                        config_.weight_omega * dw * dw + w_heading * slot.l * slot.l * dth * dth;
    double sep = 0.0;
    for (int o = 0, q = 0; o < n_neighbours && q < static_cast<int>(nb.size()); ++o) {
      if (!(is_finite(neighbours[o].pose) && is_finite(neighbours[o].twist))) continue;
      nb[q] = predict(nb[q], neighbours[o].twist, dt);
      const double d = std::hypot(f.x - nb[q].x, f.y - nb[q].y);
      const double in = std::max(config_.safe_distance - d, 0.0);
      const double touch = std::max(config_.contact_distance - d, 0.0);
      sep += in * in + kContactFactor * touch * touch;
      ++q;
    }
    cost += (i == m ? config_.terminal_weight : 1.0 / (m - 1)) *
            (term + config_.weight_separation * sep);
  }
  return cost;
}

void FormationController::clip_window(double v0, double w0, double* v1,
                                      double* w1) const noexcept {
  const Limits& lim = config_.limits;
  const double dt = config_.period;
  double lo, hi;
  velocity_box(v0, lim.v_min, lim.v_max, lim.a_max * dt, &lo, &hi);
  lo = std::max(lo, v0 - lim.a_max * dt);
  hi = std::min(hi, v0 + lim.a_max * dt);
  *v1 = clamp(*v1, lo, hi);
  velocity_box(w0, -lim.omega_max, lim.omega_max, lim.alpha_max * dt, &lo, &hi);
  lo = std::max(lo, w0 - lim.alpha_max * dt);
  hi = std::min(hi, w0 + lim.alpha_max * dt);
  *w1 = clamp(*w1, lo, hi);
}

StepResult FormationController::fallback(const Twist2& own_twist) noexcept {
  // Decelerate towards zero at the highest rate the limits allow.
  const Twist2 from = is_finite(own_twist) ? own_twist : last_;
  const Limits& lim = config_.limits;
  const double dv = lim.a_max * config_.period, dw = lim.alpha_max * config_.period;
  StepResult r;
  r.status = Status::InvalidInput;
  r.twist.v = from.v > 0.0 ? std::max(0.0, from.v - dv) : std::min(0.0, from.v + dv);
  r.twist.omega = from.omega > 0.0 ? std::max(0.0, from.omega - dw) : std::min(0.0, from.omega + dw);
  last_ = r.twist;
  return r;
}

void FormationController::score_grid(const float* accels, int n_a, const float* alphas,
                                     int n_w, int* best_a, int* best_w,
                                     float* best_cost) noexcept {
  const int m = config_.horizon;
  kernel::PlanArgs p;
  p.steps = m;
  p.n_a = n_a;
  p.n_w = n_w;
  p.accels = accels;
  p.alphas = alphas;
  p.v_lo = box_v_lo_.data(); p.v_hi = box_v_hi_.data();
  p.w_lo = box_w_lo_.data(); p.w_hi = box_w_hi_.data();
  p.v0 = static_cast<float>(v0_);
  p.w0 = static_cast<float>(w0_);
  p.dt = static_cast<float>(config_.period);
  p.v = plan_v_.data();
  p.dx = plan_dx_.data();
  p.dy = plan_dy_.data();
  p.wt = plan_wt_.data();
  p.w_omega = static_cast<float>(config_.weight_omega);
  p.w_heading = static_cast<float>(w_heading_ * l_d_ * l_d_);
  p.omega_l = leader_w_.data();
  p.lead_v = leader_v_.data();
  p.lead_th = leader_th_.data();
  p.slot_x = static_cast<float>(slot_x_);
  p.slot_y = static_cast<float>(slot_y_);
  p.own_mix = static_cast<float>(own_mix_);

  p.head = head_.data();
  kernel::fill_plans(p);

  kernel::ScoreArgs g;
  g.steps = m;
  g.n_w = n_w;
  g.pa = kernel::pad(n_a);
  g.pw = kernel::pad(n_w);
  g.v = plan_v_.data();
  g.dx = plan_dx_.data();
  g.dy = plan_dy_.data();
  g.wt = plan_wt_.data();
  g.fx = frame_x_.data(); g.fy = frame_y_.data();
  g.fc = frame_c_.data(); g.fs = frame_s_.data();
  g.step_w = step_w_.data();
  g.l_d = static_cast<float>(l_d_);
  g.w_l = static_cast<float>(wl_);
  g.w_phi = static_cast<float>(phi_scale2_);
  g.n_nb = n_nb_;
  g.nb_x = nb_x_.data();
  g.nb_y = nb_y_.data();
  g.safe = static_cast<float>(config_.safe_distance);
  g.w_sep = static_cast<float>(config_.weight_separation);
  g.contact = static_cast<float>(config_.contact_distance);
  g.w_contact = static_cast<float>(config_.weight_separation * kContactFactor);
  g.x = acc_x_.data(); g.y = acc_y_.data(); g.cost = acc_cost_.data();
  kernel::score_plans(g);
  for (int j = 0; j < n_w; ++j) {
    const float* row = &acc_cost_[static_cast<std::size_t>(j) * g.pa];
    for (int k = 0; k < n_a; ++k) {
      if (row[k] < *best_cost) {
        *best_cost = row[k];
        *best_a = k;
        *best_w = j;
      }
    }
  }
}

StepResult FormationController::step(const Pose2& leader, const Twist2& leader_twist,
                                     const Twist2& own_twist, const Slot& slot) noexcept {
  return step(leader, leader_twist, own_twist, slot, nullptr);
}

void FormationController::predict_neighbours(const Neighbour* neighbours, int n) noexcept {
  // Each neighbour keeps its velocity over the horizon (exact arcs, eq. 4); its centre
  // after period i+1 sits beside the follower's own after the same period in the kernel.
  n_nb_ = 0;
  if (!neighbours || n <= 0 || !(config_.weight_separation > 0.0)) return;
  const int m = config_.horizon;
  for (int o = 0; o < n; ++o)
    n_nb_ += is_finite(neighbours[o].pose) && is_finite(neighbours[o].twist);
  if (static_cast<int>(nb_x_.size()) < m * n_nb_) {
    nb_x_.resize(static_cast<std::size_t>(m) * n_nb_);
    nb_y_.resize(static_cast<std::size_t>(m) * n_nb_);
  }
  for (int o = 0, q = 0; o < n; ++o) {
    if (!(is_finite(neighbours[o].pose) && is_finite(neighbours[o].twist))) continue;
    Pose2 p = neighbours[o].pose;
    for (int i = 0; i < m; ++i) {
      p = predict(p, neighbours[o].twist, config_.period);
      nb_x_[static_cast<std::size_t>(i) * n_nb_ + q] = static_cast<float>(p.x);
      nb_y_[static_cast<std::size_t>(i) * n_nb_ + q] = static_cast<float>(p.y);
    }
    ++q;
  }
}

void FormationController::heading_terms(int leads, double* weight,
                                        double* own_mix) const noexcept {
  // A robot that leads others turns like a trailer (its own rate in the reference); one
  // with no followers follows the slot's own direction of motion (the leader's rate).
  if (leads <= 0) {
    *weight = config_.weight_heading_leaf;
    *own_mix = 0.0;
  } else {
    *weight = leads == 1 ? config_.weight_heading_near : config_.weight_heading;
    *own_mix = config_.heading_own_rate;
  }
}

StepResult FormationController::step(const Pose2& leader, const Twist2& leader_twist,
                                     const Twist2& own_twist, const Slot& slot,
                                     const Plan* leader_plan, int leads,
                                     const Neighbour* neighbours, int n_neighbours) noexcept {
  const auto t0 = std::chrono::steady_clock::now();
  if (!is_finite(leader) || !is_finite(leader_twist) || !is_finite(own_twist) ||
      !is_finite(slot) || !(slot.l >= 0.0) || (leader_plan && !leader_plan->valid())) {
    StepResult r = fallback(own_twist);
    r.solve_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return r;
  }
  const int m = config_.horizon;
  const double dt = config_.period;
  v0_ = own_twist.v;
  w0_ = own_twist.omega;
  l_d_ = slot.l;
  phi_d_ = wrap_2pi(slot.phi);
  wl_ = config_.weight_l;
  heading_terms(leads, &w_heading_, &own_mix_);
  if (w_heading_ > 0.0) {
    const SlotError e0 = slot_error(slot, slot_from_relative(leader));
    const double e2 = e0.e_l * e0.e_l + (slot.l * e0.e_phi) * (slot.l * e0.e_phi);
    const double b2 = config_.heading_band * config_.heading_band;
    w_heading_ *= b2 / (b2 + e2);
  }
  slot_x_ = slot.l * std::cos(phi_d_);
  slot_y_ = slot.l * std::sin(phi_d_);
  const double s = config_.phi_as_arc ? slot.l : 1.0;
  phi_scale2_ = config_.weight_phi * s * s;
  {
    const Limits& lim = config_.limits;
    for (int i = 1; i <= m; ++i) {
      double lo, hi;
      velocity_box(v0_, lim.v_min, lim.v_max, lim.a_max * dt * i, &lo, &hi);
      box_v_lo_[i - 1] = static_cast<float>(lo);
      box_v_hi_[i - 1] = static_cast<float>(hi);
      velocity_box(w0_, -lim.omega_max, lim.omega_max, lim.alpha_max * dt * i, &lo, &hi);
      box_w_lo_[i - 1] = static_cast<float>(lo);
      box_w_hi_[i - 1] = static_cast<float>(hi);
    }
  }

  // The leader over the horizon: its shared plan, or its received velocity held constant
  // (paper step 2). Each period is an exact arc (eq. 4) in chord form along the period's
  // mean heading. With a constant velocity the heading advances by the same rotation
  // every period, so one rotation is applied repeatedly (3 trig calls in all).
  //
  // What the kernel needs per period is the frame of the desired direction: the rotation
  // R(-(theta_L + phi_d)) and the leader's position in it, so that the follower's centre
  // in that frame is one rotation and one offset per plan (controller_kernel.hpp).
  {
    double x = leader.x, y = leader.y, th = leader.theta;
    double c = std::cos(th), sn = std::sin(th);
    const double half0 = 0.5 * leader_twist.omega * dt;
    const double cr = std::cos(2.0 * half0), sr = std::sin(2.0 * half0);
    const double ch = std::cos(half0), sh = std::sin(half0);
    const double chord0 = leader_twist.v * dt * sinc(half0);
    const double cd = std::cos(phi_d_), sd = std::sin(phi_d_);
    for (int i = 0; i < m; ++i) {
      Twist2 u = leader_twist;
      if (leader_plan) {
        u = leader_plan->at_time(leader_plan->lag + (i + 0.5) * dt);
        const double half = 0.5 * u.omega * dt;
        const double chord = u.v * dt * sinc(half);
        x += chord * std::cos(th + half);
        y += chord * std::sin(th + half);
        th += 2.0 * half;
        c = std::cos(th);
        sn = std::sin(th);
      } else {
        const double cm = c * ch - sn * sh, sm = sn * ch + c * sh;  // mean heading
        x += chord0 * cm;
        y += chord0 * sm;
        const double c2 = c * cr - sn * sr, s2 = sn * cr + c * sr;
        c = c2;
        sn = s2;
        th += 2.0 * half0;
      }
      const double fc = c * cd - sn * sd, fs = sn * cd + c * sd;  // theta_L + phi_d
      frame_c_[i] = static_cast<float>(fc);
      frame_s_[i] = static_cast<float>(fs);
      frame_x_[i] = static_cast<float>(fc * x + fs * y);
      frame_y_[i] = static_cast<float>(-fs * x + fc * y);
      leader_v_[i] = static_cast<float>(u.v);
      leader_w_[i] = static_cast<float>(u.omega);
      leader_th_[i] = static_cast<float>(wrap_pi(th));
    }
  }

  predict_neighbours(neighbours, n_neighbours);

  int best_a = 0, best_w = 0;
  float best_cost = std::numeric_limits<float>::infinity();
  score_grid(grid_a_.data(), config_.samples_v, grid_w_.data(), config_.samples_omega, &best_a,
             &best_w, &best_cost);
  int evaluations = config_.samples_v * config_.samples_omega;
  double a_best = grid_a_[best_a], w_best = grid_w_[best_w];

  if (config_.method == Method::Refined && config_.refine_levels > 0) {
    const Limits& lim = config_.limits;
    double h_a = 2.0 * lim.a_max / (config_.samples_v - 1);
    double h_w = 2.0 * lim.alpha_max / (config_.samples_omega - 1);
    const int n = config_.refine_samples;
    for (int level = 0; level < config_.refine_levels; ++level) {
      // Each level searches n x n points centred on the best so far, spanning the
      // previous level's cell (+-1/2 of its spacing): the spacing shrinks by n - 1.
      h_a /= (n - 1);
      h_w /= (n - 1);
      for (int k = 0; k < static_cast<int>(ref_a_.size()); ++k) {
        const double f = std::min(k, n - 1) - 0.5 * (n - 1);  // padding: last point
        ref_a_[k] = static_cast<float>(clamp(a_best + f * h_a, -lim.a_max, lim.a_max));
        ref_w_[k] = static_cast<float>(clamp(w_best + f * h_w, -lim.alpha_max, lim.alpha_max));
      }
      int ba = -1, bw = -1;
      float bc = best_cost;
      score_grid(ref_a_.data(), n, ref_w_.data(), n, &ba, &bw, &bc);
      evaluations += n * n;
      if (ba >= 0 && bc < best_cost) {
        best_cost = bc;
        a_best = ref_a_[ba];
        w_best = ref_w_[bw];
      }
    }
  }

  StepResult r;
  if (!std::isfinite(best_cost)) {
    // Inputs finite but so large that the search overflowed float: same safe stop.
    r = fallback(own_twist);
  } else {
    r.twist = velocity_at(own_twist, a_best, w_best, 1);
    clip_window(v0_, w0_, &r.twist.v, &r.twist.omega);
    r.cost = best_cost;
    r.accel = a_best;
    r.alpha = w_best;
    r.status = Status::Ok;
    last_ = r.twist;
    Plan& p = r.plan;
    p.twist = r.twist;
    p.accel = a_best;
    p.alpha = w_best;
    p.v_lo = config_.limits.v_min;
    p.v_hi = config_.limits.v_max;
    p.omega_lo = -config_.limits.omega_max;
    p.omega_hi = config_.limits.omega_max;
    p.period = dt;
    p.steps = m;
    p.lag = dt;
  }
  r.evaluations = evaluations;
  r.solve_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace formation
