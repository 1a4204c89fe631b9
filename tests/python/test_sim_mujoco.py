"""The MuJoCo world (formation.sim.mujoco): the model, its motion, its cameras, a run.

Skipped without the optional extra ``mujoco`` (CI installs it: tools/quickstart.sh).
Every world here is small (one to three robots, no clutter where the test is about
physics), so the module runs in well under a minute on two shared cores.
"""

from __future__ import annotations

import copy
import math
import os

import numpy as np
import pytest
import yaml

# MuJoCo picks its GL backend when it is imported: EGL (headless) must be chosen first
os.environ.setdefault("MUJOCO_GL", "egl")
pytest.importorskip("mujoco")
fc = pytest.importorskip("formation_cpp")

from formation.errors import UserError  # noqa: E402
from formation.render import CameraModel  # noqa: E402
from formation.sim import geometry as geo  # noqa: E402
from formation.sim import scenario as scn  # noqa: E402
from formation.sim.mujoco.config import DriveParams, MujocoConfig  # noqa: E402
from formation.sim.mujoco.world import MujocoWorld  # noqa: E402
from formation.sim.world import ActuatorLimits, World  # noqa: E402

LIM = ActuatorLimits()   # a_max 0.5 m/s^2, alpha_max 3 rad/s^2


def bare(ids=(1,), poses=((0.0, 0.0, 0.0),), **kw):
    """A world without clutter or posters (physics tests need no room)."""
    cfg = kw.pop("config", None) or MujocoConfig(clutter=0, posters=0)
    return MujocoWorld(list(ids), list(poses), [LIM] * len(ids), config=cfg, **kw)


def test_mjcf_is_built_from_the_drive_parameters():
    import mujoco

    d = DriveParams(wheel_radius=0.07, wheel_separation=0.42, chassis_mass=9.0, wheel_mass=0.5,
                    wheel_torque_max=0.8, velocity_gain=1.5)
    w = bare(config=MujocoConfig(drive=d, clutter=0, posters=0))
    m = w.model
    jid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
    bid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)  # noqa: E731
    left, right = bid("robot1_wheel_left"), bid("robot1_wheel_right")
    assert m.body_pos[left] == pytest.approx([0, 0.21, 0.07])
    assert m.body_pos[right] == pytest.approx([0, -0.21, 0.07])
    assert m.jnt_axis[jid("robot1_left")] == pytest.approx([0, 1, 0])
    assert m.body_mass[bid("robot1")] == pytest.approx(9.0)
    assert m.body_mass[left] == pytest.approx(0.5)
    # a uniform cylinder of the robot's radius and the chassis' height about the vertical
    assert m.body_inertia[bid("robot1")][2] == pytest.approx(0.5 * 9.0 * 0.25**2, rel=1e-6)
    for k in range(m.nu):
        assert m.actuator_forcerange[k] == pytest.approx([-0.8, 0.8])
        assert m.actuator_gainprm[k][0] == pytest.approx(1.5)
    # the mark: the generator's texture, on a mesh from base_height_m to its top
    spec = w.spec
    tex = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TEXTURE, "mark_1")
    assert (m.tex_width[tex], m.tex_height[tex]) == (spec.texture_width_px, spec.texture_height_px)
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "robot1_mark")
    local = m.mesh_vert[m.mesh_vertadr[0]:m.mesh_vertadr[0] + m.mesh_vertnum[0]]
    world = local @ w.data.geom_xmat[g].reshape(3, 3).T + w.data.geom_xpos[g]
    centre = w.poses[0, :2]
    assert np.hypot(*(world[:, :2] - centre).T) == pytest.approx(spec.radius_m, abs=1e-6)
    assert world[:, 2].min() == pytest.approx(spec.base_height_m, abs=1e-3)   # settled by < 1 mm
    assert world[:, 2].max() == pytest.approx(spec.base_height_m + spec.height_m, abs=1e-3)


def test_bad_drive_parameters_are_named():
    with pytest.raises(ValueError, match="world.drive.wheel_radius"):
        bare(config=MujocoConfig(drive=DriveParams(wheel_radius=-0.1)))


@pytest.mark.parametrize("v, omega", [(0.45, 0.0), (0.3, 1.2), (0.0, -1.5)])
def test_a_command_is_reached_within_the_acceleration_limits(v, omega):
    w = bare()
    for _ in range(40):                     # 4 s: ramps take at most 0.9 s at these limits
        w.step(np.array([[v, omega]]), 0.1, 10)
    got = w.twists[0]
    assert got[0] == pytest.approx(v, abs=0.005)
    assert got[1] == pytest.approx(omega, abs=0.01)
    assert w.peak_accel[0] <= LIM.a_max * 1.03
    assert w.peak_alpha[0] <= LIM.alpha_max * 1.03
    assert w.peak_accel[0] + w.peak_alpha[0] > 0.4  # it did accelerate


