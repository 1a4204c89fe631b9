"""World physics: actuators never exceed their limits; pair finding is exact."""

import math

import numpy as np

from formation.sim.world import ActuatorLimits, World, neighbour_pairs


def test_actuator_limits_hold_whatever_the_command():
    rng = np.random.default_rng(0)
    lim = ActuatorLimits()
    w = World(np.arange(20), rng.uniform(-5, 5, (20, 3)), [lim] * 20)
    prev = w.twists.copy()
    for _ in range(200):
        cmd = rng.uniform(-5, 5, (20, 2))
        cmd[rng.random(20) < 0.05] = np.nan      # broken commands brake, never propagate
        w.step(cmd, 0.1, 10)
        assert np.all(w.twists[:, 0] >= lim.v_min - 1e-12) and np.all(w.twists[:, 0] <= lim.v_max + 1e-12)
        assert np.all(np.abs(w.twists[:, 1]) <= lim.omega_max + 1e-12)
        assert np.all(np.abs(w.twists[:, 0] - prev[:, 0]) <= lim.a_max * 0.1 + 1e-12)
        assert np.all(np.abs(w.twists[:, 1] - prev[:, 1]) <= lim.alpha_max * 0.1 + 1e-12)
        assert np.isfinite(w.poses).all()
        prev = w.twists.copy()
    assert np.all(w.peak_accel <= lim.a_max + 1e-9) and w.peak_accel.max() > 0.9 * lim.a_max


def test_constant_command_drives_the_exact_arc():
    w = World([1], [[0.0, 0.0, 0.0]], [ActuatorLimits(a_max=100.0, alpha_max=1000.0)])
    omega = 2 * math.pi / 12.0
    for _ in range(120):   # one full turn in 12 s
        w.step([[0.3, omega]], 0.1, 10)
    # the first substep ramps (limits are high but finite), so allow a millimetre
    assert np.hypot(*w.poses[0, :2]) < 1e-3


def test_neighbour_pairs_match_brute_force():
    rng = np.random.default_rng(5)
    for n, r in ((10, 2.0), (300, 1.5), (1000, 3.0)):
        xy = rng.uniform(0, 30, (n, 2))
        i, j = neighbour_pairs(xy, r)
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
        bi, bj = np.nonzero((d <= r) & ~np.eye(n, dtype=bool))
        assert set(zip(i.tolist(), j.tolist())) == set(zip(bi.tolist(), bj.tolist()))


def test_contacts_and_nearest():
    w = World([1, 2, 3], [[0, 0, 0], [0.4, 0, 0], [5, 5, 0]], [ActuatorLimits()] * 3)
    pairs, nearest = w.contacts()
    assert pairs.tolist() == [[0, 1]]
    assert nearest[0] == nearest[1] == 0.4 and math.isinf(nearest[2])
