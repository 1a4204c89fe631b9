"""The 3D scene of a run as foxglove_msgs/msg/SceneUpdate on /scene.

Each update (every SCENE_PERIOD_S of run time) carries:
- per robot, entity ``<ns>`` in frame ``<ns>/base_link``, frame-locked so it moves with
  /tf: a cylinder of the robot's size, an arrow along its x axis and its ID as text;
- per follower, entity ``slot/<ns>`` in its leader's ``<leader>/base_link``: a flat disc
  where the slot is and a line from the leader to it;
- per robot, entity ``trail/<ns>/<k>`` in ``world``: the path driven since the previous
  update. Entities live until replaced, so the trail segments add up to the whole path
  and each update stays small.
"""

from __future__ import annotations

import numpy as np

from formation.record import types
from formation.record.channels import Series, ns_of

#: [s] of run time between two scene updates.
SCENE_PERIOD_S = 1.0
#: [m] height drawn for a robot's body (the mark's cylinder sits on it).
ROBOT_HEIGHT_M = 0.25
#: matplotlib's tab10, the colours of formation simulate's plots, as RGB in [0, 1].
PALETTE = [(0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16), (0.58, 0.4, 0.74),
           (0.55, 0.34, 0.29), (0.89, 0.47, 0.76), (0.5, 0.5, 0.5), (0.74, 0.74, 0.13), (0.09, 0.75, 0.81)]


class _Msgs:
    """The foxglove_msgs and geometry_msgs classes, looked up once."""

    def __init__(self):
        m = types.msg
        self.Time, self.Duration = m("builtin_interfaces/msg/Time"), m("builtin_interfaces/msg/Duration")
        self.Pose, self.Point = m("geometry_msgs/msg/Pose"), m("geometry_msgs/msg/Point")
        self.Quat, self.Vec = m("geometry_msgs/msg/Quaternion"), m("geometry_msgs/msg/Vector3")
        self.Color = m("foxglove_msgs/msg/Color")
        self.Entity, self.Update = m("foxglove_msgs/msg/SceneEntity"), m("foxglove_msgs/msg/SceneUpdate")
        self.Deletion = m("foxglove_msgs/msg/SceneEntityDeletion")
        self.Cyl, self.Arrow = m("foxglove_msgs/msg/CylinderPrimitive"), m("foxglove_msgs/msg/ArrowPrimitive")
        self.Text, self.Line = m("foxglove_msgs/msg/TextPrimitive"), m("foxglove_msgs/msg/LinePrimitive")

    def pose(self, x=0.0, y=0.0, z=0.0, yaw=0.0):
        return self.Pose(position=self.Point(x=float(x), y=float(y), z=float(z)),
                         orientation=self.Quat(x=0.0, y=0.0, z=float(np.sin(yaw / 2)), w=float(np.cos(yaw / 2))))

    def colour(self, k, a=1.0):
        r, g, b = PALETTE[k % len(PALETTE)]
        return self.Color(r=r, g=g, b=b, a=a)

    def time(self, t_ns):
        return self.Time(sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))

    def entity(self, t_ns, frame, eid, locked, **prims):
        kinds = ("metadata", "arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")
        return self.Entity(timestamp=self.time(t_ns), frame_id=frame, id=eid,
                           lifetime=self.Duration(sec=0, nanosec=0), frame_locked=locked,
                           **{k: prims.get(k, []) for k in kinds})


def robot_entity(m: _Msgs, t_ns, ns, label, k, radius):
    body = m.Cyl(pose=m.pose(z=ROBOT_HEIGHT_M / 2), size=m.Vec(x=2 * radius, y=2 * radius, z=ROBOT_HEIGHT_M),
                 bottom_scale=1.0, top_scale=1.0, color=m.colour(k, 0.8))
    arrow = m.Arrow(pose=m.pose(z=ROBOT_HEIGHT_M + 0.01), shaft_length=radius, shaft_diameter=0.03,
                    head_length=0.08, head_diameter=0.08, color=m.colour(k))
    text = m.Text(pose=m.pose(z=ROBOT_HEIGHT_M + 0.2), billboard=True, font_size=0.18, scale_invariant=False,
                  color=m.Color(r=1.0, g=1.0, b=1.0, a=1.0), text=label)
    return m.entity(t_ns, f"{ns}/base_link", ns, True, cylinders=[body], arrows=[arrow], texts=[text])


def slot_entity(m: _Msgs, t_ns, ns, leader_ns, k, slot, radius):
    x, y = slot[0] * np.cos(slot[1]), slot[0] * np.sin(slot[1])
    disc = m.Cyl(pose=m.pose(x=x, y=y, z=0.005), size=m.Vec(x=2 * radius, y=2 * radius, z=0.01),
                 bottom_scale=1.0, top_scale=1.0, color=m.colour(k, 0.35))
    line = m.Line(type=0, pose=m.pose(), thickness=0.01, scale_invariant=False,
                  points=[m.Point(x=0.0, y=0.0, z=0.01), m.Point(x=float(x), y=float(y), z=0.01)],
                  color=m.colour(k, 0.5), colors=[], indices=np.zeros(0, np.uint32))
    return m.entity(t_ns, f"{leader_ns}/base_link", f"slot/{ns}", True, cylinders=[disc], lines=[line])


