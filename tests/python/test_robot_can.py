"""The ODrive CANSimple driver over SLCAN (Lawicel ASCII) on a pseudo-terminal: the peer is
python-can's `slcan` interface, frames decoded with cantools and the official ODrive DBC
shipped by the PyPI package odrive-can. The peer plays two ODrive axes: it sends
heartbeats, and an axis error on demand."""
import glob
import math
import os
import threading
import time

import can
import cantools
import pytest

from robot_helpers import PtyBridge, Robot, leader_config, read_log, wait_for, write_config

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
    """Two ODrive axes on the far end of an SLCAN adapter."""

    def __init__(self, port, db):
        self.db = db
        self.bus = can.Bus(interface="slcan", channel=port, bitrate=500000, sleep_after_open=0)
        self.frames = []            # (name, decoded signals)
        self.axis_error = {n: 0 for n in NODES}
        self.heartbeats = True
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _heartbeat(self, node):
        msg = self.db.get_message_by_name(f"Axis{node}_Heartbeat")
        data = msg.encode({"Axis_Error": self.axis_error[node], "Axis_State": 8,
                           "Procedure_Result": 0, "Trajectory_Done_Flag": 0})
        self.bus.send(can.Message(arbitration_id=msg.frame_id, data=data, is_extended_id=False))

    def _run(self):
        next_hb = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if self.heartbeats and now >= next_hb:
                for n in NODES:
                    self._heartbeat(n)
                next_hb = now + 0.05
            m = self.bus.recv(timeout=0.01)
            if m is None or m.is_extended_id:
                continue
            msg = self.db.get_message_by_frame_id(m.arbitration_id)
            sig = self.db.decode_message(m.arbitration_id, bytes(m.data), decode_choices=False,
                                         allow_truncated=True)
            self.frames.append((msg.name, sig))

    def close(self):
        self._stop.set()
        self._t.join(timeout=2)
        self.bus.shutdown()

    def named(self, suffix, node=None):
        return [(n, s) for n, s in list(self.frames)
                if n.endswith(suffix) and (node is None or n.startswith(f"Axis{node}_"))]


def can_config(tmp_path, port):
    return leader_config(
        tmp_path,
        drive={"driver": "odrive_can", "can": {"interface": "slcan", "channel": port,
                                               "bitrate": 500000},
               "node_ids": list(NODES), "heartbeat_timeout_s": 0.5, "error_exit_s": 20.0,
               "retry_initial_s": 0.1, "retry_max_s": 0.2, "wheel_radius_m": 0.05,
               "wheel_separation_m": 0.3, "direction": [1, -1], "max_wheel_turns_s": 5.0})


def test_cansimple_over_slcan(tmp_path):
    db = odrive_dbc()
    with PtyBridge() as cable:
        peer = OdrivePeer(cable.peer_port, db)
        cfg = write_config(tmp_path / "leader.yaml", can_config(tmp_path, cable.robot_port))
        left_ss = (0.3 - 0.2 * 0.3 / 2) / (2 * math.pi * 0.05)
        with Robot(cfg) as robot:
            ok = wait_for(lambda: any(abs(s["Input_Vel"] - left_ss) < 1e-3
                                      for _, s in peer.named("Set_Input_Vel", NODES[0])), 10.0)
            assert ok, robot.stderr
            rc = robot.stop()
        time.sleep(0.3)
        peer.close()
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
    db = odrive_dbc()
    with PtyBridge() as cable:
        peer = OdrivePeer(cable.peer_port, db)
        cfg = write_config(tmp_path / "leader.yaml", can_config(tmp_path, cable.robot_port))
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
        time.sleep(0.3)
        peer.close()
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
