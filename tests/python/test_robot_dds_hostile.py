"""Hostile DDS peers, each test in a network namespace of its own: a participant that
announces a robot topic with the ROS type name but another definition must not crash the
robot (Debian's libddsc 0.10.2 crashed in its type lookup, ddsi_tl_handle_reply ->
ddsi_xt_type_init_impl), neither when the robot would ask for that type nor when a third
participant asks and the reply reaches every participant. The robot keeps running, keeps
publishing and stops cleanly on SIGTERM."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from robot_helpers import (NetNamespace, NetnsRobot, cyclone_config, leader_config, read_log,
                           wait_for, write_config)

pytest.importorskip("cyclonedds")  # a declared test dependency (quickstart's pip line)

HERE = Path(__file__).resolve().parent
_why_not = NetNamespace.unavailable()
pytestmark = pytest.mark.skipif(_why_not is not None, reason=f"no network namespace: {_why_not}")

TOPICS = {
    "velocity": ("rt/robot1/formation/velocity", "geometry_msgs::msg::dds_::TwistStamped_"),
    "cmd_vel": ("rt/robot1/cmd_vel", "geometry_msgs::msg::dds_::Twist_"),
}


def peer(ns, xml, topic, type_name, seconds, role, variant=0):
    env = dict(os.environ, CYCLONEDDS_URI="file://" + str(xml),
               PYTHONPATH=str(HERE) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen(ns.exec_args(sys.executable, str(HERE / "dds_hostile_peer.py"),
                                         "0", topic, type_name, str(seconds), "--role", role,
                                         "--variant", str(variant)),
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("which", sorted(TOPICS))
def test_a_type_with_the_ros_name_and_another_definition_does_not_crash(tmp_path, which):
    topic, type_name = TOPICS[which]
    xml = cyclone_config(tmp_path)
    cfg = write_config(tmp_path / "leader.yaml", leader_config(
        tmp_path, leader={"source": "cmd_vel"}, communication={
            "enabled": True, "domain": 0, "cyclone_config": str(xml)}))
    log = tmp_path / "robot.jsonl"
    with NetNamespace("h3" + which) as ns, NetnsRobot(ns, cfg, "--dry-run") as robot:
        assert wait_for(lambda: log.exists() and read_log(log)[0], 10.0), robot.stderr
        peers = []
        for variant in (0, 1):
            peers.append(peer(ns, xml, topic, type_name, 6.0, "announce", variant))
            # A third participant with the real type asks for the hostile one: the reply
            # reaches the robot although the robot never asked.
            peers.append(peer(ns, xml, topic, type_name, 4.0, "ask"))
        for p in peers:
            out, err = p.communicate(timeout=30)
            assert p.returncode == 0, err
        time.sleep(0.5)
        assert robot.alive(), f"the robot died (rc {robot.proc.returncode}):\n{robot.stderr}"
        periods, _ = read_log(log)
        rc = robot.stop(signal.SIGTERM)
    assert rc == 0, robot.stderr
    periods, events = read_log(log)
    assert events[-1]["event"] == "stop", events[-1]
    # The type lookup replies did reach the robot (so the test exercised the faulty path),
    # and were dropped unread.
    assert periods[-1]["dds"]["n_type_replies_dropped"] >= 1, periods[-1]["dds"]
    assert periods[-1]["dds"]["n_published"] >= 1
