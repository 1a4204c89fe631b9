"""Accuracy and speed of the mark detector on rendered scenes (and AprilTag alongside).

Matching: a detection belongs to the truth whose bearing is within 1.5 deg and distance
within 25 %; a matched detection with another ID is an ID error; an unmatched one is a
false detection. "Eligible" truths are inside the frame, unoccluded (visible >= 99.9 %)
and within the distance limit.
"""

from __future__ import annotations

import math
import time

import numpy as np

from formation import render as R

TAU = 2 * math.pi


def wrap_pi(a):
    return (a + math.pi) % TAU - math.pi


def match(dets, truth, id_of=lambda d: d.id):
    """Pairs (det, truth) and the lists of unmatched detections."""
    pairs, unmatched = [], []
    used = set()
    for d in dets:
        best, bi = 1e9, -1
        for i, t in enumerate(truth):
            db = abs(wrap_pi(d.bearing - t["bearing"]))
            if db < math.radians(1.5) and abs(d.distance / t["distance"] - 1) < 0.25 and db < best and i not in used:
                best, bi = db, i
        if bi >= 0:
            used.add(bi)
            pairs.append((d, truth[bi]))
        else:
            unmatched.append(d)
    return pairs, unmatched


class Stats:
    def __init__(self):
        self.rows = []  # per eligible truth: dict
        self.frames = 0
        self.false = 0
        self.wrong_id = 0
        self.times = []

    def add(self, dets, truth, dt, max_d=5.0):
        self.frames += 1
        self.times.append(dt)
        pairs, unmatched = match(dets, truth)
        self.false += len(unmatched)
        got = {id(t): d for d, t in pairs}
        for d, t in pairs:
            if d.id != t["id"]:
                self.wrong_id += 1
        for t in truth:
            if not t["in_image"] or t["visible"] < 0.999 or t["distance"] > max_d:
                continue
            d = got.get(id(t))
            row = dict(distance=t["distance"], azimuth=t["azimuth"], bearing=t["bearing"], found=d is not None and d.id == t["id"])
            if row["found"]:
                row["e_dist"] = d.distance / t["distance"] - 1
                row["e_az"] = wrap_pi(d.azimuth - t["azimuth"])
                row["e_bear"] = wrap_pi(d.bearing - t["bearing"])
            self.rows.append(row)

    def summary(self, d_det=4.0, d_acc=3.0):
        det = [r for r in self.rows if r["distance"] <= d_det]
        acc = [r for r in self.rows if r["distance"] <= d_acc and r["found"]]
        out = dict(frames=self.frames, false=self.false, wrong_id=self.wrong_id,
                   eligible=len(det), detected=sum(r["found"] for r in det))
        out["rate"] = out["detected"] / max(1, out["eligible"])
        if acc:
            ed = np.abs([r["e_dist"] for r in acc])
            ea = np.degrees(np.abs([r["e_az"] for r in acc]))
            eb = np.degrees(np.abs([r["e_bear"] for r in acc]))
            out.update(dist_p95=float(np.percentile(ed, 95)), dist_mean=float(np.mean([r["e_dist"] for r in acc])),
                       az_p90=float(np.percentile(ea, 90)), az_max=float(ea.max()), az_p50=float(np.median(ea)),
                       bear_p95=float(np.percentile(eb, 95)), bear_max=float(eb.max()), n_acc=len(acc))
        t = np.array(self.times) * 1e3
        out["ms_mean"] = float(t.mean()) if len(t) else 0.0
        out["ms_p95"] = float(np.percentile(t, 95)) if len(t) else 0.0
        return out


def run_random(spec, n, seed=0, detector=None, camera=None, progress=False, **kw):
    import formation_cpp as fc

    rng = np.random.default_rng(seed)
    st = Stats()
    for i in range(n):
        sc = R.random_scene(rng, spec, **kw)
        img, truth = R.render(sc, spec)
        det = detector or fc.MarkDetector(sc.camera.to_fc(), spec)
        t0 = time.perf_counter()
        dets = det.detect(img)
        st.add(dets, truth, time.perf_counter() - t0)
        if progress and (i + 1) % 100 == 0:
            print(i + 1, st.summary(), flush=True)
    return st
