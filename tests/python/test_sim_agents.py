"""Agents: the one-robot interface equals the batch path; the tracker gates outliers and
coasts through missing readings."""

import math

import numpy as np
import pytest

from formation.sim import geometry as geo
from formation.sim.agents import FollowerAgent, FollowerGroup, LeaderTracker, Observation, TrackerConfig
from formation.sim.comms import Message
from formation.sim.controllers import DesaiController, DynamicWindowController
from formation.sim.world import ActuatorLimits


def test_tracker_coasts_on_velocities_and_rejects_outliers():
    cfg = TrackerConfig()
    tr = LeaderTracker(1, cfg, 0.1)
    rel = np.array([[1.0, 0.3, 0.2]])
    tr.update(np.array([True]), rel.copy())
    assert tr.valid[0] and tr.est[0] == pytest.approx(rel[0])
    own, lead = np.array([[0.2, 0.1]]), np.array([[0.3, -0.2]])
    truth = rel.copy()
    for _ in range(30):   # no readings: the prediction must follow the truth exactly
        tr.predict(own, lead)
        truth = geo.relative(geo.predict(np.zeros(3), own[0], 0.1), geo.predict(truth[0], lead[0], 0.1))[None]
    assert tr.est[0] == pytest.approx(truth[0], abs=1e-12) and tr.valid[0]
    before = tr.est.copy()
    wild = truth.copy()
    wild[0, 0] += 1.0
    tr.update(np.array([True]), wild)
    assert tr.est == pytest.approx(before) and tr.rejected_total == 1
    for _ in range(cfg.reacquire_after - 1):   # it keeps saying so: the estimate restarts there
        tr.update(np.array([True]), wild)
    assert tr.est[0] == pytest.approx(wild[0])


def test_tracker_drops_a_leader_unseen_for_too_long():
    tr = LeaderTracker(1, TrackerConfig(lost_after=1.0), 0.1)
    tr.update(np.array([True]), np.array([[1.0, 0.0, 0.0]]))
    for _ in range(11):
        tr.predict(np.zeros((1, 2)), np.zeros((1, 2)))
        tr.update(np.array([False]), np.zeros((1, 3)))
    assert not tr.valid[0]


@pytest.mark.parametrize("make", [lambda L: DesaiController(L, 0.1), lambda L: DynamicWindowController(L, 0.1)])
def test_single_agent_equals_the_group(make):
    lim = ActuatorLimits()
    rng = np.random.default_rng(0)
    n = 5
    slots = np.c_[rng.uniform(0.6, 1.2, n), rng.uniform(2, 4, n)]
    group = FollowerGroup(np.arange(2, 2 + n), np.ones(n, int), slots, make(lim))
    agents = [FollowerAgent(2 + k, 1, slots[k], make(lim)) for k in range(n)]
    own = np.zeros((n, 2))
    for step in range(20):
        reading = np.c_[rng.uniform(0.5, 2, n), rng.uniform(-1, 1, n), rng.uniform(0, 6, n)]
        has = rng.random(n) < 0.9
        lt = np.array([[0.3, 0.05 * step]] * n)
        group.receive(np.arange(n), lt, np.full(n, 0.1 * step))
        batch = group.step(own, has, reading)
        for k, a in enumerate(agents):
            dets = [(1, *reading[k])] if has[k] else []
            dets.append((99, 1.0, 0.5, 1.0))    # someone else in view: ignored
            v, w = a.step(Observation((own[k, 0], own[k, 1]), dets, [Message(1, 0.3, 0.05 * step, 0.1 * step)]))
            assert (v, w) == pytest.approx(tuple(batch[k]), abs=1e-12)
        own = batch


def test_agent_without_a_reading_brakes():
    lim = ActuatorLimits()
    a = FollowerAgent(2, 1, (0.8, math.radians(150)), DesaiController(lim, 0.1))
    v, w = a.step(Observation((0.4, 0.5), [], []))
    assert v == pytest.approx(0.35) and w == pytest.approx(0.2) and a.status == 2
