"""Controllers under the shared limits; spec parsing."""

import math

import numpy as np
import pytest

from formation.errors import UserError
from formation.sim import geometry as geo
from formation.sim.controllers import (CollisionAvoidance, DesaiController, DynamicWindowController,
                                       make_controller, parse_spec)
from formation.sim.world import ActuatorLimits

LIM = ActuatorLimits()


def random_inputs(n, seed=0):
    rng = np.random.default_rng(seed)
    L = np.c_[rng.uniform(-2, 2, (n, 2)), rng.uniform(-math.pi, math.pi, n)]
    LT = np.c_[rng.uniform(0, 0.6, n), rng.uniform(-1.5, 1.5, n)]
    OT = np.c_[rng.uniform(0, 0.6, n), rng.uniform(-1.5, 1.5, n)]
    S = np.c_[rng.uniform(0.5, 1.5, n), rng.uniform(0, 2 * math.pi, n)]
    return L, LT, OT, S


def controllers():
    out = [DesaiController(LIM, 0.1), DynamicWindowController(LIM, 0.1)]
    try:
        import formation_cpp  # noqa: F401
    except ImportError:
        return out
    return out + [make_controller("paper", {"m": 1}, LIM, 0.1), make_controller("refined", {}, LIM, 0.1),
                  make_controller("refined", {"threads": 2}, LIM, 0.1)]


@pytest.mark.parametrize("ctrl", controllers(), ids=lambda c: c.name)
def test_commands_respect_the_limits(ctrl):
    L, LT, OT, S = random_inputs(500)
    tw, st = ctrl.step(L, LT, OT, S)
    assert tw.shape == (500, 2) and np.all(st == 0) and np.isfinite(tw).all()
    assert np.all(tw[:, 0] >= LIM.v_min - 1e-9) and np.all(tw[:, 0] <= LIM.v_max + 1e-9)
    assert np.all(np.abs(tw[:, 1]) <= LIM.omega_max + 1e-9)
    assert np.all(np.abs(tw[:, 0] - OT[:, 0]) <= LIM.a_max * 0.1 + 1e-6)
    assert np.all(np.abs(tw[:, 1] - OT[:, 1]) <= LIM.alpha_max * 0.1 + 1e-6)


@pytest.mark.parametrize("ctrl", controllers(), ids=lambda c: c.name)
def test_in_the_slot_at_the_leaders_speed_it_stays(ctrl):
    slot = np.array([[0.8, math.radians(150)]])
    f_in_l = np.array([0.8 * math.cos(slot[0, 1]), 0.8 * math.sin(slot[0, 1]), 0.0])
    L = geo.inverse(f_in_l)[None]
    lt = np.array([[0.3, 0.0]])
    tw, st = ctrl.step(L, lt, lt.copy(), slot)
    assert tw[0] == pytest.approx([0.3, 0.0], abs=0.02)


def test_bad_inputs_give_a_status_and_a_braking_command():
    L, LT, OT, S = random_inputs(3)
    L[1, 0] = np.nan
    for ctrl in (DesaiController(LIM, 0.1), DynamicWindowController(LIM, 0.1)):
        tw, st = ctrl.step(L, LT, OT, S)
        assert st.tolist() == [0, 1, 0] and np.isfinite(tw).all()
        assert tw[1, 0] == pytest.approx(max(0.0, OT[1, 0] - 0.05))


def test_avoidance_steers_away_from_a_robot_ahead():
    inner = DynamicWindowController(LIM, 0.1)
    ctrl = CollisionAvoidance(inner)
    # slot straight ahead through a robot standing 0.7 m ahead
    L = np.array([[2.0, 0.0, 0.0]])
    S = np.array([[0.5, math.pi]])
    own = np.array([[0.4, 0.0]])
    nb = np.array([[[0.7, 0.0, 0.0], [2.0, 0.0, 0.0]]])
    free, _ = inner.step(L, np.zeros((1, 2)), own, S)
    safe, _ = ctrl.step(L, np.zeros((1, 2)), own, S, nb)
    assert ctrl.interventions == 1
    assert safe[0, 0] < free[0, 0] or abs(safe[0, 1]) > abs(free[0, 1])


def test_spec_parsing():
    assert parse_spec("paper:m=1") == ("paper", {"m": 1})
    assert parse_spec("dwa:horizon_s=2:samples_v=11") == ("dwa", {"horizon_s": 2.0, "samples_v": 11})
    for bad, words in (("pid", "unknown controller"), ("paper:q=1", "no parameter 'q'"),
                       ("paper:m=x", "must be a int"), ("paper:m", "key=value")):
        with pytest.raises(UserError, match=words):
            parse_spec(bad)
