"""Velocity messages: sent only on change (the paper), latency, loss, newest wins."""

import numpy as np

from formation.sim.comms import CommsConfig, Network


def drive(cfg, twists_over_time, seed=0):
    net = Network(2, [(1, 0)], cfg, np.random.default_rng(seed))
    got = []
    for k, tw in enumerate(twists_over_time):
        t = 0.1 * k
        net.deliver(t)
        got.append(net.inbox[0].copy() if np.isfinite(net.inbox_stamp[0]) else None)
        net.offer(t, np.array([tw, [0.0, 0.0]]))
    return net, got


def test_on_change_sends_only_when_the_velocity_changes():
    tws = [[0.3, 0.0]] * 50 + [[0.305, 0.0]] * 10 + [[0.32, 0.0]] * 40
    net, got = drive(CommsConfig(heartbeat=0.0, latency=0.0, loss_prob=0.0), tws)
    assert net.sent[0] == 2            # first value, then the change beyond 1 cm/s
    assert net.sent[1] == 0            # robot 1 leads nobody
    assert got[-1].tolist() == [0.32, 0.0]
    periodic, _ = drive(CommsConfig(mode="periodic", latency=0.0, loss_prob=0.0), tws)
    assert periodic.sent[0] == len(tws)


def test_heartbeat_resends_a_stale_value():
    net, _ = drive(CommsConfig(heartbeat=2.0, latency=0.0, loss_prob=0.0), [[0.3, 0.0]] * 101)
    assert net.sent[0] == 1 + 5        # t = 0 and every 2 s up to 10 s


def test_latency_delays_delivery():
    tws = [[0.0, 0.0]] * 5 + [[0.2, 0.1]] * 10
    _, got = drive(CommsConfig(heartbeat=0.0, latency=0.25, loss_prob=0.0), tws)
    # sent at t = 0.5, arrives 0.75 -> seen at the tick of 0.8 (index 8)
    assert got[7].tolist() == [0.0, 0.0] and got[8].tolist() == [0.2, 0.1]


def test_losses_are_counted_and_an_old_message_never_overwrites_a_new_one():
    net, got = drive(CommsConfig(mode="periodic", latency=0.0, loss_prob=0.3, reliable=False),
                     [[0.01 * k, 0.0] for k in range(400)])
    assert 0.22 < net.lost / net.sent[0] < 0.38
    net.deliver(1e9)   # the last one is still in the air
    assert net.delivered + net.lost == net.sent[0]
    seen = [g[0] for g in got if g is not None]
    assert all(b >= a for a, b in zip(seen, seen[1:]))
    net = Network(2, [(1, 0)], CommsConfig(mode="periodic", latency=0.0, jitter=0.5, loss_prob=0.0,
                                           reliable=False),
                  np.random.default_rng(4))
    for k in range(100):
        net.deliver(0.1 * k)
        net.offer(0.1 * k, np.array([[0.01 * k, 0.0], [0, 0]]))
    net.deliver(100.0)
    assert net.inbox[0, 0] == 0.99


def test_reliable_repairs_every_loss_late_and_counts_the_repairs_apart():
    """DDS reliable (the robot's QoS): a lost sample arrives after the next heartbeat, a
    NACK and a resend, so nothing is lost and a change sent once is not missed."""
    cfg = CommsConfig(mode="periodic", latency=0.05, loss_prob=0.3, repair_s=0.1)
    tws = [[0.01 * k, 0.0] for k in range(400)]
    net, got = drive(cfg, tws, seed=3)
    net.deliver(1e9)
    assert net.lost == 0 and net.delivered == net.sent[0] == len(tws)
    # attempts after a lost first one are geometric: 0.3 / 0.7 repairs per message
    assert 0.3 < net.repaired / net.sent[0] < 0.56
    seen = [g[0] for g in got if g is not None]
    assert all(b >= a for a, b in zip(seen, seen[1:]))   # keep-last 1: newest wins

    # on change: one change, sent once; its first transmission is lost (seed picked so),
    # and it arrives after the repair, not at the 2 s heartbeat
    for seed in range(50):
        net, got = drive(CommsConfig(heartbeat=2.0, latency=0.05, loss_prob=0.5, repair_s=0.1),
                         [[0.3, 0.0]] * 5 + [[0.5, 0.0]] * 15, seed=seed)
        if net.repaired and net.sent[0] == 2:
            break
    arrived = next(k for k, g in enumerate(got) if g is not None and g[0] == 0.5)
    assert 0.5 + 0.15 <= 0.1 * arrived <= 0.5 + 0.1 * 15
    best_effort, got = drive(CommsConfig(heartbeat=0.0, latency=0.05, loss_prob=1.0), [[0.3, 0.0]] * 10)
    assert best_effort.lost == 1 and all(g is None for g in got)   # loss_prob 1: nothing gets through
