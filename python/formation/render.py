"""Synthetic camera images of robots carrying identity marks in a room, with ground truth.

A small ray caster in numpy: every pixel of the raw (distorted) image is a ray through
the lens model, so images come out with the lens distortion the detector must undo.
The room has a chequered floor, walls with posters (stripes and patches in colours close
to the mark's bands), clutter boxes and bins, a directional light plus ambient light, and
the camera adds blur, sensor noise and JPEG. Marks (and AprilTag boxes, for the
comparison) are supersampled 3 x 3 so their edges are area-averaged like a real sensor.

    from formation import render
    scene = render.random_scene(np.random.default_rng(1), spec)
    image, truth = render.render(scene, spec)

Frames follow CONVENTIONS.md: world z up, robot x forward; the camera looks along its
yaw, tilted down by ``CameraModel.pitch`` (0: level; no roll). Ground truth per robot is in the camera body frame: ``distance``
(horizontal, optical centre to the mark axis), ``bearing`` (CCW, from the optical axis
projected on the floor, so the pitch does not change it) and ``azimuth`` (the camera's
direction seen from the robot, [0, 2 pi)).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import cv2
import numpy as np

TAU = 2.0 * math.pi


@dataclass
class CameraModel:
    """Pinhole + plumb_bob, in the same terms as formation_cpp.Camera.

    ``pitch`` [rad] tilts the optical axis below the horizontal (positive looks down, no
    roll), as ``formation_cpp.Camera.pitch``: a level ray (x, y, 1) (x right, y down, z
    horizontal forward) is (x, y cos p - sin p, y sin p + cos p) in the real camera."""

    fx: float = 525.0  # [px]
    fy: float = 525.0  # [px]
    cx: float = 319.5  # [px]
    cy: float = 239.5  # [px]
    width: int = 640  # [px]
    height: int = 480  # [px]
    dist: tuple = (0.0, 0.0, 0.0, 0.0, 0.0)  # k1, k2, p1, p2, k3
    pitch: float = 0.0  # [rad] optical axis below the horizontal (positive looks down)

    def K(self):
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    def to_fc(self):
        import formation_cpp as fc

        return fc.Camera(fx=self.fx, fy=self.fy, cx=self.cx, cy=self.cy, width=self.width,
                         height=self.height, dist=list(self.dist), pitch=float(self.pitch))

    def rvec(self):
        """cv2 rotation vector from the level camera frame to the real camera frame."""
        return np.array([float(self.pitch), 0.0, 0.0])


@dataclass
class Robot:
    id: int
    x: float  # [m] world
    y: float  # [m]
    theta: float  # [rad] heading
    kind: str = "mark"  # "mark" or "apriltag" (a 0.2 m box with four tag36h11 tags)
    body_radius: float = 0.2  # [m]
    body_colour: tuple = (60, 60, 60)  # BGR albedo 0-255


@dataclass
class Box:
    """Axis-aligned clutter box (or a poster when thin)."""

    lo: tuple
    hi: tuple
    colour: tuple  # BGR 0-255
    stripes: int = 0  # >0: horizontal black/white stripes of this count on the faces


@dataclass
class Scene:
    camera: CameraModel = field(default_factory=CameraModel)
    cam_x: float = 0.0  # [m]
    cam_y: float = 0.0  # [m]
    cam_z: float = 0.45  # [m] optical centre height
    cam_yaw: float = 0.0  # [rad]
    robots: list = field(default_factory=list)
    boxes: list = field(default_factory=list)
    room: tuple = (-4.0, 8.0, -4.0, 4.0, 2.6)  # x_min, x_max, y_min, y_max, height [m]
    wall_colours: tuple = ((190, 200, 205), (170, 185, 200), (200, 195, 180), (185, 190, 190))
    floor_colours: tuple = ((120, 130, 140), (95, 105, 115))
    light_dir: tuple = (0.3, 0.4, 0.85)  # towards the light, world
    ambient: float = 0.45
    diffuse: float = 0.6
    gain: float = 1.0  # global exposure
    tint: tuple = (1.0, 1.0, 1.0)  # BGR white balance
    vignette: float = 0.15
    blur_px: float = 0.6  # [px] Gaussian sigma
    noise: float = 3.0  # [grey levels] Gaussian sigma
    jpeg_quality: int = 90  # 0: no JPEG
    seed: int = 0
    tag_size_m: float = 0.15  # AprilTag black square on each 0.2 m face


_TEXTURES: dict = {}
_TAGS: dict = {}
_RAYS: dict = {}


_MAX_TEXTURES = 24  # a float32 texture is 24 MB: 256 IDs would hold 6 GB


def _texture(spec, rid):
    key = (spec.texture_width_px, spec.texture_height_px, spec.azimuth_design, spec.fine_periods, rid)
    tex = _TEXTURES.pop(key, None)
    if tex is None:
        import formation_cpp as fc

        tex = fc.mark_texture(spec, rid).astype(np.float32)
        while len(_TEXTURES) >= _MAX_TEXTURES:
            _TEXTURES.pop(next(iter(_TEXTURES)))  # least recently used first
    _TEXTURES[key] = tex
    return tex


def tag_image(tag_id):
    """tag36h11 image with one white cell around (10 x 10 cells), as floats 0-255."""
    if tag_id not in _TAGS:
        d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
        img = cv2.aruco.generateImageMarker(d, tag_id, 8)  # 8 x 8 cells incl. black border
        img = cv2.copyMakeBorder(img, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=255)
        _TAGS[tag_id] = img.astype(np.float32)
    return _TAGS[tag_id]


def _pixel_rays(cam: CameraModel, sub: int = 1, region=None):
    """Normalised ray directions of pixels (or sub-pixels) in the LEVEL camera frame
    (x right, y down, z = 1 horizontal forward): undistorted, then rotated by the pitch."""
    key = (cam.fx, cam.fy, cam.cx, cam.cy, cam.width, cam.height, tuple(cam.dist), cam.pitch, sub, region)
    if key in _RAYS:
        return _RAYS[key]
    if region is None:
        x0, y0, x1, y1 = 0, 0, cam.width, cam.height
    else:
        x0, y0, x1, y1 = region
    offs = (np.arange(sub) + 0.5) / sub - 0.5
    us = (np.arange(x0, x1)[:, None] + offs[None, :]).ravel()
    vs = (np.arange(y0, y1)[:, None] + offs[None, :]).ravel()
    uu, vv = np.meshgrid(us, vs)
    pts = np.stack([uu.ravel(), vv.ravel()], axis=1).astype(np.float64)[:, None, :]
    xd = (pts[:, 0, 0] - cam.cx) / cam.fx
    yd = (pts[:, 0, 1] - cam.cy) / cam.fy
    x, y = xd.copy(), yd.copy()
    if any(cam.dist):
        k1, k2, p1, p2, k3 = cam.dist
        for _ in range(30):  # fixed point, as cv::undistortPoints
            r2 = x * x + y * y
            icd = 1.0 / (1 + r2 * (k1 + r2 * (k2 + r2 * k3)))
            dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
            dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
            x, y = (xd - dx) * icd, (yd - dy) * icd
    if cam.pitch:
        s, c = math.sin(cam.pitch), math.cos(cam.pitch)
        zl = c - y * s  # horizontal forward component of the real ray (x, y, 1)
        if not (zl > 1e-3).all():
            raise ValueError(f"camera.pitch: {math.degrees(cam.pitch):.1f} deg is too steep for "
                             "the renderer (some pixels look behind the camera)")
        x, y = x / zl, (y * c + s) / zl
    und = np.stack([x, y], 1)
    rays = und.reshape(len(vs), len(us), 2).astype(np.float32)
    if region is None and sub == 1:
        _RAYS[key] = rays
    return rays


def _world_dirs(scene: Scene, rays):
    """Level camera rays -> world directions (not normalised): forward*1 - left*x - up*y."""
    c, s = math.cos(scene.cam_yaw), math.sin(scene.cam_yaw)
    x, y = rays[..., 0], rays[..., 1]
    dx = c + s * x
    dy = s - c * x
    dz = -y
    return dx, dy, dz


class _Hit:
    def __init__(self, shape):
        self.t = np.full(shape, np.inf, np.float32)
        self.colour = np.zeros(shape + (3,), np.float32)
        self.shade = np.ones(shape, np.float32)
        self.obj = np.full(shape, -1, np.int32)


def _shade(scene, nx, ny, nz):
    L = np.array(scene.light_dir, float)
    L = L / np.linalg.norm(L)
    return scene.ambient + scene.diffuse * np.maximum(0.0, nx * L[0] + ny * L[1] + nz * L[2])


def _object_slice(scene: Scene, rays, corners):
    """Slice of the ray grid that can see an object with these world corners (None: none)."""
    H, W = rays.shape[:2]
    c, s = math.cos(scene.cam_yaw), math.sin(scene.cam_yaw)
    pts = []
    for (wx, wy, wz) in corners:
        rx, ry = wx - scene.cam_x, wy - scene.cam_y
        fwd, left = c * rx + s * ry, -s * rx + c * ry
        if fwd < 0.02:
            return (slice(0, H), slice(0, W))
        pts.append((-left / fwd, -(wz - scene.cam_z) / fwd))
    pts = np.array(pts)
    x_lo, x_hi = pts[:, 0].min(), pts[:, 0].max()
    y_lo, y_hi = pts[:, 1].min(), pts[:, 1].max()
    # Rays are monotone enough in x and y for a conservative box with a margin.
    rx, ry = rays[..., 0], rays[..., 1]
    pad_x = 0.02 * (x_hi - x_lo) + 2.0 / scene.camera.fx
    pad_y = 0.02 * (y_hi - y_lo) + 2.0 / scene.camera.fy
    colmask = (rx.max(axis=0) >= x_lo - pad_x) & (rx.min(axis=0) <= x_hi + pad_x)
    rowmask = (ry.max(axis=1) >= y_lo - pad_y) & (ry.min(axis=1) <= y_hi + pad_y)
    if not colmask.any() or not rowmask.any():
        return None
    xs = np.flatnonzero(colmask)
    ys = np.flatnonzero(rowmask)
    return (slice(int(ys[0]), int(ys[-1]) + 1), slice(int(xs[0]), int(xs[-1]) + 1))


def _cast(scene: Scene, spec, rays, only=None):
    """Colour (float BGR, before camera effects) and object id of every ray."""
    shape = rays.shape[:2]
    ox, oy, oz = scene.cam_x, scene.cam_y, scene.cam_z
    DX, DY, DZ = _world_dirs(scene, rays)
    hit = _Hit(shape)

    def take(sl, t, colour, shade, obj):
        ht = hit.t[sl]
        m = (t > 1e-4) & (t < ht)
        if not m.any():
            return
        ht[m] = t[m]
        hc = hit.colour[sl]
        hc[m] = colour[m] if np.ndim(colour) == 3 else colour
        hs = hit.shade[sl]
        hs[m] = shade[m] if np.ndim(shade) == 2 else shade
        hit.obj[sl][m] = obj

    full = (slice(None), slice(None))
    with np.errstate(divide="ignore", invalid="ignore"):
        if only is None:
            dx, dy, dz = DX, DY, DZ
            x0, x1, y0, y1, zc = scene.room
            # Floor z = 0: chequer of 0.5 m tiles.
            t = np.where(dz < 0, -oz / dz, np.inf).astype(np.float32)
            px, py = ox + t * dx, oy + t * dy
            chk = ((np.floor(px / 0.5) + np.floor(py / 0.5)) % 2).astype(np.int32)
            fc0, fc1 = np.array(scene.floor_colours[0], np.float32), np.array(scene.floor_colours[1], np.float32)
            col = np.where(chk[..., None] == 0, fc0, fc1)
            take(full, t, col, float(_shade(scene, 0, 0, 1)), 1000)
            # Ceiling.
            t = np.where(dz > 0, (zc - oz) / dz, np.inf).astype(np.float32)
            take(full, t, np.array((215, 215, 215), np.float32), 0.9, 1001)
            # Walls.
            walls = [((x1 - ox) / dx, dx > 0, (-1, 0, 0)), ((x0 - ox) / dx, dx < 0, (1, 0, 0)),
                     ((y1 - oy) / dy, dy > 0, (0, -1, 0)), ((y0 - oy) / dy, dy < 0, (0, 1, 0))]
            for k, (t, ok, n) in enumerate(walls):
                t = np.where(ok, t, np.inf).astype(np.float32)
                take(full, t, np.array(scene.wall_colours[k], np.float32), float(_shade(scene, *n)) * 0.95, 1002 + k)
            # Clutter boxes (slab test), optional stripes.
            for k, b in enumerate(scene.boxes):
                lo, hi = np.array(b.lo, float), np.array(b.hi, float)
                corners = [(X, Y, Z) for X in (lo[0], hi[0]) for Y in (lo[1], hi[1]) for Z in (lo[2], hi[2])]
                sl = _object_slice(scene, rays, corners)
                if sl is None:
                    continue
                dx, dy, dz = DX[sl], DY[sl], DZ[sl]
                sshape = dx.shape
                t_near = np.full(sshape, -np.inf, np.float32)
                t_far = np.full(sshape, np.inf, np.float32)
                axis = np.zeros(sshape, np.int8)
                for a, (o, d) in enumerate(((ox, dx), (oy, dy), (oz, dz))):
                    ta = (lo[a] - o) / d
                    tb = (hi[a] - o) / d
                    tmin, tmax = np.minimum(ta, tb), np.maximum(ta, tb)
                    upd = tmin > t_near
                    axis[upd] = a
                    t_near = np.maximum(t_near, tmin)
                    t_far = np.minimum(t_far, tmax)
                ok = (t_near <= t_far) & (t_near > 0)
                t = np.where(ok, t_near, np.inf).astype(np.float32)
                col = np.broadcast_to(np.array(b.colour, np.float32), sshape + (3,)).copy()
                if b.stripes:
                    pz = oz + t * dz
                    band = np.floor((pz - lo[2]) / max(hi[2] - lo[2], 1e-3) * b.stripes) % 2
                    col[(band == 1) & ok] = (20, 20, 20)
                sh = np.zeros(sshape, np.float32)
                for a in range(3):
                    d = (dx, dy, dz)[a]
                    sgn = -np.sign(d)
                    n = [0.0, 0.0, 0.0]
                    n[a] = 1.0
                    s = _shade(scene, n[0] * sgn, n[1] * sgn, n[2] * sgn)
                    sh = np.where(axis == a, s, sh)
                take(sl, t, col, sh, 2000 + k)
        # Robots: body cylinder, mark (or tag box), cap.
        for k, rb in enumerate(scene.robots):
            if only is not None and k != only:
                continue
            H, r, zb = spec.height_m, spec.radius_m, spec.base_height_m
            R = max(rb.body_radius, 1.45 * r)
            corners = [(rb.x + X, rb.y + Y, Z) for X in (-R, R) for Y in (-R, R) for Z in (0.0, zb + H)]
            sl = _object_slice(scene, rays, corners)
            if sl is None:
                continue
            dx, dy, dz = DX[sl], DY[sl], DZ[sl]
            if only is None:
                t, nx, ny, _ = _cylinder(ox, oy, oz, dx, dy, dz, rb.x, rb.y, rb.body_radius, 0.0, zb - 0.03)
                take(sl, t, np.array(rb.body_colour, np.float32), _shade(scene, nx, ny, 0), 3000 + k)
                t = _disk(oz, dx, dy, dz, ox, oy, rb.x, rb.y, rb.body_radius, zb - 0.03)
                take(sl, t, np.array((90, 90, 90), np.float32), float(_shade(scene, 0, 0, 1)), 3000 + k)
            if rb.kind == "mark":
                t, nx, ny, (px, py, pz) = _cylinder(ox, oy, oz, dx, dy, dz, rb.x, rb.y, r, zb, zb + H)
                tex = _texture(spec, rb.id)
                Wt, Ht = tex.shape[1], tex.shape[0]
                az = (np.arctan2(py - rb.y, px - rb.x) - rb.theta) % TAU
                u = az / TAU * Wt - 0.5
                v = (zb + H - pz) / H * Ht - 0.5
                col = _bilinear(tex, u, v, wrap_u=True)
                take(sl, t, col, _shade(scene, nx, ny, 0), 4000 + k)
                if only is None:  # cap
                    t = _disk(oz, dx, dy, dz, ox, oy, rb.x, rb.y, r, zb + H)
                    take(sl, t, np.array((70, 70, 70), np.float32), float(_shade(scene, 0, 0, 1)), 3000 + k)
            else:
                t, col, sh = _tag_box(scene, spec, rb, ox, oy, oz, dx, dy, dz)
                take(sl, t, col, sh, 4000 + k)
    return hit


def _cylinder(ox, oy, oz, dx, dy, dz, cx, cy, R, z0, z1):
    fx, fy = ox - cx, oy - cy
    a = dx * dx + dy * dy
    b = 2 * (fx * dx + fy * dy)
    c = fx * fx + fy * fy - R * R
    disc = b * b - 4 * a * c
    sq = np.sqrt(np.maximum(disc, 0))
    t = (-b - sq) / (2 * a)
    pz = oz + t * dz
    ok = (disc > 0) & (t > 0) & (pz >= z0) & (pz <= z1)
    t = np.where(ok, t, np.inf).astype(np.float32)
    px, py = ox + t * dx, oy + t * dy
    nx, ny = (px - cx) / R, (py - cy) / R
    return t, nx, ny, (px, py, pz)


def _disk(oz, dx, dy, dz, ox, oy, cx, cy, R, z):
    t = (z - oz) / dz
    px, py = ox + t * dx - cx, oy + t * dy - cy
    ok = (t > 0) & (px * px + py * py <= R * R)
    return np.where(ok, t, np.inf).astype(np.float32)


def _bilinear(img, u, v, wrap_u=False):
    H, W = img.shape[:2]
    u = np.nan_to_num(u, nan=0.0, posinf=0.0, neginf=0.0)
    v = np.nan_to_num(v, nan=0.0, posinf=0.0, neginf=0.0)
    u0 = np.floor(u).astype(np.int64)
    v0 = np.floor(v).astype(np.int64)
    fu = (u - u0).astype(np.float32)[..., None]
    fv = (v - v0).astype(np.float32)[..., None]
    if wrap_u:
        ua, ub = u0 % W, (u0 + 1) % W
    else:
        ua, ub = np.clip(u0, 0, W - 1), np.clip(u0 + 1, 0, W - 1)
    va, vb = np.clip(v0, 0, H - 1), np.clip(v0 + 1, 0, H - 1)
    top = img[va, ua] * (1 - fu) + img[va, ub] * fu
    bot = img[vb, ua] * (1 - fu) + img[vb, ub] * fu
    return top * (1 - fv) + bot * fv


def _tag_box(scene, spec, rb, ox, oy, oz, dx, dy, dz):
    """A 0.2 m cube-ish box (2r wide, H tall) on the robot axis, tag i on face i
    (face 0 looks along the robot's +x, then counter-clockwise)."""
    shape = dx.shape
    half = spec.radius_m
    H, zb = spec.height_m, spec.base_height_m
    c, s = math.cos(rb.theta), math.sin(rb.theta)
    # Ray in the robot frame.
    lx0, ly0 = c * (ox - rb.x) + s * (oy - rb.y), -s * (ox - rb.x) + c * (oy - rb.y)
    ldx, ldy = c * dx + s * dy, -s * dx + c * dy
    best = np.full(shape, np.inf, np.float32)
    col = np.zeros(shape + (3,), np.float32)
    sh = np.ones(shape, np.float32)
    for face in range(4):
        ang = face * math.pi / 2
        nx, ny = math.cos(ang), math.sin(ang)
        # Plane n . p = half.
        den = ldx * nx + ldy * ny
        t = (half - (lx0 * nx + ly0 * ny)) / den
        px, py = lx0 + t * ldx, ly0 + t * ldy
        pz = oz + t * dz
        # Face coordinate along the face, to the viewer's right when looking at it.
        tang = -px * ny + py * nx  # along the face, to the right of a viewer outside
        ok = (den < 0) & (t > 0) & (np.abs(tang) <= half) & (pz >= zb) & (pz <= zb + H)
        t = np.where(ok, t, np.inf).astype(np.float32)
        m = t < best
        if not m.any():
            continue
        img = tag_image(rb.id * 4 + face)
        n = img.shape[0]
        side = scene.tag_size_m * 10 / 8  # the image includes one white cell each side
        # Seen from outside the face, the image column grows to the viewer's right = tang.
        uu = (0.5 + tang / side) * n - 0.5
        vv = (0.5 - (pz - (zb + H / 2)) / side) * n - 0.5
        inside = (np.abs(tang) <= side / 2) & (np.abs(pz - (zb + H / 2)) <= side / 2)
        g = _nearest(img, uu, vv)
        g = np.where(inside, g, 255.0)
        cface = np.repeat(g[..., None], 3, axis=-1)
        wnx, wny = c * nx - s * ny, s * nx + c * ny
        best = np.where(m, t, best)
        col = np.where(m[..., None], cface, col)
        sh = np.where(m, _shade(scene, wnx, wny, 0), sh)
    return best, col, sh


def _nearest(img, u, v):
    H, W = img.shape[:2]
    u = np.nan_to_num(u, nan=-1.0, posinf=-1.0, neginf=-1.0)
    v = np.nan_to_num(v, nan=-1.0, posinf=-1.0, neginf=-1.0)
    ui = np.clip(np.round(u).astype(np.int64), 0, W - 1)
    vi = np.clip(np.round(v).astype(np.int64), 0, H - 1)
    return img[vi, ui]


def project_box(scene: Scene, spec, rb: Robot):
    """Pixel bounding box (x0, y0, x1, y1) of a robot's mark (unclipped), or None when
    behind the camera (pitch included)."""
    cam = scene.camera
    c, s = math.cos(scene.cam_yaw), math.sin(scene.cam_yaw)
    pts = []
    rr = spec.radius_m * (1.45 if rb.kind != "mark" else 1.0)
    for a in np.linspace(0, TAU, 16, endpoint=False):
        for z in (spec.base_height_m, spec.base_height_m + spec.height_m):
            wx, wy = rb.x + rr * math.cos(a) - scene.cam_x, rb.y + rr * math.sin(a) - scene.cam_y
            fwd, left = c * wx + s * wy, -s * wx + c * wy
            if fwd < 0.05:
                return None
            pts.append((-left / fwd, -(z - scene.cam_z) / fwd))
    pts = np.array(pts, float)[:, None, :]
    level = np.concatenate([pts[:, 0], np.ones((len(pts), 1))], 1)  # level frame
    if cam.pitch:
        s, c = math.sin(cam.pitch), math.cos(cam.pitch)
        if (level[:, 1] * s + c < 0.05).any():  # depth along the real optical axis
            return None
    img, _ = cv2.projectPoints(level, cam.rvec(), np.zeros(3), cam.K(), np.array(cam.dist, float))
    img = img.reshape(-1, 2)
    return (float(img[:, 0].min()), float(img[:, 1].min()), float(img[:, 0].max()), float(img[:, 1].max()))


def truth_of(scene: Scene, rb: Robot):
    """Ground truth of one robot in the camera body frame."""
    wx, wy = rb.x - scene.cam_x, rb.y - scene.cam_y
    c, s = math.cos(scene.cam_yaw), math.sin(scene.cam_yaw)
    fwd, left = c * wx + s * wy, -s * wx + c * wy
    distance = math.hypot(fwd, left)
    bearing = math.atan2(left, fwd)
    azimuth = (math.atan2(scene.cam_y - rb.y, scene.cam_x - rb.x) - rb.theta) % TAU
    return dict(id=rb.id, distance=distance, bearing=bearing, azimuth=azimuth, kind=rb.kind)


def render_looks(scene: Scene, spec, rng, n: int, supersample: int = 3):
    """Casts the scene once and yields n (image, truth) with different exposure, white
    balance, vignetting, noise, blur and JPEG: cheap extra frames of the same geometry."""
    colour, truth = _render_geometry(scene, spec, supersample)
    for _ in range(n):
        random_look(rng, scene)
        scene.blur_px = float(rng.uniform(0.5, 0.8))
        yield _camera_effects(scene, colour), truth


def render(scene: Scene, spec, supersample: int = 3):
    colour, truth = _render_geometry(scene, spec, supersample)
    return _camera_effects(scene, colour), truth


def _render_geometry(scene: Scene, spec, supersample: int = 3):
    """Renders the scene: (BGR uint8 image, list of truth dicts). Truth dicts carry
    ``visible`` (fraction of the mark's pixels not hidden by something in front),
    ``in_image`` (box inside the frame with a 2 px margin) and ``box``."""
    cam = scene.camera
    rays = _pixel_rays(cam)
    hit = _cast(scene, spec, rays)
    colour = hit.colour * hit.shade[..., None]
    truth = []
    for k, rb in enumerate(scene.robots):
        t = truth_of(scene, rb)
        box = project_box(scene, spec, rb)
        t["box"] = box
        t["visible"] = 0.0
        t["in_image"] = False
        if box is not None:
            x0 = max(0, int(math.floor(box[0])) - 1)
            y0 = max(0, int(math.floor(box[1])) - 1)
            x1 = min(cam.width, int(math.ceil(box[2])) + 2)
            y1 = min(cam.height, int(math.ceil(box[3])) + 2)
            t["in_image"] = box[0] >= 2 and box[1] >= 2 and box[2] <= cam.width - 3 and box[3] <= cam.height - 3
            if x1 > x0 and y1 > y0:
                sub = _pixel_rays(cam, supersample, (x0, y0, x1, y1))
                hs = _cast(scene, spec, sub)
                solo = _cast(scene, spec, sub, only=k)
                mine = hs.obj == 4000 + k
                n_solo = int((solo.obj == 4000 + k).sum())
                t["visible"] = float(mine.sum()) / n_solo if n_solo else 0.0
                # Replace the region by the supersampled average where the robot shows.
                cs = (hs.colour * hs.shade[..., None]).reshape(y1 - y0, supersample, x1 - x0, supersample, 3)
                avg = cs.mean(axis=(1, 3))
                touched = mine.reshape(y1 - y0, supersample, x1 - x0, supersample).any(axis=(1, 3))
                region = colour[y0:y1, x0:x1]
                region[touched] = avg[touched]
        truth.append(t)
    return colour, truth


def _camera_effects(scene: Scene, colour):
    cam = scene.camera
    rng = np.random.default_rng(scene.seed)
    # Lighting: exposure, white balance, vignetting.
    yy, xx = np.mgrid[0:cam.height, 0:cam.width].astype(np.float32)
    rr = ((xx - cam.cx) ** 2 + (yy - cam.cy) ** 2) / (cam.cx ** 2 + cam.cy ** 2)
    vig = (1.0 - scene.vignette * rr)[..., None]
    img = colour * vig * scene.gain * np.array(scene.tint, np.float32)
    if scene.blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), scene.blur_px)
    if scene.noise > 0:
        img = img + rng.normal(0.0, scene.noise, img.shape).astype(np.float32)
    img = np.clip(img + 0.5, 0, 255).astype(np.uint8)
    if scene.jpeg_quality:
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(scene.jpeg_quality)])
        img = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    return img


