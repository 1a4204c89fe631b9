"""The MuJoCo world: physics and cameras for ``world: mujoco`` (optional extra ``mujoco``).

The kinematic :class:`formation.sim.world.World` stays the default and the fast path;
this world simulates each robot as a MuJoCo multibody (docs/simulator.md, "MuJoCo
world"): chassis mass and inertia, two wheel hinges under velocity servos with torque
limits, ball casters, tyre-floor friction, and the identity mark as a cylinder textured
with the generator's own PNG at its true height, in a seeded room with walls, floor
texture, clutter, posters and lights. Cameras on each robot render offscreen
(``MUJOCO_GL=egl`` unless set), with the camera model's intrinsics, resolution and
distortion (applied after rendering with OpenCV).

Interface (what ``simulate()`` and ``formation sil`` code against)::

    from formation.sim.mujoco import MujocoWorld
    w = MujocoWorld(ids, poses, limits, radius=0.25, twists=None, *, config=MujocoConfig(),
                    spec=MarkSpec(), camera_model=CameraModel(), mounts=[(x, y, yaw)],
                    camera_height=None, region=(x_lo, x_hi, y_lo, y_hi), seed=0,
                    camera_names=None)    # default cam0, cam1, ... (one per mount)
    w = MujocoWorld.from_scenario(sc, ids, poses)     # what simulate() does

    # as World
    w.ids            # (N,) robot IDs (the marks' IDs)
    w.poses          # (N, 3) [x m, y m, theta rad], the robots' centres on the floor
    w.twists         # (N, 2) [v m/s, omega rad/s], body frame
    w.time           # [s] since the start (the robots settle on their wheels before 0)
    w.n, w.radius    # robots, [m] disc radius for contacts
    w.peak_accel     # (N,) [m/s^2] peak |dv/dt| the physics produced (0.01 s windows)
    w.peak_alpha     # (N,) [rad/s^2]
    w.step(commands, dt, substeps)   # (N, 2) [v, omega] held over dt [s]: the drive ramps
                                     # its set-point at a_max / alpha_max per substep,
                                     # wheel speed = (v -+ omega track / 2) / wheel radius
    w.contacts(pair_radius=None)     # ((K, 2) pairs i < j closer than 2 radius, (N,) nearest [m])

    # for SIL (software in the loop): the world as two motors and cameras per robot
    w.set_wheel_targets(index, left_rad_s, right_rad_s)  # velocity set-points, held
    w.wheel_states(index) -> ((pos_l, pos_r) [rad], (vel_l, vel_r) [rad/s])  # encoders
    w.advance(dt)                    # physics only for dt [s], no command conversion
    w.render(index, camera_name=None, rng=None) -> BGR uint8 (H, W, 3)   # the raw image
    w.cameras        # [CameraSpec(name, x [m], y [m], yaw [rad], height [m], model)] per robot
    w.camera_model   # formation.render.CameraModel: K, D, size (model.to_fc() for the detector)
    w.drive          # DriveParams: wheel_radius [m], wheel_separation [m], torque limit, ...
    w.close()        # frees the renderers

Wheel speeds are positive when they roll the robot forward (both wheels; a mirrored
motor's sign is the emulated drive's business, as ``drive.direction`` on the robot).
``index`` is the row in ``ids`` (0: the leader in ``simulate()``). Nothing here imports
MuJoCo until a world is built: :mod:`formation.sim.mujoco.config` parses the scenario
section without it.
"""

import os

# MuJoCo picks its GL backend when it is first imported: EGL renders without a display
# (Mesa's software rasteriser on a headless machine). A user's own MUJOCO_GL wins; code
# that imports mujoco itself before this package must set MUJOCO_GL=egl first.
os.environ.setdefault("MUJOCO_GL", "egl")

from formation.sim.mujoco.config import DriveParams, MujocoConfig, parse_world  # noqa: E402

__all__ = ["DriveParams", "MujocoConfig", "MujocoWorld", "parse_world"]


def __getattr__(name):
    if name == "MujocoWorld":
        from formation.sim.mujoco.world import MujocoWorld  # noqa: PLC0415

        return MujocoWorld
    raise AttributeError(name)
