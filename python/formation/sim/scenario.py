"""Scenarios: a YAML file (or a built-in name) in, a validated :class:`Scenario` out.

Every key and unit is in docs/simulator.md. Any mistake in a file raises
:class:`~formation.errors.UserError` with one line naming the file, the key and the
problem, e.g. ``my.yaml: formation[1].phi_deg: expected a number, got 'abc'``.
"""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import yaml

from formation.errors import UserError
from formation.user_yaml import load_yaml, read_user_text
from formation.sim.comms import CommsConfig
from formation.sim.controllers import parse_spec
from formation.sim.sensors import MarkSensorConfig
from formation.sim.world import ActuatorLimits
from formation.sim.agents import TrackerConfig

_MISSING = object()

#: Robot IDs fit the int32 arrays of a run (10^30 overflowed numpy).
MAX_ROBOT_ID = 2**31 - 1
#: With ``sensor: {model: vision}`` robots are told apart by their marks: the mark's 8
#: data bits (formation_cpp.MarkSpec.max_id), as the robot's robot.id.
MAX_MARK_ID = 255
#: Most robots in one scenario: bench/bench_sim_scale.py's 1000-robot grid runs at about
#: real time on 2 cores, so 10,000 is hours; more is a typo (n: 1000000).
MAX_TEAM = 10_000
#: Most GIF frames: matplotlib takes about a second per hundred.
MAX_PLOT_ITEMS = 1000
#: Bound of any number without bounds of its own: no length, time or gain of a scenario
#: comes near it, and beyond it float arithmetic (and int64 arrays) stop being exact.
MAX_MAGNITUDE = 1e9


#: Every key a scenario file may hold, by section (a list's items as ``[]``; a switch's
#: ``formation`` is the top-level one). The loader checks each mapping against this one
#: table before reading it, and its "known here" lists come from it, so a valid key is
#: never missing from a message; docs/simulator.md, "Scenario files", lists the same keys
#: (tests/python/test_sim_scenarios.py compares them).
SCHEMA = {
    "": ("name", "description", "duration_s", "period_s", "substeps", "seed", "controller", "limits",
         "leader", "formation", "switches", "initial", "sensor", "comms", "tracker", "avoidance", "output", "world"),
    "limits": ("v_min_m_s", "v_max_m_s", "omega_max_rad_s", "a_max_m_s2", "alpha_max_rad_s2"),
    "leader": ("id", "path", "accel_m_s2", "alpha_deg_s2"),
    "leader.path[]": ("type", "speed_m_s", "duration_s", "distance_m", "radius_m", "angle_deg", "turns",
                      "omega_deg_s", "omega_amp_deg_s", "period_s"),
    "formation": ("shape", "ids", "n", "spacing_m", "angle_deg", "cols"),
    "formation[]": ("follower", "leader", "l_m", "phi_deg"),
    "switches[]": ("time_s", "formation"),
    "initial": ("poses", "random", "in_formation"),
    "initial.poses[]": ("id", "x_m", "y_m", "theta_deg"),
    "initial.random": ("x_m", "y_m", "theta_deg", "min_separation_m"),
    "initial.in_formation": ("offset_m",),
    # the noise model's keys, then those of model: vision (docs/simulator.md)
    "sensor": ("model", "sigma_distance_rel", "sigma_bearing_deg", "sigma_azimuth_deg", "max_range_m",
               "min_range_m", "fov_deg", "cameras", "occlusion", "occluders_nearest", "dropout_prob",
               "outlier_prob", "camera_height_m", "min_azimuth_margin", "supersample"),
    "sensor.cameras[]": ("yaw_deg", "fov_deg", "x_m", "y_m", "camera_info"),
    "comms": ("mode", "threshold_v_m_s", "threshold_omega_deg_s", "heartbeat_s", "period_s", "latency_s",
              "jitter_s", "loss_prob", "share_plan", "reliable", "repair_s"),
    "tracker": ("gain_position", "gain_heading", "gate_m", "gate_heading_deg", "reacquire_after",
                "lost_after_s"),
    "avoidance": ("enabled", "safe_distance_m", "horizon_s", "weight"),
    "output": ("gif", "gif_fps", "gif_max_frames", "outline_every_s"),
    # world: kinematic (default) or mujoco (formation/sim/mujoco/config.py reads these)
    "world": ("model", "timestep_s", "seed", "room_margin_m", "clutter", "posters", "image_noise",
              "msaa_samples", "camera_info", "drive"),
    "world.drive": ("wheel_radius_m", "wheel_separation_m", "wheel_width_m", "wheel_mass_kg", "chassis_mass_kg",
                    "chassis_height_m", "wheel_torque_max_nm", "velocity_gain_nms", "wheel_friction",
                    "caster_radius_m"),
}


def schema_section(path: str) -> str:
    """The SCHEMA section of a reader's path: ``leader.path[3]`` -> ``leader.path[]``,
    ``switches[0].formation[1]`` -> ``formation[]``."""
    sec = re.sub(r"\[\d+\]", "[]", path)
    return sec[len("switches[]."):] if sec.startswith("switches[].") else sec


