"""Each camera of a robot with its own calibration (``sensor.cameras[k].camera_info``):
parsed from the scenario, rendered and read with that camera's model in the kinematic
vision sensor, in the MuJoCo world and in the configs `formation sil` writes.

A read with the wrong model is easy to tell: a mark imaged with f = 320 px and read with
f = 525 px comes out 525 / 320 = 1.64 times too far.
"""

from __future__ import annotations

import math
import os
import subprocess

import numpy as np
import pytest

import formation_cpp as fc
from formation.errors import UserError
from formation.render import CameraModel
from formation.sil import configs
from formation.sim import scenario as scn
from formation.sim.sensors import Truth
from formation.sim.vision import VisionSensor
from robot_helpers import robot_binary, sil_configs

WIDE = CameraModel(fx=320.0, fy=320.0, cx=159.5, cy=119.5, width=320, height=240)
SCENARIO = """name: two_lenses
description: a follower with a wide camera ahead and the default camera behind
duration_s: 5
leader:
  id: 1
  path: [{type: line, speed_m_s: 0.2, duration_s: 5}]
formation: [{follower: 2, leader: 1, l_m: 1.5, phi_deg: 180}]
initial: {in_formation: {offset_m: 0.0}}
sensor:
  model: vision
  cameras:
    - {yaw_deg: 0, camera_info: wide.yaml}
    - {yaw_deg: 180}
"""


@pytest.fixture
def scenario(tmp_path):
    (tmp_path / "wide.yaml").write_text(configs.camera_info_yaml(WIDE))
    (tmp_path / "s.yaml").write_text(SCENARIO)
    return scn.load(str(tmp_path / "s.yaml"))


def test_a_camera_takes_its_own_camera_info(scenario, tmp_path):
    models = scenario.vision.camera_models
    assert len(models) == 2 and models[1] is None
    assert (models[0].fx, models[0].width, models[0].height) == (320.0, 320, 240)
    (tmp_path / "bad.yaml").write_text(SCENARIO.replace("wide.yaml", "missing.yaml"))
    with pytest.raises(UserError, match=r"sensor\.cameras\[0\]\.camera_info.*no such file"):
        scn.load(str(tmp_path / "bad.yaml"))
    (tmp_path / "junk.yaml").write_text("image_width: 0\n")
    (tmp_path / "bad2.yaml").write_text(SCENARIO.replace("wide.yaml", "junk.yaml"))
    with pytest.raises(UserError, match=r"sensor\.cameras\[0\]\.camera_info.*junk\.yaml"):
        scn.load(str(tmp_path / "bad2.yaml"))


def test_the_vision_sensor_reads_each_camera_with_its_model(scenario):
    sensor = VisionSensor(scenario.vision)
    assert sensor.detectors[0] is not sensor.detectors[1]
    # robot 2 at the origin; robot 1 ahead (the wide camera) and robot 3 behind (default)
    truth = Truth(np.array([2, 1, 3]), np.array([[0.0, 0.0, 0.0], [1.5, 0.1, 0.0], [-2.0, 0.0, 0.3]]), 0.25, 0.0)
    reads = {r[0]: r for r in sensor.sense_one(truth, 0, np.random.default_rng(1))}
    assert set(reads) == {1, 3}
    assert reads[1][1] == pytest.approx(math.hypot(1.5, 0.1), rel=0.05)
    assert reads[3][1] == pytest.approx(2.0, rel=0.05)


def test_the_mujoco_world_renders_and_reads_each_camera_with_its_model(scenario):
    os.environ.setdefault("MUJOCO_GL", "egl")
    pytest.importorskip("mujoco")
    from formation.sim.mujoco.camera import MujocoVisionSensor
    from formation.sim.mujoco.config import MujocoConfig
    from formation.sim.mujoco.world import MujocoWorld

    w = MujocoWorld([2, 1], [(0.0, 0.0, 0.0), (1.5, 0.0, math.pi)], [scenario.limits] * 2,
                    config=MujocoConfig(clutter=0, posters=0), mounts=scenario.vision.cameras,
                    camera_models=scenario.vision.camera_models)
    try:
        assert [c.model.fx for c in w.cameras] == [320.0, 525.0]
        assert w.render(0, "cam0").shape == (240, 320, 3) and w.render(0, "cam1").shape == (480, 640, 3)
        truth = Truth(w.ids, w.poses, w.radius, 0.0)
        reads = MujocoVisionSensor(w).sense_one(truth, 0, np.random.default_rng(1))
        assert [r[0] for r in reads] == [1]
        assert reads[0][1] == pytest.approx(1.5, rel=0.05)
    finally:
        w.close()


def test_sil_writes_each_cameras_own_camera_info(scenario, tmp_path):
    plans = sil_configs(scenario, tmp_path)
    own = tmp_path / "configs" / "camera_info_cam0.yaml"
    assert own.is_file() and not (tmp_path / "configs" / "camera_info_cam1.yaml").exists()
    assert fc.Camera.from_yaml(str(own)).fx == 320.0
    follower = next(p for p in plans if p.id == 2)
    r = subprocess.run([str(robot_binary()), "--config", str(follower.config), "--check"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert str(own) in r.stdout and str(tmp_path / "configs" / "camera_info.yaml") in r.stdout
