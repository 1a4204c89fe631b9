"""Settings of the MuJoCo world: the drive, the room and the cameras, and their YAML.

Nothing here imports MuJoCo, so a scenario with ``world: mujoco`` is validated (and its
errors named) on a machine without the optional extra.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from formation.errors import UserError

#: The worlds a scenario may name in ``world.model``.
WORLD_MODELS = ("kinematic", "mujoco")


@dataclass
class DriveParams:
    """One differential-drive robot as MuJoCo builds it. The defaults are the example
    robot of apps/config/follower.yaml (wheels 0.0825 m, track 0.36 m) on a 0.5 m chassis
    like the paper's AIM robot; the torque limit lets the drive reach the default
    a_max (0.5 m/s^2) and alpha_max (3 rad/s^2) together with room to spare."""

    wheel_radius: float = 0.0825      #: [m]
    wheel_separation: float = 0.36    #: [m] between the wheels' contact points
    wheel_width: float = 0.03         #: [m]
    wheel_mass: float = 0.6           #: [kg] each
    chassis_mass: float = 12.0        #: [kg] everything but the wheels
    chassis_height: float = 0.24      #: [m] the chassis cylinder's height (from 0.03 m up)
    wheel_torque_max: float = 1.2     #: [N m] per wheel, the motor's torque limit
    #: [N m s/rad] the wheel velocity loop's gain (torque per rad/s of velocity error); higher
    #: gains ring against the tyres' contact compliance: 2.0 overshoots a_max by 20 %, 1.0 does not
    velocity_gain: float = 1.0
    wheel_friction: float = 1.0       #: [1] Coulomb coefficient, tyre on floor
    caster_radius: float = 0.03       #: [m] two frictionless ball casters, front and back

    def check(self, where: str = "world.drive"):
        for name in ("wheel_radius", "wheel_separation", "wheel_width", "wheel_mass", "chassis_mass",
                     "chassis_height", "wheel_torque_max", "velocity_gain", "wheel_friction", "caster_radius"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{where}.{name}: must be a number > 0, got {v!r}")
        if self.caster_radius >= self.wheel_radius:
            raise ValueError(f"{where}.caster_radius: must be below wheel_radius ({self.wheel_radius}), "
                             f"got {self.caster_radius}")

    def wheel_targets(self, v, omega):
        """(left, right) wheel speeds [rad/s] for a body twist (v [m/s], omega [rad/s])."""
        half = 0.5 * self.wheel_separation
        return (v - omega * half) / self.wheel_radius, (v + omega * half) / self.wheel_radius


@dataclass
class MujocoConfig:
    """``world: {model: mujoco, ...}`` of a scenario (docs/simulator.md, "MuJoCo world")."""

    drive: DriveParams = field(default_factory=DriveParams)
    timestep: float = 0.002        #: [s] largest physics step (each control substep is split evenly)
    seed: int | None = None        #: the room's layout; None: the scenario's seed
    room_margin: float = 3.0       #: [m] walls this far beyond the region the robots drive in
    clutter: int = 10              #: boxes and bins along the walls
    posters: int = 6               #: posters on the walls (stripes and patches in mark colours)
    image_noise: float = 2.0       #: [grey levels] Gaussian sensor noise on each rendered frame
    #: multisample anti-aliasing of the renders (0: off, about 40 % faster on a software
    #: renderer; 4 averages edges over the pixel as a real sensor does)
    msaa_samples: int = 4
    #: the rendered cameras' calibration (a ROS camera_info or OpenCV YAML path); None:
    #: the vision sensor's camera model (VGA, f = 525 px)
    camera_info: str | None = None


_DRIVE_KEYS = {  # YAML key (world.drive) -> DriveParams field
    "wheel_radius_m": "wheel_radius", "wheel_separation_m": "wheel_separation", "wheel_width_m": "wheel_width",
    "wheel_mass_kg": "wheel_mass", "chassis_mass_kg": "chassis_mass", "chassis_height_m": "chassis_height",
    "wheel_torque_max_nm": "wheel_torque_max", "velocity_gain_nms": "velocity_gain",
    "wheel_friction": "wheel_friction", "caster_radius_m": "caster_radius",
}


def parse_world(value, reader_cls, file: str):
    """``world:`` of a scenario: ``kinematic`` or ``mujoco`` (a string), or a mapping with
    ``model`` and this world's settings. Returns None for the kinematic world, else a
    :class:`MujocoConfig`. ``reader_cls`` is the scenario loader's Reader, so errors name
    the file and key the same way everywhere."""
    if value is None:
        return None
    if isinstance(value, str):
        value = {"model": value}
    r = reader_cls(value, file, "world")
    model = r.text("model", "kinematic", choices=list(WORLD_MODELS))
    if model == "kinematic":
        r.done()   # the kinematic world has no settings: any other key does not apply
        return None
    c = MujocoConfig()
    c.timestep = r.num("timestep_s", c.timestep, lo=1e-4, hi=0.01)
    if r.has("seed"):
        c.seed = r.num("seed", integer=True, lo=0)
    c.room_margin = r.num("room_margin_m", c.room_margin, lo=0.5, hi=50)
    c.clutter = r.num("clutter", c.clutter, integer=True, lo=0, hi=200)
    c.posters = r.num("posters", c.posters, integer=True, lo=0, hi=100)
    c.image_noise = r.num("image_noise", c.image_noise, lo=0, hi=50)
    c.msaa_samples = r.num("msaa_samples", c.msaa_samples, integer=True, lo=0, hi=16)
    if r.has("camera_info"):
        path = Path(r.text("camera_info"))
        if not path.is_absolute() and not file.endswith("(built-in)"):
            path = Path(file).parent / path
        if not path.is_file():
            r.fail(f"no such file: {path}", "camera_info")
        c.camera_info = str(path)
    if r.has("drive"):
        dr = r.sub("drive")
        d = c.drive
        for key, name in _DRIVE_KEYS.items():
            setattr(d, name, dr.num(key, getattr(d, name), lo=0, lo_open=True, hi=1e3))
        if d.caster_radius >= d.wheel_radius:
            dr.fail(f"must be below wheel_radius_m ({d.wheel_radius}), got {d.caster_radius}", "caster_radius_m")
        dr.done()
    r.done()
    return c


def camera_from_info(path: str):
    """A formation.render.CameraModel from a camera_info YAML (through the C++ reader, which
    validates it); a bad file is a UserError naming it."""
    import formation_cpp as fc  # noqa: PLC0415
    from formation.render import CameraModel  # noqa: PLC0415

    try:
        cam = fc.Camera.from_yaml(path)
    except (ValueError, RuntimeError) as exc:
        raise UserError(f"{path}: {exc}") from None
    return CameraModel(fx=cam.fx, fy=cam.fy, cx=cam.cx, cy=cam.cy, width=int(cam.width), height=int(cam.height),
                       dist=tuple(float(x) for x in cam.dist), pitch=float(cam.pitch))