def _where(path: str) -> str:
    return path or "top level"


class Reader:
    """Typed access to one YAML mapping that names ``file: key.path`` in every error and
    rejects unknown keys (a typo must not silently fall back to a default): a key that is
    not in its SCHEMA section fails at once, before a required key it was meant to be is
    reported missing."""

    def __init__(self, data, file: str, path: str = ""):
        self.file, self.path = file, path
        if not isinstance(data, dict):
            self.fail(f"expected a mapping, got {_show(data)}")
        self.data = data
        self.used: set[str] = set()
        self.known = SCHEMA.get(schema_section(path))
        if self.known is not None:
            for k in data:
                if k not in self.known:
                    self.unknown(k)

    def unknown(self, k):
        """UserError: ``unknown key 'speed_ms' in f.yaml: leader.path[0]; did you mean
        'speed_m_s'? (known here: ...)``."""
        known = self.known if self.known is not None else sorted(self.used)
        near = difflib.get_close_matches(str(k), [str(x) for x in known], n=1, cutoff=0.6)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        raise UserError(f"unknown key {str(k)!r} in {self.file}: {_where(self.path)}{hint} "
                        f"(known here: {', '.join(known) or 'none'})")

    def key(self, k) -> str:
        return f"{self.path}.{k}" if self.path else str(k)

    def fail(self, msg: str, key=None):
        where = self.key(key) if key is not None else (self.path or "(top level)")
        raise UserError(f"{self.file}: {where}: {msg}")

    def has(self, k) -> bool:
        return k in self.data

    def raw(self, k, default=_MISSING):
        self.used.add(k)
        if k not in self.data or self.data[k] is None and default is not _MISSING:
            if default is _MISSING:
                self.fail("missing (required)", k)
            return default
        return self.data[k]

    def num(self, k, default=_MISSING, lo=None, hi=None, lo_open=False, integer=False):
        v = self.raw(k, default)
        if v is default and default is not _MISSING:
            return v
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(f"expected {'an integer' if integer else 'a number'}, got {_show(v)}", k)
        if not math.isfinite(v):
            self.fail(f"expected a finite number, got {v}", k)
        if integer and int(v) != v:
            self.fail(f"expected an integer, got {v}", k)
        if abs(v) > MAX_MAGNITUDE and (hi is None or lo is None):
            self.fail(f"{_short(v)} is out of range (at most {MAX_MAGNITUDE:g} in size)", k)
        if lo is not None and (v <= lo if lo_open else v < lo):
            self.fail(f"must be {'>' if lo_open else '>='} {lo}, got {_short(v)}", k)
        if hi is not None and v > hi:
            self.fail(f"must be <= {hi}, got {_short(v)}", k)
        return int(v) if integer else float(v)

    def boolean(self, k, default=_MISSING):
        v = self.raw(k, default)
        if not isinstance(v, bool):
            self.fail(f"expected true or false, got {_show(v)}", k)
        return v

    def text(self, k, default=_MISSING, choices=None):
        v = self.raw(k, default)
        if not isinstance(v, str):
            self.fail(f"expected a string, got {_show(v)}", k)
        if choices and v not in choices:
            self.fail(f"expected one of {', '.join(choices)}, got {v!r}", k)
        return v

    def sub(self, k, default=_MISSING) -> "Reader":
        v = self.raw(k, default)
        return Reader({} if v is None else v, self.file, self.key(k))

    def items(self, k, default=_MISSING) -> list:
        v = self.raw(k, default)
        if not isinstance(v, list):
            self.fail(f"expected a list, got {_show(v)}", k)
        return v

    def range2(self, k, default=_MISSING):
        v = self.raw(k, default)
        if (not isinstance(v, (list, tuple)) or len(v) != 2 or
                not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)):
            self.fail(f"expected [low, high], got {_show(v)}", k)
        if v[0] > v[1]:
            self.fail(f"low {v[0]} is above high {v[1]}", k)
        return float(v[0]), float(v[1])

    def done(self):
        """Every key was read: one that is known but was not read does not apply with the
        others given (``radius_m`` on a ``line`` segment, ``fov_deg`` beside ``cameras``)."""
        extra = [k for k in self.data if k not in self.used]
        if extra and (self.known is None or extra[0] not in self.known):
            self.unknown(extra[0])
        if extra:
            self.fail(f"does not apply here (used here: {', '.join(sorted(self.used))})", extra[0])


def _short(v) -> str:
    """A number as a message shows it: 10^30 as 1e+30, not thirty-one digits."""
    return f"{v:.6g}" if abs(v) >= 1e15 else str(v)


def _robot_id(r: Reader, k):
    return r.num(k, integer=True, lo=0, hi=MAX_ROBOT_ID)


def _show(v) -> str:
    if isinstance(v, str):
        return repr(v)
    if isinstance(v, dict):
        return "a mapping"
    if isinstance(v, list):
        return "a list"
    return repr(v)


# --------------------------------------------------------------------------------------
# Leader paths
# --------------------------------------------------------------------------------------

