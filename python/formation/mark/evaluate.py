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
from formation.mark import AZIMUTH_MARGIN_MIN

TAU = 2 * math.pi


def wrap_pi(a):
    return (a + math.pi) % TAU - math.pi


def match(dets, truth, id_of=lambda d: d.id):
    """Pairs (det, truth) and the unmatched detections. A detection near a truth of its
    own ID is that truth's (a robot right behind another is not a wrong ID); otherwise
    the nearest truth in bearing within the tolerances, and then a different ID there is
    an ID error."""
    pairs, unmatched = [], []
    used = set()

    def near(d, t):
        db = abs(wrap_pi(d.bearing - t["bearing"]))
        return db < math.radians(1.5) and abs(d.distance / t["distance"] - 1) < 0.25, db

    for d in dets:
        best, bi = 1e9, -1
        for same in (True, False):
            for i, t in enumerate(truth):
                if i in used or (t["id"] == id_of(d)) != same:
                    continue
                ok, db = near(d, t)
                if ok and db < best:
                    best, bi = db, i
            if bi >= 0:
                break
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
                row["az_margin"] = getattr(d, "azimuth_margin", 1.0)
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
            # Reads whose azimuth another part of the pattern fits about as well
            # (Detection.azimuth_margin under AZIMUTH_MARGIN_MIN): within d_acc, and beyond.
            amb = np.array([r["az_margin"] < AZIMUTH_MARGIN_MIN for r in acc])
            out["az_ambiguous"] = int(amb.sum())
            out["az_max_sound"] = float(ea[~amb].max()) if (~amb).any() else 0.0
        far = [r for r in self.rows if d_acc < r["distance"] <= d_det and r["found"]]
        if far:
            out["az_ambiguous_far"] = int(sum(r["az_margin"] < AZIMUTH_MARGIN_MIN for r in far))
            out["n_far"] = len(far)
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


# ------------------------------------------------------------------ AprilTag side

_APRIL = None


def apriltag_detector():
    """One pupil-apriltags detector for the process (FIELD_NOTES: deleting one can corrupt
    memory), tag36h11, decimate 2, one thread."""
    global _APRIL
    if _APRIL is None:
        from pupil_apriltags import Detector

        class _ProcessDetector(Detector):
            # pupil-apriltags' __del__ frees the tag family before the detector, whose
            # destroy then reads it: a segfault at interpreter exit (seen in
            # bench/bench_mark.py, exit code 139). This one lives as long as the process,
            # so the OS frees it.
            def __del__(self):
                pass

        _APRIL = _ProcessDetector(families="tag36h11", nthreads=1, quad_decimate=2.0, quad_sigma=0.0,
                                  refine_edges=1, decode_sharpening=0.25)
    return _APRIL


class TagReading:
    """An AprilTag box read as a mark: id, distance, bearing, azimuth (camera body frame)."""

    def __init__(self, rid, distance, bearing, azimuth, area):
        self.id, self.distance, self.bearing, self.azimuth, self.area = rid, distance, bearing, azimuth, area
        self.quality = 1.0


