"""The ``formation`` command-line tool.

Each area of the package registers its own subcommands: a module listed in
``COMMAND_MODULES`` defines ``register(subparsers)``, adding parsers whose ``func``
default is called with the parsed arguments and returns an exit code.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import sys

from formation.errors import UserError

COMMAND_MODULES = [
    "formation.demo",
    "formation.sim.cli",
    "formation.mark.cli",
    "formation.camera_cli",
    "formation.security",  # DDS Security files for a team (H3)
    "formation.log_cli",   # robot logs: MCAP conversion and plots
    "formation.sweep.cli",  # experiment sweeps on Dask (issue 26)
    "formation.sil.cli",    # the real formation-robot binaries in closed loop (issue 25)
]


def build_parser() -> argparse.ArgumentParser:
    from formation import __version__

    parser = argparse.ArgumentParser(
        prog="formation",
        description="Leader-follower formation control: simulate, compare, print and detect marks.",
    )
    parser.add_argument("--version", action="version", version=f"formation {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            present = importlib.util.find_spec(name) is not None
        except ModuleNotFoundError:  # the parent package is not there
            present = False
        if present:
            importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"formation: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("formation: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (`formation mark detect ... --json | head`): stop quietly, and
        # point stdout at /dev/null so that the flush at exit does not fail again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
