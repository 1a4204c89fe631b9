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
"""

import argparse
import json
import math
import pickle
import time

import numpy as np

import formation_cpp as fc
from formation import render as R
from formation.mark import evaluate as E


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--design", default="coded")
    ap.add_argument("--looks", type=int, default=4, help="frames per cast scene")
    ap.add_argument("--save", metavar="FILE.pkl", help="keep the frames of the printed cases here")
    args = ap.parse_args()
    spec = fc.MarkSpec(azimuth_design=args.design)
    rng = np.random.default_rng(args.seed)
    st = E.Stats()
    dets = {}
    empty = 0
    kept, kept_index = [], []
    t0 = time.time()
    i = 0
    while i < args.frames:
        n = 0 if rng.random() < 0.25 else int(rng.integers(1, 5))
        sc = R.random_scene(rng, spec, n_robots=n)
        key = tuple(sc.camera.dist)
        if key not in dets:
            if len(dets) > 64:
                dets.clear()
            dets[key] = fc.MarkDetector(sc.camera.to_fc(), spec)
        d = dets[key]
        for img, truth in R.render_looks(sc, spec, rng, min(args.looks, args.frames - i)):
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
                kept.append((img, truth, sc.camera))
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