def tag_pose(corners, cam, tag_size):
    """(R, t) of a tag from its four corners, in apriltag's frame (x right, y down, z into
    the tag): OpenCV's IPPE for squares, which picks the better of the two planar poses.
    pupil-apriltags' own estimate_tag_pose gives the same pose but prints "Error, more
    than one new minima found." to stderr whenever its second minimum is ambiguous (its
    orthogonal iteration's fix_pose_ambiguities), so we do not call it."""
    import cv2

    h = tag_size / 2
    obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], float)  # pupil-apriltags' corner order
    _, rvec, tvec = cv2.solvePnP(obj, np.asarray(corners, float), cam.K(), None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    return cv2.Rodrigues(rvec)[0], tvec.ravel()


def apriltag_read(gray, cam, spec, tag_size):
    """Detects tags and turns each box's most face-on tag into (id, d, bearing, azimuth)."""
    det = apriltag_detector()
    tags = det.detect(gray, estimate_tag_pose=False)
    best = {}
    for t in tags:
        R_, tv = tag_pose(t.corners, cam, tag_size)
        rid, face = divmod(int(t.tag_id), 4)
        z = R_[:, 2]  # into the tag, camera optical frame
        axis = tv + spec.radius_m * z
        fwd, left = axis[2], -axis[0]
        n_f, n_l = -z[2], z[0]  # outward normal in (forward, left)
        c_f, c_l = -fwd, -left  # axis -> camera
        ang = math.atan2(n_f * c_l - n_l * c_f, n_f * c_f + n_l * c_l)
        facing = abs(ang)
        rd = TagReading(rid, math.hypot(fwd, left), math.atan2(left, fwd), (face * math.pi / 2 + ang) % TAU, facing)
        if rid not in best or facing < best[rid].area:
            best[rid] = rd
    return list(best.values())


# ------------------------------------------------------------------ scene sets

def sweep_scene(rng, spec, distance, azimuth, kind="mark", rid=None, distortion=False):
    """One robot at a given distance and azimuth, random bearing and height, clutter."""
    cam = R.CameraModel()
    if distortion:
        import dataclasses

        cam = dataclasses.replace(cam, dist=R.random_distortion(rng))
    sc = R.random_scene(rng, spec, n_robots=0, camera=cam)
    half = math.atan(320 / cam.fx) * 0.75
    rid = int(rng.integers(0, 140)) if rid is None else rid
    sc.robots = [R.place_robot(sc, rid, distance, rng.uniform(-half, half), azimuth, kind)]
    keep = []
    rb = sc.robots[0]
    for b in sc.boxes:
        if not (b.lo[0] - 0.35 < rb.x < b.hi[0] + 0.35 and b.lo[1] - 0.35 < rb.y < b.hi[1] + 0.35):
            keep.append(b)
    sc.boxes = keep
    return sc


def run_set(scenes, spec, which, cam_fc=None, tag_size=0.15):
    """Runs a detector ('mark' or 'apriltag') on rendered scenes -> Stats."""
    import cv2
    import formation_cpp as fc

    st = Stats()
    dets_cache = {}
    for sc in scenes:
        img, truth = R.render(sc, spec)
        if which == "mark":
            key = tuple(sc.camera.dist)
            if key not in dets_cache:
                dets_cache[key] = fc.MarkDetector(sc.camera.to_fc(), spec)
            det = dets_cache[key]
            t0 = time.perf_counter()
            found = det.detect(img)
            dt = time.perf_counter() - t0
        else:
            gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            t0 = time.perf_counter()
            found = apriltag_read(gray, sc.camera, spec, tag_size)
            dt = time.perf_counter() - t0
        st.add(found, truth, dt)
    return st


def pin_one_cpu(cpu=None):
    """Pin this process (and the threads it starts from now on) to one CPU, the first it
    may use unless `cpu` is given, and return it: the detectors' times are one core's, and
    no library (OpenCV, a BLAS) can borrow another. Raises ValueError for a CPU it may not use."""
    import os

    allowed = sorted(os.sched_getaffinity(0))
    cpu = allowed[0] if cpu is None else cpu
    if cpu not in allowed:
        raise ValueError(f"cpu {cpu}: not one of this process's CPUs {allowed}")
    os.sched_setaffinity(0, {cpu})
    return cpu


def main_evaluate(args):
    """`formation mark evaluate`: Fig. 7 sweeps for both designs and AprilTag, random
    scenes, timing side by side; plots and a markdown table in args.out."""
    import os

    import formation_cpp as fc

    os.makedirs(args.out, exist_ok=True)
    print(f"timing on one CPU: pinned to CPU {pin_one_cpu()}", flush=True)
    designs = [d for d in args.designs.split(",") if d]
    specs = {d: fc.MarkSpec(azimuth_design=d) for d in designs}
    use_tag = not args.no_apriltag
    if use_tag:
        try:
            apriltag_detector()
        except ImportError:
            print("formation: pupil-apriltags is not installed: skipping AprilTag", flush=True)
            use_tag = False
    kinds = [(d, "mark") for d in designs] + ([("apriltag", "apriltag")] if use_tag else [])
    base = specs[designs[0]]
    results = {}
    # Fig. 7 (a): distance sweep.
    dists = np.round(np.arange(0.5, 5.01, 0.25), 2)
    dist_rows = {}
    for name, kind in kinds:
        spec = specs.get(name, base)
        rng = np.random.default_rng(args.seed)
        per = []
        for d in dists:
            scenes = [sweep_scene(rng, spec, float(d), rng.uniform(0, TAU), kind) for _ in range(args.sweep)]
            st = run_set(scenes, spec, "mark" if kind == "mark" else "apriltag")
            per.append(st)
        dist_rows[name] = per
        print(f"distance sweep {name}: done", flush=True)
    # Fig. 7 (b): azimuth sweep at 1-3 m.
    azs = np.arange(0, 360, 10)
    az_rows = {}
    for name, kind in kinds:
        spec = specs.get(name, base)
        rng = np.random.default_rng(args.seed + 1)
        per = []
        for a in azs:
            scenes = [sweep_scene(rng, spec, rng.uniform(1.0, 3.0), math.radians(a), kind) for _ in range(max(4, args.sweep // 2))]
            per.append(run_set(scenes, spec, "mark" if kind == "mark" else "apriltag"))
        az_rows[name] = per
        print(f"azimuth sweep {name}: done", flush=True)
    # Random rooms (0-4 robots, distortion only for the mark: AprilTag wants rectified images).
    for name, kind in kinds:
        spec = specs.get(name, base)
        rng = np.random.default_rng(args.seed + 2)
        scenes = [R.random_scene(rng, spec, kind=kind, distortion=False) for _ in range(args.frames)]
        if kind == "apriltag":
            for sc in scenes:
                for rb in sc.robots:
                    rb.id = rb.id % 140
        results[name] = run_set(scenes, spec, "mark" if kind == "mark" else "apriltag").summary()
        print(f"random rooms {name}: {results[name]}", flush=True)
    _plots(args.out, dists, dist_rows, azs, az_rows)
    # The same frames for both detectors' time: the mark's own random rooms.
    if use_tag and not getattr(args, "no_timing", False):
        import cv2

        rng = np.random.default_rng(args.seed + 3)
        det = fc.MarkDetector(R.CameraModel().to_fc(), base)
        tm, ta = [], []
        for _ in range(min(args.frames, 200)):
            sc = R.random_scene(rng, base, distortion=False)
            img, _ = R.render(sc, base)
            t0 = time.perf_counter()
            det.detect(img)
            tm.append(time.perf_counter() - t0)
            gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            t0 = time.perf_counter()
            apriltag_read(gray, R.CameraModel(), base, 0.15)
            ta.append(time.perf_counter() - t0)
        results["same_frames_ms"] = {"mark": float(np.mean(tm) * 1e3), "apriltag": float(np.mean(ta) * 1e3),
                                     "ratio": float(np.mean(tm) / np.mean(ta))}
    table = _table(results, dist_rows, dists)
    with open(os.path.join(args.out, "table.md"), "w") as f:
        f.write(table)
    import json

    with open(os.path.join(args.out, "results.json"), "w") as f:
        json.dump({"random": results, "distance_sweep": {k: [sweep_point(s) for s in v] for k, v in dist_rows.items()},
                   "azimuth_sweep": {k: [s.summary() for s in v] for k, v in az_rows.items()},
                   "dists": dists.tolist(), "azimuths_deg": azs.tolist()}, f, indent=1, default=float)
    print(table)
    return 0


def sweep_point(st):
    """The summary of one sweep point, with what Fig. 7 (a) plots at any distance (the
    summary's accuracy stops at 3 m): distance error p95 and median [%] and the number of
    unoccluded marks in frame detected, over all of the point's marks."""
    out = st.summary()
    e = [abs(r["e_dist"]) * 100 for r in st.rows if r["found"]]
    out.update(point_eligible=len(st.rows), point_detected=sum(r["found"] for r in st.rows),
               point_dist_p95_pct=float(np.percentile(e, 95)) if e else float("nan"),
               point_dist_median_pct=float(np.median(e)) if e else float("nan"))
    return out


def _plots(out, dists, dist_rows, azs, az_rows):
    import os

    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    colours = {"coded": "tab:purple", "zigzag": "tab:blue", "triangle": "tab:orange", "apriltag": "tab:green"}
    fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
    for name, per in dist_rows.items():
        p95, med, rate = [], [], []
        for st in per:
            e = [abs(r["e_dist"]) * 100 for r in st.rows if r["found"]]
            p95.append(np.percentile(e, 95) if e else np.nan)
            med.append(np.median(e) if e else np.nan)
            rate.append(100 * np.mean([r["found"] for r in st.rows]) if st.rows else np.nan)
        axs[0].plot(dists, p95, "-o", ms=3, color=colours.get(name), label=f"{name} p95")
        axs[0].plot(dists, med, "--", color=colours.get(name), label=f"{name} median")
        axs[1].plot(dists, rate, "-o", ms=3, color=colours.get(name), label=name)
    axs[0].axhline(5, color="grey", lw=0.8, ls=":")
    axs[0].text(0.6, 5.1, "paper: < 5 % within 3 m", fontsize=7, color="grey")
    axs[0].set_xlabel("distance [m]")
    axs[0].set_ylabel("|distance error| [%]")
    axs[0].set_yscale("log")
    axs[0].legend(fontsize=7)
    axs[0].set_title("Fig. 7(a): distance error")
    axs[1].set_xlabel("distance [m]")
    axs[1].set_ylabel("detected [%]")
    axs[1].set_ylim(0, 102)
    axs[1].legend(fontsize=7)
    axs[1].set_title("detection rate (unoccluded, in frame)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "mark_fig7_distance.png"), dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 3.8))
    for name, per in az_rows.items():
        p90, mx = [], []
        for st in per:
            e = [abs(math.degrees(r["e_az"])) for r in st.rows if r["found"]]
            p90.append(np.percentile(e, 90) if e else np.nan)
            mx.append(np.max(e) if e else np.nan)
        ax.plot(azs, p90, "-o", ms=3, color=colours.get(name), label=f"{name} p90")
        ax.plot(azs, mx, ":", color=colours.get(name), label=f"{name} max")
    ax.axhline(6, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("azimuth [deg]")
    ax.set_ylabel("|azimuth error| [deg]")
    ax.set_yscale("log")
    ax.set_title("Fig. 7(b): azimuth error, 1-3 m")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "mark_fig7_azimuth.png"), dpi=110)
    plt.close(fig)


def _table(results, dist_rows, dists):
    lines = ["| detector | frames | detected <= 4 m | wrong ID | false | dist p95 <= 3 m | az p90 / max <= 3 m | bearing p95 / max | ms/frame |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, s in results.items():
        if name == "same_frames_ms":
            continue
        lines.append(f"| {name} | {s['frames']} | {100 * s['rate']:.1f} % ({s['detected']}/{s['eligible']}) | {s['wrong_id']} | "
                     f"{s['false']} | {100 * s.get('dist_p95', float('nan')):.2f} % | {s.get('az_p90', float('nan')):.2f} / "
                     f"{s.get('az_max', float('nan')):.1f} deg | {s.get('bear_p95', float('nan')):.3f} / {s.get('bear_max', float('nan')):.3f} deg | "
                     f"{s['ms_mean']:.2f} |")
    if "same_frames_ms" in results:
        t = results["same_frames_ms"]
        lines.append("")
        lines.append(f"Same frames, one CPU: mark {t['mark']:.2f} ms, AprilTag {t['apriltag']:.2f} ms, ratio {t['ratio']:.2f}.")
    return "\n".join(lines) + "\n"
