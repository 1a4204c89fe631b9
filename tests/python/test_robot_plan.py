"""Plans over Cyclone DDS on loopback (issue 23): formation-robot shares its plan
(formation_msgs/msg/Plan on rt/<ns>/formation/plan) next to its TwistStamped velocity, and a
follower feeds its leader's plan into the controller.

 - a scripted leader and a follower exchange plans; a Python reader sees them, they match
   the logs, and a robot that keeps to its plan sends far fewer plans than periods;
 - in a scripted turn a follower with its leader's plan turns before the leader's velocity
   shows the turn, one without it does not (the plan is really used);
 - a plan from a writer without the leader's claim is ignored; a plan whose stamp is out
   of the window is refused; bad values (NaN, steps 0, ...) are counted, never crash;
 - a plan outdated by a newer velocity, or not renewed within safety.velocity_stale_s, is
   dropped and the follower goes on with the velocity alone.

The followers see a still image of their leader at the slot (formation.render), so that
they control; tests that only count messages use a blank image.
"""
import math
import time
from dataclasses import dataclass, field

import pytest

from robot_helpers import (EXAMPLE_CONFIG_DIR, Robot, cyclone_config, dds_domain, leader_config,
                           read_log, wait_for, write_config)

cyclonedds = pytest.importorskip("cyclonedds")  # a declared test dependency (pyproject)
from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication  # noqa: E402
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.annotations import final  # noqa: E402
from cyclonedds.idl.types import float64, uint16  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

from ros2_types import Header_, Time_, Twist_, TwistStamped_, Vector3_  # noqa: E402
from dds_helpers import camera_on, close, participant  # noqa: E402,F401 (a fixture)

PERIOD = 0.05
STATE_QOS = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
                Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
LEASE = Policy.Liveliness.Automatic(duration(seconds=1))
CLAIM = Policy.Userdata(data=b"formation:ns=robot1")
PLAN_FIELDS = ("v", "omega", "accel", "alpha", "v_lo", "v_hi", "omega_lo", "omega_hi", "period",
               "steps", "hold")


@dataclass
@final
class Plan_(IdlStruct, typename="formation_msgs::msg::dds_::Plan_"):
    """formation_msgs/msg/Plan as apps/idl/RosMsgs.idl defines it."""
    header: Header_ = field(default_factory=Header_)
    v: float64 = 0.0
    omega: float64 = 0.0
    accel: float64 = 0.0
    alpha: float64 = 0.0
    v_lo: float64 = 0.0
    v_hi: float64 = 0.0
    omega_lo: float64 = 0.0
    omega_hi: float64 = 0.0
    period: float64 = 0.1
    steps: uint16 = 0
    hold: uint16 = 0


def stamp(t=None):
    t = time.time() if t is None else t
    return Time_(sec=int(t), nanosec=int((t - int(t)) * 1e9))


def constant_plan(v, omega=0.0, t=None, **over):
    p = Plan_(header=Header_(stamp=stamp(t), frame_id="robot1/base_link"), v=v, omega=omega,
              v_lo=v, v_hi=v, omega_lo=omega, omega_hi=omega, period=0.1, steps=10, hold=0)
    for k, val in over.items():
        setattr(p, k, val)
    return p


def velocity(v, omega=0.0):
    return TwistStamped_(header=Header_(stamp=stamp()),
                         twist=Twist_(linear=Vector3_(x=v), angular=Vector3_(z=omega)))


@pytest.fixture(scope="module")
def leader_image(tmp_path_factory):
    """The leader (robot 1) 0.8 m straight ahead, facing away: at the slot (0.8, 180 deg)."""
    render = pytest.importorskip("formation.render", reason="formation.render is not available")
    import cv2
    import formation_cpp as fc
    spec = fc.MarkSpec.from_json(str(EXAMPLE_CONFIG_DIR / "mark.json"))
    scene = render.Scene()
    scene.cam_x = scene.cam_y = scene.cam_yaw = 0.0
    scene.cam_z = spec.base_height_m + 0.5 * spec.height_m
    scene.noise = 1.0
    scene.robots.append(render.Robot(id=1, x=0.8, y=0.0, theta=0.0))
    img, truth = render.render(scene, spec)
    assert truth[0]["in_image"]
    path = tmp_path_factory.mktemp("leader_image") / "leader.png"
    cv2.imwrite(str(path), img)
    return path


