"""What recording costs a simulated run: `formation simulate --mcap` against the same run
without it, on one scenario (default the diamond), alternating the two for --repeats
rounds and taking medians, so that a noisy shared machine hurts both alike.

    python bench/bench_record.py --out bench/results/record_overhead.md

Times: the simulation loop alone; with the per-tick capture; building the channels
(formation.record.sim.run_series); writing run.mcap. Nothing else (plots, CSV) is timed:
they are the same with and without --mcap.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def one_round(sc, out: Path) -> dict:
    from formation.record.capture import Capture
    from formation.record.mcap_io import write_mcap
    from formation.record.sim import run_series
    from formation.sim.run import simulate

    t0 = time.perf_counter()
    simulate(sc, progress=False)
    t1 = time.perf_counter()
    cap = Capture()
    res = simulate(sc, progress=False, tap=cap)
    t2 = time.perf_counter()
    series = run_series(res, cap)
    t3 = time.perf_counter()
    path = write_mcap(out / "run.mcap", series)
    t4 = time.perf_counter()
    return {"plain": t1 - t0, "tapped": t2 - t1, "series": t3 - t2, "write": t4 - t3,
            "messages": sum(len(s) for s in series), "bytes": path.stat().st_size}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="diamond")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", help="results file (Markdown); default: print only")
    args = ap.parse_args(argv)
    from formation.sim import scenario as scn

    sc = scn.load(args.scenario)
    with tempfile.TemporaryDirectory() as d:
        one_round(sc, Path(d))                       # warm-up: imports, typestore, caches
        rounds = [one_round(sc, Path(d)) for _ in range(args.repeats)]
    med = {k: statistics.median(r[k] for r in rounds) for k in rounds[0]}
    recorded = med["tapped"] + med["series"] + med["write"]
    import formation_cpp as fc

    kernel = fc.kernel_variants().get("controller", "?")
    lines = [
        f"# Recording a simulated run to MCAP: {args.scenario}",
        "",
        f"`python bench/bench_record.py --scenario {args.scenario} --repeats {args.repeats}`, "
        f"on {cpu_name()} ({os.cpu_count()} cores, shared and loaded; controller kernel "
        f"{kernel}). Medians of {args.repeats} rounds; the simulation timed alone and with the tap in each.",
        "",
        "| stage | time [s] |",
        "|---|---|",
        f"| simulate, no recording | {med['plain']:.3f} |",
        f"| simulate with the capture tap | {med['tapped']:.3f} |",
        f"| build the channels (run_series) | {med['series']:.3f} |",
        f"| write run.mcap (zstd chunks) | {med['write']:.3f} |",
        f"| **simulate --mcap, total** | **{recorded:.3f}** |",
        "",
        f"Recording adds {100 * (recorded / med['plain'] - 1):.0f} % to the simulation "
        f"({int(med['messages'])} messages, {med['bytes'] / 1e6:.2f} MB).",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
