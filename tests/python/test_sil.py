"""`formation sil`: the real formation-robot binaries in closed loop (issue 25, section 2).

The emulated ODrive is checked frame by frame against python-can's SLCAN and the official
CANSimple DBC (cantools); the runs use the binary of FORMATION_BUILD_DIR, loopback DDS and
the kinematic world, and are short: exp1 for 10 s simulated, a column of three with a
silent ODrive, a robot that dies mid-run, and Ctrl-C.
"""
from __future__ import annotations

import json
import os
import pty
import signal
import struct
import subprocess
import sys
import time
import tty
from pathlib import Path

import pytest

from robot_helpers import dds_domain, robot_binary
from test_robot_can import odrive_dbc

can = pytest.importorskip("can")

from formation.sil import odrive_emulator as emu  # noqa: E402

CHAIN = """name: chain
description: three robots in a column (the SIL fault test)
duration_s: 13
leader:
  id: 1
  path:
    - {type: line, speed_m_s: 0.3, duration_s: 13}
formation: {shape: column, ids: [1, 2, 3], spacing_m: 0.9}
initial:
  in_formation: {offset_m: 0.1}
"""


# -- the emulated ODrive, against python-can and the DBC -----------------------------------

class Link:
    """python-can's SLCAN bus on one end of a pty, the emulator on the other."""

    def __init__(self, **kw):
        self.master, slave = pty.openpty()
        tty.setraw(self.master)
        tty.setraw(slave)
        os.set_blocking(self.master, False)
        self.slave = slave
        self.emu = emu.OdriveEmulator(nodes=(3, 4), fd=self.master, **kw)
        self.bus = can.Bus(interface="slcan", channel=os.ttyname(slave), bitrate=500000, sleep_after_open=0)
        self.db = odrive_dbc()
        self.t = 0.0

    def send(self, name, node, **sig):
        msg = self.db.get_message_by_name(f"Axis{node}_{name}")
        data = msg.encode(sig) if sig else b""
        self.bus.send(can.Message(arbitration_id=msg.frame_id, data=data, is_extended_id=False))
        deadline = time.monotonic() + 2.0
        before = self.emu.stats.frames_in
        while self.emu.stats.frames_in == before and time.monotonic() < deadline:
            self.emu.poll(self.t)
            time.sleep(0.005)
        self.emu.flush()

    def advance(self, dt):
        self.t += dt
        self.emu.advance(self.t)
        self.emu.flush()

    def receive(self, timeout=0.5):
        """Every frame the emulator sent, decoded by the DBC: [(name, signals)]."""
        out = []
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.bus.recv(0.05)
            if m is None:
                if out:
                    break
                continue
            msg = self.db.get_message_by_frame_id(m.arbitration_id)
            out.append((msg.name, msg.decode(m.data, decode_choices=False)))
        return out

    def close(self):
        self.bus.shutdown()
        os.close(self.master)
        os.close(self.slave)


@pytest.fixture
def link():
    lk = Link()
    yield lk
    lk.close()


def test_slcan_records_round_trip():
    rec = emu.slcan_encode(0x06D, struct.pack("<ff", 2.5, 0.0))
    assert rec == b"t06D80000204000000000\r"   # node 3 Set_Input_Vel(2.5), FIELD_NOTES
    assert emu.slcan_decode(rec[:-1]) == (0x06D, struct.pack("<ff", 2.5, 0.0))
    for bad in (b"", b"O", b"t06", b"t80080000000000000000", b"t06D9", b"t06D2zz00", b"T0000000D0"):
        assert emu.slcan_decode(bad) is None
    with pytest.raises(ValueError):
        emu.slcan_encode(0x800, b"")


def test_heartbeats_and_closed_loop_decode_with_the_dbc(link):
    link.advance(0.1)
    got = link.receive()
    hb = {n: s for n, s in got if n.endswith("Heartbeat")}
    assert set(hb) == {"Axis3_Heartbeat", "Axis4_Heartbeat"}
    assert hb["Axis3_Heartbeat"]["Axis_State"] == emu.AXIS_STATE_IDLE
    link.send("Set_Axis_State", 3, Axis_Requested_State=emu.AXIS_STATE_CLOSED_LOOP)
    link.send("Set_Input_Vel", 3, Input_Vel=1.25, Input_Torque_FF=0.0)
    assert link.emu.driven() == (1.25, 0.0)     # axis 4 still idle: not driven
    link.advance(0.1)
    got = dict(link.receive())
    assert got["Axis3_Heartbeat"]["Axis_State"] == emu.AXIS_STATE_CLOSED_LOOP
    assert got["Axis4_Heartbeat"]["Axis_State"] == emu.AXIS_STATE_IDLE
    assert "Axis3_Get_Encoder_Estimates" in got


