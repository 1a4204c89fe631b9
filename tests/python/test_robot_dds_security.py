"""DDS Security as `formation security init` sets it up: two secured robots talk (the
follower takes the leader's velocity); an unsecured peer, a robot of another team's CA,
and a team member without the permission to publish the leader's topic cannot inject a
velocity. The follower reads from a blank camera: only its DDS input matters here."""
import json
import time

import pytest

from robot_helpers import Robot, cyclone_config, dds_domain, read_log, wait_for, write_config

pytest.importorskip("cyclonedds")  # a declared test dependency (quickstart's pip line)
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

from formation.security import init_team  # noqa: E402
from ros2_types import TwistStamped_  # noqa: E402
from test_robot_dds import VELOCITY_QOS, close, follower_cfg, stamped  # noqa: E402


def security_block(folder):
    return {"enabled": True, "identity_ca": str(folder / "identity_ca.pem"),
            "identity_certificate": str(folder / "identity.pem"),
            "private_key": str(folder / "identity.key"),
            "permissions_ca": str(folder / "permissions_ca.pem"),
            "governance": str(folder / "governance.p7s"),
            "permissions": str(folder / "permissions.p7s")}


def leader_cfg(tmp_path, xml, name, folder, v):
    from robot_helpers import leader_config
    cfg = leader_config(
        tmp_path, leader={"source": "script", "loop": True,
                          "script": [{"v": v, "omega": 0.0, "duration_s": 100.0}]},
        communication={"enabled": True, "domain": dds_domain(), "cyclone_config": str(xml),
                       "liveliness_lease_s": 1.0, "security": security_block(folder)},
        log={"path": str(tmp_path / f"{name}.jsonl"), "flush_interval_s": 0.2})
    return write_config(tmp_path / f"{name}.yaml", cfg)


def test_secured_robots_talk_and_others_cannot_inject(tmp_path, monkeypatch):
    team = init_team(tmp_path / "team", ["robot1", "robot2", "robot3"])
    other = init_team(tmp_path / "other", ["robot1"])  # an attacker's own CA
    xml = cyclone_config(tmp_path)
    follower = follower_cfg(tmp_path, xml, security=security_block(team["robot2"]))
    log = tmp_path / "follower.jsonl"

    def last():
        periods = read_log(log)[0] if log.exists() else []
        return periods[-1] if periods else None

    # A team member claiming robot1's topic: its own access control refuses the writer.
    impostor = Robot(leader_cfg(tmp_path, xml, "impostor", team["robot3"], 0.45), "--dry-run")
    rc = impostor.wait(20.0)
    assert rc == 1, impostor.stderr
    assert "rt/robot1/formation/velocity" in impostor.stderr
    assert "Not Allowed By Security" in impostor.stderr

    monkeypatch.setenv("CYCLONEDDS_URI", "file://" + str(xml))
    dp = DomainParticipant(dds_domain())  # unsecured, with the leader's claim
    plain = DataWriter(dp, Topic(dp, "rt/robot1/formation/velocity", TwistStamped_),
                       qos=Qos(*VELOCITY_QOS, Policy.Liveliness.Automatic(duration(seconds=1)),
                               Policy.Userdata(data=b"formation:ns=robot1")))
    foreign_cfg = leader_cfg(tmp_path, xml, "foreign", other["robot1"], 0.45)
    try:
        with Robot(follower, "--dry-run") as f, Robot(foreign_cfg, "--dry-run") as foreign:
            assert wait_for(lambda: last() is not None, 15.0), f.stderr
            # The attackers first, with a head start: neither is taken.
            end = time.monotonic() + 3.0
            while time.monotonic() < end:
                plain.write(stamped(0.45, int(time.time())))
                time.sleep(0.1)
            assert last()["dds"]["n_received"] == 0, (last(), f.stderr)
            assert foreign.alive(), foreign.stderr
            lead_cfg = leader_cfg(tmp_path, xml, "leader", team["robot1"], 0.2)
            with Robot(lead_cfg, "--dry-run") as lead:
                def following():
                    plain.write(stamped(0.45, int(time.time())))
                    return last()["leader"]["v"] == 0.2
                assert wait_for(following, 20.0), (last(), f.stderr, lead.stderr)
                time.sleep(1.0)
                assert lead.stop() == 0, lead.stderr
            # The leader's last sample (its zero, written as it stops) still counts.
            assert wait_for(lambda: last()["leader"]["v"] == 0.0, 5.0), last()["leader"]
            rc_f = f.stop()
            assert foreign.stop() == 0, foreign.stderr
    finally:
        close(dp)
    assert rc_f == 0, f.stderr
    periods, _ = read_log(log)
    assert all(p["leader"]["v"] != 0.45 for p in periods)
    assert periods[-1]["dds"]["n_received"] >= 1
    # The plain peer never even matched the secured follower: no foreign sample either.
    assert periods[-1]["dds"]["n_foreign"] == 0
