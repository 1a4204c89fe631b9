"""Helpers for the integration tests that run the real `formation-robot` binary.

The binary is found through FORMATION_BUILD_DIR (the CMake build directory; the binary is
$FORMATION_BUILD_DIR/apps/formation-robot). A missing binary fails the test: it is not a
reason to skip. Everything networked is on loopback, every wait is bounded.
"""
from __future__ import annotations

import json
import os
import pty
import select
import signal
import subprocess
import threading
import time
import tty
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
EXAMPLE_CONFIG_DIR = REPO / "apps" / "config"


def robot_binary() -> Path:
    build = os.environ.get("FORMATION_BUILD_DIR")
    if not build:
        pytest.fail("FORMATION_BUILD_DIR is not set: point it at the CMake build directory "
                    "(e.g. build/cpp) that built apps/formation-robot")
    exe = Path(build) / "apps" / "formation-robot"
    if not exe.is_file() or not os.access(exe, os.X_OK):
        pytest.fail(f"{exe} is not built: cmake --build {build} --target formation-robot")
    return exe


def sil_configs(sc, tmp: Path, layout: str = "all_round") -> list:
    """Every robot's config of scenario `sc` written under tmp/configs as `formation sil`
    writes them (cameras from backends.camera_setup(sc, layout), loopback Cyclone DDS,
    the shipped mark); returns the robots' configs.RobotPlan list."""
    import formation_cpp as fc
    from formation.sil import backends, configs, runner

    model, _, per_follower = backends.camera_setup(sc, layout)
    plans = []
    for rid in sc.robot_ids:
        ns = f"robot{rid}"
        cams = [(name, m, f"/{ns}/{name}/image_raw") for name, m in per_follower.get(rid, [])]
        plans.append(configs.RobotPlan(rid, "leader" if rid == sc.leader_id else "follower", ns, "/dev/null",
                                       tmp / f"{ns}.yaml", tmp / f"{ns}.jsonl", cams))
    cyclone, _ = runner.sil_cyclone_config(tmp)
    configs.write_configs(sc, plans, tmp, domain=0, cyclone_xml=cyclone,
                          spec=fc.MarkSpec.from_json(str(REPO / "apps" / "config" / "mark.json")),
                          camera_model=model, drive=backends.drive_of(sc))
    return plans


def write_config(path: Path, cfg: dict) -> Path:
    """YAML is a superset of JSON: a dict written as JSON is a valid robot config."""
    path.write_text(json.dumps(cfg, indent=2))
    return path


def leader_config(tmp: Path, **over) -> dict:
    cfg = {
        "robot": {"id": 1, "role": "leader", "period_s": 0.05},
        "leader": {"source": "script", "loop": False,
                   "script": [{"v": 0.3, "omega": 0.2, "duration_s": 30.0}]},
        "limits": {"v_min": 0.0, "v_max": 0.5, "omega_max": 1.0, "a_max": 0.5, "alpha_max": 2.0},
        "drive": {"driver": "null", "wheel_radius_m": 0.05, "wheel_separation_m": 0.3,
                  "max_wheel_turns_s": 5.0, "direction": [1, -1]},
        "communication": {"enabled": False},
        "log": {"path": str(tmp / "robot.jsonl"), "flush_interval_s": 0.2},
    }
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(cfg.get(k), dict):
            cfg[k] = {**cfg[k], **v}
        else:
            cfg[k] = v
    return cfg


def dds_domain() -> int:
    """A domain id of its own per test process, so that parallel runs do not cross-talk."""
    return 100 + os.getpid() % 100


def cyclone_config(tmp: Path, name: str = "cyclone_lo.xml", trace: Path | None = None,
                   loss_permille: int = 0) -> Path:
    """Cyclone DDS restricted to lo (FIELD_NOTES): no multicast, peer 127.0.0.1, warnings
    traced to `trace` (default tmp/cyclonedds.log); loss_permille > 0 makes every
    participant of this config drop that many of its outgoing packets per thousand
    (Cyclone's test option, for the soak)."""
    p = tmp / name
    loss = (f"<Internal><Test><XmitLossiness>{loss_permille}</XmitLossiness></Test></Internal>\n    "
            if loss_permille > 0 else "")
    p.write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface name="lo" multicast="false"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
      <Peers><Peer address="127.0.0.1"/></Peers>
    </Discovery>
    {loss}<Tracing><Verbosity>warning</Verbosity><OutputFile>{trace or tmp / "cyclonedds.log"}</OutputFile></Tracing>
  </Domain>
