"""A configured camera pitch: Camera(pitch=), YAML keys, the renderer's pitched camera,
and marks measured correctly from a pitched camera (and wrongly without the pitch)."""

import dataclasses
import math

import cv2
import numpy as np
import pytest

fc = pytest.importorskip("formation_cpp")
from formation import render as R  # noqa: E402

ROS = """image_width: 640
image_height: 480
camera_name: front
camera_matrix:
  rows: 3
  cols: 3
  data: [525.0, 0, 319.5, 0, 525.0, 239.5, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.12, 0.03, 0.0005, -0.0004, 0]
"""

OPENCV = """%YAML:1.0
---
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 525., 0., 319.5, 0., 525., 239.5, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.12, 0.03, 0.0005, -0.0004, 0. ]
"""


def _cam(**kw):
    return fc.Camera(fx=525, fy=525, cx=319.5, cy=239.5, width=640, height=480, **kw)


# ------------------------------------------------------------------ Camera and YAML


def test_keyword_attribute_and_old_signature():
    assert _cam().pitch == 0.0
    assert _cam(dist=[0] * 5).pitch == 0.0
    c = _cam(dist=[-0.1, 0.01, 0, 0, 0], pitch=0.2)
    assert c.pitch == 0.2 and "pitch=0.2" in repr(c)
    c.pitch = -0.1
    assert c.pitch == -0.1
    with pytest.raises(ValueError, match=r"Camera\.pitch: .*80 deg"):
        _cam(pitch=math.radians(85))
    with pytest.raises(ValueError, match=r"Camera\.pitch"):
        _cam(pitch=float("nan"))


def test_projection_agrees_with_opencv_rotation():
    """Level point (x, y, 1) -> pixel equals cv2.projectPoints with the camera rotated by
    +pitch about its x axis (an independent implementation of the same convention)."""
    dist = [-0.2, 0.05, 0.0007, -0.0004, 0.01]
    for pitch in (math.radians(12.0), math.radians(-25.0)):
        c = _cam(dist=dist, pitch=pitch)
        K = np.array([[525, 0, 319.5], [0, 525, 239.5], [0, 0, 1.0]])
        pts = np.array([[x, y, 1.0] for x in (-0.5, 0.0, 0.3) for y in (-0.3, 0.0, 0.2, 0.45)])
        ref, _ = cv2.projectPoints(pts, np.array([pitch, 0.0, 0.0]), np.zeros(3), K, np.array(dist))
        for p, r in zip(pts, ref.reshape(-1, 2)):
            u, v = c.project_normalized(p[0], p[1])
            assert (u, v) == pytest.approx(tuple(r), abs=1e-6)
            x, y = c.undistort_pixel(u, v)
            assert (x, y) == pytest.approx((p[0], p[1]), abs=1e-9)
    # Positive looks down: the horizon ahead is above the image centre.
    u, v = _cam(pitch=math.radians(10)).project_normalized(0.0, 0.0)
    assert v == pytest.approx(239.5 - 525 * math.tan(math.radians(10)))


@pytest.mark.parametrize("text", [ROS, OPENCV], ids=["ros", "opencv"])
def test_yaml_pitch_keys(tmp_path, text):
    p = tmp_path / "cam.yaml"
    p.write_text(text)
    assert fc.Camera.from_yaml(str(p)).pitch == 0.0
    p.write_text(text + "pitch_deg: 15\n")
    assert fc.Camera.from_yaml(str(p)).pitch == pytest.approx(math.radians(15))
    p.write_text(text + "pitch_deg: -4.5\n")
    assert fc.Camera.from_yaml(str(p)).pitch == pytest.approx(math.radians(-4.5))
    p.write_text(text + "pitch_rad: 0.3\n")
    assert fc.Camera.from_yaml(str(p)).pitch == pytest.approx(0.3)


@pytest.mark.parametrize("text", [ROS, OPENCV], ids=["ros", "opencv"])
@pytest.mark.parametrize("extra, message", [
    ("pitch_deg: 85\n", "pitch_deg: must be finite and within (-80, 80) degrees, got 85"),
    ("pitch_deg: -80\n", "pitch_deg: must be finite and within (-80, 80) degrees, got -80"),
    ("pitch_deg: down\n", "pitch_deg: expected a number (degrees, positive looks down)"),
    ("pitch_deg: [1, 2]\n", "pitch_deg: expected a number (degrees, positive looks down)"),
    ("pitch_rad: 2.0\n", "pitch_rad: must be finite and within (-1.396, 1.396) radians, got 2"),
    ("pitch_deg: 10\npitch_rad: 0.1\n", "pitch_deg: give pitch_deg or pitch_rad, not both"),
])
def test_yaml_bad_pitch_is_a_clear_error(tmp_path, text, extra, message):
    p = tmp_path / "cam.yaml"
    p.write_text(text + extra)
    with pytest.raises(ValueError) as e:
        fc.Camera.from_yaml(str(p))
    assert str(e.value) == f"{p}: {message}"


# ------------------------------------------------------------------ renderer


def test_renderer_pitch_zero_default_and_to_fc():
    cam = R.CameraModel()
    assert cam.pitch == 0.0 and cam.to_fc().pitch == 0.0
    assert R.CameraModel(pitch=0.25).to_fc().pitch == 0.25