@dataclass
class Segment:
    """A stretch of the leader's path: velocity (v [m/s], omega [rad/s]) for duration [s];
    ``sine`` segments modulate omega as omega_amp * sin(2 pi t / period)."""

    kind: str
    duration: float
    v: float
    omega: float = 0.0
    omega_amp: float = 0.0
    sine_period: float = 0.0


@dataclass
class LeaderPath:
    segments: list

    @property
    def duration(self) -> float:
        return sum(s.duration for s in self.segments)

    def twist_at(self, t: float) -> tuple[float, float]:
        t0 = 0.0
        for s in self.segments:
            if t < t0 + s.duration:
                tau = t - t0
                w = s.omega + (s.omega_amp * math.sin(2 * math.pi * tau / s.sine_period) if s.sine_period else 0.0)
                return s.v, w
            t0 += s.duration
        return 0.0, 0.0   # after the script: stop


def _segment(r: Reader) -> Segment:
    kind = r.text("type", choices=["line", "arc", "circle", "stop", "twist", "sine"])
    if kind == "stop":
        seg = Segment("stop", r.num("duration_s", lo=0, lo_open=True), 0.0)
    elif kind == "line":
        v = r.num("speed_m_s", lo=0, lo_open=True)
        if r.has("distance_m"):
            dur = r.num("distance_m", lo=0, lo_open=True) / v
        else:
            dur = r.num("duration_s", lo=0, lo_open=True)
        seg = Segment("line", dur, v)
    elif kind in ("arc", "circle"):
        v = r.num("speed_m_s", lo=0, lo_open=True)
        radius = r.num("radius_m")   # > 0 turns left (counter-clockwise), < 0 right
        if abs(radius) < 1e-6:
            r.fail("must not be 0 (> 0 turns left, < 0 right)", "radius_m")
        sweep = r.num("angle_deg", lo=0, lo_open=True) if kind == "arc" else 360.0 * r.num("turns", 1.0, lo=0, lo_open=True)
        dur = math.radians(sweep) * abs(radius) / v
        seg = Segment(kind, dur, v, v / radius)
    elif kind == "twist":
        seg = Segment("twist", r.num("duration_s", lo=0, lo_open=True), r.num("speed_m_s", lo=0),
                      math.radians(r.num("omega_deg_s", 0.0)))
    else:  # sine
        seg = Segment("sine", r.num("duration_s", lo=0, lo_open=True), r.num("speed_m_s", lo=0),
                      math.radians(r.num("omega_deg_s", 0.0)), math.radians(r.num("omega_amp_deg_s")),
                      r.num("period_s", lo=0, lo_open=True))
    r.done()
    return seg


# --------------------------------------------------------------------------------------
# Formations
# --------------------------------------------------------------------------------------

@dataclass
class Edge:
    follower: int
    leader: int
    l: float      #: [m]
    phi: float    #: [rad] in [0, 2 pi)


SHAPES = ("diamond", "triangle", "column", "line", "wedge", "grid")


def shape_edges(shape: str, ids: list[int], spacing: float, angle_deg: float = 30.0, cols: int = 0) -> list[Edge]:
    """Leader-follower trees of the named shapes; ids[0] leads."""
    r = math.radians
    e: list[Edge] = []
    n = len(ids)
    if shape == "diamond":        # Fig. 6: 2 and 3 behind 1, 4 behind 2 (a chain)
        e = [Edge(ids[1], ids[0], spacing, r(150)), Edge(ids[2], ids[0], spacing, r(210)),
             Edge(ids[3], ids[1], spacing, r(210))]
    elif shape == "triangle":
        e = [Edge(ids[1], ids[0], spacing, r(150)), Edge(ids[2], ids[0], spacing, r(210))]
    elif shape == "column":
        e = [Edge(ids[k], ids[k - 1], spacing, r(180)) for k in range(1, n)]
    elif shape in ("line", "wedge"):   # alternate left and right arms, each a chain
        left, right = ids[0], ids[0]
        phl, phr = (r(90), r(270)) if shape == "line" else (r(180 - angle_deg), r(180 + angle_deg))
        for k in range(1, n):
            if k % 2:
                e.append(Edge(ids[k], left, spacing, phl))
                left = ids[k]
            else:
                e.append(Edge(ids[k], right, spacing, phr))
                right = ids[k]
    elif shape == "grid":             # front row a line abreast, everyone else follows the robot ahead
        cols = cols or int(math.ceil(math.sqrt(n)))
        front = ids[:cols]
        e = shape_edges("line", front, spacing)
        for k in range(cols, n):
            e.append(Edge(ids[k], ids[k - cols], spacing, r(180)))
    return e


_SHAPE_MIN = {"diamond": 4, "triangle": 3, "column": 2, "line": 2, "wedge": 2, "grid": 2}


