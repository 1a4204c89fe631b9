"""The channels of a recording and the messages on them, built a whole series at a time.

Topic names are those ROS 2 sees (``<ns>`` = the robot's namespace, robot<ID> by
default), the same for ``formation simulate --mcap``, ``formation log convert`` and the
robot's own recorder, so that one Foxglove layout opens all of them:

| topic | type | what |
|---|---|---|
| /<ns>/formation/velocity | geometry_msgs/msg/TwistStamped | the velocity the robot shared, when it sent it |
| /<ns>/formation/command | geometry_msgs/msg/TwistStamped | the body velocity commanded each period |
| /<ns>/formation/plan | formation_msgs/msg/Plan | the plan the robot shared, when it sent it |
| /<ns>/odom | nav_msgs/msg/Odometry | odometry, frame <ns>/odom, child <ns>/base_link |
| /<ns>/formation/leader_pose | geometry_msgs/msg/PoseStamped | the leader estimate in <ns>/base_link |
| /<ns>/formation/detection | formation_msgs/msg/Detection | one message per mark read |
| /<ns>/formation/error | formation_msgs/msg/FormationError | e_l, e_phi against the slot |
| /<ns>/formation/state | formation_msgs/msg/SafetyState | on change and every second |
| /<ns>/truth/pose | geometry_msgs/msg/PoseStamped | simulator only: the true pose in world |
| /tf | tf2_msgs/msg/TFMessage | world -> <ns>/base_link (simulator: from the truth) |
| /tf_static | tf2_msgs/msg/TFMessage | <ns>/base_link -> <ns>/camera_<i> |
| /scene | foxglove_msgs/msg/SceneUpdate | robots, IDs, slots, trajectories |
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from formation.record.cdr import BatchEncoder, stamp_fields

#: Seconds between two SafetyState messages when the state does not change (the robot
#: republishes it as often: communication.republish_interval_s).
STATE_REPUBLISH_S = 1.0


@dataclass
class Series:
    """Messages of one channel: log time = publish time = header stamp [ns]."""

    topic: str
    typename: str
    stamps: np.ndarray   #: (n,) int64 [ns]
    payloads: list       #: n CDR byte strings

    def __len__(self) -> int:
        return len(self.payloads)


def ns_of(robot_id: int) -> str:
    """The robot's namespace when its config does not name one."""
    return f"robot{int(robot_id)}"


def to_ns(t_s) -> np.ndarray:
    return np.round(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64)


def _encode(typename, t_ns, strings, values, header="header.stamp", lengths=None) -> list:
    enc = BatchEncoder(typename, strings, lengths)
    vals = dict(stamp_fields(header, t_ns)) if header else {}
    vals.update(values)
    return enc.encode(len(t_ns), vals)


def _quat(prefix, theta):
    theta = np.asarray(theta, dtype=float)
    return {f"{prefix}.z": np.sin(theta / 2), f"{prefix}.w": np.cos(theta / 2)}


def pose_stamped(topic, frame, t_ns, xyt) -> Series:
    xyt = np.asarray(xyt, dtype=float).reshape(-1, 3)
    vals = {"pose.position.x": xyt[:, 0], "pose.position.y": xyt[:, 1], **_quat("pose.orientation", xyt[:, 2])}
    typename = "geometry_msgs/msg/PoseStamped"
    return Series(topic, typename, t_ns, _encode(typename, t_ns, {"header.frame_id": frame}, vals))


def twist_stamped(topic, frame, t_ns, vw) -> Series:
    vw = np.asarray(vw, dtype=float).reshape(-1, 2)
    typename = "geometry_msgs/msg/TwistStamped"
    vals = {"twist.linear.x": vw[:, 0], "twist.angular.z": vw[:, 1]}
    return Series(topic, typename, t_ns, _encode(typename, t_ns, {"header.frame_id": frame}, vals))


def odometry(topic, ns, t_ns, xyt, vw) -> Series:
    xyt = np.asarray(xyt, dtype=float).reshape(-1, 3)
    vw = np.asarray(vw, dtype=float).reshape(-1, 2)
    typename = "nav_msgs/msg/Odometry"
    vals = {"pose.pose.position.x": xyt[:, 0], "pose.pose.position.y": xyt[:, 1],
            **_quat("pose.pose.orientation", xyt[:, 2]),
            "twist.twist.linear.x": vw[:, 0], "twist.twist.angular.z": vw[:, 1]}
    strings = {"header.frame_id": f"{ns}/odom", "child_frame_id": f"{ns}/base_link"}
    return Series(topic, typename, t_ns, _encode(typename, t_ns, strings, vals))


def formation_error(topic, frame, leader_ns, t_ns, desired, measured, errors) -> Series:
    """desired, measured (n, 2) [l, phi]; errors (n, 2) [e_l, e_phi]. ``leader_ns`` may be
    one name or one per message (a follower that changes leader)."""
    typename = "formation_msgs/msg/FormationError"
    d, m, e = (np.asarray(a, dtype=float).reshape(-1, 2) for a in (desired, measured, errors))
    vals = {"l_desired": d[:, 0], "phi_desired": d[:, 1], "l": m[:, 0], "phi": m[:, 1],
            "e_l": e[:, 0], "e_phi": e[:, 1]}
    leaders = np.broadcast_to(np.asarray(leader_ns, dtype=object), (len(t_ns),))
    frames = np.broadcast_to(np.asarray(frame, dtype=object), (len(t_ns),))
    return grouped(topic, typename, t_ns, {"leader": leaders, "header.frame_id": frames}, vals)


