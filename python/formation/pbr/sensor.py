"""What a small colour camera does after the lens, in numpy: lens distortion,
vignetting, auto-exposure, white balance, a Bayer mosaic with shot and read noise,
demosaicing (OpenCV), a response curve, sharpening and JPEG.

Input: linear RGB radiance of the PINHOLE image on a canvas larger than the frame
(``Canvas``), averaged over the exposure's sub-frames (motion blur), its lone
path-tracing fireflies clamped (``despeckle``). Output: the raw
(distorted) BGR uint8 frame the detector reads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

RAW_MAX = 1023  # 10-bit raw


@dataclass
class Canvas:
    """The pinhole image Mitsuba renders: the frame's f, centred, with a margin so that
    every pixel of the distorted frame has a source. ``scale`` > 1 renders finer pixels
    (the ground truth's mask pass)."""

    width: int
    height: int
    f: float  # [px of this canvas]
    scale: int = 1

    @property
    def cx(self):
        return (self.width - 1) / 2.0

    @property
    def cy(self):
        return (self.height - 1) / 2.0

    @property
    def fov_x_deg(self):
        return math.degrees(2.0 * math.atan((self.width / 2.0) / self.f))


def undistorted_grid(cam):
    """Normalised undistorted coordinates (x, y) of every pixel centre of the frame."""
    u, v = np.meshgrid(np.arange(cam.width, dtype=np.float64), np.arange(cam.height, dtype=np.float64))
    pts = np.stack([u.ravel(), v.ravel()], 1)[:, None, :]
    K = np.array([[cam.f, 0, cam.cx], [0, cam.f, cam.cy], [0, 0, 1.0]])
    und = cv2.undistortPoints(pts, K, np.array(cam.dist, float), None, np.eye(3),
                              criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10))
    return und.reshape(cam.height, cam.width, 2)


def canvas_for(cam, grid, scale=1):
    """The smallest centred pinhole canvas (plus 3 px) that covers the distorted frame."""
    half_w = float(np.abs(grid[..., 0]).max()) * cam.f + 3.0
    half_h = float(np.abs(grid[..., 1]).max()) * cam.f + 3.0
    half_w, half_h = max(half_w, cam.width / 2.0), max(half_h, cam.height / 2.0)
    w, h = 2 * int(math.ceil(half_w)), 2 * int(math.ceil(half_h))
    return Canvas(w * scale, h * scale, cam.f * scale, scale)


def remap_maps(grid, canvas):
    """cv2.remap maps from the frame's pixels to the canvas (same rays)."""
    mx = (grid[..., 0] * canvas.f + canvas.cx).astype(np.float32)
    my = (grid[..., 1] * canvas.f + canvas.cy).astype(np.float32)
    return mx, my


def footprint(cam, canvas, window=None):
    """Boolean canvas mask (of window = (x0, y0, x1, y1), default all): pixels whose ray
    lands inside the distorted frame."""
    x0, y0, x1, y1 = window or (0, 0, canvas.width, canvas.height)
    u, v = np.meshgrid(np.arange(x0, x1, dtype=np.float64), np.arange(y0, y1, dtype=np.float64))
    x = (u - canvas.cx) / canvas.f
    y = (v - canvas.cy) / canvas.f
    k1, k2, p1, p2, k3 = cam.dist
    r2 = x * x + y * y
    rad = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    ud, vd = xd * cam.f + cam.cx, yd * cam.f + cam.cy
    return (ud >= -0.5) & (ud < cam.width - 0.5) & (vd >= -0.5) & (vd < cam.height - 0.5) & (rad > 0.2)


def _luma(rgb):
    return 0.2126 * rgb[..., 0] + 0.7152 * rgb[..., 1] + 0.0722 * rgb[..., 2]


def vignette(img, cam, amount):
    """Multiplies by 1 - amount * (r / r_corner)^2 (a cos^4 law's first term)."""
    yy, xx = np.mgrid[0:cam.height, 0:cam.width].astype(np.float32)
    rr = ((xx - cam.cx) ** 2 + (yy - cam.cy) ** 2) / (cam.cx ** 2 + cam.cy ** 2)
    return img * (1.0 - amount * rr)[..., None]


