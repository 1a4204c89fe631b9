"""Metrics of a run, per follower, as plain JSON-ready dicts (docs/simulator.md).

Errors are the *true* formation errors of eq. (6) (from the world, not the agents'
estimates), sampled at each control tick.
"""

from __future__ import annotations

import math

import numpy as np

from formation.sim.world import ROBOT_RADIUS_M

#: settling band of the issue: |e_l| < 2 cm and |e_phi| < 2 deg from then on
SETTLE_E_L = 0.02
SETTLE_E_PHI = math.radians(2.0)


def settle_index(e_l: np.ndarray, e_phi: np.ndarray, tol_l=SETTLE_E_L, tol_phi=SETTLE_E_PHI,
                 min_tail: int = 1):
    """Index of the first sample from which every later sample is inside the band, or None
    if that tail is shorter than ``min_tail`` samples (never settled: entering the band in
    the last instants of a run proves nothing)."""
    inside = (np.abs(e_l) < tol_l) & (np.abs(e_phi) < tol_phi)
    if len(inside) == 0 or not inside[-1]:
        return None
    out = np.nonzero(~inside)[0]
    k = 0 if len(out) == 0 else int(out[-1]) + 1
    return k if len(inside) - k >= min_tail else None


#: "formed": the first time a follower stays in the band this long [s]
FORMED_HOLD = 3.0


def formed_index(e_l, e_phi, hold_samples: int, tol_l=SETTLE_E_L, tol_phi=SETTLE_E_PHI):
    """Index of the first sample that starts a run of at least ``hold_samples`` samples
    inside the band (the formation is established), or None."""
    inside = (np.abs(e_l) < tol_l) & (np.abs(e_phi) < tol_phi)
    run = 0
    for k, ok in enumerate(inside):
        run = run + 1 if ok else 0
        if run >= hold_samples:
            return k - hold_samples + 1
    return None


def _r(x, nd=5):
    if x is None:
        return None
    x = float(x)
    return None if not math.isfinite(x) else round(x, nd)


