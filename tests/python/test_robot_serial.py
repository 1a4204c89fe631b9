"""The ODrive ASCII driver on a pseudo-terminal against an emulated ODrive (pyserial):
start-up (watchdog, closed loop, state read back), `v <axis> <turns/s> 0` every period
matching the differential-drive kinematics, zero and idle on SIGTERM, a pulled cable
(driver error: zero, log, retries with backoff, exit 3 after drive.error_exit_s), a
watchdog trip on the ODrive, bursts of 512 and 1024 bytes, and a peer that stops
reading (issue 22, item 6)."""
import contextlib
import math
import re
import time

from robot_helpers import (OdriveAsciiEmulator, PtyBridge, Robot, leader_config, read_log,
                           wait_for, write_config)

V_LINE = re.compile(r"^v (\d) (-?\d+\.\d+) 0$")


def AsciiPeer(port):
    """The ODrive side of the cable: an emulated ODrive that answers the driver's state
    queries (robot_helpers.OdriveAsciiEmulator)."""
    return OdriveAsciiEmulator(port)


def ascii_config(tmp_path, port, **drive):
    return leader_config(
        tmp_path,
        drive={"driver": "odrive_ascii", "port": port, "axes": [0, 1], "watchdog_timeout_s": 0.5,
               "wheel_radius_m": 0.05, "wheel_separation_m": 0.3, "direction": [1, -1],
               "max_wheel_turns_s": 5.0, **drive},
        leader={"source": "script", "loop": False,
                "script": [{"v": 0.3, "omega": 0.2, "duration_s": 30.0}]})


def ascii_config_file(tmp_path, port, **drive):
    """ascii_config written to leader.yaml."""
    return write_config(tmp_path / "leader.yaml", ascii_config(tmp_path, port, **drive))


@contextlib.contextmanager
def ascii_peer_on_a_cable(settle_s=0.0):
    """Yields (cable, peer): an AsciiPeer on the far end of a PtyBridge; on leaving,
    `settle_s` for the bridge to copy the last bytes, then the peer closes."""
    with PtyBridge() as cable:
        peer = AsciiPeer(cable.peer_port)
        yield cable, peer
        if settle_s:
            time.sleep(settle_s)
        peer.close()


def left_above(peer, turns_s):
    """True once the left axis (0) was sent a velocity above `turns_s` [turns/s]."""
    return any(v > turns_s for v in peer.velocities(0))


def test_odrive_ascii_on_a_pty(tmp_path):
    with ascii_peer_on_a_cable(settle_s=0.2) as (cable, peer):
        cfg = ascii_config_file(tmp_path, cable.robot_port)
        with Robot(cfg) as robot:
            # Until the ramp (a_max 0.5 m/s^2) reaches 0.3 m/s: about 0.6 s.
            r, b = 0.05, 0.3
            left_ss = (0.3 - 0.2 * b / 2) / (2 * math.pi * r)
            assert wait_for(lambda: any(abs(x - left_ss) < 1e-3 for x in peer.velocities(0)),
                            10.0), (robot.stderr, peer.lines[:20])
            rc = robot.stop()
    assert rc == 0, robot.stderr
    lines = peer.lines
    # Start-up: velocity mode, zero, watchdog timeout, feed, enable, closed loop, per axis.
    for axis in (0, 1):
        assert f"w axis{axis}.controller.config.control_mode 2" in lines  # velocity control
        assert f"w axis{axis}.controller.config.input_mode 1" in lines    # passthrough
        assert f"w axis{axis}.config.watchdog_timeout 0.500" in lines
        assert f"u {axis}" in lines
        assert f"w axis{axis}.config.enable_watchdog 1" in lines
        assert f"w axis{axis}.requested_state 8" in lines
    assert lines.index("w axis0.requested_state 8") < lines.index(
        next(line for line in lines if V_LINE.match(line) and float(line.split()[2]) != 0.0))
    # Running: both wheels at the kinematic speeds, right mirrored (direction -1).
    right_ss = -(0.3 + 0.2 * 0.3 / 2) / (2 * math.pi * 0.05)
    assert any(abs(x - right_ss) < 1e-3 for x in peer.velocities(1))
    # Every velocity within drive.max_wheel_turns_s and finite.
    assert all(math.isfinite(x) and abs(x) <= 5.0 for x in peer.velocities(0) + peer.velocities(1))
    # The wheel speeds ramp: the body speed behind them never jumps beyond a_max * period
    # (the zeros at the end are the stop on SIGTERM: zero at once, by design).
    v_body = [(l0 - r1) / 2 * 2 * math.pi * 0.05
              for l0, r1 in zip(peer.velocities(0), peer.velocities(1))]
    assert v_body[-1] == 0.0
    while v_body and v_body[-1] == 0.0:
        v_body.pop()
    assert len(v_body) > 10
    assert max(abs(b - a) for a, b in zip(v_body, v_body[1:])) <= 0.5 * 0.05 + 2e-3
    # SIGTERM: zero velocity then idle for both axes, as the very last lines.
    tail = lines[-4:]
    assert tail == ["v 0 0.0000 0", "w axis0.requested_state 1",
                    "v 1 0.0000 0", "w axis1.requested_state 1"], tail
    periods, events = read_log(tmp_path / "robot.jsonl")
    assert events[-1]["event"] == "stop" and events[-1]["detail"] == "signal"
    assert len(periods) >= 10


