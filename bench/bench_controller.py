#!/usr/bin/env python3
"""Side-by-side benchmark of the formation controller: C++ (through Python, one call per
follower step and one batch call for N followers) against the vectorised numpy reference
in bench/numpy_controller.py, on the same varied realistic inputs, in one process.

    python bench/bench_controller.py [--quick] [--steps N] [--reps R]

Needs formation_cpp importable (e.g. PYTHONPATH=build/<dir>/cpp/bindings:python); without
it only the numpy columns are measured.  If $FORMATION_BUILD_DIR/bench/bench_controller_cpp
exists it is run too and its output shown (C++ only, no Python in the loop).

Timing: time.perf_counter around a loop over all N inputs, repeated R times, the
repetitions of the four variants interleaved (so a load burst on a shared machine hits
all of them alike); each cell is the median over the repetitions, in microseconds per
follower step.  Everything runs on one thread (BLAS threads are pinned to 1).  On a
machine shared with other jobs, --clock cpu (process CPU time) and/or --stat min give
steadier numbers.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import time

# One thread everywhere: the C++ loop is single-threaded, so is the numpy reference.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy_controller as nc  # noqa: E402

try:
    import formation_cpp as fc  # noqa: E402
except ImportError as exc:  # pragma: no cover - reported in the output
    fc = None
    _FC_ERROR = str(exc)

# (name, config overrides of the defaults: period 0.1, 21x21, REFINED, limits 0/0.6/1.5/0.5/3)
CONFIGS = [
    ("21x21 m=10 REFINED", dict(horizon=10, method="REFINED")),
    ("21x21 m=10 PAPER", dict(horizon=10, method="PAPER")),
    ("21x21 m=1 REFINED", dict(horizon=1, method="REFINED")),
    ("21x21 m=3 REFINED", dict(horizon=3, method="REFINED")),
    ("21x21 m=20 REFINED", dict(horizon=20, method="REFINED")),
]


def cpp_config(c: nc.NumpyConfig):
    return nc.to_cpp_config(fc, c)


CLOCK = time.perf_counter  # --clock cpu: time.process_time (immune to waiting for a CPU)
STAT = statistics.median    # --stat min: best repetition


def timed(fn) -> float:
    t0 = CLOCK()
    fn()
    return CLOCK() - t0


def bench_config(name, overrides, inputs, reps):
    c = nc.make_config(overrides)
    L, LT, OT, S = inputs
    n = L.shape[0]
    rows = [(tuple(L[i]), tuple(LT[i]), tuple(OT[i]), tuple(S[i])) for i in range(n)]

    def np_single():
        for a in rows:
            nc.numpy_step(*a, c)

    def np_batch():
        nc.numpy_step_batch(L, LT, OT, S, c)

    variants = {"np_step": np_single, "np_batch": np_batch}
    ctrl = None
    if fc is not None:
        ctrl = fc.FormationController(cpp_config(c))
        objs = [(fc.Pose2(*a[0]), fc.Twist2(*a[1]), fc.Twist2(*a[2]), fc.Slot(*a[3]))
                for a in rows]
        step = ctrl.step

        def cpp_single():
            for a in objs:
                step(*a)

        def cpp_batch():
            ctrl.step_batch(L, LT, OT, S)

        variants = {"cpp_step": cpp_single, "cpp_batch": cpp_batch, **variants}

    for fn in variants.values():  # warm-up (allocations, caches, lazy imports)
        fn()
    times = {k: [] for k in variants}
    for _ in range(reps):
        for k, fn in variants.items():
            times[k].append(timed(fn) / n * 1e6)
    med = {k: STAT(v) for k, v in times.items()}
    evals = nc.numpy_step(*rows[0], c)["evaluations"]

    agree = None
    if ctrl is not None:
        # Cross-check on a subset (not timed): the C++ plan, rescored in float64 by the
        # numpy reference, must be as good as numpy's best (tolerance of the test suite).
        ok = 0
        k = min(n, 100)
        for a, o in zip(rows[:k], objs[:k]):
            r = ctrl.step(*o)
            best = nc.numpy_step(*a, c)["cost"]
            mine = nc.numpy_cost(*a, r.accel, r.alpha, c)
            ok += mine <= best * (1 + 1e-3) + 1e-9
        agree = f"{ok}/{k}"
    return name, evals, med, agree


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def fmt(x):
    if x is None:
        return f"{'-':>9}"
    return f"{x:9.1f}" if x >= 10 else f"{x:9.2f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer inputs and repetitions")
    ap.add_argument("--steps", type=int, default=None, help="inputs per configuration")
    ap.add_argument("--reps", type=int, default=None, help="repetitions (median taken)")
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--stat", choices=("median", "min"), default="median",
                    help="statistic over the repetitions (default median)")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                    help="wall: time.perf_counter (default); cpu: time.process_time, "
                         "robust on a machine shared with other jobs")
    args = ap.parse_args(argv)
    global CLOCK, STAT
    CLOCK = time.perf_counter if args.clock == "wall" else time.process_time
    STAT = statistics.median if args.stat == "median" else min
    n = args.steps or (60 if args.quick else 300)
    reps = args.reps or (3 if args.quick else 7)

    print(f"formation controller benchmark: {n} varied inputs per config, {args.stat} of {reps} "
          f"repetitions ({args.clock} clock), single thread")
    print(f"CPU: {cpu_name()} ({os.cpu_count()} logical)  Python {platform.python_version()}  "
          f"numpy {np.__version__}")
    if fc is None:
        print(f"formation_cpp not importable ({_FC_ERROR}): numpy columns only")
    else:
        print(f"controller kernel: {fc.kernel_variants()['controller']}")
    inputs = nc.random_inputs(np.random.default_rng(args.seed), n)

    results = [bench_config(name, ov, inputs, reps) for name, ov in CONFIGS]

    print()
    print(f"us per follower step ({args.stat})")
    head = (f"{'config':<20} {'evals':>5} | {'C++ step':>9} {'C++ batch':>9} | "
            f"{'np step':>9} {'np batch':>9} | {'np/C++':>7} {'batch':>7} | {'agree':>7}")
    print(head)
    print("-" * len(head))
    for name, evals, med, agree in results:
        cs, cb = med.get("cpp_step"), med.get("cpp_batch")
        ns, nb = med["np_step"], med["np_batch"]
        r1 = f"{ns / cs:6.0f}x" if cs else "      -"
        r2 = f"{nb / cb:6.0f}x" if cb else "      -"
        print(f"{name:<20} {evals:>5} | {fmt(cs)} {fmt(cb)} | {fmt(ns)} {fmt(nb)} | "
              f"{r1} {r2} | {agree or '-':>7}")
    print()
    print("C++ step: FormationController.step() called from Python once per follower;")
    print("C++ batch: step_batch() on (N,.) arrays, divided by N; np step: numpy_step() per")
    print("follower; np batch: numpy_step_batch() vectorised across followers too, divided by N.")
    print("np/C++ = np step / C++ step;  batch = np batch / C++ batch.  agree: C++ plans whose")
    print("float64 cost is within 1e-3 of the numpy optimum (first 100 inputs).")

    build = os.environ.get("FORMATION_BUILD_DIR")
    exe = os.path.join(build, "bench", "bench_controller_cpp") if build else None
    print()
    if exe and os.access(exe, os.X_OK):
        cmd = [exe] + (["300"] if args.quick else [])
        print("C++ only ($ " + " ".join(cmd) + "):")
        try:
            out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
            sys.stdout.write(out.stdout)
            if out.returncode != 0:
                print(f"(exit status {out.returncode}) {out.stderr.strip()}")
        except (OSError, subprocess.TimeoutExpired) as exc:
            print(f"could not run {exe}: {exc}")
    else:
        where = exe or "$FORMATION_BUILD_DIR/bench/bench_controller_cpp (FORMATION_BUILD_DIR unset)"
        print(f"C++-only benchmark not found at {where}; build with FORMATION_BUILD_BENCH=ON")
    return 0


if __name__ == "__main__":
    sys.exit(main())
