"""Runs a sweep on Dask and keeps its results in an output directory.

DIR/runs/<id>.json   one record per run (inputs, ok, error, metrics), written as each
                     run comes back: an interrupted sweep resumes from them
DIR/manifest.json    the sweep's runs in order, and its grid keys (load_results reads it)
DIR/sweep.yaml       the sweep as given
DIR/results.csv      the tidy table (formation.sweep.table), + results.parquet with pyarrow
DIR/units.json       the unit of every column
DIR/failures.csv     the failed runs and their errors (only when some failed)
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from formation.errors import UserError
from formation.sweep import spec as sweep_spec
from formation.sweep import table

EXTRA_HINT = "pip install formation[sweep]"
#: [s] how long to wait for a --scheduler to answer
CONNECT_TIMEOUT_S = 10
#: [s] sweeps estimated longer than this say so first (as formation simulate does)
NOTE_AFTER_S = 60.0
#: the local cluster's HTTP server: loopback, any free port
LOCAL_HTTP = "127.0.0.1:0"


@dataclass
class Summary:
    total: int = 0
    done: int = 0
    skipped: int = 0
    failed: int = 0
    wall_time_s: float = 0.0
    workers: int = 0
    failures: list = field(default_factory=list)   #: [(run id, error)]


def require_extras():
    """pandas and dask.distributed, or a UserError naming the extra to install."""
    try:
        import dask.distributed  # noqa: F401, PLC0415
        import pandas  # noqa: F401, PLC0415
    except ImportError as exc:
        raise UserError(f"sweeps need pandas and dask.distributed ({exc.name} is missing): "
                        f"{EXTRA_HINT}") from None


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def open_client(workers: int | None = None, scheduler: str | None = None):
    """(client, cluster or None): a Client of ``scheduler``, or of a new LocalCluster of
    ``workers`` single-threaded processes (default: the cores)."""
    import logging  # noqa: PLC0415

    from dask.distributed import Client, LocalCluster  # noqa: PLC0415

    if scheduler:
        try:
            return Client(scheduler, timeout=CONNECT_TIMEOUT_S), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise UserError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
    n = default_workers() if workers is None else int(workers)
    if n < 1:
        raise UserError(f"--workers {n}: must be >= 1")
    # processes, one thread each: the simulator holds the GIL outside the C++ step. The
    # scheduler's HTTP server (the dashboard, with bokeh) takes a free local port: with
    # none given it tries 8787 and warns when another cluster has it.
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=LOCAL_HTTP,
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster


def _write_atomic(path: Path, data: bytes):
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def read_record(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _finished(out: Path, run, sp) -> bool:
    rec = read_record(out / "runs" / f"{run.id}.json")
    if not rec or not rec.get("ok"):
        return False   # failed runs are tried again
    wanted = (["png"] if sp.plots else []) + (["csv"] if sp.timeseries else [])
    return all((out / "runs" / f"{run.id}.{ext}").is_file() for ext in wanted)


def _store(out: Path, rec: dict) -> dict:
    files = rec.pop("files", {}) or {}
    for ext, blob in files.items():
        _write_atomic(out / "runs" / f"{rec['id']}.{ext}", blob)
    _write_atomic(out / "runs" / f"{rec['id']}.json", (json.dumps(rec, indent=1) + "\n").encode())
    return rec


def _payload(run) -> dict:
    d = asdict(run)
    d.pop("estimate_s")
    return d


def worker_count(client) -> int:
    return len(client.scheduler_info().get("workers", {}))


def execute(sp, todo: list, out: Path, client, progress, s: Summary) -> Summary:
    """Submits the runs ``todo``, stores each record as it returns, counts into ``s``."""
    from dask.distributed import as_completed  # noqa: PLC0415

    from formation.sim.run import Progress  # noqa: PLC0415
    from formation.sweep.worker import run_one  # noqa: PLC0415

    # largest first: the long runs do not end up alone at the tail of the sweep
    order = sorted(todo, key=lambda r: -r.estimate_s)
    futures = {client.submit(run_one, _payload(r), sp.plots, sp.timeseries, key=f"run-{r.id}", pure=False): r
               for r in order}
    bar = Progress(len(todo), f"sweep ({len(todo)} runs)", progress)
    try:
        for k, fut in enumerate(as_completed(futures), 1):
            run = futures[fut]
            try:
                rec = fut.result()
            except Exception as exc:  # noqa: BLE001 (a worker died: recorded, the sweep goes on)
                rec = {**{key: _payload(run)[key] for key in ("id", "scenario", "controller", "seed", "grid")},
                       "ok": False, "error": f"{type(exc).__name__}: {exc}".splitlines()[0], "metrics": None}
            rec["scenario_data"] = run.data   # what was simulated: formation simulate reproduces it
            _store(out, rec)
            if rec["ok"]:
                s.done += 1
            else:
                s.failed += 1
                s.failures.append((rec["id"], rec["error"]))
            bar.update(k)
    finally:
        bar.close()
        for fut in futures:
            fut.cancel()
    return s


def _run_todo(sp, todo, out, client, workers, scheduler, progress, s: Summary, note):
    own = client is None   # a client (and cluster) made here is closed here
    cluster = None
    if own:
        client, cluster = open_client(workers, scheduler)
    try:
        s.workers = worker_count(client)
        est = sum(r.estimate_s for r in todo) / max(1, s.workers)
        if note is not None and est > NOTE_AFTER_S:
            print(f"formation: note: {len(todo)} runs to do: expect about {est / 60:.0f} min on "
                  f"{s.workers} workers", file=note)
        execute(sp, todo, out, client, progress, s)
    finally:
        if own:
            client.close()
        if cluster is not None:
            cluster.close()


def write_tables(out: Path, runs: list, grid_keys: list):
    """results.csv (+ .parquet), units.json and failures.csv from the stored records;
    returns (results, failures) DataFrames."""
    df, fails = _frames(out, runs, grid_keys)
    df.to_csv(out / "results.csv", index=False, na_rep="")
    try:
        import pyarrow  # noqa: F401, PLC0415
    except ImportError:
        pass
    else:
        df.to_parquet(out / "results.parquet", index=False)
    (out / "units.json").write_text(json.dumps(table.units(grid_keys), indent=1) + "\n")
    if len(fails):
        fails.to_csv(out / "failures.csv", index=False)
    elif (out / "failures.csv").exists():
        (out / "failures.csv").unlink()
    return df


def _frames(out: Path, run_ids: list, grid_keys: list):
    """(results, failures) DataFrames of the stored records of ``run_ids``. The results
    carry ``attrs["failures"]`` (a list of dicts: run_id, ..., error) and
    ``attrs["missing"]`` (runs without a record: an interrupted sweep)."""
    records = [read_record(out / "runs" / f"{r}.json") for r in run_ids]
    records = [r for r in records if r]
    df = table.frame(records, grid_keys)
    fails = table.failures_frame(records, grid_keys)
    df.attrs["failures"] = fails.to_dict("records")
    df.attrs["missing"] = len(run_ids) - len(records)
    return df, fails


def prepare_out(out_dir) -> Path:
    from formation.sim.cli import _outdir  # noqa: PLC0415

    out = _outdir(str(out_dir) if out_dir is not None else None,
                  ("results.csv", "units.json", "manifest.json", "sweep.yaml"))
    (out / "runs").mkdir(exist_ok=True)
    return out


def run_sweep(spec_or_path, out_dir, workers: int | None = None, scheduler: str | None = None,
              client=None, force: bool = False, progress: bool | None = None, plots: bool = True,
              summary: Summary | None = None, note=sys.stderr):
    """Runs a sweep (a SWEEP.yaml path or its mapping) into ``out_dir``; returns the tidy
    DataFrame (formation.sweep.table; ``df.attrs["failures"]`` lists failed runs).

    ``client``: an existing dask.distributed Client (then ``workers``/``scheduler`` are
    unused); otherwise a LocalCluster of ``workers`` processes, or ``scheduler``'s cluster.
    Finished runs in ``out_dir`` are kept unless ``force``. ``plots``: write the summary
    PNGs. ``summary``: filled with the counts and wall time."""
    require_extras()
    t0 = time.perf_counter()
    sp = sweep_spec.load(spec_or_path)
    runs = sweep_spec.expand(sp)   # every scenario variant validated before anything runs
    out = prepare_out(out_dir)
    import yaml  # noqa: PLC0415

    (out / "sweep.yaml").write_text(yaml.safe_dump(sp.source, sort_keys=False))
    grid_keys = list(sp.grid)
    manifest = {"runs": [r.id for r in runs], "grid_keys": grid_keys}
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")
    todo = [r for r in runs if force or not _finished(out, r, sp)]
    s = Summary(total=len(runs), skipped=len(runs) - len(todo))
    if todo:   # no cluster is started when every run has finished before
        _run_todo(sp, todo, out, client, workers, scheduler, progress, s, note)
    df = write_tables(out, manifest["runs"], grid_keys)
    if plots and len(df):
        from formation.sweep import plots as sweep_plots  # noqa: PLC0415

        sweep_plots.write_all(df, out)
    s.wall_time_s = time.perf_counter() - t0
    if summary is not None:
        summary.__dict__.update(s.__dict__)
    return df


def load_results(out_dir):
    """The tidy DataFrame of a sweep's output directory, rebuilt from its run records
    (the same frame run_sweep returned)."""
    require_extras()
    out = Path(out_dir)
    if not out.is_dir():
        raise UserError(f"{out}: no such directory")
    manifest = read_record(out / "manifest.json")
    if manifest is None:
        raise UserError(f"{out}: not a sweep's output directory (no readable manifest.json)")
    return _frames(out, manifest["runs"], manifest["grid_keys"])[0]