def test_rendered_pitched_mark_is_where_the_projection_says():
    """The ray caster (rays rotated by hand) and project_box (cv2 with a rotation vector)
    agree on where a pitched camera sees the mark; looking down moves it up the image."""
    spec = fc.MarkSpec()
    mid = spec.base_height_m + spec.height_m / 2
    boxes = {}
    for deg in (0.0, 15.0):
        sc = R.Scene(camera=R.CameraModel(pitch=math.radians(deg)), cam_z=mid, noise=0.0,
                     jpeg_quality=0, blur_px=0.0, boxes=[])
        sc.robots = [R.place_robot(sc, 5, 1.5, 0.2, 1.0)]
        img, truth = R.render(sc, spec)
        t = truth[0]
        assert t["distance"] == pytest.approx(1.5) and t["bearing"] == pytest.approx(0.2)
        x0, y0, x1, y1 = t["box"]
        b, g, r = (img[..., k].astype(int) for k in range(3))
        red = (r - np.maximum(b, g)) > 25  # the mark's colour zones (the room is grey)
        blue = (b - np.maximum(r, g)) > 25
        vs, us = np.nonzero(red | blue)
        assert len(vs) > 200
        assert x0 - 1 <= us.min() and us.max() <= x1 + 1, (deg, t["box"], us.min(), us.max())
        assert y0 - 1 <= vs.min() and vs.max() <= y1 + 1, (deg, t["box"], vs.min(), vs.max())
        boxes[deg] = t["box"]
    # A mark at camera height sits on the horizon: at the centre row when level, and
    # about fy tan(15 deg) = 141 px higher when the camera looks 15 deg down.
    level_c = 0.5 * (boxes[0.0][1] + boxes[0.0][3])
    pitched_c = 0.5 * (boxes[15.0][1] + boxes[15.0][3])
    assert level_c == pytest.approx(239.5, abs=3)
    assert level_c - pitched_c == pytest.approx(525 * math.tan(math.radians(15)), rel=0.06)


def test_renderer_rejects_a_pitch_it_cannot_render():
    sc = R.Scene(camera=R.CameraModel(pitch=math.radians(75)))
    with pytest.raises(ValueError, match="camera.pitch"):
        R.render(sc, fc.MarkSpec())


# ------------------------------------------------------------------ end to end

DISTANCES = (1.0, 1.5, 2.0, 2.5, 3.0)
BEARINGS = (-0.3, 0.0, 0.25)


def _errors(pitch_deg, cam_above_top, dist=(0.0,) * 5, decode_pitch=None, bearings=BEARINGS):
    """(distance error [%], bearing error [deg]) per mark at 1-3 m, None when missed."""
    spec = fc.MarkSpec()
    cam = R.CameraModel(pitch=math.radians(pitch_deg), dist=dist)
    dcam = cam if decode_pitch is None else dataclasses.replace(cam, pitch=decode_pitch)
    det = fc.MarkDetector(dcam.to_fc(), spec)
    rng = np.random.default_rng(7)
    out = []
    for d in DISTANCES:
        for b in bearings:
            sc = R.Scene(camera=cam, cam_z=spec.base_height_m + spec.height_m + cam_above_top)
            sc.robots = [R.place_robot(sc, 17, d, b, float(rng.uniform(0, 2 * math.pi)))]
            img, truth = R.render(sc, spec)
            t = truth[0]
            assert t["in_image"]
            found = [x for x in det.detect(img) if x.id == 17]
            if not found:
                out.append(None)
                continue
            x = found[0]
            out.append((100 * (x.distance - t["distance"]) / t["distance"],
                        math.degrees(math.remainder(x.bearing - t["bearing"], 2 * math.pi))))
    return out


def _fails(errs):
    return sum(1 for e in errs if e is None or abs(e[0]) >= 1.5 or abs(e[1]) >= 0.3)


# Measured (renderer defaults: blur 0.6 px, noise 3, JPEG 90; camera 0.15 m / 0.30 m above
# the mark's top; 15 marks at 1-3 m, bearings -0.3, 0, 0.25 rad):
#   pitch 10 deg, decoded with the pitch: 15/15 found, |distance error| <= 0.5 %,
#                 |bearing error| <= 0.09 deg;
#                 decoded as level:       13/15 found, distance +5.7..+5.9 % at 1 m,
#                 +2.8..+3.2 % at 1.5 m, bearing up to 0.36 deg.
#   pitch 20 deg, decoded with the pitch: 15/15, <= 0.51 %, <= 0.11 deg;
#                 decoded as level:       1/15 found (the columns miss the rings).
@pytest.mark.parametrize("pitch_deg, above", [(10.0, 0.15), (20.0, 0.30)])
def test_pitched_camera_measures_distance_and_bearing(pitch_deg, above):
    errs = _errors(pitch_deg, above)
    found = [e for e in errs if e is not None]
    assert len(found) >= 0.8 * len(errs), errs
    for dist_err, bearing_err in found:
        assert abs(dist_err) < 1.5, errs
        assert abs(bearing_err) < 0.3, errs
    # The same images decoded as if the camera were level are biased or missed: the test
    # can fail. (10 deg: +5.8 % at 1 m; 20 deg: almost nothing decodes.)
    level = _errors(pitch_deg, above, decode_pitch=0.0)
    assert _fails(level) >= 5, level
    if pitch_deg == 10.0:
        near = [e for e in level[:len(BEARINGS)] if e is not None]
        assert near and min(e[0] for e in near) > 3.0, level


def test_pitched_camera_with_distortion():
    """15 deg down through a barrel lens: the pitch and the distortion compose."""
    errs = _errors(15.0, 0.25, dist=(-0.2, 0.05, 0.0005, -0.0005, 0.0), bearings=(-0.3, 0.2))
    found = [e for e in errs if e is not None]
    assert len(found) >= 0.8 * len(errs), errs
    for dist_err, bearing_err in found:
        assert abs(dist_err) < 1.5 and abs(bearing_err) < 0.3, errs
