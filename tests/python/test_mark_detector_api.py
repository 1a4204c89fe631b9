"""The detector's inspection API: DetectorParameters (validated, to/from dict and YAML),
rejections counted per named reason, per-stage times and the per-stage debug output
(docs/mark.md, "Outputs")."""

import json
import pickle
from pathlib import Path

import pytest

fc = pytest.importorskip("formation_cpp")
cv2 = pytest.importorskip("cv2")

ROOT = Path(__file__).resolve().parents[2]
CAM = dict(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480, dist=[0, 0, 0, 0, 0])
STAGES = ["colour_zones", "blobs", "seeds", "extent", "silhouette", "columns", "ring_code", "range",
          "luma_limbs", "azimuth", "suppression"]


def crop_2028():
    """A 3.93 m mark 191 (seed 2028, frame 224), cropped; the camera moved with the crop."""
    img = cv2.imread(str(ROOT / "tests/python/data/far_candidates/seed2028_frame224.png"))
    cam = fc.Camera(fx=525.0, fy=525.0, cx=166.5, cy=76.5, width=109, height=109, dist=[0, 0, 0, 0, 0])
    return img, cam


def crop_213():
    """A mark 213 the detector once misread (tests/python/data/mark_regress: seed 2026, frame 253)."""
    data = ROOT / "tests/python/data/mark_regress"
    case = next(c for c in json.loads((data / "cases.json").read_text()) if c["image"] == "seed2026_frame253.png")
    return cv2.imread(str(data / case["image"])), fc.Camera(**case["camera"])


def test_parameters_round_trip_through_dict_yaml_and_pickle():
    p = fc.DetectorParameters(min_chroma=20, max_id_rms=0.25)
    assert p.min_chroma == 20 and p.max_id_rms == 0.25 and p.min_id_margin == fc.DetectorParameters().min_id_margin
    d = p.to_dict()
    assert list(d) == ["min_chroma", "min_dominance", "min_height_px", "min_id_margin", "max_id_rms",
                       "min_ring_px", "max_width_mismatch", "min_azimuth_inliers"]
    assert fc.DetectorParameters.from_dict(d) == p
    assert fc.DetectorConfig is fc.DetectorParameters  # the old name still works
    assert fc.DetectorParameters.from_yaml(p.to_yaml()) == p
    assert pickle.loads(pickle.dumps(p)) == p
    assert fc.DetectorParameters.from_dict({}) == fc.DetectorParameters()
    assert "max_id_rms=0.25" in repr(p)


@pytest.mark.parametrize("bad, match", [
    ({"min_chroma": 300}, "DetectorParameters: min_chroma: expected 0-255"),
    ({"max_id_rms": 0.0}, r"DetectorParameters: max_id_rms: expected \(0"),
    ({"min_dominance": "high"}, "DetectorParameters: min_dominance: expected a number"),
    ({"min_chroma": 1.5}, "DetectorParameters: min_chroma: expected a number"),
    ({"min_chrome": 18}, "DetectorParameters: min_chrome: unknown parameter"),
])
def test_bad_parameters_name_the_key(bad, match):
    with pytest.raises(ValueError, match=match):
        fc.DetectorParameters.from_dict(bad)
    if not isinstance(next(iter(bad.values())), str) and "unknown" not in match and "1.5" not in str(bad):
        with pytest.raises(ValueError, match=match):  # the constructor validates a dict too
            fc.MarkDetector(fc.Camera(**CAM), fc.MarkSpec(), bad)


@pytest.mark.parametrize("text, match", [
    ("min_chroma: 18\nmin_chroma: 19\n", "min_chroma: given twice"),
    ("min_chrome: 18\n", "min_chrome: unknown parameter"),
    ("max_id_rms: nope\n", "max_id_rms: expected a number"),
    ("max_id_rms\n", "line 1: expected `name: value`"),
    ("min_azimuth_inliers: 1.5\n", r"min_azimuth_inliers: expected \[0, 1\]"),
])
def test_bad_yaml_names_the_key(text, match):
    with pytest.raises(ValueError, match=match):
        fc.DetectorParameters.from_yaml(text)


def test_parameters_change_the_detector():
    img, cam = crop_213()
    assert [d.id for d in fc.MarkDetector(cam, fc.MarkSpec()).detect(img)] == [213]
    strict = fc.MarkDetector(cam, fc.MarkSpec(), {"min_height_px": 200.0})
    assert strict.parameters.min_height_px == 200.0
    assert strict.detect(img) == []
    assert strict.reject_counts["TooSmall"] >= 1


def test_rejections_are_counted_by_name():
    img, cam = crop_2028()
    det = fc.MarkDetector(cam, fc.MarkSpec())
    before = det.reject_counts
    assert set(before) == set(fc.Rejection.__members__) and not any(before.values())
    det.detect(img)
    after = det.reject_counts
    assert after["RepeatedExtent"] >= 1 and sum(after.values()) >= 2
    det.detect(img)  # counts add up since construction
    assert det.reject_counts["RepeatedExtent"] == 2 * after["RepeatedExtent"]


def test_stage_times_cover_every_stage():
    img, cam = crop_2028()
    det = fc.MarkDetector(cam, fc.MarkSpec())
    det.detect(img)
    t = det.last_stage_times
    assert list(t) == STAGES
    assert all(v >= 0 for v in t.values())
    assert t["extent"] > 0 and t["ring_code"] > 0  # the mark was measured
    assert sum(t.values()) <= det.last_time  # exclusive times inside the call


def test_debug_dir_writes_text_and_masks_per_stage(tmp_path):
    img, cam = crop_213()
    det = fc.MarkDetector(cam, fc.MarkSpec())
    assert det.debug_dir is None
    det.debug_dir = tmp_path / "dbg"
    det.detect(img)
    det.detect(img)
    det.debug_dir = None
    det.detect(img)  # off again: no third frame
    files = sorted(p.name for p in (tmp_path / "dbg").iterdir())
    for f in ("frame_000000", "frame_000001"):  # per frame: text, both masks, each pass's columns
        assert {f + ".txt", f + "_colour_zones_bottom.pgm", f + "_colour_zones_top.pgm", f + "_columns_pass00.ppm"} <= set(files)
    assert {f.split("_")[1] for f in files} == {"000000.txt", "000000", "000001.txt", "000001"}
    cols = cv2.imread(str(tmp_path / "dbg" / "frame_000000_columns_pass00.ppm"))
    assert cols is not None and cols.ndim == 3 and (cols[:, :, 1] == 220).any()  # green: columns with both edges
    lines = (tmp_path / "dbg" / "frame_000000.txt").read_text().splitlines()
    stages = {ln.split(":")[0] for ln in lines}
    assert {"blobs", "extent", "ring_code", "azimuth", "suppression"} <= stages <= set(STAGES)
    assert any(ln.startswith("ring_code: decode id=213") for ln in lines)
    assert any(ln.startswith("suppression: detection id 213") for ln in lines)
    mask = cv2.imread(str(tmp_path / "dbg" / "frame_000000_colour_zones_top.pgm"), cv2.IMREAD_UNCHANGED)
    assert mask.shape == (img.shape[0], img.shape[1] // 2) and mask.max() == 255  # every other column


def test_debug_dir_that_cannot_be_made_is_a_clear_error(tmp_path):
    (tmp_path / "file").write_text("x")
    det = fc.MarkDetector(fc.Camera(**CAM), fc.MarkSpec())
    with pytest.raises(ValueError, match="debug_dir: .*file/sub: cannot create"):
        det.debug_dir = tmp_path / "file" / "sub"