def _formation(value, file: str, key: str, ids_hint: list[int] | None) -> list[Edge]:
    if isinstance(value, list):
        edges = []
        for k, item in enumerate(value):
            r = Reader(item, file, f"{key}[{k}]")
            f = _robot_id(r, "follower")
            ld = _robot_id(r, "leader")
            if f == ld:
                r.fail("a robot cannot follow itself", "leader")
            edges.append(Edge(f, ld, r.num("l_m", lo=0, lo_open=True), math.radians(r.num("phi_deg")) % (2 * math.pi)))
            r.done()
        if not edges:
            raise UserError(f"{file}: {key}: the formation has no followers")
        return edges
    r = Reader(value, file, key)
    shape = r.text("shape", choices=list(SHAPES))
    if r.has("ids"):
        ids = r.items("ids")
        if not all(isinstance(i, int) and not isinstance(i, bool) and 0 <= i <= MAX_ROBOT_ID for i in ids):
            r.fail(f"expected a list of robot IDs, integers 0..{MAX_ROBOT_ID}", "ids")
        if len(ids) > MAX_TEAM:
            r.fail(f"{len(ids)} robots: at most {MAX_TEAM} in one scenario", "ids")
    elif r.has("n"):
        ids = list(range(1, r.num("n", integer=True, lo=2, hi=MAX_TEAM) + 1))
    elif ids_hint:
        ids = list(ids_hint)
    else:
        r.fail("give the robots as ids: [...] or their number as n", "ids")
    if len(ids) < _SHAPE_MIN[shape] or (shape in ("diamond", "triangle") and len(ids) != _SHAPE_MIN[shape]):
        r.fail(f"a {shape} needs {'exactly' if shape in ('diamond', 'triangle') else 'at least'} "
               f"{_SHAPE_MIN[shape]} robots, got {len(ids)}", "ids")
    if len(set(ids)) != len(ids):
        r.fail("robot IDs repeat", "ids")
    spacing = r.num("spacing_m", 1.0, lo=0, lo_open=True)
    angle = r.num("angle_deg", 30.0, lo=0, lo_open=True, hi=90)
    cols = r.num("cols", 0, integer=True, lo=0)
    r.done()
    return shape_edges(shape, ids, spacing, angle, cols)


def _check_tree(edges: list[Edge], root: int, robots: set[int], file: str, key: str):
    from collections import Counter  # noqa: PLC0415

    if len(robots) > MAX_TEAM:
        raise UserError(f"{file}: {key}: {len(robots)} robots: at most {MAX_TEAM} in one scenario")
    dup = {f for f, count in Counter(e.follower for e in edges).items() if count > 1}
    followers = {e.follower for e in edges}
    if dup:
        raise UserError(f"{file}: {key}: robot {min(dup)} has more than one leader")
    if root in followers:
        raise UserError(f"{file}: {key}: the leader robot {root} cannot follow anyone")
    parent = {e.follower: e.leader for e in edges}
    connected = {root}  # robots whose chain of leaders is known to reach the root
    for rb in sorted(robots):
        if rb not in parent and rb != root:
            raise UserError(f"{file}: {key}: robot {rb} has no leader (every robot but {root} needs one)")
        path, seen, x = [], set(), rb
        while x not in connected:  # each robot is walked once: linear in the team
            if x in seen or x not in parent:
                raise UserError(f"{file}: {key}: robot {rb} is not connected to the leader {root} "
                                "(a loop or a missing link)")
            seen.add(x)
            path.append(x)
            x = parent[x]
        connected.update(path)


# --------------------------------------------------------------------------------------
# The scenario
# --------------------------------------------------------------------------------------

@dataclass
class Switch:
    time: float          #: [s]
    edges: list


@dataclass
class Initial:
    poses: dict = field(default_factory=dict)   #: id -> (x, y, theta) [m, m, rad]
    random: dict | None = None                  #: region for the robots not in poses
    in_formation_offset: float | None = None    #: [m] start in the slots, +- this


@dataclass
class Avoidance:
    enabled: bool = False
    safe_distance: float = 0.65   #: [m] centre to centre (discs touch at 0.5)
    horizon: float = 1.0          #: [s]
    weight: float = 50.0          #: [1/m^2]


@dataclass
class OutputConfig:
    gif: bool = True
    gif_fps: float = 10.0        #: frames per second of the animation
    gif_max_frames: int = 150
    outline_every: float = 5.0   #: [s] robot outlines on the trajectory plot


@dataclass
class Scenario:
    name: str
    description: str
    file: str
    duration: float              #: [s]
    period: float                #: [s] control period
    substeps: int
    seed: int
    controller: str              #: spec, e.g. "refined" or "paper:m=1"
    limits: ActuatorLimits
    leader_id: int
    leader_path: LeaderPath
    leader_accel: float          #: [m/s^2] leader's speed profile
    leader_alpha: float          #: [rad/s^2]
    edges: list
    switches: list
    initial: Initial
    sensor: MarkSensorConfig
    comms: CommsConfig
    tracker: TrackerConfig
    avoidance: Avoidance
    output: OutputConfig
    source: dict                 #: the parsed YAML, for the record
    #: ``sensor: {model: vision}``: render each follower's cameras and read them with the
    #: real detector (formation.sim.vision); None: the noise model ``sensor`` above
    vision: object = None
    #: ``world: mujoco``: formation.sim.mujoco.MujocoConfig; None: the kinematic World
    world: object = None

    @property
    def robot_ids(self) -> list[int]:
        ids = {self.leader_id}
        for e in self.edges:
            ids |= {e.follower, e.leader}
        return sorted(ids)

    @property
    def follower_ids(self) -> list[int]:
        return [i for i in self.robot_ids if i != self.leader_id]

    def phases(self):
        """[(start [s], edges)] in time order, the first at 0."""
        return [(0.0, self.edges)] + [(s.time, s.edges) for s in self.switches]


