"""The physically based renderer (Mitsuba 3): a tiny scene renders, its ground truth
matches the geometry and the detector reads it; a clear error without Mitsuba."""

import json
import math
import sys

import pytest

fc = pytest.importorskip("formation_cpp")
pytest.importorskip("cv2")
from formation.errors import UserError  # noqa: E402


def test_missing_mitsuba_is_a_user_error(monkeypatch):
    import formation.pbr as pbr

    monkeypatch.setitem(sys.modules, "mitsuba", None)
    with pytest.raises(UserError, match=r"pip install formation\[pbr\]"):
        pbr.require_mitsuba()


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    """A mark straight ahead at 1.5 m, seen from azimuth 60 deg, VGA at 1 spp (the
    detector's camera; at QVGA the 1.5 m mark is below its smallest size)."""
    pytest.importorskip("mitsuba")
    from formation.pbr import render as PR
    from formation.pbr import scene as P

    spec = fc.MarkSpec()
    sc = P.plain_scene(spec, mark_id=37, distance=1.5, azimuth=math.radians(60), spp=1)
    img, truth = PR.render(sc, spec, str(tmp_path_factory.mktemp("marks")))
    return spec, sc, img, truth


def test_plain_scene_truth_matches_geometry(plain):
    spec, sc, img, truth = plain
    assert img.shape == (480, 640, 3)
    (t,) = truth
    assert t["id"] == 37 and t["distance"] == pytest.approx(1.5) and t["bearing"] == pytest.approx(0.0, abs=1e-12)
    assert math.degrees(t["azimuth"]) == pytest.approx(60.0)
    assert t["in_image"] and t["visible"] == pytest.approx(1.0, abs=0.03) and t["visible_total"] == pytest.approx(1.0, abs=0.03)
    json.dumps(truth)  # the cache writes it as is


def test_detector_reads_the_plain_scene(plain):
    """The texture is wrapped as docs/conventions.md says: the azimuth read is the truth's."""
    spec, sc, img, truth = plain
    dets = fc.MarkDetector(sc.camera.to_fc(), spec).detect(img)
    assert [d.id for d in dets] == [37]
    d = dets[0]
    assert d.distance == pytest.approx(1.5, rel=0.03)
    assert abs(math.degrees(d.bearing)) < 0.5
    assert math.degrees(d.azimuth) == pytest.approx(60.0, abs=4.0)


def test_half_hidden_mark_has_half_visibility(tmp_path):
    """A second robot right in front of the first hides part of it: visible < 1 for the
    far one, and the near one stays whole."""
    pytest.importorskip("mitsuba")
    from formation.pbr import render as PR
    from formation.pbr import scene as P

    spec = fc.MarkSpec()
    sc = P.plain_scene(spec, mark_id=5, distance=2.5, width=160, height=120, spp=1)
    sc.robots.append(P.PbrRobot(9, 1.2, 0.12, 0.0))
    _, truth = PR.render(sc, spec, str(tmp_path))
    far, near = truth
    assert 0.4 < far["visible"] < 0.9 and far["visible_total"] == pytest.approx(far["visible"], abs=0.02)
    assert near["visible"] == pytest.approx(1.0, abs=0.05)
