"""Cameras end to end: image sequences of a leader at known poses drawn by the project's
renderer (formation.render), played to the real follower binary as its camera, with a
real leader binary publishing its velocity over Cyclone DDS on loopback.

 - the leader's pose in the follower's frame, logged each period, matches the rendered
   truth through the camera's mounting (x, y, yaw on the robot);
 - the leader vanishes from the images: after safety.leader_lost_timeout_s the commanded
   speed ramps to zero within the acceleration limits;
 - the leader process is killed: its liveliness is lost and the follower stops the same way.

Skips only if formation.render cannot be imported; everything else missing (the binary,
formation_cpp that the renderer draws marks with) is a failure.
"""
import math
import os
import signal
import time
from pathlib import Path

import pytest

from robot_helpers import (EXAMPLE_CONFIG_DIR, Robot, cyclone_config, dds_domain, leader_config,
                           read_log, wait_for, write_config)

render = pytest.importorskip("formation.render", reason="formation.render is not available")
import cv2  # noqa: E402

try:
    import formation_cpp as fc  # the renderer draws the marks with it
except ImportError as exc:  # present renderer, missing module: a broken build, not a skip
    pytest.fail(f"formation_cpp is not importable ({exc}): build it (FORMATION_BUILD_PYTHON=ON) "
                "or install the package", pytrace=False)

PERIOD = 0.1
A_MAX, ALPHA_MAX = 0.5, 3.0
MOUNT = (0.10, 0.05, math.radians(10.0))  # camera x, y, yaw on the follower
# Leader poses in the follower's body frame (the follower sits at the world origin).
POSES = [(1.2, 0.10, 0.0), (1.0, -0.15, 0.25), (1.5, 0.25, -0.3), (0.9, 0.05, 0.1)]
HOLD = 5      # frames per pose
EMPTY = 25    # then frames without the leader
RESUME = 10   # then the leader again (the last frame is held)


def camera_info(path: Path):
    path.write_text("""image_width: 640
image_height: 480
camera_name: test
camera_matrix: {rows: 3, cols: 3, data: [525.0, 0, 319.5, 0, 525.0, 239.5, 0, 0, 1]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}
""")
    return path


def scene_with(spec, poses):
    scene = render.Scene()
    scene.cam_x, scene.cam_y, scene.cam_yaw = MOUNT
    scene.cam_z = spec.base_height_m + 0.5 * spec.height_m
    scene.noise = 1.0
    for x, y, th in poses:
        scene.robots.append(render.Robot(id=1, x=x, y=y, theta=th))
    return scene


def render_sequence(folder: Path, spec, poses, hold, empty, resume=0):
    """frame_0000.png ...: each pose `hold` times, then `empty` frames without a leader,
    then the first pose again `resume` times (held at the end). Each distinct image is
    drawn once; repeats are links to it."""
    folder.mkdir()
    n = 0

    def emit(img_path, times):
        nonlocal n
        for _ in range(times):
            os.link(img_path, folder / f"frame_{n:04d}.png")
            n += 1

    truths = []
    for i, pose in enumerate(poses):
        img, truth = render.render(scene_with(spec, [pose]), spec)
        assert truth[0]["in_image"]
        p = folder.parent / f"pose_{i}.png"
        cv2.imwrite(str(p), img)
        emit(p, hold)
        truths.append(truth[0])
    if empty:
        img, _ = render.render(scene_with(spec, []), spec)
        p = folder.parent / "empty.png"
        cv2.imwrite(str(p), img)
        emit(p, empty)
    if resume:
        emit(folder.parent / "pose_0.png", resume)
    return truths


