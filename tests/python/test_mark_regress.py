"""Frames the detector once got wrong, cropped from the rooms of bench/bench_mark_false.py
(tests/python/data/mark_regress/cases.json says which seed and frame, what went wrong
and the crop; the camera's principal point is moved with the crop). Each must now give
its target mark: with the right ID, and for the "accurate" cases, within the accuracy
targets of a mark within 3 m (azimuth 3 deg, bearing 0.1 deg; distance 2 %, as 1 % is a
p95 target, not a maximum); no frame may give a wrong ID or a detection that is no
mark. The "no wrong id" cases are frames a rejected variant of the detector misread: their
target may stay unread."""

import json
import math
from pathlib import Path

import pytest

fc = pytest.importorskip("formation_cpp")
cv2 = pytest.importorskip("cv2")
from formation.mark import evaluate as E  # noqa: E402

DATA = Path(__file__).resolve().parent / "data" / "mark_regress"
CASES = json.loads((DATA / "cases.json").read_text())


@pytest.mark.parametrize("case", CASES, ids=[c["image"][:-4] for c in CASES])
def test_frame_once_wrong_is_right(case):
    img = cv2.imread(str(DATA / case["image"]))
    assert img is not None and img.shape[:2] == (case["camera"]["height"], case["camera"]["width"])
    det = fc.MarkDetector(fc.Camera(**case["camera"]), fc.MarkSpec())
    pairs, unmatched = E.match(det.detect(img), case["truth"])
    assert not unmatched, f"{case['image']}: detections matching no mark: {unmatched}"
    for d, t in pairs:
        assert d.id == t["id"], f"{case['image']}: read {d.id} for mark {t['id']} ({case['before']})"
    if case["expect"] == "no wrong id":
        return  # a frame that a plausible change once misread: the target may stay unread
    got = [(d, t) for d, t in pairs if t["id"] == case["target"]]
    assert got, f"{case['image']}: mark {case['target']} not read ({case['before']})"
    d, t = got[0]
    if case["expect"] == "accurate":
        ea = math.degrees(abs(E.wrap_pi(d.azimuth - t["azimuth"])))
        eb = math.degrees(abs(E.wrap_pi(d.bearing - t["bearing"])))
        ed = abs(d.distance / t["distance"] - 1)
        assert ea <= 3.0 and eb <= 0.1 and ed <= 0.02, (
            f"{case['image']}: azimuth error {ea:.2f} deg, bearing {eb:.3f} deg, distance {100 * ed:.2f} % "
            f"(before the fix: {case['before']})")
        assert d.azimuth_margin >= 0.05, f"{case['image']}: azimuth flagged ambiguous ({d.azimuth_margin:.3f})"
    else:
        assert abs(d.distance / t["distance"] - 1) <= 0.03
