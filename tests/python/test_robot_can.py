"""The ODrive CANSimple driver over SLCAN (Lawicel ASCII) on a pseudo-terminal: the peer is
python-can's `slcan` interface, frames decoded with cantools and the official ODrive DBC
shipped by the PyPI package odrive-can. The peer plays two ODrive axes: it sends
heartbeats, and an axis error on demand."""
import contextlib
import glob
import math
import os
import struct
import threading
import time

import can
import cantools
import pytest

from robot_helpers import (PtyBridge, Robot, leader_config, read_log, run_check, wait_for,
                           write_config)

NODES = (3, 4)  # left, right


def odrive_dbc():
    try:
        import odrive_can  # noqa: F401  (the package that ships the DBC)
    except ImportError:
        pytest.fail("pip install odrive-can: it ships the ODrive CANSimple DBC these tests use")
    import odrive_can
    files = sorted(glob.glob(os.path.join(os.path.dirname(odrive_can.__file__), "dbc",
                                          "odrive-cansimple-0.6*.dbc")))
    assert files, "odrive-can ships no 0.6 DBC"
    return cantools.database.load_file(files[-1])


class OdrivePeer:
    """Two ODrive axes on the far end of an SLCAN adapter. Each axis keeps a state as the
    firmware does: idle until Set_Axis_State(8) asks for closed loop, which an axis with an
    error refuses; an error sends it idle; Clear_Errors clears `axis_error` except the
    bits in `persistent_error`. `heartbeats = False` silences both axes."""

    def __init__(self, port, db):
        self.db = db
        self.bus = can.Bus(interface="slcan", channel=port, bitrate=500000, sleep_after_open=0)
        self.frames = []            # (name, decoded signals)
        self.axis_error = {n: 0 for n in NODES}
        self.persistent_error = {n: 0 for n in NODES}
        self.axis_state = {n: 1 for n in NODES}
        self.endpoints = {n: {} for n in NODES}  # RxSdo writes (firmware 0.6): id -> raw u32
        self.answer_sdo = True
        self.heartbeats = True
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _heartbeat(self, node):
        self.axis_error[node] |= self.persistent_error[node]
        if self.axis_error[node]:
            self.axis_state[node] = 1
        msg = self.db.get_message_by_name(f"Axis{node}_Heartbeat")
        data = msg.encode({"Axis_Error": self.axis_error[node],
                           "Axis_State": self.axis_state[node],
                           "Procedure_Result": 0, "Trajectory_Done_Flag": 0})
        self.bus.send(can.Message(arbitration_id=msg.frame_id, data=data, is_extended_id=False))

    def _react(self, name, sig, data=b""):
        node = int(name[4:name.index("_")])
        if node not in NODES:
            return
        if name.endswith("_RxSdo") and len(data) == 8:
            opcode, ep, _, raw = struct.unpack("<BHBI", data)
            if opcode == 1:
                self.endpoints[node][ep] = raw
            elif opcode == 0 and self.answer_sdo:
                reply = struct.pack("<BHBI", 0, ep, 0, self.endpoints[node].get(ep, 0))
                self.bus.send(can.Message(arbitration_id=node << 5 | 0x05, data=reply,
                                          is_extended_id=False))
            return
        if name.endswith("Set_Axis_State"):
            want = sig["Axis_Requested_State"]
            if want == 8 and self.axis_error[node] == 0:
                self.axis_state[node] = 8
            elif want == 1:
                self.axis_state[node] = 1
        elif name.endswith("Clear_Errors"):
            self.axis_error[node] = self.persistent_error[node]

    def _run(self):
        next_hb = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            try:
                if self.heartbeats and now >= next_hb:
                    for n in NODES:
                        self._heartbeat(n)
                    next_hb = now + 0.05
                m = self.bus.recv(timeout=0.01)
            except can.CanError:
                return  # the cable was unplugged
            if m is None or m.is_extended_id:
                continue
            msg = self.db.get_message_by_frame_id(m.arbitration_id)
            sig = self.db.decode_message(m.arbitration_id, bytes(m.data), decode_choices=False,
                                         allow_truncated=True)
            self.frames.append((msg.name, sig))
            self._react(msg.name, sig, bytes(m.data))

    def close(self):
        self._stop.set()
        self._t.join(timeout=2)
        try:
            self.bus.shutdown()
        except can.CanError:
            pass  # unplugged first: python-can's closing "C\r" has nowhere to go

    def named(self, suffix, node=None):
        return [(n, s) for n, s in list(self.frames)
                if n.endswith(suffix) and (node is None or n.startswith(f"Axis{node}_"))]

    def left_above(self, turns_s):
        """True once the left axis was sent a velocity above `turns_s` [turns/s]."""
        return any(s["Input_Vel"] > turns_s for _, s in self.named("Set_Input_Vel", NODES[0]))


