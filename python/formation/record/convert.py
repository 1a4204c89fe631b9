"""A robot's JSON-line log (``log.path`` of formation-robot, docs/deployment.md section 6)
read back, and turned into the channels of formation.record.channels.

The log has one object per period and event lines (``"event"``: start, mode, driver_...,
stop). What the channels need and the log lacks comes from the robot's config when one is
given (``--config``): the follower's slot and its leader's namespace; without it the
/formation/error channel cannot be written (e_l = l_d - l needs l_d). The log has no wheel
odometry: /<ns>/odom and /tf are the commanded velocities integrated exactly over each
period (eq. 4), a dead-reckoned path, not a measured one.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from formation.errors import UserError

_START = re.compile(r"^(leader|follower) (\S+?),")


@dataclass
class RobotConfig:
    """What the converter takes from a robot's config file."""

    ns: str | None = None
    leader_ns: str | None = None
    slot: tuple[float, float] | None = None   #: [m], [rad]
    cameras: list = field(default_factory=list)   #: (x [m], y [m], yaw [rad]) mounts, in config order


@dataclass
class RobotLog:
    path: Path
    ns: str
    role: str                        #: "leader" or "follower" ("" if the start line is missing)
    periods: list = field(default_factory=list)   #: the per-period objects, in order
    events: list = field(default_factory=list)    #: (t [s], event, detail)

    def col(self, *keys, default=np.nan) -> np.ndarray:
        """A number of every period (nested keys: col("cmd", "v")); missing or null -> default."""
        out = np.full(len(self.periods), default, dtype=float)
        for i, p in enumerate(self.periods):
            v = p
            for k in keys:
                v = v.get(k) if isinstance(v, dict) else None
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                out[i] = v
            elif isinstance(v, bool):
                out[i] = float(v)
        return out

    @property
    def t(self) -> np.ndarray:
        return self.col("t")


def read_log(path, ns: str | None = None) -> RobotLog:
    """Parses a JSON-line log; a line that is not JSON (a log cut by a power loss) ends
    the read if it is the last one, and is an error naming the line otherwise."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    log = RobotLog(path, ns or "", "")
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            if n == len(lines):
                break      # the last line was being written
            raise UserError(f"{path}:{n}: not a JSON object: {line[:60]!r}") from None
        if not isinstance(obj, dict) or not isinstance(obj.get("t"), (int, float)):
            raise UserError(f"{path}:{n}: not a formation-robot log line (no number 't')")
        if "event" in obj:
            log.events.append((float(obj["t"]), str(obj["event"]), str(obj.get("detail", ""))))
            m = _START.match(str(obj.get("detail", ""))) if obj["event"] == "start" else None
            if m:
                log.role = m.group(1)
                log.ns = log.ns or m.group(2)
        elif "k" in obj:
            log.periods.append(obj)
    if not log.periods:
        raise UserError(f"{path}: no period lines: not a formation-robot log")
    if not log.ns:
        raise UserError(f"{path}: no start event names the robot: give --ns")
    return log


def read_config(path) -> RobotConfig:
    """The namespace, leader namespace and slot of a robot config (YAML or TOML)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise UserError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        if path.suffix == ".toml":
            import tomllib  # noqa: PLC0415

            doc = tomllib.loads(text)
        else:
            import yaml  # noqa: PLC0415

            doc = yaml.safe_load(text)
    except Exception as exc:  # noqa: BLE001 (yaml and toml errors: say where)
        raise UserError(f"{path}: not a YAML/TOML config: {exc}") from None
    if not isinstance(doc, dict):
        raise UserError(f"{path}: not a robot config (no sections)")
    robot, fol = doc.get("robot") or {}, doc.get("follower") or {}
    cfg = RobotConfig()
    if "namespace" in robot or "id" in robot:
        cfg.ns = str(robot.get("namespace") or f"robot{robot['id']}")
    if fol:
        if "leader_namespace" in fol or "leader_id" in fol:
            cfg.leader_ns = str(fol.get("leader_namespace") or f"robot{fol['leader_id']}")
        slot = fol.get("slot") or {}
        try:
            cfg.slot = (float(slot["l_m"]), math.radians(float(slot["phi_deg"])) % (2 * math.pi))
        except (KeyError, TypeError, ValueError):
            raise UserError(f"{path}: follower.slot: needs numbers l_m and phi_deg") from None
    for i, cam in enumerate(doc.get("cameras") or []):
        mount = (cam or {}).get("mount") or {}
        try:
            cfg.cameras.append((float(mount.get("x_m", 0.0)), float(mount.get("y_m", 0.0)),
                                math.radians(float(mount.get("yaw_deg", 0.0)))))
        except (TypeError, ValueError):
            raise UserError(f"{path}: cameras[{i}].mount: needs numbers x_m, y_m, yaw_deg") from None
    return cfg


