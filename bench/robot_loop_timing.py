"""Loop timings of formation-robot measured from its own JSON logs.

Runs a real leader (ODrive CANSimple over SLCAN on a pty, a python-can peer sending
heartbeats) and a real follower (ODrive ASCII on a pty, camera = an image sequence of the
leader drawn by formation.render) over Cyclone DDS on loopback, for --seconds, then prints
mean / p99 / max of every loop stage and the message counts. Or, with --logs, only
summarises existing logs.

    FORMATION_BUILD_DIR=build/app PYTHONPATH=build/app/cpp/bindings:python \\
        .venv/bin/python bench/robot_loop_timing.py --seconds 20
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "python"))

STAGES = ("grab", "detect", "comm", "control", "driver", "publish", "total")


def percentile(xs, q):
    xs = sorted(xs)
    if not xs:
        return float("nan")
    i = min(len(xs) - 1, max(0, int(math.ceil(q / 100.0 * len(xs))) - 1))
    return xs[i]


def summarise(path: Path, name: str) -> dict:
    periods = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    periods = [p for p in periods if "event" not in p]
    out = {"name": name, "periods": len(periods),
           "overruns": periods[-1]["overruns"] if periods else 0}
    for s in STAGES:
        xs = [p["stage_ms"][s] for p in periods]
        out[s] = (sum(xs) / len(xs), percentile(xs, 99), max(xs))
    solve = [p["control"]["solve_ms"] for p in periods if "control" in p]
    if solve:
        out["solve"] = (sum(solve) / len(solve), percentile(solve, 99), max(solve))
    if periods and "dds" in periods[-1]:
        d = periods[-1]["dds"]
        out["dds"] = {k: d[k] for k in ("n_published", "n_received", "n_dropped")}
    out["modes"] = {}
    for p in periods:
        out["modes"][p["mode"]] = out["modes"].get(p["mode"], 0) + 1
    out["dets"] = sum(1 for p in periods if p.get("leader", {}).get("seen"))
    return out


def print_summary(s: dict):
    print(f"\n{s['name']}: {s['periods']} periods, {s['overruns']} overruns, modes {s['modes']}")
    if s["dets"]:
        print(f"  leader detected in {s['dets']} periods")
    print(f"  {'stage':8s} {'mean ms':>9s} {'p99 ms':>9s} {'max ms':>9s}")
    for k in (*STAGES, "solve"):
        if k in s:
            m, p, x = s[k]
            print(f"  {k:8s} {m:9.3f} {p:9.3f} {x:9.3f}")
    if "dds" in s:
        print(f"  dds: {s['dds']}")


def run(seconds: float, out_dir: Path):
    import formation_cpp as fc

    import robot_helpers as rh
    from test_robot_camera import POSES, follower_config, render_sequence
    from test_robot_can import OdrivePeer, can_config, odrive_dbc

    spec = fc.MarkSpec.from_json(str(rh.EXAMPLE_CONFIG_DIR / "mark.json"))
    frames = out_dir / "frames"
    n = int(seconds / 0.1) + 20
    render_sequence(frames, spec, POSES, n // len(POSES) + 1, 0)
    xml = rh.cyclone_config(out_dir)
    lead_dir, fol_dir = out_dir / "leader", out_dir / "follower"
    lead_dir.mkdir()
    fol_dir.mkdir()
    with rh.PtyBridge() as can_cable, rh.PtyBridge() as ser_cable:
        peer = OdrivePeer(can_cable.peer_port, odrive_dbc())
        # The ODrive side of the follower's cable: an emulated ODrive, since the driver
        # moves the wheels only once both axes read back closed loop (H1, issue 22).
        drain = rh.OdriveAsciiEmulator(ser_cable.peer_port)
        lcfg = can_config(lead_dir, can_cable.robot_port)
        lcfg["robot"]["period_s"] = 0.1
        lcfg["leader"] = {"source": "script", "loop": True,
                          "script": [{"v": 0.2, "omega": 0.0, "duration_s": 1000.0}]}
        lcfg["communication"] = {"enabled": True, "domain": rh.dds_domain(),
                                 "cyclone_config": str(xml)}
        lcfg["log"] = {"path": str(out_dir / "leader.jsonl"), "flush_interval_s": 1.0}
        fcfg = follower_config(fol_dir, frames, xml)
        fcfg["drive"] = {"driver": "odrive_ascii", "port": ser_cable.robot_port,
                         "wheel_radius_m": 0.05, "wheel_separation_m": 0.3}
        fcfg["log"] = {"path": str(out_dir / "follower.jsonl"), "flush_interval_s": 1.0}
        leader = rh.Robot(rh.write_config(out_dir / "leader.yaml", lcfg),
                          "--duration", str(seconds + 1.5))
        time.sleep(0.5)
        follower = rh.Robot(rh.write_config(out_dir / "follower.yaml", fcfg),
                            "--duration", str(seconds))
        rc_f = follower.wait(seconds + 30)
        rc_l = leader.wait(30)
        peer.close()
        drain.close()
    print(f"exit codes: leader {rc_l}, follower {rc_f}")
    return out_dir / "leader.jsonl", out_dir / "follower.jsonl"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--logs", nargs="*", help="summarise these logs instead of running")
    ap.add_argument("--keep", help="directory for the logs (default: a temporary one)")
    a = ap.parse_args()
    if a.logs:
        for p in a.logs:
            print_summary(summarise(Path(p), p))
        return
    out = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="robot_timing_"))
    out.mkdir(parents=True, exist_ok=True)
    lead, fol = run(a.seconds, out)
    print(f"logs in {out}")
    print_summary(summarise(lead, "leader (odrive_can over SLCAN, scripted path)"))
    print_summary(summarise(fol, "follower (camera image sequence, odrive_ascii)"))


if __name__ == "__main__":
    main()
