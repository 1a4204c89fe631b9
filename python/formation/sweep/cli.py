"""``formation sweep SWEEP.yaml --out DIR``."""

from __future__ import annotations

from formation.errors import UserError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", help="scenarios x controllers x parameter grid x seeds on Dask: one tidy table, plots",
        description="Run every combination of a sweep file's scenarios, controller specs, grid values and "
                    "seeds in parallel on Dask (a local cluster sized to the cores, or --scheduler). Writes "
                    "DIR/results.csv (one row per run and follower), DIR/units.json, DIR/runs/<id>.json, "
                    "DIR/distributions.png and DIR/followers.png. Finished runs are not redone.")
    p.add_argument("sweep", help="the sweep YAML file (docs/simulator.md, 'Sweeps')")
    p.add_argument("--out", required=True, help="output directory (created; reused to resume)")
    p.add_argument("--workers", type=int, help="local worker processes (default: the cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://HOST:8786")
    p.add_argument("--force", action="store_true", help="redo runs that already finished")
    p.add_argument("--no-plots", action="store_true", help="skip distributions.png and followers.png")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--progress", dest="progress", action="store_true", default=None,
                   help="progress bar on stderr (default: only on a terminal)")
    g.add_argument("--no-progress", dest="progress", action="store_false")
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args) -> int:
    from formation.sweep.runner import Summary, require_extras, run_sweep  # noqa: PLC0415

    require_extras()
    if args.workers is not None and args.scheduler:
        raise UserError("give --workers or --scheduler, not both (a scheduler has its own workers)")
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers {args.workers}: must be >= 1")
    s = Summary()
    df = run_sweep(args.sweep, args.out, workers=args.workers, scheduler=args.scheduler, force=args.force,
                   progress=args.progress, plots=not args.no_plots, summary=s)
    print(f"sweep: {s.total} runs: {s.done} done, {s.skipped} skipped (finished before), {s.failed} failed; "
          f"{f'{s.workers} workers' if s.workers else 'no cluster needed'}, {s.wall_time_s:.1f} s wall time")
    for rid, err in s.failures[:5]:
        print(f"  failed {rid}: {err}")
    if len(s.failures) > 5:
        print(f"  ... and {len(s.failures) - 5} more (failures.csv)")
    files = ["results.csv", "units.json"] + (["failures.csv"] if s.failures or df.attrs.get("failures") else [])
    if not args.no_plots and len(df):
        files += ["distributions.png", "followers.png"]
    print(f"wrote {', '.join(files)} ({len(df)} rows) to {args.out}")
    return 1 if s.failed else 0
