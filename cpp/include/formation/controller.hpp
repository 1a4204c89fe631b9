#pragma once
//! @file controller.hpp
//! The acceleration-window predictive l-phi formation controller (paper section III,
//! eqs. 6-10 and steps 1-5), and the refinement that removes its steady-state deadband.

#include <cstddef>
#include <vector>

#include "formation/plan.hpp"
#include "formation/types.hpp"

namespace formation {

//! Which search the controller runs.
enum class Method {
  //! The paper exactly as written: a samples_v x samples_omega grid of constant
  //! accelerations, cost V of eq. (8) with the raw (metre, radian) errors, the best grid
  //! point wins. weight_l, weight_phi, phi_as_arc, terminal_weight, weight_omega and
  //! refine_levels are ignored (taken as 1, 1, false, 1, 0 and 0).
  Paper = 0,
  //! The default: the same grid, then refine_levels finer grids centred on the best point
  //! so far (see refine_levels), and the configured cost weights.
  Refined = 1,
};

const char* to_string(Method m) noexcept;

//! Everything the controller needs, with units. validate() names the offending field.
struct ControllerConfig {
  double period = 0.1;   //!< [s] control period delta; velocities are held over it
  int horizon = 10;      //!< m: number of periods predicted (1 is the paper's one-step [16])
  int samples_v = 21;    //!< grid points over [-a_max, a_max] (>= 2)
  int samples_omega = 21;  //!< grid points over [-alpha_max, alpha_max] (>= 2)
  Limits limits;         //!< velocity and acceleration limits
  Method method = Method::Refined;
  //! Weight of e_l^2 in the cost [1/m^2 of cost unit]. The paper: 1.
  double weight_l = 1.0;
  //! Weight of the phi term. With phi_as_arc the term is weight_phi * (l_d * e_phi)^2, the
  //! squared arc length in metres, so both terms share a unit; without it the paper's raw
  //! weight_phi * e_phi^2 in rad^2.
  double weight_phi = 1.0;
  bool phi_as_arc = true;
  //! Weight of the terminal term (k + m) against the mean of the intermediate terms of
  //! eq. (8). The paper: 1.
  double terminal_weight = 1.0;
  //! Weight of (omega_F - omega_L)^2 in every term [m^2 s^2 / rad^2]: turning unlike the
  //! leader costs as much as weight_omega * (1 rad/s)^2 of squared error. Zero in a rigid
  //! formation's steady state (all robots turn alike), it stops a follower that is a few
  //! centimetres off a stopped leader from spinning on the spot to creep back, which
  //! swings the slots of its own followers (chains). The paper: 0.
  double weight_omega = 0.0;
  //! Number of finer search levels after the grid (Method::Refined). Each level searches
  //! refine_samples^2 plans centred on the best so far, spanning the previous level's
  //! cell (+-1/2 of its spacing), so the spacing shrinks by refine_samples - 1 per level.
  //! The default 5 levels of 5 x 5 resolve 1/1024 of a grid step (0.05 m/s^2 -> 5e-5)
  //! for 125 more plans; docs/controller.md has the measurements behind it.
  int refine_levels = 5;
  int refine_samples = 5;  //!< points per axis of a refinement level (odd, >= 3)
  //! Weight of the heading term (l_d * (theta_F - theta_ref))^2 in every term of eq. (8)
  //! [cost units per m^2 of arc], for a robot that leads others (step()'s `leads`; a robot
  //! with no followers of its own tracks its slot alone). theta_ref is the heading a robot sitting in its slot
  //! would have if the formation turned rigidly at the candidate's own rate: the leader's
  //! predicted heading plus the direction of the slot's motion (see "Teams" in
  //! docs/controller.md). A robot is its followers' reference frame, so its heading swings
  //! are their errors; this term makes it turn like a trailer hitched at its slot rather
  //! than chase every lateral wobble of the slot point, which keeps errors from growing
  //! down a chain, and it is exact in a steady turn and behind a stopped leader.
  //! docs/controller.md, "Teams", has the measurements behind the default. The paper: 0.
  double weight_heading = 0.03;
  //! The heading term's weight for a robot with no followers (`leads` false), whose
  //! reference is the slot's own direction of motion (the leader's rate, as if the
  //! formation turned rigidly with it): it keeps a robot that stops a little off its slot
  //! from spinning on the spot to creep back. The paper: 0.
  double weight_heading_leaf = 0.01;
  //! The heading term's weight for a robot whose followers lead nobody (`leads` 1), with
  //! the same reference as weight_heading. One generation below amplifies its heading
  //! swings once, which stays within the limits for the manoeuvres the column analysis
  //! allows (docs/controller.md, "Teams"), so such a robot may track its own slot tightly;
  //! only robots with two or more generations below need the strong term. The paper: 0.
  double weight_heading_near = 0.01;
  //! [m] Centre-to-centre distance the robot keeps from the other robots it is given
  //! (step()'s `neighbours`): a plan that brings it closer at any period of the horizon
  //! pays weight_separation * (safe_distance - d)^2 in that period's term of eq. (8).
  //! Robots 0.5 m across touch at 0.5 m.
  double safe_distance = 0.65;
  //! Weight of the separation term [cost units per m^2 of intrusion], on the scale of the
  //! slot error's m^2. 0 ignores the neighbours. The paper has no avoidance.
  double weight_separation = 50.0;
  //! [m] Centre-to-centre distance at which two robots touch (0.5 m robots: 0.5). Past it
  //! the intrusion costs kContactFactor (1000) times more: a plan that touches loses to
  //! any that does not, short of a slot error of metres.
  double contact_distance = 0.5;
  //! The turn rate of the heading reference's rigid turn: heading_own_rate * the
  //! candidate's own rate + (1 - heading_own_rate) * the leader's. 1 makes the reference
  //! lag like a trailer's (attenuating), 0.5 an all-pass (docs/controller.md, "Teams").
  double heading_own_rate = 0.6;
  //! [m] The heading term holds a formation, it does not form one: its weight is scaled by
  //! heading_band^2 / (heading_band^2 + e^2), e the robot's current distance from its slot,
  //! so a robot far from its slot (at start, after a formation switch) goes straight to it.
  double heading_band = 0.3;

