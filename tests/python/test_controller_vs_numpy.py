"""Cross-check of the C++ controller (formation_cpp) against the independent float64
numpy reference in bench/numpy_controller.py.

The C++ search runs in float32 with a polynomial atan2, so its argmin need not be the
numpy argmin; what must hold is that the plan it picks is as good: its float64 cost,
rescored by numpy, within 1e-3 (relative) of numpy's best (and numpy's best no worse than the C++ plan by more than that).
plan_cost() is double
precision and must equal the numpy cost to 1e-9 relative.

The first group of tests checks the numpy reference itself and needs no C++ module.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import numpy_controller as nc  # noqa: E402

N_INPUTS = 200
METHODS = ("PAPER", "REFINED")
HORIZONS = (1, 3, 10)
LIM = nc.make_config()  # default limits, shared by every config below


def make_inputs(seed: int, n: int = N_INPUTS):
    """Seeded realistic inputs; about a fifth with the follower's own twist saturated at
    a limit (v = 0 or v_max, |omega| = omega_max), where many plans tie exactly."""
    rng = np.random.default_rng(seed)
    L, LT, OT, S = nc.random_inputs(rng, n, LIM)
    sat = rng.random(n) < 0.2
    OT[sat, 0] = rng.choice([LIM.v_min, LIM.v_max], sat.sum())
    sat_w = rng.random(n) < 0.2
    OT[sat_w, 1] = rng.choice([-LIM.omega_max, LIM.omega_max], sat_w.sum())
    return [(tuple(L[i]), tuple(LT[i]), tuple(OT[i]), tuple(S[i])) for i in range(n)]


def euler_cost(leader, lt, ot, slot, accel, alpha, c, sub=400):
    """V by fine midpoint integration of both unicycles (no arc formula)."""
    wl, wp, arc, tw, _ = c.effective()
    wh = c.effective_heading() * slot[0] ** 2 * nc.heading_band_factor(leader, slot, c.heading_band)
    s = slot[0] if arc else 1.0
    xf = yf = tf = 0.0
    xl, yl, tl = leader
    terms = []
    dt = c.period / sub
    for i in range(1, c.horizon + 1):
        v = min(max(ot[0] + accel * c.period * i, c.v_min), c.v_max)
        w = min(max(ot[1] + alpha * c.period * i, -c.omega_max), c.omega_max)
        for _ in range(sub):
            xf += v * math.cos(tf + 0.5 * w * dt) * dt
            yf += v * math.sin(tf + 0.5 * w * dt) * dt
            tf += w * dt
            xl += lt[0] * math.cos(tl + 0.5 * lt[1] * dt) * dt
            yl += lt[0] * math.sin(tl + 0.5 * lt[1] * dt) * dt
            tl += lt[1] * dt
        dx, dy = xf - xl, yf - yl
        qx = math.cos(tl) * dx + math.sin(tl) * dy
        qy = -math.sin(tl) * dx + math.cos(tl) * dy
        e_l = slot[0] - math.hypot(qx, qy)
        e_phi = (slot[1] - math.atan2(qy, qx) + math.pi) % (2 * math.pi) - math.pi
        dth = (tf - nc.heading_reference(slot, lt, tl) + math.pi) % (2 * math.pi) - math.pi
        terms.append(wl * e_l ** 2 + wp * (s * e_phi) ** 2 + wh * dth ** 2)
    if c.horizon == 1:
        return tw * terms[0]
    return tw * terms[-1] + sum(terms[:-1]) / (c.horizon - 1)


# ------------------------------------------------------------ the reference by itself

@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("m", HORIZONS)
def test_numpy_cost_matches_fine_integration(method, m):
    c = nc.make_config(method=method, horizon=m)
    rng = np.random.default_rng(5)
    for args in make_inputs(11, 5):
        a, al = rng.uniform(-c.a_max, c.a_max), rng.uniform(-c.alpha_max, c.alpha_max)
        ref = euler_cost(*args, a, al, c)
        assert nc.numpy_cost(*args, a, al, c) == pytest.approx(ref, rel=1e-7, abs=1e-12)
        assert nc.numpy_cost_fast(*args, a, al, c) == pytest.approx(ref, rel=1e-7, abs=1e-12)


def test_numpy_m1_is_terminal_term_only():
    c = nc.make_config(horizon=1, terminal_weight=2.5)
    args = ((0.9, 0.3, 0.4), (0.4, 0.7), (0.3, -0.5), (0.8, math.radians(150)))
    one = nc.numpy_cost(*args, 0.1, -0.4, nc.make_config(horizon=1))
    assert nc.numpy_cost(*args, 0.1, -0.4, c) == pytest.approx(2.5 * one, rel=1e-14)
    assert nc.numpy_step(*args, c)["cost"] >= 0.0


@pytest.mark.parametrize("method", METHODS)
def test_numpy_in_slot_is_zero_cost_and_zero_accel(method):
    # Follower exactly in its slot behind the leader, both at the same straight speed.
    c = nc.make_config(method=method)
    r = nc.numpy_step((0.8, 0.0, 0.0), (0.3, 0.0), (0.3, 0.0), (0.8, math.pi), c)
    assert r["cost"] < 1e-20
    assert abs(r["accel"]) < 1e-12 and abs(r["alpha"]) < 1e-12
    assert r["v"] == pytest.approx(0.3) and abs(r["omega"]) < 1e-12


def test_numpy_batch_equals_single():
    args = make_inputs(3, 40)
    L, LT, OT, S = (np.array([a[k] for a in args]) for k in range(4))
    for method in METHODS:
        c = nc.make_config(method=method)
        b = nc.numpy_step_batch(L, LT, OT, S, c, chunk=16)
        for i, a in enumerate(args):
            r = nc.numpy_step(*a, c)
            assert b["costs"][i] == pytest.approx(r["cost"], rel=1e-12, abs=1e-15)
            assert b["twists"][i, 0] == pytest.approx(r["v"], abs=1e-12)
            assert b["twists"][i, 1] == pytest.approx(r["omega"], abs=1e-12)


# ----------------------------------------------------------------- C++ against numpy

@pytest.fixture(scope="module")
def fc():
    return pytest.importorskip("formation_cpp")


def cpp_config(fc, c: nc.NumpyConfig):
    return nc.to_cpp_config(fc, c)


def cpp_args(fc, a):
    return fc.Pose2(*a[0]), fc.Twist2(*a[1]), fc.Twist2(*a[2]), fc.Slot(*a[3])


def repro(a, c):
    return (f"leader={a[0]!r} leader_twist={a[1]!r} own_twist={a[2]!r} slot={a[3]!r} "
            f"method={c.method} horizon={c.horizon}")


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("m", HORIZONS)
def test_cpp_plan_is_as_good_as_numpy_best(fc, method, m):
    c = nc.make_config(method=method, horizon=m)
    ctrl = fc.FormationController(cpp_config(fc, c))
    eps = 1e-12
    bad = []
    for a in make_inputs(100 + 10 * m + (method == "PAPER")):
        r = ctrl.step(*cpp_args(fc, a))
        v0, w0 = a[2]
        problems = []
        if r.status != fc.Status.OK:
            problems.append(f"status {r.status}")
        best = nc.numpy_step(*a, c)
        mine = nc.numpy_cost(*a, r.accel, r.alpha, c)
        if not mine <= best["cost"] * (1 + 1e-3) + 1e-9:
            problems.append(f"C++ plan ({r.accel!r}, {r.alpha!r}) costs {mine!r} > numpy best "
                            f"{best['cost']!r} at ({best['accel']!r}, {best['alpha']!r})")
        if not best["cost"] <= mine * (1 + 1e-3) + 1e-9:
            # the other way round: the reference search must not take a worse path either
            problems.append(f"numpy best {best['cost']!r} at ({best['accel']!r}, "
                            f"{best['alpha']!r}) worse than the C++ plan's {mine!r}")
        if not (abs(r.accel) <= c.a_max + eps and abs(r.alpha) <= c.alpha_max + eps):
            problems.append(f"plan ({r.accel}, {r.alpha}) outside the acceleration box")
        v, w = r.twist.v, r.twist.omega
        if not (c.v_min - eps <= v <= c.v_max + eps and abs(w) <= c.omega_max + eps):
            problems.append(f"command ({v}, {w}) outside the velocity limits")
        if not (abs(v - v0) <= c.a_max * c.period + 1e-9
                and abs(w - w0) <= c.alpha_max * c.period + 1e-9):
            problems.append(f"command ({v}, {w}) outside the acceleration window of ({v0}, {w0})")
        # the command is the first velocity of the reported plan (eq. 10)
        v1 = min(max(v0 + r.accel * c.period, c.v_min), c.v_max)
        w1 = min(max(w0 + r.alpha * c.period, -c.omega_max), c.omega_max)
        if not (abs(v - v1) <= 1e-9 and abs(w - w1) <= 1e-9):
            problems.append(f"command ({v}, {w}) is not the plan's first velocity ({v1}, {w1})")
        # the reported (float32 search) cost is the cost of the reported plan
        if not abs(r.cost - mine) <= 1e-3 * mine + 1e-6:
            problems.append(f"reported cost {r.cost!r} vs its plan's cost {mine!r}")
        if problems:
            bad.append(repro(a, c) + ": " + "; ".join(problems))
    assert not bad, f"{len(bad)} of {N_INPUTS} inputs fail:\n" + "\n".join(bad[:8])


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("m", HORIZONS)
def test_cpp_plan_cost_equals_numpy_cost(fc, method, m):
    c = nc.make_config(method=method, horizon=m)
    ctrl = fc.FormationController(cpp_config(fc, c))
    rng = np.random.default_rng(7 + m)
    bad = []
    for a in make_inputs(200 + m, 100):
        # a random plan, and the two corners where clipping is hardest
        plans = [(rng.uniform(-c.a_max, c.a_max), rng.uniform(-c.alpha_max, c.alpha_max)),
                 (c.a_max, -c.alpha_max), (-c.a_max, c.alpha_max)]
        for accel, alpha in plans:
            got = ctrl.plan_cost(*cpp_args(fc, a), accel, alpha)
            ref = nc.numpy_cost(*a, accel, alpha, c)
            if not abs(got - ref) <= 1e-9 * abs(ref) + 1e-15:
                bad.append(f"{repro(a, c)} plan=({accel!r}, {alpha!r}): plan_cost {got!r} "
                           f"numpy {ref!r}")
    assert not bad, f"{len(bad)} plans differ:\n" + "\n".join(bad[:8])


def test_cpp_in_slot_keeps_velocity(fc):
    c = nc.make_config()
    ctrl = fc.FormationController(cpp_config(fc, c))
    r = ctrl.step(fc.Pose2(0.8, 0.0, 0.0), fc.Twist2(0.3, 0.0), fc.Twist2(0.3, 0.0),
                  fc.Slot(0.8, math.pi))
    assert r.status == fc.Status.OK
    assert r.cost < 1e-9
    assert r.twist.v == pytest.approx(0.3, abs=1e-6) and abs(r.twist.omega) < 1e-5


def test_cpp_batch_matches_single_steps(fc):
    c = nc.make_config()
    args = make_inputs(9, 50)
    L, LT, OT, S = (np.ascontiguousarray([a[k] for a in args], dtype=np.float64)
                    for k in range(4))
    ctrl = fc.FormationController(cpp_config(fc, c))
    twists, costs, status = ctrl.step_batch(L, LT, OT, S)
    assert twists.shape == (50, 2) and costs.shape == (50,) and status.shape == (50,)
    assert status.dtype == np.int32 and (status == 0).all()
    for i, a in enumerate(args):
        r = ctrl.step(*cpp_args(fc, a))
        assert (twists[i, 0], twists[i, 1], costs[i]) == (r.twist.v, r.twist.omega, r.cost)


def test_tied_plans_break_to_lowest_index(fc):
    # The follower turns at omega_max, so every alpha >= 0 is the same plan (the turn rate
    # stays clipped): their costs tie exactly, and the refinement must start from the
    # lowest-index one (alpha = 0), where it can then find the better alpha < 0.  Found by
    # this cross-check: the reference once let an ulp of BLAS rounding pick alpha = 3
    # instead, and ended 0.5% worse than the C++.
    a = ((-0.9310892083516163, 1.1563626407145688, -0.853044650000452),
         (0.3909755779187779, -0.9135832395899923), (0.14466979780077968, 1.5),
         (0.9078301577195417, 3.8521434592222707))
    c = nc.make_config(horizon=20)
    best = nc.numpy_step(*a, c)
    assert best["alpha"] < 0.0
    ctrl = fc.FormationController(cpp_config(fc, c))
    r = ctrl.step(*cpp_args(fc, a))
    mine = nc.numpy_cost(*a, r.accel, r.alpha, c)
    assert mine == pytest.approx(best["cost"], rel=1e-6)


@pytest.mark.parametrize("overrides", [
    dict(samples_v=11, samples_omega=31, weight_l=4.0, weight_phi=0.25, phi_as_arc=False,
         terminal_weight=3.0, refine_levels=2, refine_samples=7, horizon=7),
    dict(v_min=-0.2, v_max=0.4, omega_max=0.8, a_max=1.0, alpha_max=1.0, period=0.05,
         horizon=12),
    dict(weight_omega=0.01, horizon=10),
    dict(method="PAPER", samples_v=5, samples_omega=41, horizon=4, weight_l=9.0,
         terminal_weight=5.0, weight_omega=0.5),  # the paper ignores weight_omega
])
def test_cpp_matches_numpy_on_other_configs(fc, overrides):
    # Every config field reaches the search (no two swapped or ignored).
    c = nc.make_config(overrides)
    ctrl = fc.FormationController(cpp_config(fc, c))
    L, LT, OT, S = nc.random_inputs(np.random.default_rng(31), 100, c)
    bad = []
    for i in range(len(L)):
        a = (tuple(L[i]), tuple(LT[i]), tuple(OT[i]), tuple(S[i]))
        r = ctrl.step(*cpp_args(fc, a))
        best = nc.numpy_step(*a, c)["cost"]
        mine = nc.numpy_cost(*a, r.accel, r.alpha, c)
        got = ctrl.plan_cost(*cpp_args(fc, a), r.accel, r.alpha)
        if not (abs(mine - best) <= 1e-3 * best + 1e-9 and abs(got - mine) <= 1e-9 * mine + 1e-15):
            bad.append(f"{repro(a, c)}: C++ plan {mine!r} (plan_cost {got!r}), numpy best {best!r}")
    assert not bad, f"{len(bad)} differ:\n" + "\n".join(bad[:8])