def test_pulled_cable_retries_then_exits_3(tmp_path):
    cable = PtyBridge()
    peer = AsciiPeer(cable.peer_port)
    cfg = ascii_config_file(tmp_path, cable.robot_port, error_exit_s=1.0, retry_initial_s=0.1,
                            retry_max_s=0.4)
    with Robot(cfg) as robot:
        assert wait_for(lambda: len(peer.velocities(0)) > 5, 10.0), robot.stderr
        peer.close()
        cable.unplug()
        rc = robot.wait(timeout=15)
    assert rc == 3, robot.stderr
    periods, events = read_log(tmp_path / "robot.jsonl")
    kinds = [e["event"] for e in events]
    assert "driver_error" in kinds and kinds[-1] == "stop" and events[-1]["exit_code"] == 3
    assert "driver_failed" in kinds
    faulted = [p for p in periods if not p["driver"]["ok"]]
    assert faulted and all(p["cmd"] == {"v": 0, "omega": 0} for p in faulted)
    # After the fault (the first period without a working driver once it ran), every
    # period is driver_fault; the start-up periods before the axes confirmed are too.
    first_ok = next(i for i, p in enumerate(periods) if p["driver"]["ok"])
    after = [p for p in periods[first_ok:] if not p["driver"]["ok"]]
    assert all(p["mode"] == "driver_fault" for p in after[1:])
    assert all(p["mode"] == "driver_fault" for p in periods[:first_ok])


def test_missing_port_retries_then_exits_3(tmp_path):
    cfg = ascii_config_file(tmp_path, str(tmp_path / "no_such_tty"), error_exit_s=0.8,
                            retry_initial_s=0.1, retry_max_s=0.4)
    with Robot(cfg) as robot:
        rc = robot.wait(timeout=15)
    assert rc == 3, robot.stderr
    assert "no_such_tty" in robot.stderr
    periods, events = read_log(tmp_path / "robot.jsonl")
    assert all(p["cmd"] == {"v": 0, "omega": 0} and not p["driver"]["ok"] for p in periods)
    assert [e["event"] for e in events][-2:] == ["driver_failed", "stop"]


def _events(tmp_path, kind):
    log = tmp_path / "robot.jsonl"
    if not log.exists():  # the robot has not opened it yet
        return []
    return [e for e in read_log(log)[1] if e["event"] == kind]


