"""``formation camera chessboard | calibrate | show``: a printable chessboard, intrinsics
from pictures of it written as a ROS camera_info YAML that
``formation_cpp.Camera.from_yaml`` (and ROS) read (docs/calibration.md)."""

from __future__ import annotations

import glob
import math
import os

from formation.errors import UserError


#: fewest views calibrate accepts, and how many it asks for (docs/calibration.md)
MIN_VIEWS = 3
GOOD_VIEWS = 10


def _find_board(img, cols, rows, fast=False):
    import cv2

    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | (cv2.CALIB_CB_FAST_CHECK if fast else 0)
    return cv2.findChessboardCorners(img, (cols, rows), flags)


def board_hint(images, cols, rows, tries=3):
    """When no image shows a cols x rows board: the inner-corner count that one of the
    first `tries` images does show, among the near counts (the squares counted instead
    of the inner corners, one off either way, rows and columns swapped), as
    ``(cols, rows, path)``; None if none of them fits either."""
    near = [(cols - 1, rows - 1), (cols + 1, rows + 1), (cols - 1, rows), (cols, rows - 1),
            (cols + 1, rows), (cols, rows + 1), (rows, cols), (cols - 2, rows - 2)]
    near = [(c, r) for c, r in dict.fromkeys(near) if c >= 2 and r >= 2 and (c, r) != (cols, rows)]
    for path, img in images[:tries]:
        for c, r in near:
            if _find_board(img, c, r, fast=True)[0]:
                return c, r, path
    return None


