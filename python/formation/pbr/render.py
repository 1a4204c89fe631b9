"""Renders a ``PbrScene`` with Mitsuba 3's path tracer and computes its ground truth.

    from formation import pbr
    scene = pbr.random_scene(7, spec)
    image, truth = pbr.render(scene, spec, mark_dir)   # BGR uint8, list of dicts

Light transport is Mitsuba's (``path`` integrator, ``scalar_rgb``: area and point lights,
soft shadows, inter-reflection, a glossy ``roughplastic``/``plastic`` coating over the
printed mark); the camera is a pinhole on a canvas larger than the frame, rendered at
poses along the camera's motion, one per pixel of image motion (motion blur), then
``formation.pbr.sensor`` adds the lens distortion and the sensor.

The mark is the PNG that ``formation mark generate`` writes, on a cylinder mesh whose
texture coordinate u = azimuth / 2 pi (counter-clockwise from the robot's +x) puts column
u's centre at azimuth 2 pi (u + 0.5) / W, and v = 1 on top (row 0), as
docs/conventions.md says.

Ground truth per robot is ``formation.render``'s dict (id, distance, bearing, azimuth,
kind, box, in_image, visible) at mid-exposure, plus ``visible_total``: the fraction of
the mark's silhouette that the frame shows, counting both occluders and the border.
Both come from a one-sample-per-pixel ``shape_index`` pass at twice the resolution,
divided by the silhouette's exact area.
"""

from __future__ import annotations

import math
import os

import cv2
import numpy as np

from formation.pbr import sensor as S
from formation.pbr import textures as X
from formation.pbr.scene import TAU

_MESH_SEGMENTS = 720  # facets of the mark's cylinder: 0.1 m radius -> 1 um sagitta
GT_SCALE = 2  # the mask pass renders 2 x 2 samples per frame pixel
MAX_STEP_PX = 1.0  # [px] of image motion between two rendered camera poses
SAMPLER = "multijitter"  # stratified: less noise than independent samples at a few spp


def mitsuba():
    """Imports Mitsuba 3 in its CPU variant, one render thread (the machine is shared)."""
    from formation.pbr import require_mitsuba

    mi = require_mitsuba()
    return mi


def cylinder_obj(path, radius, height):
    """Writes the mark's cylinder (axis z, z from 0 to height) with texture coordinates
    u = azimuth / 2 pi, v = z / height, outward vertex normals."""
    n = _MESH_SEGMENTS
    lines = []
    for j in range(n + 1):
        a = TAU * j / n
        c, s = math.cos(a), math.sin(a)
        lines.append(f"v {radius * c:.9f} {radius * s:.9f} 0\nv {radius * c:.9f} {radius * s:.9f} {height:.9f}")
        lines.append(f"vt {j / n:.9f} 0\nvt {j / n:.9f} 1")
        lines.append(f"vn {c:.9f} {s:.9f} 0\nvn {c:.9f} {s:.9f} 0")
    for j in range(n):
        b0, t0, b1, t1 = 2 * j + 1, 2 * j + 2, 2 * j + 3, 2 * j + 4
        lines.append(f"f {b0}/{b0}/{b0} {b1}/{b1}/{b1} {t1}/{t1}/{t1}")
        lines.append(f"f {b0}/{b0}/{b0} {t1}/{t1}/{t1} {t0}/{t0}/{t0}")
    tmp = f"{path}.{os.getpid()}.tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(tmp, path)


def mark_assets(spec, mark_dir, ids):
    """mark_N.png for each id (``formation mark generate``'s texture) and the cylinder
    mesh, in mark_dir; returns {id: png path}, mesh path."""
    from formation.mark import generate as G

    os.makedirs(mark_dir, exist_ok=True)
    mesh = os.path.join(mark_dir, f"mark_cylinder_r{spec.radius_m:.4f}_h{spec.height_m:.4f}.obj")
    if not os.path.exists(mesh):
        cylinder_obj(mesh, spec.radius_m, spec.height_m)
    pngs = {}
    for i in ids:
        p = os.path.join(mark_dir, f"mark_{i}.png")
        if not os.path.exists(p):
            import formation_cpp as fc

            G.write_png(p, fc.mark_texture(spec, int(i)))
        pngs[i] = p
    return pngs, mesh


