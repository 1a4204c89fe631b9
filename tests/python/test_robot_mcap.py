"""formation-robot's MCAP recording (issue 26, section 2): a follower that sees its leader
records every channel, camera frames included, rotating files by size; after SIGTERM every
file opens with the `mcap` reader (CRCs checked, summary present), has every channel with
its ros2msg schema, and the messages, decoded with `rosbags`, are the robot's JSON log:
one command per period and the last one the stop, nothing lost. A robot killed with
SIGKILL leaves files whose records are whole: read from the start, they decode.
"""
import math
import signal
import struct
from collections import Counter, defaultdict

import pytest

from robot_helpers import (EXAMPLE_CONFIG_DIR, Robot, cyclone_config, dds_domain, leader_config,
                           read_log, wait_for, write_config)

mcap_reader = pytest.importorskip("mcap.reader")
pytest.importorskip("rosbags")
from mcap.exceptions import EndOfFile  # noqa: E402
from mcap.stream_reader import StreamReader  # noqa: E402
from mcap.records import Message  # noqa: E402

from dds_helpers import camera_on  # noqa: E402
from ros2_wire import typestore  # noqa: E402

PERIOD = 0.05
CHANNELS = {
    "/robot2/formation/velocity": "geometry_msgs/msg/TwistStamped",
    "/robot2/formation/command": "geometry_msgs/msg/TwistStamped",
    "/robot2/cmd_vel": "geometry_msgs/msg/Twist",
    "/robot2/odom": "nav_msgs/msg/Odometry",
    "/robot2/formation/leader_pose": "geometry_msgs/msg/PoseStamped",
    "/robot2/formation/detection": "formation_msgs/msg/Detection",
    "/robot2/formation/error": "formation_msgs/msg/FormationError",
    "/robot2/formation/state": "formation_msgs/msg/SafetyState",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/robot2/camera_0/image/compressed": "sensor_msgs/msg/CompressedImage",
}
TS = None


def decode(schema, data):
    global TS
    TS = TS or typestore()
    return TS.deserialize_cdr(data, schema.name)


@pytest.fixture(scope="module")
def leader_image(tmp_path_factory):
    render = pytest.importorskip("formation.render", reason="formation.render is not available")
    import cv2
    import formation_cpp as fc
    spec = fc.MarkSpec.from_json(str(EXAMPLE_CONFIG_DIR / "mark.json"))
    scene = render.Scene()
    scene.cam_x = scene.cam_y = scene.cam_yaw = 0.0
    scene.cam_z = spec.base_height_m + 0.5 * spec.height_m
    scene.noise = 1.0
    scene.robots.append(render.Robot(id=1, x=0.85, y=-0.05, theta=0.0))
    img, _ = render.render(scene, spec)
    path = tmp_path_factory.mktemp("leader_image") / "leader.png"
    cv2.imwrite(str(path), img)
    return path


def recording_follower(tmp_path, image, **recording):
    rec = tmp_path / "rec"
    rec.mkdir()
    xml = cyclone_config(tmp_path)
    cfg = leader_config(tmp_path, log={"path": str(tmp_path / "robot2.jsonl"),
                                       "flush_interval_s": 0.1},
                        communication={"enabled": True, "domain": dds_domain(),
                                       "cyclone_config": str(xml)})
    cfg["robot"] = {"id": 2, "role": "follower", "period_s": PERIOD}
    del cfg["leader"]
    cfg["follower"] = {"leader_id": 1, "slot": {"l_m": 0.8, "phi_deg": 180},
                       "mark_spec": str(EXAMPLE_CONFIG_DIR / "mark.json")}
    cfg["safety"] = {"require_leader_velocity": False}
    cfg["cameras"] = [camera_on(tmp_path, image, x_m=0.1)]
    cfg["recording"] = {"dir": str(rec), "flush_interval_s": 0.1, **recording}
    return Robot(write_config(tmp_path / "robot2.yaml", cfg), "--dry-run"), rec


def run_until(robot, log, periods, sig):
    assert wait_for(lambda: log.exists() and len(read_log(log)[0]) >= periods, 30.0), \
        robot.proc.poll()
    return robot.stop(sig)


def close_to(a, b, tol=1e-5):
    return math.isclose(a, b, rel_tol=tol, abs_tol=tol)


def yaw(q):
    return 2.0 * math.atan2(q.z, q.w)


