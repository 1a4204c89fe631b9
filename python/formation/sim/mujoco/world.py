"""MujocoWorld: N differential-drive robots in a MuJoCo room, with World's interface.

See the package docstring (formation/sim/mujoco/__init__.py) for the interface.
"""

from __future__ import annotations

import math
import os

import numpy as np

from formation.sim import geometry as geo
from formation.sim.mujoco.camera import Lens
from formation.sim.mujoco.config import DriveParams, MujocoConfig
from formation.sim.mujoco.model import CameraSpec, actuators_xml, mark_assets, mark_mesh_xml, robot_xml
from formation.sim.mujoco.room import Room, room_for, room_xml
from formation.sim.vision import per_mount_models
from formation.sim.world import ROBOT_RADIUS_M, ActuatorLimits, neighbour_pairs

#: [s] the robots settle on their wheels and casters this long before time 0
SETTLE_S = 0.2
#: [s] longest stretch over which advance() measures the peak accelerations
PEAK_WINDOW_S = 0.01
#: [m] nearest distance the cameras render (the observer's own body is hidden anyway)
Z_NEAR = 0.02


def _import_mujoco():
    # EGL renders without a display (Mesa's software rasteriser on a headless machine);
    # a user's own MUJOCO_GL (glfw, osmesa) wins
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco  # noqa: PLC0415
    except ImportError as exc:
        from formation.errors import UserError  # noqa: PLC0415

        raise UserError("world: mujoco needs the optional extra: pip install 'formation[mujoco]' "
                        f"(import mujoco failed: {exc})") from None
    return mujoco


