"""``formation mark evaluate``: the detector on cached frames of each renderer, against
the targets of issue 24, in one generated results file.

The protocol (docs/mark_evaluation.md): each renderer is reported on its own; a frame is
*fresh* when the detector's sources hashed the same when it was rendered as they do now
(``formation.pbr.cache.detector_hash``), i.e. it was rendered after the detector's last
change; only fresh frames are reported as fresh, and stale ones are labelled so. The
project renderer's seeds are drawn from the detector hash, so every change of the
detector gets seeds nobody has tuned on.

Classes of marks, by ``visible_total`` (the fraction of the mark the frame shows):
*full* (>= 0.8) and *partial* (0.5-0.8), both within 0.5-4 m. A detection matches a
truth as in ``formation.mark.evaluate.match`` (bearing within 1.5 deg, distance within
25 %); a matched detection with another ID is a wrong ID, an unmatched one a false
detection.
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import time

import numpy as np

from formation.errors import UserError
from formation.mark.evaluate import match, wrap_pi

FULL, PARTIAL = 0.8, 0.5  # visible_total class limits
D_MIN, D_MAX, D_ACC = 0.5, 4.0, 3.0  # [m] detection range, accuracy range
BANDS = [(0.5, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 4.0)]  # [m]
TARGETS = {"detect": 0.99, "partial_right": 0.80, "dist_p95": 0.01, "az_p90_deg": 3.0, "az_max_deg": 6.0,
           "bear_p95_deg": 0.1, "ms_median": 2.0, "ms_p90": 4.0, "apriltag_ratio": 1 / 3, "four_ms": 8.0}


def project_seeds(dhash, n):
    """n seeds for the project renderer, drawn from the detector hash: new ones after
    every change of the detector."""
    start = 1_000_000 + int(dhash[:8], 16) % 50_000_000
    return range(start, start + n)


def cpu_name():
    name = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            info = f.read()
        for line in info.splitlines():
            if line.startswith("model name"):
                name = line.split(":", 1)[1].strip()
                break
        flags = next((ln for ln in info.splitlines() if ln.startswith("flags")), "")
        isa = "AVX-512" if " avx512f" in flags else ("AVX2" if " avx2" in flags else "no AVX2")
        return f"{name}, {isa}, {os.cpu_count()} cores"
    except OSError:
        return name


class Outcome:
    """What became of one mark in one frame."""

    def __init__(self, key, t, det):
        self.key = key
        self.t = t
        self.det = det
        self.right = det is not None and det.id == t["id"]
        self.dist_ok = self.right and abs(det.distance / t["distance"] - 1) <= 0.02

    def cls(self):
        v, d = self.t.get("visible_total", self.t["visible"]), self.t["distance"]
        if not D_MIN <= d <= D_MAX:
            return None
        return "full" if v >= FULL else ("partial" if v >= PARTIAL else None)


def evaluate_frames(recs, spec, detector_for, april=None, progress=None):
    """Runs the detector on (record, png) pairs -> (outcomes, frame stats)."""
    import cv2

    outcomes, frames = [], []
    for k, (rec, png) in enumerate(recs):
        img = cv2.imread(png, cv2.IMREAD_COLOR)
        if img is None:
            raise UserError(f"{png}: not a readable image")
        det = detector_for(rec["camera"])
        t0 = time.perf_counter()
        dets = det.detect(img)
        dt = time.perf_counter() - t0
        truth = [t for t in rec["truth"] if t.get("box") is not None]
        pairs, unmatched = match(dets, truth)
        got = {id(t): d for d, t in pairs}
        fr = {"seed": rec["seed"], "ms": dt * 1e3, "false": len(unmatched),
              "wrong_id": sum(d.id != t["id"] for d, t in pairs)}
        if april is not None:
            gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            t0 = time.perf_counter()
            april(gray)
            fr["april_ms"] = (time.perf_counter() - t0) * 1e3
        frames.append(fr)
        for j, t in enumerate(truth):
            outcomes.append(Outcome(f"{rec['renderer']}:{rec['seed']}:{j}:{t['id']}", t, got.get(id(t))))
        if progress:
            progress(k + 1, len(recs))
    return outcomes, frames


def _pct(x, q):
    return float(np.percentile(x, q)) if len(x) else float("nan")


def _rate(rows):
    n = len(rows)
    return {"n": n, "found": int(sum(o.right for o in rows)), "rate": (sum(o.right for o in rows) / n) if n else float("nan")}


def summarise(outcomes, frames):
    """The report's numbers for one renderer (JSON-able)."""
    full = [o for o in outcomes if o.cls() == "full"]
    part = [o for o in outcomes if o.cls() == "partial"]
    out = {"frames": len(frames), "detect": _rate(full)}
    out["bands"] = {f"{a:g}-{b:g} m": _rate([o for o in full if a <= o.t["distance"] < b or (b == D_MAX and o.t["distance"] == b)])
                    for a, b in BANDS}
    out["azimuth"] = {f"{30 * k}-{30 * k + 30} deg": _rate([o for o in full if int(math.degrees(o.t["azimuth"]) // 30) % 12 == k])
                      for k in range(12)}
    n_right = sum(o.dist_ok for o in part)
    n_absent = sum(o.det is None for o in part)
    out["partial"] = {"n": len(part), "right": int(n_right), "absent": int(n_absent),
                      "bad": len(part) - int(n_right) - int(n_absent),
                      "right_rate": n_right / len(part) if part else float("nan")}
    out["wrong_id"] = int(sum(f["wrong_id"] for f in frames))
    out["false"] = int(sum(f["false"] for f in frames))
    acc = [o for o in full if o.right and o.t["distance"] <= D_ACC]
    ed = [abs(o.det.distance / o.t["distance"] - 1) for o in acc]
    ea = [abs(math.degrees(wrap_pi(o.det.azimuth - o.t["azimuth"]))) for o in acc]
    eb = [abs(math.degrees(wrap_pi(o.det.bearing - o.t["bearing"]))) for o in acc]
    out["accuracy"] = {"n": len(acc), "dist_p95": _pct(ed, 95), "az_p90_deg": _pct(ea, 90),
                       "az_max_deg": float(max(ea)) if ea else float("nan"), "bear_p95_deg": _pct(eb, 95)}
    ms = np.array([f["ms"] for f in frames])
    t = {"ms_median": _pct(ms, 50), "ms_p90": _pct(ms, 90)}
    if len(ms) >= 4:
        fours = ms[: len(ms) // 4 * 4].reshape(-1, 4).sum(1)
        t["four_ms_median"], t["four_ms_p90"] = _pct(fours, 50), _pct(fours, 90)
    am = [f["april_ms"] for f in frames if "april_ms" in f]
    if am:
        t["apriltag_ms_median"] = _pct(am, 50)
        t["apriltag_ratio"] = t["ms_median"] / t["apriltag_ms_median"]
    out["timing"] = t
    out["marks"] = {o.key: {"cls": o.cls(), "right": bool(o.right), "dist_ok": bool(o.dist_ok)} for o in outcomes}
    return out


def freshness(recs, current):
    """(fresh records, stale records) by the detector hash they were rendered with."""
    fresh = [r for r in recs if r[0].get("detector_hash") == current]
    return fresh, [r for r in recs if r[0].get("detector_hash") != current]


def compare(old, new):
    """Marks gained and lost between two results JSON objects, per renderer."""
    out = {}
    for name, s in new["renderers"].items():
        o = old.get("renderers", {}).get(name)
        if o is None:
            continue
        om, nm = o["marks"], s["marks"]
        common = [k for k in nm if k in om and nm[k]["cls"] is not None]
        gained = sorted(k for k in common if nm[k]["right"] and not om[k]["right"])
        lost = sorted(k for k in common if om[k]["right"] and not nm[k]["right"])
        out[name] = {"common": len(common), "gained": len(gained), "lost": len(lost), "lost_keys": lost[:30],
                     "gained_keys": gained[:30]}
    return out


# ------------------------------------------------------------------ the report


def _f(x, fmt="{:.1f}", scale=1.0):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else fmt.format(x * scale)


def _ok(value, target, le=True):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return " ✓" if (value <= target if le else value >= target) else " ✗"


def _rate_txt(r):
    return f"{_f(r['rate'], '{:.1f}', 100)} % ({r['found']}/{r['n']})"


def summary_table(res):
    """The one table the README keeps: a row per renderer, targets in the header."""
    lines = ["| renderer | frames | detected, >= 80 % visible, 0.5-4 m [>= 99 %] | worst 1 m band | worst 30 deg azimuth "
             "| 50-80 % visible: right / absent / bad [>= 80 % right] | wrong IDs [0] | false [0] "
             "| distance p95, <= 3 m [<= 1 %] | azimuth p90 / max [<= 3 / 6 deg] | bearing p95 [<= 0.1 deg] "
             "| ms median / p90 [<= 2 / 4] | / AprilTag [<= 0.33] | four cameras, p90 [<= 8 ms] |",
             "|" + "---|" * 14]
    for name, s in res["renderers"].items():
        d, p, a, t = s["detect"], s["partial"], s["accuracy"], s["timing"]
        worst_b = min((r for r in s["bands"].items() if r[1]["n"]), key=lambda r: r[1]["rate"], default=None)
        worst_a = min((r for r in s["azimuth"].items() if r[1]["n"]), key=lambda r: r[1]["rate"], default=None)
        fresh = "fresh" if s["fresh"] else "STALE"
        lines.append(
            f"| {name} | {s['frames']} {fresh} | {_rate_txt(d)}{_ok(d['rate'], TARGETS['detect'], False)} "
            f"| {worst_b[0] + ': ' + _rate_txt(worst_b[1]) if worst_b else '-'} "
            f"| {worst_a[0] + ': ' + _rate_txt(worst_a[1]) if worst_a else '-'} "
            f"| {p['right']} / {p['absent']} / {p['bad']} of {p['n']} ({_f(p['right_rate'], '{:.0f}', 100)} %)"
            f"{_ok(p['right_rate'], TARGETS['partial_right'], False)} "
            f"| {s['wrong_id']}{_ok(s['wrong_id'], 0)} | {s['false']}{_ok(s['false'], 0)} "
            f"| {_f(a['dist_p95'], '{:.2f}', 100)} %{_ok(a['dist_p95'], TARGETS['dist_p95'])} "
            f"| {_f(a['az_p90_deg'], '{:.2f}')} / {_f(a['az_max_deg'], '{:.1f}')}"
            f"{_ok(max(a['az_p90_deg'] / 3, a['az_max_deg'] / 6) if a['n'] else float('nan'), 1.0)} "
            f"| {_f(a['bear_p95_deg'], '{:.3f}')}{_ok(a['bear_p95_deg'], TARGETS['bear_p95_deg'])} "
            f"| {_f(t['ms_median'], '{:.2f}')} / {_f(t['ms_p90'], '{:.2f}')}"
            f"{_ok(max(t['ms_median'] / 2, t['ms_p90'] / 4), 1.0)} "
            f"| {_f(t.get('apriltag_ratio'), '{:.2f}')}{_ok(t.get('apriltag_ratio'), TARGETS['apriltag_ratio'])} "
            f"| {_f(t.get('four_ms_p90'), '{:.1f}')}{_ok(t.get('four_ms_p90'), TARGETS['four_ms'])} |")
    return "\n".join(lines) + "\n"


def _breakdown(title, rows):
    lines = [f"| {title} | " + " | ".join(rows) + " |", "|---|" + "---|" * len(rows)]
    return lines


def detail(name, s):
    out = [f"### {name}", "", s["provenance"], ""]
    bands = list(s["bands"].items())
    out += _breakdown("distance", [k for k, _ in bands])
    out.append("| detected | " + " | ".join(_rate_txt(v) for _, v in bands) + " |")
    out.append("")
    az = list(s["azimuth"].items())
    out += _breakdown("azimuth", [k.replace(" deg", "") for k, _ in az])
    out.append("| detected | " + " | ".join(_rate_txt(v) for _, v in az) + " |")
    t = s["timing"]
    out += ["", f"Time per frame (all frames, one pinned CPU): median {_f(t['ms_median'], '{:.2f}')} ms, "
                f"p90 {_f(t['ms_p90'], '{:.2f}')} ms; four frames in a row: median {_f(t.get('four_ms_median'), '{:.1f}')} ms, "
                f"p90 {_f(t.get('four_ms_p90'), '{:.1f}')} ms; AprilTag (tag36h11, decimate 2, one thread, no pose) on the "
                f"same frames: median {_f(t.get('apriltag_ms_median'), '{:.2f}')} ms.", ""]
    return out


def markdown(res):
    lines = ["# Mark detector: evaluation on each renderer", "",
             f"Generated by `{res['command']}` at {res['utc']} (commit {res['commit']}, detector hash "
             f"{res['detector_hash']}). CPU: {res['cpu']}; OS kernel {res.get('os_kernel', '?')}; instruction-set "
             f"variants {res['kernels']}; load average {res.get('load', '?')} (others' jobs share the CPUs: compare "
             "times of one run, or of runs in the same hour). Protocol and classes: "
             "[docs/mark_evaluation.md](../../docs/mark_evaluation.md). ✓/✗: the issue's target met or not.", "",
             "## Summary", "", summary_table(res), "## Per renderer", ""]
    for name, s in res["renderers"].items():
        lines += detail(name, s)
    if res.get("compare"):
        lines += ["## Against " + res["compare_file"], "",
                  "| renderer | marks in both | gained | lost |", "|---|---|---|---|"]
        for name, c in res["compare"].items():
            lines.append(f"| {name} | {c['common']} | {c['gained']} | {c['lost']} |")
        for name, c in res["compare"].items():
            if c["lost_keys"]:
                lines += ["", f"Lost on {name} (renderer:seed:index:id): " + ", ".join(c["lost_keys"])]
        lines.append("")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ the command


def _progress(label):
    t0 = time.time()

    def show(done, total):
        el = time.time() - t0
        eta = el / done * (total - done)
        bar = "#" * int(30 * done / total)
        sys.stderr.write(f"\r{label} [{bar:<30}] {done}/{total}, ETA {eta:.0f} s ")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def _detectors(spec):
    import formation_cpp as fc

    cache = {}

    def get(cam):
        key = json.dumps(cam, sort_keys=True)
        if key not in cache:
            if len(cache) > 8:
                cache.clear()
            det = fc.MarkDetector(fc.Camera(fx=cam["fx"], fy=cam["fy"], cx=cam["cx"], cy=cam["cy"],
                                            width=cam["width"], height=cam["height"], dist=cam["dist"],
                                            pitch=cam.get("pitch", 0.0)), spec)
            # A robot's detector lives for the run: its first call's one-off set-up is not a
            # frame's time. Warmed on a blank frame, never on the frame it will read.
            det.detect(np.full((cam["height"], cam["width"], 3), 128, np.uint8))
            cache[key] = det
        return cache[key]

    return get


def _april(enabled):
    if not enabled:
        return None
    try:
        from formation.mark.evaluate import apriltag_detector

        det = apriltag_detector()
    except ImportError:
        print("formation: pupil-apriltags is not installed: no AprilTag timing", file=sys.stderr)
        return None
    return lambda gray: det.detect(gray, estimate_tag_pose=False)


def _frames_for(name, args, spec, current, old):
    """(records, provenance text, fresh) of one renderer."""
    from formation.pbr import cache as C

    if name == "project":
        if old and "project" in old.get("renderers", {}):
            seeds = old["renderers"]["project"]["seeds"]
        elif args.project_seeds:
            seeds = list(C.parse_seeds(args.project_seeds))
        else:
            seeds = list(project_seeds(current, args.project_frames))
        C.write_scenes("project", seeds, args.project_dir, spec)
        want = set(seeds)
        recs = [r for r in C.load_frames(args.project_dir) if r[0]["seed"] in want]
        where = args.project_dir
    else:
        where = args.pbr_dir if name == "pbr" else name
        recs = C.load_frames(where)
        if old and name in old.get("renderers", {}):
            want = set(old["renderers"][name]["seeds"])
            recs = [r for r in recs if r[0]["seed"] in want]
    if not recs:
        raise UserError(f"{where}: no frames (render some: formation mark scenes --renderer "
                        f"{'pbr' if name != 'project' else 'project'} --out {where})")
    fresh, stale = freshness(recs, current)
    if old is None:
        use, is_fresh = (fresh, True) if fresh else (stale, False)
    else:  # a before/after comparison reads the old run's frames, fresh or not
        use, is_fresh = recs, len(stale) == 0
    if args.max_frames:
        use = use[: args.max_frames]
    seeds = sorted(r[0]["seed"] for r in use)
    prov = (f"{len(use)} frames from `{where}`, seeds {seeds[0]}-{seeds[-1]}; "
            + (f"fresh: rendered with the current detector sources ({current})" if is_fresh else
               f"STALE: {len(stale)} of {len(recs)} frames were rendered before the detector's last change")
            + (f"; {len(stale)} stale frames left out" if is_fresh and stale and old is None else "") + ".")
    return use, prov, is_fresh


def _has_frames(where):
    return os.path.isdir(where) and any(n.startswith("frame_") and n.endswith(".json") for n in os.listdir(where))


def _renderers(args):
    """The renderers to evaluate, their scene directories checked before any frame is
    rendered: pbr among others is left out, with a note, while --pbr-dir has no frames
    (a fresh checkout has none), so that the defaults run; alone it is an error."""
    names = [r for r in args.renderer.split(",") if r]
    if not names:
        raise UserError("--renderer: give project, pbr or a scene directory")
    keep = []
    for name in names:
        where = args.pbr_dir if name == "pbr" else name
        if name == "project" or _has_frames(where):
            keep.append(name)
        elif name == "pbr" and len(names) > 1:
            print(f"formation: note: {where} has no pbr frames, so pbr is left out (render them with "
                  f"`formation mark scenes --renderer pbr --out {where}`)", file=sys.stderr)
        else:
            raise UserError(f"{where}: no frames (render some: formation mark scenes --renderer "
                            f"{'pbr' if name == 'pbr' else 'project'} --out {where})")
    return keep


def _load():
    """The 1-minute load average and the CPU count, e.g. "6.7 on 2 CPUs"."""
    try:
        return f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs"
    except OSError:
        return "unknown"


def main(args):
    import formation_cpp as fc

    from formation.mark.cli import _load_spec
    from formation.mark.evaluate import pin_one_cpu
    from formation.pbr import cache as C

    cpu = pin_one_cpu()
    spec = _load_spec(args.spec)
    current = C.detector_hash()
    old = None
    if args.compare:
        try:
            with open(args.compare) as f:
                old = json.load(f)
        except (OSError, ValueError) as exc:
            raise UserError(f"{args.compare}: cannot read results JSON ({exc})") from None
    res = {"command": "formation mark evaluate " + " ".join(sys.argv[3:] if sys.argv[1:3] == ["mark", "evaluate"] else sys.argv[1:]),
           "utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "commit": C.git_commit(), "detector_hash": current,
           "cpu": f"{cpu_name()} (timing pinned to CPU {cpu})", "os_kernel": platform.system() + " " + platform.release(),
           "kernels": fc.kernel_variants(), "renderers": {}}
    names = _renderers(args)
    load0 = _load()
    april = _april(not args.no_apriltag)
    for name in names:
        recs, prov, is_fresh = _frames_for(name, args, spec, current, old)
        outcomes, frames = evaluate_frames(recs, spec, _detectors(spec), april, _progress(f"evaluate {name}"))
        s = summarise(outcomes, frames)
        s.update(provenance=prov, fresh=is_fresh, seeds=sorted(r[0]["seed"] for r in recs))
        res["renderers"][name] = s
    if old is not None:
        res["compare"], res["compare_file"] = compare(old, res), args.compare
    res["load"] = f"{load0} at the start, {_load()} at the end"
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out + ".json", "w") as f:
        json.dump(res, f, indent=1, default=float)
    text = markdown(res)
    with open(args.out + ".md", "w") as f:
        f.write(text)
    print(summary_table(res))
    print(f"wrote {args.out}.md and {args.out}.json")
    return 0


def register_evaluate(sub):
    """The `evaluate` action of `formation mark`."""
    import argparse

    e = sub.add_parser("evaluate", help="the detector on each renderer's frames against the targets, into a results file",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    e.add_argument("--renderer", default="project,pbr",
                   help="comma list: project (formation.render, rendered now into --project-dir), pbr (--pbr-dir; "
                        "left out with a note while it has no frames), or a scene directory written by "
                        "`formation mark scenes`")
    e.add_argument("--project-frames", type=int, default=60, help="project frames, seeds drawn from the detector hash")
    e.add_argument("--project-seeds", help="A:B instead of the hash's seeds (not fresh if you tuned on them)")
    e.add_argument("--project-dir", default="out/mark_scenes/project", help="cache of the project renderer's frames")
    e.add_argument("--pbr-dir", default="out/pbr_cache", help="frames of `formation mark scenes --renderer pbr`")
    e.add_argument("--max-frames", type=int, default=0, help="at most this many frames per renderer (0: all)")
    e.add_argument("--spec", help="mark sidecar JSON (default: the default mark)")
    e.add_argument("--out", default="bench/results/mark_eval", help="results file stem: OUT.md and OUT.json")
    e.add_argument("--compare", metavar="OLD.json", help="marks gained and lost against an earlier results JSON "
                   "(reads that run's seeds)")
    e.add_argument("--no-apriltag", action="store_true", help="skip AprilTag's time on the same frames")
    e.add_argument("--fig7", metavar="DIR", help="instead: the Fig. 7 sweeps of the designs and AprilTag into DIR")
    e.add_argument("--frames", type=int, default=400, help="--fig7: random scenes per design")
    e.add_argument("--sweep", type=int, default=20, help="--fig7: frames per sweep point")
    e.add_argument("--seed", type=int, default=100, help="--fig7: seed")
    e.add_argument("--designs", default="coded,zigzag,triangle", help="--fig7: mark designs to compare")
    e.add_argument("--no-timing", action="store_true", help="--fig7: skip the same-frames timing")
    e.set_defaults(func=cmd_evaluate)


def cmd_evaluate(args):
    for k in ("project_frames", "max_frames"):
        if getattr(args, k) < 0:
            raise UserError(f"--{k.replace('_', '-')}: must be >= 0")
    if args.fig7:
        from formation.mark.evaluate import main_evaluate

        args.out = args.fig7
        return main_evaluate(args)
    return main(args)
