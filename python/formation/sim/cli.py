"""``formation simulate`` and ``formation compare``."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from formation.errors import UserError
from formation.record import sim_cli as record


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate", help="run a formation scenario: metrics JSON, CSV, Fig. 6 plots, GIF",
        # --out is required with a scenario, not with --list: argparse cannot say so itself
        usage="%(prog)s SCENARIO --out OUT [options]\n       %(prog)s --list",
        description="Run a built-in scenario (see --list) or a scenario YAML file and write "
                    "metrics.json, timeseries.csv, overview.png (the paper's Fig. 6 panels) and run.gif to --out.")
    p.add_argument("scenario", nargs="?", help="built-in name (exp1, exp2, exp3, diamond, ...) or a YAML path")
    p.add_argument("--out", help="output directory (created); required unless --list")
    p.add_argument("--list", action="store_true", help="list the built-in scenarios and exit")
    p.add_argument("--seed", type=int, help="random seed (default: the scenario's)")
    p.add_argument("--controller", help="controller spec: paper, paper:m=1, refined, desai, dwa (default: the scenario's)")
    _common(p)
    p.add_argument("--no-gif", action="store_true", help="skip the animation")
    p.add_argument("--no-plots", action="store_true", help="skip overview.png and run.gif")
    record.add_arguments(p)
    p.set_defaults(func=cmd_simulate)

    c = subparsers.add_parser(
        "compare", help="run one scenario with several controllers: table and plot",
        description="Run a scenario once per controller (same seed, same limits) and write compare.md, "
                    "compare.json, compare.csv and compare.png to --out.")
    c.add_argument("scenario", help="built-in name or YAML path")
    c.add_argument("--controllers", default="paper,refined,desai,dwa",
                   help="comma-separated controller specs (default: paper,refined,desai,dwa); "
                        "parameters after colons, e.g. paper:m=1")
    c.add_argument("--out", required=True, help="output directory (created)")
    c.add_argument("--seed", type=int, help="random seed (default: the scenario's)")
    _common(c)
    c.set_defaults(func=cmd_compare)


def _common(p):
    p.add_argument("--avoidance", choices=["on", "off"], help="collision avoidance (default: the scenario's)")
    p.add_argument("--comms", choices=["on_change", "periodic"], help="velocity messages (default: the scenario's)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--progress", dest="progress", action="store_true", default=None,
                   help="progress bar on stderr (default: only on a terminal)")
    g.add_argument("--no-progress", dest="progress", action="store_false")


SIMULATE_FILES = ("metrics.json", "scenario.yaml", "timeseries.csv", "overview.png", "run.gif", "run.mcap")
COMPARE_FILES = ("compare.md", "compare.json", "compare.csv", "compare.png")


def _outdir(path, files=()) -> Path:
    """The output directory, created, and proven writable before the run: a read-only
    directory or one under /proc used to fail only after the whole simulation."""
    if not path:
        raise UserError("--out DIR is required")
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{out}: cannot create the output directory: {exc.strerror or exc}") from None
    if not out.is_dir():
        raise UserError(f"{out}: not a directory")
    import tempfile  # noqa: PLC0415

    try:  # permission bits do not tell (root passes them; /proc and read-only mounts refuse)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise UserError(f"{out}: cannot write in the output directory: {exc.strerror or exc}") from None
    for name in files:
        f = out / name
        if f.exists() and not f.is_file():
            raise UserError(f"{f}: exists and is not a file (the run writes it)")
        if f.exists() and not os.access(f, os.W_OK):
            raise UserError(f"{f}: exists and is not writable (the run replaces it)")
    return out


def _check_seed(args):
    # numpy takes any non-negative integer as a seed, and a traceback for a negative one.
    if args.seed is not None and args.seed < 0:
        raise UserError(f"--seed {args.seed}: must be >= 0")


def _avoid(args):
    return None if args.avoidance is None else args.avoidance == "on"


def cmd_simulate(args) -> int:
    from formation.sim import scenario as scn  # noqa: PLC0415

    if args.list:
        descs = scn.builtin_descriptions()
        width = max(len(n) for n in descs)
        for n, d in descs.items():
            print(f"{n:<{width}}  {d}")
        return 0
    if not args.scenario:
        raise UserError("simulate: give a scenario (a built-in name or a YAML file), or --list")
    _check_seed(args)
    sc = scn.load(args.scenario)
    out = _outdir(args.out, SIMULATE_FILES)
    from formation.sim.limits import check_time  # noqa: PLC0415

    check_time(sc, [args.controller])
    warnings = _depth_warnings(sc, [args.controller])
    import yaml  # noqa: PLC0415

    from formation.sim.metrics import run_metrics  # noqa: PLC0415
    from formation.sim.run import simulate  # noqa: PLC0415

    cap = record.capture_for(args)
    res = simulate(sc, controller=args.controller, seed=args.seed, avoidance=_avoid(args),
                   progress=args.progress, comms_mode=args.comms, tap=cap)
    m = run_metrics(res)
    m["warnings"] = warnings[args.controller]
    (out / "metrics.json").write_text(json.dumps(m, indent=2) + "\n")
    (out / "scenario.yaml").write_text(yaml.safe_dump(sc.source, sort_keys=False))
    from formation import plot  # noqa: PLC0415

    written = ["metrics.json", "scenario.yaml", plot.write_csv(res, out / "timeseries.csv").name]
    if not args.no_plots:
        written.append(plot.overview(res, out / "overview.png").name)
        if sc.output.gif and not args.no_gif:
            written.append(plot.animation(res, out / "run.gif", sc.output.gif_fps, sc.output.gif_max_frames).name)
    rec_files, series = record.outputs(args, res, cap, out)
    written += rec_files
    _print_summary(m)
    print(f"wrote {', '.join(written)} to {out}")
    record.serve(args, series)
    return 0


def _depth_warnings(sc, specs) -> dict:
    """spec -> the warnings of its run (scenario.depth_warning), each printed once on
    stderr before the runs; metrics.json keeps them under "warnings"."""
    from formation.sim.scenario import depth_warning  # noqa: PLC0415

    out, printed = {}, set()
    for s in specs:
        w = depth_warning(sc, s)
        out[s] = [w] if w else []
        if w and w not in printed:
            printed.add(w)
            print(f"formation: warning: {w}", file=sys.stderr)
    return out


def _fmt(x, scale=1.0, nd=1, none="-"):
    return none if x is None else f"{x * scale:.{nd}f}"


def _print_summary(m):
    t = m["team"]
    print(f"{m['scenario']} with {m['controller'].get('spec')}: {m['robots']} robots, {m['duration_s']:g} s simulated "
          f"in {t['wall_time_s']:.2f} s ({_factor(t['real_time_factor'])} real time)")
    shown = m["followers"] if len(m["followers"]) <= 12 else m["followers"][:12]
    for f in shown:
        # the last-half RMS is defined for every follower; the after-settling RMS is not
        print(f"  R{f['id']} <- R{f['leader']}: formed {_fmt(f['formed_time_s'], nd=1, none='never')}"
              f"{'' if f['formed_time_s'] is None else ' s'}, "
              f"settled {_fmt(f['settle_time_s'], nd=1, none='never')}{'' if f['settle_time_s'] is None else ' s'}, "
              f"last-half RMS e_l {_fmt(f['last_half_rms_e_l_m'], 1000)} mm, "
              f"e_phi {_fmt(f['last_half_rms_e_phi_deg'], nd=2)} deg, "
              f"collisions {f['collisions']}, min distance {_fmt(f['min_distance_m'], nd=2)} m")
    if len(m["followers"]) > len(shown):
        print(f"  ... and {len(m['followers']) - len(shown)} more followers (metrics.json)")
    print(f"  team: {_team_times(m)}, "
          f"messages {t['messages_sent']} (periodic sending: {t['periodic_equivalent_messages']}), "
          f"collisions {t['collisions']}, min distance {_fmt(t['min_distance_m'], nd=2)} m")


def _team_times(m) -> str:
    """'formed at 9.2 s, all settled at 63.8 s', or what never happened and for how many
    followers: never a '-' where a time would be."""
    t, fs = m["team"], m["followers"]
    formed = "formed never" if t["formed_time_s"] is None else f"formed at {t['formed_time_s']:.1f} s"
    unsettled = sum(f["settle_time_s"] is None for f in fs)
    if t["all_settled"] and t["settle_time_s"] is not None:
        return f"{formed}, all settled at {t['settle_time_s']:.1f} s"
    return f"{formed}, settled never ({unsettled} of {len(fs)} followers did not)"


#: compare's columns: (table heading, compare.csv heading, record key, scale, digits).
#: The CSV has numbers only, units as name suffixes, and an empty cell for "never".
COMPARE_COLUMNS = [
    ("formed [s]", "formed_s", "formed_s", 1.0, 1),
    ("settle [s]", "settle_s", "settle_s", 1.0, 1),
    ("RMS e_l [mm]", "rms_e_l_mm", "rms_e_l_m", 1000.0, 1),
    ("RMS e_phi [deg]", "rms_e_phi_deg", "rms_e_phi_deg", 1.0, 2),
    ("max e_l [mm]", "max_e_l_mm", "max_e_l_m", 1000.0, 1),
    ("last-half RMS e_l [mm]", "last_half_rms_e_l_mm", "last_half_rms_e_l_m", 1000.0, 1),
    ("peak a [m/s^2]", "peak_accel_m_s2", "peak_accel_m_s2", 1.0, 2),
    ("messages", "messages", "messages", 1.0, 0),
    ("collisions", "collisions", "collisions", 1.0, 0),
    ("min dist [m]", "min_distance_m", "min_distance_m", 1.0, 2),
]
COLUMNS = ["controller"] + [c[0] for c in COMPARE_COLUMNS]
CSV_COLUMNS = ["controller", "followers", "unformed_followers", "unsettled_followers"] + [c[1] for c in COMPARE_COLUMNS]
#: printed under the table and written under compare.md (docs/simulator.md says the same)
COMPARE_FOOTER = ("never (k/n): k of the n followers never formed (formed) or never settled (settle); "
                  "the error columns are then '-' (they are measured after settling), while "
                  "last-half RMS e_l is defined for every run. In compare.csv 'never' and '-' are "
                  "empty cells and unformed_followers / unsettled_followers hold k.")


def _factor(f) -> str:
    """'214x', or '0.34x' for runs slower than real time (vision in the loop)."""
    if f is None:
        return "-"
    return f"{f:.0f}x" if f >= 10 else f"{f:.2g}x"


def compare_records(metrics_by_ctrl: dict) -> list[dict]:
    """One record per controller, numbers in SI units (None: never / undefined): the worst
    follower for each error column (after its settling), team messages and contacts."""
    recs = []
    for name, m in metrics_by_ctrl.items():
        fs = m["followers"]
        t = m["team"]

        def worst(key):
            vals = [f[key] for f in fs]
            return None if any(v is None for v in vals) else max(vals)

        recs.append({"controller": name, "followers": len(fs),
                     "unformed_followers": sum(f["formed_time_s"] is None for f in fs),
                     "unsettled_followers": sum(f["settle_time_s"] is None for f in fs),
                     "formed_s": t["formed_time_s"], "settle_s": t["settle_time_s"],
                     "rms_e_l_m": worst("rms_e_l_m"), "rms_e_phi_deg": worst("rms_e_phi_deg"),
                     "max_e_l_m": worst("max_e_l_m"), "last_half_rms_e_l_m": worst("last_half_rms_e_l_m"),
                     "peak_accel_m_s2": max(f["peak_accel_m_s2"] for f in fs),
                     "messages": t["messages_sent"], "collisions": t["collisions"],
                     "min_distance_m": t["min_distance_m"]})
    return recs


def compare_rows(metrics_by_ctrl: dict) -> list[list[str]]:
    """The table's rows: compare_records() as text, 'never (k/n)' for a team that never
    formed or settled (k of its n followers did not), '-' for an undefined error."""
    rows = []
    for r in compare_records(metrics_by_ctrl):
        row = [r["controller"]]
        for _head, _csv, key, scale, nd in COMPARE_COLUMNS:
            v = r[key]
            if v is None and key in ("formed_s", "settle_s"):
                k = r["unformed_followers" if key == "formed_s" else "unsettled_followers"]
                row.append(f"never ({k}/{r['followers']})")
            else:
                row.append(str(v) if nd == 0 and v is not None else _fmt(v, scale, nd))
        rows.append(row)
    return rows


def compare_csv_rows(metrics_by_ctrl: dict) -> list[list]:
    """compare.csv's rows under CSV_COLUMNS: numbers only, '' where undefined."""
    scale = {c[1]: (c[2], c[3]) for c in COMPARE_COLUMNS}
    rows = []
    for r in compare_records(metrics_by_ctrl):
        row = []
        for col in CSV_COLUMNS:
            key, k = scale.get(col, (col, 1.0))
            v = r[key]
            row.append("" if v is None else (round(v * k, 6) if k != 1.0 else v))
        rows.append(row)
    return rows