def follower_config(tmp_path, frames: Path, xml: Path):
    return {
        "robot": {"id": 2, "role": "follower", "period_s": PERIOD},
        "follower": {"leader_id": 1, "slot": {"l_m": 0.8, "phi_deg": 180},
                     "mark_spec": str(EXAMPLE_CONFIG_DIR / "mark.json")},
        "limits": {"v_min": 0.0, "v_max": 0.6, "omega_max": 1.5, "a_max": A_MAX,
                   "alpha_max": ALPHA_MAX},
        "controller": {"horizon": 10, "samples_v": 21, "samples_omega": 21},
        "cameras": [{"name": "front", "source": str(frames / "frame_%04d.png"),
                     "camera_info": str(camera_info(tmp_path / "camera.yaml")),
                     "mount": {"x_m": MOUNT[0], "y_m": MOUNT[1],
                               "yaw_deg": math.degrees(MOUNT[2])}}],
        "drive": {"driver": "null", "wheel_radius_m": 0.05, "wheel_separation_m": 0.3,
                  "max_wheel_turns_s": 5.0},
        "safety": {"leader_lost_timeout_s": 0.3, "velocity_stale_s": 2.5},
        "communication": {"enabled": True, "domain": dds_domain(), "cyclone_config": str(xml),
                          "liveliness_lease_s": 1.0},
        "log": {"path": str(tmp_path / "follower.jsonl"), "flush_interval_s": 0.2},
    }


def start_leader(tmp_path, xml):
    cfg = leader_config(
        tmp_path,
        leader={"source": "script", "loop": True, "script": [{"v": 0.2, "omega": 0.0,
                                                              "duration_s": 100.0}]},
        communication={"enabled": True, "domain": dds_domain(), "cyclone_config": str(xml),
                       "liveliness_lease_s": 1.0},
        log={"path": str(tmp_path / "leader.jsonl"), "flush_interval_s": 0.2})
    return Robot(write_config(tmp_path / "leader.yaml", cfg), "--dry-run")


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def check_ramp(periods):
    """Consecutive commands never differ by more than the acceleration window."""
    for a, b in zip(periods, periods[1:]):
        assert abs(b["cmd"]["v"] - a["cmd"]["v"]) <= A_MAX * PERIOD + 1e-5, (a["k"], b["k"])
        assert abs(b["cmd"]["omega"] - a["cmd"]["omega"]) <= ALPHA_MAX * PERIOD + 1e-5  # log: 6 digits


