"""The Python API of formation_cpp that outside code calls (CONVENTIONS.md), checked as
an outside user would call it: names, keywords, attributes, errors, and behaviour."""

import math
import platform
import threading

import numpy as np
import pytest

import formation_cpp as fc

DEG = math.pi / 180


def test_value_types_have_keywords_and_attributes():
    p = fc.Pose2(x=1.0, y=2.0, theta=0.5)
    assert (p.x, p.y, p.theta) == (1.0, 2.0, 0.5)
    assert fc.Pose2().x == 0.0
    t = fc.Twist2(v=0.3, omega=-0.1)
    assert (t.v, t.omega) == (0.3, -0.1)
    s = fc.Slot(l=0.8, phi=150 * DEG)
    assert s.l == 0.8 and s.phi == pytest.approx(150 * DEG)
    lim = fc.Limits(v_min=0.0, v_max=0.6, omega_max=1.5, a_max=0.5, alpha_max=3.0)
    assert lim.a_max == 0.5
    assert "Pose2(x=1" in repr(p)


def test_predict_exact_arc_against_fine_euler():
    p, t, dt = fc.Pose2(0.2, -0.1, 0.4), fc.Twist2(0.5, 1.2), 0.3
    q = fc.predict(p, t, dt)
    # Midpoint rule over 200,000 substeps (error ~ v dt^3 omega^2 / n^2, far below 1e-9).
    n = 200000
    h = dt / n
    ths = p.theta + t.omega * h * (np.arange(n) + 0.5)
    x = p.x + np.sum(t.v * h * np.cos(ths))
    y = p.y + np.sum(t.v * h * np.sin(ths))
    assert q.x == pytest.approx(x, abs=1e-9)
    assert q.y == pytest.approx(y, abs=1e-9)
    assert q.theta == pytest.approx(fc.wrap_pi(p.theta + t.omega * dt))


def test_predict_continuous_at_zero_omega():
    p = fc.Pose2(0, 0, 1.0)
    a = fc.predict(p, fc.Twist2(0.4, 0.0), 0.1)
    b = fc.predict(p, fc.Twist2(0.4, 1e-12), 0.1)
    assert abs(a.x - b.x) < 1e-14 and abs(a.y - b.y) < 1e-14
    # eq. (5) with its dt restored
    assert a.x == pytest.approx(0.04 * math.cos(1.0), abs=1e-15)


def test_slot_from_relative_wraps_into_0_2pi():
    # F just to the right of straight ahead of L: phi just below 2 pi, never negative.
    leader = fc.inverse(fc.Pose2(1.0, -1e-9, 0.0))
    s = fc.slot_from_relative(leader)
    assert 0.0 <= s.phi < 2 * math.pi
    assert s.phi == pytest.approx(2 * math.pi - 1e-9, abs=1e-12)
    behind = fc.slot_from_relative(fc.Pose2(1.0, 0.0, 0.0))
    assert behind.phi == pytest.approx(math.pi) and behind.l == pytest.approx(1.0)


def test_relative_pose_from_mark_follows_conventions():
    d, beta, alpha = 1.5, 0.3, 200 * DEG
    L = fc.relative_pose_from_mark(d, beta, alpha)
    assert L.x == pytest.approx(d * math.cos(beta))
    assert L.y == pytest.approx(d * math.sin(beta))
    assert L.theta == pytest.approx(fc.wrap_pi(beta + math.pi - alpha))
    # alpha = phi
    assert fc.slot_from_relative(L).phi == pytest.approx(alpha)
    m = fc.mark_from_relative(L)
    assert (m.distance, m.bearing, m.azimuth) == pytest.approx((d, beta, alpha))


