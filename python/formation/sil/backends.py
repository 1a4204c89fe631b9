"""The worlds a SIL run can drive: one small interface, two backends.

Both hold the true state of N robots and take wheel speeds, as motors do:

- ``poses`` (N, 3) [m, m, rad], ``twists`` (N, 2) [m/s, rad/s], ``time`` [s], ``ids``;
- ``set_wheel_targets(index, left_rad_s, right_rad_s)``: wheel speed set-points, held;
- ``wheel_states(index)``: ((left, right) angle [rad], (left, right) speed [rad/s]);
- ``advance(dt)``: physics for dt [s];
- ``render(index, camera_name)``: what that robot's camera sees, BGR uint8;
- ``contacts()``, ``peak_accel``, ``peak_alpha``: as :class:`formation.sim.world.World`.

:class:`KinematicBackend` is :class:`formation.sim.world.World` (unicycles with the
actuator limits) with the differential-drive kinematics in front of it and
:mod:`formation.sil.frames` cameras; ``world: mujoco`` in a scenario selects
:class:`formation.sim.mujoco.MujocoWorld` (the optional extra), whose physics and
cameras MuJoCo computes.
"""

from __future__ import annotations

import math

import numpy as np

from formation.sim.world import ROBOT_RADIUS_M, World


class KinematicBackend:
    """World driven by wheel speeds: v = r (w_l + w_r) / 2, omega = r (w_r - w_l) / b."""

    def __init__(self, ids, poses, limits, drive, cameras, spec, camera_model, room, seed: int = 0,
                 camera_models=None):
        from formation.sil.frames import MarkTextures, NoiseBank, SilCamera  # noqa: PLC0415

        self.world = World(ids, poses, limits)
        self.ids = self.world.ids
        self.drive = drive
        n = len(self.ids)
        self._wheel = np.zeros((n, 2))          # [rad/s] set-points
        self._angle = np.zeros((n, 2))          # [rad] integrated wheel angles
        self.radius = ROBOT_RADIUS_M
        height = spec.base_height_m + 0.5 * spec.height_m
        textures = MarkTextures(spec)
        noise = NoiseBank(seed)
        self.cameras: dict[tuple[int, str], object] = {}
        self._mounts: dict[tuple[int, str], np.ndarray] = {}
        for index, name, mount in cameras:
            model = (camera_models or {}).get(name, camera_model)   # a camera_info of its own
            cam = SilCamera(model, mount, height, spec, textures, seed=seed * 1000 + len(self.cameras),
                            noise=noise)
            pose = self._camera_pose(index, np.asarray(mount, float))
            cam.render_background(pose, room)
            self.cameras[(index, name)] = cam
            self._mounts[(index, name)] = np.asarray(mount, float)

    @property
    def poses(self) -> np.ndarray:
        return self.world.poses

    @property
    def twists(self) -> np.ndarray:
        return self.world.twists

    @property
    def time(self) -> float:
        return self.world.time

    @property
    def peak_accel(self):
        return self.world.peak_accel

    @property
    def peak_alpha(self):
        return self.world.peak_alpha

    def set_wheel_targets(self, index: int, left_rad_s: float, right_rad_s: float) -> None:
        self._wheel[index] = (left_rad_s, right_rad_s)

    def wheel_states(self, index: int):
        v, w = self.world.twists[index]
        r, b = self.drive.wheel_radius, self.drive.wheel_separation
        speeds = ((v - 0.5 * b * w) / r, (v + 0.5 * b * w) / r)
        return (tuple(self._angle[index]), speeds)

    def advance(self, dt: float) -> None:
        r, b = self.drive.wheel_radius, self.drive.wheel_separation
        cmd = np.stack([0.5 * r * (self._wheel[:, 0] + self._wheel[:, 1]),
                        r * (self._wheel[:, 1] - self._wheel[:, 0]) / b], -1)
        self.world.step(cmd, dt, substeps=max(1, int(math.ceil(dt / 0.01))))
        v, w = self.world.twists[:, 0], self.world.twists[:, 1]
        self._angle[:, 0] += dt * (v - 0.5 * b * w) / r
        self._angle[:, 1] += dt * (v + 0.5 * b * w) / r

    def contacts(self):
        return self.world.contacts()

    def _camera_pose(self, index: int, mount: np.ndarray) -> tuple:
        x, y, th = self.world.poses[index]
        c, s = math.cos(th), math.sin(th)
        return (x + c * mount[0] - s * mount[1], y + s * mount[0] + c * mount[1], th + mount[2])

    def render(self, index: int, camera_name: str) -> np.ndarray:
        cam = self.cameras[(index, camera_name)]
        pose = self._camera_pose(index, self._mounts[(index, camera_name)])
        p = self.world.poses
        others = [(int(self.ids[k]), p[k, 0], p[k, 1], p[k, 2]) for k in range(len(self.ids)) if k != index]
        return cam.render(pose, others, self.radius)

    def close(self) -> None:
        pass


