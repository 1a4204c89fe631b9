"""Sensor models: the only path from the world's truth to an agent.

A sensor model turns a :class:`Truth` snapshot into :class:`Detections`: for each
observing robot, the robots it sees, each as (ID, distance, bearing, azimuth), the
quantities the identity mark gives (paper section IV; docs/conventions.md):

* distance [m], horizontal, centre to centre;
* bearing [rad] of the seen robot's centre in the observer's frame, (-pi, pi];
* azimuth [rad] of the observer's centre in the seen robot's frame, [0, 2*pi) (= phi).

Everything that models a sensor implements :class:`SensorModel` (one method, ``sense``).
The default :class:`MarkSensor` is a noise-and-visibility model; a renderer plus the real
mark detector can implement the same interface (``PerObserverSensor`` makes that a
per-robot loop) and drop in without touching the agents.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np

from formation.sim import geometry as geo
from formation.sim.world import neighbour_pairs


@dataclass
class Truth:
    """What only sensor models may read: every robot's true pose at ``time``."""

    ids: np.ndarray     #: (N,) robot IDs (the IDs printed on their marks)
    poses: np.ndarray   #: (N, 3) [x m, y m, theta rad] in the world frame
    radius: float       #: [m] robot (and occluder) radius
    time: float         #: [s]


@dataclass
class Detections:
    """Flat arrays, one row per detection. ``observer`` indexes the robots in ``Truth``
    order (the agent that made the detection); ``target_id`` is what the mark reads."""

    observer: np.ndarray
    target_id: np.ndarray
    distance: np.ndarray
    bearing: np.ndarray
    azimuth: np.ndarray

    @staticmethod
    def empty() -> "Detections":
        z = np.zeros(0)
        zi = np.zeros(0, dtype=np.int64)
        return Detections(zi, zi.copy(), z, z.copy(), z.copy())

    def __len__(self) -> int:
        return len(self.observer)

    def for_observer(self, index: int) -> list[tuple[int, float, float, float]]:
        """The detections one agent made, as (id, distance, bearing, azimuth) tuples."""
        k = np.nonzero(self.observer == index)[0]
        return [(int(self.target_id[m]), float(self.distance[m]), float(self.bearing[m]),
                 float(self.azimuth[m])) for m in k]


class SensorModel(abc.ABC):
    """One interface for every sensor: truth in, detections out."""

    @abc.abstractmethod
    def sense(self, truth: Truth, rng: np.random.Generator) -> Detections:
        """Detections of every observer at ``truth.time``. May use ``rng`` for noise."""


class PerObserverSensor(SensorModel):
    """Base for sensors that work one robot at a time (e.g. render a camera image, run
    the mark detector on it). Implement ``sense_one``."""

    @abc.abstractmethod
    def sense_one(self, truth: Truth, observer: int, rng: np.random.Generator
                  ) -> list[tuple[int, float, float, float]]:
        """(id, distance, bearing, azimuth) of what robot ``observer`` sees."""

    def sense(self, truth: Truth, rng: np.random.Generator) -> Detections:
        rows = [(i,) + d for i in range(len(truth.ids)) for d in self.sense_one(truth, i, rng)]
        if not rows:
            return Detections.empty()
        a = np.array(rows, dtype=float)
        return Detections(a[:, 0].astype(np.int64), a[:, 1].astype(np.int64), a[:, 2], a[:, 3], a[:, 4])


@dataclass
class MarkSensorConfig:
    """Noise and visibility of the mark-reading cameras. Defaults until the mark issue
    measures the real accuracy: 1 % distance, 0.2 deg bearing, 2 deg azimuth."""

    sigma_distance_rel: float = 0.01  #: [1] std of distance error / distance
    sigma_bearing: float = np.deg2rad(0.2)  #: [rad]
    sigma_azimuth: float = np.deg2rad(2.0)  #: [rad]
    max_range: float = 6.0            #: [m] centre to centre; marks beyond are not read
    min_range: float = 0.0            #: [m] closer marks are not read (too big in the image)
    #: cameras as (yaw [rad], horizontal field of view [rad]); default four 90 deg cameras
    cameras: list = field(default_factory=lambda: [(k * np.pi / 2, np.pi / 2) for k in range(4)])
    occlusion: bool = True            #: other robots' bodies hide marks behind them
    #: the closest robots (per observer) tested as occluders; exact while every robot has
    #: fewer robots than this within max_range, and keeps 1000-robot teams affordable
    occluders_nearest: int = 32
    dropout_prob: float = 0.02        #: [1] chance that a visible mark is missed
    outlier_prob: float = 0.002       #: [1] chance that a reading is wildly wrong


