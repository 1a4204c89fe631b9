"""MarkDetector through the bindings: the API of CONVENTIONS.md, bad input, a fuzz run,
rendered scenes with tolerances, and `formation mark detect`."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

fc = pytest.importorskip("formation_cpp")
cv2 = pytest.importorskip("cv2")
from formation import render as R  # noqa: E402
from formation.mark import evaluate as E  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CAM = dict(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480, dist=[0, 0, 0, 0, 0])


@pytest.fixture(scope="module")
def det():
    return fc.MarkDetector(fc.Camera(**CAM), fc.MarkSpec())


def test_bad_inputs_raise_clear_errors(det):
    with pytest.raises(TypeError, match="uint8"):
        det.detect(np.zeros((48, 64, 3), np.float32))
    with pytest.raises(ValueError, match="shape"):
        det.detect(np.zeros((48, 64), np.uint8))
    with pytest.raises(ValueError, match="shape"):
        det.detect(np.zeros((48, 64, 4), np.uint8))
    with pytest.raises(ValueError, match="contiguous"):
        det.detect(np.zeros((48, 64, 3), np.uint8)[:, ::2])
    with pytest.raises(ValueError, match="fx"):
        fc.Camera(fx=-1, fy=525, cx=1, cy=1, width=640, height=480, dist=[0] * 5)
    with pytest.raises(ValueError, match="dist"):
        fc.Camera(fx=5, fy=525, cx=1, cy=1, width=640, height=480, dist=[0] * 3)
    for field, value in (("min_chroma", 300), ("min_dominance", 1.5), ("max_id_rms", 0.0), ("min_id_margin", float("nan"))):
        cfg = fc.DetectorParameters()
        setattr(cfg, field, value)
        with pytest.raises(ValueError, match=f"DetectorParameters: {field}: expected"):
            fc.MarkDetector(fc.Camera(**CAM), fc.MarkSpec(), cfg)


def test_empty_tiny_uniform_random_give_nothing(det):
    rng = np.random.default_rng(3)
    for shape in [(0, 0, 3), (1, 1, 3), (3, 700, 3), (480, 640, 3)]:
        assert det.detect(np.zeros(shape, np.uint8)) == []
    assert det.detect(np.full((480, 640, 3), 255, np.uint8)) == []
    for _ in range(40):  # fuzz: random sizes and content
        h, w = rng.integers(1, 600), rng.integers(1, 800)
        img = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
        if rng.random() < 0.5:  # blocks in the bands' colours and black/white stripes
            for _ in range(15):
                y, x = rng.integers(0, h), rng.integers(0, w)
                img[y:y + rng.integers(1, 30), x:x + rng.integers(1, 90)] = [(40, 40, 210), (170, 60, 20), (0, 0, 0), (255, 255, 255)][rng.integers(4)]
        assert det.detect(img) == []


def test_zero_copy_and_detection_fields(det):
    sc = R.Scene()
    sc.robots = [R.place_robot(sc, 77, 1.5, 0.1, 2.0)]
    img, truth = R.render(sc, fc.MarkSpec())
    ds = det.detect(img)
    assert len(ds) == 1
    d = ds[0]
    assert d.id == 77 and 0 <= d.azimuth < 2 * math.pi and -math.pi < d.bearing <= math.pi
    x, y, w, h = d.box
    assert w > 0 and h > 0 and 0 < d.quality <= 1
    assert d.distance == pytest.approx(1.5, rel=0.01)
    assert d.bearing == pytest.approx(0.1, abs=math.radians(0.15))


@pytest.mark.parametrize("design", ["coded", "zigzag", "triangle"])
def test_rendered_scenes_accuracy(design):
    """Random rooms within 3 m (clutter, light, distortion, noise 3, blur, JPEG): no wrong
    ID, no false detection; distance within 1 %, azimuth p90 within 3 deg (the paper's
    triangle: 9), bearing p95 within 0.1 deg; the coded design never flips a tooth."""
    spec = fc.MarkSpec(azimuth_design=design)
    seed = {"coded": 10, "zigzag": 11, "triangle": 12}[design]
    st = E.run_random(spec, 30, seed=seed, n_robots=2, d_range=(0.6, 3.0))
    s = st.summary()
    assert s["wrong_id"] == 0 and s["false"] == 0
    assert s["rate"] >= 0.85
    assert s["dist_p95"] <= 0.01
    assert s["az_p90"] <= (9.0 if design == "triangle" else 3.0)  # the paper design is coarser
    if design == "coded":
        assert s["az_max"] <= 6.0
    assert s["bear_p95"] <= 0.1


def test_several_marks_and_occlusion(det):
    spec = fc.MarkSpec()
    sc = R.Scene()
    sc.robots = [R.place_robot(sc, 10, 1.2, 0.25, 1.0), R.place_robot(sc, 20, 2.0, -0.2, 3.0),
                 R.place_robot(sc, 30, 2.6, 0.262, 5.0)]  # 30 is hidden behind 10
    img, truth = R.render(sc, spec)
    ids = sorted(d.id for d in det.detect(img))
    assert 10 in ids and 20 in ids
    assert set(ids) <= {10, 20, 30}
    hidden = [t for t in truth if t["id"] == 30][0]
    if hidden["visible"] < 0.6:
        found = [d for d in det.detect(img) if d.id == 30]
        for d in found:  # reported only when still sound
            assert d.distance == pytest.approx(hidden["distance"], rel=0.02)


def _box_close(box, truth_box, tol):
    x, y, w, h = box
    x0, y0, x1, y1 = truth_box
    return max(abs(x - x0), abs(y - y0), abs(x + w - x1), abs(y + h - y1)) <= tol


@pytest.mark.parametrize("bearing,azimuth", [(0.05, 0.5), (-0.2, 2.5), (0.3, 4.5)])
def test_both_zones_merged_with_their_colours(det, bearing, azimuth):
    """A red box behind the red zone and a blue one behind the blue zone, each wider than
    the mark on another side: neither zone's blob has the mark's shape, and the mark is
    still read, with a box of the cylinder (not of the merged blobs)."""
    spec = fc.MarkSpec()
    sc = R.Scene()
    rb = R.place_robot(sc, 123, 2.0, bearing, azimuth)
    sc.robots = [rb]
    bx, by = rb.x + 0.45 * math.cos(bearing), rb.y + 0.45 * math.sin(bearing)  # behind it
    sc.boxes = [R.Box(lo=(bx - 0.15, by - 0.15, 0.45), hi=(bx + 0.15, by + 0.35, 0.9), colour=tuple(spec.top_bgr)),
                R.Box(lo=(bx - 0.15, by - 0.35, 0.0), hi=(bx + 0.15, by + 0.15, 0.33), colour=tuple(spec.bottom_bgr))]
    img, truth = R.render(sc, spec)
    ds = det.detect(img)
    assert [d.id for d in ds] == [123]
    d, t = ds[0], truth[0]
    assert d.distance == pytest.approx(t["distance"], rel=0.01)
    assert abs(E.wrap_pi(d.bearing - t["bearing"])) < math.radians(0.1)
    assert _box_close(d.box, t["box"], 3), (d.box, t["box"])


def test_coloured_white_rings_are_no_mark(det, monkeypatch):
    """A cylinder printed like mark 153 (rings of period four) but with light yellow for
    white in the ring zone, as a box with black stripes looks: the code fits, the rings
    are not the print's neutral white, and nothing is reported. The same mark in white
    is. (Blue-and-black striped posters were read as 153 in the 10,000 frames.)"""
    spec = fc.MarkSpec()
    sc = R.Scene()
    sc.robots = [R.place_robot(sc, 153, 2.0, 0.1, 1.0)]
    img, _ = R.render(sc, spec)
    assert [d.id for d in det.detect(img)] == [153]
    tex = fc.mark_texture(spec, 153).astype(np.float32)
    H = tex.shape[0]
    z = spec.zones
    r0 = z["top_colour"] + z["coarse_zone"] + z["guard_top"]  # the rings, not the guards
    rows = slice(int(r0 * H) + 1, int((r0 + z["rings"] * z["ring"]) * H) - 1)
    band = tex[rows]
    white = band.min(axis=2) > 128
    band[white] = (60, 230, 240)  # BGR: bright, not red or blue enough to be a zone
    monkeypatch.setattr(R, "_texture", lambda spec_, rid: tex)
    img, _ = R.render(sc, spec)
    assert det.detect(img) == []


def test_detection_box_is_the_cylinder(det):
    spec = fc.MarkSpec()
    sc = R.Scene()
    sc.robots = [R.place_robot(sc, 5, 1.0, 0.3, 1.0), R.place_robot(sc, 6, 2.5, -0.1, 4.0)]
    img, truth = R.render(sc, spec)
    ds = {d.id: d for d in det.detect(img)}
    assert sorted(ds) == [5, 6]
    for t in truth:
        assert _box_close(ds[t["id"]].box, t["box"], 3), (ds[t["id"]].box, t["box"])


def test_camera_from_yaml_both_formats(tmp_path):
    ros = tmp_path / "ros.yaml"
    ros.write_text("image_width: 640\nimage_height: 480\ncamera_name: t\n"
                   "camera_matrix: {rows: 3, cols: 3, data: [525.0, 0, 319.5, 0, 525.0, 239.5, 0, 0, 1]}\n"
                   "distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [-0.1, 0.01, 0, 0, 0]}\n")
    c = fc.Camera.from_yaml(str(ros))
    assert c.fx == 525.0 and c.dist[0] == -0.1
    cvp = tmp_path / "cv.yaml"
    fs = cv2.FileStorage(str(cvp), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 800)
    fs.write("image_height", 600)
    fs.write("camera_matrix", np.array([[600.0, 0, 400], [0, 601, 300], [0, 0, 1]]))
    fs.write("distortion_coefficients", np.array([[-0.2, 0.05, 0, 0, 0.01]]))
    fs.release()
    c = fc.Camera.from_yaml(str(cvp))
    assert c.width == 800 and c.fy == 601 and c.dist[4] == pytest.approx(0.01)
    bad = tmp_path / "bad.yaml"
    bad.write_text("image_width: 640\n")
    with pytest.raises(ValueError, match="bad.yaml: image_height"):
        fc.Camera.from_yaml(str(bad))


def run(*args):
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([p for p in (env.get("PYTHONPATH"), str(ROOT / "python")) if p])
    return subprocess.run([sys.executable, "-m", "formation", *args], capture_output=True, text=True, env=env, timeout=300)


def test_azimuth_margin_flags_reads_another_part_of_the_pattern_fits():
    """`azimuth_margin` is how much better the azimuth fits than any azimuth 20 deg away.
    Two rooms of seed 71 held reads 140 deg off, both flagged under 0.05: a 2.5 m mark whose
    red zone merged with a red box behind it, so its columns covered only 31 deg of the
    face, and a 4.5 m mark. Since the re-measure on the luma limbs (docs/mark.md, section
    6) both are right; the 4.5 m one read a margin under 0.05 until far marks got one
    vertical mapping for all their columns (section 4): 0.15 since. Every read there must
    now be within 6 deg, and those within 3 m must not be flagged (section 7)."""
    spec = fc.MarkSpec()
    rng = np.random.default_rng(71)
    scenes = [R.random_scene(rng, spec, n_robots=4) for _ in range(27)]
    near = 0
    for sc in (scenes[4], scenes[26]):
        det = fc.MarkDetector(sc.camera.to_fc(), spec)
        img, truth = R.render(sc, spec)
        pairs, _ = E.match(det.detect(img), truth)
        assert len(pairs) == 3
        for d, t in pairs:
            assert d.id == t["id"] and 0.0 <= d.azimuth_margin <= 1.0
            err = abs(math.degrees(E.wrap_pi(d.azimuth - t["azimuth"])))
            assert err < 6, (t["id"], t["distance"], err, d.azimuth_margin)
            if t["distance"] <= 3.0:
                near += 1
                assert d.azimuth_margin > 0.1, (t["id"], t["distance"], err, d.azimuth_margin)
            if t["id"] == 225:
                assert t["distance"] > 4.4
    assert near == 4
    det = fc.MarkDetector(R.CameraModel().to_fc(), spec)
    for k in range(6):
        sc = E.sweep_scene(rng, spec, 0.8 + 0.35 * k, 1.1 * k)
        for d in det.detect(R.render(sc, spec)[0]):
            assert d.azimuth_margin > 0.1


def test_cli_detect_json_and_annotate(tmp_path):
    spec = fc.MarkSpec()
    sc = R.Scene()
    sc.robots = [R.place_robot(sc, 5, 1.4, -0.1, 0.5)]
    img, _ = R.render(sc, spec)
    cv2.imwrite(str(tmp_path / "f.png"), img)
    cam = tmp_path / "cam.yaml"
    cam.write_text("image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
                   "  data: [525.0, 0, 319.5, 0, 525.0, 239.5, 0, 0, 1]\ndistortion_coefficients:\n"
                   "  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n")
    r = run("mark", "detect", str(tmp_path / "f.png"), "--camera", str(cam), "--json", "--annotate", str(tmp_path / "a.png"))
    assert r.returncode == 0, r.stderr
    out, = json.loads(r.stdout)   # an array, one object per image, also for one image
    assert [d["id"] for d in out["detections"]] == [5]
    assert out["detections"][0]["distance_m"] == pytest.approx(1.4, rel=0.01)
    assert out["detections"][0]["azimuth_margin"] > 0.1 and out["detections"][0]["azimuth_ambiguous"] is False
    assert (tmp_path / "a.png").exists()
    r = run("mark", "detect", str(tmp_path / "f.png"), "--camera", str(tmp_path / "none.yaml"))
    assert r.returncode == 2 and "none.yaml" in r.stderr


def test_sweep_point_reports_accuracy_beyond_3_m():
    """`formation mark evaluate` writes, per Fig. 7 sweep point, the distance error p95
    that the plot shows at any distance (the summary's accuracy stops at 3 m)."""
    from types import SimpleNamespace

    st = E.Stats()
    for k, err in enumerate([0.01, -0.02, 0.005]):
        t = dict(id=k, distance=3.5, bearing=0.1 * k, azimuth=1.0, in_image=True, visible=1.0)
        d = SimpleNamespace(id=k, distance=3.5 * (1 + err), bearing=0.1 * k, azimuth=1.0)
        st.add([d], [t], 0.001)
    st.add([], [dict(id=9, distance=3.6, bearing=0.5, azimuth=0.0, in_image=True, visible=1.0)], 0.001)
    p = E.sweep_point(st)
    assert p["point_eligible"] == 4 and p["point_detected"] == 3
    assert p["point_dist_p95_pct"] == pytest.approx(np.percentile([1.0, 2.0, 0.5], 95))
    assert p["point_dist_median_pct"] == pytest.approx(1.0)
    assert "dist_p95" not in p  # nothing within 3 m


ONE_THREAD_PROBE = r"""
import os, sys, numpy as np
import formation_cpp as fc
from formation import render as R
from formation.mark import evaluate as E
spec = fc.MarkSpec()
rng = np.random.default_rng(4)
imgs = [R.render(R.random_scene(rng, spec, n_robots=3), spec)[0] for _ in range(3)]
det = fc.MarkDetector(R.CameraModel().to_fc(), spec)
before = len(os.listdir("/proc/self/task"))
for img in imgs:
    det.detect(img)
print(before, len(os.listdir("/proc/self/task")), E.pin_one_cpu(), sorted(os.sched_getaffinity(0)))
"""


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_detector_starts_no_threads_and_timing_pins_one_cpu():
    """The detector is one core's work: it starts no threads (OpenCV's parallel labelling
    did, and its times borrowed the second core); evaluate pins itself to one CPU."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    r = subprocess.run([sys.executable, "-c", ONE_THREAD_PROBE], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    before, after, cpu, affinity = r.stdout.split(maxsplit=3)
    assert int(after) == int(before)
    assert affinity.strip() == f"[{cpu}]"
    with pytest.raises(ValueError, match="cpu 100000"):
        E.pin_one_cpu(100000)


def read_far_marks(seed, n_scenes, d_range, ids=None):
    """(marks read, marks fully in view) over n_scenes sweep scenes at d_range, 3 looks
    each; every read has the right ID and there is no false detection."""
    spec = fc.MarkSpec()
    rng = np.random.default_rng(seed)
    det = fc.MarkDetector(R.CameraModel().to_fc(), spec)
    read = seen = 0
    for i in range(n_scenes):
        kw = {} if ids is None else {"rid": ids[i % len(ids)]}
        sc = E.sweep_scene(rng, spec, float(rng.uniform(*d_range)), float(rng.uniform(0, 2 * math.pi)), **kw)
        for img, truth in R.render_looks(sc, spec, rng, 3):
            pairs, unmatched = E.match(det.detect(img), truth)
            assert not unmatched
            assert all(d.id == t["id"] for d, t in pairs)
            for t in truth:
                if t["in_image"] and t["visible"] >= 0.999:
                    seen += 1
                    read += any(tt is t for _, tt in pairs)
    return read, seen


def test_far_marks_read_with_both_ring_models():
    """Marks at 3.3-3.9 m (a ring is 1.3-1.5 px): most are read, none with a wrong ID.
    Far reads need the leak and the phase-aware ring model to agree (docs/mark.md,
    section 5); a model that stopped agreeing would lose all of them (42 marks in view:
    34-40 read on three seeds)."""
    read, seen = read_far_marks(31, 16, (3.3, 3.9))
    assert seen >= 30
    assert read >= 0.7 * seen


def test_far_marks_read_when_the_colour_edges_understate_the_rings():
    """At 3.6-4 m the colour zones are 2-3 px of half-resolution chroma and their edges'
    span falls short of the rings' by a few per cent (docs/mark.md, section 4), beyond the
    registration grid: the far search also tries scales 4.8-14.4 % larger. Without them
    68 of 93 marks here are read (73 %); with them 80 (86 %); never a wrong ID."""
    read, seen = read_far_marks(41, 32, (3.6, 4.0))
    assert seen >= 80
    assert read >= 0.8 * seen


def test_far_marks_whose_single_white_rings_blur_are_read():
    """IDs with single white rings between black ones (15, 192, 254, 133) at 3.1-3.7 m:
    blur takes those rings down to +0.2-0.5, under the white-ring test's fixed levels.
    The test also accepts whites at 0.9 of the contrast the codeword's model predicts at
    its fitted leak, with both frame rings dark (docs/mark.md, section 5). With the fixed
    levels alone 26 of 57 were read here; now 55. Never a wrong ID."""
    read, seen = read_far_marks(51, 24, (3.1, 3.7), ids=(15, 192, 254, 133))
    assert seen >= 50
    assert read >= 0.85 * seen


def test_far_clutter_with_coloured_stripes_is_turned_down_before_the_search():
    """A red-and-black striped box over a bluish floor (seed 2030, frame 143 of
    bench/bench_mark_false.py, cropped to the box: x 170-355, y 250-480 of the frame)
    seeds a far candidate 40 px tall. Its bright stripes are red, not the print's
    neutral white, so it is turned down (the neutral-white test, ColouredWhite) before the
    far registration search (docs/mark.md, section 5), which before this check decoded
    all 210 registrations on it, twice. Nothing is reported."""
    img = cv2.imread(str(ROOT / "tests/python/data/far_candidates/seed2030_frame143.png"))
    assert img is not None and img.shape == (230, 185, 3)
    cam = dict(fx=525.0, fy=525.0, cx=149.5, cy=-10.5, width=185, height=230, dist=[0, 0, 0, 0, 0])
    d = fc.MarkDetector(fc.Camera(**cam), fc.MarkSpec())
    assert d.detect(img) == []
    rejects = d.reject_counts
    assert rejects["ColouredWhite"] >= 1, f"the striped far candidate was not turned down as coloured: {rejects}"


def test_a_failed_extent_is_not_measured_again():
    """A 3.93 m mark 191 (seed 2028, frame 224, cropped to x 153-262, y 163-272) fails
    the code. Its red and blue blobs seed three candidates: the pair, and each blob alone
    with its partner placed from its width. The lone blue blob's candidate has the pair's
    extent along the same central column, so it would fail in the same way: it is turned
    down at once (RepeatedExtent), and so is its retry on the columns' own edges, instead of
    running the far registration search twice more. No mark is reported under another ID."""
    img = cv2.imread(str(ROOT / "tests/python/data/far_candidates/seed2028_frame224.png"))
    assert img is not None and img.shape == (109, 109, 3)
    cam = dict(fx=525.0, fy=525.0, cx=166.5, cy=76.5, width=109, height=109, dist=[0, 0, 0, 0, 0])
    d = fc.MarkDetector(fc.Camera(**cam), fc.MarkSpec())
    assert all(x.id == 191 for x in d.detect(img))
    rejects = d.reject_counts
    assert rejects["RepeatedExtent"] >= 1, f"the repeated extent was measured again: {rejects}"
