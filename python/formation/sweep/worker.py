"""What a Dask worker runs for one sweep run: the simulator's own entry points
(``scenario.parse``, ``run.simulate``, ``metrics.run_metrics``), nothing else.

The function takes and returns plain data (dicts, strings, bytes), so it travels to any
worker that has ``formation`` installed; the client, not the worker, writes the files,
so a remote cluster needs no shared file system.
"""

from __future__ import annotations

import platform
import tempfile
import time
import traceback
from pathlib import Path


def run_one(run: dict, plots: bool = False, timeseries: bool = False) -> dict:
    """Simulates one run; returns its record: the inputs, ``ok``, ``error`` (one line, or
    None), the metrics JSON of ``formation simulate`` and, if asked for, the bytes of its
    overview.png and timeseries.csv. Never raises for a failing run: the error is the record."""
    t0, c0 = time.perf_counter(), time.process_time()
    rec = {key: run[key] for key in ("id", "scenario", "controller", "seed", "grid")}
    rec.update(ok=False, error=None, metrics=None, worker=platform.node(), files={})
    try:
        from formation.sim.metrics import run_metrics  # noqa: PLC0415
        from formation.sim.run import simulate  # noqa: PLC0415
        from formation.sim.scenario import parse  # noqa: PLC0415

        sc = parse(run["data"], run["file"])
        res = simulate(sc, controller=run["controller"], seed=run["seed"], progress=False)
        rec["metrics"] = run_metrics(res)
        if plots or timeseries:
            rec["files"] = _files(res, plots, timeseries)
        rec["ok"] = True
    except Exception as exc:  # noqa: BLE001 (a failing run is recorded, the sweep goes on)
        rec["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
        rec["traceback"] = traceback.format_exc(limit=8)
    rec["run_wall_time_s"] = round(time.perf_counter() - t0, 3)
    rec["run_cpu_time_s"] = round(time.process_time() - c0, 3)   # < wall time: the core was shared
    return rec


def _files(res, plots: bool, timeseries: bool) -> dict:
    from formation import plot  # noqa: PLC0415

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        if plots:
            out["png"] = plot.overview(res, Path(tmp) / "overview.png").read_bytes()
        if timeseries:
            out["csv"] = plot.write_csv(res, Path(tmp) / "timeseries.csv").read_bytes()
    return out