def test_watchdog_expiry_idles_the_axis_until_errors_are_cleared(link):
    link.send("RxSdo", 3, Opcode=1, Endpoint_ID=emu.WATCHDOG_TIMEOUT_ENDPOINT, Reserved=0,
              Value=struct.unpack("<I", struct.pack("<f", 0.3))[0])
    link.send("RxSdo", 3, Opcode=1, Endpoint_ID=emu.ENABLE_WATCHDOG_ENDPOINT, Reserved=0, Value=1)
    link.send("RxSdo", 3, Opcode=0, Endpoint_ID=emu.WATCHDOG_TIMEOUT_ENDPOINT, Reserved=0, Value=0)
    sdo = [s for n, s in link.receive() if n == "Axis3_TxSdo"]
    assert sdo and struct.unpack("<f", struct.pack("<I", sdo[0]["Value"]))[0] == pytest.approx(0.3)
    link.send("Set_Axis_State", 3, Axis_Requested_State=emu.AXIS_STATE_CLOSED_LOOP)
    link.send("Set_Input_Vel", 3, Input_Vel=2.0, Input_Torque_FF=0.0)
    link.advance(0.2)
    assert link.emu.driven()[0] == 2.0
    link.advance(0.2)      # 0.4 s without a set-point > 0.3 s
    assert link.emu.driven()[0] == 0.0
    hb = dict(link.receive())["Axis3_Heartbeat"]
    assert hb["Axis_Error"] == emu.AXIS_ERROR_WATCHDOG and hb["Axis_State"] == emu.AXIS_STATE_IDLE
    link.send("Set_Axis_State", 3, Axis_Requested_State=emu.AXIS_STATE_CLOSED_LOOP)
    assert link.emu.axes[0].state == emu.AXIS_STATE_IDLE     # refused with an error
    link.send("Clear_Errors", 3, **({"Identify": 0} if "Identify" in [
        s.name for s in link.db.get_message_by_name("Axis3_Clear_Errors").signals] else {}))
    link.send("Set_Axis_State", 3, Axis_Requested_State=emu.AXIS_STATE_CLOSED_LOOP)
    assert link.emu.axes[0].state == emu.AXIS_STATE_CLOSED_LOOP and link.emu.axes[0].error == 0


def test_a_silenced_odrive_sends_nothing_and_drives_nothing(link):
    link.send("Set_Axis_State", 3, Axis_Requested_State=emu.AXIS_STATE_CLOSED_LOOP)
    link.send("Set_Input_Vel", 3, Input_Vel=1.0, Input_Torque_FF=0.0)
    link.emu.silence()
    link.advance(0.5)
    assert link.receive(0.3) == []
    assert link.emu.driven() == (0.0, 0.0)


# -- SIL runs ------------------------------------------------------------------------------

def sil(tmp_path: Path, *args, binary=None, wait=True, timeout=240):
    env = dict(os.environ, MPLBACKEND="Agg")
    argv = [sys.executable, "-m", "formation", "sil", *args, "--robot-binary", str(binary or robot_binary()),
            "--domain", str(dds_domain()), "--no-progress"]
    if not wait:
        return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                                cwd=tmp_path)
    return subprocess.run(argv, capture_output=True, text=True, timeout=timeout, env=env, cwd=tmp_path)