# ---------------------------------------------------------------------------- scenes

NEAR_BAND_COLOURS = [
    (40, 50, 200), (60, 90, 220), (50, 40, 170), (90, 70, 230),  # reds, orange-red, pink
    (170, 70, 30), (200, 110, 40), (140, 60, 60), (220, 140, 90),  # blues
    (40, 160, 200), (60, 170, 60), (150, 60, 150), (30, 30, 30), (230, 230, 230),
]


def random_clutter(rng, scene: Scene, n_boxes=10):
    x0, x1, y0, y1, zc = scene.room
    boxes = []
    for _ in range(n_boxes):
        w, dpt, h = rng.uniform(0.1, 0.7), rng.uniform(0.1, 0.7), rng.uniform(0.1, 1.4)
        cx, cy = rng.uniform(x0 + 0.5, x1 - 0.5), rng.uniform(y0 + 0.5, y1 - 0.5)
        if math.hypot(cx - scene.cam_x, cy - scene.cam_y) < 0.8:
            continue
        colour = NEAR_BAND_COLOURS[rng.integers(len(NEAR_BAND_COLOURS))]
        colour = tuple(float(np.clip(c * rng.uniform(0.8, 1.15), 0, 255)) for c in colour)
        boxes.append(Box((cx - w / 2, cy - dpt / 2, 0.0), (cx + w / 2, cy + dpt / 2, h), colour,
                         stripes=int(rng.integers(6, 20)) if rng.random() < 0.25 else 0))
    # Posters flat on the walls: colour patches and stripes at mark height.
    for _ in range(6):
        side = rng.integers(4)
        w, h = rng.uniform(0.2, 1.0), rng.uniform(0.1, 0.6)
        z0 = rng.uniform(0.1, 1.2)
        colour = NEAR_BAND_COLOURS[rng.integers(len(NEAR_BAND_COLOURS))]
        stripes = int(rng.integers(5, 16)) if rng.random() < 0.4 else 0
        if side < 2:
            x = x1 - 0.01 if side == 0 else x0
            y = rng.uniform(y0 + 0.5, y1 - 0.5)
            boxes.append(Box((x, y - w / 2, z0), (x + 0.01, y + w / 2, z0 + h), colour, stripes))
        else:
            y = y1 - 0.01 if side == 2 else y0
            x = rng.uniform(x0 + 0.5, x1 - 0.5)
            boxes.append(Box((x - w / 2, y, z0), (x + w / 2, y + 0.01, z0 + h), colour, stripes))
    return boxes


