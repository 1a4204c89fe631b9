"""What a follower knows of the robots it sees besides its leader: their velocities,
estimated from successive sightings of their marks.

A follower hears only its own leader (the paper's setting), so the velocity of any other
robot in view comes from its own camera: each mark gives that robot's pose in the
follower's frame (distance, bearing, azimuth: docs/conventions.md), and two sightings with
the follower's own motion (odometry) taken out give the robot's displacement. Its speed
along its heading and its turn rate, smoothed over a few periods, are what the collision
avoidance term predicts it with (docs/controller.md, "Collision avoidance"). The estimator
is the core's ``formation_cpp.NeighbourVelocities``, the one formation-robot runs; this
module holds one per follower.
"""
from __future__ import annotations

import numpy as np

from formation.sim.controllers import import_core


class NeighbourVelocities:
    """One core estimator per follower. ``update`` returns (N, K, 2) [v, omega], NaN for a
    robot without two sightings within ``max_gap`` [s]."""

    def __init__(self, n: int, period: float, smoothing: float = 0.3, max_gap: float = 0.25):
        fc = import_core()
        cfg = fc.NeighbourVelocityConfig(smoothing=smoothing, max_gap=max_gap)
        self.period = float(period)
        self._est = [fc.NeighbourVelocities(cfg) for _ in range(n)]

    def update(self, t: float, own_motion: np.ndarray, ids: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """One period at ``t`` [s]. own_motion (N, 2) [m/s, rad/s]: each follower's velocity
        since the previous call; ids (N, K) the robots in view (-1 pad); poses (N, K, 3)
        their poses in the follower's frame now."""
        n, k = ids.shape
        out = np.full((n, k, 2), np.nan)
        poses = np.ascontiguousarray(poses, dtype=float)
        ids = np.ascontiguousarray(ids, dtype=np.int64)
        for i, est in enumerate(self._est):
            out[i] = est.update(float(t), float(own_motion[i, 0]), float(own_motion[i, 1]), ids[i], poses[i])
        return out

    def reset(self, which: np.ndarray) -> None:
        """Forgets what the followers ``which`` had seen."""
        for i in np.nonzero(np.asarray(which, bool))[0]:
            self._est[i].reset()