</CycloneDDS>
""")
    return p


class Robot:
    """The binary as a child process; stop() sends SIGTERM and waits (bounded)."""

    def __init__(self, config: Path, *args: str, env: dict | None = None):
        self._start(config, [str(robot_binary()), "--config", str(config), *args], env)

    def _start(self, config: Path, argv: list[str], env: dict | None):
        """Starts `argv` (the robot's command line) with `env` added to this environment."""
        self.config = config
        self.args = argv
        full_env = dict(os.environ)
        full_env.update(env or {})
        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     env=full_env, text=True)
        self.stdout = ""
        self.stderr = ""

    def stop(self, sig=signal.SIGTERM, timeout=10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        return self.wait(timeout)

    def wait(self, timeout=20.0) -> int:
        try:
            out, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, err = self.proc.communicate()
            pytest.fail(f"formation-robot did not exit within {timeout} s; stderr:\n{err}")
        self.stdout += out or ""
        self.stderr += err or ""
        return self.proc.returncode

    def alive(self) -> bool:
        return self.proc.poll() is None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate()


def read_log(path: Path) -> tuple[list[dict], list[dict]]:
    """(period lines, event lines) of a JSON-lines log. A last line without its newline is
    one the robot is still writing (the tests poll the log of a running binary) and is left
    for the next read; every complete line must parse."""
    periods, events = [], []
    text = path.read_text()
    lines = text.split("\n")
    lines.pop()  # "" after the last newline, or the line still being written
    for line in lines:
        if not line.strip():
            continue
        rec = json.loads(line)
        (events if "event" in rec else periods).append(rec)
    return periods, events


def wait_for(pred, timeout: float, step: float = 0.05) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(step)
    return bool(pred())


def run_check(config: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(robot_binary()), "--config", str(config), "--check"],
                          capture_output=True, text=True, timeout=30)


class PtyBridge:
    """Two pseudo-terminals joined back to back, like a null-modem cable (what socat does).

    The robot opens `robot_port`, the Python peer (pyserial, python-can slcan) opens
    `peer_port`: both are ordinary /dev/pts/N device paths. Every master is raw (otherwise
    the line discipline turns \\r into \\n). unplug() drops the cable: both masters close,
    so the robot sees a hang-up, as with a USB adapter pulled out.
    """

    def __init__(self):
        self._a_master, a_slave = pty.openpty()
        self._b_master, b_slave = pty.openpty()
        for fd in (self._a_master, self._b_master, a_slave, b_slave):
            tty.setraw(fd)
        self.robot_port = os.ttyname(a_slave)
        self.peer_port = os.ttyname(b_slave)
        # Keep the slaves open until the ends have opened theirs: a pty whose slave was
        # never opened, or was closed by everyone, reads EIO on the master.
        self._slaves = [a_slave, b_slave]
        self.robot_bytes = bytearray()  # everything the robot wrote
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        pair = {self._a_master: self._b_master, self._b_master: self._a_master}
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select(list(pair), [], [], 0.05)
            except (OSError, ValueError):
                return
            for fd in ready:
                try:
                    data = os.read(fd, 4096)
                except OSError:
                    continue  # EIO while an end is closed: nothing to copy
                if fd == self._a_master:
                    self.robot_bytes.extend(data)
                try:
                    os.write(pair[fd], data)
                except OSError:
                    pass

    def unplug(self):
        self._stop.set()
        self._thread.join(timeout=2)
        for fd in (self._a_master, self._b_master, *self._slaves):
            try:
                os.close(fd)
            except OSError:
                pass
        self._slaves = []

    def close(self):
        if not self._stop.is_set():
            self.unplug()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class NetNamespace:
    """A network namespace of its own (`ip netns add`, lo up): what runs in it with
    `exec_args()` reaches nothing outside, and nothing outside reaches it. Root only;
    `NetNamespace.unavailable()` says why not, for a skip."""

    def __init__(self, tag: str):
        self.name = f"formation-{tag}-{os.getpid()}"

    @staticmethod
    def unavailable() -> str | None:
        if os.geteuid() != 0:
            return "network namespaces need root (ip netns add)"
        probe = f"formation-probe-{os.getpid()}"
        r = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
        if r.returncode != 0:
            return f"ip netns add failed: {r.stderr.strip() or r.returncode}"
        subprocess.run(["ip", "netns", "delete", probe], capture_output=True)
        return None

    def exec_args(self, *args: str) -> list[str]:
        return ["ip", "netns", "exec", self.name, *args]

    def __enter__(self):
        subprocess.run(["ip", "netns", "delete", self.name], capture_output=True)
        subprocess.run(["ip", "netns", "add", self.name], check=True)
        subprocess.run(self.exec_args("ip", "link", "set", "lo", "up"), check=True)
        return self

    def __exit__(self, *exc):
        subprocess.run(["ip", "netns", "delete", self.name], capture_output=True)


