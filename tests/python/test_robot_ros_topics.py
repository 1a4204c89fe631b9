"""The ROS 2 topics of formation-robot besides its velocity (issue 26), checked on the wire:
a Python `cyclonedds` participant captures the raw CDR of every topic from the running
binary, and `rosbags` (its ROS 2 Humble and Jazzy typestores, formation_msgs registered
from python/formation/msg) decodes it, so the bytes are checked by a decoder that is not
the robot's. The values are compared with the robot's JSON log.

 - a follower that sees its leader: formation/command, odom, formation/leader_pose,
   formation/detection, formation/error, formation/state and /tf_static (read by a reader
   that joins late: transient-local);
 - communication.publish leaves topics out; cmd_vel_type twist_stamped: a leader in
   cmd_vel mode drives with geometry_msgs/msg/TwistStamped commands.
"""
import math
import time

import pytest

from robot_helpers import (EXAMPLE_CONFIG_DIR, Robot, dds_domain, leader_config, read_log,
                           wait_for, write_config)

cyclonedds = pytest.importorskip("cyclonedds")  # a declared test dependency (pyproject)
pytest.importorskip("rosbags")
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

from dds_helpers import camera_on, close, participant  # noqa: E402,F401 (a fixture)
from ros2_types import Header_, Time_, Twist_, TwistStamped_, Vector3_  # noqa: E402
from ros2_wire import STORES, raw_type, typestore  # noqa: E402

PERIOD = 0.05
STREAM = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
             Policy.Durability.Volatile, Policy.History.KeepLast(64))
LATCHED = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
              Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
TOPICS = {  # topic (after rt/robot2) -> ROS 2 type
    "/formation/command": "geometry_msgs/msg/TwistStamped",
    "/odom": "nav_msgs/msg/Odometry",
    "/formation/leader_pose": "geometry_msgs/msg/PoseStamped",
    "/formation/detection": "formation_msgs/msg/Detection",
    "/formation/error": "formation_msgs/msg/FormationError",
    "/formation/state": "formation_msgs/msg/SafetyState",
}


@pytest.fixture(scope="module")
def leader_image(tmp_path_factory):
    """The leader (robot 1) 0.9 m ahead, a little to the left, facing away."""
    render = pytest.importorskip("formation.render", reason="formation.render is not available")
    import cv2
    import formation_cpp as fc
    spec = fc.MarkSpec.from_json(str(EXAMPLE_CONFIG_DIR / "mark.json"))
    scene = render.Scene()
    scene.cam_x = scene.cam_y = scene.cam_yaw = 0.0
    scene.cam_z = spec.base_height_m + 0.5 * spec.height_m
    scene.noise = 1.0
    scene.robots.append(render.Robot(id=1, x=0.9, y=0.1, theta=0.1))
    img, truth = render.render(scene, spec)
    assert truth[0]["in_image"]
    path = tmp_path_factory.mktemp("leader_image") / "leader.png"
    cv2.imwrite(str(path), img)
    return path


def comm(xml, **over):
    return {"enabled": True, "domain": dds_domain(), "cyclone_config": str(xml),
            "republish_interval_s": 0.5, "lifespan_s": 2.0, **over}


def follower_cfg(tmp_path, xml, image, **communication):
    cfg = leader_config(tmp_path, communication=comm(xml, **communication),
                        log={"path": str(tmp_path / "robot2.jsonl"), "flush_interval_s": 0.1})
    cfg["robot"] = {"id": 2, "role": "follower", "period_s": PERIOD}
    del cfg["leader"]
    cfg["follower"] = {"leader_id": 1, "slot": {"l_m": 0.8, "phi_deg": 180},
                       "mark_spec": str(EXAMPLE_CONFIG_DIR / "mark.json")}
    cfg["safety"] = {"require_leader_velocity": False}
    cam = camera_on(tmp_path, image, x_m=0.12)
    cam["mount"]["y_m"] = -0.03
    cam["mount"]["yaw_deg"] = 5.0
    cfg["cameras"] = [cam]
    return cfg


