"""`formation sil` measured: formation quality, repeatability and speed of SIL runs.

    FORMATION_ROBOT=build/cpp/apps/formation-robot PYTHONPATH=python \\
        python bench/bench_sil.py [--quick] [--out bench/results/sil.md]

Runs (the real formation-robot binaries, loopback DDS, kinematic world unless named):

1. exp1 (40 s), the follower with one 90 deg camera aimed at its slot's leader bearing
   (--cameras one; f = 320 px), twice: the formation (last-half RMS e_l, settle time), the two runs
   against each other (the same sim clock: the difference of their RMS e_l and the RMS
   of the difference of their e_l series), and the real-time factor;
2. exp1 with the default cameras: eight of 62 deg (f = 525 px) 45 deg apart, all round;
3. diamond (72 s, three followers, eight cameras each): every follower, contacts, the
   real-time factor, per-stage loop times from the robots' logs;
4. exp1_mujoco (MuJoCo physics and cameras, three cameras), when the extra is installed.

The machine may be shared: the CPU and its load average are printed with the results.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from formation.mark.protocol import cpu_name  # noqa: E402


def run_sil(scenario: str, out: Path, *args: str) -> dict:
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=os.pathsep.join(
        [str(ROOT / "python")] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    r = subprocess.run([sys.executable, "-m", "formation", "sil", scenario, "--out", str(out), "--no-gif",
                        "--no-progress", *args], capture_output=True, text=True, env=env, timeout=3600)
    if r.returncode != 0:
        raise SystemExit(f"formation sil {scenario} failed:\n{r.stderr}\n{r.stdout}")
    return json.loads((out / "metrics.json").read_text())


def errors(out: Path) -> np.ndarray:
    """e_l of every follower at every tick [m], from the run's timeseries.csv."""
    import csv  # noqa: PLC0415

    with open(out / "timeseries.csv") as f:
        rows = list(csv.DictReader(f))
    cols = [k for k in rows[0] if k.startswith("f") and k.endswith("_e_l_m")]
    return np.array([[float(r[c]) if r[c] not in ("", "nan") else np.nan for c in cols] for r in rows])


def stage_table(m: dict) -> list[str]:
    lines = ["| robot | role | grab | detect | comm | control | driver | publish | total (p95) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in m["sil"]["robots"]:
        st = r["stage_ms"]
        role = "leader" if r["id"] == m["sil"]["robots"][0]["id"] else "follower"
        cells = [f"{st[s]['mean_ms']:.2f}" for s in ("grab", "detect", "comm", "control", "driver", "publish")]
        lines.append(f"| {r['id']} | {role} | " + " | ".join(cells) +
                     f" | {st['total']['mean_ms']:.2f} ({st['total']['p95_ms']:.2f}) |")
    return lines


def follower_rows(name: str, m: dict) -> list[str]:
    out = []
    for f in m["followers"]:
        rms = f["last_half_rms_e_l_m"]
        out.append(f"| {name} | {f['id']} -> {f['leader']} | {1e3 * rms:.1f} | "
                   f"{f['settle_time_s'] if f['settle_time_s'] is not None else 'no'} | {f['min_distance_m']} | "
                   f"{f['collisions']} |")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs (exp1 12 s, diamond 30 s)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "sil.md"))
    args = ap.parse_args()
    dur = ["--duration", "12"] if args.quick else []
    dur_d = ["--duration", "30"] if args.quick else []
    tmp = Path(tempfile.mkdtemp(prefix="bench_sil_"))
    load0 = os.getloadavg()
    a = run_sil("exp1", tmp / "a", "--cameras", "one", *dur)
    b = run_sil("exp1", tmp / "b", "--cameras", "one", *dur)
    four = run_sil("exp1", tmp / "four", *dur)
    dia = run_sil("diamond", tmp / "diamond", *dur_d)
    ea, eb = errors(tmp / "a"), errors(tmp / "b")
    diff_rms = float(np.sqrt(np.nanmean((ea - eb) ** 2)))
    diff_max = float(np.nanmax(np.abs(ea - eb)))
    d_last = abs(a["followers"][0]["last_half_rms_e_l_m"] - b["followers"][0]["last_half_rms_e_l_m"])
    mj = None
    try:
        import mujoco  # noqa: F401, PLC0415

        mj = run_sil("exp1_mujoco", tmp / "mujoco", *dur)
    except ImportError:
        pass
    load1 = os.getloadavg()

    def rtf(m):
        return f"{m['sil']['real_time_factor']:.2f}"

    lines = [
        "# SIL: the real formation-robot binaries in closed loop",
        "",
        f"`python bench/bench_sil.py{' --quick' if args.quick else ''}` on {cpu_name()}, Linux {platform.release()} "
        f"({os.cpu_count()} cores, shared; load average {load0[0]:.1f} before, {load1[0]:.1f} after). "
        "Kinematic world unless named; VGA cameras rendered by formation.sil.frames (one of 90 deg, f = 320 px, "
        "aimed at the leader, or eight of 62 deg, f = 525 px, all round), "
        "published as sensor_msgs/Image, read by each robot's MarkDetector; ODrives emulated over SLCAN; "
        "the robots on the world's clock (robot.clock: ros), in lockstep.",
        "",
        "| run | follower | last-half RMS e_l [mm] | settled [s] | min distance [m] | contacts |",
        "|---|---|---|---|---|---|",
        *follower_rows("exp1, one camera (run A)", a),
        *follower_rows("exp1, one camera (run B)", b),
        *follower_rows("exp1, eight cameras", four),
        *follower_rows("diamond, eight cameras", dia),
        *(follower_rows("exp1_mujoco (MuJoCo, three cameras)", mj) if mj else []),
        "",
        "| run | simulated [s] | world loop [s] | real-time factor | frames rendered [s] | lockstep wait p50 / p95 [ms] |",
        "|---|---|---|---|---|---|",
    ]
    for name, m in (("exp1, one camera (A)", a), ("exp1, one camera (B)", b), ("exp1, eight cameras", four),
                    ("diamond, eight cameras", dia), ("exp1_mujoco", mj)):
        if m is None:
            continue
        s = m["sil"]
        w = s.get("world_lockstep_wait_ms") or {}
        lines.append(f"| {name} | {s['sim_time_s']:.1f} | {s['world_loop_wall_s']:.1f} | {rtf(m)} | "
                     f"{s['world_render_s']:.1f} | {w.get('p50', '-')} / {w.get('p95', '-')} |")
    lines += [
        "",
        f"Repeatability (sim clock, exp1 one camera, A vs B): last-half RMS e_l differs by {1e3 * d_last:.3f} mm; "
        f"the RMS of the difference of the two e_l series is {1e3 * diff_rms:.3f} mm, its largest value "
        f"{1e3 * diff_max:.3f} mm. (A follower reads its leader's velocity of the same period or of the one "
        "before, as DDS delivers it: the robots run concurrently, as on hardware, so runs agree closely but "
        "need not be the same.)",
        "",
        "Per-stage loop times of the diamond's robots, mean milliseconds of real time per period "
        "(stage_ms of their JSON logs):",
        "",
        *stage_table(dia),
        "",
    ]
    if mj is None:
        lines.append("exp1_mujoco: not run (the mujoco extra is not installed).")
    for m, name in ((a, "exp1"), (dia, "diamond")):
        for wtxt in m["sil"]["warnings"]:
            lines.append(f"{name}: {wtxt}.")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