def test_commands_outside_the_limits_are_clipped_and_nan_brakes():
    w = bare()
    for _ in range(30):
        w.step(np.array([[5.0, 0.0]]), 0.1, 10)
    assert w.twists[0, 0] == pytest.approx(LIM.v_max, abs=0.005)
    for _ in range(30):
        w.step(np.array([[np.nan, np.nan]]), 0.1, 10)
    assert abs(w.twists[0, 0]) < 0.005


def test_straight_and_arc_agree_with_the_kinematic_world():
    """10 s: 4 s straight at 0.4 m/s, then an arc at (0.3 m/s, 0.4 rad/s). The wheel loop
    lags its set-point by about 0.04 s, which the kinematic world does not: a centimetre or
    two and about a degree apart at the end."""
    mw, kw = bare(), World([1], [(0.0, 0.0, 0.0)], [LIM])
    for k in range(100):
        c = np.array([[0.4, 0.0] if k < 40 else [0.3, 0.4]])
        mw.step(c, 0.1, 10)
        kw.step(c, 0.1, 10)
    d = mw.poses[0] - kw.poses[0]
    assert math.hypot(d[0], d[1]) < 0.03
    assert abs(geo.wrap_pi(d[2])) < math.radians(2.0)
    assert mw.time == pytest.approx(kw.time)


def test_wheel_interface_for_sil():
    w = bare()
    r, s = w.drive.wheel_radius, w.drive.wheel_separation
    w.set_wheel_targets(0, 2.0, 3.0)
    for _ in range(30):
        w.advance(0.05)
    (pl, pr), (vl, vr) = w.wheel_states(0)
    assert (vl, vr) == pytest.approx((2.0, 3.0), abs=0.02)
    assert pr > pl > 0                      # encoders count forward roll
    assert w.twists[0] == pytest.approx([r * 2.5, r * 1.0 / s], abs=0.003)
    assert w.time == pytest.approx(1.5)
    with pytest.raises(ValueError, match="left_rad_s"):
        w.set_wheel_targets(0, float("nan"), 0.0)
    with pytest.raises(ValueError, match="dt"):
        w.advance(-1.0)


def test_walls_stop_a_robot():
    w = bare(region=(-1.0, 1.0, -1.0, 1.0), config=MujocoConfig(room_margin=1.0, clutter=0, posters=0))
    for _ in range(100):                     # the wall's inner face is at x = 2
        w.step(np.array([[0.5, 0.0]]), 0.1, 10)
    assert w.poses[0, 0] < 2.0 - w.radius + 0.01


def _camera_scene(camera, distance, phi, bearing):
    """Leader 1 at the origin (heading 0.3 rad), follower 2 at (distance, phi) in its frame,
    turned so that the leader is at ``bearing`` in the follower's camera."""
    lead = np.array([0.0, 0.0, 0.3])
    pos = geo.compose(lead, np.array([distance * math.cos(phi), distance * math.sin(phi), 0.0]))
    to_leader = math.atan2(lead[1] - pos[1], lead[0] - pos[0])
    follower = (pos[0], pos[1], to_leader - bearing)
    return bare((1, 2), (tuple(lead), follower), camera_model=camera, mounts=[(0.0, 0.0, 0.0)],
                config=MujocoConfig(clutter=6, posters=4))


@pytest.mark.parametrize("dist", [(0.0, 0.0, 0.0, 0.0, 0.0), (-0.28, 0.09, 0.0005, -0.0004, 0.0)])
def test_a_follower_camera_frame_is_read_by_the_mark_detector(dist):
    cam = CameraModel(dist=dist, cx=322.0, cy=236.0)
    phi, bearing, distance = math.radians(150), math.radians(-18), 1.6
    w = _camera_scene(cam, distance, phi, bearing)
    image = w.render(1)
    assert image.shape == (480, 640, 3) and image.dtype == np.uint8
    dets = fc.MarkDetector(cam.to_fc(), w.spec).detect(image)
    assert [d.id for d in dets] == [1]
    rel = geo.relative(w.poses[1], w.poses[0])     # the truth after settling
    truth_d = math.hypot(rel[0], rel[1])
    assert dets[0].distance == pytest.approx(truth_d, rel=0.02)
    assert geo.wrap_pi(dets[0].bearing - math.atan2(rel[1], rel[0])) == pytest.approx(0.0, abs=math.radians(0.5))
    assert geo.wrap_pi(dets[0].azimuth - phi) == pytest.approx(0.0, abs=math.radians(5))


def test_the_observer_does_not_see_itself_and_unknown_cameras_are_named():
    w = bare((1, 2), ((0.0, 0.0, 0.0), (-1.0, 0.0, 0.0)), mounts=[(0.0, 0.0, math.pi)])
    w.config.image_noise = 0.0
    # robot 1's camera looks backwards, from inside its own mark, at robot 2's
    dets = fc.MarkDetector(w.camera_model.to_fc(), w.spec).detect(w.render(0))
    assert [d.id for d in dets] == [2]
    with pytest.raises(ValueError, match="no camera 'rear'"):
        w.render(0, "rear")


