"""Whole simulations: Table 1 converges with the default controller, on-change messages
are fewer than periodic ones, a seed reproduces a run, agents act only on what their
sensor tells them, formation switching and collision avoidance work."""

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("formation_cpp")

from formation.sim import load_scenario, run_metrics, simulate  # noqa: E402
from formation.sim.sensors import MarkSensor, MarkSensorConfig, PerObserverSensor  # noqa: E402


@pytest.mark.parametrize("name", ["exp1", "exp2", "exp3"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_table_1_settles_within_20_s(name, seed):
    m = run_metrics(simulate(load_scenario(name), seed=seed))
    for f in m["followers"]:
        assert f["settle_time_s"] is not None and f["settle_time_s"] < 20.0, f
        assert f["rms_e_l_m"] < 0.01 and f["rms_e_phi_deg"] < 1.0
        assert f["collisions"] == 0
    assert m["controller"]["name"] == "refined"


def test_on_change_sends_far_fewer_messages_than_periodic():
    sc = load_scenario("exp2")
    a = run_metrics(simulate(sc, comms_mode="on_change"))
    b = run_metrics(simulate(sc, comms_mode="periodic"))
    assert b["team"]["messages_sent"] == b["team"]["periodic_equivalent_messages"] == 400
    assert a["team"]["messages_sent"] < 0.2 * b["team"]["messages_sent"]
    assert a["team"]["all_settled"] and b["team"]["all_settled"]


def test_a_seed_reproduces_the_run_and_another_seed_does_not():
    sc = load_scenario("diamond")
    sc = replace(sc, duration=15.0)
    r1, r2, r3 = simulate(sc, seed=11), simulate(sc, seed=11), simulate(sc, seed=12)
    assert np.array_equal(r1.poses, r2.poses) and np.array_equal(r1.commands, r2.commands)
    assert np.array_equal(r1.messages_sent, r2.messages_sent)
    assert not np.array_equal(r1.poses[0], r3.poses[0])


class Biased(PerObserverSensor):
    """Reports every mark 0.3 m farther than the noise-free truth."""

    def __init__(self):
        self.inner = MarkSensor(MarkSensorConfig(sigma_distance_rel=0, sigma_bearing=0, sigma_azimuth=0,
                                                 dropout_prob=0, outlier_prob=0))

    def sense_one(self, truth, observer, rng):
        return [(i, d + 0.3, b, a) for i, d, b, a in self.inner.sense(truth, rng).for_observer(observer)]


def test_agents_act_only_on_their_sensor():
    m = run_metrics(simulate(load_scenario("exp1"), sensor=Biased()))
    f = m["followers"][0]
    # the follower believes it is in the slot; in truth it sits 0.3 m short of it
    # (l_measured = l_true + 0.3 = l_d, so e_l = l_d - l_true = +0.3)
    assert f["final_e_l_m"] == pytest.approx(0.3, abs=0.02)


def test_a_blind_follower_never_moves():
    class Blind(PerObserverSensor):
        def sense_one(self, truth, observer, rng):
            return []

    r = simulate(load_scenario("exp1"), sensor=Blind())
    assert np.all(r.twists[:, 1:, 0] == 0.0) and np.all(r.status == 2)


def test_formation_switching():
    res = simulate(load_scenario("switching"))
    m = run_metrics(res)
    assert res.phase_starts == [0.0, 15.0, 30.0]
    k20 = int(round(15.5 / 0.1))
    # line abreast from 15 s: every follower beside its leader (90 deg left or 270 deg right)
    assert np.allclose(np.sort(np.degrees(res.desired[k20, :, 1])), [90, 90, 270])
    ticks = [int(round(t / 0.1)) for t in res.phase_starts]
    for j, f in enumerate(m["followers"]):
        assert len(f["phases"]) == 3
        for p, ph in enumerate(f["phases"]):
            leader = int(res.ids[res.leader_of[ticks[p], j]])
            # every follower holds its new slot after each switch; those that follow the
            # leader itself get into the 2 cm / 2 deg band within 15 s (R2, which leads R4
            # in the last phase, takes 14.9 s: its light heading term, weight_heading_near,
            # holds it half as far off its slot afterwards, docs/controller.md, "Teams")
            assert ph["last_half_rms_e_l_m"] < 0.08, (f["id"], p, ph)
            if leader == 1:
                assert ph["formed_time_s"] is not None and ph["formed_time_s"] < 15.0, (f["id"], p, ph)


# Starts drawn so that two followers cross each other's way to their slots (seeds 1, 5
# and 8 of this scenario happen not to cross: no contact either way).
@pytest.mark.parametrize("seed", [2, 3, 4])
def test_random_starts_collide_without_avoidance_and_not_with_it(seed):
    sc = load_scenario("diamond")
    off = run_metrics(simulate(sc, seed=seed, avoidance=False))
    on = run_metrics(simulate(sc, seed=seed, avoidance=True))
    assert off["team"]["collisions"] > 0
    assert on["team"]["collisions"] == 0 and on["team"]["min_distance_m"] > 0.5
    # the diamond forms (a robot that must cross the formation can be held up for a while)
    assert on["team"]["formed_time_s"] is not None and on["team"]["formed_time_s"] < 50.0


@pytest.mark.parametrize("ctrl", ["paper", "desai", "dwa"])
def test_every_controller_runs_and_follows(ctrl):
    m = run_metrics(simulate(load_scenario("exp1"), controller=ctrl))
    assert m["followers"][0]["last_half_rms_e_l_m"] < 0.02


def test_large_team_keeps_its_grid():
    sc = replace(load_scenario("large_team"), duration=12.0)
    res = simulate(sc)
    m = run_metrics(res)
    assert len(res.ids) == 100 and m["team"]["collisions"] == 0
    assert np.median(np.abs(res.errors[-1, :, 0])) < 0.05