def _yaw_from_quat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class MujocoWorld:
    """True state of N robots simulated by MuJoCo, with the interface of
    :class:`formation.sim.world.World` plus wheel-level access for SIL."""

    def __init__(self, ids, poses, limits: list[ActuatorLimits], radius: float = ROBOT_RADIUS_M,
                 twists=None, *, config: MujocoConfig | None = None, spec=None, camera_model=None,
                 mounts=((0.0, 0.0, 0.0),), camera_height: float | None = None, region=None, seed: int = 0,
                 camera_names=None, camera_models=None):
        import formation_cpp as fc  # noqa: PLC0415
        from formation.render import CameraModel  # noqa: PLC0415

        mujoco = self._mj = _import_mujoco()
        self.config = config or MujocoConfig()
        self.drive: DriveParams = self.config.drive
        self.drive.check()
        self.ids = np.asarray(ids, dtype=np.int64)
        start = np.array(poses, dtype=float).reshape(-1, 3)
        n = len(self.ids)
        if len(start) != n or len(limits) != n:
            raise ValueError("ids, poses and limits must have one entry per robot")
        self.radius = float(radius)
        self.spec = spec if spec is not None else fc.MarkSpec()
        self.camera_model = camera_model if camera_model is not None else CameraModel()
        # per mount its own model (camera_models[k], None: camera_model); one lens per model
        models = per_mount_models(camera_models, len(mounts), self.camera_model)
        lenses: dict = {}
        mount_lenses = [lenses.setdefault(id(m), Lens(m)) for m in models]
        self.lens = mount_lenses[0]
        height = camera_height if camera_height is not None else self.spec.base_height_m + 0.5 * self.spec.height_m
        names = list(camera_names) if camera_names is not None else [f"cam{k}" for k in range(len(mounts))]
        if len(names) != len(mounts) or len(set(names)) != len(names) or not all(
                isinstance(x, str) and x.replace("_", "").isalnum() for x in names):
            raise ValueError(f"camera_names: one distinct name (letters, digits, _) per mount, got {names!r}")
        self.cameras = [CameraSpec(name, float(x), float(y), float(yaw), float(height), lens.model,
                                   lens.render_size, lens.principal)
                        for name, (x, y, yaw), lens in zip(names, mounts, mount_lenses)]
        self._lens = {c.name: lens for c, lens in zip(self.cameras, mount_lenses)}
        lim = np.array([[l.v_min, l.v_max, l.omega_max, l.a_max, l.alpha_max] for l in limits], float)
        self.v_min, self.v_max, self.omega_max, self.a_max, self.alpha_max = lim.T
        if region is None:
            region = (start[:, 0].min() - 1, start[:, 0].max() + 1, start[:, 1].min() - 1, start[:, 1].max() + 1)
        self.room: Room = room_for(*region, self.config.room_margin)
        self.seed = int(self.config.seed if self.config.seed is not None else seed)
        xml, assets = self._xml(start, region)
        self.model = m = mujoco.MjModel.from_xml_string(xml, assets)
        self.data = mujoco.MjData(m)
        self._index(mujoco)
        self._noise_rng = np.random.default_rng(self.seed)
        self._renderers: dict = {}
        self.peak_accel = np.zeros(n)
        self.peak_alpha = np.zeros(n)
        self.time = 0.0
        self._setpoint = np.zeros((n, 2))      # the drive's ramped (v, omega) set-point
        mujoco.mj_forward(m, self.data)
        self._settle(twists)

    @classmethod
    def from_scenario(cls, sc, ids, poses) -> "MujocoWorld":
        """The world of a scenario with ``world: mujoco``: its drive, room and seed, the
        cameras of ``sensor: {model: vision}`` (default one forward at the centre), each with
        its own ``camera_info`` if it gives one, else the camera model of
        ``world.camera_info`` (default VGA, f = 525 px)."""
        from formation.sim.mujoco.config import camera_from_info  # noqa: PLC0415

        cfg = sc.world if sc.world is not None else MujocoConfig()
        vision = sc.vision
        model = camera_from_info(cfg.camera_info) if cfg.camera_info else getattr(vision, "camera", None)
        return cls(ids, poses, [sc.limits] * len(ids), config=cfg, camera_model=model,
                   camera_models=getattr(vision, "camera_models", None) or None,
                   mounts=vision.cameras if vision is not None else ((0.0, 0.0, 0.0),),
                   camera_height=getattr(vision, "camera_height", None), region=driving_region(sc, poses),
                   seed=sc.seed)

    # ------------------------------------------------------------------ construction
    def _xml(self, start, region):
        rng = np.random.default_rng(self.seed)
        room_assets, room_body, files = room_xml(self.room, region, rng, self.config.clutter, self.config.posters)
        mark_xml = []
        for rid in self.ids:
            x, f = mark_assets(int(rid), self.spec)
            mark_xml.append(x)
            files.update(f)
        robots = "".join(robot_xml(int(rid), p, self.drive, self.spec, self.radius, self.cameras)
                         for rid, p in zip(self.ids, start))
        acts = "".join(actuators_xml(int(rid), self.drive) for rid in self.ids)
        ext = self.room.extent + 1.0
        cx, cy = self.room.centre
        w = max(c.render_size[0] for c in self.cameras)
        h = max(c.render_size[1] for c in self.cameras)
        xml = (f'<mujoco model="formation"><compiler angle="radian"/>'
               f'<option timestep="{self.config.timestep:.6g}" integrator="implicitfast"/>'
               f'<statistic extent="{ext:.6g}" center="{cx:.6g} {cy:.6g} 0.5"/>'
               f'<visual><global offwidth="{max(w, 640)}" offheight="{max(h, 480)}"/>'
               f'<quality shadowsize="0" offsamples="{int(self.config.msaa_samples)}"/>'
               f'<map znear="{Z_NEAR / ext:.6g}" zfar="3"/>'
               '<headlight ambient="0.45 0.45 0.45" diffuse="0.15 0.15 0.15" specular="0 0 0"/></visual>'
               f'<asset>{mark_mesh_xml(self.spec)}{"".join(mark_xml)}{room_assets}</asset>'
               f'<worldbody>{room_body}{robots}</worldbody><actuator>{acts}</actuator></mujoco>')
        return xml, files

    def _index(self, mujoco):
        m = self.model
        jid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
        aid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)  # noqa: E731
        roots = [jid(f"robot{r}_root") for r in self.ids]
        self._qadr = np.array([m.jnt_qposadr[j] for j in roots])
        self._vadr = np.array([m.jnt_dofadr[j] for j in roots])
        wheels = [[jid(f"robot{r}_{s}") for s in ("left", "right")] for r in self.ids]
        self._wq = np.array([[m.jnt_qposadr[j] for j in w] for w in wheels])
        self._wv = np.array([[m.jnt_dofadr[j] for j in w] for w in wheels])
        self._act = np.array([[aid(f"robot{r}_{s}") for s in ("left", "right")] for r in self.ids])
        body_root = np.asarray(m.body_rootid)
        root_body = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"robot{r}") for r in self.ids]
        self._geoms = [np.nonzero(body_root[m.geom_bodyid] == b)[0] for b in root_body]
        self._cam_id = {(k, c.name): mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, f"robot{r}_{c.name}")
                        for k, r in enumerate(self.ids) for c in self.cameras}

    def _settle(self, twists):
        """Lets the robots sink into their contacts, then starts the clock at 0 with the
        given twists (N, 2) [v, omega] as velocities and set-points."""
        self._run(SETTLE_S)
        if twists is not None:
            tw = np.array(twists, dtype=float).reshape(-1, 2)
            th = self.poses[:, 2]
            d = self.data
            d.qvel[self._vadr] = tw[:, 0] * np.cos(th)
            d.qvel[self._vadr + 1] = tw[:, 0] * np.sin(th)
            d.qvel[self._vadr + 5] = tw[:, 1]
            wl, wr = self.drive.wheel_targets(tw[:, 0], tw[:, 1])
            d.qvel[self._wv[:, 0]], d.qvel[self._wv[:, 1]] = wl, wr
            self._setpoint[:] = tw
            self._apply_setpoint()
        self.peak_accel[:] = 0.0
        self.peak_alpha[:] = 0.0

    # ------------------------------------------------------------------ state
    @property
    def n(self) -> int:
        return len(self.ids)

    @property
    def poses(self) -> np.ndarray:
        """(N, 3) [x m, y m, theta rad] of each robot's centre on the floor."""
        q = self.data.qpos
        quat = q[self._qadr[:, None] + np.arange(3, 7)]
        return np.stack([q[self._qadr], q[self._qadr + 1], geo.wrap_pi(_yaw_from_quat(quat))], -1)

    @property
    def twists(self) -> np.ndarray:
        """(N, 2) [v m/s along the heading, omega rad/s about the vertical]."""
        q, qv = self.data.qpos, self.data.qvel
        quat = q[self._qadr[:, None] + np.arange(3, 7)]
        th = _yaw_from_quat(quat)
        v = qv[self._vadr] * np.cos(th) + qv[self._vadr + 1] * np.sin(th)
        # a free joint's angular velocity is in the body frame: the world z component
        w, x, y, _z = quat.T
        zrow = np.stack([2 * (x * quat[:, 3] - w * y), 2 * (y * quat[:, 3] + w * x), 1 - 2 * (x * x + y * y)], -1)
        omega = (zrow * qv[self._vadr[:, None] + np.arange(3, 6)]).sum(-1)
        return np.stack([v, omega], -1)

    # ------------------------------------------------------------------ stepping
    def _run(self, duration: float) -> None:
        """Physics only, for ``duration`` [s] in equal steps of at most config.timestep."""
        if duration <= 0:
            return
        k = max(1, int(math.ceil(duration / self.config.timestep - 1e-9)))
        self.model.opt.timestep = duration / k
        self._mj.mj_step(self.model, self.data, nstep=k)

    def _measured(self, before: np.ndarray, h: float) -> np.ndarray:
        now = self.twists
        np.maximum(self.peak_accel, np.abs(now[:, 0] - before[:, 0]) / h, out=self.peak_accel)
        np.maximum(self.peak_alpha, np.abs(now[:, 1] - before[:, 1]) / h, out=self.peak_alpha)
        return now

    def _apply_setpoint(self) -> None:
        wl, wr = self.drive.wheel_targets(self._setpoint[:, 0], self._setpoint[:, 1])
        self.data.ctrl[self._act[:, 0]] = wl
        self.data.ctrl[self._act[:, 1]] = wr

    def step(self, commands: np.ndarray, dt: float, substeps: int = 10) -> None:
        """Advances by dt [s] with commands (N, 2) [v, omega] held over it. The drive ramps
        its set-point towards each command at a_max and alpha_max per substep (an ODrive's
        velocity ramp), within the velocity limits, and turns it into wheel speeds through
        the wheel radius and track; the wheels' torque limits and friction do the rest."""
        cmd = np.asarray(commands, dtype=float)
        cmd = np.where(np.isfinite(cmd), cmd, 0.0)   # a broken command brakes, as World
        target = np.stack([np.clip(cmd[:, 0], self.v_min, self.v_max),
                           np.clip(cmd[:, 1], -self.omega_max, self.omega_max)], -1)
        h = dt / substeps
        step_max = np.stack([self.a_max, self.alpha_max], -1) * h
        before = self.twists
        for _ in range(substeps):
            self._setpoint += np.clip(target - self._setpoint, -step_max, step_max)
            self._apply_setpoint()
            self._run(h)
            before = self._measured(before, h)
        self.time += dt

    def set_wheel_targets(self, index: int, left_rad_s: float, right_rad_s: float) -> None:
        """Wheel speed set-points [rad/s] of robot ``index`` (positive rolls forward), held
        until changed; the velocity loop reaches them within its torque limit."""
        vals = np.array([left_rad_s, right_rad_s], dtype=float)
        if not np.isfinite(vals).all():
            raise ValueError(f"set_wheel_targets: left_rad_s and right_rad_s must be finite, got {tuple(vals)}")
        self.data.ctrl[self._act[index]] = vals
        r, s = self.drive.wheel_radius, self.drive.wheel_separation
        self._setpoint[index] = (0.5 * r * (vals[0] + vals[1]), r * (vals[1] - vals[0]) / s)

    def wheel_states(self, index: int):
        """((left, right) angle [rad], (left, right) speed [rad/s]) of robot ``index``'s
        wheels, as encoders give them (positive forward)."""
        q, qv = self.data.qpos, self.data.qvel
        return ((float(q[self._wq[index, 0]]), float(q[self._wq[index, 1]])),
                (float(qv[self._wv[index, 0]]), float(qv[self._wv[index, 1]])))

    def advance(self, dt: float) -> None:
        """Physics only for dt [s] with the wheel set-points as they are (no command
        conversion, no ramp): what a SIL world calls between motor messages."""
        if not (math.isfinite(dt) and dt >= 0):
            raise ValueError(f"advance: dt must be finite and >= 0, got {dt}")
        chunks = max(1, int(math.ceil(dt / PEAK_WINDOW_S - 1e-9)))
        before = self.twists
        for _ in range(chunks):
            self._run(dt / chunks)
            before = self._measured(before, dt / chunks)
        self.time += dt

    # ------------------------------------------------------------------ contacts, images
    def contacts(self, pair_radius: float | None = None):
        """As World.contacts: pairs (i < j) closer than one diameter, and every robot's
        nearest distance [m] (inf beyond ``pair_radius``, default 4 diameters)."""
        r = pair_radius if pair_radius is not None else 8.0 * self.radius
        poses = self.poses
        i, j = neighbour_pairs(poses[:, :2], r)
        d = np.hypot(*(poses[j, :2] - poses[i, :2]).T) if len(i) else np.zeros(0)
        nearest = np.full(self.n, np.inf)
        if len(i):
            np.minimum.at(nearest, i, d)
        hit = (d < 2.0 * self.radius) & (i < j)
        return np.stack([i[hit], j[hit]], -1), nearest

    def _renderer(self, size):
        if size not in self._renderers:
            self._renderers[size] = self._mj.Renderer(self.model, size[1], size[0])
        return self._renderers[size]

    def render(self, index: int, camera_name: str | None = None, rng: np.random.Generator | None = None) -> np.ndarray:
        """BGR uint8 (height, width, 3): what robot ``index``'s camera ``camera_name``
        (default its first) sees now, lens distortion and sensor noise applied; the robot's
        own body is not drawn. ``rng`` draws the noise (default: the world's own stream)."""
        name = camera_name or self.cameras[0].name
        cam = self._cam_id.get((int(index), name))
        if cam is None:
            raise ValueError(f"render: robot index {index} has no camera {name!r} "
                             f"(cameras: {', '.join(c.name for c in self.cameras)}; indices 0..{self.n - 1})")
        m = self.model
        own = self._geoms[index]
        alpha = m.geom_rgba[own, 3].copy()
        m.geom_rgba[own, 3] = 0.0        # MuJoCo skips geoms with alpha 0
        try:
            lens = self._lens[name]
            r = self._renderer(lens.render_size)
            r.update_scene(self.data, camera=cam)
            rgb = r.render()
        finally:
            m.geom_rgba[own, 3] = alpha
        image = lens.apply(np.ascontiguousarray(rgb[..., ::-1]))
        return self._noise(image, rng or self._noise_rng)

    def _noise(self, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        sigma = self.config.image_noise
        if sigma <= 0:
            return image
        import cv2  # noqa: PLC0415

        cv2.setRNGSeed(int(rng.integers(0, 2**31 - 1)))
        noise = np.empty(image.shape, np.int16)
        cv2.randn(noise, 0.0, sigma)
        return cv2.add(image, noise, dtype=cv2.CV_8U)

    def close(self) -> None:
        """Frees the renderers' GL contexts (also done when the world is collected)."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


def driving_region(sc, poses) -> tuple[float, float, float, float]:
    """(x_lo, x_hi, y_lo, y_hi) [m] that a scenario's robots are expected to drive in: the
    leader's scripted path from its start, every start pose, widened by the formation's
    reach (the longest chain of slot distances) plus a robot radius."""
    period = 0.05
    lead = np.asarray(poses[0], dtype=float)
    pts = [lead[:2]]
    for k in range(int(math.ceil(sc.duration / period))):
        v, w = sc.leader_path.twist_at(k * period)
        lead = np.asarray(geo.predict(lead, np.array([v, w]), period), dtype=float)
        pts.append(lead[:2])
    path = np.array(pts)
    start = np.array(poses, dtype=float).reshape(-1, 3)[:, :2]
    from formation.sim.scenario import follower_depths  # noqa: PLC0415

    reach = 0.0
    for _, edges in sc.phases():
        depth = max(follower_depths(edges, sc.leader_id).values())
        reach = max(reach, depth * max(e.l for e in edges))
    reach += ROBOT_RADIUS_M
    lo = np.minimum(path.min(0) - reach, start.min(0) - ROBOT_RADIUS_M)
    hi = np.maximum(path.max(0) + reach, start.max(0) + ROBOT_RADIUS_M)
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])
