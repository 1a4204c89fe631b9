"""``formation mark generate | detect | evaluate | scenes``."""

from __future__ import annotations

import json
import math
import os
import sys

from formation.errors import UserError
from formation.mark import AZIMUTH_MARGIN_MIN


def _ids(text):
    """'7' or '0-9' or '1,5,9' -> list of ints."""
    out = []
    try:
        for part in str(text).split(","):
            if "-" in part:
                a, b = part.split("-", 1)
                out.extend(range(int(a), int(b) + 1))
            else:
                out.append(int(part))
    except ValueError:
        raise UserError(f"--id: expected N, A-B or a comma list, got '{text}'") from None
    for i in out:
        if not 0 <= i <= 255:
            raise UserError(f"--id: {i} is out of range 0..255")
    return out


def cmd_generate(args):
    from formation.mark import generate as G

    if args.radius_m <= 0 or args.height_m <= 0:
        raise UserError("--radius-m/--height-m: must be > 0")
    try:
        spec = G.make_spec(args.radius_m, args.height_m, args.base_height_m, args.design,
                           args.fine_periods, args.px_per_mm)
    except ValueError as exc:
        raise UserError(f"mark spec: {exc}") from None
    for i in _ids(args.id):
        try:
            paths = G.generate(i, args.out, spec=spec, paper=args.paper)
        except ValueError as exc:
            raise UserError(str(exc)) from None
        except OSError as exc:
            raise UserError(f"{args.out}: {exc}") from None
        for p in paths:
            print(p)
    return 0


def _load(path, loader):
    """loader(path), with a missing file or a bad one as a one-line UserError."""
    if not os.path.exists(path):
        raise UserError(f"{path}: no such file")
    try:
        return loader(path)
    except ValueError as exc:
        raise UserError(str(exc)) from None


def _load_camera(path):
    import formation_cpp as fc

    return _load(path, fc.Camera.from_yaml)


def _load_spec(path):
    import formation_cpp as fc

    if path is None:
        return fc.MarkSpec()
    return _load(path, fc.MarkSpec.from_json)


def annotate(image, dets):
    """A copy of the image with each detection's box and reading drawn on it."""
    import cv2

    out = image.copy()
    for d in dets:
        x, y, w, h = d.box
        cv2.rectangle(out, (x, y), (x + w, y + h), (0, 255, 0), 1)
        label = (f"#{d.id} {d.distance:.2f}m b{math.degrees(d.bearing):+.1f} a{math.degrees(d.azimuth):.0f}"
                 + ("?" if d.azimuth_margin < AZIMUTH_MARGIN_MIN else ""))
        cv2.putText(out, label, (x, max(10, y - 4)), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 255, 0), 1, cv2.LINE_AA)
    return out


def detection_dict(d):
    return {"id": d.id, "distance_m": d.distance, "bearing_deg": math.degrees(d.bearing),
            "azimuth_deg": math.degrees(d.azimuth), "bearing": d.bearing, "azimuth": d.azimuth,
            "box": list(d.box), "quality": d.quality, "azimuth_margin": d.azimuth_margin,
            "azimuth_ambiguous": d.azimuth_margin < AZIMUTH_MARGIN_MIN}


def cmd_detect(args):
    """Detections per image: text, a JSON array of one object per image (``--json``, the
    same shape for one image or many) or one such object per line (``--jsonl``, printed
    as each image is done)."""
    import cv2
    import formation_cpp as fc

    cam = _load_camera(args.camera)
    spec = _load_spec(args.spec)
    det = fc.MarkDetector(cam, spec)
    results = []
    from formation.user_yaml import read_user_image  # noqa: PLC0415

    for k, path in enumerate(args.images):
        img = read_user_image(path, cv2.IMREAD_COLOR)  # OpenCV's own warnings kept off the terminal
        if (img.shape[1], img.shape[0]) != (cam.width, cam.height):
            print(f"formation: warning: {path}: {img.shape[1]}x{img.shape[0]} differs from the camera's "
                  f"{cam.width}x{cam.height}", file=sys.stderr)
        dets = det.detect(img)
        results.append({"image": path, "time_ms": det.last_time * 1e3,
                        "detections": [detection_dict(d) for d in dets]})
        if args.jsonl:
            print(json.dumps(results[-1]), flush=True)
        elif not args.json:
            print(f"{path}: {len(dets)} mark(s) in {det.last_time * 1e3:.2f} ms")
            for d in dets:
                print(f"  id {d.id:3d}  distance {d.distance:6.3f} m  bearing {math.degrees(d.bearing):+7.2f} deg  "
                      f"azimuth {math.degrees(d.azimuth):6.1f} deg{'?' if d.azimuth_margin < AZIMUTH_MARGIN_MIN else ' '} "
                      f"quality {d.quality:.2f}  box {tuple(d.box)}")
            if any(d.azimuth_margin < AZIMUTH_MARGIN_MIN for d in dets):
                print(f"  (? azimuth margin under {AZIMUTH_MARGIN_MIN}: the azimuth may be another part of the pattern)")
        if args.annotate:
            out = args.annotate
            if len(args.images) > 1:
                stem, ext = os.path.splitext(args.annotate)
                out = f"{stem}_{k}{ext or '.png'}"
            if not cv2.imwrite(out, annotate(img, dets)):
                raise UserError(f"{out}: cannot write")
    if args.json:
        json.dump(results, sys.stdout, indent=2)
        print()
    return 0


