"""The recording options of ``formation simulate``: --mcap writes run.mcap beside the
other outputs, --live serves the run over the Foxglove WebSocket protocol."""

from __future__ import annotations

from formation.errors import UserError
from formation.record import require

#: The file --mcap writes in --out.
MCAP_FILE = "run.mcap"


def add_arguments(p) -> None:
    p.add_argument("--mcap", action="store_true",
                   help=f"also write {MCAP_FILE} (ROS 2 schemas, CDR) for Foxglove and ros2 bag")
    p.add_argument("--live", action="store_true",
                   help="after the run, serve it over the Foxglove WebSocket protocol at real-time pace")
    p.add_argument("--port", type=int, default=8765, help="--live: the WebSocket port (default: 8765)")
    p.add_argument("--live-speed", type=float, default=1.0, help="--live: times real time (default: 1)")


def capture_for(args):
    """The simulate() tap when the run is recorded, else None; the missing extra is a
    UserError before the run."""
    if not (args.mcap or args.live):
        return None
    require("mcap", "rosbags", what="--mcap")
    if args.live:
        require("foxglove", what="--live")
        if not 0 <= args.port <= 65535:
            raise UserError(f"--port {args.port}: must be in 0..65535")
        if not args.live_speed > 0:
            raise UserError(f"--live-speed {args.live_speed}: must be > 0")
    from formation.record.capture import Capture  # noqa: PLC0415

    return Capture()


def outputs(args, res, cap, out) -> tuple[list[str], list]:
    """Writes run.mcap if asked; returns the names written and the channels (for --live)."""
    if cap is None:
        return [], []
    from formation.record.mcap_io import write_bag_metadata, write_mcap  # noqa: PLC0415
    from formation.record.sim import run_series  # noqa: PLC0415

    series = run_series(res, cap)
    written = []
    if args.mcap:
        meta = {"scenario": res.scenario.name, "controller": res.controller.get("spec"),
                "seed": res.extra.get("seed"), "period_s": res.scenario.period}
        written.append(write_mcap(out / MCAP_FILE, series, meta).name)
        written.append(write_bag_metadata(out / MCAP_FILE, series).name)   # DIR is a rosbag2 bag too
    return written, series


def serve(args, series) -> None:
    if args.live:
        from formation.record.live import serve as serve_live  # noqa: PLC0415

        n = serve_live(series, args.port, args.live_speed)
        print(f"served {n} messages")