def follower_metrics(res, j: int, start: float = 0.0, end: float | None = None) -> dict:
    """Metrics of follower j (index into res.follower_ids) over [start, end)."""
    t = res.t
    sel = (t >= start - 1e-9) & ((t < end - 1e-9) if end is not None else True)
    tt = t[sel]
    e = res.errors[sel, j]
    hold = max(1, int(round(FORMED_HOLD / res.scenario.period)))
    k = settle_index(e[:, 0], e[:, 1], min_tail=hold)
    kf = formed_index(e[:, 0], e[:, 1], hold)
    out = {"settle_time_s": None if k is None else _r(tt[k] - start, 2),
           "formed_time_s": None if kf is None else _r(tt[kf] - start, 2)}
    if kf is not None:
        inside = (np.abs(e[kf:, 0]) < SETTLE_E_L) & (np.abs(e[kf:, 1]) < SETTLE_E_PHI)
        out["band_exits_after_formed"] = int(np.sum(inside[:-1] & ~inside[1:]))
        out["max_e_l_after_formed_m"] = _r(np.abs(e[kf:, 0]).max())
    else:
        out["band_exits_after_formed"] = None
        out["max_e_l_after_formed_m"] = None
    if k is not None:
        es = e[k:]
        out.update(rms_e_l_m=_r(np.sqrt(np.mean(es[:, 0] ** 2))),
                   rms_e_phi_deg=_r(np.degrees(np.sqrt(np.mean(es[:, 1] ** 2))), 4),
                   max_e_l_m=_r(np.abs(es[:, 0]).max()),
                   max_e_phi_deg=_r(np.degrees(np.abs(es[:, 1]).max()), 4))
    else:
        out.update(rms_e_l_m=None, rms_e_phi_deg=None, max_e_l_m=None, max_e_phi_deg=None)
    half = e[len(e) // 2:]
    out["last_half_rms_e_l_m"] = _r(np.sqrt(np.mean(half[:, 0] ** 2)))
    out["last_half_rms_e_phi_deg"] = _r(np.degrees(np.sqrt(np.mean(half[:, 1] ** 2))), 4)
    out["final_e_l_m"] = _r(e[-1, 0])
    out["final_e_phi_deg"] = _r(np.degrees(e[-1, 1]), 4)
    return out


def run_metrics(res) -> dict:
    """The metrics JSON of a run: per follower, then the team."""
    sc = res.scenario
    ids = [int(i) for i in res.ids]
    coll_count = {i: 0 for i in ids}
    for _, a, b in res.collisions:
        coll_count[a] += 1
        coll_count[b] += 1
    nearest = np.where(np.isfinite(res.nearest), res.nearest, np.nan)
    min_dist = np.nanmin(nearest, axis=0) if np.isfinite(nearest).any() else np.full(len(ids), np.nan)
    index = {r: k for k, r in enumerate(ids)}
    phases = res.phase_starts + [None]
    followers = []
    for j, fid in enumerate(res.follower_ids):
        fid = int(fid)
        m = {"id": fid}
        last = res.leader_of[-1, j]
        m["leader"] = int(res.ids[last])
        m["slot"] = {"l_m": _r(res.desired[-1, j, 0], 4), "phi_deg": _r(np.degrees(res.desired[-1, j, 1]), 3)}
        m.update(follower_metrics(res, j, 0.0, phases[1]))
        k = index[fid]
        m["peak_accel_m_s2"] = _r(res.peak_accel[k], 4)
        m["peak_alpha_rad_s2"] = _r(res.peak_alpha[k], 4)
        m["messages_sent"] = int(res.messages_sent[k])
        m["collisions"] = int(coll_count[fid])
        m["min_distance_m"] = _r(min_dist[k], 4)
        m["min_clearance_m"] = _r(min_dist[k] - 2 * ROBOT_RADIUS_M, 4)
        m["leader_not_seen_ticks"] = int((res.status[:, j] == 2).sum())
        if len(res.phase_starts) > 1:
            m["phases"] = [{"start_s": _r(s, 3), **follower_metrics(res, j, s, phases[p + 1])}
                           for p, s in enumerate(res.phase_starts)]
        followers.append(m)
    settle = [f["settle_time_s"] for f in followers]
    lk = index[sc.leader_id]
    team = {
        "all_settled": all(s is not None for s in settle),
        "settle_time_s": max(settle) if all(s is not None for s in settle) else None,
        "formed_time_s": _max_all([f["formed_time_s"] for f in followers]),
        "worst_rms_e_l_m": _max([f["rms_e_l_m"] for f in followers]),
        "worst_rms_e_phi_deg": _max([f["rms_e_phi_deg"] for f in followers]),
        "messages_sent": int(res.messages_sent.sum()),
        "messages_delivered": int(res.messages_delivered),
        "messages_lost": int(res.messages_lost),
        "messages_repaired": int(getattr(res, "messages_repaired", 0)),
        "periodic_equivalent_messages": int(res.periodic_equivalent),
        "collisions": len(res.collisions),
        "min_distance_m": _r(np.nanmin(min_dist), 4) if np.isfinite(min_dist).any() else None,
        "leader_messages_sent": int(res.messages_sent[lk]),
        "wall_time_s": _r(res.wall_time, 3),
        "real_time_factor": _r(res.real_time_factor, 2),
        "controller_time_s": _r(res.controller_time, 3),
    }
    return {
        "scenario": sc.name,
        "controller": res.controller,
        "seed": res.extra.get("seed"),
        "duration_s": _r(res.t[-1] + sc.period, 3),
        "period_s": sc.period,
        "robots": len(ids),
        "comms_mode": res.extra.get("comms_mode"),
        "settle_band": {"e_l_m": SETTLE_E_L, "e_phi_deg": math.degrees(SETTLE_E_PHI), "formed_hold_s": FORMED_HOLD},
        "team": team,
        "followers": followers,
        "collision_events": [{"t_s": _r(t, 2), "ids": [a, b]} for t, a, b in res.collisions],
        "diagnostics": {"tracker_rejected_readings": res.extra.get("tracker_rejected", 0),
                        "avoidance_interventions": res.extra.get("avoidance_interventions", 0)},
    }


def _max_all(xs):
    return None if any(x is None for x in xs) else max(xs)


def _max(xs):
    xs = [x for x in xs if x is not None]
    return max(xs) if xs else None
