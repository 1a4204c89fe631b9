"""Do two builds of the mark detector give the same detections? A refactoring check.

`dump` runs the `formation_cpp` on PYTHONPATH over a fixed set of frames of the project
renderer (random rooms of `formation.render`, seeds fixed; rendered once and cached as
PNG in --cache) and writes every frame's detections to a JSON file. `compare` reads two
such files and reports, frame by frame, every detection whose ID, distance, bearing or
azimuth differs by more than --tol (1e-9 by default), and the marks found in one only.
It exits 1 when anything differs. `--scenes DIR` reads the frames of a `formation mark
scenes` cache instead (the physically based renderer's, say) and renders nothing.
Usage (two builds, one frame set):

    PYTHONPATH=build/A/cpp/bindings:python .venv/bin/python bench/detector_equivalence.py \
        dump --cache /tmp/eq_frames --frames 300 --out /tmp/A.json
    PYTHONPATH=build/B/cpp/bindings:python .venv/bin/python bench/detector_equivalence.py \
        dump --cache /tmp/eq_frames --frames 300 --out /tmp/B.json
    .venv/bin/python bench/detector_equivalence.py compare /tmp/A.json /tmp/B.json
"""

import argparse
import json
import math
import os
import sys

FIELDS = ("distance", "bearing", "azimuth")


def frames(cache, n, seed, looks):
    """[(name, camera dict, BGR image)]: rendered and stored in `cache` the first time."""
    import cv2

    index = os.path.join(cache, "frames.json")
    if os.path.exists(index):
        with open(index) as f:
            meta = json.load(f)
        if meta["seed"] != seed or meta["looks"] != looks or len(meta["frames"]) < n:
            sys.exit(f"detector_equivalence: --cache {cache}: holds {len(meta['frames'])} frames of seed "
                     f"{meta['seed']} (looks {meta['looks']}), not {n} of seed {seed} (looks {looks})")
        return [(fr["name"], fr["camera"], cv2.imread(os.path.join(cache, fr["name"]))) for fr in meta["frames"][:n]]
    import numpy as np

    from formation import render as R
    import formation_cpp as fc

    os.makedirs(cache, exist_ok=True)
    spec = fc.MarkSpec()
    rng = np.random.default_rng(seed)
    out, meta = [], []
    while len(out) < n:
        sc = R.random_scene(rng, spec)
        c = sc.camera
        cam = dict(fx=c.fx, fy=c.fy, cx=c.cx, cy=c.cy, width=c.width, height=c.height, dist=list(c.dist),
                   pitch=float(c.pitch))
        for img, _truth in R.render_looks(sc, spec, rng, min(looks, n - len(out))):
            name = f"frame_{len(out):05d}.png"
            cv2.imwrite(os.path.join(cache, name), img)
            out.append((name, cam, img))
            meta.append(dict(name=name, camera=cam))
    with open(index, "w") as f:
        json.dump(dict(seed=seed, looks=looks, frames=meta), f)
    return out


def scene_frames(directory, n):
    """[(name, camera dict, BGR image)] of the first n frames of a `formation mark scenes` cache."""
    import cv2

    from formation.errors import UserError
    from formation.pbr import cache as C

    try:
        recs = C.load_frames(directory)[:n]
    except UserError as e:
        sys.exit(f"detector_equivalence: --scenes: {e}")
    if not recs:
        sys.exit(f"detector_equivalence: --scenes {directory}: no frames (write some with `formation mark scenes`)")
    return [(os.path.basename(png), rec["camera"], cv2.imread(png)) for rec, png in recs]


def dump(args):
    import formation_cpp as fc

    spec = fc.MarkSpec()
    result = []
    todo = scene_frames(args.scenes, args.frames) if args.scenes else frames(args.cache, args.frames, args.seed, args.looks)
    for name, cam, img in todo:
        det = fc.MarkDetector(fc.Camera(**cam), spec)
        dets = sorted(det.detect(img), key=lambda d: (d.id, d.box))
        result.append(dict(frame=name, detections=[dict(id=d.id, distance=d.distance, bearing=d.bearing,
                                                        azimuth=d.azimuth, quality=d.quality,
                                                        azimuth_margin=d.azimuth_margin, box=list(d.box))
                                                   for d in dets]))
    with open(args.out, "w") as f:
        json.dump(dict(module=fc.__file__, frames=result), f, indent=0)
    print(f"{len(result)} frames, {sum(len(r['detections']) for r in result)} detections -> {args.out}")


def compare(args):
    def load(p):
        try:
            with open(p) as f:
                return {r["frame"]: r["detections"] for r in json.load(f)["frames"]}
        except (OSError, ValueError, KeyError) as e:
            sys.exit(f"detector_equivalence: {p}: {e}")

    a, b = load(args.a), load(args.b)
    if a.keys() != b.keys():
        sys.exit(f"detector_equivalence: {args.a} and {args.b} hold different frames")
    diffs, n = 0, 0
    for name in sorted(a):
        da, db = {d["id"]: d for d in a[name]}, {d["id"]: d for d in b[name]}
        for i in sorted(da.keys() | db.keys()):
            n += 1
            if i not in db or i not in da:
                diffs += 1
                print(f"{name}: mark {i} only in {args.a if i in da else args.b}")
                continue
            bad = [f"{k} {da[i][k]!r} vs {db[i][k]!r}" for k in FIELDS if not math.isclose(da[i][k], db[i][k], rel_tol=0, abs_tol=args.tol)]
            if bad:
                diffs += 1
                print(f"{name}: mark {i}: " + ", ".join(bad))
    print(f"{len(a)} frames, {n} marks: {diffs} differ (tolerance {args.tol:g})")
    return 1 if diffs else 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("dump", help="detections of the formation_cpp on PYTHONPATH -> JSON")
    src = d.add_mutually_exclusive_group(required=True)
    src.add_argument("--cache", help="directory of the cached project-renderer frames (rendered when empty)")
    src.add_argument("--scenes", help="a `formation mark scenes` directory (e.g. --renderer pbr) to read instead")
    d.add_argument("--frames", type=int, default=300)
    d.add_argument("--seed", type=int, default=2024)
    d.add_argument("--looks", type=int, default=3, help="frames per rendered room (lighting and noise vary)")
    d.add_argument("--out", required=True)
    c = sub.add_parser("compare", help="two dumps, frame by frame")
    c.add_argument("a")
    c.add_argument("b")
    c.add_argument("--tol", type=float, default=1e-9)
    args = ap.parse_args()
    if args.cmd == "dump":
        dump(args)
        return 0
    return compare(args)


if __name__ == "__main__":
    sys.exit(main())