def detection(topic, ns, t_ns, camera, rows) -> Series:
    """rows (n, 5): id, distance, bearing, azimuth, quality; camera (n,) index."""
    typename = "formation_msgs/msg/Detection"
    rows = np.asarray(rows, dtype=float).reshape(-1, 5)
    camera = np.asarray(camera, dtype=np.int64)
    frames = np.array([f"{ns}/camera_{c}" for c in range(int(camera.max(initial=0)) + 1)], dtype=object)[camera]
    vals = {"camera": camera, "id": rows[:, 0].astype(np.int64), "distance": rows[:, 1], "bearing": rows[:, 2],
            "azimuth": rows[:, 3], "quality": rows[:, 4]}
    return grouped(topic, typename, t_ns, {"header.frame_id": frames}, vals)


def safety_state(topic, ns, t_ns, mode, reason, motors) -> Series:
    typename = "formation_msgs/msg/SafetyState"
    n = len(t_ns)
    strings = {"header.frame_id": np.full(n, f"{ns}/base_link", dtype=object),
               "mode": np.asarray(mode, dtype=object), "reason": np.asarray(reason, dtype=object)}
    return grouped(topic, typename, t_ns, strings, {"motors_enabled": np.asarray(motors, dtype=np.uint8)})


def plan(topic, frame, t_ns, rows) -> Series:
    """rows (n, 12) as formation.sim.comms.PlanRow (the lag column is not sent)."""
    from formation.sim.comms import PlanRow as R  # noqa: PLC0415

    rows = np.asarray(rows, dtype=float).reshape(-1, R.COLUMNS)
    typename = "formation_msgs/msg/Plan"
    vals = {"v": rows[:, R.V], "omega": rows[:, R.OMEGA], "accel": rows[:, R.ACCEL], "alpha": rows[:, R.ALPHA],
            "v_lo": rows[:, R.V_LO], "v_hi": rows[:, R.V_HI], "omega_lo": rows[:, R.OMEGA_LO],
            "omega_hi": rows[:, R.OMEGA_HI], "period": rows[:, R.PERIOD],
            "steps": rows[:, R.STEPS].astype(np.int64), "hold": rows[:, R.HOLD].astype(np.int64)}
    return Series(topic, typename, t_ns, _encode(typename, t_ns, {"header.frame_id": frame}, vals))


def transforms(topic, t_ns, parents, children, xyt) -> Series:
    """One TFMessage per time with len(children) transforms; xyt (n, K, 3)."""
    typename = "tf2_msgs/msg/TFMessage"
    xyt = np.asarray(xyt, dtype=float).reshape(len(t_ns), len(children), 3)
    strings, vals = {}, {}
    for i, (p, c) in enumerate(zip(parents, children)):
        pre = f"transforms.{i}"
        strings[f"{pre}.header.frame_id"] = p
        strings[f"{pre}.child_frame_id"] = c
        vals.update(stamp_fields(f"{pre}.header.stamp", t_ns))
        vals[f"{pre}.transform.translation.x"] = xyt[:, i, 0]
        vals[f"{pre}.transform.translation.y"] = xyt[:, i, 1]
        vals.update(_quat(f"{pre}.transform.rotation", xyt[:, i, 2]))
    payloads = _encode(typename, t_ns, strings, vals, header=None, lengths={"transforms": len(children)})
    return Series(topic, typename, t_ns, payloads)


def grouped(topic, typename, t_ns, strings: dict, values: dict) -> Series:
    """Messages whose strings vary: encoded in groups of equal strings, back in time order."""
    t_ns = np.asarray(t_ns, dtype=np.int64)
    n = len(t_ns)
    payloads = np.empty(n, dtype=object)
    keys = list(strings)
    uniq, codes = zip(*(np.unique(np.asarray(strings[k], dtype=str), return_inverse=True) for k in keys)) \
        if n else ((), ())
    combo = np.ravel_multi_index([c.ravel() for c in codes], [len(u) for u in uniq]) if n else np.zeros(0, int)
    for c in np.unique(combo):
        idx = np.nonzero(combo == c)[0]
        which = np.unravel_index(c, [len(u) for u in uniq])
        vals = {k: (np.asarray(v)[idx] if np.ndim(v) else v) for k, v in values.items()}
        fixed = {k: str(u[w]) for k, u, w in zip(keys, uniq, which)}
        enc = _encode(typename, t_ns[idx], fixed, vals)
        payloads[idx] = np.array(enc, dtype=object)
    return Series(topic, typename, t_ns, list(payloads))


def state_changes(t_s, modes, republish_s: float = STATE_REPUBLISH_S) -> np.ndarray:
    """Indices at which a SafetyState is published: a change of mode, and every
    ``republish_s`` while it stays the same (as the robot does)."""
    keep, last_t, last_m = [], -np.inf, None
    for i, (t, m) in enumerate(zip(t_s, modes)):
        if m != last_m or t - last_t >= republish_s - 1e-9:
            keep.append(i)
            last_t, last_m = t, m
    return np.asarray(keep, dtype=np.int64)
