"""`formation camera calibrate` recovers the focal length of synthetic chessboard views,
and its YAML loads back through formation_cpp.Camera.from_yaml."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")
fc = pytest.importorskip("formation_cpp")
ROOT = Path(__file__).resolve().parents[2]


def board_views(folder, K, n=8, cols=9, rows=6, sq=0.03):
    """Chessboard pictures from several poses, drawn by a homography (pinhole)."""
    px = 40
    board = np.full(((rows + 3) * px, (cols + 3) * px), 255, np.uint8)
    for r in range(rows + 1):
        for c in range(cols + 1):
            if (r + c) % 2 == 0:
                board[(r + 1) * px:(r + 2) * px, (c + 1) * px:(c + 2) * px] = 0
    rng = np.random.default_rng(1)
    paths = []
    for i in range(n):
        rvec = rng.uniform(-0.45, 0.45, 3)
        tvec = np.array([rng.uniform(-0.1, 0.05), rng.uniform(-0.08, 0.03), rng.uniform(0.45, 0.7)])
        R_, _ = cv2.Rodrigues(rvec)
        # Board pixel (u, v) -> board plane metres (x, y) with the first inner corner at 0.
        S = np.array([[sq / px, 0, -2 * px * sq / px], [0, sq / px, -2 * px * sq / px], [0, 0, 1]])
        Hm = K @ np.column_stack([R_[:, 0], R_[:, 1], tvec]) @ S
        img = cv2.warpPerspective(board, Hm, (640, 480), borderValue=160)
        p = folder / f"board_{i}.png"
        cv2.imwrite(str(p), cv2.GaussianBlur(img, (0, 0), 0.7))
        paths.append(str(p))
    return paths


def test_calibrate_round_trip(tmp_path):
    K = np.array([[520.0, 0, 322.0], [0, 520.0, 238.0], [0, 0, 1]])
    board_views(tmp_path, K)
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([p for p in (env.get("PYTHONPATH"), str(ROOT / "python")) if p])
    out = tmp_path / "cam.yaml"
    r = subprocess.run([sys.executable, "-m", "formation", "camera", "calibrate", str(tmp_path / "board_*.png"),
                        "--board", "9x6", "--square-m", "0.03", "--out", str(out)], capture_output=True, text=True,
                       env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    cam = fc.Camera.from_yaml(str(out))
    assert cam.width == 640 and cam.height == 480
    assert cam.fx == pytest.approx(520.0, rel=0.03)
    assert cam.cx == pytest.approx(322.0, abs=12)
    r = subprocess.run([sys.executable, "-m", "formation", "camera", "calibrate", str(tmp_path / "cam.yaml")],
                       capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr


def _run(*args):
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([p for p in (env.get("PYTHONPATH"), str(ROOT / "python")) if p])
    return subprocess.run([sys.executable, "-m", "formation", "camera", *args], capture_output=True, text=True,
                          env=env, timeout=300)


K_TEST = np.array([[520.0, 0, 322.0], [0, 520.0, 238.0], [0, 0, 1]])


def test_rejected_images_are_listed_with_their_reasons(tmp_path):
    board_views(tmp_path, K_TEST, n=4)
    cv2.imwrite(str(tmp_path / "board_blank.png"), np.full((480, 640), 200, np.uint8))
    cv2.imwrite(str(tmp_path / "board_small.png"), np.full((240, 320), 200, np.uint8))
    (tmp_path / "board_text.png").write_text("not an image\n")
    r = _run("calibrate", str(tmp_path / "board_*.png"), "--square-m", "0.03", "--out", str(tmp_path / "c.yaml"))
    assert r.returncode == 0, r.stderr
    assert f"rejected {tmp_path / 'board_blank.png'}: no 9x6 chessboard found" in r.stdout
    assert f"rejected {tmp_path / 'board_small.png'}: size 320x240 differs from the first image's 640x480" in r.stdout
    assert f"rejected {tmp_path / 'board_text.png'}: not an image OpenCV can decode" in r.stdout
    rejected = [x for x in r.stdout.splitlines() if x.startswith("rejected ")]
    used = 7 - len(rejected)
    assert used >= 3 and f"{used}/7 images" in r.stdout and f"note: {used} views used" in r.stdout
    assert r.stderr == ""


def test_a_wrong_inner_corner_count_gets_a_hint(tmp_path):
    board_views(tmp_path, K_TEST, n=3)
    r = _run("calibrate", str(tmp_path / "board_*.png"), "--board", "10x7", "--out", str(tmp_path / "c.yaml"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    line, = r.stderr.strip().splitlines()
    assert "chessboard 10x7: found in 0 of 3 images" in line and "no 10x7 chessboard found" in line
    assert "shows a 9x6 board: --board counts inner corners" in line and "try --board 9x6" in line


def test_calibrate_help_gives_the_default_out():
    assert "default camera.yaml" in _run("calibrate", "--help").stdout


def test_chessboard_is_printable_and_detectable(tmp_path):
    png = tmp_path / "board.png"
    r = _run("chessboard", "--out", str(png), "--board", "9x6", "--square-m", "0.02")
    assert r.returncode == 0, r.stderr
    img = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
    assert img.shape == (2480, 3508) or img.shape == (2480, 3507)   # A4 landscape at 300 dpi
    small = cv2.resize(img, None, fx=0.25, fy=0.25, interpolation=cv2.INTER_AREA)
    ok, corners = cv2.findChessboardCorners(small, (9, 6))
    assert ok
    step = np.median(np.abs(np.diff(corners.reshape(6, 9, 2)[:, :, 0], axis=1))) * 4   # px at 300 dpi
    assert step == pytest.approx(20.0 / 25.4 * 300, rel=0.01)                       # 20 mm squares
    pdf = tmp_path / "board.pdf"
    assert _run("chessboard", "--out", str(pdf)).returncode == 0
    import re  # noqa: PLC0415

    box = re.search(rb"/MediaBox \[ 0 0 ([\d.]+) ([\d.]+) \]", pdf.read_bytes())
    assert (float(box[1]), float(box[2])) == pytest.approx((297 / 25.4 * 72, 210 / 25.4 * 72))   # A4, true scale
    r = _run("chessboard", "--out", str(pdf), "--square-m", "0.05")
    assert r.returncode == 2 and "use --square-m 0.026 or less" in r.stderr
