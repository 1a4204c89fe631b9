"""Renders apps/config/sample_frames/: what the example follower's front camera would see,
so that `formation-robot --config apps/config/follower.yaml --dry-run` runs without a
camera (docs/deployment.md, "Dry run").

The follower (robot 2) closes in on its leader (robot 1, the mark of apps/config/mark.json)
from 1.6 m to 1.0 m, the leader drifting from straight ahead to 12 deg right, seen from
behind-left. The camera is apps/config/camera_front.yaml (640 x 480, f = 525 px) at the
height of the mark's centre. formation.render draws the room, the light, sensor noise and
JPEG; a fixed seed makes the frames the same on every run.

    PYTHONPATH=build/NAME/cpp/bindings:python .venv/bin/python tools/make_sample_frames.py
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import cv2
import yaml

import formation_cpp as fc
from formation import render

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "apps" / "config"
N_FRAMES = 8
JPEG_QUALITY = 80  # eight VGA frames in about 0.2 MB


def camera_from_yaml(path: Path) -> render.CameraModel:
    cam = fc.Camera.from_yaml(str(path))
    return render.CameraModel(fx=cam.fx, fy=cam.fy, cx=cam.cx, cy=cam.cy, width=cam.width,
                              height=cam.height, dist=tuple(cam.dist))


def frame_poses(n: int):
    """(distance [m], bearing [rad], azimuth [rad]) of the leader per frame: closing in,
    drifting right, the camera seen from behind-left (azimuth 170 -> 150 deg)."""
    for k in range(n):
        s = k / max(n - 1, 1)
        yield (1.6 - 0.6 * s, math.radians(-12.0 * s), math.radians(170.0 - 20.0 * s))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=CONFIG / "sample_frames")
    args = ap.parse_args(argv)
    spec = fc.MarkSpec.from_json(str(CONFIG / "mark.json"))
    leader_id = int(yaml.safe_load((CONFIG / "follower.yaml").read_text())["follower"]["leader_id"])
    args.out.mkdir(parents=True, exist_ok=True)
    total = 0
    for k, (d, b, a) in enumerate(frame_poses(N_FRAMES)):
        scene = render.Scene(camera=camera_from_yaml(CONFIG / "camera_front.yaml"), seed=k,
                             jpeg_quality=0)
        scene.cam_z = spec.base_height_m + 0.5 * spec.height_m
        scene.robots = [render.place_robot(scene, leader_id, d, b, a)]
        image, _ = render.render(scene, spec)
        path = args.out / f"front_{k:02d}.jpg"
        ok = cv2.imwrite(str(path), image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            raise SystemExit(f"cannot write {path}")
        total += path.stat().st_size
        print(f"{path.relative_to(REPO) if path.is_relative_to(REPO) else path}: "
              f"d {d:.2f} m, bearing {math.degrees(b):+.1f} deg, azimuth {math.degrees(a):.0f} deg")
    print(f"{N_FRAMES} frames, {total / 1e3:.0f} kB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