def _bitmap(mi, img, scale=(1.0, 1.0)):
    return {"type": "bitmap", "bitmap": mi.Bitmap(np.ascontiguousarray(img, np.float32)), "raw": True,
            "to_uv": mi.ScalarTransform4f().scale([scale[0], scale[1], 1.0])}


def _diffuse(tex):
    return {"type": "diffuse", "reflectance": tex}


def _panel(mi, centre, normal, up, half_w, half_h):
    """to_world of a rectangle ([-1, 1]^2, normal +z) centred at centre, facing normal."""
    T = mi.ScalarTransform4f
    c = np.asarray(centre, float)
    return T().look_at(origin=list(c), target=list(c + np.asarray(normal, float)), up=list(up)).scale([half_w, half_h, 1.0])


def _room(mi, sc):
    x0, x1, y0, y1, zc = sc.room
    mx, my = (x0 + x1) / 2, (y0 + y1) / 2
    out = {}
    floor_fn = X.FLOORS[sc.wall_seeds[0] % len(X.FLOORS)]
    out["floor"] = {"type": "rectangle", "to_world": _panel(mi, (mx, my, 0.0), (0, 0, 1), (1, 0, 0), (x1 - x0) / 2, (y1 - y0) / 2),
                    "bsdf": _diffuse(_bitmap(mi, floor_fn(np.random.default_rng(sc.wall_seeds[0])), ((x1 - x0) / 2.5, (y1 - y0) / 2.5)))}
    out["ceiling"] = {"type": "rectangle", "to_world": _panel(mi, (mx, my, zc), (0, 0, -1), (1, 0, 0), (x1 - x0) / 2, (y1 - y0) / 2),
                      "bsdf": _diffuse(_bitmap(mi, X.plaster(np.random.default_rng(sc.wall_seeds[1])), (2.0, 2.0)))}
    walls = [((x1, my), (-1, 0), y1 - y0), ((x0, my), (1, 0), y1 - y0), ((mx, y1), (0, -1), x1 - x0), ((mx, y0), (0, 1), x1 - x0)]
    for k, ((cx, cy), (nx, ny), length) in enumerate(walls):
        rng = np.random.default_rng(sc.wall_seeds[2 + k])
        fn = X.WALLS[int(rng.integers(len(X.WALLS)))]
        out[f"wall_{k}"] = {"type": "rectangle", "to_world": _panel(mi, (cx, cy, zc / 2), (nx, ny, 0), (0, 0, 1), length / 2, zc / 2),
                            "bsdf": _diffuse(_bitmap(mi, fn(rng), (length / 2.0, zc / 2.0)))}
    return out


def _clutter(mi, sc):
    T = mi.ScalarTransform4f
    out = {}
    for k, b in enumerate(sc.clutter):
        rng = np.random.default_rng(b.texture_seed)
        if b.kind == "box":
            tex = X.cardboard(rng) if rng.random() < 0.6 else X.poster(rng, 128, 128)
            out[f"clutter_{k}"] = {"type": "cube", "bsdf": _diffuse(_bitmap(mi, tex)),
                                   "to_world": T().translate(list(b.centre)).rotate([0, 0, 1], math.degrees(b.yaw))
                                   .scale([b.size[0] / 2, b.size[1] / 2, b.size[2] / 2])}
        elif b.kind == "bin":
            col = X.MARKISH[int(rng.integers(len(X.MARKISH)))]
            x, y, z = b.centre
            out[f"clutter_{k}"] = {"type": "cylinder", "radius": b.size[0], "p0": [x, y, 0.0], "p1": [x, y, 2 * z],
                                   "bsdf": {"type": "twosided", "bsdf": {"type": "roughplastic", "alpha": 0.2,
                                                                          "diffuse_reflectance": {"type": "rgb", "value": list(col)}}}}
        else:
            n = (math.cos(b.yaw), math.sin(b.yaw), 0.0)
            out[f"clutter_{k}"] = {"type": "rectangle", "to_world": _panel(mi, b.centre, n, (0, 0, 1), b.size[0] / 2, b.size[1] / 2),
                                   "bsdf": _diffuse(_bitmap(mi, X.poster(rng)))}
    return out


