"""Cyclone DDS on loopback: a Python `cyclonedds` peer with the ROS 2 type names reads the
leader's velocity topic (QoS: reliable, transient-local, keep-last 1, liveliness,
lifespan; written only on change) and drives a leader through cmd_vel, including
non-finite and out-of-range samples that must be dropped and counted."""
import math
import os
import time

import pytest

from robot_helpers import (Robot, cyclone_config, dds_domain, leader_config, read_log, wait_for,
                           write_config)

cyclonedds = pytest.importorskip("cyclonedds")  # a declared test dependency (pyproject)
from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication  # noqa: E402
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

from ros2_types import Twist_, TwistStamped_, Vector3_  # noqa: E402
from dds_helpers import blank_camera, close, participant  # noqa: E402,F401 (a fixture)

VELOCITY_QOS = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
                   Policy.Durability.TransientLocal, Policy.History.KeepLast(1))


def dds_leader(tmp_path, xml, **over):
    return leader_config(tmp_path, communication={
        "enabled": True, "domain": dds_domain(), "cyclone_config": str(xml),
        "threshold_v": 0.01, "threshold_omega": 0.02, "republish_interval_s": 1.0,
        "lifespan_s": 2.0, "liveliness_lease_s": 1.0}, **over)


def take_all(reader, out):
    for s in reader.take(N=100):
        out.append((time.monotonic(), s))


def test_velocity_topic_with_ros2_types_and_qos(tmp_path, participant):
    dp, xml = participant
    cfg = write_config(tmp_path / "leader.yaml", dds_leader(tmp_path, xml))
    topic = Topic(dp, "rt/robot1/formation/velocity", TwistStamped_)
    with Robot(cfg, "--dry-run") as robot:
        reader = DataReader(dp, topic, qos=VELOCITY_QOS)
        got = []
        ok = wait_for(lambda: take_all(reader, got) or any(
            abs(s.twist.linear.x - 0.3) < 1e-9 for _, s in got), 15.0)
        assert ok, robot.stderr
        steady_at = time.monotonic()
        # Hold at steady state for ~2.5 s: an unchanged velocity is only republished every
        # communication.republish_interval_s (1 s), not every period (0.05 s).
        wait_for(lambda: take_all(reader, got) and False, 2.5)
        # A late joiner gets the last sample at once (transient-local, keep-last 1, within
        # the lifespan).
        late = DataReader(dp, topic, qos=VELOCITY_QOS)
        late_got = []
        assert wait_for(lambda: take_all(late, late_got) or late_got, 5.0)
        # The writer's QoS as seen in discovery.
        pubs = [p for p in BuiltinDataReader(dp, BuiltinTopicDcpsPublication).take(N=50)
                if p.topic_name == "rt/robot1/formation/velocity"]
        rc = robot.stop()
    assert rc == 0, robot.stderr
    steady = [s for t, s in got if t > steady_at + 0.2]
    assert 1 <= len(steady) <= 4, len(steady)  # ~2 republishes in 2.5 s, not 50
    assert all(abs(s.twist.linear.x - 0.3) < 1e-9 for s in steady)
    assert abs(late_got[-1][1].twist.linear.x - 0.3) < 1e-9
    s = got[-1][1]
    assert s.header.frame_id == "robot1/base_link"
    assert s.header.stamp.sec > 1_600_000_000  # wall-clock stamp, as ROS 2 expects
    assert abs(s.twist.angular.z - 0.2) < 1e-9 and s.twist.linear.y == 0.0
    assert pubs, "the velocity writer was not discovered"
    q = pubs[0].qos
    assert isinstance(q[Policy.Reliability], Policy.Reliability.Reliable)
    assert q[Policy.Durability] == Policy.Durability.TransientLocal
    assert q[Policy.History] == Policy.History.KeepLast(1)
    assert q[Policy.Liveliness] == Policy.Liveliness.Automatic(duration(seconds=1))
    assert q[Policy.Lifespan] == Policy.Lifespan(duration(seconds=2))
    assert pubs[0].type_name == "geometry_msgs::msg::dds_::TwistStamped_"
    periods, _ = read_log(tmp_path / "robot.jsonl")
    n_pub = periods[-1]["dds"]["n_published"]
    assert n_pub < len(periods) / 2, (n_pub, len(periods))


