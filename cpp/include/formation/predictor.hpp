#pragma once
//! @file predictor.hpp
//! Kinematic prediction of a unicycle under piecewise-constant velocity (paper section II).

#include <cstddef>

#include "formation/types.hpp"

namespace formation {

//! Exact pose after moving with constant `twist` for `dt` seconds from `pose`.
//!
//! The arc of eq. (4), written in chord form so that it is continuous as omega -> 0:
//!   x' = x + v dt sinc(omega dt / 2) cos(theta + omega dt / 2), y' likewise with sin,
//!   theta' = wrap(theta + omega dt).
//! sinc uses its Taylor series for |omega dt / 2| < 1e-3, so there is no division by a
//! small omega; at omega = 0 this is the straight line that eq. (5) intends (the paper's
//! eq. (5) drops the factor dt: the displacement is v_i dt, not v_i).
//! @param dt [s] may be negative (prediction backwards) or zero.
Pose2 predict(const Pose2& pose, const Twist2& twist, double dt) noexcept;

//! sin(h) / h, exact to double precision for every finite h, 1 at h = 0.
double sinc(double h) noexcept;

//! Rolls `pose` through `n` velocities, each held for `dt` (the sum of eq. (4)).
//! Writes the pose after each period to `out[0..n-1]`; returns the final pose.
Pose2 rollout(const Pose2& pose, const Twist2* twists, std::size_t n, double dt,
              Pose2* out = nullptr) noexcept;

}  // namespace formation
