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
