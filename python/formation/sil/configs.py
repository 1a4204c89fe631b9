"""Each robot's `formation-robot` config for a SIL run, written from the scenario.

The configs use the robot's own vocabulary (apps/config/*.yaml, docs/deployment.md):
limits with the same names and units as the scenario's, the slot in `l_m` / `phi_deg`,
the controller's options under `controller:`. What the scenario says in other terms is
converted here, and :func:`conversions` lists it:

- limits and the leader's path are written in the scenario's own vocabulary, which the
  robot reads as well (docs/deployment.md, "The scenario's vocabulary"): each segment as
  its constant velocity (`twist`, or `sine`), with the scenario's ramps
  (`accel_m_s2`, `alpha_deg_s2`);
- the controller spec (`refined:m=10`) becomes `controller.method` and
  `controller.horizon` (`m`), its other options keep their names;
- each camera of `sensor: {model: vision}` (default one at the robot's centre) becomes a
  `cameras:` entry with `source: dds:/<ns>/<camera>/image_raw` and a camera_info file of
  the camera model the world renders with;
- the drive is `odrive_can` over SLCAN on the robot's pseudo-terminal, with the wheel
  radius and track of the world's drive and the emulated firmware's watchdog endpoints.

- `avoidance:` is copied with its keys (the robot's are the same);
- each robot's `controller.leads` is the number of generations of followers below it in
  the first phase's formation tree, which a robot cannot see for itself beyond one.

Whatever the robot cannot be told is not written: the runner says so in its summary and
in metrics.json.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from formation.errors import UserError
from formation.sil import odrive_emulator as emu

#: [turns/s] hard clamp of the motors: well above what v_max and omega_max need
MAX_WHEEL_TURNS_S = 4.0
#: [s] the emulated ODrive's watchdog, written and read back by the robot at every open
WATCHDOG_TIMEOUT_S = 0.5


@dataclass
class RobotPlan:
    """One robot of the run: who it is and where its files and ports are."""

    id: int
    role: str                  #: "leader" or "follower"
    ns: str
    port: str                  #: the pty slave the robot's SLCAN adapter is
    config: Path
    log: Path
    cameras: list              #: [(name, mount (x, y, yaw), topic)]


def leader_path(sc) -> list[dict]:
    """The scenario's leader path as the robot's `leader.path`, in the scenario's keys: each
    segment by its velocity and duration (an arc's radius and sweep are that already)."""
    path = []
    for seg in sc.leader_path.segments:
        if seg.kind == "sine":
            path.append({"type": "sine", "speed_m_s": seg.v, "omega_deg_s": math.degrees(seg.omega),
                         "omega_amp_deg_s": math.degrees(seg.omega_amp), "period_s": seg.sine_period,
                         "duration_s": seg.duration})
        elif seg.kind == "stop":
            path.append({"type": "stop", "duration_s": seg.duration})
        else:
            path.append({"type": "twist", "speed_m_s": seg.v, "omega_deg_s": math.degrees(seg.omega),
                         "duration_s": seg.duration})
    return path


def controller_section(sc) -> dict:
    """`controller:` of the robot from the scenario's controller spec."""
    from formation.sim.controllers import DEFAULT_PAPER_M, parse_spec  # noqa: PLC0415

    name, params = parse_spec(sc.controller, f"{sc.file}: controller")
    if name not in ("paper", "refined"):
        raise UserError(f"{sc.file}: controller: {name!r} runs in the simulator only; formation-robot "
                        "has the paper and refined controllers (controller.method)")
    out = {"method": name, "horizon": int(params.pop("m", DEFAULT_PAPER_M))}
    for k, v in params.items():
        out[k] = v   # any other option by its own name: --check says if the robot lacks it
    return out


def generations_below(sc) -> dict[int, int]:
    """Robot ID -> generations of followers below it in the first phase's tree (0: none),
    as the simulator counts them (formation.sim.run.generations_below)."""
    import numpy as np  # noqa: PLC0415

    from formation.sim.run import generations_below as below  # noqa: PLC0415

    ids = sc.robot_ids
    at = {rid: k for k, rid in enumerate(ids)}
    gen = below(len(ids), np.array([at[e.follower] for e in sc.edges]), np.array([at[e.leader] for e in sc.edges]))
    return {rid: int(gen[k]) for k, rid in enumerate(ids)}


def avoidance_section(sc) -> dict:
    """`avoidance:` of the robot: the scenario's, key for key (docs/deployment.md)."""
    a = sc.avoidance
    return {"enabled": bool(a.enabled), "safe_distance_m": a.safe_distance, "weight": a.weight,
            "horizon_s": a.horizon}


def camera_info_yaml(model) -> str:
    """A ROS camera_info YAML (as camera_calibration writes it) of a render CameraModel."""
    k = [model.fx, 0.0, model.cx, 0.0, model.fy, model.cy, 0.0, 0.0, 1.0]
    p = [model.fx, 0.0, model.cx, 0.0, 0.0, model.fy, model.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    d = [float(x) for x in model.dist]
    lines = [f"image_width: {int(model.width)}", f"image_height: {int(model.height)}", "camera_name: sil",
             "camera_matrix: {rows: 3, cols: 3, data: " + json.dumps(k) + "}",
             "distortion_model: plumb_bob",
             "distortion_coefficients: {rows: 1, cols: 5, data: " + json.dumps(d) + "}",
             "rectification_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}",
             "projection_matrix: {rows: 3, cols: 4, data: " + json.dumps(p) + "}"]
    if model.pitch:
        lines.append(f"pitch_deg: {math.degrees(model.pitch)!r}")
    return "\n".join(lines) + "\n"


def robot_config(sc, rid: int, plan: RobotPlan, *, period: float, domain: int, cyclone_xml: Path,
                 mark_json: Path, camera_info: Path, drive, slot=None, camera_infos=None) -> dict:
    """The config of robot `rid` as a dict (written as YAML, of which JSON is a subset);
    ``camera_infos``: camera name -> its own camera_info file (else ``camera_info``)."""
    lim = sc.limits
    cfg = {
        "robot": {"id": rid, "namespace": plan.ns, "role": plan.role, "period_s": period, "clock": "ros"},
        "limits": {"v_min_m_s": lim.v_min, "v_max_m_s": lim.v_max, "omega_max_rad_s": lim.omega_max,
                   "a_max_m_s2": lim.a_max, "alpha_max_rad_s2": lim.alpha_max},
        "controller": {**controller_section(sc), "leads": generations_below(sc).get(rid, 0)},
        "avoidance": avoidance_section(sc),
        "drive": {
            "driver": "odrive_can", "wheel_radius_m": drive.wheel_radius,
            "wheel_separation_m": drive.wheel_separation, "max_wheel_turns_s": MAX_WHEEL_TURNS_S,
            "direction": [1, -1],
            "can": {"interface": "slcan", "channel": plan.port, "bitrate": 500000},
            "node_ids": [0, 1], "heartbeat_timeout_s": 0.5, "watchdog_timeout_s": WATCHDOG_TIMEOUT_S,
            "options": {"watchdog_timeout_endpoint": emu.WATCHDOG_TIMEOUT_ENDPOINT,
                        "enable_watchdog_endpoint": emu.ENABLE_WATCHDOG_ENDPOINT},
            "error_exit_s": 5.0, "retry_initial_s": 0.2, "retry_max_s": 2.0,
        },
        "communication": {"domain": domain, "cyclone_config": str(cyclone_xml), "share_plan": True},
        "log": {"path": str(plan.log), "flush_interval_s": 0.5},
    }
    if plan.role == "leader":
        cfg["leader"] = {"source": "script", "loop": False, "accel_m_s2": sc.leader_accel,
                         "alpha_deg_s2": math.degrees(sc.leader_alpha), "path": leader_path(sc)}
    else:
        # angles to a micro-degree (7e-8 m at 4 m): 45, not 44.99999997722789, in the file
        cfg["follower"] = {"leader_id": slot.leader, "slot": {"l_m": slot.l, "phi_deg": round(math.degrees(slot.phi), 6)},
                           "mark_spec": str(mark_json)}
        cfg["cameras"] = [{"name": name, "source": "dds:" + topic,
                           "camera_info": str((camera_infos or {}).get(name, camera_info)),
                           "mount": {"x_m": m[0], "y_m": m[1], "yaw_deg": round(math.degrees(m[2]), 6)}}
                          for name, m, topic in plan.cameras]
    return cfg


def write_configs(sc, plans: list[RobotPlan], out: Path, *, domain: int, cyclone_xml: Path, spec,
                  camera_model, drive) -> None:
    """Writes out/configs/{mark.json, camera_info.yaml, camera_info_<camera>.yaml for the
    cameras with a calibration of their own, robot<ID>.yaml}."""
    from formation.mark.generate import sidecar  # noqa: PLC0415

    cdir = out / "configs"
    cdir.mkdir(parents=True, exist_ok=True)
    mark_json = cdir / "mark.json"
    mark_json.write_text(json.dumps(sidecar(spec, 0), indent=2) + "\n")
    camera_info = cdir / "camera_info.yaml"
    camera_info.write_text(camera_info_yaml(camera_model))
    from formation.sil.backends import models_by_name  # noqa: PLC0415

    camera_infos = {}
    for name, model in models_by_name(sc, camera_model).items():   # cameras of their own calibration
        camera_infos[name] = cdir / f"camera_info_{name}.yaml"
        camera_infos[name].write_text(camera_info_yaml(model))
    slots = {e.follower: e for e in sc.edges}
    for p in plans:
        cfg = robot_config(sc, p.id, p, period=sc.period, domain=domain, cyclone_xml=cyclone_xml,
                           mark_json=mark_json, camera_info=camera_info, drive=drive, slot=slots.get(p.id),
                           camera_infos=camera_infos)
        p.config.write_text(json.dumps(cfg, indent=2) + "\n")


def conversions(sc) -> list[str]:
    """What the config writer turned into the robot's terms, and what it could not."""
    notes = ["leader path segments -> leader.path as twist / stop / sine segments (their velocities)"]
    if len(sc.switches):
        notes.append("formation switches: formation-robot has one slot per run; the first phase is used")
    return notes
