"""`formation mark generate`: the texture follows CONVENTIONS.md, the sidecar loads back,
the PDF is at true scale on A4 and Letter."""

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

fc = pytest.importorskip("formation_cpp")
cv2 = pytest.importorskip("cv2")

ROOT = Path(__file__).resolve().parents[2]


def run(*args):
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([p for p in (env.get("PYTHONPATH"), str(ROOT / "python")) if p])
    return subprocess.run([sys.executable, "-m", "formation", *args], capture_output=True, text=True, env=env, timeout=300)


def test_generate_writes_png_pdf_sidecar(tmp_path):
    r = run("mark", "generate", "--id", "42", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    png, pdf, js = (tmp_path / f"mark_42.{e}" for e in ("png", "pdf", "json"))
    assert png.exists() and pdf.exists() and js.exists()
    side = json.loads(js.read_text())
    for key in ("id", "radius_m", "height_m", "base_height_m", "texture_width_px", "texture_height_px"):
        assert key in side
    img = cv2.imread(str(png), cv2.IMREAD_COLOR)
    assert img.shape == (side["texture_height_px"], side["texture_width_px"], 3)
    # W spans 2 pi r at the same resolution as H spans the height.
    assert side["texture_width_px"] / side["texture_height_px"] == pytest.approx(
        2 * math.pi * side["radius_m"] / side["height_m"], rel=2e-3)
    spec = fc.MarkSpec.from_json(str(js))
    assert np.array_equal(img, fc.mark_texture(spec, 42))
    assert side["rings"] == fc.mark_rings(42)


@pytest.mark.parametrize("design", ["coded", "zigzag", "triangle"])
def test_texture_columns_follow_azimuth(design):
    """Column u faces azimuth 2 pi (u + 0.5) / W: the dark height in the coarse zone (hangs
    from the top colour) and in the fine zone (stands on the bottom colour) at that column
    are the layout's fractions of that azimuth."""
    spec = fc.MarkSpec(azimuth_design=design)
    tex = fc.mark_texture(spec, 3)
    H, W = tex.shape[:2]
    z = spec.zones
    f0 = z["top_colour"] + z["coarse_zone"] + z["guard_top"] + 13 * z["ring"] + z["guard_bottom"]
    assert f0 + z["fine_zone"] + z["bottom_colour"] == pytest.approx(1.0)
    for u in list(range(0, W, W // 37)) + [W - 1]:
        a = 2 * math.pi * (u + 0.5) / W
        if z["coarse_zone"] > 0:
            v0, v1 = round(z["top_colour"] * H), round((z["top_colour"] + z["coarse_zone"]) * H)
            dark = np.sum(tex[v0:v1, u, 1] < 128) / (v1 - v0)
            assert dark == pytest.approx(spec.coarse_fraction(a), abs=2.0 / (v1 - v0))
        v0, v1 = round(f0 * H), round((f0 + z["fine_zone"]) * H)
        dark = np.sum(tex[v0:v1, u, 1] < 128) / (v1 - v0)
        assert dark == pytest.approx(spec.fine_fraction(a), abs=2.0 / (v1 - v0)), (design, u)
    if design == "coded":
        assert z["coarse_zone"] == 0 and z["ring"] > 0.045  # its coarse zone's height went to the rings


def test_coded_zigzag_has_no_repeated_window():
    """The coded fine zone: continuous, and no shift of 7 deg or more reproduces the
    pattern over a +-45 deg window up to a vertical offset (the uniform zigzag does, at
    45 deg); that is what makes whole-tooth flips impossible."""
    a = np.radians(np.arange(0, 360, 1.0))
    psi = np.radians(np.linspace(-45, 45, 19))
    for design, expect in (("coded", 0.08), ("zigzag", None)):
        spec = fc.MarkSpec(azimuth_design=design)
        F = np.array([[spec.fine_fraction(x + p) for p in psi] for x in a])
        assert np.abs(np.diff(F[:, 0], append=F[0, 0])).max() < 0.06  # 1 deg steps: no seam jump
        worst = min(np.std(F - np.roll(F, -sh, axis=0), axis=1).min() for sh in range(7, 354))
        if expect:
            assert worst > expect
        else:
            assert worst < 1e-9


@pytest.mark.parametrize("paper,size_pt", [("a4", (595.3, 841.9)), ("letter", (612.0, 792.0))])
def test_pdf_pages_and_true_scale(tmp_path, paper, size_pt):
    r = run("mark", "generate", "--id", "7", "--out", str(tmp_path), "--paper", paper)
    assert r.returncode == 0, r.stderr
    data = (tmp_path / "mark_7.pdf").read_bytes()
    boxes = re.findall(rb"/MediaBox\s*\[\s*([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s*\]", data)
    assert boxes, "no pages"
    for b in boxes:
        w, h = float(b[2]), float(b[3])
        assert sorted((w, h)) == pytest.approx(sorted(size_pt), abs=1.0)
    # Enough pages for the circumference plus glue flaps at true scale.
    circ_mm = 2 * math.pi * 100
    assert len(boxes) >= math.ceil(circ_mm / (min(size_pt) / 72 * 25.4 - 24))


def test_generate_options_and_errors(tmp_path):
    r = run("mark", "generate", "--id", "0-2", "--out", str(tmp_path), "--radius-m", "0.06", "--height-m", "0.15",
            "--design", "triangle")
    assert r.returncode == 0, r.stderr
    side = json.loads((tmp_path / "mark_2.json").read_text())
    assert side["radius_m"] == 0.06 and side["azimuth_design"] == "triangle"
    assert fc.MarkSpec.from_json(str(tmp_path / "mark_2.json")).azimuth_design == "triangle"
    r = run("mark", "generate", "--id", "256", "--out", str(tmp_path))
    assert r.returncode == 2 and "--id" in r.stderr and "Traceback" not in r.stderr


def test_sidecar_errors_name_the_key(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text(json.dumps({"radius_m": 0.1, "height_m": 0.2, "texture_width_px": 100, "texture_height_px": 50}))
    with pytest.raises(ValueError, match="bad.json: base_height_m"):
        fc.MarkSpec.from_json(str(p))
