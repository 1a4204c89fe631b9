"""Speed of the mark detector against AprilTag 3 on the same VGA frames, one thread.

Renders N random rooms (0-4 marks, clutter, noise 3, blur 0.6, JPEG), then times
formation_cpp.MarkDetector and pupil-apriltags (tag36h11, decimate 2, nthreads 1) on
exactly those frames, and a four-camera tick (four frames in a row). Prints the figures
and the ratio; asserts nothing. The process is pinned to one CPU (both detectors are
single-threaded, and OpenCV or a BLAS cannot borrow the other core). Usage:

    PYTHONPATH=build/mark/cpp/bindings:python .venv/bin/python bench/bench_mark.py --frames 200
"""

import argparse
import time

import cv2
import numpy as np

import formation_cpp as fc
from formation import render as R
from formation.mark import evaluate as E


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cpu", type=int, default=None, help="CPU to pin to (default: the first allowed)")
    args = ap.parse_args()
    try:
        cpu = E.pin_one_cpu(args.cpu)
    except ValueError as e:
        raise SystemExit(f"bench_mark: --cpu: {e}")
    kv = fc.kernel_variants()
    print(f"pinned to CPU {cpu}; kernels: ring decoder {kv['ring_decoder']}, "
          f"colour classification {kv['colour_classification']}")
    spec = fc.MarkSpec()
    rng = np.random.default_rng(args.seed)
    cam = R.CameraModel()
    frames = [R.render(R.random_scene(rng, spec, camera=cam), spec)[0] for _ in range(args.frames)]
    tags = [R.render(R.random_scene(rng, spec, camera=cam, kind="apriltag"), spec)[0] for _ in range(args.frames // 2)]
    det = fc.MarkDetector(cam.to_fc(), spec)
    april = E.apriltag_detector()

    def best_times(run, inputs):
        """[ms] per input, the best of args.repeat calls of run(input)."""
        ts = []
        for x in inputs:
            best = 1e9
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                run(x)
                best = min(best, time.perf_counter() - t0)
            ts.append(best)
        return np.array(ts) * 1e3

    def time_mark(imgs):
        return best_times(det.detect, imgs)

    def time_tag(imgs):  # AprilTag takes grey images; the conversion is not timed
        return best_times(april.detect, [cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) for img in imgs])

    m, a = time_mark(frames), time_tag(frames)
    mt, at = time_mark(tags), time_tag(tags)
    ticks = []
    for i in range(0, len(frames) - 3, 4):
        t0 = time.perf_counter()
        for img in frames[i:i + 4]:
            det.detect(img)
        ticks.append((time.perf_counter() - t0) * 1e3)
    ticks = np.array(ticks)
    print(f"mark frames ({len(frames)}): mark detector {m.mean():.2f} ms mean, {np.percentile(m, 95):.2f} p95, "
          f"{m.max():.2f} max | AprilTag {a.mean():.2f} ms mean, {np.percentile(a, 95):.2f} p95 | ratio {m.mean() / a.mean():.2f}")
    print(f"tag frames ({len(tags)}): mark detector {mt.mean():.2f} ms | AprilTag {at.mean():.2f} ms | ratio {mt.mean() / at.mean():.2f}")
    print(f"four cameras per tick: {ticks.mean():.2f} ms mean, {np.percentile(ticks, 95):.2f} p95, {ticks.max():.2f} max")


if __name__ == "__main__":
    main()