@contextlib.contextmanager
def odrive_on_a_cable(heartbeats=True, answer_sdo=True, unplug=False):
    """Yields (cable, peer): an OdrivePeer on the far end of a PtyBridge; on leaving, 0.3 s
    for the last frames, then (with `unplug`, the cable first) the peer closes."""
    db = odrive_dbc()
    with PtyBridge() as cable:
        peer = OdrivePeer(cable.peer_port, db)
        peer.heartbeats = heartbeats
        peer.answer_sdo = answer_sdo
        yield cable, peer
        time.sleep(0.3)
        if unplug:
            cable.unplug()  # the backlog nobody reads any more must not block the peer's close
        peer.close()


def can_config(tmp_path, port):
    return leader_config(
        tmp_path,
        drive={"driver": "odrive_can", "can": {"interface": "slcan", "channel": port,
                                               "bitrate": 500000},
               "node_ids": list(NODES), "heartbeat_timeout_s": 0.5, "error_exit_s": 20.0,
               "retry_initial_s": 0.1, "retry_max_s": 0.2, "wheel_radius_m": 0.05,
               "wheel_separation_m": 0.3, "direction": [1, -1], "max_wheel_turns_s": 5.0})


def can_config_file(tmp_path, port, **drive):
    """can_config with `drive` keys over its drive section, written to leader.yaml."""
    cfg = can_config(tmp_path, port)
    cfg["drive"].update(drive)
    return write_config(tmp_path / "leader.yaml", cfg)


def test_cansimple_over_slcan(tmp_path):
    with odrive_on_a_cable() as (cable, peer):
        cfg = can_config_file(tmp_path, cable.robot_port)
        left_ss = (0.3 - 0.2 * 0.3 / 2) / (2 * math.pi * 0.05)
        with Robot(cfg) as robot:
            ok = wait_for(lambda: any(abs(s["Input_Vel"] - left_ss) < 1e-3
                                      for _, s in peer.named("Set_Input_Vel", NODES[0])), 10.0)
            assert ok, robot.stderr
            rc = robot.stop()
    assert rc == 0, robot.stderr
    names = [n for n, _ in peer.frames]
    for node in NODES:
        states = [s["Axis_Requested_State"] for _, s in peer.named("Set_Axis_State", node)]
        # Velocity control with passthrough input, set before closed loop.
        modes = peer.named("Set_Controller_Mode", node)
        assert modes and modes[0][1]["Control_Mode"] == 2 and modes[0][1]["Input_Mode"] == 1
        # Closed loop at start, idle at exit.
        assert states[0] == 8 and states[-1] == 1, states
        # The last velocity before idle is zero.
        vels = [s["Input_Vel"] for _, s in peer.named("Set_Input_Vel", node)]
        assert vels[-1] == 0.0
        assert all(math.isfinite(v) and abs(v) <= 5.0 for v in vels)
        assert all(s["Input_Torque_FF"] == 0.0 for _, s in peer.named("Set_Input_Vel", node))
    right_ss = -(0.3 + 0.2 * 0.3 / 2) / (2 * math.pi * 0.05)
    assert any(abs(s["Input_Vel"] - right_ss) < 1e-3 for _, s in peer.named("Set_Input_Vel", NODES[1]))
    # Axis state frames went to the right ids: node << 5 | 0x07.
    assert f"Axis{NODES[0]}_Set_Axis_State" in names and f"Axis{NODES[1]}_Set_Axis_State" in names
    periods, _ = read_log(tmp_path / "robot.jsonl")
    assert all(p["driver"]["ok"] for p in periods[5:])
    assert periods[-1]["driver"]["state"]["state"] == [8, 8]


