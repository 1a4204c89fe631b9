"""What a SIL run writes: the files `formation simulate` writes, from the world's truth,
plus what the robots' logs say (per-stage loop times, driver events, safety modes, the
fault's outcome)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

#: [m/s] a robot slower than this at the end has stopped
STOPPED_V = 0.02
STAGES = ("grab", "detect", "comm", "control", "driver", "publish", "total")


def read_log(path: Path) -> tuple[list[dict], list[dict]]:
    periods, events = [], []
    if not path.is_file():
        return periods, events
    for line in path.read_text(errors="replace").splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue   # a line cut by a kill
        (events if "event" in rec else periods).append(rec)
    return periods, events


def _stage_stats(periods) -> dict:
    out = {}
    for s in STAGES:
        v = np.array([p["stage_ms"][s] for p in periods if "stage_ms" in p], float)
        if len(v):
            out[s] = {"mean_ms": round(float(v.mean()), 3), "p95_ms": round(float(np.percentile(v, 95)), 3),
                      "max_ms": round(float(v.max()), 3)}
    return out


def robot_summary(rid: int, periods, events, exit_code) -> dict:
    stop = next((e for e in reversed(events) if e.get("event") == "stop"), {})
    modes = [e["detail"] for e in events if e.get("event") == "mode"]
    last = periods[-1] if periods else {}
    m = {"id": rid, "exit_code": exit_code, "end": stop.get("detail"), "periods": len(periods),
         "overruns": stop.get("overruns"), "stage_ms": _stage_stats(periods),
         "final_mode": last.get("mode"), "modes": modes,
         "driver_events": [{"t_s": round(e["t"], 2), "event": e["event"], "detail": e["detail"]}
                           for e in events if str(e.get("event", "")).startswith("driver_")][:20]}
    if "frames" in last:
        m["frames"] = int(sum(p.get("frames", 0) for p in periods))
        m["periods_leader_seen"] = int(sum(1 for p in periods if p.get("leader", {}).get("seen")))
    m["velocity_messages_sent"] = int(last.get("dds", {}).get("n_published", 0))
    m["velocity_messages_received"] = int(last.get("dds", {}).get("n_received", 0))
    return m


def _status(periods, steps: int, period: float) -> np.ndarray:
    """Per tick: 0 the controller ran OK, 1 it refused its input, 2 the leader was not seen."""
    st = np.full(steps, 2, np.int32)
    for p in periods:
        k = int(round(p["t"] / period))
        if 0 <= k < steps:
            ctrl = p.get("control")
            st[k] = 2 if not p.get("leader", {}).get("seen") else (0 if not ctrl or ctrl.get("status") == "ok" else 1)
    return st


def build_result(sc, truth, logs: dict, wall: float, seed: int):
    """formation.sim.run.Result of the world's truth, so that metrics, plots and the CSV
    are those of `formation simulate`."""
    from formation.sim import geometry as geo  # noqa: PLC0415
    from formation.sim.run import Result  # noqa: PLC0415

    ids = truth["ids"].astype(np.int64)
    index = {int(r): k for k, r in enumerate(ids)}
    fids = ids[1:]
    by_f = {e.follower: e for e in sc.edges}
    lidx = np.array([index[by_f[int(f)].leader] for f in fids], np.int64)
    slots = np.array([[by_f[int(f)].l, by_f[int(f)].phi] for f in fids], float)
    poses = truth["poses"]
    steps = len(truth["t"])
    fidx = np.arange(1, len(ids))
    rel = geo.relative(poses[:, fidx].reshape(-1, 3), poses[:, lidx].reshape(-1, 3))
    meas = geo.slot_from_relative(rel).reshape(steps, len(fids), 2)
    desired = np.broadcast_to(slots, meas.shape).copy()
    errors = geo.slot_error(desired, meas)
    status = np.stack([_status(logs[int(f)][0], steps, sc.period) for f in fids], 1) if len(fids) else \
        np.zeros((steps, 0), np.int32)
    sent = np.array([robot_last(logs[int(r)][0], "n_published") for r in ids], np.int64)
    received = int(sum(robot_last(logs[int(f)][0], "n_received") for f in fids))
    solve = sum(p.get("control", {}).get("solve_ms", 0.0) for f in fids for p in logs[int(f)][0]) * 1e-3
    coll = [(float(t), int(a), int(b)) for t, a, b in truth["collisions"]]
    return Result(scenario=sc, controller={"spec": sc.controller, "avoidance": bool(sc.avoidance.enabled), "runner": "formation-robot (SIL)"},
                  ids=ids, follower_ids=fids, t=truth["t"], poses=poses, twists=truth["twists"],
                  commands=truth["commands"], leader_of=np.broadcast_to(lidx, (steps, len(fids))).copy(),
                  desired=desired, measured=meas, errors=errors, status=status, nearest=truth["nearest"],
                  collisions=coll, messages_sent=sent, messages_delivered=received, messages_lost=0,
                  periodic_equivalent=int(steps * len(set(lidx.tolist()))), peak_accel=truth["peak_accel"],
                  peak_alpha=truth["peak_alpha"], phase_starts=[0.0], wall_time=wall, controller_time=solve,
                  extra={"seed": seed, "comms_mode": "formation-robot DDS"})


def robot_last(periods, key: str) -> int:
    return int(periods[-1].get("dds", {}).get(key, 0)) if periods else 0


def fault_report(sc, fault, res, robots: dict) -> dict:
    """What the faulted robot and the robots that follow it (directly or down the chain) did."""
    children = {}
    for e in sc.edges:
        children.setdefault(e.leader, []).append(e.follower)
    below, todo = [], list(children.get(fault.robot, []))
    while todo:
        r = todo.pop()
        below.append(r)
        todo += children.get(r, [])
    ids = [int(i) for i in res.ids]
    speed = np.abs(res.twists[:, :, 0])
    me = robots[fault.robot]
    after = [e for e in me["driver_events"] if e["t_s"] >= fault.t - 1e-9]
    # each reconnect that does not bring the axes back is a driver_retry (the open failed)
    # or a driver_error (it opened, the axes never confirmed): docs/deployment.md, section 2
    attempts = sum(1 for e in after if e["event"] in ("driver_error", "driver_retry")) - 1
    failed = any(e["event"] == "driver_failed" for e in after)
    reacted = me["exit_code"] == 3 and failed and attempts >= 1
    k_err = int(np.searchsorted(res.t, after[0]["t_s"] + 1e-6)) if after else len(res.t)
    cmd_after = res.commands[k_err:, ids.index(fault.robot)]   # what it commanded once it knew
    out = {"kind": fault.kind, "robot": fault.robot, "t_s": fault.t,
           "robot_reaction": {"exit_code": me["exit_code"], "driver_events": after,
                              "first_error_s": after[0]["t_s"] if after else None,
                              "reconnect_attempts": max(0, attempts), "retried": attempts >= 1,
                              "driver_failed_s": next((e["t_s"] for e in after if e["event"] == "driver_failed"), None),
                              "zero_commanded_after_fault": bool(
                                  len(cmd_after) == 0 or np.abs(cmd_after).max() < 1e-6),
                              "as_documented": bool(reacted)},
           "followers_of_faulted": {}}
    touched = {a for _, a, b in res.collisions} | {b for _, a, b in res.collisions}
    for r in below:
        j = ids.index(r)
        final_v = float(speed[-1, j])
        out["followers_of_faulted"][str(r)] = {
            "final_speed_m_s": round(final_v, 4), "stopped": final_v < STOPPED_V,
            "modes": robots[r]["modes"], "contact": r in touched,
            "stopped_safely": final_v < STOPPED_V and r not in touched}
    out["others_stopped_safely"] = all(v["stopped_safely"] for v in out["followers_of_faulted"].values())
    return out


def write(sc, opts, files, plans, events, wall: float, seed: int, warnings: list, conversions: list) -> dict:
    """metrics.json, scenario.yaml, timeseries.csv, overview.png, run.gif; prints the summary."""
    import yaml  # noqa: PLC0415

    from formation import plot  # noqa: PLC0415
    from formation.sim.metrics import run_metrics  # noqa: PLC0415

    truth_path = files.out / "truth.npz"
    if not truth_path.is_file():
        raise RuntimeError(f"{truth_path}: the world wrote no truth")
    truth = dict(np.load(truth_path))
    logs = {p.id: read_log(p.log) for p in plans}
    robots = {p.id: robot_summary(p.id, *logs[p.id], events["exit"].get(p.id)) for p in plans}
    res = build_result(sc, truth, logs, wall, seed)
    m = run_metrics(res)
    done = next((e for e in events["world"] if e.get("event") == "done"), {})
    sim_s = float(res.t[-1] + sc.period)
    m["sil"] = {
        "world": "mujoco" if sc.world is not None else "kinematic",
        "clock": "ros (rt/clock, lockstep)", "rate_limit": opts.rate or None,
        "sim_time_s": round(sim_s, 3), "wall_time_s": round(wall, 3),
        "world_loop_wall_s": round(done.get("wall", 0.0), 3),
        "real_time_factor": round(sim_s / done["wall"], 3) if done.get("wall") else None,
        "world_render_s": round(done.get("render_s", 0.0), 3),
        "world_publish_s": round(done.get("publish_s", 0.0), 3),
        "world_lockstep_wait_s": round(done.get("lockstep_wait_s", 0.0), 3),
        "world_lockstep_wait_ms": done.get("lockstep_wait_ms"),
        "late_periods": [{"k": e["k"], "robots": e["robots"]} for e in events["world"] if e.get("event") == "late"],
        "first_commands_lost": done.get("first_commands_lost", []),
        "odrives": done.get("odrives"), "robots": [robots[p.id] for p in plans],
        "config_conversions": conversions, "warnings": warnings,
    }
    m["team"]["real_time_factor"] = m["sil"]["real_time_factor"]
    for f in opts.faults:
        m["sil"].setdefault("faults", []).append(fault_report(sc, f, res, robots))
    (files.out / "metrics.json").write_text(json.dumps(m, indent=2) + "\n")
    (files.out / "scenario.yaml").write_text(yaml.safe_dump(sc.source, sort_keys=False))
    written = ["metrics.json", "scenario.yaml", plot.write_csv(res, files.out / "timeseries.csv").name]
    if not getattr(opts, "no_plots", False):
        written.append(plot.overview(res, files.out / "overview.png").name)
        if sc.output.gif and not getattr(opts, "no_gif", False):
            written.append(plot.animation(res, files.out / "run.gif", sc.output.gif_fps, sc.output.gif_max_frames).name)
    print_summary(m)
    print(f"wrote {', '.join(written)}, configs/ and robots/ (each robot's JSON log) to {files.out}")
    return m


def _mm(x):
    return "-" if x is None else f"{1e3 * x:.1f} mm"


def print_summary(m: dict) -> None:
    s = m["sil"]
    rtf = s["real_time_factor"]
    print(f"SIL {m['scenario']}: {len(s['robots'])} formation-robot processes, {s['world']} world, "
          f"{s['sim_time_s']:.1f} s simulated in {s['world_loop_wall_s']:.1f} s "
          f"({'-' if rtf is None else f'{rtf:.2f}'} x real time)")
    for f in m["followers"]:
        print(f"  follower {f['id']} -> {f['leader']}: last-half RMS e_l {_mm(f['last_half_rms_e_l_m'])}, "
              f"settled {f['settle_time_s'] if f['settle_time_s'] is not None else 'no'}, "
              f"min distance {f['min_distance_m']} m, contacts {f['collisions']}")
    for r in s["robots"]:
        st = r["stage_ms"].get("total", {})
        print(f"  robot {r['id']}: exit {r['exit_code']} ({r['end']}), {r['periods']} periods, "
              f"loop {st.get('mean_ms', '-')} ms mean / {st.get('p95_ms', '-')} ms p95, final mode {r['final_mode']}")
    for w in s["warnings"]:
        print(f"  warning: {w}")
    for f in s.get("faults", []):
        rr = f["robot_reaction"]
        print(f"  fault {f['kind']} on robot {f['robot']} at {f['t_s']} s: driver error at {rr['first_error_s']} s, "
              f"{rr['reconnect_attempts']} reconnects, driver_failed at {rr['driver_failed_s']} s, "
              f"exit {rr['exit_code']}, zero after the fault "
              f"{'yes' if rr['zero_commanded_after_fault'] else 'no'}: "
              f"{'as docs/deployment.md says' if rr['as_documented'] else 'NOT as documented'}")
        for rid, o in f["followers_of_faulted"].items():
            print(f"    robot {rid} (follows it): final speed {o['final_speed_m_s']} m/s, "
                  f"{'stopped safely' if o['stopped_safely'] else 'did NOT stop safely'}")