def random_look(rng, scene: Scene, camera_effects=True):
    """Randomises light, exposure, white balance and the camera effects in place."""
    el = rng.uniform(0.3, 1.3)
    az = rng.uniform(0, TAU)
    scene.light_dir = (math.cos(az) * math.cos(el), math.sin(az) * math.cos(el), math.sin(el))
    scene.ambient = rng.uniform(0.3, 0.6)
    scene.diffuse = rng.uniform(0.3, 0.7)
    scene.gain = rng.uniform(0.65, 1.25)
    scene.tint = tuple(rng.uniform(0.9, 1.1, 3))
    scene.vignette = rng.uniform(0.0, 0.3)
    scene.wall_colours = tuple(tuple(rng.uniform(120, 230, 3)) for _ in range(4))
    base = rng.uniform(70, 170, 3)
    scene.floor_colours = (tuple(base), tuple(base * rng.uniform(0.7, 0.9)))
    if camera_effects:
        scene.jpeg_quality = int(rng.integers(75, 96))
    scene.seed = int(rng.integers(1 << 30))


def random_distortion(rng):
    k1 = rng.uniform(-0.25, 0.1)
    return (k1, rng.uniform(-0.05, 0.1) * (1 if k1 < 0 else -1), rng.uniform(-1e-3, 1e-3), rng.uniform(-1e-3, 1e-3), 0.0)