class NetnsRobot(Robot):
    """Robot, started inside a NetNamespace (`ip netns exec` execs the binary: the
    process is the robot itself, so signals reach it)."""

    def __init__(self, netns: NetNamespace, config: Path, *args: str, env: dict | None = None):
        self._start(config, netns.exec_args(str(robot_binary()), "--config", str(config), *args),
                    env)


class OdriveAsciiEmulator:
    """An ODrive on the far end of a serial cable, speaking its ASCII protocol (pyserial).

    It keeps per axis what the driver relies on: `w axisN.requested_state 8` enters closed
    loop unless the axis has an error, `v`/`u` feed the watchdog that
    `w axisN.config.watchdog_timeout` / `enable_watchdog 1` arm (expiry: error 0x800 and
    idle, as firmware 0.5 does), `r axisN.current_state` and `r axisN.error` are answered,
    anything else read answers `invalid property`, and `sc` clears errors unless
    `persistent_error` holds them. `reading = False` makes it stop reading the cable
    altogether (a hung ODrive, a peer that no longer takes data)."""

    WATCHDOG_ERROR = 0x800

    def __init__(self, port: str, baud: int = 115200):
        import serial  # pyserial: only the tests that need an ODrive import it
        self.ser = serial.Serial(port, baud, timeout=0.01)
        self.lines: list[str] = []  # every line received, in order, without checksums
        self.state = {0: 1, 1: 1}
        self.error = {0: 0, 1: 0}
        self.persistent_error = {0: 0, 1: 0}
        self.watchdog = {0: 0.0, 1: 0.0}  # [s] 0: disabled
        self.fed = {0: 0.0, 1: 0.0}
        self.reading = True
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def trip_watchdog(self, axis: int):
        with self._lock:
            self.error[axis] |= self.WATCHDOG_ERROR
            self.state[axis] = 1

    def write_raw(self, data: bytes):
        self.ser.write(data)

    def velocities(self, axis: int) -> list[float]:
        out = []
        for line in list(self.lines):
            f = line.split()
            if len(f) >= 3 and f[0] == "v" and f[1] == str(axis):
                out.append(float(f[2]))
        return out

    def _answer(self, text: str, with_checksum: bool):
        if with_checksum:
            c = 0
            for ch in text.encode():
                c ^= ch
            text = f"{text} *{c}"
        self.ser.write((text + "\n").encode())

    def _handle(self, raw: str):
        line, with_checksum = raw, False
        if "*" in raw:
            line, with_checksum = raw[:raw.rindex("*")].rstrip(), True
        self.lines.append(line)
        f = line.split()
        if not f:
            return
        now = time.monotonic()
        with self._lock:
            if f[0] in ("v", "u") and len(f) >= 2 and f[1] in ("0", "1"):
                self.fed[int(f[1])] = now
            elif f[0] == "sc":
                for a in (0, 1):
                    self.error[a] = self.persistent_error[a]
            elif f[0] == "w" and len(f) == 3 and f[1].startswith("axis"):
                axis, prop = int(f[1][4]), f[1][6:]
                if prop == "requested_state":
                    if f[2] == "8" and self.error[axis] == 0:
                        self.state[axis] = 8
                        self.fed[axis] = now
                    elif f[2] == "1":
                        self.state[axis] = 1
                elif prop == "config.watchdog_timeout":
                    self.watchdog[axis] = float(f[2])
                elif prop == "config.enable_watchdog" and f[2] == "0":
                    self.watchdog[axis] = 0.0
            elif f[0] == "r" and len(f) == 2:
                prop = f[1]
                if prop.startswith("axis") and prop[5:] == ".current_state":
                    self._answer(str(self.state[int(prop[4])]), with_checksum)
                elif prop.startswith("axis") and prop[5:] == ".error":
                    self._answer(str(self.error[int(prop[4])]), with_checksum)
                else:
                    self._answer("invalid property", with_checksum)

    def _run(self):
        buf = b""
        while not self._stop.is_set():
            now = time.monotonic()
            with self._lock:
                for a in (0, 1):
                    e = self.persistent_error[a]
                    if e:
                        self.error[a] |= e
                        self.state[a] = 1
                    if self.watchdog[a] > 0 and self.state[a] == 8 and \
                            now - self.fed[a] > self.watchdog[a]:
                        self.error[a] |= self.WATCHDOG_ERROR
                        self.state[a] = 1
            if not self.reading:
                time.sleep(0.01)
                continue
            try:
                buf += self.ser.read(4096)
            except Exception:  # noqa: BLE001  the cable was pulled: the ODrive is gone
                return
            *done, buf = buf.split(b"\n")
            for d in done:
                self._handle(d.decode(errors="replace").rstrip("\r"))

    def close(self):
        self._stop.set()
        self._t.join(timeout=2)
        self.ser.close()