_NOISE_KEYS = ("sigma_distance_rel", "sigma_bearing_deg", "sigma_azimuth_deg", "min_range_m", "fov_deg",
               "occlusion", "occluders_nearest", "dropout_prob", "outlier_prob")


def _camera_info(cr):
    """A camera's own ``camera_info`` (a ROS camera_info or OpenCV YAML, relative to the
    scenario file) as a formation.render.CameraModel; errors name the file and key."""
    from formation.sim.mujoco.config import camera_from_info  # noqa: PLC0415

    path = Path(cr.text("camera_info"))
    if not path.is_absolute() and not cr.file.endswith("(built-in)"):
        path = Path(cr.file).parent / path
    if not path.is_file():
        cr.fail(f"no such file: {path}", "camera_info")
    try:
        return camera_from_info(str(path))
    except UserError as exc:
        cr.fail(str(exc), "camera_info")


def _vision_config(sr):
    """``sensor: {model: vision, ...}`` -> formation.sim.vision.VisionSensorConfig."""
    from formation.sim.vision import VisionSensorConfig  # noqa: PLC0415

    for k in _NOISE_KEYS:
        if sr.has(k):
            sr.fail("belongs to the noise model: with model: vision the detector's own errors, "
                    "field of view and occlusion apply", k)
    c = VisionSensorConfig()
    if sr.has("cameras"):
        mounts, models = [], []
        for k, it in enumerate(sr.items("cameras")):
            cr = Reader(it, sr.file, f"{sr.path}.cameras[{k}]" if sr.path else f"cameras[{k}]")
            if cr.has("fov_deg"):
                cr.fail("the field of view comes from the camera model (f = 525 px: 62 deg) with model: vision",
                        "fov_deg")
            mounts.append((cr.num("x_m", 0.0), cr.num("y_m", 0.0), math.radians(cr.num("yaw_deg", 0.0))))
            models.append(_camera_info(cr) if cr.has("camera_info") else None)
            cr.done()
        if not mounts:
            sr.fail("needs at least one camera", "cameras")
        c.cameras = mounts
        c.camera_models = models if any(m is not None for m in models) else []
    if sr.has("camera_height_m"):
        c.camera_height = sr.num("camera_height_m", lo=0, lo_open=True)
    c.max_range = sr.num("max_range_m", c.max_range, lo=0, lo_open=True)
    c.min_azimuth_margin = sr.num("min_azimuth_margin", c.min_azimuth_margin, lo=0, hi=1)
    c.supersample = sr.num("supersample", c.supersample, integer=True, lo=1, hi=4)
    return c