def test_recording_matches_the_log_across_rotated_files(tmp_path, leader_image):
    robot, rec = recording_follower(tmp_path, leader_image, max_file_mb=0.08, images=True,
                                    jpeg_quality=50)
    with robot:
        assert run_until(robot, tmp_path / "robot2.jsonl", 50, signal.SIGTERM) == 0
    periods, events = read_log(tmp_path / "robot2.jsonl")
    stop = events[-1]
    assert stop["event"] == "stop" and stop["rec"]["n_dropped"] == 0
    files = sorted(rec.glob("robot2_*.mcap"))
    assert len(files) == stop["rec"]["files"] >= 2, files  # rotated by size

    msgs = defaultdict(list)  # topic -> [(sequence, decoded)]
    per_file = []
    for path in files:
        with path.open("rb") as f:
            reader = mcap_reader.make_reader(f, validate_crcs=True)
            assert reader.get_header().profile == "ros2"
            summary = reader.get_summary()
            assert summary is not None and summary.statistics.message_count > 0
            channels = {c.topic: c for c in summary.channels.values()}
            assert {t: summary.schemas[c.schema_id].name for t, c in channels.items()} == CHANNELS
            assert all(c.message_encoding == "cdr" for c in channels.values())
            assert all(s.encoding == "ros2msg" for s in summary.schemas.values())
            counts = Counter()
            for schema, channel, m in reader.iter_messages():
                counts[channel.topic] += 1
                msgs[channel.topic].append((m.sequence, decode(schema, m.data)))
            assert counts == Counter({summary.channels[i].topic: n for i, n in
                                      summary.statistics.channel_message_counts.items() if n})
            per_file.append(counts)
    # Every file stands alone: the camera mounts and the state in each.
    assert all(c["/tf_static"] >= 1 and c["/robot2/formation/state"] >= 1 for c in per_file)

    # One command per period, then the stop's zero: nothing lost on SIGTERM.
    by_k = {p["k"]: p for p in periods}
    cmds = msgs["/robot2/formation/command"]
    assert [k for k, _ in cmds] == list(range(len(periods) + 1))
    for k, c in cmds[:-1]:
        assert close_to(c.twist.linear.x, by_k[k]["cmd"]["v"])
        assert close_to(c.twist.angular.z, by_k[k]["cmd"]["omega"])
    assert cmds[-1][1].twist.linear.x == 0.0 and cmds[-1][1].twist.angular.z == 0.0
    assert msgs["/robot2/formation/state"][-1][1].mode == "shutdown"
    for k, o in msgs["/robot2/odom"][:-1]:
        assert close_to(o.twist.twist.linear.x, by_k[k]["cmd"]["v"], 1e-4)

    # Detections, leader estimate and error, period by period.
    dets = defaultdict(list)
    for k, d in msgs["/robot2/formation/detection"]:
        dets[k].append(d)
    assert sum(len(p["detections"]) for p in periods) == sum(len(v) for v in dets.values()) > 0
    for p in periods:
        for d, x in zip(dets[p["k"]], p["detections"]):
            assert (d.id, d.camera) == (x["id"], x["cam"])
            assert close_to(d.distance, x["d"]) and close_to(d.azimuth, x["azimuth"])
    poses = dict(msgs["/robot2/formation/leader_pose"])
    assert len(poses) == sum(1 for p in periods if "x" in p["leader"]) > 0
    for k, m in poses.items():
        lp = by_k[k]["leader"]
        assert close_to(m.pose.position.x, lp["x"]) and close_to(yaw(m.pose.orientation),
                                                                lp["theta"])
    for k, e in msgs["/robot2/formation/error"]:
        lp = by_k[k]["leader"]
        assert close_to(e.l, math.hypot(lp["x"], lp["y"])) and close_to(e.e_l, 0.8 - e.l)
    # The shared velocity when it was published; the frames, as JPEG, as grabbed.
    vel = [k for k, _ in msgs["/robot2/formation/velocity"]]
    assert vel[:-1] == [p["k"] for p in periods if p["dds"]["published"]]
    import cv2
    import numpy as np
    imgs = msgs["/robot2/camera_0/image/compressed"]
    assert len(imgs) == sum(p["frames"] for p in periods)
    first = imgs[0][1]
    assert first.format == "jpeg" and first.header.frame_id == "robot2/camera_0"
    assert cv2.imdecode(np.frombuffer(first.data, np.uint8), cv2.IMREAD_COLOR).shape == \
        (480, 640, 3)


def whole_records(data: bytes) -> bool:
    """True if `data` (magic, then records) ends exactly at a record's end."""
    at = 8
    while at < len(data):
        if at + 9 > len(data):
            return False
        (length,) = struct.unpack_from("<Q", data, at + 1)
        at += 9 + length
    return at == len(data)


def test_killed_robot_leaves_readable_records(tmp_path, leader_image):
    robot, rec = recording_follower(tmp_path, leader_image)
    with robot:
        assert run_until(robot, tmp_path / "robot2.jsonl", 30, signal.SIGKILL) == -signal.SIGKILL
    [path] = rec.glob("robot2_*.mcap")
    data = path.read_bytes()
    assert whole_records(data)
    schemas, seqs = {}, []
    with path.open("rb") as f:
        try:
            for r in StreamReader(f, validate_crcs=True).records:
                if hasattr(r, "encoding") and hasattr(r, "name"):
                    schemas[r.id] = r
                if isinstance(r, Message):
                    seqs.append(r.sequence)
        except EndOfFile:  # no footer: the file was never closed
            pass
    periods = read_log(tmp_path / "robot2.jsonl")[0]
    # Chunks reach the file every flush_interval_s (0.1 s): all but the last periods.
    assert len(set(seqs)) >= len(periods) - 10 > 0
