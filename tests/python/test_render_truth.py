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
    assert tex.shape[1] == spec.texture_width_px
    # The image's centre column sees the surface point facing the camera (azimuth 10 deg,
    # 0.9 m away): its fine zone is dark up to fine_fraction(10 deg) from the bottom.
    f0 = 1.0 - z["bottom_colour"] - z["fine_zone"]
    def row(Y):  # image row of the height fraction Y (0 top) on that surface point
        return sc.camera.cy + sc.camera.fy * (sc.cam_z - (spec.base_height_m + spec.height_m * (1 - Y))) / 0.9
    v0, v1 = row(f0), row(f0 + z["fine_zone"])
    g = img[:, 320, 1].astype(float)
    white = g[int(v0) - 4:int(v0)].max()  # the guard above the zone
    a, b = int(np.ceil(v0 - 0.5)), int(np.floor(v1 + 0.5))  # rows whose pixels touch the zone
    dark = np.clip(1 - g[a:b] / white, 0, 1).sum()
    dark -= (b - 0.5 - v1) * np.clip(1 - g[b - 1] / white, 0, 1)  # the part of the last row below the zone
    frac = dark / (v1 - v0)
    assert frac == pytest.approx(spec.fine_fraction(math.radians(10.0)), abs=0.75 / (v1 - v0))
