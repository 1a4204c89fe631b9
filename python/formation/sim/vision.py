"""Vision in the loop: each follower's camera images rendered, read by the real detector.

:class:`VisionSensor` is a drop-in :class:`~formation.sim.sensors.SensorModel`. Each
period, for every observing robot and each of its cameras, it renders what that camera
sees of the other robots (``formation.render``: their marks, bodies, floor, walls, light,
noise, blur, JPEG, and occlusion between robots, all physical) and runs
``formation_cpp.MarkDetector`` on the image, as ``formation-robot`` does on a robot. The
readings are turned from the camera's frame into the robot's (the camera's mount), so
agents get exactly what the noise model gives them: (ID, distance, bearing, azimuth).

A read whose azimuth margin is under ``min_azimuth_margin`` (another part of the mark's
azimuth pattern fits about as well; docs/mark.md, section 7) is dropped: the agents'
trackers then coast, where ``formation-robot`` keeps its position and coasts only the
heading.

It costs a render per camera per observer per period (0.1-0.2 s for a VGA image), so it
suits small teams and short runs: ``sensor: {model: vision}`` in a scenario, or
``simulate(scenario, sensor=VisionSensor(...))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from formation.sim import geometry as geo
from formation.sim.sensors import PerObserverSensor, Truth


@dataclass
class VisionSensorConfig:
    #: camera mounts on the robot as (x [m] forward, y [m] left, yaw [rad]); default one
    #: camera at the robot's centre looking forward
    cameras: list = field(default_factory=lambda: [(0.0, 0.0, 0.0)])
    #: [m] optical centre above the floor; None: level with the middle of the mark
    camera_height: float | None = None
    #: the camera model (formation.render.CameraModel); None: VGA, f = 525 px, no distortion
    camera: object = None
    #: per mount, its own camera model (a camera_info of its own), or None for ``camera``;
    #: empty: every mount has ``camera``
    camera_models: list = field(default_factory=list)
    #: marks farther than this (centre to centre) are not rendered: they would not be read
    max_range: float = 6.0
    #: drop reads whose ``Detection.azimuth_margin`` is below this
    min_azimuth_margin: float = 0.05
    #: sub-samples per pixel side of the renderer (3 is the evaluation's; 1 is 2x faster)
    supersample: int = 1
    #: the room's walls stand this far [m] beyond the farthest robot from the camera
    room_margin: float = 4.0


def keep_best_reads(best: dict, dets, mount, min_azimuth_margin: float) -> int:
    """Adds one camera's detections to ``best`` (id -> (quality, (distance, bearing,
    azimuth) in the robot's frame)), keeping each mark's best read across cameras; reads
    under ``min_azimuth_margin`` are dropped. Returns how many were dropped."""
    dropped = 0
    for d in dets:
        if d.azimuth_margin < min_azimuth_margin:
            dropped += 1
            continue
        # the mark's pose in the camera's frame, then in the robot's
        in_cam = geo.relative_pose_from_mark(d.distance, d.bearing, d.azimuth)
        in_robot = geo.compose(np.asarray(mount, dtype=float), np.asarray(in_cam, dtype=float))
        reading = tuple(float(x) for x in geo.mark_from_relative(in_robot))
        if d.id not in best or d.quality > best[d.id][0]:
            best[d.id] = (d.quality, reading)
    return dropped


def per_mount_models(own, n_mounts: int, default) -> list:
    """The camera model of each of ``n_mounts`` mounts: ``own[k]`` where given (a camera's
    own camera_info), else ``default``; ``own`` empty or None: ``default`` everywhere."""
    own = list(own or [])
    if own and len(own) != n_mounts:
        raise ValueError(f"camera models: one per mount ({n_mounts}) or none, got {len(own)}")
    return [m if m is not None else default for m in own] if own else [default] * n_mounts


class VisionSensor(PerObserverSensor):
    """Renders each observer's cameras and reads the images with the real mark detector."""

    def __init__(self, config: VisionSensorConfig | None = None, spec=None):
        import formation_cpp as fc  # noqa: PLC0415 (the noise model needs no C++ module)
        from formation import render  # noqa: PLC0415

        self.config = config or VisionSensorConfig()
        c = self.config
        if not c.cameras:
            raise ValueError("VisionSensorConfig.cameras: needs at least one camera mount")
        if not (c.max_range > 0 and c.supersample >= 1 and 0 <= c.min_azimuth_margin <= 1):
            raise ValueError("VisionSensorConfig: max_range > 0, supersample >= 1 and "
                             f"min_azimuth_margin in [0, 1] (got {c.max_range}, {c.supersample}, "
                             f"{c.min_azimuth_margin})")
        self._render = render
        self.spec = spec if spec is not None else fc.MarkSpec()
        self.camera = c.camera if c.camera is not None else render.CameraModel()
        self.models = per_mount_models(c.camera_models, len(c.cameras), self.camera)
        # one detector per distinct model: each camera is read with its own calibration
        detectors = {}
        self.detectors = [detectors.setdefault(id(m), fc.MarkDetector(m.to_fc(), self.spec)) for m in self.models]
        self.detector = self.detectors[0]
        self.height = (c.camera_height if c.camera_height is not None
                       else self.spec.base_height_m + 0.5 * self.spec.height_m)
        self.half_fovs = [math.atan2(0.5 * m.width, m.fx) for m in self.models]
        self.half_fov = max(self.half_fovs)
        self.frames = 0            #: images rendered and read so far
        self.ambiguous = 0         #: reads dropped for their azimuth margin
        self.detect_time = 0.0     #: [s] in the detector, all frames

    def sense_one(self, truth: Truth, observer: int, rng: np.random.Generator):
        R = self._render
        c = self.config
        me = truth.poses[observer]
        others = [k for k in range(len(truth.ids)) if k != observer
                  and math.hypot(*(truth.poses[k, :2] - me[:2])) <= c.max_range]
        if not others:
            return []
        best: dict[int, tuple[float, tuple]] = {}   # id -> (quality, reading): one per mark
        for mount, model, detector, half_fov in zip(c.cameras, self.models, self.detectors, self.half_fovs):
            cam_pose = geo.compose(me, np.asarray(mount, dtype=float))
            # A camera with no robot in its field of view is not rendered (it could only
            # give false detections, which the evaluation measures: none in 10,000 frames).
            rel = geo.relative(cam_pose, truth.poses[others])
            dist = np.hypot(rel[:, 0], rel[:, 1])
            margin = np.arcsin(np.minimum(1.0, truth.radius / np.maximum(dist, 1e-9)))
            if not (np.abs(np.arctan2(rel[:, 1], rel[:, 0])) <= half_fov + margin).any():
                continue
            sc = R.Scene(camera=model)
            sc.cam_x, sc.cam_y, sc.cam_yaw = float(cam_pose[0]), float(cam_pose[1]), float(cam_pose[2])
            sc.cam_z = self.height
            sc.seed = int(rng.integers(0, 2**31 - 1))   # the image noise of this frame
            reach = c.max_range + c.room_margin
            sc.room = (sc.cam_x - reach, sc.cam_x + reach, sc.cam_y - reach, sc.cam_y + reach, 2.6)
            sc.robots = [R.Robot(id=int(truth.ids[k]), x=float(truth.poses[k, 0]), y=float(truth.poses[k, 1]),
                                 theta=float(truth.poses[k, 2]), body_radius=float(truth.radius))
                         for k in others]
            image, _ = R.render(sc, self.spec, supersample=c.supersample)
            dets = detector.detect(image)
            self.frames += 1
            self.detect_time += detector.last_time
            self.ambiguous += keep_best_reads(best, dets, mount, c.min_azimuth_margin)
        return [(rid,) + r for rid, (_, r) in best.items()]