def parse(data, file: str = "<scenario>") -> Scenario:
    top = Reader(data, file)
    name = top.text("name", Path(file).stem)
    desc = top.text("description", "")
    duration = top.num("duration_s", lo=0, lo_open=True)
    period = top.num("period_s", 0.1, lo=0.005, hi=1.0)
    substeps = top.num("substeps", 10, integer=True, lo=1, hi=1000)
    seed = top.num("seed", 1, integer=True, lo=0)
    controller = top.text("controller", "refined")
    try:
        parse_spec(controller)
    except UserError as exc:
        top.fail(str(exc).split(": ", 1)[-1], "controller")

    lr = top.sub("limits", {})
    lim = ActuatorLimits(v_min=lr.num("v_min_m_s", 0.0, lo=0), v_max=lr.num("v_max_m_s", 0.6, lo=0, lo_open=True),
                         omega_max=lr.num("omega_max_rad_s", 1.5, lo=0, lo_open=True),
                         a_max=lr.num("a_max_m_s2", 0.5, lo=0, lo_open=True),
                         alpha_max=lr.num("alpha_max_rad_s2", 3.0, lo=0, lo_open=True))
    if lim.v_min >= lim.v_max:
        lr.fail(f"must be below v_max_m_s ({lim.v_max}), got {lim.v_min}", "v_min_m_s")
    lr.done()

    le = top.sub("leader")
    leader_id = _robot_id(le, "id")
    path_items = le.items("path")
    if not path_items:
        le.fail("the path has no segments", "path")
    segs = [_segment(Reader(it, file, f"leader.path[{k}]")) for k, it in enumerate(path_items)]
    for k, s in enumerate(segs):
        if s.v > lim.v_max + 1e-12:
            raise UserError(f"{file}: leader.path[{k}].speed_m_s: {s.v} is above limits.v_max_m_s {lim.v_max}")
        if abs(s.omega) + abs(s.omega_amp) > lim.omega_max + 1e-12:
            raise UserError(f"{file}: leader.path[{k}]: turn rate {math.degrees(abs(s.omega) + abs(s.omega_amp)):.1f} "
                            f"deg/s is above limits.omega_max_rad_s {lim.omega_max}")
    accel = le.num("accel_m_s2", min(0.25, lim.a_max), lo=0, lo_open=True, hi=lim.a_max)
    alpha = math.radians(le.num("alpha_deg_s2", min(60.0, math.degrees(lim.alpha_max)), lo=0, lo_open=True,
                                hi=math.degrees(lim.alpha_max) + 1e-9))
    le.done()

    edges = _formation(top.raw("formation"), file, "formation", None)
    robots = {leader_id} | {e.follower for e in edges} | {e.leader for e in edges}
    _check_tree(edges, leader_id, robots, file, "formation")

    switches = []
    for k, it in enumerate(top.items("switches", [])):
        sr = Reader(it, file, f"switches[{k}]")
        t = sr.num("time_s", lo=0, lo_open=True)
        if t >= duration:
            sr.fail(f"is not before duration_s ({duration})", "time_s")
        if switches and t <= switches[-1].time:
            sr.fail("switch times must increase", "time_s")
        sw_edges = _formation(sr.raw("formation"), file, f"switches[{k}].formation", sorted(robots, key=lambda i: (i != leader_id, i)))
        sw_robots = {leader_id} | {e.follower for e in sw_edges} | {e.leader for e in sw_edges}
        if sw_robots != robots:
            sr.fail(f"must use the same robots as formation ({sorted(robots)}), got {sorted(sw_robots)}", "formation")
        _check_tree(sw_edges, leader_id, robots, file, f"switches[{k}].formation")
        sr.done()
        switches.append(Switch(t, sw_edges))

    ir = top.sub("initial", {})
    init = Initial()
    for k, it in enumerate(ir.items("poses", [])):
        pr = Reader(it, file, f"initial.poses[{k}]")
        rid = _robot_id(pr, "id")
        if rid not in robots:
            pr.fail(f"robot {rid} is not in the formation", "id")
        if rid in init.poses:
            pr.fail(f"robot {rid} is given twice", "id")
        init.poses[rid] = (pr.num("x_m"), pr.num("y_m"), math.radians(pr.num("theta_deg", 0.0)))
        pr.done()
    if ir.has("random"):
        rr = ir.sub("random")
        init.random = {"x": rr.range2("x_m"), "y": rr.range2("y_m"),
                       "theta": tuple(math.radians(a) for a in rr.range2("theta_deg", [-180.0, 180.0])),
                       "min_separation": rr.num("min_separation_m", 0.7, lo=0)}
        rr.done()
    if ir.has("in_formation"):
        fr = ir.sub("in_formation")
        init.in_formation_offset = fr.num("offset_m", 0.0, lo=0)
        fr.done()
    if init.random is not None and init.in_formation_offset is not None:
        ir.fail("give either random or in_formation, not both", "random")
    missing = robots - set(init.poses) - {leader_id}
    if missing and init.random is None and init.in_formation_offset is None:
        ir.fail(f"no start for robot(s) {sorted(missing)}: list them under poses, or add random or in_formation")
    ir.done()

    sr = top.sub("sensor", {})
    vision = None
    if sr.text("model", "noise", choices=["noise", "vision"]) == "vision":
        vision = _vision_config(sr)
    cams = None
    if vision is not None:
        pass
    elif sr.has("cameras"):
        cams = []
        for k, it in enumerate(sr.items("cameras")):
            cr = Reader(it, file, f"sensor.cameras[{k}]")
            cams.append((math.radians(cr.num("yaw_deg")), math.radians(cr.num("fov_deg", lo=0, lo_open=True, hi=360))))
            cr.done()
        if not cams:
            sr.fail("needs at least one camera", "cameras")
    elif sr.has("fov_deg"):
        cams = [(0.0, math.radians(sr.num("fov_deg", lo=0, lo_open=True, hi=360)))]
    sensor = MarkSensorConfig() if vision is not None else MarkSensorConfig(
        sigma_distance_rel=sr.num("sigma_distance_rel", 0.01, lo=0),
        sigma_bearing=math.radians(sr.num("sigma_bearing_deg", 0.2, lo=0)),
        sigma_azimuth=math.radians(sr.num("sigma_azimuth_deg", 2.0, lo=0)),
        max_range=sr.num("max_range_m", 6.0, lo=0, lo_open=True),
        min_range=sr.num("min_range_m", 0.0, lo=0),
        occlusion=sr.boolean("occlusion", True),
        occluders_nearest=sr.num("occluders_nearest", 32, integer=True, lo=1),
        dropout_prob=sr.num("dropout_prob", 0.02, lo=0, hi=1),
        outlier_prob=sr.num("outlier_prob", 0.002, lo=0, hi=1))
    if cams is not None:
        sensor.cameras = cams
    if vision is not None and max(robots) > MAX_MARK_ID:
        sr.fail(f"robot {max(robots)}: with model: vision every robot ID is a mark ID, 0..{MAX_MARK_ID}",
                "model")
    sr.done()

    cr = top.sub("comms", {})
    comms = CommsConfig(
        mode=cr.text("mode", "on_change", choices=["on_change", "periodic"]),
        threshold_v=cr.num("threshold_v_m_s", 0.01, lo=0),
        threshold_omega=math.radians(cr.num("threshold_omega_deg_s", 0.5, lo=0)),
        heartbeat=cr.num("heartbeat_s", 2.0, lo=0),
        period=cr.num("period_s", period, lo=0, lo_open=True),
        latency=cr.num("latency_s", 0.03, lo=0),
        jitter=cr.num("jitter_s", 0.0, lo=0),
        loss_prob=cr.num("loss_prob", 0.01, lo=0, hi=1),
        share_plan=cr.boolean("share_plan", True),
        reliable=cr.boolean("reliable", True),
        repair_s=cr.num("repair_s", 0.1, lo=0, lo_open=True))
    cr.done()

    tr = top.sub("tracker", {})
    tracker = TrackerConfig(gain_position=tr.num("gain_position", 0.6, lo=0, lo_open=True, hi=1),
                            gain_heading=tr.num("gain_heading", 0.15, lo=0, lo_open=True, hi=1),
                            gate=tr.num("gate_m", 0.15, lo=0, lo_open=True),
                            gate_heading=math.radians(tr.num("gate_heading_deg", 15.0, lo=0, lo_open=True)),
                            reacquire_after=tr.num("reacquire_after", 3, integer=True, lo=1),
                            lost_after=tr.num("lost_after_s", 10.0, lo=0, lo_open=True))
    tr.done()

    ar = top.sub("avoidance", {})
    avoid = Avoidance(enabled=ar.boolean("enabled", False),
                      safe_distance=ar.num("safe_distance_m", 0.65, lo=0, lo_open=True),
                      horizon=ar.num("horizon_s", 1.0, lo=0, lo_open=True),
                      weight=ar.num("weight", 50.0, lo=0))
    ar.done()

    from formation.sim.mujoco.config import parse_world  # noqa: PLC0415 (imports no MuJoCo)

    world = parse_world(top.raw("world", None), Reader, file)
    if world is not None and max(robots) > MAX_MARK_ID:
        top.fail(f"robot {max(robots)}: in the MuJoCo world every robot carries its mark, IDs 0..{MAX_MARK_ID}",
                 "world")

    orr = top.sub("output", {})
    out = OutputConfig(gif=orr.boolean("gif", True), gif_fps=orr.num("gif_fps", 10.0, lo=0, lo_open=True, hi=50),
                       gif_max_frames=orr.num("gif_max_frames", 150, integer=True, lo=2, hi=MAX_PLOT_ITEMS),
                       outline_every=orr.num("outline_every_s", 5.0, lo=0, lo_open=True))
    orr.done()
    top.done()
    from formation.sim.limits import check_size  # noqa: PLC0415

    check_size(duration, period, len(robots), file)
    return Scenario(name=name, description=desc, file=file, duration=duration, period=period,
                    substeps=substeps, seed=seed, controller=controller, limits=lim, leader_id=leader_id,
                    leader_path=LeaderPath(segs), leader_accel=accel, leader_alpha=alpha, edges=edges,
                    switches=switches, initial=init, sensor=sensor, comms=comms, tracker=tracker,
                    avoidance=avoid, output=out, source=data, vision=vision, world=world)