def trail_entity(m: _Msgs, t_ns, ns, seg, k, xy):
    pts = [m.Point(x=float(a), y=float(b), z=0.01) for a, b in xy]
    line = m.Line(type=0, pose=m.pose(), thickness=0.02, scale_invariant=False, points=pts,
                  color=m.colour(k, 0.9), colors=[], indices=np.zeros(0, np.uint32))
    return m.entity(t_ns, "world", f"trail/{ns}/{seg}", False, lines=[line])


def scene_series(t_s, ids, poses, leader_of, desired, follower_ids, radius, names=None,
                 period_s: float = SCENE_PERIOD_S) -> Series:
    """SceneUpdates for a run: t_s (T,), ids (N,), poses (T, N, 3) in world, leader_of
    (T, F) indices into ids, desired (T, F, 2) slots [l, phi], follower_ids (F,).
    ``names`` maps a robot ID to its namespace (default robot<ID>)."""
    m = _Msgs()
    ids = [int(i) for i in ids]
    name = (lambda r: names[r]) if names else ns_of
    t_s = np.asarray(t_s, dtype=float)
    every = max(1, int(round(period_s / max(t_s[1] - t_s[0], 1e-9)))) if len(t_s) > 1 else 1
    ticks = list(range(0, len(t_s), every))
    if ticks and ticks[-1] != len(t_s) - 1:
        ticks.append(len(t_s) - 1)
    typename = "foxglove_msgs/msg/SceneUpdate"
    stamps, payloads = [], []
    prev = 0
    for seg, k in enumerate(ticks):
        t_ns = int(round(t_s[k] * 1e9))
        ents = [robot_entity(m, t_ns, name(r), f"R{r}", i, radius) for i, r in enumerate(ids)]
        for j, f in enumerate(follower_ids):
            li = int(leader_of[k, j])
            ents.append(slot_entity(m, t_ns, name(int(f)), name(ids[li]), ids.index(int(f)), desired[k, j], radius))
        if k > prev:
            ents += [trail_entity(m, t_ns, name(r), seg, i, poses[prev:k + 1, i, :2]) for i, r in enumerate(ids)]
        dels = [m.Deletion(timestamp=m.time(t_ns), type=1, id="")] if seg == 0 else []
        payloads.append(types.serialize(m.Update(deletions=dels, entities=ents), typename))
        stamps.append(t_ns)
        prev = k
    return Series("/scene", typename, np.asarray(stamps, dtype=np.int64), payloads)


def log_scene(t_s, ns, odom, leader_rel, radius: float | None = None, period_s: float = SCENE_PERIOD_S) -> Series:
    """SceneUpdates for one robot's log: the robot, its path in ``<ns>/odom`` (odom (T, 3))
    and, where it had one, its estimate of the leader (leader_rel (T, 3) in its frame,
    NaN rows when none) as entity ``leader/<ns>``, deleted while there is none."""
    from formation.sim.world import ROBOT_RADIUS_M  # noqa: PLC0415

    radius = ROBOT_RADIUS_M if radius is None else radius
    m = _Msgs()
    t_s = np.asarray(t_s, dtype=float)
    typename = "foxglove_msgs/msg/SceneUpdate"
    stamps, payloads, prev, last_t = [], [], 0, -np.inf
    for k in range(len(t_s)):
        if t_s[k] - last_t < period_s - 1e-9 and k != len(t_s) - 1:
            continue
        last_t = t_s[k]
        t_ns = int(round(t_s[k] * 1e9))
        ents = [robot_entity(m, t_ns, ns, ns, 0, radius)]
        dels = [m.Deletion(timestamp=m.time(t_ns), type=1, id="")] if not stamps else []
        if np.isfinite(leader_rel[k]).all():
            x, y, th = leader_rel[k]
            body = m.Cyl(pose=m.pose(x, y, ROBOT_HEIGHT_M / 2, th),
                         size=m.Vec(x=2 * radius, y=2 * radius, z=ROBOT_HEIGHT_M),
                         bottom_scale=1.0, top_scale=1.0, color=m.colour(1, 0.5))
            text = m.Text(pose=m.pose(x, y, ROBOT_HEIGHT_M + 0.2), billboard=True, font_size=0.15,
                          scale_invariant=False, color=m.Color(r=1.0, g=1.0, b=1.0, a=1.0), text="leader (estimate)")
            ents.append(m.entity(t_ns, f"{ns}/base_link", f"leader/{ns}", True, cylinders=[body], texts=[text]))
        elif stamps:
            dels.append(m.Deletion(timestamp=m.time(t_ns), type=0, id=f"leader/{ns}"))
        if k > prev:
            trail = trail_entity(m, t_ns, ns, len(stamps), 0, odom[prev:k + 1, :2])
            trail.frame_id = f"{ns}/odom"
            ents.append(trail)
        payloads.append(types.serialize(m.Update(deletions=dels, entities=ents), typename))
        stamps.append(t_ns)
        prev = k
    return Series("/scene", typename, np.asarray(stamps, dtype=np.int64), payloads)
