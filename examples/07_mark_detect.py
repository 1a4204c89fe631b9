"""Print a mark, render a camera image of two robots wearing it, detect them.

    .venv/bin/python examples/07_mark_detect.py [OUT_DIR]     (default out/example_mark)

after `bash tools/quickstart.sh demo` (README, "Quick start"), which installs formation
and formation_cpp into .venv; or `source .venv/bin/activate` and `python examples/...`.

Writes OUT_DIR/mark_7.{png,pdf,json} and OUT_DIR/scene_annotated.png, prints the readings
next to the ground truth, and the leader's pose in the camera frame from its mark
(fc.relative_pose_from_mark).
"""

import math
import os
import sys

import cv2

import formation_cpp as fc
from formation import render
from formation.mark import AZIMUTH_MARGIN_MIN
from formation.mark.cli import annotate
from formation.mark.generate import generate

out = sys.argv[1] if len(sys.argv) > 1 else "out/example_mark"
os.makedirs(out, exist_ok=True)
png, pdf, sidecar = generate(7, out)
spec = fc.MarkSpec.from_json(sidecar)

scene = render.Scene()  # a level VGA camera, f = 525 px, at the origin
scene.robots = [render.place_robot(scene, 7, 1.6, 0.15, math.radians(150)),
                render.place_robot(scene, 42, 2.6, -0.2, math.radians(220))]
image, truth = render.render(scene, spec)

camera = fc.Camera(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480, dist=[0, 0, 0, 0, 0])
detector = fc.MarkDetector(camera, spec)
detections = detector.detect(image)
cv2.imwrite(os.path.join(out, "scene_annotated.png"), annotate(image, detections))
for d in detections:
    t = next(t for t in truth if t["id"] == d.id)
    pose = fc.relative_pose_from_mark(d.distance, d.bearing, d.azimuth)
    print(f"id {d.id}: distance {d.distance:.3f} m (true {t['distance']:.3f}), bearing {math.degrees(d.bearing):+.2f} deg "
          f"(true {math.degrees(t['bearing']):+.2f}), azimuth {math.degrees(d.azimuth):.1f} deg "
          f"(true {math.degrees(t['azimuth']):.1f}, margin {d.azimuth_margin:.2f}); pose in camera frame "
          f"x {pose.x:.2f} y {pose.y:.2f} theta {math.degrees(pose.theta):.1f} deg")
    if d.azimuth_margin < AZIMUTH_MARGIN_MIN:  # a far mark: another part of the pattern fits too
        print("  the azimuth (and theta) is not sound: use the distance and bearing only")
print(f"{len(detections)} marks in {detector.last_time * 1e3:.2f} ms")
