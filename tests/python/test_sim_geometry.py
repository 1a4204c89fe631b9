"""The simulator's vectorised geometry keeps the conventions (docs/conventions.md) and
agrees with the C++ core it mirrors."""

import math

import numpy as np
import pytest

from formation.sim import geometry as geo


def test_wrap_ranges():
    a = np.array([-3 * math.pi, -math.pi, -1e-12, 0.0, math.pi, 3 * math.pi, 7.0])
    w = geo.wrap_pi(a)
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    assert geo.wrap_pi(-math.pi) == pytest.approx(math.pi)
    z = geo.wrap_2pi(a)
    assert np.all(z >= 0) and np.all(z < 2 * math.pi)
    assert geo.wrap_2pi(2 * math.pi) == 0.0


def test_predict_is_continuous_as_omega_goes_to_zero():
    pose = np.array([1.0, -2.0, 0.7])
    straight = geo.predict(pose, np.array([0.4, 0.0]), 0.5)
    assert straight[:2] == pytest.approx(pose[:2] + 0.2 * np.array([math.cos(0.7), math.sin(0.7)]))
    for w in (1e-9, 1e-6, 1e-4):
        assert np.allclose(geo.predict(pose, np.array([0.4, w]), 0.5)[:2], straight[:2], atol=1e-4 * 0.2 + 1e-12)


def test_predict_full_circle_returns_home():
    pose = np.array([0.3, 0.4, -1.0])
    back = geo.predict(pose, np.array([0.5, 0.25]), 2 * math.pi / 0.25)
    assert back == pytest.approx(pose, abs=1e-9)


def test_relative_compose_inverse_round_trip():
    rng = np.random.default_rng(3)
    a = np.c_[rng.normal(size=(50, 2)), rng.uniform(-3, 3, 50)]
    b = np.c_[rng.normal(size=(50, 2)), rng.uniform(-3, 3, 50)]
    rel = geo.relative(a, b)
    assert np.allclose(geo.compose(a, rel)[:, :2], b[:, :2])
    assert np.allclose(geo.wrap_pi(geo.compose(a, rel)[:, 2] - b[:, 2]), 0.0)
    assert np.allclose(geo.compose(a, geo.inverse(a))[:, :2], 0.0, atol=1e-12)


def test_phi_convention_behind_left_is_150_deg():
    # F behind and to the left of L (both facing +x): phi in (90, 180) deg
    leader, follower = np.array([0.0, 0.0, 0.0]), np.array([-0.69, 0.4, 0.0])
    l, phi = geo.slot_from_relative(geo.relative(follower, leader))
    assert l == pytest.approx(math.hypot(0.69, 0.4))
    assert math.degrees(phi) == pytest.approx(180 - math.degrees(math.atan2(0.4, 0.69)))


def test_mark_round_trip():
    rng = np.random.default_rng(1)
    rel = np.c_[rng.uniform(-3, 3, (100, 2)), rng.uniform(-math.pi, math.pi, 100)]
    m = geo.mark_from_relative(rel)
    assert np.all(m[:, 2] >= 0) and np.all(m[:, 2] < 2 * math.pi)
    back = geo.relative_pose_from_mark(m[:, 0], m[:, 1], m[:, 2])
    assert np.allclose(back[:, :2], rel[:, :2])
    assert np.allclose(geo.wrap_pi(back[:, 2] - rel[:, 2]), 0.0, atol=1e-12)
    # azimuth is phi (conventions: alpha = phi)
    assert np.allclose(m[:, 2], geo.slot_from_relative(rel)[:, 1])


def test_against_the_core():
    fc = pytest.importorskip("formation_cpp")
    rng = np.random.default_rng(7)
    for _ in range(200):
        p = rng.uniform(-3, 3, 3)
        tw = np.array([rng.uniform(0, 0.6), rng.choice([0.0, 1e-7, rng.uniform(-1.5, 1.5)])])
        dt = rng.uniform(0, 2)
        ours = geo.predict(p, tw, dt)
        theirs = fc.predict(fc.Pose2(*p), fc.Twist2(*tw), dt)
        assert ours[:2] == pytest.approx([theirs.x, theirs.y], abs=1e-12)
        assert geo.wrap_pi(ours[2] - theirs.theta) == pytest.approx(0.0, abs=1e-12)
        s = fc.slot_from_relative(fc.Pose2(*p))
        l, phi = geo.slot_from_relative(p)
        assert (l, phi) == pytest.approx((s.l, s.phi), abs=1e-12)
        mm = fc.mark_from_relative(fc.Pose2(*p))
        assert geo.mark_from_relative(p) == pytest.approx([mm.distance, mm.bearing, mm.azimuth], abs=1e-12)
        r = fc.relative_pose_from_mark(mm.distance, mm.bearing, mm.azimuth)
        ours = geo.relative_pose_from_mark(mm.distance, mm.bearing, mm.azimuth)
        assert ours == pytest.approx([r.x, r.y, r.theta], abs=1e-12)