  //! Throws formation::Error naming the first invalid field and its value.
  void validate() const;
};

//! Another robot near the follower, as the follower predicts it over the horizon: its
//! pose in F's frame now and the velocity it is taken to keep (docs/controller.md,
//! "Collision avoidance").
struct Neighbour {
  Pose2 pose;
  Twist2 twist;
};

//! What a control step returns.
struct StepResult {
  Twist2 twist;          //!< velocity to apply during the next period
  double cost = 0.0;     //!< V of eq. (8) for the chosen plan (0 when not Ok)
  double accel = 0.0;    //!< [m/s^2] chosen linear acceleration of the plan
  double alpha = 0.0;    //!< [rad/s^2] chosen angular acceleration of the plan
  Status status = Status::Ok;
  int evaluations = 0;   //!< candidate plans scored
  double solve_time = 0.0;  //!< [s] wall time of the step
  //! What this robot sends its own followers (valid when status is Ok).
  Plan plan;
};

//! The predictive controller. Construction validates the config and sizes every buffer;
//! step() then allocates nothing, never throws and never returns NaN.
class FormationController {
 public:
  explicit FormationController(const ControllerConfig& config);

  //! One control period (paper steps 1-4).
  //! @param leader       L's pose in F's body frame (from the mark, or ground truth)
  //! @param leader_twist L's velocity as received; held constant over the horizon
  //! @param own_twist    F's current velocity (the one applied during the last period)
  //! @param slot         desired (l_d, phi_d)
  //! A non-finite input gives Status::InvalidInput and a command that decelerates from
  //! own_twist (or from the last command if own_twist itself is not finite) towards zero
  //! within the acceleration limits.
  StepResult step(const Pose2& leader, const Twist2& leader_twist, const Twist2& own_twist,
                  const Slot& slot) noexcept;
  //! The same, with the leader's shared plan (nullptr: velocity only, as above). With a
  //! valid plan the leader is predicted along it instead of at constant leader_twist; an
  //! invalid one (non-finite, steps < 1) gives Status::InvalidInput like any bad input.
  //! `leads`: the generations of followers below this robot, whose reference frame it is
  //! (docs/controller.md, "Teams"): 0 none (weight_heading_leaf), 1 followers that lead
  //! nobody (weight_heading_near), 2 or more (weight_heading). Negative counts as 0.
  //! `neighbours` (n_neighbours of them, may be nullptr): other robots to keep
  //! safe_distance from, predicted at constant velocity; non-finite entries are skipped.
  StepResult step(const Pose2& leader, const Twist2& leader_twist, const Twist2& own_twist,
                  const Slot& slot, const Plan* leader_plan, int leads = 0,
                  const Neighbour* neighbours = nullptr, int n_neighbours = 0) noexcept;