def raw_reader(dp, topic, ros_type, qos=STREAM):
    return DataReader(dp, Topic(dp, "rt" + topic, raw_type(ros_type)), qos=qos)


def decode_all(raw, ros_type):
    """Every sample decoded by both typestores; they must agree."""
    out = []
    for data in raw:
        # CDR_LE; the options' last 2 bits count the padding bytes Cyclone (and so
        # rmw_cyclonedds) appends to reach a multiple of 4.
        assert data[:3] == b"\x00\x01\x00" and data[3] < 4, data[:4]
        msgs = [typestore(s).deserialize_cdr(data, ros_type) for s in STORES]
        assert repr(msgs[0]).replace("__msgtype__", "") == repr(msgs[1]).replace("__msgtype__", "")
        out.append(msgs[1])
    return out


def yaw(q):
    return 2.0 * math.atan2(q.z, q.w)


def close_to(a, b, tol=1e-5):
    return math.isclose(a, b, rel_tol=tol, abs_tol=tol)


def test_follower_topics_decode_as_ros2_messages(tmp_path, participant, leader_image):
    dp, xml = participant
    readers = {t: raw_reader(dp, "/robot2" + t, ty) for t, ty in TOPICS.items()}
    got = {t: [] for t in TOPICS}
    with Robot(write_config(tmp_path / "robot2.yaml", follower_cfg(tmp_path, xml, leader_image)),
               "--dry-run") as robot:
        def enough():
            for t, r in readers.items():
                got[t].extend(x for x in r.take(N=64) if isinstance(x, bytes))
            return all(len(got[t]) >= 3 for t in TOPICS)
        assert wait_for(enough, 20.0), ({t: len(v) for t, v in got.items()}, robot.proc.poll())
        # A late joiner on /tf_static still gets the mounts: transient-local.
        tf = raw_reader(dp, "/tf_static", "tf2_msgs/msg/TFMessage", LATCHED)
        tf_raw = []
        assert wait_for(lambda: tf_raw.extend(x for x in tf.take(N=4) if isinstance(x, bytes))
                        or tf_raw, 10.0)
        assert robot.stop() == 0
    periods, events = read_log(tmp_path / "robot2.jsonl")
    assert "ROS topics: command odom leader_pose detection error state tf_static" in \
        events[0]["detail"]

    [tfm] = decode_all(tf_raw[:1], "tf2_msgs/msg/TFMessage")
    [t] = tfm.transforms
    assert (t.header.frame_id, t.child_frame_id) == ("robot2/base_link", "robot2/camera_0")
    assert close_to(t.transform.translation.x, 0.12) and close_to(t.transform.translation.y, -0.03)
    assert close_to(yaw(t.transform.rotation), math.radians(5.0))

    logged = [d for p in periods for d in p["detections"]]
    assert logged
    for d in decode_all(got["/formation/detection"], "formation_msgs/msg/Detection"):
        assert d.header.frame_id == "robot2/camera_0" and d.camera == 0 and d.id == 1
        assert abs(d.header.stamp.sec - time.time()) < 60
        assert any(close_to(d.distance, x["d"]) and close_to(d.bearing, x["bearing"]) and
                   close_to(d.azimuth, x["azimuth"]) and close_to(d.quality, x["q"])
                   for x in logged), d

    leaders = [p["leader"] for p in periods if "x" in p["leader"]]
    for m in decode_all(got["/formation/leader_pose"], "geometry_msgs/msg/PoseStamped"):
        assert m.header.frame_id == "robot2/base_link"
        assert any(close_to(m.pose.position.x, x["x"]) and close_to(m.pose.position.y, x["y"])
                   and close_to(yaw(m.pose.orientation), x["theta"]) for x in leaders), m
    for e in decode_all(got["/formation/error"], "formation_msgs/msg/FormationError"):
        assert e.header.frame_id == "robot1/base_link" and e.leader == "robot1"
        assert close_to(e.l_desired, 0.8) and close_to(e.phi_desired, math.pi)
        assert close_to(e.e_l, e.l_desired - e.l, 1e-12)
        assert close_to(math.remainder(e.phi_desired - e.phi, 2 * math.pi), e.e_phi, 1e-12)
        # l is the distance between the centres: that of the leader estimate.
        assert any(close_to(e.l, math.hypot(x["x"], x["y"])) for x in leaders), e
    cmds = [(p["cmd"]["v"], p["cmd"]["omega"]) for p in periods]
    for c in decode_all(got["/formation/command"], "geometry_msgs/msg/TwistStamped"):
        assert c.header.frame_id == "robot2/base_link"
        assert any(close_to(c.twist.linear.x, v) and close_to(c.twist.angular.z, w)
                   for v, w in cmds), c
    odoms = decode_all(got["/odom"], "nav_msgs/msg/Odometry")
    for o in odoms:
        assert (o.header.frame_id, o.child_frame_id) == ("robot2/odom", "robot2/base_link")
        assert any(close_to(o.twist.twist.linear.x, v, 1e-4) and
                   close_to(o.twist.twist.angular.z, w, 1e-4) for v, w in cmds), o
    stamps = [o.header.stamp.sec + 1e-9 * o.header.stamp.nanosec for o in odoms]
    assert stamps == sorted(stamps)
    modes = {p["mode"] for p in periods}
    for s in decode_all(got["/formation/state"], "formation_msgs/msg/SafetyState"):
        assert s.mode in modes and s.motors_enabled in (True, False)
        assert (s.reason == "") == (s.mode == "ok")