#: Deepest formation (leaders between a follower and the root, the root included) that a
#: controller without shared plans is warned about not: the paper's Fig. 6 diamond is 2
#: deep. Below it each robot is its followers' moving reference frame, and a follower
#: that only gets its leader's velocity amplifies the heading swings of the robots ahead
#: (docs/controller.md, "Teams").
MAX_DEPTH_WITHOUT_PLANS = 2
#: the controllers that send and use plans down the tree (docs/controller.md, "Teams")
PLAN_CONTROLLERS = ("refined",)


def follower_depths(edges: list[Edge], root: int) -> dict[int, int]:
    """Follower ID -> how many leaders up to the root (1: follows the root)."""
    parent = {e.follower: e.leader for e in edges}
    depth = {root: 0}

    def walk(rid):
        chain = []
        while rid not in depth:
            chain.append(rid)
            rid = parent[rid]
        for x in reversed(chain):
            depth[x] = depth[parent[x]] + 1

    for f in parent:
        walk(f)
    return {f: d for f, d in depth.items() if f != root}


def depth_warning(sc: Scenario, controller: str | None = None) -> str | None:
    """One line when a formation deeper than MAX_DEPTH_WITHOUT_PLANS runs with a controller
    or comms setting that does not carry plans down the tree, naming the deepest
    followers; None otherwise. `controller`: a spec overriding the scenario's."""
    spec = controller or sc.controller
    name = parse_spec(spec)[0]
    if name in PLAN_CONTROLLERS and sc.comms.share_plan:
        return None
    depths: dict[int, int] = {}
    for _, edges in sc.phases():
        for f, d in follower_depths(edges, sc.leader_id).items():
            depths[f] = max(d, depths.get(f, 0))
    deepest = max(depths.values(), default=0)
    if deepest <= MAX_DEPTH_WITHOUT_PLANS:
        return None
    ids = sorted(f for f, d in depths.items() if d == deepest)
    shown = ", ".join(f"R{i}" for i in ids[:6]) + (f" and {len(ids) - 6} more" if len(ids) > 6 else "")
    why = (f"controller {spec} does not share plans" if name not in PLAN_CONTROLLERS
           else "comms.share_plan is false")
    return (f"{sc.file}: the formation is {deepest} leaders deep ({shown}) and {why}: deep followers get only "
            "their leader's velocity and amplify the heading swings ahead of them (docs/controller.md, "
            "\"Teams\"); use controller refined with comms.share_plan: true")