  //! The cost V of eq. (8) of one constant-acceleration plan (accel [m/s^2],
  //! alpha [rad/s^2]), in double precision with libm, with the same terms as step() given
  //! the same leader_plan and leads. For tests and diagnostics.
  double plan_cost(const Pose2& leader, const Twist2& leader_twist, const Twist2& own_twist,
                   const Slot& slot, double accel, double alpha,
                   const Plan* leader_plan = nullptr, int leads = 0,
                   const Neighbour* neighbours = nullptr, int n_neighbours = 0) const noexcept;

  //! The velocity sequence of eq. (10) for a plan: out[i] = velocity during period k+1+i.
  //! Each component is clipped to its own limit (the paper's eq. (10) clips omega against
  //! v: a typo) and the first step respects the acceleration window.
  void velocity_sequence(const Twist2& own_twist, double accel, double alpha,
                         Twist2* out) const noexcept;

  //! Velocity of period k+i (i >= 1) of a plan, eq. (10).
  Twist2 velocity_at(const Twist2& own_twist, double accel, double alpha, int i) const noexcept;

  const ControllerConfig& config() const noexcept { return config_; }
  //! The command returned by the last step (zero before the first).
  const Twist2& last_command() const noexcept { return last_; }
  void reset() noexcept { last_ = Twist2{}; }

 private:
  // Scores the tensor grid accels x alphas; returns the best index pair and its cost.
  void score_grid(const float* accels, int n_a, const float* alphas, int n_w,
                  int* best_a, int* best_w, float* best_cost) noexcept;
  StepResult fallback(const Twist2& own_twist) noexcept;
  void clip_window(double v0, double w0, double* v1, double* w1) const noexcept;

  ControllerConfig config_;
  Twist2 last_;
  // Buffers sized once in the constructor (struct-of-arrays, float).
  // [step] R(-(theta_L + phi_d)) at k+i (cos, sin) and the leader's position in that frame
  std::vector<float> frame_x_, frame_y_, frame_c_, frame_s_;
  std::vector<float> step_w_;  // [step] weight of that step's term in eq. (8)
  std::vector<float> box_v_lo_, box_v_hi_, box_w_lo_, box_w_hi_;  // [step] velocity boxes
  std::vector<float> plan_v_;             // [step][pad(n_a)] speeds of eq. (10)
  std::vector<float> plan_dx_, plan_dy_;  // [step][pad(n_w)] unit-speed arcs of eq. (4)
  std::vector<float> plan_wt_;            // [step][pad(n_w)] weight_omega term
  std::vector<float> head_;               // [pad(n_w)] heading scratch
  std::vector<float> acc_x_, acc_y_, acc_cost_;  // [pad(n_w)][pad(n_a)] per plan
  std::vector<float> grid_a_, grid_w_, ref_a_, ref_w_;
  // Per-step context of the current solve.
  double v0_ = 0.0, w0_ = 0.0, l_d_ = 0.0, phi_d_ = 0.0, phi_scale2_ = 0.0, wl_ = 1.0;
  std::vector<float> leader_v_, leader_w_, leader_th_;  // [step] leader speed, rate, heading
  // [step][neighbour] predicted neighbour positions in F's frame; grown on demand (the
  // one allocation a step may make, the first time it sees more neighbours than before)
  std::vector<float> nb_x_, nb_y_;
  int n_nb_ = 0;
  double slot_x_ = 0.0, slot_y_ = 0.0;  // the slot in the leader's frame [m]
  //! Fills nb_x_, nb_y_ and n_nb_ from the finite neighbours.
  void predict_neighbours(const Neighbour* neighbours, int n) noexcept;
  //! The heading term's weight and own-rate mix for a robot with `leads` generations below.
  void heading_terms(int leads, double* weight, double* own_mix) const noexcept;
  double w_heading_ = 0.0;  // weight of the heading term in the current solve
  double own_mix_ = 1.0;    // share of the own rate in its reference's turn rate
};

}  // namespace formation