def blank_image(tmp_path):
    import cv2
    import numpy as np
    path = tmp_path / "blank.png"
    cv2.imwrite(str(path), np.full((480, 640, 3), 128, np.uint8))
    return path


def camera(tmp_path, image):
    return camera_on(tmp_path, image)


def comm(xml, **over):
    return {"enabled": True, "domain": dds_domain(), "cyclone_config": str(xml),
            "threshold_v": 0.01, "threshold_omega": 0.02, "republish_interval_s": 1.0,
            "lifespan_s": 2.0, "liveliness_lease_s": 1.0, **over}


def follower(tmp_path, xml, image, rid=2, controller=None, safety=None, **communication):
    cfg = leader_config(tmp_path, communication=comm(xml, **communication),
                        log={"path": str(tmp_path / f"robot{rid}.jsonl"), "flush_interval_s": 0.1})
    cfg["robot"] = {"id": rid, "role": "follower", "period_s": PERIOD}
    del cfg["leader"]
    cfg["follower"] = {"leader_id": 1, "slot": {"l_m": 0.8, "phi_deg": 180},
                       "mark_spec": str(EXAMPLE_CONFIG_DIR / "mark.json")}
    cfg["cameras"] = [camera(tmp_path, image)]
    if controller:
        cfg["controller"] = controller
    if safety:
        cfg["safety"] = safety
    return Robot(write_config(tmp_path / f"robot{rid}.yaml", cfg), "--dry-run")


def scripted_leader(tmp_path, xml, script):
    cfg = leader_config(tmp_path, leader={"source": "script", "loop": True, "script": script},
                        communication=comm(xml),
                        log={"path": str(tmp_path / "robot1.jsonl"), "flush_interval_s": 0.1})
    return Robot(write_config(tmp_path / "robot1.yaml", cfg), "--dry-run")


def last(log):
    periods = read_log(log)[0] if log.exists() else []
    return periods[-1] if periods else None


def claimed_writers():
    """Velocity and plan writers on robot1's topics that carry the leader's claim (as a
    formation-robot writer does), in a participant of their own."""
    dp = DomainParticipant(dds_domain())
    qos = Qos(*STATE_QOS, LEASE, CLAIM)
    vel = DataWriter(dp, Topic(dp, "rt/robot1/formation/velocity", TwistStamped_), qos=qos)
    plan = DataWriter(dp, Topic(dp, "rt/robot1/formation/plan", Plan_), qos=qos)
    return dp, vel, plan


def take_all(reader, out):
    """Valid samples only (a writer that goes leaves an unregistration, an InvalidSample)."""
    out.extend(s for s in reader.take(N=100) if isinstance(s, Plan_))


def same_plan(msg, logged):
    """A DDS sample and a logged plan (the log prints 6 significant digits)."""
    return all(math.isclose(getattr(msg, k), logged[k], rel_tol=1e-5, abs_tol=1e-9)
               for k in PLAN_FIELDS)


TURN = [{"v": 0.2, "omega": 0.0, "duration_s": 2.0}, {"v": 0.2, "omega": 0.6, "duration_s": 2.0}]


