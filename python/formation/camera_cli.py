"""``formation camera calibrate | show``: intrinsics from chessboard images, written as a
ROS camera_info YAML that ``formation_cpp.Camera.from_yaml`` (and ROS) read."""

from __future__ import annotations

import glob
import math
import os

from formation.errors import UserError


def calibrate(paths, cols, rows, square_m):
    """OpenCV calibration (plumb_bob) from chessboard images with cols x rows inner corners.
    Returns (camera dict, RMS reprojection error [px], used image count)."""
    import cv2
    import numpy as np

    objp = np.zeros((rows * cols, 3), np.float32)
    objp[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square_m
    obj_pts, img_pts, size = [], [], None
    from formation.user_yaml import check_regular_file  # noqa: PLC0415

    for p in paths:
        check_regular_file(p)  # a FIFO would block imread for ever
        img = cv2.imread(p, cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise UserError(f"{p}: not a readable image")
        if size is None:
            size = img.shape[::-1]
        elif img.shape[::-1] != size:
            raise UserError(f"{p}: size {img.shape[1]}x{img.shape[0]} differs from the first image's {size[0]}x{size[1]}")
        ok, corners = cv2.findChessboardCorners(img, (cols, rows), cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if not ok:
            continue
        corners = cv2.cornerSubPix(img, corners, (5, 5), (-1, -1),
                                   (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 40, 1e-3))
        obj_pts.append(objp)
        img_pts.append(corners)
    if len(obj_pts) < 3:
        raise UserError(f"chessboard {cols}x{rows}: found in {len(obj_pts)} of {len(paths)} images, need at least 3")
    rms, K, D, _, _ = cv2.calibrateCamera(obj_pts, img_pts, size, None, None)
    D = np.asarray(D).ravel().tolist() + [0.0] * 5
    cam = dict(width=int(size[0]), height=int(size[1]), fx=float(K[0, 0]), fy=float(K[1, 1]),
               cx=float(K[0, 2]), cy=float(K[1, 2]), dist=[float(x) for x in D[:5]])
    return cam, float(rms), len(obj_pts)


def camera_info_yaml(cam, name="camera"):
    """ROS camera_info YAML text (as camera_calibration writes it)."""
    K = [cam["fx"], 0.0, cam["cx"], 0.0, cam["fy"], cam["cy"], 0.0, 0.0, 1.0]
    P = [cam["fx"], 0.0, cam["cx"], 0.0, 0.0, cam["fy"], cam["cy"], 0.0, 0.0, 0.0, 1.0, 0.0]
    fmt = lambda v: "[" + ", ".join(f"{x:.8g}" for x in v) + "]"  # noqa: E731
    return (f"image_width: {cam['width']}\nimage_height: {cam['height']}\ncamera_name: {name}\n"
            f"camera_matrix:\n  rows: 3\n  cols: 3\n  data: {fmt(K)}\n"
            f"distortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: {fmt(cam['dist'])}\n"
            f"rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
            f"projection_matrix:\n  rows: 3\n  cols: 4\n  data: {fmt(P)}\n")


def cmd_calibrate(args):
    paths = []
    for pat in args.images:
        paths.extend(sorted(glob.glob(pat)) or [pat])
    for p in paths:
        if not os.path.exists(p):
            raise UserError(f"{p}: no such file")
    try:
        cols, rows = (int(x) for x in args.board.lower().split("x"))
    except ValueError:
        raise UserError(f"--board: expected COLSxROWS inner corners, e.g. 9x6, got '{args.board}'") from None
    if args.square_m <= 0:
        raise UserError("--square-m: must be > 0")
    cam, rms, n = calibrate(paths, cols, rows, args.square_m)
    with open(args.out, "w") as f:
        f.write(camera_info_yaml(cam, args.name))
    print(f"{args.out}: {n}/{len(paths)} images, RMS reprojection {rms:.3f} px, fx {cam['fx']:.1f} fy {cam['fy']:.1f} "
          f"cx {cam['cx']:.1f} cy {cam['cy']:.1f} k1 {cam['dist'][0]:+.4f}")
    return 0


def cmd_show(args):
    import formation_cpp as fc

    try:
        c = fc.Camera.from_yaml(args.yaml)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    print(c)
    print(f"horizontal field of view {math.degrees(2 * math.atan(c.width / 2 / c.fx)):.1f} deg")
    return 0


def register(subparsers):
    p = subparsers.add_parser("camera", help="camera intrinsics: calibrate from chessboards, show")
    sub = p.add_subparsers(dest="camera_command", metavar="ACTION")
    c = sub.add_parser("calibrate", help="calibrate from chessboard images -> camera_info YAML")
    c.add_argument("images", nargs="+", help="image files or glob patterns")
    c.add_argument("--board", default="9x6", help="inner corners COLSxROWS (default 9x6)")
    c.add_argument("--square-m", type=float, default=0.025, help="square size [m]")
    c.add_argument("--out", default="camera.yaml")
    c.add_argument("--name", default="camera")
    c.set_defaults(func=cmd_calibrate)
    s = sub.add_parser("show", help="print a camera YAML as the detector reads it")
    s.add_argument("yaml")
    s.set_defaults(func=cmd_show)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])