def test_leader_at_known_poses_then_vanishes(tmp_path):
    spec = fc.MarkSpec.from_json(str(EXAMPLE_CONFIG_DIR / "mark.json"))
    frames = tmp_path / "frames"
    render_sequence(frames, spec, POSES, HOLD, EMPTY, RESUME)
    xml = cyclone_config(tmp_path)
    log = tmp_path / "follower.jsonl"
    n_seen = len(POSES) * HOLD
    with start_leader(tmp_path, xml) as leader:
        time.sleep(0.5)  # the leader's velocity is waiting (transient-local) when we start
        with Robot(write_config(tmp_path / "follower.yaml",
                                follower_config(tmp_path, frames, xml))) as follower:
            def resumed():
                if not log.exists():
                    return False
                periods, _ = read_log(log)
                return len(periods) > n_seen + EMPTY + 5
            assert wait_for(resumed, 60.0), follower.stderr
            rc = follower.stop()
        assert leader.stop() == 0
    assert rc == 0, follower.stderr
    periods, events = read_log(log)
    # Frame k is shown in period k (one image per period).
    for p in periods[:n_seen]:
        x, y, th = POSES[p["k"] // HOLD]
        dets = [d for d in p["detections"] if d["id"] == 1]
        assert dets and p["leader"]["seen"], p["k"]
        assert all(d["am"] > 0.05 for d in dets) and p["azimuth_ambiguous"] == 0, p
        L = p["leader"]
        rng = math.hypot(x, y)
        assert abs(L["x"] - x) < 0.02 * rng + 0.01, (p["k"], L, (x, y, th))
        assert abs(L["y"] - y) < 0.02 * rng + 0.01, (p["k"], L, (x, y, th))
        assert abs(wrap(L["theta"] - th)) < math.radians(4.0), (p["k"], L, (x, y, th))
    # The follower ran its controller on the leader's velocity from DDS.
    running = [p for p in periods[:n_seen] if p["mode"] == "ok"]
    assert len(running) >= n_seen - 5
    assert all(p["control"]["status"] == "ok" for p in running)
    assert any(abs(p["leader"]["v"] - 0.2) < 1e-9 for p in running)
    assert max(p["cmd"]["v"] for p in running) > 0.1  # it did move towards the slot
    # The leader vanishes: coasting up to the timeout, then ramping to zero within limits.
    gone = periods[n_seen:n_seen + EMPTY]
    assert all(not p["leader"]["seen"] for p in gone)
    lost_at = next(p for p in gone if p["mode"] == "leader_lost")
    assert lost_at["leader"]["unseen_s"] > 0.3 - 1e-9
    assert lost_at["k"] - n_seen <= 0.3 / PERIOD + 2
    check_ramp(periods)
    after = [p for p in gone if p["k"] >= lost_at["k"]]
    v = [p["cmd"]["v"] for p in after]
    assert all(b <= a + 1e-12 for a, b in zip(v, v[1:]))  # only decelerating
    assert v[-1] == 0.0 and after[-1]["cmd"]["omega"] == 0.0
    assert all("control" not in p for p in after)  # the controller is not consulted
    # Seen again: following resumes at once, accelerating within the window.
    back = periods[n_seen + EMPTY:]
    assert back[0]["leader"]["seen"] and back[0]["mode"] == "ok"
    assert back[0]["control"]["status"] == "ok"
    assert max(p["cmd"]["v"] for p in back) > 0.0
    for p in periods:
        assert math.isfinite(p["cmd"]["v"]) and math.isfinite(p["cmd"]["omega"])
        assert 0.0 <= p["cmd"]["v"] <= 0.6 and abs(p["cmd"]["omega"]) <= 1.5
    assert any(e["event"] == "mode" and e["detail"].endswith("-> leader_lost") for e in events)


def test_reads_under_the_azimuth_margin_give_no_heading(tmp_path):
    """follower.min_azimuth_margin: a read under it moves the leader's position only, and
    before any sound read the follower waits. At 1.0 every read is under it: the leader
    is seen in every period, each read is counted, and the controller never runs."""
    spec = fc.MarkSpec.from_json(str(EXAMPLE_CONFIG_DIR / "mark.json"))
    frames = tmp_path / "frames"
    render_sequence(frames, spec, POSES[:2], HOLD, 0, 0)
    xml = cyclone_config(tmp_path)
    log = tmp_path / "follower.jsonl"
    cfg = follower_config(tmp_path, frames, xml)
    cfg["follower"]["min_azimuth_margin"] = 1.0
    n_seen = 2 * HOLD
    with start_leader(tmp_path, xml) as leader:
        time.sleep(0.5)
        with Robot(write_config(tmp_path / "follower.yaml", cfg)) as follower:
            assert wait_for(lambda: log.exists() and len(read_log(log)[0]) > n_seen + 5, 60.0), follower.stderr
            rc = follower.stop()
        assert leader.stop() == 0
    assert rc == 0, follower.stderr
    periods, _ = read_log(log)
    seen = [p for p in periods if p["leader"]["seen"]]
    assert len(seen) >= n_seen
    assert all("control" not in p for p in periods)
    assert periods[-1]["azimuth_ambiguous"] == len(seen)
    assert all(p["cmd"]["v"] == 0.0 and p["cmd"]["omega"] == 0.0 for p in periods)


def test_an_ambiguous_read_moves_the_position_and_coasts_the_heading(tmp_path):
    """A sound read, then reads under follower.min_azimuth_margin (here 0.46, between the
    margins of the two poses' images: 0.48 and 0.44): during the second pose the leader's
    position follows the reads and its heading is the previous one coasted on the
    follower's own turn, not the read's."""
    spec = fc.MarkSpec.from_json(str(EXAMPLE_CONFIG_DIR / "mark.json"))
    poses = [POSES[3], POSES[2]]
    det = fc.MarkDetector(render.CameraModel().to_fc(), spec)
    margins = [det.detect(render.render(scene_with(spec, [p]), spec)[0])[0].azimuth_margin for p in poses]
    assert margins[0] > 0.46 > margins[1], margins
    frames = tmp_path / "frames"
    render_sequence(frames, spec, poses, HOLD, 0, 0)
    xml = cyclone_config(tmp_path)
    log = tmp_path / "follower.jsonl"
    cfg = follower_config(tmp_path, frames, xml)
    cfg["follower"]["min_azimuth_margin"] = 0.46
    with start_leader(tmp_path, xml) as leader:
        time.sleep(0.5)
        with Robot(write_config(tmp_path / "follower.yaml", cfg)) as follower:
            assert wait_for(lambda: log.exists() and len(read_log(log)[0]) > 2 * HOLD + 3, 60.0), follower.stderr
            rc = follower.stop()
        assert leader.stop() == 0
    assert rc == 0, follower.stderr
    periods, _ = read_log(log)
    first, second = periods[:HOLD], periods[HOLD:2 * HOLD]
    x0, y0, th0 = poses[0]
    assert all(abs(wrap(p["leader"]["theta"] - th0)) < math.radians(4.0) for p in first)
    x1, y1, th1 = poses[1]
    for prev, p in zip(periods[HOLD - 1:], second):
        L = p["leader"]
        assert L["seen"] and abs(L["x"] - x1) < 0.04 and abs(L["y"] - y1) < 0.04, (p["k"], L)
        coasted = prev["leader"]["theta"] - prev["cmd"]["omega"] * PERIOD
        assert abs(wrap(L["theta"] - coasted)) < 1e-3, (p["k"], L, coasted)
    assert abs(wrap(second[-1]["leader"]["theta"] - th1)) > math.radians(10.0)
    assert second[-1]["azimuth_ambiguous"] == HOLD and first[-1]["azimuth_ambiguous"] == 0


def test_dead_leader_loses_liveliness_and_follower_stops(tmp_path):
    spec = fc.MarkSpec.from_json(str(EXAMPLE_CONFIG_DIR / "mark.json"))
    frames = tmp_path / "frames"
    render_sequence(frames, spec, POSES[:1], 1, 0)  # one image, held for the whole run
    xml = cyclone_config(tmp_path)
    log = tmp_path / "follower.jsonl"
    leader = start_leader(tmp_path, xml)
    with leader, Robot(write_config(tmp_path / "follower.yaml",
                                    follower_config(tmp_path, frames, xml))) as follower:
        def mode_is(m, n=1):
            if not log.exists():
                return False
            periods, _ = read_log(log)
            return len(periods) >= n and periods[-1]["mode"] == m
        assert wait_for(lambda: mode_is("ok", 10), 30.0), follower.stderr
        leader.proc.send_signal(signal.SIGKILL)  # no goodbye: only the lease tells
        leader.wait(10)
        assert wait_for(lambda: mode_is("liveliness_lost"), 15.0), follower.stderr
        assert wait_for(lambda: read_log(log)[0][-1]["cmd"]["v"] == 0.0, 10.0)
        rc = follower.stop()
    assert rc == 0, follower.stderr
    periods, events = read_log(log)
    check_ramp(periods)
    lost = [p for p in periods if p["mode"] == "liveliness_lost"]
    assert lost and all(p["leader"]["seen"] for p in lost)  # still in view, yet stopping
    assert lost[-1]["dds"]["n_liveliness_lost"] >= 1
    assert lost[-1]["cmd"] == {"v": 0, "omega": 0}


def test_two_cameras_video_file_and_glob(tmp_path):
    """A front camera playing a video file (MJPG AVI) and a rear camera playing a glob of
    images; only the front one sees the leader, and its mount places the leader."""
    spec = fc.MarkSpec.from_json(str(EXAMPLE_CONFIG_DIR / "mark.json"))
    img, truth = render.render(scene_with(spec, [POSES[1]]), spec)
    video = tmp_path / "front.avi"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (640, 480))
    assert w.isOpened()
    for _ in range(15):
        w.write(img)
    w.release()
    rear = tmp_path / "rear"
    rear.mkdir()
    empty, _ = render.render(scene_with(spec, []), spec)
    for i in range(3):  # at half the calibrated resolution: flagged once in the log
        cv2.imwrite(str(rear / f"rear_{i}.png"), cv2.resize(empty, (320, 240)))
    cfg = follower_config(tmp_path, tmp_path, cyclone_config(tmp_path))
    cfg["cameras"][0]["source"] = str(video)
    cfg["cameras"].append({"name": "rear", "source": str(rear / "*.png"),
                           "camera_info": cfg["cameras"][0]["camera_info"],
                           "mount": {"x_m": -0.1, "y_m": 0.0, "yaw_deg": 180}})
    cfg["communication"] = {"enabled": False}
    cfg["safety"]["require_leader_velocity"] = False  # a still leader, no DDS in this test
    with Robot(write_config(tmp_path / "follower.yaml", cfg), "--duration", "2") as robot:
        rc = robot.wait(30)
    assert rc == 0, robot.stderr
    periods, events = read_log(tmp_path / "follower.jsonl")
    assert events[-1]["detail"] == "duration"
    mismatch = [e for e in events if e["event"] == "camera_size_mismatch"]
    assert len(mismatch) == 1 and mismatch[0]["detail"].startswith("rear: frames are 320x240")
    assert len(periods) >= 10
    x, y, th = POSES[1]
    for p in periods:
        assert p["frames"] == 2  # both cameras delivered (the video holds its last frame)
        assert [d["cam"] for d in p["detections"]] == [0]
        L = p["leader"]
        assert abs(L["x"] - x) < 0.03 and abs(L["y"] - y) < 0.03
        assert abs(wrap(L["theta"] - th)) < math.radians(4.0)
        assert p["mode"] == "ok" and p["control"]["status"] == "ok"


