"""The ODrive ASCII driver on a pseudo-terminal, decoded by a Python peer with pyserial:
start-up (watchdog, closed loop), `v <axis> <turns/s> 0` every period matching the
differential-drive kinematics, zero and idle on SIGTERM, and a pulled cable (driver error:
zero, log, retries with backoff, exit 3 after drive.error_exit_s)."""
import math
import re
import threading
import time

import serial

from robot_helpers import PtyBridge, Robot, leader_config, read_log, wait_for, write_config

V_LINE = re.compile(r"^v (\d) (-?\d+\.\d+) 0$")


class AsciiPeer:
    """Reads the ODrive side of the cable with pyserial, line by line."""

    def __init__(self, port):
        self.ser = serial.Serial(port, 115200, timeout=0.05)
        self.lines = []
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self):
        buf = b""
        while not self._stop.is_set():
            try:
                buf += self.ser.read(4096)
            except (serial.SerialException, OSError):
                return
            *done, buf = buf.split(b"\n")
            self.lines.extend(d.decode() for d in done)

    def close(self):
        self._stop.set()
        self._t.join(timeout=2)
        self.ser.close()

    def velocities(self, axis):
        return [float(m.group(2)) for m in map(V_LINE.match, self.lines)
                if m and int(m.group(1)) == axis]


def ascii_config(tmp_path, port, **drive):
    return leader_config(
        tmp_path,
        drive={"driver": "odrive_ascii", "port": port, "axes": [0, 1], "watchdog_timeout_s": 0.5,
               "wheel_radius_m": 0.05, "wheel_separation_m": 0.3, "direction": [1, -1],
               "max_wheel_turns_s": 5.0, **drive},
        leader={"source": "script", "loop": False,
                "script": [{"v": 0.3, "omega": 0.2, "duration_s": 30.0}]})


def test_odrive_ascii_on_a_pty(tmp_path):
    with PtyBridge() as cable:
        peer = AsciiPeer(cable.peer_port)
        cfg = write_config(tmp_path / "leader.yaml", ascii_config(tmp_path, cable.robot_port))
        with Robot(cfg) as robot:
            # Until the ramp (a_max 0.5 m/s^2) reaches 0.3 m/s: about 0.6 s.
            r, b = 0.05, 0.3
            left_ss = (0.3 - 0.2 * b / 2) / (2 * math.pi * r)
            assert wait_for(lambda: any(abs(x - left_ss) < 1e-3 for x in peer.velocities(0)),
                            10.0), (robot.stderr, peer.lines[:20])
            rc = robot.stop()
        time.sleep(0.2)  # let the bridge copy the last bytes
        peer.close()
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
    cfg = write_config(tmp_path / "leader.yaml",
                       ascii_config(tmp_path, cable.robot_port, error_exit_s=1.0,
                                    retry_initial_s=0.1, retry_max_s=0.4))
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
    assert all(p["mode"] == "driver_fault" for p in faulted[1:])


def test_missing_port_retries_then_exits_3(tmp_path):
    cfg = write_config(tmp_path / "leader.yaml",
                       ascii_config(tmp_path, str(tmp_path / "no_such_tty"), error_exit_s=0.8,
                                    retry_initial_s=0.1, retry_max_s=0.4))
    with Robot(cfg) as robot:
        rc = robot.wait(timeout=15)
    assert rc == 3, robot.stderr
    assert "no_such_tty" in robot.stderr
    periods, events = read_log(tmp_path / "robot.jsonl")
    assert all(p["cmd"] == {"v": 0, "omega": 0} and not p["driver"]["ok"] for p in periods)
    assert [e["event"] for e in events][-2:] == ["driver_failed", "stop"]
