"""What the MuJoCo world costs: physics steps/s, render time per frame, real-time factors.

    PYTHONPATH=python python bench/bench_mujoco.py [--quick] [--out bench/results/mujoco.md]

1. Physics: MujocoWorld.advance over 20 s simulated with teams of 2, 4 and 10 robots
   rolling on a line (no cameras): physics steps per second (one step moves every robot
   by config.timestep, 2 ms) and the real-time factor of the physics alone.
2. Rendering: one follower's VGA camera (640 x 480, f = 525 px) looking at its leader in
   a seeded room, 40 frames each way: with and without anti-aliasing (msaa_samples 4 and
   0), and with plumb_bob distortion (the pinhole render is larger, then OpenCV remaps).
   Milliseconds per frame (median) for MujocoWorld.render, and for the mark detector on it.
3. Closed loop with vision on MuJoCo frames: the built-in exp1_mujoco (one follower, three
   cameras) and diamond_mujoco (three followers, three cameras each), both shortened to
   --duration; the real-time factor (simulated / wall time) and the followers' results.
   Next to it, exp1 with the same cameras on the kinematic world and formation.render's
   ray caster (the built-in ``vision`` scenario, what the simulator did before).

The machine may be shared: its load average is printed with the results, each timing is
the best of --repeat runs, and the CPU is named. Next to each wall time is the process's
CPU time (time.process_time: every thread, Mesa's llvmpipe rasteriser threads too), which
other processes on the machine change much less than the wall time.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("MPLBACKEND", "Agg")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

import numpy as np  # noqa: E402

from formation.mark.protocol import cpu_name  # noqa: E402
from formation.sim import metrics, scenario as scn  # noqa: E402
from formation.sim.mujoco.config import MujocoConfig  # noqa: E402
from formation.sim.mujoco.world import MujocoWorld  # noqa: E402
from formation.sim.run import simulate  # noqa: E402
from formation.sim.world import ActuatorLimits  # noqa: E402


def physics(n: int, sim_s: float, repeat: int) -> dict:
    ids = list(range(1, n + 1))
    poses = [(-1.2 * k, 0.6 * (k % 2), 0.0) for k in range(n)]
    best, best_cpu = math.inf, math.inf
    for _ in range(repeat):
        w = MujocoWorld(ids, poses, [ActuatorLimits()] * n, config=MujocoConfig(clutter=0, posters=0),
                        region=(-1.2 * n, sim_s * 0.3 + 1, -1, 1.6))
        for k in range(n):
            w.set_wheel_targets(k, 3.0, 3.0)
        t0, c0 = time.perf_counter(), time.process_time()
        w.advance(sim_s)
        best, best_cpu = min(best, time.perf_counter() - t0), min(best_cpu, time.process_time() - c0)
        w.close()
    steps = sim_s / w.config.timestep
    return {"robots": n, "steps_per_s": steps / best, "rtf": sim_s / best, "rtf_cpu": sim_s / best_cpu}


def render(label: str, frames: int, repeat: int, **cfg) -> dict:
    import formation_cpp as fc  # noqa: PLC0415
    from formation.render import CameraModel  # noqa: PLC0415

    dist = cfg.pop("dist", (0.0,) * 5)
    cam = CameraModel(dist=dist)
    w = MujocoWorld([1, 2], [(0.0, 0.0, 0.0), (-1.2, 0.5, -0.3)], [ActuatorLimits()] * 2,
                    config=MujocoConfig(**cfg), camera_model=cam, region=(-3, 3, -2, 2))
    det = fc.MarkDetector(cam.to_fc(), w.spec)
    w.render(1)   # the first frame uploads textures and builds the context
    best_r, best_c, best_d, found = math.inf, math.inf, math.inf, 0
    for _ in range(repeat):
        rt, ct, dt = [], [], []
        for _ in range(frames):
            t0, c0 = time.perf_counter(), time.process_time()
            img = w.render(1)
            t1, c1 = time.perf_counter(), time.process_time()
            found += len(det.detect(img))
            rt.append(t1 - t0)
            ct.append(c1 - c0)
            dt.append(det.last_time)
        best_r, best_d = min(best_r, float(np.median(rt))), min(best_d, float(np.median(dt)))
        best_c = min(best_c, float(np.median(ct)))
    w.close()
    return {"label": label, "render_ms": 1e3 * best_r, "render_cpu_ms": 1e3 * best_c, "detect_ms": 1e3 * best_d,
            "size": w.lens.render_size, "read": found / (frames * repeat)}


def closed_loop(name: str, duration: float, world: bool = True) -> dict:
    sc = scn.load(name)
    data = dict(sc.source)
    data["duration_s"] = duration
    sc = scn.parse(data, f"{name} ({duration:g} s)")
    t0, c0 = time.perf_counter(), time.process_time()
    res = simulate(sc, progress=False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    m = metrics.run_metrics(res)
    return {"scenario": name, "world": res.extra["world"], "sim_s": duration, "wall_s": wall,
            "rtf": duration / wall, "cpu_s": cpu, "followers": len(m["followers"]),
            "formed": sum(f["formed_time_s"] is not None for f in m["followers"]),
            "worst_last_half_e_l_mm": 1e3 * max(f["last_half_rms_e_l_m"] for f in m["followers"]),
            "collisions": m["team"]["collisions"], "sense_share": res.extra["timing_s"]["sense"] / wall,
            "physics_share": res.extra["timing_s"]["physics"] / wall}


def table(rows, cols) -> list[str]:
    out = ["| " + " | ".join(c for c, _ in cols) + " |", "|" + "---|" * len(cols)]
    out += ["| " + " | ".join(f(r) for _, f in cols) + " |" for r in rows]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs (a smoke test of the script)")
    ap.add_argument("--duration", type=float, default=None, help="[s] simulated per closed-loop run (default 10)")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--out", default=None, help="write the results as Markdown here")
    args = ap.parse_args(argv)
    dur = args.duration or (4.0 if args.quick else 10.0)
    frames = 8 if args.quick else 40
    load0 = os.getloadavg()
    t_all = time.perf_counter()
    phys = [physics(n, 4.0 if args.quick else 20.0, args.repeat) for n in (2, 4, 10)]
    rend = [render("VGA, MSAA 4 (default)", frames, args.repeat),
            render("VGA, no anti-aliasing", frames, args.repeat, msaa_samples=0),
            render("VGA, MSAA 4, k1 = -0.3 distortion", frames, args.repeat, dist=(-0.3, 0.1, 0.0, 0.0, 0.0)),
            render("VGA, MSAA 4, no sensor noise", frames, args.repeat, image_noise=0.0)]
    loops = [closed_loop("exp1_mujoco", dur), closed_loop("vision", dur), closed_loop("diamond_mujoco", dur)]
    load1 = os.getloadavg()
    import mujoco  # noqa: PLC0415

    lines = ["# The MuJoCo world's cost (generated by bench/bench_mujoco.py)", "",
             f"CPU: {cpu_name()}, Linux {platform.release()}; MuJoCo {mujoco.__version__}, MUJOCO_GL={os.environ['MUJOCO_GL']} "
             f"(Mesa's software rasteriser); load average {load0[0]:.1f} at the start, {load1[0]:.1f} at the end "
             f"(a shared machine: timings are the best of {args.repeat}); "
             f"{time.perf_counter() - t_all:.0f} s in all.", "",
             "## Physics (MujocoWorld.advance, 2 ms steps, no cameras)", ""]
    lines += table(phys, [("robots", lambda r: str(r["robots"])),
                          ("physics steps/s", lambda r: f"{r['steps_per_s']:.0f}"),
                          ("real-time factor", lambda r: f"{r['rtf']:.1f}x"),
                          ("per CPU second", lambda r: f"{r['rtf_cpu']:.1f}x")])
    lines += ["", "## Rendering one camera (MujocoWorld.render) and reading it (MarkDetector)", ""]
    lines += table(rend, [("frame", lambda r: r["label"]),
                          ("pinhole render [px]", lambda r: f"{r['size'][0]} x {r['size'][1]}"),
                          ("render [ms]", lambda r: f"{r['render_ms']:.1f}"),
                          ("render, CPU [ms]", lambda r: f"{r['render_cpu_ms']:.1f}"),
                          ("detect [ms]", lambda r: f"{r['detect_ms']:.1f}"),
                          ("marks read per frame", lambda r: f"{r['read']:.2f}")])
    lines += ["", f"## Closed loop with vision, {dur:g} s simulated per run", "",
              "`vision` is exp1 with the same three cameras on the kinematic world and formation.render's "
              "ray caster; the others render with MuJoCo.", ""]
    lines += table(loops, [("scenario", lambda r: r["scenario"]), ("world", lambda r: r["world"]),
                           ("wall [s]", lambda r: f"{r['wall_s']:.1f}"),
                           ("real-time factor", lambda r: f"{r['rtf']:.2f}x"),
                           ("CPU [s]", lambda r: f"{r['cpu_s']:.1f}"),
                           ("sim s per CPU s", lambda r: f"{r['sim_s'] / r['cpu_s']:.2f}"),
                           ("sensing share", lambda r: f"{100 * r['sense_share']:.0f} %"),
                           ("physics share", lambda r: f"{100 * r['physics_share']:.0f} %"),
                           ("formed", lambda r: f"{r['formed']}/{r['followers']}"),
                           ("worst last-half RMS e_l [mm]", lambda r: f"{r['worst_last_half_e_l_mm']:.1f}"),
                           ("contacts", lambda r: str(r["collisions"]))])
    lines += ["", f"formed and RMS e_l are those of the {dur:g} s run: diamond_mujoco's random starts need "
              "longer to form (its whole 72 s: `formation simulate diamond_mujoco`)."]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
