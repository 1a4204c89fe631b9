#pragma once
//! @file geometry.hpp
//! The l-phi leader-follower geometry (paper section III) and the camera measurement model
//! (section IV). Conventions: docs/conventions.md.

#include "formation/types.hpp"

namespace formation {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;

//! Wraps an angle to (-pi, pi].
double wrap_pi(double a) noexcept;
//! Wraps an angle to [0, 2*pi).
double wrap_2pi(double a) noexcept;

//! `b` expressed in the frame of `a` (both given in a common frame): a^-1 * b.
Pose2 relative(const Pose2& a, const Pose2& b) noexcept;
//! Composition a * b: `b` given in the frame of `a`, returned in a's parent frame.
Pose2 compose(const Pose2& a, const Pose2& b) noexcept;
//! Inverse of a pose: the parent frame's origin expressed in the pose's frame.
Pose2 inverse(const Pose2& a) noexcept;

//! Measured (l, phi) from the leader's pose in the follower's body frame.
//! phi = atan2 of F's centre expressed in L's frame, in [0, 2*pi); l = |that vector|.
Slot slot_from_relative(const Pose2& leader) noexcept;

//! Position of a follower sitting exactly in `slot`, in the leader's body frame.
void slot_position(const Slot& slot, double* x, double* y) noexcept;

//! The follower's pose in the leader's frame from a slot and the follower's heading
//! relative to the leader's (theta_f - theta_l). The inverse of slot_from_relative:
//! slot_from_relative(inverse(follower_in_leader(s, h))) == s.
Pose2 follower_in_leader(const Slot& slot, double relative_heading) noexcept;

//! Error of eq. (6): e_l = desired.l - measured.l, e_phi = wrap(desired.phi - measured.phi).
SlotError slot_error(const Slot& desired, const Slot& measured) noexcept;

//! L's pose in F's body frame from what F's camera measures of L's mark:
//! distance d [m] (centre to mark axis), bearing beta [rad] of L's centre in F's frame,
//! azimuth alpha [rad] of F's centre in L's frame (alpha = phi).
//! Returns (d cos beta, d sin beta, wrap(beta + pi - alpha)).
Pose2 relative_pose_from_mark(double distance, double bearing, double azimuth) noexcept;

//! What a camera at F would measure of L's mark, the inverse of relative_pose_from_mark.
struct MarkMeasurement {
  double distance = 0.0;  //!< [m] horizontal, centre to centre
  double bearing = 0.0;   //!< [rad] direction of L's centre in F's frame, (-pi, pi]
  double azimuth = 0.0;   //!< [rad] direction of F's centre in L's frame, [0, 2*pi)
};
MarkMeasurement mark_from_relative(const Pose2& leader) noexcept;

}  // namespace formation