def processes_of(out: Path) -> list[int]:
    """Processes whose command line names the run's directory (robots, the world)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if str(out) in cmd and "formation sil" not in cmd and " sil " not in cmd:
            pids.append(int(d.name))
    return pids


def robot_log(out: Path, ns: str):
    lines = [json.loads(x) for x in (out / "robots" / f"{ns}.jsonl").read_text().splitlines() if x.strip()]
    return [x for x in lines if "event" not in x], [x for x in lines if "event" in x]


def test_sil_exp1_forms_with_vision_in_the_loop(tmp_path):
    out = tmp_path / "run_exp1"
    r = sil(tmp_path, "exp1", "--out", str(out), "--duration", "10")
    assert r.returncode == 0, r.stderr + r.stdout
    for f in ("metrics.json", "timeseries.csv", "overview.png", "run.gif", "scenario.yaml",
              "robots/robot1.jsonl", "robots/robot2.jsonl", "configs/robot2.yaml"):
        assert (out / f).is_file(), f
    m = json.loads((out / "metrics.json").read_text())
    f = m["followers"][0]
    assert f["settle_time_s"] is not None and f["last_half_rms_e_l_m"] < 0.03
    assert m["team"]["collisions"] == 0
    assert [rb["exit_code"] for rb in m["sil"]["robots"]] == [0, 0]
    assert [rb["end"] for rb in m["sil"]["robots"]] == ["duration", "duration"]
    periods, _ = robot_log(out, "robot2")
    assert len(periods) == 100
    # the follower's eight cameras came over DDS each period, and its detector read them
    assert sum(p["frames"] == 8 for p in periods) >= 95
    assert sum(p["leader"]["seen"] for p in periods) >= 90
    assert m["sil"]["odrives"][1]["frames_in"] >= 200       # two set-points a period
    assert processes_of(out) == []
    assert "SIL exp1" in r.stdout


def test_sil_fault_silent_odrive(tmp_path):
    (tmp_path / "chain.yaml").write_text(CHAIN)
    out = tmp_path / "run_fault"
    r = sil(tmp_path, "chain.yaml", "--out", str(out), "--fault", "odrive_silent:2@6", "--no-gif",
            "--cameras", "one")   # the column: each leader straight ahead
    assert r.returncode == 0, r.stderr + r.stdout
    m = json.loads((out / "metrics.json").read_text())
    fr = m["sil"]["faults"][0]
    rr = fr["robot_reaction"]
    assert rr["as_documented"], rr
    assert rr["exit_code"] == 3 and rr["reconnect_attempts"] >= 1 and rr["zero_commanded_after_fault"]
    # the heartbeat timeout (0.5 s) first, exit 3 once the episode is older than error_exit_s
    assert 6.4 <= rr["first_error_s"] <= 7.0 and rr["driver_failed_s"] >= rr["first_error_s"] + 5.0
    below = fr["followers_of_faulted"]["3"]
    assert below["stopped_safely"] and below["final_speed_m_s"] < 0.02
    assert fr["others_stopped_safely"]
    assert m["team"]["collisions"] == 0
    exits = {rb["id"]: rb["exit_code"] for rb in m["sil"]["robots"]}
    assert exits == {1: 0, 2: 3, 3: 0}
    _, events = robot_log(out, "robot2")
    assert [e for e in events if e["event"] == "stop"][0]["detail"] == "driver"
    assert "as docs/deployment.md says" in r.stdout and "stopped safely" in r.stdout


def test_a_robot_that_dies_ends_the_run_and_is_named(tmp_path):
    real = robot_binary()
    wrapper = tmp_path / "robot-wrapper.sh"
    # robot 2 is killed 3 s into its run: the others and the world must be ended too
    wrapper.write_text(f"""#!/bin/sh
case "$*" in
  *--check*) exec "{real}" "$@" ;;
  *robot2.yaml*) exec timeout -s KILL 3 "{real}" "$@" ;;
  *) exec "{real}" "$@" ;;
esac
""")
    wrapper.chmod(0o755)
    out = tmp_path / "run_dies"
    r = sil(tmp_path, "exp1", "--out", str(out), "--duration", "30", "--no-plots", binary=wrapper)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "robot 2 (robot2) failed: exit code" in r.stderr
    assert "Traceback" not in r.stderr
    time.sleep(0.5)
    assert processes_of(out) == []


def test_ctrl_c_stops_every_process(tmp_path):
    out = tmp_path / "run_int"
    p = sil(tmp_path, "exp1", "--out", str(out), "--duration", "60", "--no-plots", wait=False)
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end and not (out / "robots" / "robot2.jsonl").is_file():
            time.sleep(0.2)
        assert (out / "robots" / "robot2.jsonl").is_file(), "the robots never started"
        time.sleep(1.0)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode in (1, 130), err
    assert "interrupted" in err and "Traceback" not in err
    time.sleep(0.5)
    assert processes_of(out) == []


def test_bad_fault_and_missing_robot_are_clear_errors(tmp_path):
    r = sil(tmp_path, "exp1", "--out", str(tmp_path / "x"), "--fault", "odrive_silent:9@2")
    assert r.returncode == 2 and "no robot 9 in exp1" in r.stderr
    r = sil(tmp_path, "exp1", "--out", str(tmp_path / "x"), "--fault", "melt:2@2")
    assert r.returncode == 2 and "unknown fault 'melt'" in r.stderr
    r = sil(tmp_path, "exp1", "--out", str(tmp_path / "x"), binary=tmp_path / "nope")
    assert r.returncode == 2 and "formation-robot not found" in r.stderr


def test_an_installed_package_needs_no_checkout(tmp_path, monkeypatch):
    """Installed without the repository, SIL uses its copies of apps/config's loopback
    Cyclone config and mark: they must stay the same as those files."""
    import formation_cpp as fc
    from formation.sil import runner

    repo = Path(__file__).resolve().parents[2] / "apps" / "config"
    assert (repo / "cyclone_lo.xml").read_text() == runner.LOOPBACK_CYCLONE_XML
    ours, default = fc.MarkSpec.from_json(str(repo / "mark.json")), fc.MarkSpec()
    for k in ("radius_m", "height_m", "base_height_m", "texture_width_px", "texture_height_px",
              "azimuth_design", "fine_periods"):
        assert getattr(ours, k) == getattr(default, k), k
    monkeypatch.setattr(runner, "REPO_CONFIG_DIR", tmp_path / "no_checkout")
    path, _ = runner.sil_cyclone_config(tmp_path)
    text = path.read_text()
    assert '<NetworkInterface name="lo"' in text and "<SocketReceiveBufferSize" in text
    assert runner.mark_spec().radius_m == default.radius_m