class MarkSensor(SensorModel):
    """Noisy identity-mark readings with field of view, range, occlusion, dropouts and
    outliers, vectorised over all observers."""

    def __init__(self, config: MarkSensorConfig | None = None):
        self.config = config or MarkSensorConfig()
        probe = np.linspace(-np.pi, np.pi, 7201)
        self._all_round = bool(self._cameras_see(probe).all())   # e.g. four 90 deg cameras

    def _cameras_see(self, bearing: np.ndarray) -> np.ndarray:
        ok = np.zeros(bearing.shape, dtype=bool)
        for yaw, fov in self.config.cameras:
            ok |= np.abs(geo.wrap_pi(bearing - yaw)) <= 0.5 * fov + 1e-12
        return ok

    def _in_view(self, bearing: np.ndarray) -> np.ndarray:
        if self._all_round:
            return np.ones(bearing.shape, dtype=bool)
        return self._cameras_see(bearing)

    def sense(self, truth: Truth, rng: np.random.Generator) -> Detections:
        c = self.config
        poses = truth.poses
        i, j = neighbour_pairs(poses[:, :2], c.max_range)
        if len(i) == 0:
            return Detections.empty()
        # exact readings (= geo.mark_from_relative(geo.relative(observer, target)), fewer passes):
        # the world direction from observer to target gives both angles
        dx = poses[j, 0] - poses[i, 0]
        dy = poses[j, 1] - poses[i, 1]
        d = np.hypot(dx, dy)
        psi = np.arctan2(dy, dx)
        b = geo.wrap_pi(psi - poses[i, 2])                 # target seen from the observer
        a = geo.wrap_2pi(psi + np.pi - poses[j, 2])         # observer seen from the target
        keep = (d >= c.min_range) & self._in_view(b)
        if c.occlusion:
            keep &= ~self._occluded(i, d, b, truth.radius, c.occluders_nearest)
        if c.dropout_prob > 0:
            keep &= rng.random(len(i)) >= c.dropout_prob
        i, j, d, b, a = i[keep], j[keep], d[keep], b[keep], a[keep]
        n = len(i)
        d = d * (1.0 + c.sigma_distance_rel * rng.standard_normal(n))
        b = b + c.sigma_bearing * rng.standard_normal(n)
        a = a + c.sigma_azimuth * rng.standard_normal(n)
        if c.outlier_prob > 0:
            out = rng.random(n) < c.outlier_prob
            k = int(out.sum())
            if k:
                d[out] *= rng.uniform(0.5, 1.5, k)
                b[out] += rng.uniform(-0.3, 0.3, k)
                a[out] = rng.uniform(0.0, 2 * np.pi, k)
        return Detections(i, truth.ids[j].copy(), np.maximum(d, 0.0), geo.wrap_pi(b), geo.wrap_2pi(a))

    @staticmethod
    def _occluded(i: np.ndarray, d: np.ndarray, b: np.ndarray, radius: float, nearest: int) -> np.ndarray:
        """True where another robot's disc crosses the line of sight from the observer to the
        target's centre, in front of the target.

        Pairs are grouped per observer into a padded (observers, K, 2) table of relative
        positions sorted by distance. The ``nearest`` closest robots of each observer are
        its candidate occluders (the near ones hide the most; this bounds the work at
        K x nearest per observer). With G = P Q^T (one batched matmul) occluder o lies along
        the sight line to t at G[t, o] / d_t and off it by sqrt(d_o^2 - along^2)."""
        order = np.lexsort((d, i))
        i, d, b = i[order], d[order], b[order]
        count = np.bincount(i)
        obs = np.nonzero(count)[0]
        count = count[obs]
        start = np.concatenate(([0], np.cumsum(count)[:-1]))
        k = int(count.max())
        m = min(k, int(nearest))
        rows = np.repeat(np.arange(len(obs)), count)
        cols = np.arange(len(i)) - np.repeat(start, count)
        # float32: centimetre geometry over metres needs no more, and halves the traffic
        X = np.zeros((len(obs), k), np.float32)
        Y = np.zeros((len(obs), k), np.float32)
        D = np.full((len(obs), k), np.inf, np.float32)   # padding: infinitely far, hides nothing
        X[rows, cols] = d * np.cos(b)
        Y[rows, cols] = d * np.sin(b)
        D[rows, cols] = d
        D2 = np.where(np.isfinite(D), D * D, np.float32(1.0))
        r2 = np.float32(radius * radius)
        occ = np.empty((len(obs), k), dtype=bool)
        step = 64   # observers per block: the (block, K, m) temporaries stay in cache
        for a in range(0, len(obs), step):
            sl = slice(a, a + step)
            x, y, dd, dd2 = X[sl], Y[sl], D[sl], D2[sl]
            dq = dd[:, None, :m]
            dot = x[:, :, None] * x[:, None, :m]        # p_t . p_o
            dot += y[:, :, None] * y[:, None, :m]
            with np.errstate(invalid="ignore"):
                hides = dot > 0                            # in front of the observer
                hides &= dq < dd[:, :, None]               # nearer than the target
                dot *= dot
                dot /= dd2[:, :, None]                     # along^2 = (p_t . p_o)^2 / d_t^2
                hides &= (dq * dq - dot) < r2              # perp^2 = d_o^2 - along^2 < r^2
            occ[sl] = hides.any(-1)
        out = np.empty(len(order), dtype=bool)
        out[order] = occ[rows, cols]
        return out