def test_leader_and_follower_exchange_plans(tmp_path, participant, leader_image):
    dp, xml = participant
    readers = {ns: DataReader(dp, Topic(dp, f"rt/{ns}/formation/plan", Plan_), qos=STATE_QOS)
               for ns in ("robot1", "robot2")}
    got = {ns: [] for ns in readers}
    flog, llog = tmp_path / "robot2.jsonl", tmp_path / "robot1.jsonl"
    with scripted_leader(tmp_path, xml, TURN) as lead, \
            follower(tmp_path, xml, leader_image) as fol:
        ok = wait_for(lambda: [take_all(r, got[ns]) for ns, r in readers.items()] and
                      last(flog) is not None and last(flog)["t"] >= 6.0, 25.0)
        assert ok, (fol.stderr, lead.stderr)
        pubs = [p for p in BuiltinDataReader(dp, BuiltinTopicDcpsPublication).take(N=50)
                if p.topic_name == "rt/robot1/formation/plan"]
        assert fol.stop() == 0, fol.stderr
        assert lead.stop() == 0, lead.stderr
    for ns, r in readers.items():
        take_all(r, got[ns])
    lp, _ = read_log(llog)
    fp, _ = read_log(flog)
    # The leader's writer: the state QoS, its claim, the ROS 2 type name.
    assert pubs and pubs[0].type_name == "formation_msgs::msg::dds_::Plan_"
    q = pubs[0].qos
    assert q[Policy.Durability] == Policy.Durability.TransientLocal
    assert q[Policy.Liveliness] == LEASE and q[Policy.Userdata] == CLAIM
    # Every leader plan seen on DDS is one the leader logged as sent, and valid.
    sent = [p["plan_out"] for p in lp if p.get("plan_out", {}).get("sent")]
    assert len(sent) == lp[-1]["dds"]["n_plans_published"]
    assert len(got["robot1"]) >= 4, len(got["robot1"])
    for m in got["robot1"]:
        assert m.header.frame_id == "robot1/base_link" and m.header.stamp.sec > 1_600_000_000
        assert m.steps == 10 and 0 <= m.hold < m.steps and m.period == PERIOD
        assert m.v_lo <= m.v <= m.v_hi and m.omega_lo <= m.omega_hi
        assert any(same_plan(m, s) for s in sent), m
    # A leader that keeps to its script sends few plans: at the turns, and a heartbeat.
    assert len(sent) < len(lp) / 5, (len(sent), len(lp))
    # One announced the turn before it began: the hold counts the periods until it starts.
    assert any(m.alpha > 1.0 and m.hold >= 1 and m.omega == 0.0 for m in got["robot1"])
    # The follower took them and used them, once following.
    ok_periods = [p for p in fp if p["mode"] == "ok"]
    assert len(ok_periods) > 60, [p["mode"] for p in fp][::10]
    used = [p for p in ok_periods if p["plan_in"]["used"]]
    assert len(used) >= 0.9 * len(ok_periods), (len(used), len(ok_periods))
    assert fp[-1]["dds"]["n_plans_received"] >= 4 and fp[-1]["dds"]["n_plans_rejected"] == 0
    assert all(0.0 <= p["plan_in"]["lag"] < 1.5 for p in used)
    # The follower shares its own plan, on change: fewer than its periods.
    fsent = [p["plan_out"] for p in fp if p.get("plan_out", {}).get("sent")]
    assert got["robot2"] and all(any(same_plan(m, s) for s in fsent) for m in got["robot2"])
    assert len(fsent) < 0.6 * len(fp), (len(fsent), len(fp))
    # controller.leads auto: a reader (this test's) is matched on its writers, so it leads.
    assert fp[-1]["leads"] is True


