"""The channels of a simulated run (formation.record.channels) from its Result and the
per-tick Capture. Stamps are the run's time from 0, in ns; a tick's messages carry the
tick's time t_k = k * period.

What the simulator knows that a robot does not, it records too: /<ns>/truth/pose. What a
robot has that the simulator does not model, it leaves out: cmd_vel (the leader follows
its script) and camera images. Odometry is exact in the simulator: /<ns>/odom is the true
pose relative to where the robot started."""

from __future__ import annotations

import numpy as np

from formation.record import channels as ch
from formation.record.scene import scene_series
from formation.sim import geometry as geo
from formation.sim.comms import has_plan

#: Simulated SafetyState per controller status (formation.sim.run.Result.status).
STATUS_MODE = {0: ("ok", ""), 1: ("ok", "controller input invalid"),
               2: ("leader_lost", "leader not seen: braking")}


def run_series(res, cap) -> list[ch.Series]:
    """Every channel of the run, one Series each."""
    from formation.sim.world import ROBOT_RADIUS_M  # noqa: PLC0415

    ids = [int(i) for i in res.ids]
    names = [ch.ns_of(r) for r in ids]
    t_ns = ch.to_ns(res.t)
    out = []
    for i, ns in enumerate(names):
        out += _robot_series(res, i, ns, t_ns)
    out += _follower_series(res, cap, names, t_ns)
    out += _detection_series(res, cap, names, t_ns)
    out += _sent_series(res, cap, names, t_ns)
    out.append(ch.transforms("/tf", t_ns, ["world"] * len(ids), [f"{n}/base_link" for n in names], res.poses))
    out.append(ch.transforms("/tf_static", t_ns[:1], [f"{n}/base_link" for n in names],
                             [f"{n}/camera_0" for n in names], np.zeros((1, len(ids), 3))))
    out.append(scene_series(res.t, ids, res.poses, res.leader_of, res.desired, res.follower_ids, ROBOT_RADIUS_M))
    return out


def _robot_series(res, i, ns, t_ns):
    start = res.poses[0, i]
    odom = geo.relative(np.broadcast_to(start, res.poses[:, i].shape), res.poses[:, i])
    return [ch.pose_stamped(f"/{ns}/truth/pose", "world", t_ns, res.poses[:, i]),
            ch.twist_stamped(f"/{ns}/formation/command", f"{ns}/base_link", t_ns, res.commands[:, i]),
            ch.odometry(f"/{ns}/odom", ns, t_ns, odom, res.twists[:, i])]


def _follower_series(res, cap, names, t_ns):
    out = []
    est = np.stack(cap.estimate) if cap.estimate else np.zeros((0, len(res.follower_ids), 3))
    valid = np.stack(cap.estimate_valid) if cap.estimate_valid else np.zeros((0, len(res.follower_ids)), bool)
    for j, f in enumerate(res.follower_ids):
        ns = ch.ns_of(int(f))
        leaders = np.array([names[li] for li in res.leader_of[:, j]], dtype=object)
        out.append(ch.formation_error(f"/{ns}/formation/error", np.array([f"{n}/base_link" for n in leaders], object),
                                      leaders, t_ns, res.desired[:, j], res.measured[:, j], res.errors[:, j]))
        k = np.nonzero(valid[:, j])[0]
        out.append(ch.pose_stamped(f"/{ns}/formation/leader_pose", f"{ns}/base_link", t_ns[k], est[k, j]))
        modes = [STATUS_MODE.get(int(s), ("ok", "")) for s in res.status[:, j]]
        keep = ch.state_changes(res.t, modes)
        out.append(ch.safety_state(f"/{ns}/formation/state", ns, t_ns[keep], [modes[q][0] for q in keep],
                                   [modes[q][1] for q in keep], np.ones(len(keep), bool)))
    keep = ch.state_changes(res.t, [("ok", "")] * len(res.t))   # the leader follows its script
    out.append(ch.safety_state(f"/{names[0]}/formation/state", names[0], t_ns[keep], ["ok"] * len(keep),
                               [""] * len(keep), np.ones(len(keep), bool)))
    return out


def _detection_series(res, cap, names, t_ns):
    tick, rows = cap.detections()
    out = []
    order = np.argsort(rows[:, 0], kind="stable")      # by observer, in time order within each
    bounds = np.searchsorted(rows[order, 0], np.arange(len(names) + 1))
    for i, ns in enumerate(names):
        w = order[bounds[i]:bounds[i + 1]]
        if len(w):   # the simulated robots have one camera at their centre, quality 1
            r = np.column_stack([rows[w, 1:5], np.ones(len(w))])
            out.append(ch.detection(f"/{ns}/formation/detection", ns, t_ns[tick[w]], np.zeros(len(w), np.int64), r))
    return out


def _sent_series(res, cap, names, t_ns):
    tick, who, plans = cap.sends()
    out = []
    for i, ns in enumerate(names):
        w = np.nonzero(who == i)[0]
        if not len(w):
            continue
        out.append(ch.twist_stamped(f"/{ns}/formation/velocity", f"{ns}/base_link", t_ns[tick[w]],
                                    res.commands[tick[w], i]))
        p = w[has_plan(plans[w])]
        if len(p):
            out.append(ch.plan(f"/{ns}/formation/plan", f"{ns}/base_link", t_ns[tick[p]], plans[p]))
    return out