def _lights(mi, sc):
    out = {}
    for k, L in enumerate(sc.lights):
        rgb = [c * L.power for c in L.rgb]
        if L.kind == "area":
            out[f"light_{k}"] = {"type": "rectangle", "to_world": _panel(mi, L.position, (0, 0, -1), (1, 0, 0), L.size[0] / 2, L.size[1] / 2),
                                 "emitter": {"type": "area", "radiance": {"type": "rgb", "value": rgb}},
                                 "bsdf": _diffuse({"type": "rgb", "value": [0.8, 0.8, 0.8]})}
        else:
            out[f"light_{k}"] = {"type": "point", "position": list(L.position), "intensity": {"type": "rgb", "value": rgb}}
    return out


def _robots(mi, sc, spec, pngs, mesh):
    T = mi.ScalarTransform4f
    zb, H, r = spec.base_height_m, spec.height_m, spec.radius_m
    out = {}
    for k, rb in enumerate(sc.robots):
        body = {"type": "roughplastic", "alpha": 0.3, "diffuse_reflectance": {"type": "rgb", "value": list(rb.body_rgb)}}
        top = zb - 0.03
        out[f"robot_{k}_body"] = {"type": "cylinder", "radius": rb.body_radius, "p0": [rb.x, rb.y, 0.02], "p1": [rb.x, rb.y, top], "bsdf": body}
        out[f"robot_{k}_top"] = {"type": "disk", "to_world": T().translate([rb.x, rb.y, top]).scale([rb.body_radius, rb.body_radius, 1.0]), "bsdf": body}
        out[f"robot_{k}_mast"] = {"type": "cylinder", "radius": 0.6 * r, "p0": [rb.x, rb.y, top], "p1": [rb.x, rb.y, zb], "bsdf": body}
        tex = {"type": "bitmap", "filename": pngs[rb.id]}
        coat = ({"type": "plastic", "diffuse_reflectance": tex, "int_ior": 1.5} if rb.gloss_alpha <= 0 else
                {"type": "roughplastic", "diffuse_reflectance": tex, "alpha": rb.gloss_alpha, "int_ior": 1.5})
        out[f"robot_{k}_mark"] = {"type": "obj", "filename": mesh, "bsdf": coat,
                                  "to_world": T().translate([rb.x, rb.y, zb]).rotate([0, 0, 1], math.degrees(rb.theta))}
        out[f"robot_{k}_cap"] = {"type": "disk", "to_world": T().translate([rb.x, rb.y, zb + H]).scale([r, r, 1.0]),
                                 "bsdf": _diffuse({"type": "rgb", "value": [0.05, 0.05, 0.05]})}
    return out


def _sensor(mi, cam, canvas, pose, spp, crop=None):
    """A Mitsuba perspective sensor at pose (x, y, yaw) for the canvas; crop = (x0, y0,
    w, h) renders only that window of it (the mask pass)."""
    x, y, yaw = pose
    o = [x, y, cam.z]
    t = [x + math.cos(yaw), y + math.sin(yaw), cam.z]
    film = {"type": "hdrfilm", "width": canvas.width, "height": canvas.height, "pixel_format": "rgb"}
    if crop is not None:
        film.update(crop_offset_x=int(crop[0]), crop_offset_y=int(crop[1]), crop_width=int(crop[2]), crop_height=int(crop[3]))
        film["rfilter"] = {"type": "box"}  # one sample lands in one pixel: indices never mix
    return mi.load_dict({"type": "perspective", "fov": canvas.fov_x_deg, "fov_axis": "x",
                         "to_world": mi.ScalarTransform4f().look_at(origin=o, target=t, up=[0, 0, 1]), "film": film,
                         "sampler": {"type": SAMPLER, "sample_count": max(1, int(spp))}})