def _exp1(**extra):
    data = yaml.safe_load((scn.builtin_dir() / "exp1.yaml").read_text())
    data.update(extra)
    return data


def test_the_world_section_is_parsed_and_checked(tmp_path):
    sc = scn.parse(_exp1(world="mujoco"), "t.yaml")
    assert isinstance(sc.world, MujocoConfig)
    assert scn.parse(_exp1(world={"model": "kinematic"}), "t.yaml").world is None
    assert scn.parse(_exp1(), "t.yaml").world is None
    sc = scn.parse(_exp1(world={"model": "mujoco", "drive": {"wheel_radius_m": 0.05}, "clutter": 0}), "t.yaml")
    assert sc.world.drive.wheel_radius == 0.05 and sc.world.clutter == 0
    bad = [({"model": "bullet"}, "world.model: expected one of kinematic, mujoco"),
           ({"model": "mujoco", "drive": {"wheel_radius_m": -1}}, "world.drive.wheel_radius_m: must be > 0"),
           ({"model": "mujoco", "drive": {"caster_radius_m": 0.2}}, "world.drive.caster_radius_m: must be below"),
           ({"model": "mujoco", "camera_info": "nope.yaml"}, "world.camera_info: no such file"),
           ({"model": "kinematic", "clutter": 3}, "world.clutter: does not apply here"),
           ({"model": "mujoco", "cluter": 3}, "did you mean 'clutter'")]
    for world, msg in bad:
        with pytest.raises(UserError, match=msg.replace("(", r"\(")):
            scn.parse(_exp1(world=world), "t.yaml")
    big = _exp1(world="mujoco")
    big["formation"] = [{"follower": 300, "leader": 1, "l_m": 0.8, "phi_deg": 150}]
    big["initial"]["poses"][1]["id"] = 300
    with pytest.raises(UserError, match="IDs 0..255"):
        scn.parse(big, "t.yaml")
    info = tmp_path / "cam.yaml"
    info.write_text(yaml.safe_dump({"image_width": 320, "image_height": 240,
                                    "camera_matrix": {"rows": 3, "cols": 3,
                                                      "data": [260, 0, 160, 0, 260, 120, 0, 0, 1]},
                                    "distortion_model": "plumb_bob",
                                    "distortion_coefficients": {"rows": 1, "cols": 5, "data": [0, 0, 0, 0, 0]}}))
    sc = scn.parse(_exp1(world={"model": "mujoco", "camera_info": "cam.yaml"}), str(tmp_path / "s.yaml"))
    assert sc.world.camera_info == str(info)


def test_exp1_forms_in_the_mujoco_world_with_vision_on_its_frames():
    """exp1, 8 s, the follower's cameras rendered by MuJoCo each period and read by the
    real detector: it forms, keeps the acceleration limits and sees its leader."""
    from formation.sim import metrics
    from formation.sim.run import simulate

    data = _exp1(world={"model": "mujoco", "clutter": 4, "posters": 3, "msaa_samples": 0})
    data["duration_s"] = 8
    data["leader"]["path"][0]["duration_s"] = 8
    # the leader starts 42 deg to the follower's right: a front camera and one at -45 deg
    data["sensor"] = {"model": "vision", "cameras": [{"x_m": 0.1, "y_m": 0.0, "yaw_deg": 0},
                                                     {"x_m": 0.07, "y_m": -0.07, "yaw_deg": -45}]}
    sc = scn.parse(copy.deepcopy(data), "exp1_mujoco.yaml")
    res = simulate(sc, progress=False)
    m = metrics.run_metrics(res)
    f = m["followers"][0]
    assert f["formed_time_s"] is not None and f["formed_time_s"] < 6.0
    assert f["last_half_rms_e_l_m"] < 0.03
    assert m["team"]["collisions"] == 0
    assert res.extra["world"] == "mujoco"
    assert (res.status[len(res.t) // 2:, 0] == 0).mean() > 0.9   # the leader's mark was read
    assert res.peak_accel.max() <= LIM.a_max * 1.05


def test_runs_repeat_exactly_and_the_room_follows_its_seed():
    def run(seed):
        w = MujocoWorld([1, 2], [(0.0, 0.0, 0.0), (-1.0, 0.5, 0.2)], [LIM] * 2,
                        config=MujocoConfig(seed=seed, clutter=5, posters=2))
        for k in range(20):
            w.step(np.array([[0.3, 0.2 * (k % 3 - 1)], [0.35, -0.1]]), 0.1, 10)
        return w.poses, w.model.geom_pos.copy()
    (p1, g1), (p2, g2), (p3, g3) = run(4), run(4), run(5)
    assert np.array_equal(p1, p2) and np.array_equal(g1, g2)
    assert not np.array_equal(g1, g3)        # another room
    assert np.abs(p1 - p3).max() < 1e-9      # the same physics: clutter stays clear of the robots