def builtin_dir():
    return resources.files("formation.sim") / "scenarios"


def builtin_names() -> list[str]:
    return sorted(p.name[:-5] for p in builtin_dir().iterdir() if p.name.endswith(".yaml"))


def builtin_descriptions() -> dict[str, str]:
    out = {}
    for n in builtin_names():
        data = yaml.safe_load((builtin_dir() / f"{n}.yaml").read_text())
        out[n] = str(data.get("description", "")).strip().splitlines()[0] if data.get("description") else ""
    return out


def load(name_or_path: str) -> Scenario:
    """A built-in scenario by name (``formation simulate --list``) or a YAML file path."""
    p = Path(name_or_path)
    if not p.suffix and not p.exists():
        if name_or_path not in builtin_names():
            raise UserError(f"{name_or_path}: no such built-in scenario (known: {', '.join(builtin_names())}) "
                            "and no such file")
        text = (builtin_dir() / f"{name_or_path}.yaml").read_text()
        file = f"{name_or_path} (built-in)"
    else:
        text = read_user_text(p)  # a regular file of bounded size: no FIFO or /dev/zero hang
        file = str(p)
    data = load_yaml(text, file)  # each key once, bounded nesting
    if data is None:
        raise UserError(f"{file}: the file is empty")
    return parse(data, file)


def initial_poses(sc: Scenario, rng: np.random.Generator) -> dict[int, tuple[float, float, float]]:
    """Start poses of every robot [m, m, rad]; the leader at the origin facing +x unless given."""
    from formation.sim import geometry as geo  # noqa: PLC0415

    poses = dict(sc.initial.poses)
    poses.setdefault(sc.leader_id, (0.0, 0.0, 0.0))
    if sc.initial.in_formation_offset is not None:
        parent = {e.follower: e for e in sc.edges}
        off = sc.initial.in_formation_offset

        def place(rid):
            if rid in poses:
                return poses[rid]
            e = parent[rid]
            lp = place(e.leader)
            xy = geo.slot_position(np.array([e.l, e.phi]))
            p = geo.compose(np.array(lp), np.array([xy[0], xy[1], 0.0]))
            poses[rid] = (float(p[0]), float(p[1]), float(p[2]))
            return poses[rid]

        for rid in sc.robot_ids:
            place(rid)
        from formation.sim.world import ROBOT_RADIUS_M  # noqa: PLC0415

        # each offset is drawn again until the robot is clear of those already placed (a
        # start that touches is a contact at t = 0 that no controller can avoid)
        clear = 2.0 * ROBOT_RADIUS_M + 0.05
        placed = {rid: poses[rid] for rid in sc.robot_ids if rid not in sc.follower_ids or rid in sc.initial.poses}
        for rid in sc.follower_ids:
            if rid in sc.initial.poses:
                continue
            x, y, th = poses[rid]
            for _attempt in range(1000):
                cand = (x + rng.uniform(-off, off), y + rng.uniform(-off, off), th)
                if all(math.hypot(cand[0] - p[0], cand[1] - p[1]) >= clear for p in placed.values()):
                    break
            else:
                raise UserError(f"{sc.file}: initial.in_formation: cannot start robot {rid} within "
                                f"{off} m of its slot and {clear:.2f} m from the others: the slots are "
                                "too close together")
            poses[rid] = placed[rid] = cand
    elif sc.initial.random is not None:
        rnd = sc.initial.random
        todo = [r for r in sc.robot_ids if r not in poses]
        for rid in todo:
            for _attempt in range(10000):
                x, y = rng.uniform(*rnd["x"]), rng.uniform(*rnd["y"])
                if all(math.hypot(x - p[0], y - p[1]) >= rnd["min_separation"] for p in poses.values()):
                    break
            else:
                raise UserError(f"{sc.file}: initial.random: cannot place robot {rid} at least "
                                f"{rnd['min_separation']} m from the others in that region")
            poses[rid] = (x, y, rng.uniform(*rnd["theta"]))
    return poses
