"""What a follower knows of the robots it sees besides its leader: their velocities,
estimated from successive sightings of their marks.

A follower hears only its own leader (the paper's setting), so the velocity of any other
robot in view comes from its own camera: each mark gives that robot's pose in the
follower's frame (distance, bearing, azimuth: docs/conventions.md), and two sightings one
period apart, with the follower's own motion over that period (odometry) taken out, give
the robot's displacement. Its speed along its own heading and its turn rate, smoothed
over a few periods, are what the collision-avoidance term predicts it with
(docs/controller.md, "Collision avoidance"). A robot not seen in the previous period has
no estimate yet (NaN): the caller falls back to the team's common motion.
"""
from __future__ import annotations

import numpy as np

from formation.sim import geometry as geo


class NeighbourVelocities:
    """Per follower, per robot ID in view: the last pose seen and a smoothed (v, omega).

    ``smoothing`` is the weight of a new difference in the exponential filter (1: none);
    a sighting gap longer than ``max_gap`` [s] restarts the robot's estimate.
    """

    def __init__(self, n: int, period: float, smoothing: float = 0.3, max_gap: float = 0.25,
                 v_limit: float = 2.0, omega_limit: float = 3.0):
        self.period = float(period)
        self.smoothing = float(smoothing)
        self.max_gap = float(max_gap)
        self.v_limit, self.omega_limit = float(v_limit), float(omega_limit)
        # per follower: id -> [t, x, y, theta, v, omega, n_differences]
        self._seen: list[dict[int, np.ndarray]] = [{} for _ in range(n)]

    def update(self, t: float, own_motion: np.ndarray, ids: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """One period. own_motion (N, 2) [m/s, rad/s]: each follower's velocity over the
        period just gone; ids (N, K) the robots in view (-1 pad); poses (N, K, 3) their
        poses in the follower's frame now. Returns (N, K, 2) [v, omega] (NaN: no estimate)."""
        n, k = ids.shape
        out = np.full((n, k, 2), np.nan)
        # each follower's own displacement over the period (an exact arc): every stored
        # sighting is moved into the follower's present frame, seen again or not
        back = geo.inverse(geo.predict(np.zeros((n, 3)), own_motion, self.period))
        a = self.smoothing
        for i in range(n):
            kept: dict[int, np.ndarray] = {}
            for rid, rec in self._seen[i].items():
                if t - rec[0] <= self.max_gap + 1e-9:
                    rec[1:4] = geo.compose(back[i], rec[1:4])
                    kept[rid] = rec
            for j in range(k):
                rid = int(ids[i, j])
                if rid < 0 or not np.all(np.isfinite(poses[i, j])):
                    continue
                x, y, th = poses[i, j]
                new = np.array([t, x, y, th, np.nan, np.nan, 0.0])
                old = kept.get(rid)
                if old is not None and t - old[0] > 1e-9:
                    gap = t - old[0]
                    turn = geo.wrap_pi(th - old[3])
                    mid = old[3] + 0.5 * turn
                    v = ((x - old[1]) * np.cos(mid) + (y - old[2]) * np.sin(mid)) / gap
                    v = float(np.clip(v, -self.v_limit, self.v_limit))
                    w = float(np.clip(turn / gap, -self.omega_limit, self.omega_limit))
                    if old[6] >= 1:
                        v = (1 - a) * old[4] + a * v
                        w = (1 - a) * old[5] + a * w
                    new[4:7] = (v, w, old[6] + 1)
                    out[i, j] = (v, w)
                kept[rid] = new
            self._seen[i] = kept
        return out

    def reset(self, which: np.ndarray) -> None:
        """Forgets what the followers ``which`` had seen."""
        for i in np.nonzero(np.asarray(which, bool))[0]:
            self._seen[i] = {}