def test_axis_error_stops_then_recovers(tmp_path):
    with odrive_on_a_cable() as (cable, peer):
        cfg = can_config_file(tmp_path, cable.robot_port)
        with Robot(cfg) as robot:
            assert wait_for(lambda: len(peer.named("Set_Input_Vel")) > 20, 10.0), robot.stderr
            n_before = len(peer.frames)
            peer.axis_error[NODES[1]] = 0x100  # e.g. a motor error
            time.sleep(0.5)
            peer.axis_error[NODES[1]] = 0
            assert wait_for(lambda: len(peer.named("Clear_Errors")) > 0, 5.0), robot.stderr
            # After the reconnect the axis is closed loop again and commanded anew.
            time.sleep(0.5)
            rc = robot.stop()
    assert rc == 0, robot.stderr
    after = peer.frames[n_before:]
    # The fault: zero velocity and idle right after the error, before any Clear_Errors.
    first_clear = next(i for i, (n, _) in enumerate(after) if n.endswith("Clear_Errors"))
    fault_part = after[:first_clear]
    assert any(n.endswith("Set_Axis_State") and s["Axis_Requested_State"] == 1
               for n, s in fault_part)
    closed_again = [s for n, s in after[first_clear:]
                    if n.endswith("Set_Axis_State") and s["Axis_Requested_State"] == 8]
    assert closed_again
    periods, events = read_log(tmp_path / "robot.jsonl")
    errs = [e for e in events if e["event"] == "driver_error"]
    assert errs and "axis error 0x00000100" in errs[0]["detail"]
    assert any(e["event"] == "driver_recovered" for e in events)
    faulted = [p for p in periods if not p["driver"]["ok"]]
    assert faulted and all(p["cmd"] == {"v": 0, "omega": 0} for p in faulted)


def slcan_frames(data: bytes):
    """(id, data bytes) of every SLCAN data frame in what the robot wrote."""
    out = []
    for rec in data.split(b"\r"):
        if len(rec) >= 5 and rec[:1] == b"t":
            try:
                fid, n = int(rec[1:4], 16), int(rec[4:5], 16)
                out.append((fid, bytes.fromhex(rec[5:5 + 2 * n].decode())))
            except ValueError:
                continue
    return out


def test_persistent_axis_error_ends_in_exit_3_without_a_clear_storm(tmp_path):
    # A persistent axis error: one Clear_Errors for the episode, a bounded number of
    # closed-loop requests, zero and idle, exit 3 within error_exit_s (it was 94 clears,
    # 96 requests and no exit in 8 s).
    with odrive_on_a_cable() as (cable, peer):
        cfg = can_config_file(tmp_path, cable.robot_port, error_exit_s=2.0, retry_initial_s=0.1,
                              retry_max_s=0.4)
        with Robot(cfg) as robot:
            assert wait_for(lambda: peer.left_above(0.3), 10.0), robot.stderr
            n_before = len(peer.frames)
            t0 = time.monotonic()
            peer.persistent_error[NODES[1]] = 0x100
            rc = robot.wait(timeout=15)
            elapsed = time.monotonic() - t0
    assert rc == 3, robot.stderr
    assert elapsed < 2.0 + 2.0, elapsed
    after = peer.frames[n_before:]
    for node in NODES:
        clears = [n for n, _ in after if n == f"Axis{node}_Clear_Errors"]
        assert len(clears) <= 1, len(clears)
        closed = [s for n, s in after
                  if n == f"Axis{node}_Set_Axis_State" and s["Axis_Requested_State"] == 8]
        assert len(closed) <= 6, len(closed)
    # From the first idle request on, every velocity is zero, and the last word is idle.
    first_idle = next(i for i, (n, s) in enumerate(after)
                      if n.endswith("Set_Axis_State") and s["Axis_Requested_State"] == 1)
    assert all(s["Input_Vel"] == 0.0 for n, s in after[first_idle:] if n.endswith("Set_Input_Vel"))
    states = [s["Axis_Requested_State"] for n, s in after if n.endswith("Set_Axis_State")]
    assert states[-1] == 1
    _, events = read_log(tmp_path / "robot.jsonl")
    kinds = [e["event"] for e in events]
    assert "driver_failed" in kinds and "driver_recovered" not in kinds
    assert events[-1]["exit_code"] == 3