def scene_dict(sc, spec, mark_dir):
    """The Mitsuba scene of a PbrScene (sensors are separate objects, see render)."""
    mi = mitsuba()
    pngs, mesh = mark_assets(spec, mark_dir, sorted({rb.id for rb in sc.robots}))
    d = {"type": "scene", "integrator": {"type": "path", "max_depth": int(sc.max_depth)}}
    d.update(_room(mi, sc))
    d.update(_clutter(mi, sc))
    d.update(_lights(mi, sc))
    d.update(_robots(mi, sc, spec, pngs, mesh))
    return d


def blur_px(cam):
    """The longest image motion during the exposure [px]: the turn's, plus the forward
    motion's at the frame's corner (400 px out) for something 1 m away."""
    return (abs(cam.omega) * cam.f + 400.0 * abs(cam.v) / 1.0) * cam.exposure_s


def subframes_for(sc):
    """Camera poses to render along the motion: at least scene.subframes, and one per
    pixel of motion up to one per sample, so that the blur is a smear, not a few ghosts
    (the samples per pixel are shared out, so the cost stays the same)."""
    want = math.ceil(blur_px(sc.camera) / MAX_STEP_PX)
    return int(max(1, sc.subframes, min(want, max(sc.spp, 1))))


def render(sc, spec, mark_dir):
    """(BGR uint8 frame, truth list) of a PbrScene."""
    mi = mitsuba()
    cam = sc.camera
    grid = S.undistorted_grid(cam)
    canvas = S.canvas_for(cam, grid)
    scene = mi.load_dict(scene_dict(sc, spec, mark_dir))
    n = subframes_for(sc)
    acc = None
    for k in range(n):
        t = ((k + 0.5) / n - 0.5) * cam.exposure_s
        sensor = _sensor(mi, cam, canvas, cam.pose_at(t), max(1, round(sc.spp / n)))
        img = np.array(mi.render(scene, sensor=sensor, seed=sc.seed * 16 + k), dtype=np.float32)
        acc = img if acc is None else acc + img
    rng = np.random.default_rng([sc.seed, 0x5E])
    frame = S.finish(acc / n, cam, sc.sensor, rng, S.remap_maps(grid, canvas))
    return frame, ground_truth(mi, scene, sc, spec, canvas)


def truth_of(cam, rb):
    """Distance, bearing (camera body frame at mid-exposure) and azimuth of one robot."""
    wx, wy = rb.x - cam.x, rb.y - cam.y
    c, s = math.cos(cam.yaw), math.sin(cam.yaw)
    fwd, left = c * wx + s * wy, -s * wx + c * wy
    return dict(id=int(rb.id), distance=math.hypot(fwd, left), bearing=math.atan2(left, fwd),
                azimuth=(math.atan2(cam.y - rb.y, cam.x - rb.x) - rb.theta) % TAU, kind="mark")


def _level_points(cam, pts):
    """World points -> level camera coordinates (x right, y down, z forward)."""
    c, s = math.cos(cam.yaw), math.sin(cam.yaw)
    wx, wy, wz = pts[:, 0] - cam.x, pts[:, 1] - cam.y, pts[:, 2] - cam.z
    fwd, left = c * wx + s * wy, -s * wx + c * wy
    return np.stack([-left, -wz, fwd], 1)


def silhouette(cam, spec, rb, n=96):
    """Level-camera normalised polygon of the mark's visible face (the arc between the
    two tangent lines, top edge then bottom edge), or None when behind the camera."""
    rho = math.hypot(cam.x - rb.x, cam.y - rb.y)
    if rho <= spec.radius_m * 1.001:
        return None
    psi = math.atan2(cam.y - rb.y, cam.x - rb.x)
    half = math.acos(spec.radius_m / rho)
    a = np.linspace(psi - half, psi + half, n)
    zb, zt = spec.base_height_m, spec.base_height_m + spec.height_m
    ring = np.stack([rb.x + spec.radius_m * np.cos(a), rb.y + spec.radius_m * np.sin(a)], 1)
    top = np.column_stack([ring, np.full(n, zt)])
    bot = np.column_stack([ring[::-1], np.full(n, zb)])
    p = _level_points(cam, np.vstack([top, bot]))
    if (p[:, 2] < 0.02).any():
        return None
    return p[:, :2] / p[:, 2:3]