def test_cmd_vel_drives_a_leader_and_bad_samples_are_dropped(tmp_path, participant):
    dp, xml = participant
    cfg = write_config(tmp_path / "leader.yaml", dds_leader(
        tmp_path, xml, leader={"source": "cmd_vel"}, safety={"cmd_vel_timeout_s": 0.3}))
    cmd_topic = Topic(dp, "rt/robot1/cmd_vel", Twist_)
    # A ROS 2 teleop publishes reliable, volatile: the robot's best-effort reader matches.
    writer = DataWriter(dp, cmd_topic, qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)),
                                                Policy.History.KeepLast(10)))
    vel_reader = DataReader(dp, Topic(dp, "rt/robot1/formation/velocity", TwistStamped_),
                            qos=VELOCITY_QOS)
    log = tmp_path / "robot.jsonl"

    def send(v, w):
        writer.write(Twist_(linear=Vector3_(x=v), angular=Vector3_(z=w)))

    def last_cmd():
        if not log.exists():
            return None
        periods, _ = read_log(log)
        return periods[-1] if periods else None

    with Robot(cfg, "--dry-run") as robot:
        seen = []
        end = time.monotonic() + 15.0
        while time.monotonic() < end:
            send(0.2, -0.1)
            seen.extend(vel_reader.take(N=10))
            p = last_cmd()
            if p and abs(p["cmd"]["v"] - 0.2) < 1e-9:
                break
            time.sleep(0.05)
        assert abs(last_cmd()["cmd"]["v"] - 0.2) < 1e-9, robot.stderr
        # Garbage: non-finite and beyond the physical limits, in one burst (all within one
        # period), then a good one; none of the bad values may reach the command.
        bad = [(math.nan, 0.0), (math.inf, 0.0), (0.1, math.nan), (100.0, 0.0), (0.1, -50.0)]
        for v, w in bad:
            send(v, w)
        send(0.2, -0.1)
        for _ in range(5):
            time.sleep(0.06)
            send(0.2, -0.1)
            seen.extend(vel_reader.take(N=10))
        assert wait_for(lambda: last_cmd()["dds"]["n_dropped"] >= len(bad), 5.0)
        # Then silence: cmd_vel times out and the leader ramps to a stop.
        assert wait_for(lambda: last_cmd()["cmd"]["v"] == 0.0, 10.0)
        rc = robot.stop()
    assert rc == 0, robot.stderr
    periods, events = read_log(log)
    assert periods[-1]["dds"]["n_dropped"] == len(bad)
    for p in periods:
        assert all(math.isfinite(p["cmd"][k]) for k in ("v", "omega"))
        assert p["cmd"]["v"] <= 0.5 and abs(p["cmd"]["omega"]) <= 1.0
    # The ramp down after the timeout respects a_max (0.5 m/s^2 at 0.05 s).
    v = [p["cmd"]["v"] for p in periods]
    assert max(abs(b - a) for a, b in zip(v, v[1:])) <= 0.5 * 0.05 + 1e-5
    assert any(e["event"] == "mode" and "cmd_vel_timeout" in e["detail"].split(" -> ")[1]
               for e in events[2:])
    # What the robot did is on its velocity topic too.
    assert any(abs(s.twist.linear.x - 0.2) < 1e-9 for s in seen)


# --- Writer identity, stamps and liveliness per writer (issue 22) ---