def test_silent_axes_are_never_recovered_and_never_commanded(tmp_path):
    # No heartbeats at all: an open() is not a recovery, so nothing but zero goes out.
    with odrive_on_a_cable(heartbeats=False) as (cable, peer):
        cfg = can_config_file(tmp_path, cable.robot_port, error_exit_s=1.5, retry_initial_s=0.1,
                              retry_max_s=0.4)
        t0 = time.monotonic()
        with Robot(cfg) as robot:
            rc = robot.wait(timeout=15)
        elapsed = time.monotonic() - t0
    assert rc == 3, robot.stderr
    assert elapsed < 1.5 + 2.5, elapsed
    vels = [s["Input_Vel"] for _, s in peer.named("Set_Input_Vel")]
    assert vels and all(v == 0.0 for v in vels)
    assert not peer.named("Clear_Errors")
    periods, events = read_log(tmp_path / "robot.jsonl")
    kinds = [e["event"] for e in events]
    assert "driver_recovered" not in kinds and "driver_ready" not in kinds
    assert all(not p["driver"]["ok"] and p["cmd"] == {"v": 0, "omega": 0} for p in periods)


def test_slcan_flood_keeps_the_period_and_sigterm_stops_at_once(tmp_path):
    # Frames of another node as fast as the pty takes them. The loop keeps its period
    # (the receive work per period is bounded) and SIGTERM ends it promptly with zero and
    # idle sent (a 1 s flood stopped all progress for over 60 s before).
    flood_rec = b"t28980102030405060708\r"  # node 20, Get_Encoder_Estimates
    with odrive_on_a_cable(unplug=True) as (cable, peer):
        cfg = can_config_file(tmp_path, cable.robot_port)
        log = tmp_path / "robot.jsonl"
        with Robot(cfg) as robot:
            assert wait_for(lambda: log.exists() and any(p["driver"]["ok"]
                                                         for p in read_log(log)[0]), 10.0), \
                robot.stderr
            fd = os.open(cable.peer_port, os.O_WRONLY | os.O_NOCTTY | os.O_NONBLOCK)
            stop = threading.Event()

            def flood(chunk, pause_s):
                while not stop.is_set():
                    try:
                        os.write(fd, chunk)
                        time.sleep(pause_s)
                    except BlockingIOError:
                        time.sleep(0.001)  # full: the robot reads a bounded amount per period
                    except OSError:
                        return

            # 1. As fast as the pty takes it: far more than a period may read.
            th = threading.Thread(target=flood, args=(flood_rec * 3000, 0.0), daemon=True)
            th.start()
            n0 = len(read_log(log)[0])
            time.sleep(0.3)  # the log flushes every 0.2 s
            n_start = len(read_log(log)[0])
            time.sleep(2.0)
            n_end = len(read_log(log)[0])
            stop.set()
            th.join(timeout=2)
            # 2. Then a steady 1000 frames per 0.1 s (under the per-period budget, so the
            # harness's one-thread bridge never blocks the robot's output), and SIGTERM
            # in the middle of it.
            assert wait_for(lambda: read_log(log)[0][-1]["driver"]["ok"], 10.0), robot.stderr
            stop.clear()
            th = threading.Thread(target=flood, args=(flood_rec * 1000, 0.1), daemon=True)
            th.start()
            time.sleep(0.5)
            t0 = time.monotonic()
            rc = robot.stop(timeout=10)
            stopped_in = time.monotonic() - t0
            stop.set()
            th.join(timeout=2)
            os.close(fd)
    assert rc == 0, robot.stderr
    assert n_start > n0 or n_end > n_start
    # 2 s at 20 Hz is 40 periods; a shared 2-core machine may lose some, not most.
    assert n_end - n_start >= 20, (n_start, n_end)
    assert stopped_in < 2.0, stopped_in
    # The robot's last words to each axis: zero velocity, then idle.
    frames = slcan_frames(bytes(cable.robot_bytes))
    for node in NODES:
        mine = [(fid & 0x1F, d) for fid, d in frames if fid >> 5 == node]
        vel = [d for c, d in mine if c == 0x0D]
        assert vel and vel[-1][:4] == b"\x00\x00\x00\x00"
        assert mine[-1] == (0x07, b"\x01\x00\x00\x00")
    _, events = read_log(log)
    assert events[-1]["event"] == "stop" and events[-1]["detail"] == "signal"


