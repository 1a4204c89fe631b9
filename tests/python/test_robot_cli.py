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


# Every catchable signal whose default action ends (or stops) the process: the motors get
# zero and idle first (issue 22, item 5). SIGTSTP ends the robot (exit 148): a stopped
# process would leave the motors at their last command.
STOP_SIGNALS = [signal.SIGHUP, signal.SIGQUIT, signal.SIGUSR1, signal.SIGUSR2, signal.SIGALRM,
                signal.SIGVTALRM, signal.SIGPROF, signal.SIGXCPU, signal.SIGXFSZ, signal.SIGPWR,
                signal.SIGSTKFLT, signal.SIGIO, signal.SIGTRAP, signal.SIGSYS, signal.SIGTSTP,
                signal.SIGRTMIN, signal.SIGRTMIN + 5, signal.SIGRTMAX]


def _ascii_leader(tmp_path, port):
    return write_config(tmp_path / "leader.yaml", leader_config(
        tmp_path, drive={"driver": "odrive_ascii", "port": port, "axes": [0, 1],
                         "watchdog_timeout_s": 0.5}))


def _drain(fd, stop):
    """A healthy ODrive on the far end of the cable: reads everything (so the robot's writes
    never block) and answers its `r` queries (axis state 8 = closed loop, error 0)."""
    import os
    import select
    buf = b""
    while not stop.is_set():
        if select.select([fd], [], [], 0.05)[0]:
            try:
                buf += os.read(fd, 4096)
            except OSError:
                return
            *lines, buf = buf.split(b"\n")
            for line in lines:
                if line.startswith(b"r "):
                    os.write(fd, b"8\n" if line.endswith(b"current_state") else b"0\n")


def _run_until_moving_then(tmp_path, sig):
    """(exit status, lines the robot wrote to its ODrive) for one signal."""
    import os
    import resource
    import threading
    import robot_helpers
    resource.setrlimit(resource.RLIMIT_CORE, (0, resource.getrlimit(resource.RLIMIT_CORE)[1]))
    with robot_helpers.PtyBridge() as cable:
        peer = os.open(cable.peer_port, os.O_RDWR | os.O_NOCTTY)
        stop = threading.Event()
        drain = threading.Thread(target=_drain, args=(peer, stop), daemon=True)
        drain.start()
        try:
            with Robot(_ascii_leader(tmp_path, cable.robot_port)) as robot:
                moving = lambda: any(line.startswith("v 0 ") and line != "v 0 0.0000 0"  # noqa: E731
                                     for line in cable.robot_bytes.decode().split("\n"))
                assert robot_helpers.wait_for(moving, 10.0), robot.stderr
                rc = robot.stop(sig)
            robot_helpers.wait_for(lambda: False, 0.2)  # the bridge copies the last bytes
        finally:
            stop.set()
            drain.join(timeout=2)
            os.close(peer)
        return rc, robot, [x for x in cable.robot_bytes.decode().split("\n") if x]


@pytest.mark.parametrize("sig", STOP_SIGNALS, ids=[f"signal{int(s)}" for s in STOP_SIGNALS])
def test_any_terminating_signal_stops_the_motors_first(tmp_path, sig):
    rc, robot, lines = _run_until_moving_then(tmp_path, sig)
    # Zero velocity then idle for both axes are the very last things sent.
    assert lines[-4:] == ["v 0 0.0000 0", "w axis0.requested_state 1",
                          "v 1 0.0000 0", "w axis1.requested_state 1"], (lines[-6:], robot.stderr)
    # Then the process ends as the signal asked (SIGTSTP: exit 148, it cannot pause).
    assert rc == (128 + signal.SIGTSTP if sig == signal.SIGTSTP else -sig), robot.stderr
    _, events = read_log(tmp_path / "robot.jsonl")
    assert events[-1]["event"] == "stop" and events[-1]["detail"] == "signal"
    name = events[-1]["signal"]  # the C library's name: SIGPOLL for SIGIO, SIGRTMIN+5
    base, _, offset = name.partition("+")
    assert signal.Signals[base] + int(offset or 0) == sig, name
