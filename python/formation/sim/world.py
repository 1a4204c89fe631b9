"""The simulated world: true unicycles, their actuators, and contact bookkeeping.

Only the world holds true poses. Agents never read them: the sensor model
(:mod:`formation.sim.sensors`) is the single path from truth to an agent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from formation.sim import geometry as geo

#: The paper's AIM robot is about 50 cm across (section V.B).
ROBOT_RADIUS_M = 0.25


@dataclass
class ActuatorLimits:
    """What a robot's drive can do. Same fields and units as ``formation_cpp.Limits``."""

    v_min: float = 0.0      #: [m/s] lowest translational speed (0: no reversing)
    v_max: float = 0.6      #: [m/s]
    omega_max: float = 1.5  #: [rad/s] highest |omega|
    a_max: float = 0.5      #: [m/s^2] highest |dv/dt|
    alpha_max: float = 3.0  #: [rad/s^2] highest |domega/dt|

    def as_dict(self) -> dict:
        return {k: float(getattr(self, k)) for k in ("v_min", "v_max", "omega_max", "a_max", "alpha_max")}


def neighbour_pairs(xy: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """All ordered pairs (i, j), i != j, with |xy[j] - xy[i]| <= radius.

    A uniform grid of cell size ``radius`` keeps this O(N k) for N robots with k
    neighbours each, so a team of 1000 costs a few milliseconds, not a 10^6 matrix.
    The order of the pairs is deterministic but otherwise unspecified.
    """
    xy = np.asarray(xy, dtype=float)
    n = len(xy)
    if n < 2 or radius <= 0:
        e = np.zeros(0, dtype=np.int64)
        return e, e
    if n <= 256:  # small teams: the dense matrix is cheaper than the grid (measured)
        dx = xy[:, 0, None] - xy[None, :, 0]
        dy = xy[:, 1, None] - xy[None, :, 1]
        mask = dx * dx + dy * dy <= radius * radius
        np.fill_diagonal(mask, False)
        i, j = np.nonzero(mask)
        return i.astype(np.int64), j.astype(np.int64)
    cell = np.floor((xy - xy.min(0)) / radius).astype(np.int64)
    span = int(cell[:, 1].max()) + 3
    key = (cell[:, 0] + 1) * span + (cell[:, 1] + 1)
    order = np.argsort(key, kind="stable")
    skey = key[order]
    ii, jj = [], []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            target = key + dx * span + dy
            lo = np.searchsorted(skey, target, "left")
            hi = np.searchsorted(skey, target, "right")
            cnt = hi - lo
            tot = int(cnt.sum())
            if tot == 0:
                continue
            src = np.repeat(np.arange(n), cnt)
            # position within each run: 0..cnt-1
            starts = np.repeat(lo - np.concatenate(([0], np.cumsum(cnt)[:-1])), cnt)
            idx = np.arange(tot) + starts
            ii.append(src)
            jj.append(order[idx])
    i = np.concatenate(ii)
    j = np.concatenate(jj)
    d2 = ((xy[j] - xy[i]) ** 2).sum(-1)
    keep = (i != j) & (d2 <= radius * radius)
    return i[keep], j[keep]


class World:
    """True state of N robots: poses (N, 3) [m, m, rad] and velocities (N, 2) [m/s, rad/s].

    ``step(commands, dt, substeps)`` holds each robot's command over the control period
    and integrates exact arcs at ``dt / substeps``. At each substep the actuator moves
    the velocity towards the command by at most a_max and alpha_max times the substep and
    clips it to the velocity limits, so no robot ever exceeds its limits whatever its
    controller asks for. Robots are discs of radius ``radius``; they do not bounce off
    each other (contacts are counted by the metrics, not resolved).
    """

    def __init__(self, ids, poses, limits: list[ActuatorLimits], radius: float = ROBOT_RADIUS_M,
                 twists=None):
        self.ids = np.asarray(ids, dtype=np.int64)
        self.poses = np.array(poses, dtype=float).reshape(-1, 3)
        self.poses[:, 2] = geo.wrap_pi(self.poses[:, 2])
        n = len(self.ids)
        if len(self.poses) != n or len(limits) != n:
            raise ValueError("ids, poses and limits must have one entry per robot")
        self.twists = np.zeros((n, 2)) if twists is None else np.array(twists, dtype=float)
        self.radius = float(radius)
        self.time = 0.0
        lim = np.array([[l.v_min, l.v_max, l.omega_max, l.a_max, l.alpha_max] for l in limits], float)
        self.v_min, self.v_max, self.omega_max, self.a_max, self.alpha_max = lim.T
        #: peak |dv/dt| and |domega/dt| actually produced, per robot, from the substeps
        self.peak_accel = np.zeros(n)
        self.peak_alpha = np.zeros(n)

    @property
    def n(self) -> int:
        return len(self.ids)

    def step(self, commands: np.ndarray, dt: float, substeps: int = 10) -> None:
        """Advances by dt [s] with commands (N, 2) [v, omega] held over it."""
        cmd = np.asarray(commands, dtype=float)
        cmd = np.where(np.isfinite(cmd), cmd, 0.0)  # a broken command brakes (STYLE: stale -> brake)
        h = dt / substeps
        v_target = np.clip(cmd[:, 0], self.v_min, self.v_max)
        w_target = np.clip(cmd[:, 1], -self.omega_max, self.omega_max)
        # The actuator ramps each velocity towards its target at the acceleration limit:
        # after j substeps it has moved min(|gap|, a_max h j) (the same as clipping the change
        # substep by substep). All substeps at once, as (substeps, N) arrays.
        j = np.arange(1, substeps + 1)[:, None]
        v0, w0 = self.twists[:, 0], self.twists[:, 1]
        gv, gw = v_target - v0, w_target - w0
        V = v0 + np.sign(gv) * np.minimum(np.abs(gv), self.a_max * h * j)
        W = w0 + np.sign(gw) * np.minimum(np.abs(gw), self.alpha_max * h * j)
        prev_v = np.vstack([v0[None], V[:-1]])
        prev_w = np.vstack([w0[None], W[:-1]])
        np.maximum(self.peak_accel, (np.abs(V - prev_v) / h).max(0), out=self.peak_accel)
        np.maximum(self.peak_alpha, (np.abs(W - prev_w) / h).max(0), out=self.peak_alpha)
        # exact arc per substep (eq. 4, chord form) at that substep's velocity (eq. 3)
        th0 = self.poses[:, 2] + h * (np.cumsum(W, 0) - W)        # heading at each substep start
        half = 0.5 * W * h
        chord = V * h * geo.sinc(half)
        mid = th0 + half
        self.poses = np.stack([self.poses[:, 0] + (chord * np.cos(mid)).sum(0),
                               self.poses[:, 1] + (chord * np.sin(mid)).sum(0),
                               geo.wrap_pi(self.poses[:, 2] + h * W.sum(0))], -1)
        self.twists = np.stack([V[-1], W[-1]], -1)
        self.time += dt

    def contacts(self, pair_radius: float | None = None):
        """Pairs (i < j) closer than one diameter, and every robot's nearest distance [m].

        Nearest distances farther than ``pair_radius`` (default 4 diameters) are reported
        as inf: nothing else is near.
        """
        r = pair_radius if pair_radius is not None else 8.0 * self.radius
        i, j = neighbour_pairs(self.poses[:, :2], r)
        d = np.hypot(*(self.poses[j, :2] - self.poses[i, :2]).T) if len(i) else np.zeros(0)
        nearest = np.full(self.n, np.inf)
        if len(i):
            np.minimum.at(nearest, i, d)
        hit = (d < 2.0 * self.radius) & (i < j)
        return np.stack([i[hit], j[hit]], -1), nearest
