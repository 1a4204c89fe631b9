"""The physically based renderer's sensor model (numpy only, no Mitsuba needed)."""

import numpy as np
import pytest

pytest.importorskip("cv2")
from formation.pbr import sensor as S  # noqa: E402
from formation.pbr.scene import PbrCamera  # noqa: E402


def test_bayer_mosaic_matches_opencv_demosaic():
    """A flat colour survives mosaic -> cv2 BayerBG2BGR with its channels in place."""
    rgb = np.zeros((8, 8, 3), np.float32)
    rgb[...] = (0.8, 0.3, 0.1)
    raw = np.round(S.mosaic(rgb) * S.RAW_MAX).astype(np.uint16)
    bgr = S.demosaic(raw)
    assert bgr[4, 4] == pytest.approx([0.1, 0.3, 0.8], abs=2e-3)


def test_despeckle_removes_lone_spikes_keeps_thin_lines():
    img = np.full((20, 20, 3), 0.1, np.float32)
    img[5, 5] = 5.0  # a firefly
    img[12, 2:18] = 0.9  # a one-pixel bright ring seen edge-on
    out = S.despeckle(img)
    assert out[5, 5, 0] == pytest.approx(0.1, rel=1e-3)
    assert np.allclose(out[12, 2:18], 0.9)


def test_canvas_and_footprint_without_distortion_are_the_frame():
    cam = PbrCamera(f=525.0)
    grid = S.undistorted_grid(cam)
    assert grid[239, 319] == pytest.approx([(319 - 319.5) / 525, (239 - 239.5) / 525], abs=1e-9)
    canvas = S.canvas_for(cam, grid)
    assert canvas.f == 525.0 and canvas.width >= 640 and canvas.height >= 480
    inside = S.footprint(cam, canvas)
    assert int(inside.sum()) == 640 * 480
    mx, my = S.remap_maps(grid, canvas)
    assert mx[0, 0] == pytest.approx(canvas.cx - 319.5) and my[479, 639] == pytest.approx(canvas.cy + 239.5)


def test_barrel_distortion_needs_a_wider_canvas():
    """Barrel distortion shows more than the pinhole frame: the canvas holds every ray of
    the frame, and the footprint is where those rays land."""
    cam = PbrCamera(f=525.0, dist=(-0.2, 0.05, 0.0, 0.0, 0.0))
    grid = S.undistorted_grid(cam)
    canvas = S.canvas_for(cam, grid)
    assert canvas.width > 660 and canvas.height > 490
    mx, my = S.remap_maps(grid, canvas)
    assert mx.min() >= 0 and my.min() >= 0 and mx.max() <= canvas.width - 1 and my.max() <= canvas.height - 1
    inside = S.footprint(cam, canvas)
    hit = inside[np.round(my).astype(int), np.round(mx).astype(int)]
    assert hit[1:-1, 1:-1].all()
    assert not inside[0, 0] and inside.sum() > 640 * 480


def test_response_curve_is_monotone_and_bounded():
    x = np.linspace(0, 1.5, 200, dtype=np.float32)
    for gamma, contrast in ((2.2, 0.0), (1.8, 0.35), (2.6, 0.2)):
        y = S.response(x, gamma, contrast)
        assert y.min() >= 0 and y.max() <= 1 and (np.diff(y) >= -1e-7).all()


def test_motion_blur_is_rendered_as_a_smear_not_ghosts():
    """One camera pose per pixel of image motion (up to one per sample): a 5 px turn
    blur takes 5 poses, a still camera one."""
    from formation.pbr import render as PR
    from formation.pbr.scene import PbrScene

    sc = PbrScene(seed=0, room=(-1, 1, -1, 1, 2.5), wall_seeds=(0,) * 6, spp=8, subframes=1)
    sc.camera.omega, sc.camera.v, sc.camera.exposure_s = 0.0, 0.0, 0.01
    assert PR.subframes_for(sc) == 1
    sc.camera.omega = 5.0 / (0.01 * sc.camera.f)  # 5 px during the exposure
    assert PR.blur_px(sc.camera) == pytest.approx(5.0) and PR.subframes_for(sc) == 5
    sc.camera.omega *= 10
    assert PR.subframes_for(sc) == 8
