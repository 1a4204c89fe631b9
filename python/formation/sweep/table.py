"""The sweep's tidy table: one row per run and follower, plain numeric columns, units in
a sidecar (units.json), ``never`` (a follower that never settled) as an empty cell / NaN.

One row per follower, not per run: followers differ in number between scenarios, and a
row per (run, follower) loads as long-form data that pandas groups, filters and plots
directly (``df.groupby(["controller", "follower_id"])``); the team's numbers are
repeated on each of a run's rows with a ``team_`` prefix.
"""

from __future__ import annotations

import json
import math

#: Per-follower columns, as named in metrics.json's ``followers[]``, with their units.
FOLLOWER_COLUMNS = {
    "formed_time_s": "s", "settle_time_s": "s",
    "rms_e_l_m": "m", "rms_e_phi_deg": "deg", "max_e_l_m": "m", "max_e_phi_deg": "deg",
    "band_exits_after_formed": "count", "max_e_l_after_formed_m": "m",
    "last_half_rms_e_l_m": "m", "last_half_rms_e_phi_deg": "deg",
    "final_e_l_m": "m", "final_e_phi_deg": "deg",
    "peak_accel_m_s2": "m/s^2", "peak_alpha_rad_s2": "rad/s^2",
    "messages_sent": "count", "collisions": "count",
    "min_distance_m": "m", "min_clearance_m": "m", "leader_not_seen_ticks": "count",
}
#: metrics.json ``team`` keys kept, as ``team_<key>``.
TEAM_COLUMNS = {
    "formed_time_s": "s", "settle_time_s": "s", "worst_rms_e_l_m": "m", "worst_rms_e_phi_deg": "deg",
    "messages_sent": "count", "messages_delivered": "count", "messages_lost": "count",
    "periodic_equivalent_messages": "count", "collisions": "count", "min_distance_m": "m",
    "wall_time_s": "s", "real_time_factor": "1",
}
ID_COLUMNS = {"run_id": "", "scenario": "", "controller": "", "seed": "", "robots": "count",
              "duration_s": "s", "period_s": "s"}
SLOT_COLUMNS = {"follower_id": "", "leader_id": "", "slot_l_m": "m", "slot_phi_deg": "deg"}
#: Counts that are "never" (None) when the follower never formed: float64 with NaN.
NULLABLE_COUNTS = {"band_exits_after_formed"}
#: Columns that are counts or IDs: int64 (never missing in a finished run).
INT_COLUMNS = ({"seed", "robots", "follower_id", "leader_id"}
               | {k for k, u in FOLLOWER_COLUMNS.items() if u == "count" and k not in NULLABLE_COUNTS}
               | {f"team_{k}" for k, u in TEAM_COLUMNS.items() if u == "count"})

#: Unit of a grid column from its key's suffix (the scenario files' naming, docs/simulator.md).
_SUFFIX_UNITS = [("_m_s2", "m/s^2"), ("_rad_s2", "rad/s^2"), ("_deg_s2", "deg/s^2"), ("_m_s", "m/s"),
                 ("_rad_s", "rad/s"), ("_deg_s", "deg/s"), ("_deg", "deg"), ("_rad", "rad"),
                 ("_s", "s"), ("_m", "m"), ("_prob", "1"), ("_rel", "1")]


def grid_unit(key: str) -> str:
    last = key.rsplit(".", 1)[-1].split("[", 1)[0]
    return next((u for suffix, u in _SUFFIX_UNITS if last.endswith(suffix)), "")


def _cell(v):
    """A grid value as a table cell: scalars as they are, anything else as JSON text."""
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return json.dumps(v, sort_keys=True)


def _num(v):
    return math.nan if v is None else v


def rows(rec: dict, grid_keys: list) -> list[dict]:
    """The table rows of one finished run record (worker.run_one)."""
    m = rec["metrics"]
    base = {"run_id": rec["id"], "scenario": rec["scenario"], "controller": rec["controller"],
            "seed": rec["seed"]}
    base.update({k: _cell(rec["grid"].get(k)) for k in grid_keys})
    base.update(robots=m["robots"], duration_s=m["duration_s"], period_s=m["period_s"])
    team = {f"team_{k}": _num(m["team"].get(k)) for k in TEAM_COLUMNS}
    out = []
    for f in m["followers"]:
        row = dict(base)
        row.update(follower_id=f["id"], leader_id=f["leader"], slot_l_m=f["slot"]["l_m"],
                   slot_phi_deg=f["slot"]["phi_deg"])
        row.update({k: _num(f.get(k)) for k in FOLLOWER_COLUMNS})
        row.update(team)
        out.append(row)
    return out


def columns(grid_keys: list) -> list[str]:
    head = ["run_id", "scenario", "controller", "seed"] + [k for k in grid_keys if k not in ID_COLUMNS]
    return (head + ["robots", "duration_s", "period_s"] + list(SLOT_COLUMNS) + list(FOLLOWER_COLUMNS)
            + [f"team_{k}" for k in TEAM_COLUMNS])


def units(grid_keys: list) -> dict:
    out = dict(ID_COLUMNS)
    out.update({k: grid_unit(k) for k in grid_keys})
    out.update(SLOT_COLUMNS)
    out.update(FOLLOWER_COLUMNS)
    out.update({f"team_{k}": u for k, u in TEAM_COLUMNS.items()})
    return {c: out[c] for c in columns(grid_keys)}


def frame(records: list[dict], grid_keys: list):
    """The DataFrame of the finished (ok) records, in the given order."""
    import pandas as pd  # noqa: PLC0415

    cols = columns(grid_keys)
    data = [r for rec in records if rec.get("ok") for r in rows(rec, grid_keys)]
    df = pd.DataFrame(data, columns=cols)
    for c in cols:
        if c in INT_COLUMNS:
            df[c] = df[c].astype("int64")
        elif c in FOLLOWER_COLUMNS or c.startswith("team_") or c in ("duration_s", "period_s",
                                                                       "slot_l_m", "slot_phi_deg"):
            df[c] = df[c].astype("float64")
    for c in ("run_id", "scenario", "controller"):
        df[c] = df[c].astype(object)
    return df


def failures_frame(records: list[dict], grid_keys: list):
    import pandas as pd  # noqa: PLC0415

    data = [{"run_id": r["id"], "scenario": r["scenario"], "controller": r["controller"], "seed": r["seed"],
             **{k: _cell(r["grid"].get(k)) for k in grid_keys}, "error": r.get("error")}
            for r in records if not r.get("ok")]
    return pd.DataFrame(data, columns=["run_id", "scenario", "controller", "seed", *grid_keys, "error"])
