"""Random rooms for the physically based renderer: geometry, lights, materials, camera.

A scene is a plain ``PbrScene`` (JSON-able through ``dataclasses.asdict``) drawn from a
seed by ``random_scene``; ``formation.pbr.render`` turns it into a Mitsuba 3 scene. Its
rooms, clutter and camera model are written for this renderer, independently of
``formation.render``; only the conventions are shared (docs/conventions.md): world z
up, a robot's mark on a cylinder of radius r around its axis from ``base_height_m`` to
``base_height_m + height_m``, texture column u facing azimuth 2 pi (u + 0.5) / W
counter-clockwise from the robot's +x, row 0 on top.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

TAU = 2.0 * math.pi


@dataclass
class PbrCamera:
    """Pinhole + plumb_bob (as ``formation_cpp.Camera``), level, and its motion during
    the exposure: the pose at mid-exposure is (x, y, z, yaw); it moves at ``v`` [m/s]
    along its yaw and turns at ``omega`` [rad/s] over ``exposure_s``."""

    f: float = 525.0  # [px] fx = fy
    width: int = 640  # [px]
    height: int = 480  # [px]
    dist: tuple = (0.0, 0.0, 0.0, 0.0, 0.0)  # k1, k2, p1, p2, k3
    x: float = 0.0  # [m] world
    y: float = 0.0  # [m]
    z: float = 0.45  # [m] optical centre height
    yaw: float = 0.0  # [rad]
    v: float = 0.0  # [m/s]
    omega: float = 0.0  # [rad/s]
    exposure_s: float = 0.01  # [s]

    @property
    def cx(self):
        return (self.width - 1) / 2.0  # Mitsuba's film centre in OpenCV pixel coordinates

    @property
    def cy(self):
        return (self.height - 1) / 2.0

    def pose_at(self, t):
        """(x, y, yaw) at time t [s] from mid-exposure (exact arc of the unicycle)."""
        if abs(self.omega) < 1e-9:
            return (self.x + self.v * t * math.cos(self.yaw), self.y + self.v * t * math.sin(self.yaw), self.yaw)
        yaw_t = self.yaw + self.omega * t
        r = self.v / self.omega
        return (self.x + r * (math.sin(yaw_t) - math.sin(self.yaw)),
                self.y - r * (math.cos(yaw_t) - math.cos(self.yaw)), yaw_t)

    def to_fc(self):
        import formation_cpp as fc

        return fc.Camera(fx=self.f, fy=self.f, cx=self.cx, cy=self.cy, width=self.width,
                         height=self.height, dist=list(self.dist))


@dataclass
class PbrRobot:
    id: int
    x: float  # [m] world
    y: float  # [m]
    theta: float  # [rad] heading
    body_radius: float = 0.18  # [m]
    body_rgb: tuple = (0.05, 0.05, 0.05)  # linear albedo
    gloss_alpha: float = 0.15  # roughplastic roughness; 0: smooth plastic (laminated print)


@dataclass
class PbrBox:
    """Clutter: a box (yawed), an open bin (cylinder) or a poster (a thin panel on a wall)."""

    kind: str  # "box", "bin", "poster"
    centre: tuple  # [m] world (x, y, z of the centre)
    size: tuple  # [m] box: full extents (x, y, z) before yaw; bin: (radius, radius, height); poster: (w, h, 0)
    yaw: float = 0.0  # [rad]; poster: its inward normal's direction
    texture_seed: int = 0


@dataclass
class PbrLight:
    kind: str  # "area" (a ceiling panel facing down) or "point"
    position: tuple  # [m]
    size: tuple = (0.5, 0.5)  # [m] area panel
    rgb: tuple = (1.0, 1.0, 1.0)  # linear colour
    power: float = 1.0  # area: radiance scale; point: intensity [W/sr]-ish


@dataclass
class PbrSensor:
    """What happens after the lens, in numpy (formation.pbr.sensor)."""

    ev_bias: float = 0.0  # [stops] auto-exposure error
    vignette: float = 0.3  # relative fall-off at the image corner
    wb_error: tuple = (1.0, 1.0, 1.0)  # residual white balance gains (R, G, B)
    full_well: float = 4000.0  # [e-] at raw saturation: shot noise
    read_noise: float = 3.0  # [e-]
    gamma: float = 2.2  # response curve's gamma
    contrast: float = 0.15  # S-curve strength on top of the gamma
    sharpen: float = 0.0  # unsharp mask amount
    jpeg_quality: int = 90


@dataclass
class PbrScene:
    seed: int
    room: tuple  # x_min, x_max, y_min, y_max, height [m]
    wall_seeds: tuple  # texture seeds: floor, ceiling, 4 walls
    camera: PbrCamera = field(default_factory=PbrCamera)
    robots: list = field(default_factory=list)
    clutter: list = field(default_factory=list)
    lights: list = field(default_factory=list)
    sensor: PbrSensor = field(default_factory=PbrSensor)
    spp: int = 8  # samples per pixel over the whole exposure
    subframes: int = 2  # camera poses along the motion (motion blur)
    max_depth: int = 4  # path length: three bounces of inter-reflection


def random_distortion(rng):
    """Plumb_bob coefficients of a typical small-board lens (barrel mostly)."""
    if rng.random() < 0.3:
        return (0.0, 0.0, 0.0, 0.0, 0.0)
    k1 = float(rng.uniform(-0.2, 0.05))
    return (k1, float(rng.uniform(-0.03, 0.08) * (1 if k1 < 0 else -1)), float(rng.uniform(-8e-4, 8e-4)),
            float(rng.uniform(-8e-4, 8e-4)), 0.0)


def _inside(room, x, y, margin):
    return room[0] + margin < x < room[1] - margin and room[2] + margin < y < room[3] - margin


def _place_robots(rng, sc, spec, n):
    """n robots in view, 0.5-4.5 m away; some half behind another or at the border."""
    cam = sc.camera
    half_fov = math.atan((cam.width / 2) / cam.f)
    ids = rng.choice(256, size=n, replace=False)
    for rid in ids:
        for _ in range(30):
            mode = rng.random()
            d = float(rng.uniform(0.5, 4.5))
            if mode < 0.25 and sc.robots:  # partly behind another robot
                o = sc.robots[int(rng.integers(len(sc.robots)))]
                do = math.hypot(o.x - cam.x, o.y - cam.y)
                bo = math.atan2(o.y - cam.y, o.x - cam.x) - cam.yaw
                d = do + float(rng.uniform(0.6, 2.0))
                b = bo + float(rng.choice([-1, 1]) * rng.uniform(0.4, 1.4)) * (o.body_radius + spec.radius_m) / d
            elif mode < 0.4:  # at the image border
                b = float(rng.choice([-1, 1])) * half_fov * float(rng.uniform(0.85, 1.05))
            else:
                b = float(rng.uniform(-0.85, 0.85)) * half_fov
            wb = cam.yaw + b
            x, y = cam.x + d * math.cos(wb), cam.y + d * math.sin(wb)
            if not _inside(sc.room, x, y, 0.35):
                continue
            body_r = float(rng.uniform(0.12, 0.2))
            if any(math.hypot(x - o.x, y - o.y) < body_r + o.body_radius + 0.05 for o in sc.robots):
                continue
            grey = float(rng.uniform(0.02, 0.3))
            body = tuple(float(c) for c in np.clip(grey * rng.uniform(0.7, 1.3, 3), 0, 1))
            gloss = 0.0 if rng.random() < 0.3 else float(rng.uniform(0.05, 0.35))
            sc.robots.append(PbrRobot(int(rid), x, y, float(rng.uniform(0, TAU)), body_r, body, gloss))
            break


def _clear_of_robots(sc, x, y, reach):
    cam = sc.camera
    if math.hypot(x - cam.x, y - cam.y) < reach + 0.5:
        return False
    return all(math.hypot(x - r.x, y - r.y) > reach + r.body_radius + 0.1 for r in sc.robots)


def _place_clutter(rng, sc):
    x0, x1, y0, y1, zc = sc.room
    for _ in range(int(rng.integers(4, 12))):
        kind = "box" if rng.random() < 0.7 else "bin"
        cx, cy = float(rng.uniform(x0 + 0.4, x1 - 0.4)), float(rng.uniform(y0 + 0.4, y1 - 0.4))
        if kind == "box":
            s = (float(rng.uniform(0.15, 0.8)), float(rng.uniform(0.15, 0.8)), float(rng.uniform(0.1, 1.2)))
            reach = 0.5 * math.hypot(s[0], s[1])
            item = PbrBox("box", (cx, cy, s[2] / 2), s, float(rng.uniform(0, TAU)), int(rng.integers(1 << 30)))
        else:
            r, h = float(rng.uniform(0.1, 0.25)), float(rng.uniform(0.2, 0.7))
            reach = r
            item = PbrBox("bin", (cx, cy, h / 2), (r, r, h), 0.0, int(rng.integers(1 << 30)))
        if _clear_of_robots(sc, cx, cy, reach):
            sc.clutter.append(item)
    for _ in range(int(rng.integers(3, 9))):  # posters on the walls, at mark height and above
        wall = int(rng.integers(4))
        w, h = float(rng.uniform(0.2, 1.2)), float(rng.uniform(0.15, 0.9))
        z = float(rng.uniform(0.1 + h / 2, 1.6))
        if wall < 2:
            x = x1 - 0.005 if wall == 0 else x0 + 0.005
            c, yaw = (x, float(rng.uniform(y0 + w, y1 - w)), z), (math.pi if wall == 0 else 0.0)
        else:
            y = y1 - 0.005 if wall == 2 else y0 + 0.005
            c, yaw = (float(rng.uniform(x0 + w, x1 - w)), y, z), (-math.pi / 2 if wall == 2 else math.pi / 2)
        sc.clutter.append(PbrBox("poster", c, (w, h, 0.0), yaw, int(rng.integers(1 << 30))))


def _place_lights(rng, sc):
    x0, x1, y0, y1, zc = sc.room
    for _ in range(int(rng.integers(1, 4))):
        warm = float(rng.uniform(-1, 1))
        rgb = (1.0 + 0.15 * warm, 1.0, 1.0 - 0.25 * warm)
        sc.lights.append(PbrLight("area", (float(rng.uniform(x0 + 0.6, x1 - 0.6)), float(rng.uniform(y0 + 0.6, y1 - 0.6)),
                                           zc - 0.01), (float(rng.uniform(0.3, 1.2)), float(rng.uniform(0.3, 1.2))),
                                  rgb, float(rng.uniform(3.0, 12.0))))
    for _ in range(int(rng.integers(0, 3))):
        sc.lights.append(PbrLight("point", (float(rng.uniform(x0 + 0.3, x1 - 0.3)), float(rng.uniform(y0 + 0.3, y1 - 0.3)),
                                            float(rng.uniform(0.6, zc - 0.2))), rgb=(1.0, 0.95, 0.85),
                                  power=float(rng.uniform(0.5, 4.0))))


def _random_sensor(rng):
    return PbrSensor(ev_bias=float(rng.normal(0.0, 0.4)), vignette=float(rng.uniform(0.1, 0.5)),
                     wb_error=tuple(float(g) for g in rng.uniform(0.92, 1.08, 3)),
                     full_well=float(rng.uniform(1500, 8000)), read_noise=float(rng.uniform(1.5, 6.0)),
                     gamma=float(rng.uniform(1.8, 2.6)), contrast=float(rng.uniform(0.0, 0.35)),
                     sharpen=float(rng.uniform(0.0, 0.6)) if rng.random() < 0.5 else 0.0,
                     jpeg_quality=int(rng.integers(70, 96)))


def random_scene(seed, spec, n_robots=None, spp=8, subframes=2, f=None):
    """The scene of one seed: a room with its own textures, clutter, 1-3 ceiling panels
    and up to 2 bare bulbs, 1-4 robots in view, a moving, level camera."""
    rng = np.random.default_rng([seed, 0xB5])
    room = (-float(rng.uniform(1.5, 3.5)), float(rng.uniform(5.0, 8.0)), -float(rng.uniform(2.5, 4.5)),
            float(rng.uniform(2.5, 4.5)), float(rng.uniform(2.4, 3.2)))
    f = float(rng.uniform(505, 545)) if f is None else float(f)
    cam = PbrCamera(f=f, dist=random_distortion(rng), x=float(rng.uniform(room[0] + 0.4, 0.3)),
                    y=float(rng.uniform(room[2] + 1.2, room[3] - 1.2)),
                    z=float(spec.base_height_m + spec.height_m * rng.uniform(-0.25, 1.5)),
                    yaw=float(rng.uniform(-0.5, 0.5)), v=float(rng.uniform(0.0, 0.5)),
                    omega=float(rng.normal(0.0, 0.25)), exposure_s=float(rng.uniform(0.003, 0.015)))
    sc = PbrScene(seed=int(seed), room=room, wall_seeds=tuple(int(s) for s in rng.integers(1 << 30, size=6)),
                  camera=cam, sensor=_random_sensor(rng), spp=int(spp), subframes=int(subframes))
    _place_robots(rng, sc, spec, int(rng.integers(1, 5)) if n_robots is None else int(n_robots))
    _place_clutter(rng, sc)
    _place_lights(rng, sc)
    return sc


def scene_from_dict(d):
    """The inverse of dataclasses.asdict(PbrScene)."""
    d = dict(d)
    d["camera"] = PbrCamera(**d["camera"])
    d["robots"] = [PbrRobot(**r) for r in d["robots"]]
    d["clutter"] = [PbrBox(**b) for b in d["clutter"]]
    d["lights"] = [PbrLight(**x) for x in d["lights"]]
    d["sensor"] = PbrSensor(**d["sensor"])
    for k in ("room", "wall_seeds"):
        d[k] = tuple(d[k])
    return PbrScene(**d)


def plain_scene(spec, mark_id=7, distance=1.5, azimuth=0.0, width=640, height=480, spp=8):
    """One robot straight ahead at `distance` [m], seen from `azimuth` [rad], in a plain
    lit room: no motion, no distortion, a mild sensor (the renderer's own checks)."""
    f = 525.0 * width / 640.0
    cam = PbrCamera(f=f, width=width, height=height, z=spec.base_height_m + spec.height_m / 2)
    sc = PbrScene(seed=1, room=(-2.0, 4.0, -2.5, 2.5, 2.6), wall_seeds=(0, 1, 2, 3, 4, 5), camera=cam,
                  sensor=PbrSensor(ev_bias=0.0, vignette=0.1, full_well=20000.0, read_noise=1.0, jpeg_quality=95),
                  spp=int(spp), subframes=1)
    sc.robots = [PbrRobot(int(mark_id), distance, 0.0, math.pi - azimuth)]
    sc.lights = [PbrLight("area", (0.5, 0.0, 2.59), (1.0, 1.0), power=8.0)]
    return sc
