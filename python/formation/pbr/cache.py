"""``formation mark scenes``: rendered frames and their ground truth, cached as files.

A cache directory holds, per seed, ``frame_SSSSSS.png`` (the camera's frame, lossless:
the JPEG step is part of the frame) and ``frame_SSSSSS.json``, written last and
atomically, so an interrupted run resumes where it stopped::

    {"seed": 17, "renderer": "pbr", "camera": {fx, fy, cx, cy, width, height, dist, pitch},
     "truth": [{id, distance, bearing, azimuth, kind, box, in_image, visible,
                visible_total}, ...],
     "detector_hash": "...", "commit": "...", "rendered_utc": "...", "render_s": 4.1,
     "scene": {...}}            # the PbrScene, for pbr

``truth`` is ``formation.render``'s ground-truth dict, the one ``formation.mark.evaluate``
reads, with ``visible_total``: the fraction of the mark the frame shows, counting both
occluders and the image border. ``detector_hash`` is the hash of the detector's sources
when the frame was rendered: ``formation mark evaluate`` calls a seed fresh only when it
equals the current one.
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import json
import math
import os
import subprocess
import sys
import time

from formation.errors import UserError

#: Bumped when a renderer's images change for the same seed (pbr 2: one pose per pixel
#: of motion blur, not two ghosts; 3: a follower's motion, omega sigma 0.25 rad/s, v up
#: to 0.5 m/s, 3-15 ms exposures); load_frames refuses records of another version.
RENDERER_VERSION = {"project": 1, "pbr": 3}
REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
#: Sources that are not the detector's: a change there does not make seeds stale.
_NOT_DETECTOR = ("controller", "plan", "predictor", "text_file", "file_storage", "fast_math")


def _is_detector(path):
    name = os.path.basename(path)
    return name.endswith((".cpp", ".hpp", ".inl", ".h")) and not name.startswith(_NOT_DETECTOR)


def detector_sources(repo=REPO):
    """The C++ files the mark detector is built from (all of the core but the controller's
    and the file readers'), sorted; empty when the sources are not at hand."""
    out = []
    for sub in ("cpp/src", "cpp/include/formation"):
        for root, _, names in os.walk(os.path.join(repo, sub)):
            out += [os.path.join(root, n) for n in names if _is_detector(n)]
    return sorted(out)


def _committed_blobs(repo):
    """(path, blob id) of the detector's sources at HEAD, or None without git."""
    try:
        r = subprocess.run(["git", "-C", repo, "ls-tree", "-r", "HEAD", "--", "cpp/src", "cpp/include/formation"],
                           capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return None
    if r.returncode != 0 or not r.stdout.strip():
        return None
    rows = []
    for line in r.stdout.splitlines():
        meta, path = line.split("\t", 1)
        if _is_detector(path):
            rows.append((path, meta.split()[2]))
    return sorted(rows)


def detector_hash(repo=REPO):
    """sha256 (16 hex digits) of the detector's sources as COMMITTED at HEAD (blob ids):
    what a build of the commit detects with; edits not yet committed do not count. Without
    git (an installed package), over the source files or else the compiled module."""
    h = hashlib.sha256()
    blobs = _committed_blobs(repo)
    if blobs is not None:
        for path, blob in blobs:
            h.update(f"{path} {blob}\n".encode())
        return h.hexdigest()[:16]
    files = detector_sources(repo)
    if not files:
        import formation_cpp

        files = [formation_cpp.__file__]
    for p in files:
        h.update(os.path.relpath(p, repo).encode() + b"\0")
        with open(p, "rb") as f:
            h.update(f.read())
    return h.hexdigest()[:16]


def git_commit(repo=REPO):
    """HEAD's short hash ("unknown" without git)."""
    try:
        out = subprocess.run(["git", "-C", repo, "rev-parse", "--short=10", "HEAD"], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 else "unknown"


def parse_seeds(text):
    """'A:B' (B excluded) -> range."""
    try:
        a, b = (int(x) for x in str(text).split(":"))
    except ValueError:
        raise UserError(f"--seeds: expected A:B (B excluded), got '{text}'") from None
    if not 0 <= a < b:
        raise UserError(f"--seeds: {text}: need 0 <= A < B")
    return range(a, b)


def frame_paths(out, seed):
    stem = os.path.join(out, f"frame_{seed:06d}")
    return stem + ".png", stem + ".json"


def camera_dict(fx, fy, cx, cy, width, height, dist, pitch=0.0):
    return {"fx": fx, "fy": fy, "cx": cx, "cy": cy, "width": int(width), "height": int(height),
            "dist": [float(v) for v in dist], "pitch": float(pitch)}


def border_fraction(box, width, height):
    """Fraction of a pixel box inside the frame (the project renderer's border cut)."""
    if box is None:
        return 0.0
    x0, y0, x1, y1 = box
    w, h = max(x1 - x0, 1e-9), max(y1 - y0, 1e-9)
    iw = max(0.0, min(x1, width - 0.5) - max(x0, -0.5))
    ih = max(0.0, min(y1, height - 0.5) - max(y0, -0.5))
    return iw * ih / (w * h)


def render_project(seed, spec):
    """One ``formation.render`` frame of a seed: (image, camera dict, truth, scene None)."""
    import numpy as np

    from formation import render as R

    sc = R.random_scene(np.random.default_rng(seed), spec)
    img, truth = R.render(sc, spec)
    c = sc.camera
    for t in truth:
        t["visible_total"] = t["visible"] * border_fraction(t["box"], c.width, c.height)
    return img, camera_dict(c.fx, c.fy, c.cx, c.cy, c.width, c.height, c.dist, c.pitch), truth, None


def render_pbr(seed, spec, mark_dir, spp):
    from formation.pbr import render as PR
    from formation.pbr import scene as P

    sc = P.random_scene(seed, spec, spp=spp)
    img, truth = PR.render(sc, spec, mark_dir)
    c = sc.camera
    return img, camera_dict(c.f, c.f, c.cx, c.cy, c.width, c.height, c.dist), truth, dataclasses.asdict(sc)


def _write_json(path, obj):
    tmp = f"{path}.{os.getpid()}.tmp"
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=1, default=float)
    os.replace(tmp, path)


def progress_line(label, done, total, t_start, n_new):
    el = time.time() - t_start
    rate = el / n_new if n_new else 0.0
    eta = rate * (total - done)
    return f"\r{label}: {done}/{total} frames, {rate:.1f} s/frame, ETA {eta / 60:.0f} min   "


def write_scenes(renderer, seeds, out, spec, spp=8, stream=sys.stderr):
    """Renders every seed not yet in `out`; returns the number rendered now."""
    import cv2

    if renderer == "pbr":
        from formation.pbr import require_mitsuba

        require_mitsuba()
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{out}: {exc}") from None
    todo = [s for s in seeds if not os.path.exists(frame_paths(out, s)[1])]
    commit = git_commit()
    mark_dir = os.path.join(out, "marks")
    t0, total = time.time(), len(seeds)
    for k, seed in enumerate(todo):
        t1 = time.time()
        if renderer == "pbr":
            img, cam, truth, scene = render_pbr(seed, spec, mark_dir, spp)
        else:
            img, cam, truth, scene = render_project(seed, spec)
        png, js = frame_paths(out, seed)
        if not cv2.imwrite(png, img):
            raise UserError(f"{png}: cannot write")
        rec = {"seed": int(seed), "renderer": renderer, "renderer_version": RENDERER_VERSION[renderer],
               "camera": cam, "truth": truth,
               "detector_hash": detector_hash(), "commit": commit,
               "rendered_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
               "render_s": round(time.time() - t1, 2), "scene": scene}
        _write_json(js, rec)
        stream.write(progress_line(f"{renderer} -> {out}", total - len(todo) + k + 1, total, t0, k + 1))
        stream.flush()
    stream.write("\n")
    return len(todo)


def load_frames(out):
    """The cached frame records of a directory, by seed: [(record, png path)]."""
    if not os.path.isdir(out):
        raise UserError(f"{out}: no such scene directory (write one with `formation mark scenes`)")
    recs = []
    for name in sorted(os.listdir(out)):
        if name.startswith("frame_") and name.endswith(".json"):
            p = os.path.join(out, name)
            try:
                with open(p) as f:
                    rec = json.load(f)
            except (OSError, ValueError) as exc:
                raise UserError(f"{p}: not a frame record ({exc})") from None
            want = RENDERER_VERSION.get(rec.get("renderer"))
            if want is not None and rec.get("renderer_version", 1) != want:
                raise UserError(f"{p}: rendered by {rec.get('renderer')} version {rec.get('renderer_version', 1)}, "
                                f"this is version {want}: render the directory again")
            png = p[:-5] + ".png"
            if not os.path.exists(png):
                raise UserError(f"{png}: missing (its record {p} exists)")
            recs.append((rec, png))
    return recs


def spawn_background(argv, out):
    """Re-runs this command without --background, detached, its output in out/render.log."""
    os.makedirs(out, exist_ok=True)
    log = os.path.join(out, "render.log")
    args = [a for a in argv if a != "--background"]
    with open(log, "a") as f:
        p = subprocess.Popen([sys.executable, "-m", "formation", *args], stdout=f, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL, start_new_session=True, env=os.environ.copy())
    return p.pid, log


def estimate(seconds):
    return f"{seconds / 60:.0f} min" if seconds >= 90 else f"{math.ceil(seconds)} s"