def test_stale_leader_velocity_stops_the_follower(tmp_path, monkeypatch):
    """The leader's writer stays alive but stops publishing (a hung leader loop): once the
    last velocity is older than safety.velocity_stale_s the follower ramps to a stop,
    though the leader is in view and its liveliness holds."""
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    from ros2_types import Header_, Time_, Twist_, TwistStamped_, Vector3_

    spec = fc.MarkSpec.from_json(str(EXAMPLE_CONFIG_DIR / "mark.json"))
    frames = tmp_path / "frames"
    render_sequence(frames, spec, POSES[:1], 1, 0)
    xml = cyclone_config(tmp_path)
    monkeypatch.setenv("CYCLONEDDS_URI", "file://" + str(xml))
    dp = DomainParticipant(dds_domain())
    writer = DataWriter(dp, Topic(dp, "rt/robot1/formation/velocity", TwistStamped_),
                        qos=Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
                                Policy.Durability.TransientLocal, Policy.History.KeepLast(1),
                                Policy.Liveliness.Automatic(duration(seconds=1)),
                                # What the leader's own writer carries (docs/security.md):
                                # the follower reads no other writer.
                                Policy.Userdata(data=b"formation:ns=robot1")))
    cfg = follower_config(tmp_path, frames, xml)
    cfg["safety"]["velocity_stale_s"] = 1.0
    cfg["communication"]["republish_interval_s"] = 0.5
    cfg["communication"]["lifespan_s"] = 1.0
    log = tmp_path / "follower.jsonl"

    def last():
        return read_log(log)[0][-1] if log.exists() and read_log(log)[0] else None

    with Robot(write_config(tmp_path / "follower.yaml", cfg)) as follower:
        end = time.monotonic() + 20.0
        while time.monotonic() < end:  # publish until the follower runs on it
            writer.write(TwistStamped_(header=Header_(stamp=Time_(sec=int(time.time()))),
                                       twist=Twist_(linear=Vector3_(x=0.15))))
            p = last()
            if p and p["mode"] == "ok" and p["cmd"]["v"] > 0.1:
                break
            time.sleep(0.1)
        assert last()["mode"] == "ok", follower.stderr
        # Silence, writer still alive.
        assert wait_for(lambda: last()["mode"] == "velocity_stale", 10.0), follower.stderr
        assert wait_for(lambda: last()["cmd"]["v"] == 0.0, 10.0)
        rc = follower.stop()
    assert rc == 0, follower.stderr
    periods, _ = read_log(log)
    check_ramp(periods)
    stale = [p for p in periods if p["mode"] == "velocity_stale"]
    assert all(p["leader"]["seen"] and p["leader"]["alive"] for p in stale)
    assert stale[-1]["cmd"] == {"v": 0, "omega": 0}
    assert stale[-1]["dds"]["n_liveliness_lost"] == 0
