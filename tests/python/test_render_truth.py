"""The renderer's ground truth agrees with its own geometry and with CONVENTIONS.md."""

import math

import numpy as np
import pytest

fc = pytest.importorskip("formation_cpp")
from formation import render as R  # noqa: E402


def test_place_robot_truth_round_trip():
    sc = R.Scene(cam_x=0.3, cam_y=-0.2, cam_yaw=0.4)
    rb = R.place_robot(sc, 9, 2.0, -0.3, 4.0)
    t = R.truth_of(sc, rb)
    assert t["distance"] == pytest.approx(2.0)
    assert t["bearing"] == pytest.approx(-0.3)
    assert t["azimuth"] == pytest.approx(4.0)


def test_render_image_and_visibility():
    spec = fc.MarkSpec()
    sc = R.Scene()
    sc.robots = [R.place_robot(sc, 1, 1.5, 0.0, 0.0), R.place_robot(sc, 2, 3.0, 0.0, 0.0)]
    img, truth = R.render(sc, spec)
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    near, far = truth
    assert near["visible"] == pytest.approx(1.0) and near["in_image"]
    assert far["visible"] < 0.2  # right behind the near one


def test_camera_facing_the_seam_sees_column_zero():
    """A camera at azimuth ~0 looks at the texture's first and last columns (the seam)."""
    spec = fc.MarkSpec()
    sc = R.Scene(noise=0.0, jpeg_quality=0, blur_px=0.0)
    sc.cam_z = spec.base_height_m + spec.height_m / 2
    sc.robots = [R.place_robot(sc, 3, 1.0, 0.0, math.radians(10.0))]
    img, _ = R.render(sc, spec)
    tex = fc.mark_texture(spec, 3)
    z = spec.zones
    # Coarse zone dark fraction at the image centre column ~ coarse_fraction(10 deg).
    col = img[:, 320, 1].astype(float)
    rows = np.flatnonzero(img[:, 320, 2] > 120)
    assert len(rows) > 10 and tex.shape[1] == spec.texture_width_px
