"""``formation log``: a robot's JSON-line log converted to MCAP, and plotted."""

from __future__ import annotations

import sys
from pathlib import Path

from formation.errors import UserError


def register(subparsers) -> None:
    p = subparsers.add_parser("log", help="robot logs: convert to MCAP, plot",
                              description="Work with formation-robot's JSON-line logs (and MCAP recordings).")
    sub = p.add_subparsers(dest="log_command", metavar="SUBCOMMAND")
    c = sub.add_parser("convert", help="a JSON-line log to MCAP (the channels formation simulate --mcap writes)",
                       description="Convert a formation-robot JSON-line log into an MCAP file with ROS 2 schemas "
                                   "(the channels of docs/simulator.md, 'Recording and Foxglove').")
    c.add_argument("log", help="the robot's JSON-line log (log.path)")
    c.add_argument("--out", required=True, help="the MCAP file to write")
    _common(c)
    c.set_defaults(func=cmd_convert)
    q = sub.add_parser("plot", help="errors, velocities, safety states and loop times of a run",
                       description="Plot a robot's JSON-line log or an MCAP recording (of a robot or of formation "
                                   "simulate --mcap) into DIR/log_overview.png.")
    q.add_argument("log", help="a JSON-line log or an .mcap file")
    q.add_argument("--out", required=True, help="output directory (created)")
    _common(q)
    q.set_defaults(func=cmd_plot)
    y = sub.add_parser("layout", help="a Foxglove layout for a team's recordings",
                       description="Write a Foxglove layout (Layouts -> Import from file) for robots with the given "
                                   "namespaces: 3D scene, e_l and e_phi of the followers, speeds, safety states.")
    y.add_argument("--ns", required=True, help="comma-separated namespaces, leader first (robot1,robot2,...)")
    y.add_argument("--out", required=True, help="the JSON file to write")
    y.set_defaults(func=cmd_layout)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _common(p):
    p.add_argument("--config", help="the robot's config (YAML/TOML): slot and leader for the formation errors, "
                                    "camera mounts for /tf_static")
    p.add_argument("--ns", help="the robot's namespace (default: from the log's start line or --config)")


def _load(args):
    from formation.record.convert import read_config, read_log  # noqa: PLC0415

    cfg = read_config(args.config) if args.config else None
    log = read_log(args.log, args.ns or (cfg.ns if cfg else None))
    return log, cfg


def cmd_convert(args) -> int:
    from formation.record import require  # noqa: PLC0415

    require("mcap", "rosbags", what="formation log convert")
    out = Path(args.out)
    if out.is_dir():
        raise UserError(f"--out {out}: is a directory; give the .mcap file to write")
    log, cfg = _load(args)
    from formation.record.convert import log_series  # noqa: PLC0415
    from formation.record.mcap_io import write_mcap  # noqa: PLC0415

    series = log_series(log, cfg)
    write_mcap(out, series, {"source": str(Path(args.log).name), "robot": log.ns, "role": log.role})
    n = sum(len(s) for s in series)
    print(f"{log.ns}: {len(log.periods)} periods, {n} messages on {len(series)} channels -> {out}")
    if cfg is None or cfg.slot is None:
        if log.role == "follower":
            print("  no /formation/error: the log has no slot; give the robot's --config", file=sys.stderr)
    return 0


def cmd_plot(args) -> int:
    from formation.record import plots  # noqa: PLC0415
    from formation.sim.cli import _outdir  # noqa: PLC0415

    out = _outdir(args.out, ("log_overview.png",))
    if Path(args.log).suffix == ".mcap":
        from formation.record import require  # noqa: PLC0415

        require("mcap", "rosbags", what="formation log plot of an MCAP file")
        traces = plots.traces_from_mcap(args.log)
        if not traces:
            raise UserError(f"{args.log}: no /<ns>/formation/command or /error channels to plot")
    else:
        log, cfg = _load(args)
        traces = plots.traces_from_log(log, cfg)
    fig = plots.run_figure(traces, f"{Path(args.log).name}: {', '.join(traces)}")
    path = out / "log_overview.png"
    fig.savefig(path, dpi=90)
    plots.plt.close(fig)
    print(f"wrote {path.name} to {out}")
    return 0


def cmd_layout(args) -> int:
    import re  # noqa: PLC0415

    from formation.record.layout import layout_text  # noqa: PLC0415

    names = [n.strip().strip("/") for n in args.ns.split(",") if n.strip()]
    bad = [n for n in names if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_/]*", n)]
    if not names or bad:
        raise UserError(f"--ns {args.ns!r}: give ROS namespaces such as robot1,robot2" +
                        (f" ({bad[0]!r} is not one)" if bad else ""))
    out = Path(args.out)
    try:
        out.write_text(layout_text(names))
    except OSError as exc:
        raise UserError(f"--out {out}: cannot write: {exc.strerror or exc}") from None
    print(f"wrote {out} for {', '.join(names)}")
    return 0


if __name__ == "__main__":  # python -m formation.log_cli ...
    from formation.cli import main

    sys.exit(main(["log", *sys.argv[1:]]))