def place_robot(scene: Scene, rid, distance, bearing, azimuth, kind="mark"):
    """A robot whose axis is at (distance, bearing) from the camera and which sees the
    camera at `azimuth` (so its heading follows)."""
    wb = scene.cam_yaw + bearing
    x = scene.cam_x + distance * math.cos(wb)
    y = scene.cam_y + distance * math.sin(wb)
    to_cam = math.atan2(scene.cam_y - y, scene.cam_x - x)
    return Robot(id=rid, x=x, y=y, theta=to_cam - azimuth, kind=kind)


def random_scene(rng, spec, n_robots=None, d_range=(0.5, 5.0), kind="mark", distortion=True,
                 camera=None, max_bearing_frac=0.9, clutter=True):
    """A random room, light and camera with 0-4 robots in view (IDs random, distinct)."""
    cam = camera or CameraModel()
    if camera is None and distortion and rng.random() < 0.7:
        cam = dataclasses.replace(cam, dist=random_distortion(rng))
    scene = Scene(camera=cam)
    scene.cam_x, scene.cam_y = rng.uniform(-1.5, 0.5), rng.uniform(-1.5, 1.5)
    scene.cam_yaw = rng.uniform(-0.4, 0.4)
    scene.cam_z = spec.base_height_m + spec.height_m * rng.uniform(-0.6, 1.6)
    random_look(rng, scene)
    if clutter:
        scene.boxes = random_clutter(rng, scene)
    n = int(rng.integers(0, 5)) if n_robots is None else n_robots
    half_fov = math.atan((cam.width / 2) / cam.fx) * max_bearing_frac
    # tag36h11 has 587 tags, four per box: AprilTag boxes use IDs 0..139.
    ids = rng.choice(256 if kind == "mark" else 140, size=n, replace=False) if n else []
    for k in range(n):
        for _ in range(20):
            d = rng.uniform(*d_range)
            b = rng.uniform(-half_fov, half_fov)
            rb = place_robot(scene, int(ids[k]), d, b, rng.uniform(0, TAU), kind)
            if all(math.hypot(rb.x - o.x, rb.y - o.y) > 0.5 for o in scene.robots):
                scene.robots.append(rb)
                break
    # Keep clutter off the robots and the line right in front of the camera.
    keep = []
    for b in scene.boxes:
        bad = False
        for rb in scene.robots:
            if b.lo[0] - 0.35 < rb.x < b.hi[0] + 0.35 and b.lo[1] - 0.35 < rb.y < b.hi[1] + 0.35:
                bad = True
        if not bad:
            keep.append(b)
    scene.boxes = keep
    return scene
