"""Vision in the loop: rendered camera images read by the real mark detector drive the
simulated followers (formation.sim.vision)."""

import dataclasses
import math

import numpy as np
import pytest

from formation.sim import geometry as geo
from formation.sim import load_scenario, run_metrics, simulate
from formation.sim.sensors import Truth
from formation.sim.vision import VisionSensor, VisionSensorConfig

MOUNTS = [(0.1, 0.0, 0.0), (0.07, 0.07, math.radians(45)), (0.07, -0.07, math.radians(-45))]


def truth_of(poses):
    poses = np.array(poses, dtype=float)
    return Truth(ids=np.array([1, 2, 3][:len(poses)]), poses=poses, radius=0.2, time=0.0)


def test_readings_in_the_robot_frame_match_the_truth():
    """Through any of three mounted cameras, each reading (ID, distance, bearing, azimuth)
    is the leader's relative to the follower's centre, within the detector's accuracy."""
    vs = VisionSensor(VisionSensorConfig(cameras=MOUNTS))
    rng = np.random.default_rng(3)
    for leader, follower in (([2.0, 0.2, 0.5], [0.0, 0.0, 0.0]),     # forward camera
                             ([1.0, 1.3, 2.0], [0.0, 0.0, 0.1]),     # left camera (bearing ~ 43 deg)
                             ([0.5, -1.2, -1.0], [0.0, 0.0, -0.2])):  # right camera
        t = truth_of([leader, follower])
        got = vs.sense_one(t, 1, rng)
        assert [g[0] for g in got] == [1]
        d, b, a = geo.mark_from_relative(geo.relative(t.poses[1], t.poses[0]))
        assert got[0][1] == pytest.approx(d, rel=0.01)
        assert abs(math.degrees(geo.wrap_pi(got[0][2] - b))) < 0.2
        assert abs(math.degrees(geo.wrap_pi(got[0][3] - a))) < 2.0
    assert vs.frames >= 3 and vs.ambiguous == 0


def test_only_what_a_camera_sees_is_read():
    """No camera looks backwards: a robot behind is not read (and not rendered); a robot
    hidden behind another robot's body is not read either."""
    vs = VisionSensor(VisionSensorConfig(cameras=MOUNTS[:1]))
    rng = np.random.default_rng(4)
    assert vs.sense_one(truth_of([[-2.0, 0.0, 0.0], [0.0, 0.0, 0.0]]), 1, rng) == []
    assert vs.frames == 0  # nothing in view: no image rendered
    got = vs.sense_one(truth_of([[1.5, 0.0, 0.0], [0.0, 0.0, 0.0], [3.0, 0.0, 1.0]]), 1, rng)
    assert [g[0] for g in got] == [1]


def test_bad_config_is_a_clear_error():
    with pytest.raises(ValueError, match="cameras"):
        VisionSensor(VisionSensorConfig(cameras=[]))
    with pytest.raises(ValueError, match="min_azimuth_margin"):
        VisionSensor(VisionSensorConfig(min_azimuth_margin=3.0))


def test_follower_forms_on_its_own_camera_images():
    """The built-in `vision` scenario (exp1 with three rendered cameras), cut to 8 s: the
    follower reaches its slot on detections alone, as with the noise model."""
    sc = load_scenario("vision")
    sc = dataclasses.replace(sc, duration=8.0)
    vs = VisionSensor(sc.vision)
    f = run_metrics(simulate(sc, sensor=vs))["followers"][0]
    assert f["formed_time_s"] is not None and f["formed_time_s"] < 5.0
    assert abs(f["final_e_l_m"]) < 0.02 and abs(f["final_e_phi_deg"]) < 2.0
    assert f["leader_not_seen_ticks"] <= 3
    assert vs.frames >= 60