def test_bad_arguments_raise_value_or_type_error_naming_them():
    with pytest.raises(ValueError, match="distance"):
        fc.relative_pose_from_mark(-1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="bearing"):
        fc.relative_pose_from_mark(1.0, float("nan"), 0.0)
    with pytest.raises(ValueError, match="period"):
        fc.ControllerConfig(period=0.0)
    with pytest.raises(ValueError, match="horizon"):
        fc.ControllerConfig(horizon=0)
    with pytest.raises(ValueError, match="samples_v"):
        fc.ControllerConfig(samples_v=1)
    with pytest.raises(ValueError, match="v_max"):
        fc.Limits(v_min=1.0, v_max=0.5)
    with pytest.raises(ValueError, match="a_max"):
        fc.ControllerConfig(limits=fc.Limits(a_max=-1.0))
    with pytest.raises(TypeError):
        fc.predict("pose", fc.Twist2(), 0.1)
    with pytest.raises(TypeError):
        fc.ControllerConfig(horizon="ten")


def test_controller_step_as_in_conventions():
    cfg = fc.ControllerConfig(period=0.1, horizon=10, samples_v=21, samples_omega=21,
                              limits=fc.Limits(v_min=0.0, v_max=0.6, omega_max=1.5,
                                               a_max=0.5, alpha_max=3.0))
    ctrl = fc.FormationController(cfg)
    r = ctrl.step(fc.Pose2(1.2, 0.3, 0.0), fc.Twist2(0.3, 0.0), fc.Twist2(0.0, 0.0),
                  fc.Slot(0.8, 150 * DEG))
    assert r.status == fc.Status.OK
    assert math.isfinite(r.cost) and r.cost > 0
    assert 0.0 <= r.twist.v <= 0.05 + 1e-12
    assert abs(r.twist.omega) <= 0.3 + 1e-12
    assert r.evaluations > 441  # refinement on by default
    assert r.solve_time >= 0.0
    assert cfg.method == fc.Method.REFINED


def test_bad_inputs_give_non_ok_status_and_safe_command_never_nan():
    ctrl = fc.FormationController(fc.ControllerConfig())
    for leader in (fc.Pose2(float("nan"), 0, 0), fc.Pose2(0, float("inf"), 0)):
        r = ctrl.step(leader, fc.Twist2(0.3, 0), fc.Twist2(0.4, 0.5), fc.Slot(0.8, math.pi))
        assert r.status == fc.Status.INVALID_INPUT
        assert r.twist.v == pytest.approx(0.35)
        assert r.twist.omega == pytest.approx(0.2)
        assert not math.isnan(r.cost)


def test_paper_method_selectable_and_different_from_default():
    paper = fc.FormationController(fc.ControllerConfig(method=fc.Method.PAPER))
    r = paper.step(fc.Pose2(0.81, 0.002, 0.0), fc.Twist2(0.3, 0.0), fc.Twist2(0.3, 0.0),
                   fc.Slot(0.8, math.pi))
    assert r.evaluations == 441
    # grid points only: the chosen acceleration is a multiple of the grid step 0.05
    assert abs(r.accel / 0.05 - round(r.accel / 0.05)) < 1e-6


def _batch_inputs(n, seed=0):
    rng = np.random.default_rng(seed)
    d = 0.5 + rng.random(n)
    b = rng.uniform(-math.pi, math.pi, n)
    leaders = np.stack([d * np.cos(b), d * np.sin(b), rng.uniform(-0.5, 0.5, n)], 1)
    lt = np.stack([0.3 * rng.random(n), rng.uniform(-0.3, 0.3, n)], 1)
    ot = np.stack([0.6 * rng.random(n), rng.uniform(-1, 1, n)], 1)
    sl = np.stack([np.full(n, 0.8), np.where(rng.random(n) < 0.5, 150 * DEG, 220 * DEG)], 1)
    return leaders, lt, ot, sl