def test_a_second_cmd_vel_writer_cannot_override_the_operator(tmp_path, participant):
    """The first cmd_vel writer is the operator until it goes: a second writer's samples
    (here at v_max and omega_max) are refused, also while the operator commands a stop.
    Once the operator has gone, the other writer may take the seat."""
    dp, xml = participant
    cfg = write_config(tmp_path / "leader.yaml", dds_leader(
        tmp_path, xml, leader={"source": "cmd_vel"}, safety={"cmd_vel_timeout_s": 0.5}))
    qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10))
    op_dp = DomainParticipant(dds_domain())
    operator = DataWriter(op_dp, Topic(op_dp, "rt/robot1/cmd_vel", Twist_), qos=qos)
    intruder = DataWriter(dp, Topic(dp, "rt/robot1/cmd_vel", Twist_), qos=qos)
    log = tmp_path / "robot.jsonl"

    def last():
        periods = read_log(log)[0] if log.exists() else []
        return periods[-1] if periods else None

    def send(w, v, omega):
        w.write(Twist_(linear=Vector3_(x=v), angular=Vector3_(z=omega)))

    with Robot(cfg, "--dry-run") as robot:
        assert wait_for(lambda: send(operator, 0.2, 0.0) or (
            last() and abs(last()["cmd"]["v"] - 0.2) < 1e-9), 15.0), robot.stderr
        # The operator stops; the intruder keeps asking for full speed.
        for _ in range(40):
            send(operator, 0.0, 0.0)
            send(intruder, 0.5, 1.0)
            time.sleep(0.05)
        p = last()
        n_before = read_log(log)[0][-1]["k"]
        # The operator goes (its last samples may still be waiting): the seat is free.
        send(operator, 0.0, 0.0)
        close(op_dp)
        assert wait_for(lambda: send(intruder, 0.3, 0.0) or (
            abs(last()["cmd"]["v"] - 0.3) < 1e-9), 10.0), last()
        rc = robot.stop()
    assert rc == 0, robot.stderr
    periods, _ = read_log(log)
    held = [q for q in periods if q["k"] <= n_before]
    assert p["cmd"]["v"] == 0.0 and p["cmd"]["omega"] == 0.0, p["cmd"]
    assert max(q["cmd"]["v"] for q in held) <= 0.2 + 1e-9
    assert max(abs(q["cmd"]["omega"]) for q in held) < 1e-9
    assert p["dds"]["n_foreign"] >= 30, p["dds"]
    assert periods[-1]["dds"]["n_liveliness_lost"] >= 1  # the operator's seat was freed


def follower_cfg(tmp_path, xml, **comm):
    from robot_helpers import EXAMPLE_CONFIG_DIR
    cfg = leader_config(tmp_path, communication={
        "enabled": True, "domain": dds_domain(), "cyclone_config": str(xml),
        "liveliness_lease_s": 1.0, **comm}, log={"path": str(tmp_path / "follower.jsonl"),
                                                 "flush_interval_s": 0.2})
    cfg["robot"] = {"id": 2, "role": "follower", "period_s": 0.05}
    del cfg["leader"]
    cfg["follower"] = {"leader_id": 1, "slot": {"l_m": 0.8, "phi_deg": 180},
                       "mark_spec": str(EXAMPLE_CONFIG_DIR / "mark.json")}
    cfg["cameras"] = [blank_camera(tmp_path)]
    return write_config(tmp_path / "follower.yaml", cfg)


def stamped(v, sec, nanosec=0):
    from ros2_types import Header_, Time_
    return TwistStamped_(header=Header_(stamp=Time_(sec=sec, nanosec=nanosec)),
                         twist=Twist_(linear=Vector3_(x=v)))


def test_follower_takes_the_leaders_writer_only_and_checks_stamps(tmp_path, participant):
    """A writer on the leader's topic without the leader's claim is refused (a fake leader
    velocity is not followed), the leader's stamps must be within the window (sec 0 and
    2^31-1 are refused), and when the leader's process is killed another writer on the
    topic does not keep it alive: liveliness_lost within about the lease (1 s)."""
    dp, xml = participant
    log = tmp_path / "follower.jsonl"
    topic = Topic(dp, "rt/robot1/formation/velocity", TwistStamped_)
    lease = Policy.Liveliness.Automatic(duration(seconds=1))
    fake = DataWriter(dp, topic, qos=Qos(*VELOCITY_QOS, lease))  # no claim in user_data
    claim_dp = DomainParticipant(dds_domain())
    claimed = DataWriter(claim_dp, Topic(claim_dp, "rt/robot1/formation/velocity", TwistStamped_),
                         qos=Qos(*VELOCITY_QOS, lease,
                                 Policy.Userdata(data=b"formation:ns=robot1")))

    def last():
        periods = read_log(log)[0] if log.exists() else []
        return periods[-1] if periods else None

    with Robot(follower_cfg(tmp_path, xml), "--dry-run") as robot:
        assert wait_for(lambda: last() is not None, 15.0), robot.stderr
        now = int(time.time())
        # The fake first: refused, however fresh its stamp.
        wait_for(lambda: fake.write(stamped(0.45, now)) or (
            last()["dds"].get("n_foreign", 0) >= 3), 10.0)
        assert last()["leader"]["v"] != 0.45, last()["leader"]
        assert last()["dds"]["n_foreign"] >= 3, last()["dds"]
        # A writer with the leader's claim: bad stamps refused, a good one taken.
        for sec in (0, 2**31 - 1, now - 3600):
            claimed.write(stamped(0.3, sec))
            time.sleep(0.15)
        assert wait_for(lambda: last()["dds"]["n_stamp_rejected"] >= 3, 5.0), last()["dds"]
        assert last()["dds"]["n_received"] == 0
        assert wait_for(lambda: claimed.write(stamped(0.3, int(time.time()))) or (
            last()["leader"]["v"] == 0.3), 5.0), last()
        # That writer goes: the seat is free, and the leader robot takes it.
        close(claim_dp)
        assert wait_for(lambda: not last()["leader"]["alive"], 5.0), last()
        with Robot(write_config(tmp_path / "leader.yaml", leader_config(
                tmp_path, leader={"source": "script", "loop": True,
                                  "script": [{"v": 0.2, "omega": 0.0, "duration_s": 100.0}]},
                communication={"enabled": True, "domain": dds_domain(),
                               "cyclone_config": str(xml), "liveliness_lease_s": 1.0},
                log={"path": str(tmp_path / "leader.jsonl")})), "--dry-run") as leader:
            assert wait_for(lambda: fake.write(stamped(0.45, int(time.time()))) or (
                last()["leader"]["v"] == 0.2 and last()["leader"]["alive"]), 15.0), (
                last(), leader.stderr)
            # Killed: no goodbye; the fake keeps writing.
            leader.proc.kill()
            leader.proc.wait()
            t0 = time.monotonic()
            assert wait_for(lambda: fake.write(stamped(0.45, int(time.time()))) or (
                not last()["leader"]["alive"]), 6.0), last()
            lost_after = time.monotonic() - t0
            time.sleep(0.5)
            fake.write(stamped(0.45, int(time.time())))
            p = last()
        rc = robot.stop()
    assert rc == 0, robot.stderr
    periods, _ = read_log(log)
    assert all(q["leader"]["v"] != 0.45 for q in periods)  # never followed the fake
    assert not p["leader"]["alive"] and p["mode"] != "ok"
    assert p["dds"]["n_liveliness_lost"] >= 2
    assert lost_after < 4.0, lost_after