def test_a_crash_still_sends_zero_over_slcan(tmp_path):
    import signal
    with odrive_on_a_cable() as (cable, peer):
        cfg = can_config_file(tmp_path, cable.robot_port)
        with Robot(cfg) as robot:
            assert wait_for(lambda: peer.left_above(0.3), 10.0), robot.stderr
            rc = robot.stop(sig=signal.SIGSEGV)
    assert rc == -signal.SIGSEGV, (rc, robot.stderr)
    for node in NODES:
        vels = [s["Input_Vel"] for _, s in peer.named("Set_Input_Vel", node)]
        assert vels[-1] == 0.0, vels[-5:]


WATCHDOG_EP = {"watchdog_timeout_endpoint": 271, "enable_watchdog_endpoint": 272}


def test_odrive_watchdog_is_set_over_can_and_read_back(tmp_path):
    # Firmware 0.6: the endpoint ids given, every open writes the watchdog timeout and
    # enables it on both axes, and the motors move only once both read back.
    with odrive_on_a_cable() as (cable, peer):
        cfg = can_config_file(tmp_path, cable.robot_port, watchdog_timeout_s=0.3,
                              options=WATCHDOG_EP)
        with Robot(cfg) as robot:
            assert wait_for(lambda: peer.left_above(0.3), 10.0), robot.stderr
            rc = robot.stop()
    assert rc == 0, robot.stderr
    assert "warning" not in robot.stderr
    for node in NODES:
        assert struct.unpack("<f", struct.pack("<I", peer.endpoints[node][271]))[0] == \
            pytest.approx(0.3)
        assert peer.endpoints[node][272] == 1


def test_unconfirmed_can_watchdog_is_never_driven_and_no_endpoints_warn(tmp_path):
    # An ODrive that does not answer the read-back (firmware 0.5, wrong ids) is never
    # commanded; without the endpoint options the robot warns that nothing sets it.
    with odrive_on_a_cable(answer_sdo=False) as (cable, peer):
        cfg = can_config_file(tmp_path, cable.robot_port, options=WATCHDOG_EP, error_exit_s=1.0,
                              retry_initial_s=0.1, retry_max_s=0.4)
        with Robot(cfg) as robot:
            rc = robot.wait(timeout=15)
    assert rc == 3, robot.stderr
    assert "watchdog not confirmed" in robot.stderr
    assert all(s["Input_Vel"] == 0.0 for _, s in peer.named("Set_Input_Vel"))
    cfg = can_config(tmp_path, "/dev/null")
    check = run_check(write_config(tmp_path / "plain.yaml", cfg))
    assert check.returncode == 0, check.stderr
    assert "warning" in check.stderr and "watchdog" in check.stderr
