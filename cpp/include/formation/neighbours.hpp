#pragma once
//! @file neighbours.hpp
//! What a follower knows of the robots it sees besides its leader: their velocities,
//! estimated from successive sightings of their marks (docs/controller.md, "Collision
//! avoidance"). A follower hears only its own leader (the paper's setting), so any other
//! robot's velocity comes from its own camera: each mark gives that robot's pose in the
//! follower's frame, and two sightings with the follower's own motion over the time
//! between them taken out give the robot's displacement. Its speed along its heading and
//! its turn rate, smoothed, are what the controller's separation term predicts it with.

#include <vector>

#include "formation/types.hpp"

namespace formation {

struct NeighbourVelocityConfig {
  double smoothing = 0.3;  //!< weight of a new difference in the exponential filter, (0, 1]
  double max_gap = 0.25;   //!< [s] a robot not seen for longer starts afresh
  double v_limit = 2.0;    //!< [m/s] a difference faster than this is clipped (a misread)
  double omega_limit = 3.0;  //!< [rad/s] likewise for the turn rate
  //! Throws formation::Error naming the field and its value.
  void validate() const;
};

//! One robot's estimator. update() once per control period, with every mark read.
//! Allocates only when it sees more distinct robots at once than ever before.
class NeighbourVelocities {
 public:
  explicit NeighbourVelocities(const NeighbourVelocityConfig& config = {});

  //! One period at time `t` [s]: `own_motion` is this robot's velocity over the time since
  //! the previous call (odometry); `ids[j]`, `poses[j]` (j < n) the robots read now, their
  //! poses in this robot's frame. Writes `out[j]`: the robot's (v, omega), or NaN for a
  //! robot without two sightings within max_gap. Negative IDs and non-finite poses are
  //! skipped (out NaN). A `t` not after the previous call's restarts every estimate.
  void update(double t, const Twist2& own_motion, const int* ids, const Pose2* poses, int n,
              Twist2* out);
  //! Forgets every robot.
  void reset() noexcept;
  const NeighbourVelocityConfig& config() const noexcept { return config_; }

 private:
  struct Track {
    int id = -1;
    double t = 0.0;
    Pose2 pose;          // in this robot's frame at the last update
    Twist2 twist;        // smoothed estimate
    int differences = 0;
  };
  NeighbourVelocityConfig config_;
  std::vector<Track> tracks_, next_;
  double last_t_ = 0.0;
  bool started_ = false;
};

}  // namespace formation
