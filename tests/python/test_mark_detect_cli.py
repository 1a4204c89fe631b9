"""`formation mark detect` output shapes and errors (issue 26, section 5): always a JSON
array with --json, JSON lines with --jsonl, and only our one-line error (no OpenCV log
lines) for a file that is not an image."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("formation_cpp")
cv2 = pytest.importorskip("cv2")

import formation_cpp as fc  # noqa: E402
from formation import render as R  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CAMERA = ("image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
          "  data: [525.0, 0, 319.5, 0, 525.0, 239.5, 0, 0, 1]\ndistortion_coefficients:\n"
          "  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n")


def run(*args):
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([p for p in (env.get("PYTHONPATH"), str(ROOT / "python")) if p])
    return subprocess.run([sys.executable, "-m", "formation", *args], capture_output=True, text=True,
                          env=env, timeout=120)


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    d = tmp_path_factory.mktemp("detect")
    spec = fc.MarkSpec()
    for k, (rid, dist) in enumerate(((5, 1.4), (9, 2.0))):
        sc = R.Scene()
        sc.robots = [R.place_robot(sc, rid, dist, -0.1, 0.5)]
        cv2.imwrite(str(d / f"f{k}.png"), R.render(sc, spec)[0])
    (d / "cam.yaml").write_text(CAMERA)
    return d


def test_json_is_an_array_for_one_image_and_for_several(frames):
    one = run("mark", "detect", str(frames / "f0.png"), "--camera", str(frames / "cam.yaml"), "--json")
    assert one.returncode == 0, one.stderr
    out = json.loads(one.stdout)
    assert isinstance(out, list) and [d["id"] for d in out[0]["detections"]] == [5]
    two = run("mark", "detect", str(frames / "f0.png"), str(frames / "f1.png"), "--camera",
              str(frames / "cam.yaml"), "--json")
    out = json.loads(two.stdout)
    assert [o["image"] for o in out] == [str(frames / "f0.png"), str(frames / "f1.png")]
    assert [o["detections"][0]["id"] for o in out] == [5, 9]


def test_jsonl_is_one_object_per_line(frames):
    r = run("mark", "detect", str(frames / "f0.png"), str(frames / "f1.png"), "--camera",
            str(frames / "cam.yaml"), "--jsonl")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert len(lines) == 2
    assert [json.loads(x)["detections"][0]["id"] for x in lines] == [5, 9]


@pytest.mark.parametrize("content, needle", [
    (b"garbage\n", "not an image OpenCV can decode"),
    (b"\x89PNG\r\n\x1a\n" + b"x" * 30, "not an image OpenCV can decode"),   # OpenCV logged WARN and ERROR lines
    (b"", "an empty file"),
])
def test_a_bad_image_is_only_our_one_line_error(frames, tmp_path, content, needle):
    f = tmp_path / "bad.png"
    f.write_bytes(content)
    r = run("mark", "detect", str(f), "--camera", str(frames / "cam.yaml"))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"formation: error: {f}: ") and needle in lines[0]


def test_a_reader_that_goes_away_is_no_traceback(frames):
    """`formation mark detect ... --jsonl | head -1`: the pipe closes while images remain."""
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([p for p in (env.get("PYTHONPATH"), str(ROOT / "python")) if p])
    images = [str(frames / "f0.png")] * 200
    p = subprocess.Popen([sys.executable, "-m", "formation", "mark", "detect", *images, "--camera",
                          str(frames / "cam.yaml"), "--jsonl"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         env=env)
    assert json.loads(p.stdout.readline())["detections"][0]["id"] == 5
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) != 0
    assert "Traceback" not in err and "BrokenPipe" not in err, err