def test_a_followers_command_uses_its_leaders_plan(tmp_path, participant, leader_image):
    """Robots 2 and 3 follow the same leader from the same view; only robot 2 shares
    plans. Before the leader's velocity shows the turn, robot 2 already turns."""
    dp, xml = participant
    with scripted_leader(tmp_path, xml, TURN) as lead, \
            follower(tmp_path, xml, leader_image, rid=2, controller={"leads": "false"}) as f2, \
            follower(tmp_path, xml, leader_image, rid=3, controller={"leads": "false"},
                     share_plan=False) as f3:
        ok = wait_for(lambda: all(last(tmp_path / f"robot{r}.jsonl") is not None and
                                  last(tmp_path / f"robot{r}.jsonl")["t"] >= 7.0
                                  for r in (2, 3)), 25.0)
        assert ok, (f2.stderr, f3.stderr, lead.stderr)
        for r in (f2, f3, lead):
            assert r.stop() == 0, r.stderr
    logs = {r: read_log(tmp_path / f"robot{r}.jsonl")[0] for r in (2, 3)}

    def before_turns(periods):
        """Following, the leader's velocity still straight, its turn less than 0.6 s away."""
        periods = [p for p in periods if p["leader"]["omega"] is not None]
        turns = [p["t"] for p in periods if p["leader"]["omega"] > 0.05]
        return [p for p in periods if p["mode"] == "ok" and p["leader"]["omega"] == 0.0 and
                any(0.0 < t - p["t"] < 0.6 for t in turns)]

    with_plan, without = before_turns(logs[2]), before_turns(logs[3])
    assert with_plan and without
    assert "plan_in" not in logs[3][-1] and logs[3][-1]["dds"]["n_plans_received"] == 0
    # Without the plan, a still leader at the slot: no turn until the velocity shows one.
    assert max(abs(p["cmd"]["omega"]) for p in without) < 0.02
    # With it: the turn is announced 10 periods ahead, and the follower moves first.
    early = [p for p in with_plan if abs(p["cmd"]["omega"]) > 0.05]
    assert early, max(abs(p["cmd"]["omega"]) for p in with_plan)
    assert all(p["plan_in"]["used"] and p["plan_in"]["alpha"] != 0.0 for p in early)


def test_plan_from_a_foreign_writer_is_ignored(tmp_path, participant):
    dp, xml = participant
    log = tmp_path / "robot2.jsonl"
    fake = DataWriter(dp, Topic(dp, "rt/robot1/formation/plan", Plan_),
                      qos=Qos(*STATE_QOS, LEASE))  # no claim in user_data
    with follower(tmp_path, xml, blank_image(tmp_path)) as robot:
        assert wait_for(lambda: last(log) is not None, 15.0), robot.stderr
        assert wait_for(lambda: fake.write(constant_plan(0.45, 0.9)) or
                        last(log)["dds"]["n_foreign"] >= 5, 10.0), last(log)
        p = last(log)
        # The leader's own writer is taken (so the refusal above is not for another reason).
        cdp, _, claimed = claimed_writers()
        assert wait_for(lambda: claimed.write(constant_plan(0.2)) or
                        last(log)["plan_in"]["used"], 10.0), last(log)
        close(cdp)
        assert robot.stop() == 0, robot.stderr
    periods, _ = read_log(log)
    assert p["dds"]["n_plans_received"] == 0 and p["dds"]["n_foreign"] >= 5
    assert all(q["plan_in"].get("v") != 0.45 for q in periods)
    assert periods[-1]["dds"]["n_plans_received"] >= 1


def test_plan_stamp_outside_the_window_is_refused(tmp_path, participant):
    dp, xml = participant
    log = tmp_path / "robot2.jsonl"
    cdp, _, plan = claimed_writers()
    with follower(tmp_path, xml, blank_image(tmp_path), max_stamp_skew_s=0.5) as robot:
        assert wait_for(lambda: last(log) is not None, 15.0), robot.stderr
        now = time.time()
        bad = [0.0, 2**31 - 1, now - 3600, now + 30]  # never set, end of time, old, future
        assert wait_for(lambda: plan.write(constant_plan(0.2, t=bad[0])) or
                        last(log)["dds"]["n_stamp_rejected"] >= 1, 10.0), last(log)
        for t in bad[1:]:
            plan.write(constant_plan(0.2, t=t))
            time.sleep(0.15)
        assert wait_for(lambda: last(log)["dds"]["n_stamp_rejected"] >= len(bad), 5.0), last(log)
        p = last(log)
        good_at = time.time()
        assert wait_for(lambda: plan.write(constant_plan(0.25)) or
                        last(log)["plan_in"]["used"], 5.0), last(log)
        # A replay of an older (but in-window) plan after a newer one: refused too.
        n = last(log)["dds"]["n_stamp_rejected"]
        plan.write(constant_plan(0.1, t=good_at - 0.5))
        assert wait_for(lambda: last(log)["dds"]["n_stamp_rejected"] == n + 1, 5.0), last(log)
        assert robot.stop() == 0, robot.stderr
    close(cdp)
    periods, _ = read_log(log)
    assert p["dds"]["n_plans_received"] == 0 and not p["plan_in"]["used"]
    assert all(q["plan_in"].get("v") in (None, 0.25) for q in periods)


