"""Experiment sweeps: scenarios x controller specs x a parameter grid x seeds, run in
parallel on Dask, into one tidy table (docs/simulator.md, "Sweeps").

>>> from formation.sweep import run_sweep, load_results
>>> df = run_sweep("examples/sweeps/small.yaml", "out/sweep")   # a pandas DataFrame
>>> df.groupby("controller")["last_half_rms_e_l_m"].median()

Needs the ``sweep`` extra (``pip install formation[sweep]``: pandas, dask.distributed);
without it the functions raise a UserError saying so.
"""

from formation.sweep.runner import Summary, load_results, run_sweep
from formation.sweep.spec import load as load_spec


def distributions(df, metrics=None):
    """Figure: per-controller distributions of each run's main metrics."""
    from formation.sweep import plots  # noqa: PLC0415 (matplotlib only when plotting)

    return plots.distributions(df, metrics)


def follower_errors(df, column: str = "last_half_rms_e_l_m", label: str = "last-half RMS e_l [mm]",
                    scale: float = 1000.0):
    """Figure: per-follower errors, a panel per scenario, a box per controller."""
    from formation.sweep import plots  # noqa: PLC0415

    return plots.follower_errors(df, column, label, scale)


__all__ = ["Summary", "distributions", "follower_errors", "load_results", "load_spec", "run_sweep"]