def models_by_name(sc, camera_model) -> dict:
    """Camera name (cam<k>) -> its camera model: the scenario's own camera_info for that
    camera (``sensor.cameras[k].camera_info``, model: vision), else ``camera_model``. The
    names of camera_setup's mounts that have no model of their own are absent."""
    vision = sc.vision
    own = list(getattr(vision, "camera_models", None) or []) if vision is not None else []
    return {f"cam{k}": m for k, m in enumerate(own) if m is not None}


def make_backend(sc, ids, poses, cameras, spec, camera_model, mounts):
    """The scenario's world (``world:`` kinematic or mujoco) for robots `ids` at `poses`,
    with `cameras` [(index, name, mount)]; `mounts` is every distinct mount (MuJoCo gives
    each robot all of them, named cam0, cam1, ...; each follower renders its own)."""
    from formation.sim.mujoco.world import driving_region  # noqa: PLC0415 (no MuJoCo import)

    if sc.world is not None:
        from formation.sim.mujoco import MujocoWorld  # noqa: PLC0415

        vision = sc.vision
        own = models_by_name(sc, camera_model)
        return MujocoWorld(ids, poses, [sc.limits] * len(ids), config=sc.world, spec=spec,
                           camera_model=camera_model, mounts=mounts,
                           camera_models=[own.get(f"cam{k}", camera_model) for k in range(len(mounts))],
                           camera_height=getattr(vision, "camera_height", None),
                           region=driving_region(sc, poses), seed=sc.seed)
    from formation.sim.mujoco.config import DriveParams  # noqa: PLC0415

    x0, x1, y0, y1 = driving_region(sc, poses)
    margin = 3.0
    room = (x0 - margin, x1 + margin, y0 - margin, y1 + margin, 2.6)
    return KinematicBackend(ids, poses, [sc.limits] * len(ids), DriveParams(), cameras, spec,
                            camera_model, room, seed=sc.seed, camera_models=models_by_name(sc, camera_model))


def drive_of(sc):
    """The drive (wheel radius, track) the world simulates: the robots' configs say the same."""
    from formation.sim.mujoco.config import DriveParams  # noqa: PLC0415

    return sc.world.drive if sc.world is not None else DriveParams()


#: camera layouts of a follower when the scenario has no ``sensor: {model: vision}``
CAMERA_LAYOUTS = ("all_round", "one")
#: all_round: cameras 45 deg apart on a 0.1 m circle (diamond_mujoco's), 62 deg each
ALL_ROUND = 8
#: [px] focal length of the `one` layout's camera at VGA: 90 deg across
WIDE_FOCAL_PX = 320.0


def camera_setup(sc, layout: str = "all_round"):
    """(camera model, every distinct mount, {follower: [(name, mount)]}).

    ``sensor: {model: vision}``'s cameras and camera model, on every follower. Without
    it: ``all_round``, eight VGA cameras of 62 deg (f = 525 px) 45 deg apart, as the
    built-in diamond_mujoco has, so that a follower sees its leader from any start and
    to about 4 m; ``one``, a single 90 deg camera (f = 320 px) at the robot's centre aimed
    where its leader is while it holds its slot, wrap(phi_d + pi) from its heading (30 deg
    right for phi_d = 150 deg): a 62 deg camera looking ahead would have that leader at the
    edge of its view. Mount names follow the MuJoCo world's: cam<index in mounts>."""
    from formation.render import CameraModel  # noqa: PLC0415

    if layout not in CAMERA_LAYOUTS:
        raise ValueError(f"camera layout must be one of {CAMERA_LAYOUTS}, got {layout!r}")
    vision = sc.vision
    model = None
    if sc.world is not None and sc.world.camera_info:
        from formation.sim.mujoco.config import camera_from_info  # noqa: PLC0415

        model = camera_from_info(sc.world.camera_info)
    if vision is not None:
        model = model or getattr(vision, "camera", None) or CameraModel()
        mounts = [tuple(float(v) for v in m) for m in vision.cameras]
        per = {f: [(f"cam{k}", m) for k, m in enumerate(mounts)] for f in sc.follower_ids}
        return model, mounts, per
    if layout == "all_round":
        model = model or CameraModel()
        mounts = []
        for k in range(ALL_ROUND):
            a = 2 * math.pi * k / ALL_ROUND
            mounts.append((round(0.1 * math.cos(a), 9), round(0.1 * math.sin(a), 9),
                           round(math.remainder(a, 2 * math.pi), 9)))
        per = {f: [(f"cam{k}", m) for k, m in enumerate(mounts)] for f in sc.follower_ids}
        return model, mounts, per
    model = model or CameraModel(fx=WIDE_FOCAL_PX, fy=WIDE_FOCAL_PX)
    mounts, per = [], {}
    slot = {e.follower: e for e in sc.edges}
    for f in sc.follower_ids:
        m = (0.0, 0.0, round(math.remainder(slot[f].phi + math.pi, 2 * math.pi), 9))
        if m not in mounts:
            mounts.append(m)
        per[f] = [(f"cam{mounts.index(m)}", m)]
    return model, mounts, per