def test_bad_plan_values_are_rejected_and_counted(tmp_path, participant):
    dp, xml = participant
    log = tmp_path / "robot2.jsonl"
    cdp, _, plan = claimed_writers()
    bad = [dict(v=math.nan), dict(alpha=math.inf), dict(steps=0), dict(hold=10),
           dict(period=0.0), dict(period=math.nan), dict(v_lo=0.3),  # v_lo > v_hi
           dict(v=50.0, v_hi=50.0), dict(omega_lo=-1e300)]  # beyond max_incoming_*
    with follower(tmp_path, xml, blank_image(tmp_path)) as robot:
        assert wait_for(lambda: last(log) is not None, 15.0), robot.stderr
        for over in bad:
            plan.write(constant_plan(**{"v": 0.2, **over}))
            time.sleep(0.06)
        assert wait_for(lambda: last(log)["dds"]["n_plans_rejected"] >= len(bad), 10.0), last(log)
        p = last(log)
        assert robot.alive()
        assert wait_for(lambda: plan.write(constant_plan(0.2)) or
                        last(log)["plan_in"]["used"], 5.0), last(log)
        assert robot.stop() == 0, robot.stderr
    close(cdp)
    assert p["dds"]["n_plans_rejected"] == len(bad) and p["dds"]["n_plans_received"] == 0
    assert p["dds"]["plan_reject"] in ("non_finite", "bad_steps", "bad_period", "bad_bounds",
                                       "out_of_range")
    assert not p["plan_in"]["used"]


def test_outdated_or_stale_plan_falls_back_to_velocity(tmp_path, participant, leader_image):
    """A newer velocity that departs from the plan drops it (the leader changed course and
    its new plan has not come); a plan not renewed within safety.velocity_stale_s is
    dropped too. The follower goes on following with the velocity alone."""
    dp, xml = participant
    log = tmp_path / "robot2.jsonl"
    cdp, vel, plan = claimed_writers()
    stale_s = 1.0
    with follower(tmp_path, xml, leader_image, republish_interval_s=0.5, lifespan_s=1.0,
                  safety={"velocity_stale_s": stale_s, "leader_lost_timeout_s": 0.5}) as robot:
        assert wait_for(lambda: last(log) is not None, 15.0), robot.stderr

        def used_with(v):
            vel.write(velocity(v))
            p = last(log)
            return p["mode"] == "ok" and p["plan_in"]["used"] and p["plan_in"]["v"] == v

        # 1. Velocity and plan agree: used.
        assert wait_for(lambda: plan.write(constant_plan(0.2)) or used_with(0.2), 10.0), last(log)
        # 2. The velocity changes, the plan does not: outdated, dropped; still following.
        assert wait_for(lambda: vel.write(velocity(0.1)) or
                        last(log)["plan_in"]["state"] == "superseded", 5.0), last(log)
        p_outdated = last(log)
        # 3. A plan for the new velocity: used again.
        assert wait_for(lambda: plan.write(constant_plan(0.1)) or used_with(0.1), 5.0), last(log)
        # 4. No more plans, the velocity goes on: after the staleness, velocity only.
        t0 = time.monotonic()
        assert wait_for(lambda: vel.write(velocity(0.1)) or time.sleep(0.1) or
                        last(log)["plan_in"]["state"] == "stale", 5.0), last(log)
        dropped_after = time.monotonic() - t0
        for _ in range(5):
            vel.write(velocity(0.1))
            time.sleep(0.1)
        p_stale = last(log)
        assert robot.stop() == 0, robot.stderr
    close(cdp)
    for p in (p_outdated, p_stale):
        assert p["mode"] == "ok" and not p["plan_in"]["used"] and "lag" not in p["plan_in"]
        assert p["control"]["status"] == "ok" and p["leader"]["v"] == 0.1
    assert p_outdated["dds"]["n_plans_superseded"] >= 1
    assert stale_s - 0.3 < dropped_after < stale_s + 1.0, dropped_after