def test_watchdog_trip_on_the_odrive_is_a_fault_then_recovers(tmp_path):
    # The ODrive's watchdog stops an axis (idle, error 0x800): the driver reads the axis
    # state and errors, so this is a driver fault, not "ok" with a stopped robot.
    with ascii_peer_on_a_cable(settle_s=0.2) as (cable, peer):
        cfg = ascii_config_file(tmp_path, cable.robot_port, error_exit_s=5.0,
                                retry_initial_s=0.1, retry_max_s=0.4)
        with Robot(cfg) as robot:
            assert wait_for(lambda: left_above(peer, 0.5), 10.0), robot.stderr
            peer.trip_watchdog(0)
            assert wait_for(lambda: _events(tmp_path, "driver_error"), 3.0), robot.stderr
            assert wait_for(lambda: _events(tmp_path, "driver_recovered"), 5.0), robot.stderr
            rc = robot.stop()
    assert rc == 0, robot.stderr
    err = _events(tmp_path, "driver_error")[0]["detail"]
    assert "axis0" in err and ("0x800" in err or "current_state" in err), err
    assert peer.lines.count("sc") == 1  # errors cleared once for the episode, not per period
    periods, _ = read_log(tmp_path / "robot.jsonl")
    faulted = [p for p in periods if not p["driver"]["ok"]]
    assert faulted and all(p["cmd"] == {"v": 0, "omega": 0} for p in faulted)


def test_bursts_of_512_and_1024_bytes_are_not_a_fault(tmp_path):
    with ascii_peer_on_a_cable() as (cable, peer):
        cfg = ascii_config_file(tmp_path, cable.robot_port)
        with Robot(cfg) as robot:
            assert wait_for(lambda: left_above(peer, 0.5), 10.0), robot.stderr
            for n in (512, 1024, 512, 1024):
                peer.write_raw(b"\n" * n)  # blank lines: bytes that answer nothing
                time.sleep(0.3)
            rc = robot.stop()
    assert rc == 0, robot.stderr
    assert not _events(tmp_path, "driver_error"), robot.stderr


def test_peer_that_stops_reading_is_a_fault_within_the_reply_timeout(tmp_path):
    with ascii_peer_on_a_cable() as (cable, peer):
        cfg = ascii_config_file(tmp_path, cable.robot_port, heartbeat_timeout_s=0.5,
                                error_exit_s=30.0)
        with Robot(cfg) as robot:
            assert wait_for(lambda: left_above(peer, 0.5), 10.0), robot.stderr
            t0 = time.monotonic()
            peer.reading = False
            assert wait_for(lambda: _events(tmp_path, "driver_error"), 5.0), robot.stderr
            noticed = time.monotonic() - t0
            rc = robot.stop()
        peer.reading = True
    assert rc == 0, robot.stderr
    # heartbeat_timeout_s plus a period or two and the log's flush; it was 30 s before.
    assert noticed < 3.0, noticed
    assert "no reply" in _events(tmp_path, "driver_error")[0]["detail"]


def test_a_crash_still_sends_zero(tmp_path):
    # SIGSEGV: the crash handler writes the zero command the driver prepared once the
    # axes were confirmed (DriverSupervisor arms it), then the process dies by the signal.
    import signal
    with ascii_peer_on_a_cable(settle_s=0.3) as (cable, peer):
        cfg = ascii_config_file(tmp_path, cable.robot_port)
        with Robot(cfg) as robot:
            assert wait_for(lambda: left_above(peer, 0.5), 10.0), robot.stderr
            rc = robot.stop(sig=signal.SIGSEGV)
    assert rc == -signal.SIGSEGV, (rc, robot.stderr)
    assert peer.velocities(0)[-1] == 0.0 and peer.velocities(1)[-1] == 0.0, peer.lines[-6:]


def test_state_queries_are_rate_bounded_at_short_periods(tmp_path):
    # A 100 Hz loop would otherwise send 400 queries (10 kB) a second, most of a
    # 115200-baud UART: once running, one group of four per 0.04 s at most.
    with ascii_peer_on_a_cable() as (cable, peer):
        cfg = ascii_config(tmp_path, cable.robot_port)
        cfg["robot"]["period_s"] = 0.01
        with Robot(write_config(tmp_path / "leader.yaml", cfg)) as robot:
            assert wait_for(lambda: left_above(peer, 0.5), 10.0), robot.stderr
            n0, v0 = sum(line.startswith("r ") for line in peer.lines), len(peer.velocities(0))
            time.sleep(1.0)
            n1, v1 = sum(line.startswith("r ") for line in peer.lines), len(peer.velocities(0))
            rc = robot.stop()
    assert rc == 0, robot.stderr
    assert v1 - v0 > 40  # the loop itself runs fast (loosely: 100 Hz nominal)
    assert n1 - n0 <= 4 * 27, n1 - n0
    assert not _events(tmp_path, "driver_error")
