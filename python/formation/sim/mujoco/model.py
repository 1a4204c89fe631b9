"""MJCF of one differential-drive robot, built from its drive parameters and mark spec.

A robot is a free body whose origin is on the floor under its centre (the mark's axis,
docs/conventions.md): a chassis cylinder of the robot's radius carrying its mass and
inertia, two wheel bodies on hinges along +y (positive spin rolls the robot forward)
driven by velocity actuators with the motor's torque limit, two frictionless ball casters
front and back, a mast, and the identity mark: a cylinder mesh whose texture is the
generator's own PNG (``formation_cpp.mark_texture``, what ``formation mark generate``
writes), wrapped so that texture column u faces azimuth 2 pi (u + 0.5) / W counter-
clockwise from the robot's +x, row 0 on top, from ``base_height_m`` to ``base_height_m
+ height_m`` above the floor. Slip and acceleration limits are those of the torque limit
and the tyre friction, not a rule.

Cameras are MuJoCo cameras on the chassis with the pinhole intrinsics of a camera model
(``focalpixel``, ``principalpixel``, ``resolution``), at the mount's (x, y, yaw) and the
given height, tilted down by the camera's pitch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from formation.sim.mujoco.config import DriveParams

#: Facets around the mark's mesh: the chord deviates 0.03 mm from a 0.1 m cylinder.
MARK_FACETS = 128
#: [m] floor clearance of the chassis' underside
CHASSIS_CLEARANCE = 0.03
#: [m] radius of the mast between the chassis and the mark (thinner than every mark)
MAST_RADIUS = 0.05
#: body colour, as formation.render's robots (dark grey), RGBA 0-1
BODY_RGBA = "0.24 0.24 0.24 1"
TYRE_RGBA = "0.08 0.08 0.08 1"
#: [m] side of a rendered pixel on the virtual sensor: only the ratio to the focal length
#: in pixels matters, MuJoCo needs a physical sensor size to use pixel intrinsics
PIXEL_PITCH = 1e-5


@dataclass
class CameraSpec:
    """One camera of a robot: a name, its mount and its model (formation.render.CameraModel;
    the rendered image is the pinhole part, ``render_size`` and ``principal`` say how the
    image is padded so that distortion can be applied afterwards)."""

    name: str
    x: float            #: [m] forward of the robot's centre
    y: float            #: [m] left
    yaw: float          #: [rad] CCW from the robot's +x
    height: float       #: [m] optical centre above the floor
    model: object       #: formation.render.CameraModel (K, D, size, pitch)
    render_size: tuple = None   #: (width, height) [px] of the pinhole render
    principal: tuple = None     #: (cx, cy) [px] in the pinhole render


def _f(values) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def mark_mesh_xml(spec, name: str = "mark_mesh") -> str:
    """The mark's open cylinder as an MJCF mesh with texture coordinates: column k of
    MARK_FACETS + 1 (the seam twice) at azimuth 2 pi k / MARK_FACETS, texture s = k /
    MARK_FACETS (so texel u's centre sits at its azimuth), t = 0 on top."""
    n = MARK_FACETS
    r = spec.radius_m
    z0, z1 = spec.base_height_m, spec.base_height_m + spec.height_m
    a = 2 * math.pi * np.arange(n + 1) / n
    c, s = np.cos(a), np.sin(a)
    verts = np.stack([np.repeat(r * c, 2), np.repeat(r * s, 2), np.tile([z0, z1], n + 1)], -1)
    normals = np.stack([np.repeat(c, 2), np.repeat(s, 2), np.zeros(2 * (n + 1))], -1)
    tex = np.stack([np.repeat(np.arange(n + 1) / n, 2), np.tile([1.0, 0.0], n + 1)], -1)
    k = np.arange(n)
    b0, t0, b1, t1 = 2 * k, 2 * k + 1, 2 * k + 2, 2 * k + 3
    faces = np.concatenate([np.stack([b0, b1, t1], -1), np.stack([b0, t1, t0], -1)])   # outward, CCW
    return (f'<mesh name="{name}" inertia="shell" vertex="{_f(verts.ravel())}" normal="{_f(normals.ravel())}" '
            f'texcoord="{_f(tex.ravel())}" face="{" ".join(str(int(i)) for i in faces.ravel())}"/>')


def mark_assets(rid: int, spec) -> tuple[str, dict]:
    """The texture and material of robot ``rid``'s mark, and the PNG as an asset: the
    bytes of ``formation_cpp.mark_texture``, encoded as ``formation mark generate``
    writes it (OpenCV's PNG, BGR channel order, which PNG readers take as RGB)."""
    import cv2  # noqa: PLC0415
    import formation_cpp as fc  # noqa: PLC0415

    tex = fc.mark_texture(spec, int(rid))
    ok, png = cv2.imencode(".png", tex)
    if not ok:
        raise RuntimeError(f"mark {rid}: cannot encode the texture as PNG")
    fname = f"mark_{rid}.png"
    xml = (f'<texture name="mark_{rid}" type="2d" file="{fname}"/>'
           f'<material name="mark_{rid}" texture="mark_{rid}" specular="0.05" shininess="0.1"/>')
    return xml, {fname: png.tobytes()}


def camera_xml(robot: str, cam: CameraSpec) -> str:
    """A MuJoCo camera at the mount: optical axis along (yaw, pitch down), image x right."""
    m = cam.model
    pitch = float(getattr(m, "pitch", 0.0))
    cy_, sy_, cp, sp = math.cos(cam.yaw), math.sin(cam.yaw), math.cos(pitch), math.sin(pitch)
    forward = np.array([cy_ * cp, sy_ * cp, -sp])
    right = np.array([sy_, -cy_, 0.0])
    up = np.cross(right, forward)
    w, h = cam.render_size or (m.width, m.height)
    cx, cy = cam.principal or (m.cx, m.cy)
    # MuJoCo's principal point is an offset from the image centre, with the image at
    # u = (w - 1) / 2 - px (measured here: a point rendered at a known place moves by -20
    # px for principalpixel 20, in u and in v alike); OpenCV's pixel centres put the
    # centre at ((w - 1) / 2, (h - 1) / 2)
    px, py = 0.5 * (w - 1) - cx, 0.5 * (h - 1) - cy
    return (f'<camera name="{robot}_{cam.name}" pos="{_f((cam.x, cam.y, cam.height))}" '
            f'xyaxes="{_f(np.concatenate([right, up]))}" resolution="{int(w)} {int(h)}" '
            f'focalpixel="{m.fx:.6g} {m.fy:.6g}" principalpixel="{px:.6g} {py:.6g}" '
            f'sensorsize="{w * PIXEL_PITCH:.6g} {h * PIXEL_PITCH:.6g}"/>')


def robot_xml(rid: int, pose, drive: DriveParams, spec, radius: float, cameras=(),
              mark_mesh: str = "mark_mesh") -> str:
    """The robot's body for <worldbody>: name ``robot<rid>``, free joint
    ``robot<rid>_root``, wheel joints ``robot<rid>_left`` / ``_right``, cameras
    ``robot<rid>_<name>``. ``pose``: (x [m], y [m], theta [rad]) of its start."""
    d = drive
    name = f"robot{rid}"
    x, y, th = (float(v) for v in pose)
    quat = (math.cos(th / 2), 0.0, 0.0, math.sin(th / 2))
    h = d.chassis_height
    zc = CHASSIS_CLEARANCE + 0.5 * h
    top = CHASSIS_CLEARANCE + h
    zb, zt = spec.base_height_m, spec.base_height_m + spec.height_m
    r_w, half = d.wheel_radius, 0.5 * d.wheel_separation
    caster_x = 0.7 * radius
    parts = [f'<body name="{name}" pos="{x:.9g} {y:.9g} 0" quat="{_f(quat)}">',
             f'<freejoint name="{name}_root"/>',
             # the chassis carries the mass; a uniform cylinder's inertia
             f'<geom name="{name}_chassis" type="cylinder" size="{radius:.6g} {0.5 * h:.6g}" pos="0 0 {zc:.6g}" '
             f'mass="{d.chassis_mass:.6g}" rgba="{BODY_RGBA}" friction="0.3" condim="3"/>']
    if zb > top:
        parts.append(f'<geom name="{name}_mast" type="cylinder" size="{MAST_RADIUS} {0.5 * (zb - top):.6g}" '
                     f'pos="0 0 {0.5 * (zb + top):.6g}" mass="0" rgba="{BODY_RGBA}" contype="0" conaffinity="0"/>')
    parts += [f'<geom name="{name}_mark" type="mesh" mesh="{mark_mesh}" material="mark_{rid}" mass="0" '
              'contype="0" conaffinity="0"/>',
              f'<geom name="{name}_cap" type="cylinder" size="{spec.radius_m:.6g} 0.004" pos="0 0 {zt + 0.004:.6g}" '
              f'mass="0" rgba="{BODY_RGBA}" contype="0" conaffinity="0"/>']
    for side, sy in (("front", 1.0), ("back", -1.0)):
        parts.append(f'<geom name="{name}_caster_{side}" type="sphere" size="{d.caster_radius:.6g}" '
                     f'pos="{sy * caster_x:.6g} 0 {d.caster_radius:.6g}" mass="0" condim="1" friction="0" '
                     f'rgba="{TYRE_RGBA}"/>')
    for side, sy in (("left", 1.0), ("right", -1.0)):
        parts += [f'<body name="{name}_wheel_{side}" pos="0 {sy * half:.6g} {r_w:.6g}">',
                  f'<joint name="{name}_{side}" type="hinge" axis="0 1 0"/>',
                  # the tyre as the floor feels it: a sphere of the wheel's radius, one contact
                  # point under the axle (a flat cylinder touches at both tread edges, which
                  # scrub when turning and cost the velocity loop 6 % of omega at 0.5 rad/s)
                  f'<geom type="sphere" size="{r_w:.6g}" mass="{d.wheel_mass:.6g}" '
                  f'friction="{d.wheel_friction:.6g} 0.005 0.0001" condim="3" group="3"/>',
                  f'<geom type="cylinder" size="{r_w:.6g} {0.5 * d.wheel_width:.6g}" zaxis="0 1 0" mass="0" '
                  f'contype="0" conaffinity="0" rgba="{TYRE_RGBA}"/>',
                  '</body>']
    parts += [camera_xml(name, c) for c in cameras]
    parts.append('</body>')
    return "".join(parts)


def actuators_xml(rid: int, drive: DriveParams) -> str:
    """Velocity servos on both wheels: torque = velocity_gain (target - speed), within
    +- wheel_torque_max (the motor's limit), as an ODrive in velocity control."""
    t = drive.wheel_torque_max
    return "".join(f'<velocity name="robot{rid}_{side}" joint="robot{rid}_{side}" kv="{drive.velocity_gain:.6g}" '
                   f'forcelimited="true" forcerange="{-t:.6g} {t:.6g}"/>' for side in ("left", "right"))