def test_a_fast_foreign_writer_cannot_starve_the_leaders_samples(tmp_path, participant):
    """A foreign writer on the leader's topic that writes far faster than the leader (as
    fast as Python can, against one leader sample per 0.3 s) must not push the leader's
    samples out of the follower's one-sample history: its samples are dropped before they
    enter it (a topic filter), and are still counted. Before, most leader samples were
    lost (5 of 14 received) and a slower leader went velocity_stale (bench/soak.py)."""
    dp, xml = participant
    log = tmp_path / "follower.jsonl"
    lease = Policy.Liveliness.Automatic(duration(seconds=1))
    fake = DataWriter(dp, Topic(dp, "rt/robot1/formation/velocity", TwistStamped_),
                      qos=Qos(*VELOCITY_QOS, lease))
    claim_dp = DomainParticipant(dds_domain())
    leader = DataWriter(claim_dp, Topic(claim_dp, "rt/robot1/formation/velocity", TwistStamped_),
                        qos=Qos(*VELOCITY_QOS, lease, Policy.Userdata(data=b"formation:ns=robot1")))

    def last():
        periods = read_log(log)[0] if log.exists() else []
        return periods[-1] if periods else None

    try:
        with Robot(follower_cfg(tmp_path, xml), "--dry-run") as robot:
            assert wait_for(lambda: last() is not None, 15.0), robot.stderr
            assert wait_for(lambda: leader.write(stamped(0.3, int(time.time()))) or (
                last()["leader"]["v"] == 0.3), 5.0), last()
            time.sleep(0.3)
            before = last()["dds"]["n_received"]
            writes, t_end, next_leader = 0, time.monotonic() + 4.0, 0.0
            while time.monotonic() < t_end:
                if time.monotonic() >= next_leader:
                    t = time.time()
                    leader.write(stamped(0.3 + 0.001 * writes, int(t), int(1e9 * (t % 1))))
                    writes += 1
                    next_leader = time.monotonic() + 0.3
                fake.write(stamped(0.45, int(time.time())))
            time.sleep(0.5)
            p = last()
            rc = robot.stop()
        assert rc == 0, robot.stderr
    finally:
        close(claim_dp)
    got = p["dds"]["n_received"] - before
    assert got >= writes - 1, (got, writes, p["dds"])   # every leader sample got through
    assert p["dds"]["n_foreign"] >= 1000, p["dds"]      # and the flood was counted
    periods, _ = read_log(log)
    assert all(q["leader"]["v"] != 0.45 for q in periods)