def calibrate(paths, cols, rows, square_m):
    """OpenCV calibration (plumb_bob) from chessboard images with cols x rows inner corners.
    Returns (camera dict, RMS reprojection error [px], used image paths, rejected
    [(path, reason)]). Too few views is a UserError that lists the rejected images and,
    when no image shows the board, the inner-corner count that fits (board_hint)."""
    import cv2
    import numpy as np

    from formation.user_yaml import read_user_image  # noqa: PLC0415

    objp = np.zeros((rows * cols, 3), np.float32)
    objp[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square_m
    obj_pts, img_pts, size, used, rejected, unfound = [], [], None, [], [], []
    for p in paths:
        try:
            img = read_user_image(p, cv2.IMREAD_GRAYSCALE)
        except UserError as exc:
            rejected.append((p, str(exc).split(": ", 1)[-1]))
            continue
        if size is None:
            size = img.shape[::-1]
        elif img.shape[::-1] != size:
            rejected.append((p, f"size {img.shape[1]}x{img.shape[0]} differs from the first image's {size[0]}x{size[1]}"))
            continue
        ok, corners = _find_board(img, cols, rows)
        if not ok:
            rejected.append((p, f"no {cols}x{rows} chessboard found (the whole board in view, sharp, not in glare?)"))
            unfound.append((p, img))
            continue
        corners = cv2.cornerSubPix(img, corners, (5, 5), (-1, -1),
                                   (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 40, 1e-3))
        obj_pts.append(objp)
        img_pts.append(corners)
        used.append(p)
    if len(obj_pts) < MIN_VIEWS:
        groups: dict[str, list] = {}
        for p, why in rejected:
            groups.setdefault(why, []).append(p)
        listed = "; ".join(f"{', '.join(ps[:3])}{f' and {len(ps) - 3} more' if len(ps) > 3 else ''}: {why}"
                           for why, ps in groups.items())
        hint = ""
        if not obj_pts and unfound:
            fit = board_hint(unfound, cols, rows)
            hint = (f" Hint: {fit[2]} shows a {fit[0]}x{fit[1]} board: --board counts inner corners (the "
                    f"squares minus one each way), try --board {fit[0]}x{fit[1]}." if fit else
                    " Hint: --board counts inner corners (a board of 10 x 7 squares is --board 9x6).")
        raise UserError(f"chessboard {cols}x{rows}: found in {len(obj_pts)} of {len(paths)} images, need at least "
                        f"{MIN_VIEWS} (rejected: {listed}).{hint}")
    rms, K, D, _, _ = cv2.calibrateCamera(obj_pts, img_pts, size, None, None)
    D = np.asarray(D).ravel().tolist() + [0.0] * 5
    cam = dict(width=int(size[0]), height=int(size[1]), fx=float(K[0, 0]), fy=float(K[1, 1]),
               cx=float(K[0, 2]), cy=float(K[1, 2]), dist=[float(x) for x in D[:5]])
    return cam, float(rms), used, rejected


#: landscape paper [mm] and the margin a printer leaves [mm]
PAPER_MM = {"a4": (297.0, 210.0), "letter": (279.4, 215.9)}
PAPER_MARGIN_MM = 8.0
#: [mm] band under the board for its caption and the scale bar
CAPTION_MM = 12.0


def chessboard(out, cols, rows, square_m, paper="a4"):
    """A printable chessboard with cols x rows inner corners ((cols + 1) x (rows + 1)
    squares of square_m), centred on landscape `paper`, its inner-corner count, square
    size and a 100 mm scale bar printed under it. PDF at true scale; PNG at 300 dpi."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    w, h = PAPER_MM[paper]
    sq = square_m * 1000.0
    bw, bh = (cols + 1) * sq, (rows + 1) * sq
    room_w, room_h = w - 2 * PAPER_MARGIN_MM, h - 2 * PAPER_MARGIN_MM - CAPTION_MM
    if bw > room_w or bh > room_h:
        most = min(room_w / (cols + 1), room_h / (rows + 1)) / 1000.0
        raise UserError(f"--square-m {square_m:g}: a {cols}x{rows} board ({cols + 1} x {rows + 1} squares) is "
                        f"{bw:.0f} x {bh:.0f} mm, more than {paper} leaves ({room_w:.0f} x {room_h:.0f} mm); "
                        f"use --square-m {math.floor(most * 1000) / 1000:g} or less")
    fig = plt.figure(figsize=(w / 25.4, h / 25.4))
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    ax.set_axis_off()
    x0 = (w - bw) / 2
    y0 = PAPER_MARGIN_MM + CAPTION_MM + (room_h - bh) / 2
    for r in range(rows + 1):
        for c in range(cols + 1):
            if (r + c) % 2 == 0:
                ax.add_patch(Rectangle((x0 + c * sq, y0 + r * sq), sq, sq, fc="k", ec="none"))
    ax.add_patch(Rectangle((x0, y0), bw, bh, fill=False, ec="0.6", lw=0.3))
    ax.text(x0, PAPER_MARGIN_MM + 7.5, f"{cols} x {rows} inner corners (--board {cols}x{rows}), squares "
            f"{sq:g} mm (--square-m {square_m:g})", fontsize=10, va="bottom")
    ax.text(x0, PAPER_MARGIN_MM + 3.5, "Print at 100 % (no fit-to-page), glue flat on a rigid board, measure a "
            "square and pass what you measure. Bar: 100 mm.", fontsize=7, va="bottom")
    ax.add_patch(Rectangle((x0, PAPER_MARGIN_MM), 100.0, 2.0, fc="k", ec="none"))
    out = str(out)
    if not out.lower().endswith((".pdf", ".png")):
        raise UserError(f"--out {out}: give a .pdf (true scale) or a .png (300 dpi) file name")
    try:
        fig.savefig(out, dpi=300)
    except OSError as exc:
        raise UserError(f"{out}: cannot write: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    return out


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


def _board(text):
    try:
        cols, rows = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise UserError(f"--board: expected COLSxROWS inner corners, e.g. 9x6, got '{text}'") from None
    if cols < 2 or rows < 2:
        raise UserError(f"--board {text}: at least 2x2 inner corners")
    return cols, rows


def cmd_calibrate(args):
    paths = []
    for pat in args.images:
        paths.extend(sorted(glob.glob(pat)) or [pat])
    for p in paths:
        if not os.path.exists(p):
            raise UserError(f"{p}: no such file")
    cols, rows = _board(args.board)
    if args.square_m <= 0:
        raise UserError("--square-m: must be > 0")
    cam, rms, used, rejected = calibrate(paths, cols, rows, args.square_m)
    for p, why in rejected:
        print(f"rejected {p}: {why}")
    with open(args.out, "w") as f:
        f.write(camera_info_yaml(cam, args.name))
    print(f"{args.out}: {len(used)}/{len(paths)} images, RMS reprojection {rms:.3f} px, fx {cam['fx']:.1f} "
          f"fy {cam['fy']:.1f} cx {cam['cx']:.1f} cy {cam['cy']:.1f} k1 {cam['dist'][0]:+.4f}")
    if len(used) < GOOD_VIEWS:
        print(f"note: {len(used)} views used; {GOOD_VIEWS}-20 views from varied poses (tilted, near and far, "
              "the board in every part of the image) give a steadier calibration (docs/calibration.md)")
    return 0


def cmd_chessboard(args):
    cols, rows = _board(args.board)
    if args.square_m <= 0:
        raise UserError("--square-m: must be > 0")
    print(chessboard(args.out, cols, rows, args.square_m, args.paper))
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
    p = subparsers.add_parser("camera", help="camera intrinsics: print a chessboard, calibrate from it, show")
    sub = p.add_subparsers(dest="camera_command", metavar="ACTION")
    c = sub.add_parser("calibrate", help="calibrate from chessboard images -> camera_info YAML")
    c.add_argument("images", nargs="+", help="image files or glob patterns")
    c.add_argument("--board", default="9x6", help="inner corners COLSxROWS (default 9x6)")
    c.add_argument("--square-m", type=float, default=0.025, help="square size [m]")
    c.add_argument("--out", default="camera.yaml", help="camera_info YAML to write (default camera.yaml)")
    c.add_argument("--name", default="camera", help="camera_name in the YAML")
    c.set_defaults(func=cmd_calibrate)
    b = sub.add_parser("chessboard", help="write a printable chessboard (PDF at true scale, or PNG)")
    b.add_argument("--out", default="chessboard.pdf", help="board.pdf or board.png (default chessboard.pdf)")
    b.add_argument("--board", default="9x6", help="inner corners COLSxROWS (default 9x6)")
    b.add_argument("--square-m", type=float, default=0.025, help="square size [m] (default 0.025)")
    b.add_argument("--paper", choices=sorted(PAPER_MM), default="a4", help="paper, landscape (default a4)")
    b.set_defaults(func=cmd_chessboard)
    s = sub.add_parser("show", help="print a camera YAML as the detector reads it")
    s.add_argument("yaml")
    s.set_defaults(func=cmd_show)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])