def test_publish_list_and_twist_stamped_cmd_vel(tmp_path, participant):
    dp, xml = participant
    cfg = leader_config(tmp_path, leader={"source": "cmd_vel"},
                        communication=comm(xml, publish=["state"], cmd_vel_type="twist_stamped"),
                        log={"path": str(tmp_path / "robot1.jsonl"), "flush_interval_s": 0.1})
    cfg["safety"] = {"cmd_vel_timeout_s": 1.0}
    cmd = DataWriter(dp, Topic(dp, "rt/robot1/cmd_vel", TwistStamped_),
                     qos=Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
                             Policy.Durability.Volatile, Policy.History.KeepLast(1)))
    state = raw_reader(dp, "/robot1/formation/state", "formation_msgs/msg/SafetyState", LATCHED)
    odom = raw_reader(dp, "/robot1/odom", "nav_msgs/msg/Odometry")
    log = tmp_path / "robot1.jsonl"
    with Robot(write_config(tmp_path / "robot1.yaml", cfg), "--dry-run") as robot:
        def driving():
            now = time.time()
            cmd.write(TwistStamped_(header=Header_(stamp=Time_(sec=int(now), nanosec=0)),
                                    twist=Twist_(linear=Vector3_(x=0.2),
                                                 angular=Vector3_(z=0.1))))
            periods = read_log(log)[0] if log.exists() else []
            return bool(periods) and close_to(periods[-1]["cmd"]["v"], 0.2)
        assert wait_for(driving, 15.0, step=0.1), robot.proc.poll()
        states = []
        assert wait_for(lambda: states.extend(x for x in state.take(N=8) if isinstance(x, bytes))
                        or states, 5.0)
        assert robot.stop() == 0
    assert not [x for x in odom.take(N=64) if isinstance(x, bytes)]  # not in the list
    periods, events = read_log(log)
    assert "ROS topics: state;" in events[0]["detail"]
    assert max(p["dds"]["n_received"] for p in periods) > 0
    assert decode_all(states[:1], "formation_msgs/msg/SafetyState")[0].mode in \
        {p["mode"] for p in periods}
