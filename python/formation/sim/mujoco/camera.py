"""Cameras of the MuJoCo world: lens distortion after rendering, and the vision sensor.

MuJoCo renders an ideal pinhole image. :class:`Lens` turns it into the raw image of a
camera with OpenCV plumb_bob distortion (k1, k2, p1, p2, k3): the pinhole image is
rendered larger than the output where the distortion pulls in rays from beyond the
output's pinhole field of view, and each output pixel is looked up (bilinear) where its
undistorted ray lands, so the detector gets what a real lens gives it and undoes it
with the same K and D.

:class:`MujocoVisionSensor` is the vision mode of the simulator on MuJoCo frames: the
same readings as :class:`formation.sim.vision.VisionSensor` (the camera's detections
moved to the robot's frame through the mount, ambiguous azimuths dropped), from images
that ``MujocoWorld.render`` makes.
"""

from __future__ import annotations

import math

import numpy as np

from formation.sim import geometry as geo
from formation.sim.sensors import PerObserverSensor, Truth
from formation.sim.vision import keep_best_reads

#: a pinhole render is at most this many times the output's size per side (a fisheye
#: needs another model; plumb_bob this strong is out of its range anyway)
MAX_PAD = 2.0


class Lens:
    """What to render for a camera model (``render_size``, ``principal`` of the pinhole
    image) and how to distort that render into the raw image (``apply``)."""

    def __init__(self, model):
        import cv2  # noqa: PLC0415

        self.model = m = model
        self.size = (int(m.width), int(m.height))
        self.maps = None
        if not any(float(k) != 0.0 for k in m.dist):
            self.render_size, self.principal = self.size, (float(m.cx), float(m.cy))
            return
        w, h = self.size
        uu, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        pts = np.stack([uu.ravel(), vv.ravel()], -1)[:, None, :]
        K = np.array([[m.fx, 0, m.cx], [0, m.fy, m.cy], [0, 0, 1.0]])
        D = np.asarray(m.dist, float)
        und = cv2.undistortPoints(pts, K, D, None, None, None,
                                  (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10))[:, 0, :]
        # the inverse must map back onto each pixel: else the lens folds over (a
        # calibration extrapolated past its image) and no render can show it
        back, _ = cv2.projectPoints(np.concatenate([und, np.ones((len(und), 1))], 1), np.zeros(3), np.zeros(3), K, D)
        err = np.abs(back[:, 0, :] - pts[:, 0, :]).max() if np.isfinite(und).all() else np.inf
        if not err < 0.05:
            raise ValueError(f"camera distortion {tuple(m.dist)}: cannot be inverted over the image "
                             f"({err:.3g} px off)")
        up, vp = m.fx * und[:, 0], m.fy * und[:, 1]    # pinhole pixels, relative to the principal point
        lo_u, hi_u = max(up.min(), -MAX_PAD * w / 2) - 1, min(up.max(), MAX_PAD * w / 2) + 1
        lo_v, hi_v = max(vp.min(), -MAX_PAD * h / 2) - 1, min(vp.max(), MAX_PAD * h / 2) + 1
        rw, rh = int(math.ceil(hi_u - lo_u)) + 1, int(math.ceil(hi_v - lo_v)) + 1
        self.render_size = (rw, rh)
        self.principal = (-lo_u, -lo_v)
        self.maps = ((up - lo_u).reshape(h, w).astype(np.float32), (vp - lo_v).reshape(h, w).astype(np.float32))

    def apply(self, pinhole_bgr: np.ndarray) -> np.ndarray:
        """The raw (distorted) image from the pinhole render."""
        if self.maps is None:
            return pinhole_bgr
        import cv2  # noqa: PLC0415

        return cv2.remap(pinhole_bgr, self.maps[0], self.maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


class MujocoVisionSensor(PerObserverSensor):
    """Each observer's MuJoCo cameras rendered and read by ``formation_cpp.MarkDetector``.

    ``world`` is the :class:`~formation.sim.mujoco.world.MujocoWorld` whose cameras these
    are (it holds the truth the images show; ``Truth`` decides only which cameras have a
    robot in view and are worth rendering, as VisionSensor does); ``config`` the
    scenario's :class:`~formation.sim.vision.VisionSensorConfig` (range, azimuth margin).
    """

    def __init__(self, world, config=None, spec=None):
        import formation_cpp as fc  # noqa: PLC0415
        from formation.sim.vision import VisionSensorConfig  # noqa: PLC0415

        self.world = world
        self.config = config or VisionSensorConfig()
        self.spec = spec if spec is not None else world.spec
        self.camera = world.camera_model
        # each camera read with its own calibration: one detector per distinct model
        detectors = {}
        self.detectors = {c.name: detectors.setdefault(id(c.model), fc.MarkDetector(c.model.to_fc(), self.spec))
                          for c in world.cameras}
        self.detector = self.detectors[world.cameras[0].name]
        self.half_fovs = {c.name: math.atan2(0.5 * c.model.width, c.model.fx) for c in world.cameras}
        self.half_fov = max(self.half_fovs.values())
        self.frames = 0            #: images rendered and read so far
        self.ambiguous = 0         #: reads dropped for their azimuth margin
        self.detect_time = 0.0     #: [s] in the detector, all frames
        self.render_time = 0.0     #: [s] in MujocoWorld.render, all frames

    def sense_one(self, truth: Truth, observer: int, rng: np.random.Generator):
        import time  # noqa: PLC0415

        c = self.config
        me = truth.poses[observer]
        others = [k for k in range(len(truth.ids)) if k != observer
                  and math.hypot(*(truth.poses[k, :2] - me[:2])) <= c.max_range]
        if not others:
            return []
        best: dict[int, tuple[float, tuple]] = {}   # id -> (quality, reading): one per mark
        for cam in self.world.cameras:
            mount = np.array([cam.x, cam.y, cam.yaw])
            rel = geo.relative(geo.compose(me, mount), truth.poses[others])
            dist = np.hypot(rel[:, 0], rel[:, 1])
            margin = np.arcsin(np.minimum(1.0, truth.radius / np.maximum(dist, 1e-9)))
            if not (np.abs(np.arctan2(rel[:, 1], rel[:, 0])) <= self.half_fovs[cam.name] + margin).any():
                continue    # nobody in view: a render could only give false detections
            t0 = time.perf_counter()
            image = self.world.render(observer, cam.name, rng=rng)
            self.render_time += time.perf_counter() - t0
            detector = self.detectors[cam.name]
            dets = detector.detect(image)
            self.frames += 1
            self.detect_time += detector.last_time
            self.ambiguous += keep_best_reads(best, dets, mount, c.min_azimuth_margin)
        return [(rid,) + r for rid, (_, r) in best.items()]
