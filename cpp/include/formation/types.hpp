#pragma once
//! @file types.hpp
//! Plain value types shared by the predictor, the geometry and the controller.
//! Units are SI throughout (metres, seconds, radians); frames follow REP-103.

#include <cmath>
#include <stdexcept>
#include <string>

namespace formation {

//! Setup-time error (invalid configuration or argument). Never thrown from a control
//! step: the hot path reports a Status instead. Mapped to ValueError in Python.
class Error : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

//! Planar pose of a robot's centre.
struct Pose2 {
  double x = 0.0;      //!< [m] forward (x of the frame it is expressed in)
  double y = 0.0;      //!< [m] left
  double theta = 0.0;  //!< [rad] heading, counter-clockwise from +x, wrapped to (-pi, pi]
};

//! Unicycle velocity, held constant over a control period (paper eq. 3).
struct Twist2 {
  double v = 0.0;      //!< [m/s] translational speed along the body x axis
  double omega = 0.0;  //!< [rad/s] angular speed, counter-clockwise positive
};

//! Actuation limits of a differential-drive robot.
struct Limits {
  double v_min = 0.0;      //!< [m/s] lowest translational speed (0: no reversing)
  double v_max = 0.6;      //!< [m/s] highest translational speed
  double omega_max = 1.5;  //!< [rad/s] highest |omega|
  double a_max = 0.5;      //!< [m/s^2] highest |dv/dt|
  double alpha_max = 3.0;  //!< [rad/s^2] highest |domega/dt|

  //! Throws formation::Error naming the first invalid field.
  void validate() const;
};

//! A follower's place relative to its leader in the l-phi model (paper Fig. 2).
struct Slot {
  double l = 0.8;    //!< [m] distance between the centres
  double phi = 0.0;  //!< [rad] direction of F's centre in L's body frame, in [0, 2*pi)
};

//! Formation error of eq. (6): e_l = l_d - l, e_phi = wrap(phi_d - phi).
struct SlotError {
  double e_l = 0.0;    //!< [m]
  double e_phi = 0.0;  //!< [rad] wrapped to (-pi, pi]
};

//! Outcome of a control step. Anything but Ok means the command is a safe fallback.
enum class Status {
  Ok = 0,            //!< the search ran on valid inputs
  InvalidInput = 1,  //!< a non-finite input: the command decelerates within the limits
};

const char* to_string(Status s) noexcept;

inline bool is_finite(const Pose2& p) noexcept {
  return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.theta);
}
inline bool is_finite(const Twist2& t) noexcept {
  return std::isfinite(t.v) && std::isfinite(t.omega);
}
inline bool is_finite(const Slot& s) noexcept {
  return std::isfinite(s.l) && std::isfinite(s.phi);
}

}  // namespace formation
