"""The channels of a run served over the Foxglove WebSocket protocol (foxglove-sdk), at
the pace they were recorded, for someone watching in a browser or Foxglove's app.

The server advertises every channel at once; a viewer that connects late misses what was
sent before it came, so the one-off messages (/tf_static) are sent again every
RESEND_S."""

from __future__ import annotations

import sys
import time

import numpy as np

from formation.errors import UserError
from formation.record import types
from formation.record.channels import Series

#: [s] between two sendings of the channels a late viewer still needs (/tf_static).
RESEND_S = 1.0
RESEND_TOPICS = {"/tf_static"}


class LiveServer:
    """A Foxglove WebSocket server with one channel per Series, in its own context."""

    def __init__(self, series: list[Series], host: str = "127.0.0.1", port: int = 8765):
        import foxglove  # noqa: PLC0415

        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(name="formation", host=host, port=port, context=self.context)
        except Exception as exc:  # noqa: BLE001 (the port is taken, or the host cannot bind)
            raise UserError(f"--port {port}: cannot serve on {host}:{port}: {exc}") from None
        self.series = series
        self.channels = []
        for s in series:
            schema = foxglove.Schema(name=s.typename, encoding="ros2msg", data=types.schema_text(s.typename))
            self.channels.append(foxglove.Channel(s.topic, schema=schema, message_encoding="cdr",
                                                  context=self.context))

    @property
    def port(self) -> int:
        return self.server.port

    def play(self, speed: float = 1.0, clock=time.monotonic, sleep=time.sleep) -> int:
        """Sends every message when its stamp comes (``speed`` times real time); returns
        how many were sent."""
        stamps = np.concatenate([s.stamps for s in self.series]) if self.series else np.zeros(0, np.int64)
        which = np.repeat(np.arange(len(self.series)), [len(s) for s in self.series])
        index = np.concatenate([np.arange(len(s)) for s in self.series]) if self.series else which
        order = np.argsort(stamps, kind="stable")
        resend = [k for k, s in enumerate(self.series) if s.topic in RESEND_TOPICS and len(s)]
        t0, sent, next_resend = clock(), 0, RESEND_S
        for i in order.tolist():
            t_run = stamps[i] / 1e9
            while (wait := t0 + t_run / speed - clock()) > 0:
                sleep(min(wait, 0.05))
            if t_run >= next_resend:
                for k in resend:
                    self.channels[k].log(self.series[k].payloads[-1], log_time=int(stamps[i]))
                next_resend = t_run + RESEND_S
            self.channels[which[i]].log(self.series[which[i]].payloads[index[i]], log_time=int(stamps[i]))
            sent += 1
        return sent

    def stop(self) -> None:
        self.server.stop()


def serve(series: list[Series], port: int, speed: float = 1.0, out=sys.stdout) -> int:
    server = LiveServer(series, port=port)
    print(f"serving the run on ws://127.0.0.1:{server.port} (Foxglove: Open connection -> Foxglove "
          f"WebSocket); Ctrl-C stops", file=out, flush=True)
    try:
        return server.play(speed)
    finally:
        server.stop()
