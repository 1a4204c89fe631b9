"""Camera frames of the kinematic SIL world: the robots ray-cast over a rendered room.

:mod:`formation.render` casts every pixel of the room, which costs about 0.2-1 s per VGA
frame here: too slow for a closed loop near real time. A SIL camera therefore renders its
room once (``formation.render`` from the camera's start pose, without robots), and each
frame casts only the pixels where a robot can be: the rays of the robot's bounding box,
supersampled, against each robot's body cylinder and its mark cylinder (the generator's
own texture, ``formation_cpp.mark_texture``, at its true radius and height), with the
nearest hit winning (robots hide each other) and Lambert shading from the room's light.
Edges are area-averaged over the supersamples, then the robot's region is blurred and
the frame gets sensor noise. The background does not follow the camera: the detector
reads marks, and a static room is enough to give it clutter to reject.

A frame costs a few milliseconds per robot in view. The MuJoCo world
(``world: mujoco``) renders the whole scene instead.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

TAU = 2.0 * math.pi
#: [grey levels] Gaussian sensor noise of a frame
NOISE_SIGMA = 2.0
#: noise images drawn once per camera; each frame adds one of them, picked at random
NOISE_FRAMES = 8
#: [px] Gaussian blur of the robots' regions (the lens and the sensor's fill factor)
BLUR_SIGMA = 0.6
#: sub-samples per pixel side where a robot can be
SUPERSAMPLE = 3
BODY_COLOUR = np.array((60.0, 60.0, 60.0), np.float32)
LIGHT = np.array((0.3, 0.4, 0.85)) / np.linalg.norm((0.3, 0.4, 0.85))
AMBIENT, DIFFUSE = 0.45, 0.6


class MarkTextures:
    """Each robot's mark texture as a pyramid of halvings (area-averaged), so that a far
    mark is sampled at about one texel per sub-sample instead of aliasing."""

    def __init__(self, spec, levels: int = 6):
        self.spec = spec
        self.levels = levels
        self._cache: dict[int, list[np.ndarray]] = {}
        #: [m] texel height of level 0
        self.texel = spec.height_m / spec.texture_height_px

    def level_for(self, footprint_m: float) -> int:
        if footprint_m <= self.texel:
            return 0
        return min(self.levels - 1, int(math.log2(footprint_m / self.texel)))

    def get(self, rid: int, level: int) -> np.ndarray:
        pyr = self._cache.get(rid)
        if pyr is None:
            import formation_cpp as fc  # noqa: PLC0415

            tex = np.asarray(fc.mark_texture(self.spec, int(rid)), np.float32)
            pyr = [tex]
            for _ in range(self.levels - 1):
                h, w = pyr[-1].shape[:2]
                pyr.append(cv2.resize(pyr[-1], (max(1, w // 2), max(1, h // 2)), interpolation=cv2.INTER_AREA))
            self._cache[rid] = pyr
        return pyr[level]


class NoiseBank:
    """Sensor noise images drawn once per frame size and shared by the cameras of a world:
    a fresh full-frame draw costs more than the casts. Each is split into its positive and
    negative parts (uint8), so that adding it is two saturating uint8 operations."""

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)
        self._banks: dict[tuple, list] = {}

    def pick(self, shape, rng: np.random.Generator):
        bank = self._banks.get(tuple(shape))
        if bank is None:
            bank = []
            for _ in range(NOISE_FRAMES):
                n = np.round(self.rng.normal(0.0, NOISE_SIGMA, shape))
                bank.append((np.clip(n, 0, 255).astype(np.uint8), np.clip(-n, 0, 255).astype(np.uint8)))
            self._banks[tuple(shape)] = bank
        return bank[int(rng.integers(NOISE_FRAMES))]


class SilCamera:
    """One follower camera: its model (``formation.render.CameraModel``), mount on the robot
    (x [m], y [m], yaw [rad]) and optical-centre height [m]."""

    def __init__(self, model, mount, height: float, spec, textures: MarkTextures | None = None,
                 seed: int = 0, noise: "NoiseBank | None" = None):
        self.model = model
        self.mount = np.asarray(mount, dtype=float)
        self.height = float(height)
        self.spec = spec
        self.textures = textures or MarkTextures(spec)
        self.rng = np.random.default_rng(seed)
        self.background: np.ndarray | None = None
        self._ray_grids: dict[int, np.ndarray] = {}  # sub-samples per side -> rays
        self.noise = noise or NoiseBank(seed)

    def render_background(self, cam_pose, room) -> None:
        """The room as `formation.render` sees it from `cam_pose` (x, y, yaw), no robots."""
        from formation import render as R  # noqa: PLC0415

        sc = R.Scene(camera=self.model)
        sc.cam_x, sc.cam_y, sc.cam_yaw = (float(v) for v in cam_pose)
        sc.cam_z = self.height
        sc.room = room
        sc.noise, sc.jpeg_quality = 0.0, 0
        image, _ = R.render(sc, self.spec, supersample=1)
        self.background = image

    def render(self, cam_pose, robots, body_radius: float) -> np.ndarray:
        """BGR uint8 frame from `cam_pose` (x, y, yaw) [m, m, rad] of the robots
        (id, x, y, theta) other than the camera's own."""
        cam = self.model
        if self.background is None:
            raise RuntimeError("SilCamera.render: render_background first")
        spec = self.spec
        cx, cy = cam_pose[0], cam_pose[1]
        top = spec.base_height_m + spec.height_m
        jobs, boxes = [], []
        for rob in robots:
            body = self._box(cam_pose, rob, body_radius, 0.0, spec.base_height_m - 0.03)
            mark = self._box(cam_pose, rob, spec.radius_m, spec.base_height_m, top)
            if body is None and mark is None:
                continue
            jobs.append((math.hypot(rob[1] - cx, rob[2] - cy), rob, body, mark))
            boxes += [b for b in (body, mark) if b is not None]
        out = self.background.copy()
        if boxes:
            m = 3   # the blur's reach
            x0 = max(0, min(b[0] for b in boxes) - m)
            y0 = max(0, min(b[1] for b in boxes) - m)
            x1 = min(cam.width, max(b[2] for b in boxes) + m)
            y1 = min(cam.height, max(b[3] for b in boxes) + m)
            canvas = out[y0:y1, x0:x1].astype(np.float32)
            # Painter's order, farthest first: robots are discs that never overlap, so a
            # nearer robot hides a farther one wherever they cover the same pixel.
            for _, rob, body, mark in sorted(jobs, key=lambda j: -j[0]):
                if body is not None:
                    self._paint_body(canvas, (x0, y0), cam_pose, rob, body_radius, spec.base_height_m - 0.03)
                if mark is not None:
                    self._cast_mark(canvas, (x0, y0), cam_pose, rob, mark)
            canvas = cv2.GaussianBlur(canvas, (0, 0), BLUR_SIGMA)
            out[y0:y1, x0:x1] = np.clip(canvas, 0, 255).astype(np.uint8)
        up, down = self.noise.pick(out.shape, self.rng)
        return cv2.subtract(cv2.add(out, up), down)   # saturating, as a sensor clips

    # -- internals --------------------------------------------------------------------
    def _rays_for(self, sub: int):
        rays = self._ray_grids.get(sub)
        if rays is None:
            cam = self.model
            offs = (np.arange(sub) + 0.5) / sub - 0.5
            us = (np.arange(cam.width)[:, None] + offs[None, :]).ravel()
            vs = (np.arange(cam.height)[:, None] + offs[None, :]).ravel()
            uu, vv = np.meshgrid(us, vs)
            pts = np.stack([uu.ravel(), vv.ravel()], 1).astype(np.float64)[:, None, :]
            und = cv2.undistortPoints(pts, cam.K(), np.asarray(cam.dist, float))
            rays = und.reshape(len(vs), len(us), 2).astype(np.float32)
            self._ray_grids[sub] = rays
        return rays

    def _box(self, cam_pose, robot, radius, z_lo, z_hi):
        """Pixel box (x0, y0, x1, y1) that can show a cylinder of `robot`, None if out of view."""
        cam = self.model
        _, rx, ry, _ = robot
        cx, cy, cyaw = cam_pose
        c, s = math.cos(cyaw), math.sin(cyaw)
        dx, dy = rx - cx, ry - cy
        fwd, left = c * dx + s * dy, -s * dx + c * dy
        if fwd <= radius + 0.02:
            return None
        pts = [(-lft / f, -(z - self.height) / f, 1.0)
               for f in (fwd - radius, fwd + radius) for lft in (left - radius, left + radius)
               for z in (z_lo, z_hi)]
        img, _ = cv2.projectPoints(np.array(pts), np.zeros(3), np.zeros(3), cam.K(),
                                   np.asarray(cam.dist, float))
        img = img.reshape(-1, 2)
        x0, y0 = np.floor(img.min(0)).astype(int) - 2
        x1, y1 = np.ceil(img.max(0)).astype(int) + 3
        x0, y0 = max(0, x0), max(0, y0)
        x1, y1 = min(cam.width, x1), min(cam.height, y1)
        if x1 <= x0 or y1 <= y0:
            return None
        return int(x0), int(y0), int(x1), int(y1)

    def _paint_body(self, img, origin, cam_pose, robot, radius, z_hi):
        """The robot's body, a dark cylinder from the floor to under the mark, as its
        projected outline filled with one shade (it only hides what is behind it)."""
        _, rx, ry, _ = robot
        cx, cy, cyaw = cam_pose
        c, s = math.cos(cyaw), math.sin(cyaw)
        ang = np.linspace(0.0, TAU, 48, endpoint=False)
        px, py = rx + radius * np.cos(ang), ry + radius * np.sin(ang)
        fwd = c * (px - cx) + s * (py - cy)
        left = -s * (px - cx) + c * (py - cy)
        keep = fwd > 0.02
        if keep.sum() < 3:
            return
        pts = []
        for z in (0.0, z_hi):
            pts.append(np.stack([-left[keep] / fwd[keep], -(z - self.height) / fwd[keep], np.ones(keep.sum())], 1))
        pts = np.concatenate(pts)
        uv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), self.model.K(),
                                  np.asarray(self.model.dist, float))
        uv = uv.reshape(-1, 2) - np.asarray(origin, float)
        hull = cv2.convexHull(np.round(uv * 4).astype(np.int32))
        shade = AMBIENT + 0.5 * DIFFUSE   # a side half lit
        cv2.fillConvexPoly(img, hull, tuple(float(v) * shade for v in BODY_COLOUR), cv2.LINE_AA, shift=2)

    def _cast_mark(self, img, origin, cam_pose, robot, box):
        """Casts the sub-samples of `box` against the mark cylinder of `robot` and paints
        what they hit over `img`, area-averaged per pixel."""
        s = SUPERSAMPLE
        spec = self.spec
        radius, z_lo, z_hi = spec.radius_m, spec.base_height_m, spec.base_height_m + spec.height_m
        x0, y0, x1, y1 = box
        rid, rx, ry, rth = robot
        cx, cy, cyaw = cam_pose
        c, sn = math.cos(cyaw), math.sin(cyaw)
        dist = math.hypot(rx - cx, ry - cy)
        tex = self.textures.get(int(rid), self.textures.level_for(dist / (self.model.fx * s)))
        th, tw = tex.shape[:2]
        if not any(self.model.dist):
            # No distortion: a sub-sample column is one horizontal direction and a row one
            # slope, so the cylinder is met once per column and its height once per row.
            m = self.model
            xs = ((np.arange(x0 * s, x1 * s) + 0.5) / s - 0.5 - m.cx) / m.fx
            ys = ((np.arange(y0 * s, y1 * s) + 0.5) / s - 0.5 - m.cy) / m.fy
            t, px, py, _ = _cylinder_hit(cx, cy, 0.0, c + sn * xs, sn - c * xs, 0 * xs, rx, ry, radius,
                                         -np.inf, np.inf)
            pz = self.height - np.outer(ys, t)                  # (rows, cols)
            hit = (pz >= z_lo) & (pz <= z_hi)
            if not hit.any():
                return
            col = np.isfinite(t)
            nx, ny = (px[col] - rx) / radius, (py[col] - ry) / radius
            shade_c = np.zeros(len(t), np.float32)
            shade_c[col] = AMBIENT + DIFFUSE * np.maximum(0.0, nx * LIGHT[0] + ny * LIGHT[1])
            u_c = np.zeros(len(t), np.int64)
            u_c[col] = np.minimum((np.mod(np.arctan2(ny, nx) - rth, TAU) / TAU * tw).astype(np.int64), tw - 1)
            cols = np.flatnonzero(hit.any(axis=0))
            c0, c1 = int(cols[0]), int(cols[-1]) + 1          # only the columns that meet the mark
            v = np.clip(((z_hi - pz[:, c0:c1]) / spec.height_m * th).astype(np.int32), 0, th - 1)
            colour = np.zeros(hit.shape + (3,), np.float32)
            colour[:, c0:c1] = tex[v, u_c[None, c0:c1]] * (shade_c[None, c0:c1] * hit[:, c0:c1])[..., None]
        else:
            rays = self._rays_for(s)[y0 * s:y1 * s, x0 * s:x1 * s]
            xn, yn = rays[..., 0], rays[..., 1]
            # world direction: forward - x * left - y * up (not normalised; t is in its units)
            dx = np.float32(c) + np.float32(sn) * xn
            dy = np.float32(sn) - np.float32(c) * xn
            t, px, py, pz = _cylinder_hit(cx, cy, self.height, dx, dy, -yn, rx, ry, radius, z_lo, z_hi)
            hit = np.isfinite(t)
            if not hit.any():
                return
            nx, ny = (px[hit] - rx) / radius, (py[hit] - ry) / radius
            shade = (AMBIENT + DIFFUSE * np.maximum(0.0, nx * LIGHT[0] + ny * LIGHT[1])).astype(np.float32)
            az = np.mod(np.arctan2(ny, nx) - rth, TAU)   # azimuth in the robot's frame
            u = np.minimum((az / TAU * tw).astype(np.int64), tw - 1)
            v = np.clip(((z_hi - pz[hit]) / spec.height_m * th).astype(np.int64), 0, th - 1)
            colour = np.zeros(t.shape + (3,), np.float32)
            colour[hit] = tex[v, u] * shade[:, None]
        h, w = y1 - y0, x1 - x0
        # the mean over each pixel's s x s sub-samples (INTER_AREA at an integer factor)
        cov = cv2.resize(hit.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA)
        avg = cv2.resize(colour, (w, h), interpolation=cv2.INTER_AREA)
        ox, oy = origin
        reg = img[y0 - oy:y1 - oy, x0 - ox:x1 - ox]
        reg[...] = avg + reg * (1.0 - cov)[..., None]


def _cylinder_hit(ox, oy, oz, dx, dy, dz, cx, cy, radius, z_lo, z_hi):
    """Nearest ray parameter t > 0 where rays from (ox, oy, oz) along (dx, dy, dz) meet the
    side of the vertical cylinder (cx, cy, radius) between z_lo and z_hi (inf: none), and
    the hit points."""
    fx, fy = ox - cx, oy - cy
    a = dx * dx + dy * dy
    b = fx * dx + fy * dy
    cc = fx * fx + fy * fy - radius * radius
    disc = b * b - a * cc
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (-b - np.sqrt(disc)) / a
    pz = oz + t * dz
    ok = (disc >= 0) & (t > 1e-4) & (pz >= z_lo) & (pz <= z_hi)
    t = np.where(ok, t, np.inf)
    return t, ox + t * dx, oy + t * dy, pz
