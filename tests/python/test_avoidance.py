"""Collision avoidance inside the predictive search (docs/controller.md, "Collision
avoidance"): the core's neighbours keyword and the simulator's use of it. The C++ side is
tests/cpp/test_avoidance.cpp."""

from __future__ import annotations

import math

import numpy as np
import pytest

fc = pytest.importorskip("formation_cpp")

from formation.sim.controllers import CollisionAvoidance, CoreController  # noqa: E402
from formation.sim.run import simulate  # noqa: E402
from formation.sim.scenario import load  # noqa: E402
from formation.sim.world import ActuatorLimits  # noqa: E402

LEADER = fc.Pose2(0.9, 0.1, 0.05)
LT, OWN, SLOT = fc.Twist2(0.3, 0.1), fc.Twist2(0.3, 0.0), fc.Slot(0.8, math.pi)


def test_step_and_step_batch_take_the_same_neighbours():
    nb = [[0.4, 0.35, 0.0, 0.3, 0.0], [0.2, -0.5, 0.3, 0.1, 0.2]]
    c = fc.FormationController(fc.ControllerConfig())
    free = c.step(LEADER, LT, OWN, SLOT)
    r = c.step(LEADER, LT, OWN, SLOT, neighbours=nb)
    assert (r.twist.v, r.twist.omega) != (free.twist.v, free.twist.omega)
    assert r.cost == pytest.approx(c.plan_cost(LEADER, LT, OWN, SLOT, r.accel, r.alpha, neighbours=nb),
                                   rel=1e-3)
    rows = lambda v, k: np.tile(np.asarray(v, float), (k, 1))  # noqa: E731
    arr = np.full((2, 3, 5), np.nan)
    arr[0, :2] = nb                       # row 0: both neighbours, then NaN padding
    tw, _cost, st = c.step_batch(rows([0.9, 0.1, 0.05], 2), rows([0.3, 0.1], 2), rows([0.3, 0.0], 2),
                                 rows([0.8, math.pi], 2), neighbours=arr)
    assert st.tolist() == [0, 0]
    assert tw[0].tolist() == pytest.approx([r.twist.v, r.twist.omega], abs=1e-12)
    assert tw[1].tolist() == pytest.approx([free.twist.v, free.twist.omega], abs=1e-12)  # all NaN: none


def test_bad_neighbours_are_named():
    c = fc.FormationController(fc.ControllerConfig())
    with pytest.raises(ValueError, match="neighbours"):
        c.step(LEADER, LT, OWN, SLOT, neighbours=[[1.0, 2.0]])
    with pytest.raises(ValueError, match="neighbours"):
        c.step_batch(np.zeros((2, 3)), np.zeros((2, 2)), np.zeros((2, 2)), np.full((2, 2), 0.8),
                     neighbours=np.zeros((3, 1, 5)))
    with pytest.raises(ValueError, match="contact_distance"):
        fc.ControllerConfig(safe_distance=0.4, contact_distance=0.5)


def test_the_simulator_puts_avoidance_into_the_core_search():
    ctrl = CollisionAvoidance(CoreController(ActuatorLimits(), 0.1), safe_distance=0.7, weight=40.0)
    assert ctrl.in_core
    assert ctrl.inner.config.safe_distance == 0.7 and ctrl.inner.config.weight_separation == 40.0
    assert ctrl.inner.config.contact_distance == 0.5
    # a margin set below the contact distance takes it along (formation-robot does the same)
    small = CollisionAvoidance(CoreController(ActuatorLimits(), 0.1), safe_distance=0.4)
    assert small.inner.config.contact_distance == 0.4
    # the turns scenario's right turn puts R3's and R4's exact slots 0.52 m apart: the
    # robots give way smoothly, without contact, and every follower forms
    from formation.sim.metrics import run_metrics  # noqa: PLC0415

    m = run_metrics(simulate(load("turns"), progress=False))
    assert m["team"]["collisions"] == 0
    assert all(f["formed_time_s"] is not None for f in m["followers"])
    assert m["team"]["min_distance_m"] > 0.5


def test_an_in_formation_start_never_puts_two_robots_on_top_of_each_other():
    from formation.sim.scenario import initial_poses  # noqa: PLC0415

    sc = load("sine")   # slots 0.8 m apart, offsets up to 0.2 m: seed 101 used to overlap
    for seed in range(101, 121):
        p = initial_poses(sc, np.random.default_rng(seed))
        xy = np.array([p[r][:2] for r in sc.robot_ids])
        d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
        assert d[np.triu_indices(len(xy), 1)].min() >= 0.55


def test_a_neighbours_velocity_is_estimated_from_its_sightings():
    """An observer turning on an arc sees a robot drive straight at 0.3 m/s, with the mark's
    noise; with its own motion taken out, the estimate settles near the robot's true
    (v, omega) within a few periods, and a robot seen only once has none (NaN)."""
    from formation.sim import geometry as geo
    from formation.sim.neighbours import NeighbourVelocities

    rng = np.random.default_rng(4)
    dt = 0.1
    est = NeighbourVelocities(1, dt)
    me = np.array([0.0, 0.0, 0.0])
    own = np.array([0.2, 0.4])
    other = np.array([1.5, -0.5, 2.0])
    truth = np.array([0.3, 0.0])
    out = []
    for k in range(40):
        rel = geo.relative(me, other)
        mark = geo.mark_from_relative(rel)
        mark = mark * (1 + np.array([0.01, 0, 0]) * rng.standard_normal(3)) + \
            np.array([0, 0.0035, 0.035]) * rng.standard_normal(3)
        pose = geo.relative_pose_from_mark(*mark)
        out.append(est.update(k * dt, own[None], np.array([[7]]), pose[None, None])[0, 0])
        me = geo.predict(me, own, dt)
        other = geo.predict(other, truth, dt)
    out = np.array(out)
    assert np.isnan(out[0]).all()
    settled = out[10:]
    assert abs(np.median(settled[:, 0]) - 0.3) < 0.05, settled[:, 0]
    assert abs(np.median(settled[:, 1])) < 0.15, settled[:, 1]
    assert np.all(np.abs(settled[:, 0] - 0.3) < 0.25)


def test_crossing_followers_keep_apart_with_estimated_velocities():
    """Diamond seed 2: R2 and R3 start on crossing paths at full speed (0.6 m/s each). Taken
    to move at the leader's speed, each underestimates the other's approach and they touch
    (0.46 m centre to centre); with velocities estimated from their sightings they keep
    more than a diameter apart and the diamond still forms."""
    from formation.sim import load_scenario, simulate
    from formation.sim.metrics import run_metrics

    m = run_metrics(simulate(load_scenario("diamond"), seed=2, avoidance=True, progress=False))
    assert m["team"]["collisions"] == 0 and m["team"]["min_distance_m"] > 0.5
    assert m["team"]["formed_time_s"] is not None
