"""Teams: the shared plan through the Python API and the simulator's comms, and string
stability in the simulator (mirrors tests/cpp/test_teams.cpp)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

fc = pytest.importorskip("formation_cpp")

from formation.sim.agents import FollowerAgent, LeaderAgent, Observation  # noqa: E402
from formation.sim.comms import CommsConfig, Message, Network, PlanRow, has_plan, no_plans, plan_sequences  # noqa: E402
from formation.sim.controllers import CoreController  # noqa: E402
from formation.sim.world import ActuatorLimits  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import bench_teams  # noqa: E402

LIM = fc.Limits(v_min=0.0, v_max=0.6, omega_max=1.5, a_max=0.5, alpha_max=3.0)


def controller(**kw):
    return fc.FormationController(fc.ControllerConfig(period=0.1, horizon=10, limits=LIM, **kw))


def test_plan_wire_form_round_trips_and_names_bad_input():
    p = fc.Plan(fc.Twist2(0.2, 0.1), accel=0.5, alpha=-1.0, v_lo=0.0, v_hi=0.3, omega_lo=-0.05,
                omega_hi=1.5, period=0.1, steps=10, lag=0.1)
    b = p.to_bytes()
    assert len(b) == 39
    q = fc.Plan.from_bytes(b, lag=0.3)
    assert q.steps == 10 and q.lag == 0.3
    assert q.at(5).v == pytest.approx(0.3) and q.at(5).omega == pytest.approx(-0.05)
    with pytest.raises(ValueError, match="39"):
        fc.Plan.from_bytes(b[:-1])
    with pytest.raises(ValueError, match="steps"):
        fc.Plan(fc.Twist2(0.2, 0.0), steps=0)
    row = p.to_row()
    assert row.shape == (PlanRow.COLUMNS,) and row[PlanRow.STEPS] == 10
    seq = plan_sequences(row[None, :], 12)[0]
    for j in range(12):
        assert seq[j, 0] == pytest.approx(p.at(j).v) and seq[j, 1] == pytest.approx(p.at(j).omega)


def test_step_takes_the_leader_plan_and_returns_its_own():
    c = controller()
    slot = fc.Slot(0.8, math.pi)
    r = c.step(fc.Pose2(0.8, 0.0, 0.0), fc.Twist2(0.3, 0.0), fc.Twist2(0.3, 0.0), slot)
    assert r.status == fc.Status.OK and r.plan is not None and r.plan.steps == 10
    r2 = c.step(fc.Pose2(0.8, 0.0, 0.0), fc.Twist2(0.3, 0.0), fc.Twist2(0.3, 0.0), slot,
                leader_plan=r.plan, leads=2)
    assert r2.status == fc.Status.OK
    with pytest.raises(TypeError, match="leader_plan"):
        c.step(fc.Pose2(0.8, 0.0, 0.0), fc.Twist2(0.3, 0.0), fc.Twist2(0.3, 0.0), slot, leader_plan=3)
    bad = c.step(fc.Pose2(float("nan"), 0.0, 0.0), fc.Twist2(), fc.Twist2(), slot)
    assert bad.status != fc.Status.OK and bad.plan is None


def test_step_batch_plans_in_and_out_match_single_steps():
    rng = np.random.default_rng(3)
    n = 12
    leaders = np.column_stack([rng.uniform(0.6, 1.2, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-0.3, 0.3, n)])
    lt = np.column_stack([rng.uniform(0.1, 0.5, n), rng.uniform(-0.3, 0.3, n)])
    own = np.column_stack([rng.uniform(0.1, 0.5, n), rng.uniform(-0.3, 0.3, n)])
    slots = np.column_stack([np.full(n, 0.8), rng.uniform(2.5, 3.8, n)])
    plans = no_plans(n)
    for i in range(0, n, 2):  # every other row carries a plan
        plans[i] = fc.Plan(fc.Twist2(*lt[i]), accel=0.2, alpha=-0.5, v_lo=0.0, v_hi=0.6,
                           omega_lo=-1.5, omega_hi=1.5, period=0.1, steps=10, lag=0.1).to_row()
    leads = np.arange(n) % 3   # generations below each row: 0, 1, 2, ...
    out = np.zeros((n, PlanRow.COLUMNS))
    c = controller()
    tw, _cost, st = c.step_batch(leaders, lt, own, slots, leader_plans=plans, plans_out=out, leads=leads)
    for i in range(n):
        p = fc.Plan(fc.Twist2(*plans[i, :2]), *plans[i, 2:9], steps=int(plans[i, 9]), lag=plans[i, 10],
                    hold=int(plans[i, 11])) if has_plan(plans[i:i + 1])[0] else None
        r = controller().step(fc.Pose2(*leaders[i]), fc.Twist2(*lt[i]), fc.Twist2(*own[i]),
                              fc.Slot(*slots[i]), leader_plan=p, leads=int(leads[i]))
        assert tw[i, 0] == pytest.approx(r.twist.v, abs=1e-12)
        assert tw[i, 1] == pytest.approx(r.twist.omega, abs=1e-12)
        assert out[i, PlanRow.STEPS] == 10 and out[i, PlanRow.V] == pytest.approx(r.twist.v)
    with pytest.raises(ValueError, match="leader_plans"):
        c.step_batch(leaders, lt, own, slots, leader_plans=plans[:, :5].copy())
    # a bool array still means "leads (leaves)": True is 1
    tw_b, _c, _s = c.step_batch(leaders, lt, own, slots, leads=leads > 0)
    tw_1, _c, _s = c.step_batch(leaders, lt, own, slots, leads=(leads > 0).astype(np.int64))
    assert np.array_equal(tw_b, tw_1)
    with pytest.raises(TypeError, match="leads"):
        c.step_batch(leaders, lt, own, slots, leads=np.zeros(n))


def test_on_change_sends_a_plan_only_when_it_departs_from_the_last_one():
    net = Network(2, [(1, 0)], CommsConfig(heartbeat=0.0, loss_prob=0.0), np.random.default_rng(0))
    net.is_sender[:] = [True, False]
    row = fc.Plan(fc.Twist2(0.3, 0.0), accel=0.2, alpha=0.0, v_lo=0.0, v_hi=0.6, omega_lo=-1.5,
                  omega_hi=1.5, period=0.1, steps=10).to_row()
    plans = no_plans(2)
    plans[0] = row
    assert len(net.offer(0.0, np.array([[0.3, 0.0], [0.0, 0.0]]), plans)) == 1
    # the robot does what it announced: speeds up at 0.2 m/s^2, nothing new to say
    for k in range(1, 5):
        plans[0] = fc.Plan(fc.Twist2(0.3 + 0.02 * k, 0.0), accel=0.2, alpha=0.0, v_lo=0.0, v_hi=0.6,
                           omega_lo=-1.5, omega_hi=1.5, period=0.1, steps=10).to_row()
        assert len(net.offer(0.1 * k, np.array([[0.3 + 0.02 * k, 0.0], [0.0, 0.0]]), plans)) == 0
    # it changes its mind: it starts turning
    plans[0] = fc.Plan(fc.Twist2(0.4, 0.1), accel=0.0, alpha=1.0, v_lo=0.0, v_hi=0.6,
                       omega_lo=-1.5, omega_hi=1.5, period=0.1, steps=10).to_row()
    assert len(net.offer(0.5, np.array([[0.4, 0.1], [0.0, 0.0]]), plans)) == 1
    net.deliver(1.0)
    m = net.messages_for(1, np.array([1, 2]))[0]
    assert m.plan is not None and m.plan[PlanRow.ALPHA] == pytest.approx(1.0)


def test_root_plan_announces_a_change_it_will_make():
    class Path:  # 0.3 m/s, then a turn at 0.2 rad/s from t = 3.45 s
        def twist_at(self, t):
            return (0.3, 0.2 if t >= 3.45 else 0.0)

    lead = LeaderAgent(Path(), accel=0.5, alpha=3.0, period=0.1)
    for k in range(30):
        lead.step(0.1 * k)
    row = lead.plan(2.9)
    seq = plan_sequences(row[None, :], 10)[0]
    # its next commands, as it will drive them: 0.3 m/s, straight until 3.5 s, then the turn
    u = lead.command.copy()
    for j in range(1, 10):
        target = np.array(Path().twist_at(2.9 + 0.1 * j))
        u = u + np.clip(target - u, [-0.05, -0.3], [0.05, 0.3])
        assert seq[j] == pytest.approx(u), j
    assert row[PlanRow.HOLD] == 5 and row[PlanRow.OMEGA_HI] == pytest.approx(0.2)


def test_follower_agent_passes_plans_through():
    ctrl = CoreController(ActuatorLimits(), 0.1)
    agent = FollowerAgent(2, leader_id=1, slot=(0.8, math.pi), controller=ctrl)
    leader_plan = fc.Plan(fc.Twist2(0.3, 0.0), accel=0.0, alpha=0.5, v_lo=0.0, v_hi=0.6,
                          omega_lo=-1.5, omega_hi=1.5, period=0.1, steps=10).to_row()
    obs = Observation(own_twist=(0.3, 0.0), detections=[(1, 0.8, 0.0, math.pi)],
                      messages=[Message(1, 0.3, 0.0, 0.0, leader_plan)], t=0.1)
    v, w = agent.step(obs)
    assert math.isfinite(v) and math.isfinite(w)
    assert agent.plan is not None and agent.plan[PlanRow.STEPS] == 10


def test_column_bench_holds_the_stops_and_does_not_amplify_slow_turns():
    rms, _ = bench_teams.column({}, "stops", robots=8, share_plan=True)
    assert rms.max() < 20.0, rms
    rms, _ = bench_teams.column({}, "turns", robots=8, share_plan=True, ramp=10.0)
    assert rms[:-1].max() < 1.5 * rms[0] + 5.0, rms   # the last one leads nobody
    before, _ = bench_teams.column(dict(weight_heading=0.0, weight_heading_leaf=0.0), "turns", robots=8,
                                   share_plan=False, ramp=10.0)
    assert before[-1] > 10 * before[0], before


def test_generations_below_counts_the_depth_of_each_subtree():
    from formation.sim.run import generations_below
    # 0 <- 1 <- 2 <- 3 (a column) and 0 <- 4, 1 <- 5: robot 0 has three generations below
    f = np.array([1, 2, 3, 4, 5])
    lead = np.array([0, 1, 2, 0, 1])
    assert generations_below(6, f, lead).tolist() == [3, 2, 1, 0, 0, 0]
    assert generations_below(3, np.array([], dtype=int), np.array([], dtype=int)).tolist() == [0, 0, 0]
