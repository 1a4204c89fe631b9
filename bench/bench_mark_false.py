"""No wrong ID, no false detection: the mark detector on N random rendered rooms.

Rooms with 0-4 robots (a quarter of the scenes have none), clutter in the bands'
colours, striped posters, random light, lens distortion, blur 0.5-0.8 px, noise 3, JPEG.
Each scene is cast once and shot with --looks different exposures, white balances,
vignetting, noise and JPEG qualities (frames = scenes x looks).
Prints running totals, each wrong ID, false detection and accuracy outlier (a mark within
3 m read with a bearing error over 0.1 deg or an azimuth error over 3 deg), and a final
JSON line. Usage:

    PYTHONPATH=build/mark/cpp/bindings:python .venv/bin/python bench/bench_mark_false.py --frames 10000

--save FILE.pkl keeps the frames of every printed case, as a pickle of
{"frames": [(image, truth, camera), ...], "index": [frame numbers]}, to look at again.

Rendering is nearly all of the run's time (about 0.2 s a frame against 2 ms to detect).
--cache-dir DIR also stores every frame there, losslessly (PNG of the decoded JPEG, with
its truth and camera, 500 frames a file, about 2.7 GB per 10,000 frames); a later run
with --from-cache DIR scores those frames instead of rendering them (a detector change on
10,000 frames in under two minutes) and prints exactly what the rendering run printed,
times aside.
"""

import argparse
import glob
import json
import math
import os
import pickle
import sys
import time

import cv2
import numpy as np

import formation_cpp as fc
from formation import render as R
from formation.mark import evaluate as E


def frame_source(args, spec):
    """(camera, robots, [(image, truth), ...]) per cast scene: rendered (and stored when
    --cache-dir is given) or read back from --from-cache."""
    if args.from_cache:
        files = sorted(glob.glob(os.path.join(args.from_cache, "frames_*.pkl")))
        if not files:
            sys.exit(f"bench_mark_false.py: --from-cache {args.from_cache}: no frames_*.pkl files there")
        try:
            with open(os.path.join(args.from_cache, "meta.json")) as f:
                meta = json.load(f)
        except (OSError, ValueError) as e:
            sys.exit(f"bench_mark_false.py: --from-cache {args.from_cache}: meta.json: {e}")
        if meta["design"] != args.design:
            sys.exit(f"bench_mark_false.py: --from-cache {args.from_cache}: frames of design {meta['design']!r}, "
                     f"not {args.design!r}")
        left = args.frames
        for fn in files:
            with open(fn, "rb") as f:
                for camera, n, looks in pickle.load(f):
                    looks = looks[:left]
                    yield camera, n, [(cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR), truth)
                                      for png, truth in looks]
                    left -= len(looks)
                    if left <= 0:
                        return
        return
    rng = np.random.default_rng(args.seed)
    if args.cache_dir:
        os.makedirs(args.cache_dir, exist_ok=True)
        with open(os.path.join(args.cache_dir, "meta.json"), "w") as f:
            json.dump(dict(seed=args.seed, design=args.design, looks=args.looks), f)
    chunk, in_chunk, nchunk, i = [], 0, 0, 0
    while i < args.frames:
        n = 0 if rng.random() < 0.25 else int(rng.integers(1, 5))
        sc = R.random_scene(rng, spec, n_robots=n)
        looks = list(R.render_looks(sc, spec, rng, min(args.looks, args.frames - i)))
        i += len(looks)
        if args.cache_dir:
            chunk.append((sc.camera, n, [(cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 1])[1].tobytes(), truth)
                                         for img, truth in looks]))
            in_chunk += len(looks)
            if in_chunk >= 500 or i >= args.frames:
                with open(os.path.join(args.cache_dir, f"frames_{nchunk:04d}.pkl"), "wb") as f:
                    pickle.dump(chunk, f)
                chunk, in_chunk, nchunk = [], 0, nchunk + 1
        yield sc.camera, n, looks


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--design", default="coded")
    ap.add_argument("--looks", type=int, default=4, help="frames per cast scene")
    ap.add_argument("--save", metavar="FILE.pkl", help="keep the frames of the printed cases here")
    ap.add_argument("--cache-dir", metavar="DIR", help="also store every frame here (see above)")
    ap.add_argument("--from-cache", metavar="DIR", help="score the frames stored in DIR instead of rendering")
    args = ap.parse_args()
    if args.from_cache and args.cache_dir:
        sys.exit("bench_mark_false.py: --from-cache and --cache-dir exclude each other")
    spec = fc.MarkSpec(azimuth_design=args.design)
    st = E.Stats()
    dets = {}
    empty = 0
    kept, kept_index = [], []
    t0 = time.time()
    i = 0
    for sc_camera, n, looks in frame_source(args, spec):
        key = tuple(sc_camera.dist)
        if key not in dets:
            if len(dets) > 64:
                dets.clear()
            dets[key] = fc.MarkDetector(sc_camera.to_fc(), spec)
        d = dets[key]
        for img, truth in looks:
            found = d.detect(img)
            st.add(found, truth, d.last_time)
            pairs, unmatched = E.match(found, truth)
            for det, t in pairs:
                if det.id != t["id"]:
                    print(f"WRONG ID frame {i}: read {det.id} for {t['id']} at {t['distance']:.2f} m, "
                          f"visible {t['visible']:.2f}, quality {det.quality:.3f}", flush=True)
            for det in unmatched:
                print(f"FALSE frame {i}: {det}", flush=True)
            outliers = []
            for det, t in pairs:
                if det.id != t["id"] or t["distance"] > 3.0 or t["visible"] < 0.999 or not t["in_image"]:
                    continue
                eb = math.degrees(E.wrap_pi(det.bearing - t["bearing"]))
                ea = math.degrees(E.wrap_pi(det.azimuth - t["azimuth"]))
                if abs(eb) > 0.1 or abs(ea) > 3.0:
                    outliers.append(t)
                    print(f"OUTLIER frame {i}: id {t['id']} at {t['distance']:.2f} m, bearing {math.degrees(t['bearing']):.1f} deg: "
                          f"bearing error {eb:.3f} deg, azimuth error {ea:.2f} deg (margin {det.azimuth_margin:.3f})", flush=True)
            if args.save and (outliers or unmatched or any(det.id != t["id"] for det, t in pairs)):
                kept.append((img, truth, sc_camera))
                kept_index.append(i)
            empty += n == 0
            i += 1
            if i % 500 == 0:
                s = st.summary()
                print(f"{i} frames ({empty} empty) {time.time() - t0:.0f} s: false {s['false']} wrong_id {s['wrong_id']} "
                      f"rate<=4m {s['rate']:.4f} dist_p95 {s.get('dist_p95', 0):.4f} az_p90 {s.get('az_p90', 0):.2f} "
                      f"az_max {s.get('az_max', 0):.1f} (ambiguous {s.get('az_ambiguous', 0)}, beyond 3 m "
                      f"{s.get('az_ambiguous_far', 0)}/{s.get('n_far', 0)}) ms {s['ms_mean']:.2f}", flush=True)
    s = st.summary()
    s["empty_frames"] = empty
    if args.save:
        with open(args.save, "wb") as f:
            pickle.dump({"frames": kept, "index": kept_index}, f)
    print(json.dumps(s))


if __name__ == "__main__":
    main()