def cmd_scenes(args):
    """`formation mark scenes`: cached frames + ground truth (formation.pbr.cache)."""
    from formation.pbr import cache as C

    seeds = C.parse_seeds(args.seeds)
    if args.spp < 1:
        raise UserError(f"--spp: must be >= 1, got {args.spp}")
    spec = _load_spec(args.spec)
    if args.background:
        pid, log = C.spawn_background(sys.argv[1:], args.out)
        print(f"rendering {len(seeds)} {args.renderer} frames into {args.out} in the background: pid {pid}, log {log}")
        return 0
    n = C.write_scenes(args.renderer, seeds, args.out, spec, spp=args.spp)
    print(f"{args.out}: {n} frame(s) rendered, {len(seeds) - n} already there")
    return 0


def register(subparsers):
    p = subparsers.add_parser("mark", help="identity marks: generate, detect, evaluate")
    sub = p.add_subparsers(dest="mark_command", metavar="ACTION")

    g = sub.add_parser("generate", help="write mark_N.png, mark_N.pdf (true scale) and mark_N.json")
    g.add_argument("--id", required=True, help="robot ID 0..255, a range A-B or a comma list")
    g.add_argument("--out", required=True, help="output directory")
    g.add_argument("--radius-m", type=float, default=0.10, help="cylinder radius [m] (default 0.10)")
    g.add_argument("--height-m", type=float, default=0.20, help="mark height [m] (default 0.20)")
    g.add_argument("--base-height-m", type=float, default=0.30, help="floor to the mark's bottom edge [m]")
    g.add_argument("--design", choices=["coded", "zigzag", "triangle"], default="coded",
                   help="azimuth zones: coded zigzag (default: every 90 deg window unique), "
                        "uniform zigzag, or the paper's triangle")
    g.add_argument("--fine-periods", type=int, default=8, help="teeth over 360 deg (--design zigzag only)")
    g.add_argument("--px-per-mm", type=float, default=4.0, help="texture resolution on the print")
    g.add_argument("--paper", choices=["a4", "letter"], default="a4")
    g.set_defaults(func=cmd_generate)

    d = sub.add_parser("detect", help="detect marks in images")
    d.add_argument("images", nargs="+", metavar="IMAGE")
    d.add_argument("--camera", required=True, help="camera YAML (ROS camera_info or OpenCV)")
    d.add_argument("--spec", help="mark sidecar JSON (default: the default mark)")
    fmt = d.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true",
                     help="print a JSON array with one object per image (also for one image)")
    fmt.add_argument("--jsonl", action="store_true",
                     help="print JSON lines: one object per image, as each is done")
    d.add_argument("--annotate", metavar="OUT.png", help="write the image with detections drawn")
    d.set_defaults(func=cmd_detect)

    from formation.mark import protocol

    protocol.register_evaluate(sub)

    import argparse

    s = sub.add_parser("scenes", help="render frames with ground truth into a cache directory (resumable)",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    s.add_argument("--renderer", choices=["project", "pbr"], default="pbr",
                   help="project: formation.render; pbr: Mitsuba 3 (pip install formation[pbr])")
    s.add_argument("--seeds", default="0:300", help="seeds A:B (B excluded)")
    s.add_argument("--out", default="out/pbr_cache", help="cache directory (frames are not for git)")
    s.add_argument("--spp", type=int, default=8, help="pbr: path-tracing samples per pixel over the exposure")
    s.add_argument("--spec", help="mark sidecar JSON (default: the default mark)")
    s.add_argument("--background", action="store_true", help="detach and log to OUT/render.log")
    s.set_defaults(func=cmd_scenes)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])
