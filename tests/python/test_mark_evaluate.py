"""`formation mark scenes` and `formation mark evaluate`: cached frames, the report's
fields, freshness by the detector hash, and the before/after comparison."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

fc = pytest.importorskip("formation_cpp")
pytest.importorskip("cv2")
from formation.mark import protocol as P  # noqa: E402
from formation.pbr import cache as C  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


# The CLI runs from this checkout's python/ (run() below), so its detector hash is this
# checkout's committed sources; the test process may import an installed copy, whose own
# REPO is not a checkout: compare against the checkout's hash, not that copy's.
def run(*args):
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([p for p in (env.get("PYTHONPATH"), str(ROOT / "python")) if p])
    return subprocess.run([sys.executable, "-m", "formation", *args], capture_output=True, text=True, env=env, timeout=300)


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    """Three project frames cached by `formation mark scenes` (resumable)."""
    d = tmp_path_factory.mktemp("scenes")
    r = run("mark", "scenes", "--renderer", "project", "--seeds", "7:10", "--out", str(d))
    assert r.returncode == 0, r.stderr
    assert "3 frame(s) rendered" in r.stdout and "3/3 frames" in r.stderr
    r = run("mark", "scenes", "--renderer", "project", "--seeds", "7:10", "--out", str(d))
    assert "0 frame(s) rendered, 3 already there" in r.stdout
    return d


def test_scene_records_hold_truth_and_the_detector_hash(frames):
    recs = C.load_frames(str(frames))
    assert [r["seed"] for r, _ in recs] == [7, 8, 9]
    rec = recs[0][0]
    assert rec["detector_hash"] == C.detector_hash(str(ROOT)) and rec["renderer"] == "project"
    assert set(rec["camera"]) >= {"fx", "fy", "cx", "cy", "width", "height", "dist", "pitch"}
    for t in rec["truth"]:
        assert set(t) >= {"id", "distance", "bearing", "azimuth", "visible", "visible_total", "in_image", "box"}
        assert 0.0 <= t["visible_total"] <= t["visible"] + 1e-9


def test_evaluate_reports_every_field(frames, tmp_path):
    out = tmp_path / "res"
    r = run("mark", "evaluate", "--renderer", str(frames), "--no-apriltag", "--out", str(out))
    assert r.returncode == 0, r.stderr
    res = json.loads(Path(f"{out}.json").read_text())
    s = res["renderers"][str(frames)]
    assert s["frames"] == 3 and s["fresh"] and "fresh" in s["provenance"]
    assert set(s["bands"]) == {"0.5-1 m", "1-2 m", "2-3 m", "3-4 m"} and len(s["azimuth"]) == 12
    assert set(s["partial"]) >= {"n", "right", "absent", "bad"}
    assert set(s["accuracy"]) >= {"dist_p95", "az_p90_deg", "az_max_deg", "bear_p95_deg"}
    assert set(s["timing"]) >= {"ms_median", "ms_p90"} and "wrong_id" in s and "false" in s
    assert res["detector_hash"] == C.detector_hash(str(ROOT)) and res["cpu"]
    md = Path(f"{out}.md").read_text()
    assert "## Summary" in md and "[>= 99 %]" in md and res["commit"] in md
    # Against itself: nothing gained, nothing lost.
    r = run("mark", "evaluate", "--renderer", str(frames), "--no-apriltag", "--out", str(tmp_path / "again"),
            "--compare", f"{out}.json")
    assert r.returncode == 0, r.stderr
    c = json.loads(Path(tmp_path / "again.json").read_text())["compare"][str(frames)]
    assert c["gained"] == 0 and c["lost"] == 0 and c["common"] == len(s["marks"]) - sum(
        v["cls"] is None for v in s["marks"].values())


def test_stale_frames_are_never_called_fresh(frames, tmp_path):
    d = tmp_path / "stale"
    d.mkdir()
    for rec, png in C.load_frames(str(frames)):
        rec["detector_hash"] = "0" * 16
        (d / os.path.basename(png)).write_bytes(Path(png).read_bytes())
        (d / os.path.basename(png)[:-4]).with_suffix(".json").write_text(json.dumps(rec))
    r = run("mark", "evaluate", "--renderer", str(d), "--no-apriltag", "--out", str(tmp_path / "s"))
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "s.json").read_text())["renderers"][str(d)]
    assert not s["fresh"] and "STALE" in s["provenance"]
    assert "STALE" in (tmp_path / "s.md").read_text()


def test_compare_counts_gained_and_lost_marks():
    old = {"renderers": {"pbr": {"marks": {"a": {"cls": "full", "right": True}, "b": {"cls": "full", "right": False},
                                            "c": {"cls": None, "right": False}}}}}
    new = {"renderers": {"pbr": {"marks": {"a": {"cls": "full", "right": False}, "b": {"cls": "full", "right": True},
                                            "c": {"cls": None, "right": True}, "d": {"cls": "full", "right": True}}}}}
    c = P.compare(old, new)["pbr"]
    assert (c["common"], c["gained"], c["lost"], c["lost_keys"]) == (2, 1, 1, ["a"])


def test_project_seeds_follow_the_detector_hash():
    a, b = P.project_seeds("00000001aaaa", 3), P.project_seeds("00000002aaaa", 3)
    assert list(a) != list(b) and len(a) == 3


def test_help_shows_defaults_and_errors_are_one_line(tmp_path):
    r = run("mark", "evaluate", "--help")
    assert r.returncode == 0 and "(default: project,pbr)" in " ".join(r.stdout.split())
    r = run("mark", "evaluate", "--renderer", str(tmp_path / "nothing"), "--no-apriltag", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "nothing" in r.stderr and "Traceback" not in r.stderr
    r = run("mark", "scenes", "--seeds", "5:2", "--out", str(tmp_path / "y"))
    assert r.returncode == 2 and "--seeds" in r.stderr


def test_defaults_run_without_pbr_frames_and_bad_dirs_fail_before_any_work(tmp_path):
    """A fresh checkout has no pbr frames: the default renderers (project,pbr) evaluate
    project and say why pbr is missing; a named directory without frames is an error
    before a single frame is rendered."""
    project = tmp_path / "project"
    r = run("mark", "evaluate", "--project-frames", "2", "--project-dir", str(project), "--pbr-dir",
            str(tmp_path / "no_pbr"), "--no-apriltag", "--out", str(tmp_path / "eval"))
    assert r.returncode == 0, r.stderr
    assert f"{tmp_path / 'no_pbr'} has no pbr frames, so pbr is left out" in r.stderr
    assert list(json.loads((tmp_path / "eval.json").read_text())["renderers"]) == ["project"]
    other = tmp_path / "project2"
    r = run("mark", "evaluate", "--renderer", f"project,{tmp_path / 'nothing'}", "--project-dir", str(other),
            "--no-apriltag", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "nothing: no frames" in r.stderr and "Traceback" not in r.stderr
    assert not other.exists()   # failed before rendering the project frames
    r = run("mark", "evaluate", "--renderer", "pbr", "--pbr-dir", str(tmp_path / "no_pbr"), "--no-apriltag",
            "--out", str(tmp_path / "y"))
    assert r.returncode == 2 and "no_pbr: no frames" in r.stderr
