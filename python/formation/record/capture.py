"""What a simulated run records beyond its Result: each tick's detections, who sent
messages, the plans sent and each follower's estimate of its leader.

Pass an instance as ``simulate(..., tap=Capture())``; it copies a few small arrays per
tick (the detections of a diamond tick are a dozen rows)."""

from __future__ import annotations

import numpy as np


class Capture:
    def __init__(self):
        self.det_tick: list[np.ndarray] = []     # per tick: (D,) tick index
        self.det_rows: list[np.ndarray] = []     # per tick: (D, 5) observer, id, distance, bearing, azimuth
        self.sent: list[tuple[int, np.ndarray, np.ndarray]] = []   # (tick, robot indices, plans rows)
        self.estimate: list[np.ndarray] = []     # per tick: (F, 3) leader in the follower's frame
        self.estimate_valid: list[np.ndarray] = []

    def __call__(self, *, k, t, detections, sent, plans, leader_estimate, estimate_valid):
        d = detections
        if len(d):
            self.det_tick.append(np.full(len(d), k, np.int64))
            self.det_rows.append(np.stack([d.observer, d.target_id, d.distance, d.bearing, d.azimuth], -1)
                                 .astype(float))
        if len(sent):
            who = np.asarray(sent, dtype=np.int64).copy()
            self.sent.append((k, who, np.asarray(plans, dtype=float)[who].copy()))
        self.estimate.append(np.asarray(leader_estimate, dtype=float).copy())
        self.estimate_valid.append(np.asarray(estimate_valid, dtype=bool).copy())

    def detections(self) -> tuple[np.ndarray, np.ndarray]:
        """(D,) tick and (D, 5) rows [observer index, id, distance, bearing, azimuth]."""
        if not self.det_rows:
            return np.zeros(0, np.int64), np.zeros((0, 5))
        return np.concatenate(self.det_tick), np.concatenate(self.det_rows)

    def sends(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(S,) tick, (S,) robot index and (S, 12) plan row of every message sent."""
        if not self.sent:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 12))
        ticks = np.concatenate([np.full(len(w), k, np.int64) for k, w, _ in self.sent])
        return ticks, np.concatenate([w for _, w, _ in self.sent]), np.concatenate([p for _, _, p in self.sent])