def _box(cam, poly_level):
    """Pixel box (x0, y0, x1, y1) of level normalised points through the lens model."""
    pts = np.column_stack([poly_level, np.ones(len(poly_level))])
    K = np.array([[cam.f, 0, cam.cx], [0, cam.f, cam.cy], [0, 0, 1.0]])
    img, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, np.array(cam.dist, float))
    img = img.reshape(-1, 2)
    return (float(img[:, 0].min()), float(img[:, 1].min()), float(img[:, 0].max()), float(img[:, 1].max()))


def _mask_pass(mi, scene, cam, gt, k, poly):
    """The mark's own pixels in the 2x mask pass (on the canvas, and of those inside the
    distorted frame) and the fraction of its silhouette that the canvas holds."""
    px = np.column_stack([poly[:, 0] * gt.f + gt.cx, poly[:, 1] * gt.f + gt.cy])
    x0, y0 = (max(0, int(math.floor(v)) - 2) for v in px.min(0))
    x1, y1 = min(gt.width, int(math.ceil(px[:, 0].max())) + 3), min(gt.height, int(math.ceil(px[:, 1].max())) + 3)
    if x1 <= x0 or y1 <= y0:
        return 0, 0, 0.0
    sensor = _sensor(mi, cam, gt, cam.pose_at(0.0), 1, crop=(x0, y0, x1 - x0, y1 - y0))
    aov = mi.load_dict({"type": "aov", "aovs": "si:shape_index"})
    index = np.array(mi.render(scene, sensor=sensor, integrator=aov, spp=1, seed=k))[..., 0]
    ids = [s.id() for s in scene.shapes()]
    mine = index == float(ids.index(f"robot_{k}_mark") + 1)
    inside = S.footprint(cam, gt, (x0, y0, x1, y1))
    # The silhouette rasterised in its own box, to know how much of it the canvas holds.
    bx, by = int(math.floor(px[:, 0].min())) - 1, int(math.floor(px[:, 1].min())) - 1
    bw, bh = int(math.ceil(px[:, 0].max())) + 2 - bx, int(math.ceil(px[:, 1].max())) + 2 - by
    alone = np.zeros((bh, bw), np.uint8)
    shift = 4  # fillPoly's fractional bits: the silhouette to 1/16 px
    pts = np.round((px - [bx, by]) * (1 << shift)).astype(np.int32)
    cv2.fillPoly(alone, [pts], 1, lineType=cv2.LINE_8, shift=shift)
    on_canvas = alone[max(0, -by):gt.height - by, max(0, -bx):gt.width - bx].sum()
    return int(mine.sum()), int((mine & inside).sum()), float(on_canvas) / max(1.0, float(alone.sum()))


def ground_truth(mi, scene, sc, spec, canvas):
    """Truth dicts at mid-exposure, with the mask pass's visibility."""
    cam = sc.camera
    gt = S.Canvas(canvas.width * GT_SCALE, canvas.height * GT_SCALE, canvas.f * GT_SCALE, GT_SCALE)
    out = []
    for k, rb in enumerate(sc.robots):
        t = truth_of(cam, rb)
        t.update(box=None, in_image=False, visible=0.0, visible_total=0.0)
        poly = silhouette(cam, spec, rb)
        if poly is not None:
            x, y = poly[:, 0], poly[:, 1]
            area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))) * gt.f ** 2
            n_mine, n_frame, on_canvas = _mask_pass(mi, scene, cam, gt, k, poly)
            b = _box(cam, poly)
            t["box"] = b
            t["in_image"] = bool(b[0] >= 2 and b[1] >= 2 and b[2] <= cam.width - 3 and b[3] <= cam.height - 3)
            t["visible"] = min(1.0, n_mine / (area * on_canvas)) if area * on_canvas > 0 else 0.0
            t["visible_total"] = min(1.0, n_frame / area) if area > 0 else 0.0
        out.append(t)
    return out
