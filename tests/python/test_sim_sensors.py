"""The sensor model: exact readings without noise, field of view, range, occlusion,
dropouts, outliers, and that it is the only way truth reaches an agent."""

import math

import numpy as np
import pytest

from formation.sim import geometry as geo
from formation.sim.sensors import Detections, MarkSensor, MarkSensorConfig, PerObserverSensor, Truth

EXACT = dict(sigma_distance_rel=0.0, sigma_bearing=0.0, sigma_azimuth=0.0, dropout_prob=0.0, outlier_prob=0.0)


def truth(poses, ids=None):
    poses = np.asarray(poses, float)
    return Truth(np.arange(1, len(poses) + 1) if ids is None else np.asarray(ids), poses, 0.25, 0.0)


def test_noise_free_readings_are_the_mark_geometry():
    tr = truth([[0, 0, 0.3], [1.0, 0.5, -2.0], [-1.5, 0.2, 1.0]])
    det = MarkSensor(MarkSensorConfig(**EXACT)).sense(tr, np.random.default_rng(0))
    assert len(det) == 6
    for k in range(len(det)):
        o, t = det.observer[k], det.target_id[k] - 1
        m = geo.mark_from_relative(geo.relative(tr.poses[o], tr.poses[t]))
        assert [det.distance[k], det.bearing[k], det.azimuth[k]] == pytest.approx(m.tolist(), abs=1e-12)


def test_range_and_field_of_view():
    tr = truth([[0, 0, 0], [2.0, 0, 0], [-2.0, 0, 0], [7.0, 0.0, 0]])
    cfg = MarkSensorConfig(**EXACT, cameras=[(0.0, math.radians(120))], occlusion=False)
    seen = MarkSensor(cfg).sense(tr, np.random.default_rng(0)).for_observer(0)
    assert [s[0] for s in seen] == [2]          # 3 is behind, 4 beyond 6 m
    cfg = MarkSensorConfig(**EXACT, occlusion=False)   # default four 90 deg cameras: all round
    seen = MarkSensor(cfg).sense(tr, np.random.default_rng(0)).for_observer(0)
    assert sorted(s[0] for s in seen) == [2, 3]


def test_occlusion_by_a_robot_in_between():
    tr = truth([[0, 0, 0], [1.0, 0.1, 0], [2.0, 0.0, 0], [2.0, 1.5, 0]])
    det = MarkSensor(MarkSensorConfig(**EXACT)).sense(tr, np.random.default_rng(0))
    seen0 = {s[0] for s in det.for_observer(0)}
    assert seen0 == {2, 4}                      # 3 is hidden behind 2
    seen2 = {s[0] for s in det.for_observer(2)}
    assert 1 not in seen2 and 2 in seen2


def test_noise_levels_and_dropouts_match_the_config():
    rng = np.random.default_rng(1)
    tr = truth([[0, 0, 0], [2.0, 0.3, 0.4]])
    cfg = MarkSensorConfig(dropout_prob=0.2, outlier_prob=0.0)
    s = MarkSensor(cfg)
    d, b, a, n = [], [], [], 0
    for _ in range(3000):
        det = s.sense(tr, rng)
        n += len(det)
        k = det.observer == 0
        d += list(det.distance[k]); b += list(det.bearing[k]); a += list(det.azimuth[k])
    assert n / 6000 == pytest.approx(0.8, abs=0.03)
    m = geo.mark_from_relative(geo.relative(tr.poses[0], tr.poses[1]))
    assert np.std(np.array(d) / m[0] - 1) == pytest.approx(0.01, rel=0.1)
    assert np.std(geo.wrap_pi(np.array(b) - m[1])) == pytest.approx(math.radians(0.2), rel=0.1)
    assert np.std(geo.wrap_pi(np.array(a) - m[2])) == pytest.approx(math.radians(2.0), rel=0.1)


def test_outliers_appear_at_their_rate():
    rng = np.random.default_rng(2)
    tr = truth([[0, 0, 0], [2.0, 0.0, 0.0]])
    s = MarkSensor(MarkSensorConfig(sigma_distance_rel=0, sigma_bearing=0, sigma_azimuth=0, dropout_prob=0,
                                    outlier_prob=0.1))
    bad = sum(int(np.sum(np.abs(s.sense(tr, rng).distance - 2.0) > 1e-9)) for _ in range(1000))
    assert bad / 2000 == pytest.approx(0.1, abs=0.03)


def test_per_observer_sensor_plugs_in():
    class Blind(PerObserverSensor):
        def sense_one(self, truth, observer, rng):
            return [] if observer else [(2, 1.0, 0.0, math.pi)]

    det = Blind().sense(truth([[0, 0, 0], [1, 0, 0]]), np.random.default_rng(0))
    assert isinstance(det, Detections) and det.for_observer(0) == [(2, 1.0, 0.0, math.pi)]
    assert det.for_observer(1) == []
