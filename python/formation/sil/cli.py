"""``formation sil``."""

from __future__ import annotations

import sys
from pathlib import Path

from formation.errors import UserError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sil", help="run a scenario with the real formation-robot binaries (software in the loop)",
        description="Start one formation-robot per robot of the scenario (configs written from it and "
                    "checked with --check), on loopback DDS, driving a simulated world: emulated ODrives "
                    "over SLCAN on pseudo-terminals, cameras as ROS 2 images, the robots on its clock. "
                    "Writes what `formation simulate` writes plus every robot's config and JSON log.")
    p.add_argument("scenario", help="built-in name (exp1, diamond, ...) or a scenario YAML path")
    p.add_argument("--out", required=True, help="output directory (created)")
    p.add_argument("--fault", action="append", default=[], metavar="KIND:ROBOT@T",
                   help="inject a fault: odrive_silent:ROBOT@T, that robot's ODrives stop answering at "
                        "sim time T [s] (repeatable)")
    p.add_argument("--duration", type=float, help="sim time [s] (default: the scenario's)")
    p.add_argument("--seed", type=int, help="random seed of the start poses (default: the scenario's)")
    p.add_argument("--rate", type=float, default=0.0,
                   help="keep sim time at most RATE x real time (default 0: as fast as the robots go)")
    p.add_argument("--robot-binary", help="formation-robot to run (default: $FORMATION_ROBOT, PATH, "
                                          "then $FORMATION_BUILD_DIR/apps/formation-robot)")
    p.add_argument("--domain", type=int, help="DDS domain id (default: one per run, 120-219)")
    p.add_argument("--cameras", choices=["all_round", "one"], default="all_round",
                   help="followers' cameras without sensor: {model: vision}: all_round, eight of 62 deg "
                        "45 deg apart (default), or one of 90 deg aimed at the leader's slot bearing")
    p.add_argument("--no-gif", action="store_true", help="skip the animation")
    p.add_argument("--no-plots", action="store_true", help="skip overview.png and run.gif")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--progress", dest="progress", action="store_true", default=None,
                   help="progress on stderr (default: only on a terminal)")
    g.add_argument("--no-progress", dest="progress", action="store_false")
    p.set_defaults(func=cmd_sil)


def cmd_sil(args) -> int:
    from formation.sil.runner import SilError, SilOptions, parse_fault, run  # noqa: PLC0415
    from formation.sim.cli import _outdir  # noqa: PLC0415

    if args.seed is not None and args.seed < 0:
        raise UserError(f"--seed {args.seed}: must be >= 0")
    if args.rate < 0:
        raise UserError(f"--rate {args.rate}: must be >= 0 (0: as fast as it goes)")
    if args.domain is not None and not 0 <= args.domain <= 232:
        raise UserError(f"--domain {args.domain}: a DDS domain id is 0-232")
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration {args.duration}: must be > 0")
    opts = SilOptions(scenario=args.scenario, out=_outdir(args.out), faults=[parse_fault(f) for f in args.fault],
                      rate=args.rate, duration=args.duration, seed=args.seed, robot_binary=args.robot_binary,
                      domain=args.domain, progress=args.progress, cameras=args.cameras)
    opts.no_plots, opts.no_gif = args.no_plots, args.no_gif
    try:
        run(opts)
    except SilError as exc:
        print(f"formation sil: {exc}", file=sys.stderr)
        return 1
    return 0