def log_series(log: RobotLog, cfg: RobotConfig | None = None) -> list:
    """The channels of a robot log (formation.record.channels); stamps are the log's t
    (seconds since the robot started) in ns."""
    from formation.record import channels as ch  # noqa: PLC0415
    from formation.record.scene import log_scene  # noqa: PLC0415

    cfg = cfg or RobotConfig()
    ns, base = log.ns, f"{log.ns}/base_link"
    t_ns = ch.to_ns(log.t)
    cmd = np.column_stack([log.col("cmd", "v", default=0.0), log.col("cmd", "omega", default=0.0)])
    out = [ch.twist_stamped(f"/{ns}/formation/command", base, t_ns, cmd)]
    pub = log.col("dds", "published", default=0.0) > 0
    if pub.any():
        out.append(ch.twist_stamped(f"/{ns}/formation/velocity", base, t_ns[pub], cmd[pub]))
    sent = log.col("plan_out", "sent", default=0.0) > 0
    if sent.any():
        out.append(ch.plan(f"/{ns}/formation/plan", base, t_ns[sent], _plan_rows(log)[sent]))
    rel = np.column_stack([log.col("leader", "x"), log.col("leader", "y"), log.col("leader", "theta")])
    have = np.isfinite(rel).all(1)
    if have.any():
        out.append(ch.pose_stamped(f"/{ns}/formation/leader_pose", base, t_ns[have], rel[have]))
    if have.any() and cfg.slot is not None:
        out.append(_errors(ns, cfg, t_ns[have], rel[have]))
    out += _detections(log, ns, t_ns)
    out.append(_states(log, ns))
    odom = dead_reckoning(log.t, cmd)
    out.append(ch.odometry(f"/{ns}/odom", ns, t_ns, odom, cmd))
    out.append(ch.transforms("/tf", t_ns, [f"{ns}/odom"], [base], odom[:, None]))
    cams = _camera_mounts(log, cfg)
    if cams:
        out.append(ch.transforms("/tf_static", t_ns[:1], [base] * len(cams),
                                 [f"{ns}/camera_{i}" for i in range(len(cams))], np.array([cams])))
    out.append(log_scene(log.t, ns, odom, np.where(have[:, None], rel, np.nan)))
    return out


def _plan_rows(log: RobotLog) -> np.ndarray:
    from formation.sim.comms import PlanRow as R  # noqa: PLC0415

    rows = np.zeros((len(log.periods), R.COLUMNS))
    for key, c in (("v", R.V), ("omega", R.OMEGA), ("accel", R.ACCEL), ("alpha", R.ALPHA), ("v_lo", R.V_LO),
                   ("v_hi", R.V_HI), ("omega_lo", R.OMEGA_LO), ("omega_hi", R.OMEGA_HI), ("period", R.PERIOD),
                   ("steps", R.STEPS), ("hold", R.HOLD)):
        rows[:, c] = log.col("plan_out", key, default=0.0)
    return rows


def _errors(ns, cfg, t_ns, rel):
    from formation.record import channels as ch  # noqa: PLC0415
    from formation.sim import geometry as geo  # noqa: PLC0415

    leader = cfg.leader_ns or ""
    meas = geo.slot_from_relative(rel)
    desired = np.broadcast_to(np.asarray(cfg.slot, dtype=float), meas.shape)
    return ch.formation_error(f"/{ns}/formation/error", f"{leader}/base_link" if leader else "", leader, t_ns,
                              desired, meas, geo.slot_error(desired, meas))


def _detections(log, ns, t_ns):
    from formation.record import channels as ch  # noqa: PLC0415

    tick, cam, rows = [], [], []
    for i, p in enumerate(log.periods):
        for d in p.get("detections") or []:
            vals = [d.get(k) for k in ("id", "d", "bearing", "azimuth", "q")]
            if all(isinstance(v, (int, float)) for v in vals):
                tick.append(i)
                cam.append(int(d.get("cam", 0)))
                rows.append(vals)
    if not tick:
        return []
    return [ch.detection(f"/{ns}/formation/detection", ns, t_ns[np.asarray(tick)], np.asarray(cam), rows)]


def _states(log, ns):
    """SafetyState on change and every second: the mode of each period, the reason from
    the driver's error or the last mode event's detail."""
    from formation.record import channels as ch  # noqa: PLC0415

    t = log.t
    modes = [str(p.get("mode", "")) for p in log.periods]
    motors = log.col("driver", "ok", default=0.0) > 0
    ev = [(et, d) for et, e, d in log.events if e == "mode"]
    reasons, j, last = [], 0, ""
    for i, p in enumerate(log.periods):
        while j < len(ev) and ev[j][0] <= t[i] + 1e-9:
            last = ev[j][1]
            j += 1
        err = (p.get("driver") or {}).get("error")
        reasons.append(str(err) if err else ("" if modes[i] == "ok" else last))
    keep = ch.state_changes(t, list(zip(modes, reasons)))
    return ch.safety_state(f"/{ns}/formation/state", ns, ch.to_ns(t[keep]), [modes[k] for k in keep],
                           [reasons[k] for k in keep], motors[keep])


def _camera_mounts(log, cfg):
    used = {int(d.get("cam", 0)) for p in log.periods for d in (p.get("detections") or [])}
    n = max(len(cfg.cameras), max(used) + 1 if used else 0)
    return [cfg.cameras[i] if i < len(cfg.cameras) else (0.0, 0.0, 0.0) for i in range(n)]


def dead_reckoning(t_s, cmd) -> np.ndarray:
    """(T, 3) poses in the odom frame: each command held until the next period (eq. 4)."""
    from formation.sim import geometry as geo  # noqa: PLC0415

    t_s = np.asarray(t_s, dtype=float)
    poses = np.zeros((len(t_s), 3))
    for k in range(1, len(t_s)):
        poses[k] = geo.predict(poses[k - 1], cmd[k - 1], t_s[k] - t_s[k - 1])
    return poses