def auto_exposure(img, ev_bias):
    """Centre-weighted average metering to 18 % grey, off by ev_bias stops."""
    h, w = img.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    wgt = np.exp(-(((xx - w / 2) / (0.35 * w)) ** 2 + ((yy - h / 2) / (0.35 * h)) ** 2))
    mean = float((_luma(img) * wgt).sum() / wgt.sum())
    return img * (0.18 * 2.0 ** ev_bias / max(mean, 1e-6))


# OpenCV's COLOR_BayerBG2BGR (named after the second row's 2nd and 3rd pixels) reads a
# raw image whose even rows are R G R G ... and odd rows G B G B ... (the test on a flat
# colour in tests/python/test_pbr_sensor.py checks it).


def mosaic(rgb):
    """Linear RGB -> one-channel raw in the BayerBG layout above."""
    h, w = rgb.shape[:2]
    raw = np.empty((h, w), np.float32)
    raw[0::2, 0::2] = rgb[0::2, 0::2, 0]
    raw[0::2, 1::2] = rgb[0::2, 1::2, 1]
    raw[1::2, 0::2] = rgb[1::2, 0::2, 1]
    raw[1::2, 1::2] = rgb[1::2, 1::2, 2]
    return raw


def sensor_noise(raw, rng, full_well, read_noise):
    """Shot noise (Poisson in electrons, as Gaussian) and read noise, 10-bit quantised."""
    e = np.clip(raw, 0.0, 1.0) * full_well
    e = e + rng.normal(0.0, 1.0, e.shape).astype(np.float32) * np.sqrt(e + read_noise ** 2)
    return np.clip(np.round(e / full_well * RAW_MAX), 0, RAW_MAX).astype(np.uint16)


def demosaic(raw16):
    """OpenCV's bilinear demosaic -> linear BGR float 0-1."""
    return cv2.cvtColor(raw16, cv2.COLOR_BayerBG2BGR).astype(np.float32) / RAW_MAX


def response(lin, gamma, contrast):
    """Camera response: a gamma, then an S-curve around mid-grey; 0-1 in and out."""
    y = np.power(np.clip(lin, 0.0, 1.0), 1.0 / gamma)
    return np.clip(y + contrast * y * (1.0 - y) * (2.0 * y - 1.0) * 2.0, 0.0, 1.0)


def despeckle(radiance, ratio=1.5):
    """Path-tracing fireflies out: a pixel brighter than `ratio` times the brightest of
    its 8 neighbours (in luma) takes that neighbour's colour. A one-pixel line keeps its
    neighbours along the line, so thin rings survive; a lone spike does not."""
    y = _luma(radiance).astype(np.float32)
    ring = np.ones((3, 3), np.uint8)
    ring[1, 1] = 0
    nmax = cv2.dilate(y, ring)
    spike = y > ratio * nmax + 1e-4
    if not spike.any():
        return radiance
    out = radiance.copy()
    scale = (nmax[spike] / np.maximum(y[spike], 1e-9))[:, None]
    out[spike] = radiance[spike] * scale
    return out


def finish(radiance, cam, sensor, rng, maps):
    """Canvas radiance (linear RGB, H x W x 3) -> the camera's BGR uint8 frame."""
    lin = cv2.remap(despeckle(radiance.astype(np.float32)), maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    lin = vignette(lin, cam, sensor.vignette)
    lin = auto_exposure(lin, sensor.ev_bias) * np.asarray(sensor.wb_error, np.float32)
    raw = sensor_noise(mosaic(lin), rng, sensor.full_well, sensor.read_noise)
    bgr = response(demosaic(raw), sensor.gamma, sensor.contrast)
    img = bgr * 255.0
    if sensor.sharpen > 0:
        blur = cv2.GaussianBlur(img, (0, 0), 1.0)
        img = img + sensor.sharpen * (img - blur)
    img = np.clip(img + 0.5, 0, 255).astype(np.uint8)
    if sensor.jpeg_quality:
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(sensor.jpeg_quality)])
        img = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    return img
