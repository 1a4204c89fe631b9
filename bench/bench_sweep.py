"""Speed-up of `formation sweep` with 2 Dask workers against 1, on a 16-run sweep.

The sweep is examples/sweeps/small.yaml (exp1 and exp3 x refined and dwa x two azimuth
noise levels x two seeds, 20 s simulated each). For each worker count a LocalCluster is
started (timed on its own), then the whole sweep is run into a fresh directory
(``force``); the runs alternate 1, 2, 1, 2, ... ``--repeat`` times and the best time of
each count is kept, as the machine is shared. Writes a markdown table to ``--out``
(default bench/results/sweep_speedup.md) and prints it.

Run: python bench/bench_sweep.py [--repeat 2] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import tempfile
import time
from pathlib import Path

from formation.sweep import Summary, run_sweep

ROOT = Path(__file__).resolve().parent.parent
SWEEP = ROOT / "examples" / "sweeps" / "small.yaml"


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            return next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or "unknown CPU"


def kernel() -> str:
    try:
        import formation_cpp as fc  # noqa: PLC0415

        return str(fc.kernel_variants().get("controller", "?"))
    except ImportError:
        return "no formation_cpp"


def one(workers: int) -> dict:
    from dask.distributed import Client, LocalCluster  # noqa: PLC0415

    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    client = Client(cluster)
    t1 = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory() as out:
            s = Summary()
            t2 = time.perf_counter()
            run_sweep(str(SWEEP), out, client=client, force=True, progress=False, plots=False, summary=s)
            t3 = time.perf_counter()
            recs = [json.loads(p.read_text()) for p in (Path(out) / "runs").glob("*.json")]
    finally:
        client.close()
        cluster.close()
    assert s.done == s.total and not s.failed, s
    return {"workers": workers, "startup_s": t1 - t0, "sweep_s": t3 - t2, "runs": s.total,
            "run_sum_s": sum(r["run_wall_time_s"] for r in recs),
            "cpu_sum_s": sum(r["run_cpu_time_s"] for r in recs), "load": os.getloadavg()[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "sweep_speedup.md"))
    args = ap.parse_args()
    rows = [one(w) for _ in range(args.repeat) for w in (1, 2)]
    best = {w: min((r for r in rows if r["workers"] == w), key=lambda r: r["sweep_s"]) for w in (1, 2)}
    lines = [
        f"`python bench/bench_sweep.py --repeat {args.repeat}` on {platform.node()}: {cpu_name()}, "
        f"{os.cpu_count()} cores (shared with other jobs; load average when each sweep ended in the table), "
        f"controller kernel {kernel()}, Python {platform.python_version()}.",
        "",
        f"Sweep: {SWEEP.relative_to(ROOT)} ({best[1]['runs']} runs, 20 s simulated each). "
        "`sweep` = run_sweep() on a running cluster; `startup` = LocalCluster and Client; "
        "`runs` = the runs' own wall times added up; `CPU` = the CPU time the worker processes "
        "got for them (below `runs` when other jobs share the cores); `cores got` = CPU / sweep, "
        "the cores the sweep actually had (at most the workers).",
        "",
        "| workers | try | startup [s] | sweep [s] | runs [s] | CPU [s] | cores got | load average |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for k, r in enumerate(rows):
        lines.append(f"| {r['workers']} | {k // 2 + 1} | {r['startup_s']:.1f} | {r['sweep_s']:.1f} | "
                     f"{r['run_sum_s']:.1f} | {r['cpu_sum_s']:.1f} | {r['cpu_sum_s'] / r['sweep_s']:.2f} | "
                     f"{r['load']:.1f} |")
    speed = best[1]["sweep_s"] / best[2]["sweep_s"]
    total = (best[1]["sweep_s"] + best[1]["startup_s"]) / (best[2]["sweep_s"] + best[2]["startup_s"])
    lines += ["", f"Speed-up of 2 workers over 1 (best of each): {speed:.2f}x on the sweep, "
              f"{total:.2f}x with the cluster's startup."]
    text = "\n".join(lines) + "\n"
    Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
