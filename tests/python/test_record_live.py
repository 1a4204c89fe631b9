"""formation simulate --live: the run served over the Foxglove WebSocket protocol. A raw
WebSocket client (no client library needed) connects, gets the advertised channels
(the same as run.mcap's), subscribes to one and decodes what arrives."""

import base64
import csv
import json
import os
import re
import socket
import struct
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("formation_cpp")
pytest.importorskip("foxglove")
pytest.importorskip("mcap")
pytest.importorskip("rosbags")

import yaml  # noqa: E402
from mcap.reader import make_reader  # noqa: E402

from formation.record import types  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
#: The subprotocol foxglove-sdk's server speaks (Foxglove's app offers it).
SUBPROTOCOL = "foxglove.sdk.v1"


class WsClient:
    """The client side of RFC 6455, just enough: handshake, unmasked server frames in,
    masked text frames out."""

    def __init__(self, port, timeout=20.0):
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                           f"Sec-WebSocket-Protocol: {SUBPROTOCOL}\r\n\r\n").encode())
        self.buf = b""
        while b"\r\n\r\n" not in self.buf:
            self._more()
        head, self.buf = self.buf.split(b"\r\n\r\n", 1)
        self.status = head.split(b"\r\n")[0].decode()

    def _more(self):
        chunk = self.sock.recv(65536)
        if not chunk:
            raise EOFError("the server closed the connection")
        self.buf += chunk

    def _take(self, n):
        while len(self.buf) < n:
            self._more()
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def frame(self):
        b0, b1 = self._take(2)
        n = b1 & 0x7F
        if n == 126:
            n = struct.unpack(">H", self._take(2))[0]
        elif n == 127:
            n = struct.unpack(">Q", self._take(8))[0]
        return b0 & 0x0F, self._take(n)

    def send_json(self, obj):
        data = json.dumps(obj).encode()
        mask = os.urandom(4)
        n = len(data)
        head = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack(">H", n))
        self.sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def close(self):
        self.sock.close()


def test_live_serves_the_runs_channels(tmp_path):
    sc = yaml.safe_load((ROOT / "python/formation/sim/scenarios/diamond.yaml").read_text())
    sc["duration_s"] = 3.0
    (tmp_path / "short.yaml").write_text(yaml.safe_dump(sc))
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (env.get("PYTHONPATH"), str(ROOT / "python")) if p)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "formation", "simulate", str(tmp_path / "short.yaml"),
                             "--out", str(out), "--no-plots", "--mcap", "--live", "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        port = None
        for line in proc.stdout:
            m = re.search(r"ws://127\.0\.0\.1:(\d+)", line)
            if m:
                port = int(m.group(1))
                break
        assert port, proc.stderr.read()
        ws = WsClient(port)
        assert " 101 " in ws.status
        msgs = [ws.frame() for _ in range(2)]
        assert all(op == 1 for op, _ in msgs)
        info, adv = (json.loads(d) for _, d in msgs)
        assert info["op"] == "serverInfo" and adv["op"] == "advertise"
        channels = {c["topic"]: c for c in adv["channels"]}
        cmd = channels["/robot1/formation/command"]
        ws.send_json({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": cmd["id"]}]})
        got = []
        while len(got) < 3:
            op, data = ws.frame()
            if op == 2 and data[0] == 1:     # binary MessageData: op, subscription, log time, payload
                sub, log_time = struct.unpack_from("<IQ", data, 1)
                assert sub == 7
                got.append((log_time, types.deserialize(data[13:], cmd["schemaName"])))
        ws.close()
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 0, stderr
    with (out / "run.mcap").open("rb") as fh:
        summary = make_reader(fh).get_summary()
    want = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert {t: c["schemaName"] for t, c in channels.items()} == want
    assert all(c["encoding"] == "cdr" and c["schemaEncoding"] == "ros2msg" for c in channels.values())
    assert f"served {summary.statistics.message_count} messages" in stdout
    with (out / "timeseries.csv").open() as fh:
        rows = {round(float(r["t_s"]) * 1e9): r for r in csv.DictReader(fh)}
    for log_time, m in got:
        assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == log_time
        assert m.twist.linear.x == pytest.approx(float(rows[log_time]["r1_cmd_v_m_s"]), rel=2e-5, abs=1e-6)


def test_port_out_of_range_is_a_one_line_error(tmp_path, capsys):
    from formation.cli import main

    assert main(["simulate", "exp1", "--out", str(tmp_path), "--live", "--port", "70000"]) == 2
    assert "--port 70000" in capsys.readouterr().err
