"""formation-robot's command line: --help, --version, --check, and bad configs (exit 2,
the message names the key)."""
import signal
import subprocess

import pytest

import formation_cpp

from robot_helpers import (EXAMPLE_CONFIG_DIR, Robot, leader_config, read_log, robot_binary,
                           run_check, write_config)


def test_help_and_version():
    out = subprocess.run([str(robot_binary()), "--help"], capture_output=True, text=True,
                         timeout=10)
    assert out.returncode == 0
    for flag in ("--config", "--check", "--dry-run", "--help", "--version"):
        assert flag in out.stdout
    ver = subprocess.run([str(robot_binary()), "--version"], capture_output=True, text=True,
                         timeout=10)
    assert ver.returncode == 0 and ver.stdout.startswith("formation-robot ")


def test_check_prints_resolved_example_configs():
    for name in ("leader.yaml", "follower.yaml"):
        r = run_check(EXAMPLE_CONFIG_DIR / name)
        assert r.returncode == 0, r.stderr
        assert "namespace: robot" in r.stdout
        assert "wheel_radius_m:" in r.stdout  # defaults filled in


def test_bad_config_exits_2_naming_the_key(tmp_path):
    cases = [
        ({"drive": {"wheel_radius_m": -0.05}}, "drive.wheel_radius_m"),
        ({"limits": {"a_max": 0}}, "limits.a_max"),
        ({"drive": {"driver": "odrive_ascii"}}, "drive.port"),
        ({"drive": {"driver": "roboclaw"}}, "drive.driver"),
        ({"communication": {"domain": 999}}, "communication.domain"),
        ({"robot": {"id": 1, "role": "captain"}}, "robot.role"),
        ({"speling": 1}, "speling"),
    ]
    for over, key in cases:
        cfg = write_config(tmp_path / "bad.yaml", leader_config(tmp_path, **over))
        r = subprocess.run([str(robot_binary()), "--config", str(cfg), "--dry-run"],
                           capture_output=True, text=True, timeout=20)
        assert r.returncode == 2, (over, r.stderr)
        assert key in r.stderr, (over, r.stderr)
        r = run_check(cfg)
        assert r.returncode == 2 and key in r.stderr
    missing = subprocess.run([str(robot_binary()), "--config", str(tmp_path / "nope.yaml")],
                             capture_output=True, text=True, timeout=10)
    assert missing.returncode == 2 and "nope.yaml" in missing.stderr


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_gives_zero_command_and_exit_0(tmp_path, sig):
    cfg = write_config(tmp_path / "leader.yaml", leader_config(tmp_path))
    with Robot(cfg, "--dry-run") as robot:
        log = tmp_path / "robot.jsonl"

        def moving():
            if not log.exists():
                return False
            periods, _ = read_log(log)
            return any(p["cmd"]["v"] > 0.2 for p in periods)

        import robot_helpers
        assert robot_helpers.wait_for(moving, 10.0), robot.stderr
        rc = robot.stop(sig)
    assert rc == 0, robot.stderr
    periods, events = read_log(log)
    # The start event names the instruction-set variants, so logs of two robots compare.
    start = events[0]
    assert start["event"] == "start"
    kv = formation_cpp.kernel_variants()
    assert (f"kernels: controller {kv['controller']}, ring decoder {kv['ring_decoder']}, "
            f"colour classification {kv['colour_classification']}") in start["detail"]
    stop = events[-1]
    assert stop["event"] == "stop" and stop["detail"] == "signal"
    assert stop["cmd"] == {"v": 0, "omega": 0}
    assert periods[-1]["driver"]["state"]["left"] != 0  # it was moving until the signal
