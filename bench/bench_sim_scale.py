"""Real-time factor and memory of the simulator for large teams (issue 3, "Scale").

    PYTHONPATH=... python bench/bench_sim_scale.py [--sizes 10,100,1000] [--duration 20]

Each team is a square-ish grid (front row abreast, columns behind, 1.2 m spacing) that
starts near its slots and follows a leader driving a line and a gentle arc. Everything
the simulator does per period is timed: sensing with occlusion, messages, trackers, the
batch controller call (formation_cpp step_batch), actuators, recording and contact checks.
Real-time factor = simulated time / wall time. Memory: the size of the run's recordings
(every pose, velocity, command and error at every period) and the process's peak resident
set (ru_maxrss) after the run, which includes Python, numpy and matplotlib-free imports.
The camera range is 4 m: in a 1.2 m grid each robot reads its two nearest rings of marks.
Targets on a 2-core machine: 100 robots >= 20x real time, 1000 robots >= 1x.
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

from formation.sim import parse_scenario, simulate  # noqa: E402


def team(n: int, duration: float, controller: str) -> dict:
    cols = max(2, int(math.ceil(math.sqrt(n))))
    return {
        "name": f"grid{n}", "duration_s": duration, "controller": controller, "seed": 1,
        "leader": {"id": 1, "path": [{"type": "line", "speed_m_s": 0.3, "duration_s": duration / 2},
                                     {"type": "arc", "speed_m_s": 0.3, "radius_m": 10.0, "angle_deg": 30}]},
        "formation": {"shape": "grid", "n": n, "cols": cols, "spacing_m": 1.2},
        "initial": {"in_formation": {"offset_m": 0.15}},
        "sensor": {"max_range_m": 4.0},
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10,100,1000")
    ap.add_argument("--duration", type=float, default=20.0, help="[s] simulated per team")
    ap.add_argument("--controller", default="refined")
    ap.add_argument("--threads", type=int, default=1, help="controller threads (formation_cpp step_batch chunks)")
    ap.add_argument("--repeat", type=int, default=3,
                    help="runs per team below 1000 robots; the best is reported (the machine may be shared)")
    args = ap.parse_args(argv)
    os.environ["FORMATION_SIM_THREADS"] = str(args.threads)
    print(f"controller {args.controller}, {args.threads} thread(s), {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f} at start")
    print(f"{'robots':>7} {'sim [s]':>8} {'wall [s]':>9} {'real-time x':>12} {'ctrl share':>10} "
          f"{'recorded [MB]':>14} {'max RSS [MB]':>13}")
    for n in [int(s) for s in args.sizes.split(",")]:
        sc = parse_scenario(team(n, args.duration, args.controller), f"<bench grid{n}>")
        best = None
        for _ in range(args.repeat if n < 1000 else 1):
            t0 = time.perf_counter()
            r = simulate(sc, progress=False)
            w = time.perf_counter() - t0
            if best is None or w < best[0]:
                best = (w, r)
        wall, res = best
        peak = sum(getattr(res, k).nbytes for k in ("poses", "twists", "commands", "leader_of", "desired",
                                                     "measured", "errors", "status", "nearest"))
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        sim = len(res.t) * sc.period
        settled = sum(1 for j in range(len(res.follower_ids)) if abs(res.errors[-1, j, 0]) < 0.05)
        print(f"{n:>7} {sim:>8.1f} {wall:>9.2f} {sim / wall:>12.1f} {res.controller_time / wall:>10.0%} "
              f"{peak / 2**20:>14.1f} {rss:>13.1f}   ({settled}/{len(res.follower_ids)} followers within 5 cm at the end)")
        tm = res.extra["timing_s"]
        print("         per period [ms]: " + ", ".join(f"{k} {1e3 * v / len(res.t):.2f}" for k, v in tm.items())
              + f" (controller call {1e3 * res.controller_time / len(res.t):.2f})")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