def markdown_table(rows) -> str:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "|".join("---" for _ in COLUMNS) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def cmd_compare(args) -> int:
    from formation.sim import scenario as scn  # noqa: PLC0415
    from formation.sim.controllers import parse_spec  # noqa: PLC0415

    _check_seed(args)
    sc = scn.load(args.scenario)
    specs = [s.strip() for s in args.controllers.split(",") if s.strip()]
    if not specs:
        raise UserError("--controllers: give at least one controller")
    for s in specs:
        parse_spec(s, "--controllers")
    if len(set(specs)) != len(specs):
        raise UserError("--controllers: a controller is listed twice")
    out = _outdir(args.out, COMPARE_FILES)
    from formation.sim.limits import check_time  # noqa: PLC0415

    check_time(sc, specs)
    warnings = _depth_warnings(sc, specs)
    from formation import plot  # noqa: PLC0415
    from formation.sim.metrics import run_metrics  # noqa: PLC0415
    from formation.sim.run import simulate  # noqa: PLC0415

    results, metrics = {}, {}
    for s in specs:
        res = simulate(sc, controller=s, seed=args.seed, avoidance=_avoid(args), progress=args.progress,
                       comms_mode=args.comms)
        results[s] = res
        metrics[s] = run_metrics(res)
        metrics[s]["warnings"] = warnings[s]
    rows = compare_rows(metrics)
    table = markdown_table(rows)
    first = next(iter(results.values()))
    head = (f"{sc.name}: {len(first.ids)} robots, {first.t[-1] + sc.period:g} s, seed {first.extra['seed']}, "
            f"avoidance {'on' if first.controller['avoidance'] else 'off'}, comms {first.extra['comms_mode']}. "
            "Band: |e_l| < 2 cm and |e_phi| < 2 deg. formed = the last follower's first 3 s in the band; "
            "settle = from then on in the band; errors are the worst follower's after its settling; "
            "'-' = it never settled.")
    (out / "compare.md").write_text(head + "\n\n" + table + "\n\n" + COMPARE_FOOTER + "\n")
    (out / "compare.json").write_text(json.dumps(metrics, indent=2) + "\n")
    import csv  # noqa: PLC0415

    with (out / "compare.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        w.writerows(compare_csv_rows(metrics))
    plot.compare_plot(results, out / "compare.png")
    print(head)
    print()
    print(table)
    print()
    print(COMPARE_FOOTER)
    print(f"\nwrote compare.md, compare.json, compare.csv, compare.png to {out}")
    return 0


if __name__ == "__main__":  # python -m formation.sim.cli ...
    from formation.cli import main

    sys.exit(main(sys.argv[1:]))