def test_step_batch_equals_repeated_step():
    ctrl = fc.FormationController(fc.ControllerConfig())
    leaders, lt, ot, sl = _batch_inputs(64)
    tw, cost, status = ctrl.step_batch(leaders, lt, ot, sl)
    assert tw.shape == (64, 2) and cost.shape == (64,) and status.shape == (64,)
    assert status.dtype == np.int32
    for i in range(64):
        r = ctrl.step(fc.Pose2(*leaders[i]), fc.Twist2(*lt[i]), fc.Twist2(*ot[i]),
                      fc.Slot(*sl[i]))
        assert (tw[i, 0], tw[i, 1]) == (r.twist.v, r.twist.omega)
        assert cost[i] == r.cost and status[i] == int(r.status)


def test_step_batch_rejects_bad_arrays_clearly():
    ctrl = fc.FormationController(fc.ControllerConfig())
    leaders, lt, ot, sl = _batch_inputs(8)
    with pytest.raises(TypeError, match="leaders: expected a float64"):
        ctrl.step_batch(leaders.astype(np.float32), lt, ot, sl)
    with pytest.raises(ValueError, match="slots: expected shape"):
        ctrl.step_batch(leaders, lt, ot, sl[:, :1].copy())
    with pytest.raises(ValueError, match="own_twists: expected 8 rows"):
        ctrl.step_batch(leaders, lt, ot[:4].copy(), sl)
    with pytest.raises(ValueError, match="C-contiguous"):
        ctrl.step_batch(np.asfortranarray(leaders), lt, ot, sl)
    # a NaN row gives a non-OK status in that row only
    leaders[3, 0] = np.nan
    tw, cost, status = ctrl.step_batch(leaders, lt, ot, sl)
    assert status[3] == int(fc.Status.INVALID_INPUT)
    assert (np.delete(status, 3) == 0).all()
    assert np.isfinite(tw).all() and np.isfinite(cost).all()


def test_step_batch_runs_in_parallel_threads_without_the_gil():
    # Four threads, one controller each, stepping at once: results equal the serial ones
    # (the call releases the GIL; a crash or cross-talk would show here).
    leaders, lt, ot, sl = _batch_inputs(200, seed=3)
    serial = fc.FormationController(fc.ControllerConfig()).step_batch(leaders, lt, ot, sl)[0]
    out = [None] * 4

    def work(i):
        out[i] = fc.FormationController(fc.ControllerConfig()).step_batch(leaders, lt, ot, sl)[0]

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for o in out:
        np.testing.assert_array_equal(o, serial)


def test_velocity_sequence_and_plan_cost_exposed():
    ctrl = fc.FormationController(fc.ControllerConfig(horizon=4))
    seq = ctrl.velocity_sequence(fc.Twist2(0.5, 1.3), 0.5, 3.0)
    assert [round(u.v, 12) for u in seq] == [0.55, 0.6, 0.6, 0.6]
    assert all(abs(u.omega) <= 1.5 for u in seq)
    c = ctrl.plan_cost(fc.Pose2(0.8, 0, 0), fc.Twist2(0.3, 0), fc.Twist2(0.3, 0),
                       fc.Slot(0.8, math.pi), 0.0, 0.0)
    assert c == pytest.approx(0.0, abs=1e-20)


def _cpu_flags():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return None


def test_kernel_variants_name_what_this_cpu_runs():
    kv = fc.kernel_variants()
    assert set(kv) == {"controller", "ring_decoder", "colour_classification"}
    assert kv["controller"] in {"avx512", "avx2+fma", "generic"}
    assert kv["ring_decoder"] in {"avx2", "generic"}
    assert kv["colour_classification"] in {"avx2", "split"}
    flags = _cpu_flags()
    if flags is not None and platform.machine() in ("x86_64", "AMD64"):
        # One binary for every x86-64: the AVX2 variants wherever the CPU has AVX2.
        want = "avx2" if "avx2" in flags else None
        assert kv["ring_decoder"] == (want or "generic")
        assert kv["colour_classification"] == (want or "split")
        if "avx2" not in flags:
            assert kv["controller"] == "generic"
