"""Follower controllers side by side, all behind one batch interface.

Every controller maps, for N followers at once, what each follower knows

* ``leaders``       (N, 3) its leader's pose in its own frame [m, m, rad] (estimated),
* ``leader_twists`` (N, 2) its leader's velocity as last received [m/s, rad/s],
* ``own_twists``    (N, 2) its own velocity [m/s, rad/s],
* ``slots``         (N, 2) its desired (l_d [m], phi_d [rad]),

to the velocity (N, 2) to apply during the next period and a status (N,) (0 = ok).
All respect the same :class:`~formation.sim.world.ActuatorLimits` and period.

* ``paper``   - the paper's method as written (``formation_cpp``, Method.PAPER, m = ``m``).
* ``refined`` - the core's default refined predictive controller (Method.REFINED).
* ``desai``   - Desai/Ostrowski/Kumar l-psi input-output feedback linearisation of an
  off-axis point, saturated to the velocity and acceleration limits.
* ``dwa``     - a one-step dynamic window: velocities reachable in one period, each held
  over a short horizon, scored by the predicted distance to the slot.

:class:`CollisionAvoidance` wraps any of them with a cost on predicted separation.
"""

from __future__ import annotations

import abc
import os

import numpy as np

from formation.errors import UserError
from formation.sim import geometry as geo
from formation.sim.world import ROBOT_RADIUS_M, ActuatorLimits


def import_core():
    """The C++ module, or a UserError that says how to build it."""
    try:
        import formation_cpp  # noqa: PLC0415
    except ImportError as exc:
        raise UserError(
            "the C++ module formation_cpp is not importable (" + str(exc) + "); install the "
            "package (bash tools/quickstart.sh install) or put its build dir on PYTHONPATH"
        ) from None
    return formation_cpp


class BatchController(abc.ABC):
    """N followers, one call."""

    name = "controller"

    def __init__(self, limits: ActuatorLimits, period: float):
        self.limits = limits
        self.period = float(period)

    #: (N, 12) the plans of the last step's followers, as ``formation_cpp.Plan.to_row`` rows
    #: (steps 0: none), or None for controllers that share only their velocity
    last_plans = None

    @abc.abstractmethod
    def step(self, leaders, leader_twists, own_twists, slots, neighbours=None, leader_plans=None,
             leads=None):
        """-> (twists (N, 2) float64, status (N,) int32). ``neighbours`` (N, K, 3), NaN-padded,
        are the poses of robots in view in each follower's frame (only some wrappers use it).
        ``leader_plans`` (N, 12): each leader's shared plan as a row (steps < 1: none);
        ``leads`` (N,) int: the generations of followers below each row (0: none). Controllers that do
        not use them ignore both."""

    def describe(self) -> dict:
        return {"name": self.name}

    def clip_window(self, own_twists, twists):
        """Clips commands to the acceleration window around own velocity, then to the
        velocity limits (the limits every controller shares)."""
        L, dt = self.limits, self.period
        v0, w0 = own_twists[:, 0], own_twists[:, 1]
        v = np.clip(twists[:, 0], v0 - L.a_max * dt, v0 + L.a_max * dt)
        w = np.clip(twists[:, 1], w0 - L.alpha_max * dt, w0 + L.alpha_max * dt)
        return np.stack([np.clip(v, L.v_min, L.v_max), np.clip(w, -L.omega_max, L.omega_max)], -1)


class CoreController(BatchController):
    """``formation_cpp.FormationController.step_batch`` (GIL released, one call for all).

    With ``threads`` > 1 and enough followers the batch is cut into that many contiguous
    chunks, each stepped by its own controller instance on its own thread (step_batch
    releases the GIL, and rows are independent, so the result is the same). The default
    is one thread: on a machine whose other cores are busy a second thread only waits.
    ``FORMATION_SIM_THREADS`` sets the default."""

    #: fewer followers than this per thread are not worth a thread hop
    MIN_ROWS_PER_THREAD = 24

    def __init__(self, limits, period, method="refined", horizon=10, samples_v=21,
                 samples_omega=21, threads=None, **extra):
        super().__init__(limits, period)
        fc = import_core()
        if threads is None:
            threads = int(os.environ.get("FORMATION_SIM_THREADS", "1") or 1)
        self.threads = max(1, int(threads))
        self._pool = None
        self.name = method
        self.horizon = int(horizon)
        m = fc.Method.PAPER if method == "paper" else fc.Method.REFINED
        kwargs = dict(period=self.period, horizon=self.horizon, samples_v=int(samples_v),
                      samples_omega=int(samples_omega), limits=fc.Limits(**limits.as_dict()), method=m)
        kwargs.update(extra)
        try:
            self.config = fc.ControllerConfig(**kwargs)
            self.ctrls = [fc.FormationController(self.config) for _ in range(self.threads)]
        except (ValueError, TypeError) as exc:
            raise UserError(f"controller {method}: {exc}") from None
        self.params = {k: v for k, v in kwargs.items() if k not in ("limits", "method")}

    def describe(self):
        return {"name": self.name, **{k: (v if isinstance(v, (int, float, bool)) else str(v))
                                      for k, v in self.params.items()}}

    def step(self, leaders, leader_twists, own_twists, slots, neighbours=None, leader_plans=None,
             leads=None, neighbour_states=None):
        """``neighbour_states`` (N, K, 5) [x, y, theta, v, omega] NaN-padded: robots each
        row keeps the config's safe_distance from, inside the predictive search (the core's
        separation term, docs/controller.md, "Collision avoidance")."""
        c = np.ascontiguousarray
        args = [c(leaders, float), c(leader_twists, float), c(own_twists, float), c(slots, float)]
        n = len(args[0])
        plans_in = None if leader_plans is None else c(leader_plans, float)
        leads = None if leads is None else c(leads, np.int32)
        nbs = None if neighbour_states is None else c(neighbour_states, float)
        plans_out = np.zeros((n, 12))
        chunks = min(self.threads, n // self.MIN_ROWS_PER_THREAD)
        if chunks <= 1:
            tw, _cost, status = self.ctrls[0].step_batch(*args, leader_plans=plans_in, plans_out=plans_out,
                                                         leads=leads, neighbours=nbs)
            self.last_plans = plans_out
            return np.asarray(tw, dtype=float), np.asarray(status, dtype=np.int32)
        if self._pool is None:
            from concurrent.futures import ThreadPoolExecutor  # noqa: PLC0415

            self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix="formation-ctrl")
        cuts = np.linspace(0, n, chunks + 1).astype(int)
        futs = [self._pool.submit(
            self.ctrls[k].step_batch, *[a[cuts[k]:cuts[k + 1]] for a in args],
            leader_plans=None if plans_in is None else plans_in[cuts[k]:cuts[k + 1]],
            plans_out=plans_out[cuts[k]:cuts[k + 1]],
            leads=None if leads is None else leads[cuts[k]:cuts[k + 1]],
            neighbours=None if nbs is None else nbs[cuts[k]:cuts[k + 1]]) for k in range(chunks)]
        parts = [f.result() for f in futs]
        tw = np.concatenate([np.asarray(p[0], dtype=float) for p in parts])
        status = np.concatenate([np.asarray(p[2], dtype=np.int32) for p in parts])
        self.last_plans = plans_out
        return tw, status


class DesaiController(BatchController):
    """l-psi feedback linearisation (Desai, Ostrowski & Kumar, ICRA 1998 / T-RA 2001).

    The follower controls a point P a distance ``d`` ahead of its centre. With p = P in
    the leader's frame, dp/dt = -omega_L J p + R(theta_F - theta_L) [v_F, d omega_F] -
    [v_L, 0]; asking for l' = k_l (l_d - l), psi' = k_psi wrap(psi_d - psi) in polar
    coordinates of p and solving for (v_F, omega_F) gives the classic law. The desired
    point is the slot plus d along the leader's heading, so the centre sits in the slot
    when the follower is parallel to its leader. The result is saturated to the
    acceleration window and velocity limits, which the linearisation does not know about.
    """

    name = "desai"

    def __init__(self, limits, period, d=0.2, k_l=1.0, k_psi=1.0):
        super().__init__(limits, period)
        if not d > 0:
            raise UserError(f"controller desai: d must be > 0 [m], got {d}")
        self.d, self.k_l, self.k_psi = float(d), float(k_l), float(k_psi)

    def describe(self):
        return {"name": self.name, "d": self.d, "k_l": self.k_l, "k_psi": self.k_psi}

    def step(self, leaders, leader_twists, own_twists, slots, neighbours=None, leader_plans=None,
             leads=None):
        d = self.d
        f = geo.inverse(leaders)                    # F in L's frame
        fth = f[:, 2]
        p = f[:, :2] + d * np.stack([np.cos(fth), np.sin(fth)], -1)
        pd = geo.slot_position(slots) + np.array([d, 0.0])
        l, psi = np.hypot(p[:, 0], p[:, 1]), np.arctan2(p[:, 1], p[:, 0])
        l_d, psi_d = np.hypot(pd[:, 0], pd[:, 1]), np.arctan2(pd[:, 1], pd[:, 0])
        er = np.stack([np.cos(psi), np.sin(psi)], -1)
        et = np.stack([-np.sin(psi), np.cos(psi)], -1)
        u = (self.k_l * (l_d - l))[:, None] * er + (l * self.k_psi * geo.wrap_pi(psi_d - psi))[:, None] * et
        vl, wl = leader_twists[:, 0], leader_twists[:, 1]
        rhs = u + wl[:, None] * np.stack([-p[:, 1], p[:, 0]], -1)
        rhs[:, 0] += vl
        c, s = np.cos(fth), np.sin(fth)   # R(-fth) rhs
        v = c * rhs[:, 0] + s * rhs[:, 1]
        w = (-s * rhs[:, 0] + c * rhs[:, 1]) / d
        raw = np.stack([v, w], -1)
        ok = np.isfinite(raw).all(1) & np.isfinite(own_twists).all(1)
        raw[~ok] = 0.0
        out = self.clip_window(np.where(np.isfinite(own_twists), own_twists, 0.0), raw)
        return out, np.where(ok, 0, 1).astype(np.int32)


def _window(limits, period, own_twists, n_v, n_w):
    """Candidate velocities (N, n_v * n_w, 2) reachable within one period."""
    L = limits
    v0, w0 = own_twists[:, 0], own_twists[:, 1]
    t = np.linspace(-1.0, 1.0, n_v)
    vs = np.clip(v0[:, None] + L.a_max * period * t[None], L.v_min, L.v_max)
    t = np.linspace(-1.0, 1.0, n_w)
    ws = np.clip(w0[:, None] + L.alpha_max * period * t[None], -L.omega_max, L.omega_max)
    V = np.repeat(vs, n_w, axis=1)
    W = np.tile(ws, (1, n_v))
    return np.stack([V, W], -1)


def _formation_cost(cands, leaders, leader_twists, slots, horizon, heading_weight, steps=4, heading_ref="slot"):
    """Mean over ``steps`` times in (0, horizon] of the squared distance from the follower
    to its slot, both predicted with constant velocity, plus a heading-alignment term
    (in metres via l_d). cands (N, S, 2) -> (N, S).

    ``heading_ref="slot"``: the heading reference is the direction in which the slot itself
    moves: in the leader's frame the slot point (x_s, y_s) moves at (v_L - omega_L y_s,
    omega_L x_s), so on a circle the follower is asked to run tangent to its own concentric
    circle, not parallel to the leader (which would pull it off the slot). But a leader that
    is itself a correcting follower has a jittery omega, and the reference swings with it
    (about 20 deg for 0.1 rad/s at 1.2 m behind): deep chains and grids go unstable.
    ``heading_ref="leader"``: parallel to the leader (string-stable, biased on circles)."""
    n, s = cands.shape[:2]
    cost = np.zeros((n, s))
    sxy = geo.slot_position(slots)
    vl, wl = leader_twists[:, 0], leader_twists[:, 1]
    svx, svy = vl - wl * sxy[:, 1], wl * sxy[:, 0]
    # a slot that barely moves has no direction: fade to the leader's heading below 5 cm/s
    # (otherwise a leader at rest with a little omega would ask for +-90 deg)
    fade = np.clip((np.hypot(svx, svy) - 0.02) / 0.03, 0.0, 1.0)
    head_ref = fade * np.arctan2(svy, svx) if heading_ref == "slot" else np.zeros(n)
    v, w = cands[..., 0], cands[..., 1]
    l_d = slots[:, None, 0]
    for k in range(1, steps + 1):
        t = horizon * k / steps
        # the candidate's exact arc from the follower's origin (chord form, as geo.predict)
        half = 0.5 * w * t
        s1, c1 = np.sin(half), np.cos(half)
        small = np.abs(half) < 1e-6
        chord = v * t * np.where(small, 1.0, s1 / np.where(small, 1.0, half))   # v t sinc(half)
        ex = chord * c1
        ey = chord * s1
        lp = geo.predict(leaders, leader_twists, t)               # (N, 3) in F-now frame
        c, sn = np.cos(lp[:, 2]), np.sin(lp[:, 2])
        ex -= (lp[:, 0] + c * sxy[:, 0] - sn * sxy[:, 1])[:, None]
        ey -= (lp[:, 1] + sn * sxy[:, 0] + c * sxy[:, 1])[:, None]
        head = np.mod(2 * half - (lp[:, 2] + head_ref)[:, None] + np.pi, 2 * np.pi) - np.pi
        head *= l_d
        cost += ex * ex + ey * ey + heading_weight * head * head
    return cost / steps, None


def _separation_penalty(cands, neighbours, neigh_twists, horizon, safe, steps=5):
    """Sum over time samples of max(0, safe - distance)^2 to robots in view, and whether
    any sample comes within one robot diameter. neighbours (N, K, 3) NaN-padded."""
    n, s = cands.shape[:2]
    origin = np.zeros((n, s, 3))
    pen = np.zeros((n, s))
    hit = np.zeros((n, s), dtype=bool)
    for k in range(1, steps + 1):
        t = horizon * k / steps
        fp = geo.predict(origin, cands, t)[..., :2]               # (N, S, 2)
        npos = geo.predict(neighbours[..., :3], neigh_twists, t)[..., :2]  # (N, K, 2)
        dist = np.linalg.norm(fp[:, :, None, :] - npos[:, None, :, :], axis=-1)  # (N,S,K)
        dist = np.where(np.isnan(dist), np.inf, dist)
        pen += (np.maximum(0.0, safe - dist) ** 2).sum(-1)
        hit |= (dist < 2 * ROBOT_RADIUS_M).any(-1)
    return pen, hit


class DynamicWindowController(BatchController):
    """One-step dynamic window (Fox, Burgard & Thrun 1997) aimed at the slot.

    Candidates: a samples_v x samples_omega grid of the velocities reachable in one period.
    Each is held constant for ``horizon_s`` [s]; the leader is predicted with its received
    velocity; the score is the mean squared distance to the moving slot over the horizon
    plus ``heading_weight`` times the squared heading misalignment (as arc length l_d *
    angle) against ``heading_ref`` (see :func:`_formation_cost`). Unlike the paper's method
    it never plans a change of velocity.
    """

    name = "dwa"

    def __init__(self, limits, period, horizon_s=1.0, samples_v=21, samples_omega=21,
                 heading_weight=0.1, heading_ref="slot"):
        super().__init__(limits, period)
        if heading_ref not in ("slot", "leader"):
            raise UserError(f"controller dwa: heading_ref must be slot or leader, got {heading_ref!r}")
        self.heading_ref = heading_ref
        # H2 (issue 22, item 10): upper bounds too; samples_v=1000000 or horizon_s=1e9 ran
        # without end. 201 samples as the core controller; 60 s is 600 rollout steps at 0.1 s.
        if not 0 < horizon_s <= 60:
            raise UserError(f"controller dwa: horizon_s must be in (0, 60] [s], got {horizon_s}")
        self.horizon_s, self.heading_weight = float(horizon_s), float(heading_weight)
        self.n_v, self.n_w = int(samples_v), int(samples_omega)
        if not (2 <= self.n_v <= 201 and 2 <= self.n_w <= 201):
            raise UserError("controller dwa: samples_v and samples_omega must be in 2..201")

    def describe(self):
        return {"name": self.name, "horizon_s": self.horizon_s, "samples_v": self.n_v,
                "samples_omega": self.n_w, "heading_weight": self.heading_weight, "heading_ref": self.heading_ref}

    def step(self, leaders, leader_twists, own_twists, slots, neighbours=None, leader_plans=None,
             leads=None):
        ok = np.isfinite(leaders).all(1) & np.isfinite(leader_twists).all(1) & \
            np.isfinite(own_twists).all(1) & np.isfinite(slots).all(1)
        own = np.where(np.isfinite(own_twists), own_twists, 0.0)
        out = self.clip_window(own, np.zeros_like(own))            # fallback: brake
        if ok.any():
            k = np.nonzero(ok)[0]
            cands = _window(self.limits, self.period, own[k], self.n_v, self.n_w)
            cost, _ = _formation_cost(cands, leaders[k], leader_twists[k], slots[k],
                                      self.horizon_s, self.heading_weight, heading_ref=self.heading_ref)
            best = cost.argmin(1)
            out[k] = cands[np.arange(len(k)), best]
        return out, np.where(ok, 0, 1).astype(np.int32)


class CollisionAvoidance(BatchController):
    """Inter-robot collision avoidance around any controller (the paper has none).

    Around the core's predictive controllers (``paper``, ``refined``) avoidance is part of
    the search: every candidate plan pays the core's separation term (weight_separation x
    intrusion^2 into ``safe_distance``, per period of the horizon) for the robots in view,
    predicted as below, so the robot brakes or turns aside as smoothly as it tracks
    (docs/controller.md, "Collision avoidance"); formation-robot does the same.

    Around the other controllers, the inner controller's command is kept unless, held for ``horizon_s``, it comes closer
    than ``safe_distance`` (centre to centre) to a robot in view. Then the follower picks,
    from the velocities reachable in one period, the one minimising the dynamic-window
    formation cost plus ``weight`` times the summed squared intrusion into the safe
    distance (candidates that touch another robot are dropped if any does not). Robots in
    view are predicted to move at the leader's received speed along their own measured
    heading (the team's common motion); the leader with its received velocity.
    """

    def __init__(self, inner: BatchController, safe_distance=0.65, horizon_s=1.0,
                 weight=50.0, samples=15):
        super().__init__(inner.limits, inner.period)
        self.inner = inner
        self.name = inner.name
        self.safe, self.horizon_s, self.weight = float(safe_distance), float(horizon_s), float(weight)
        self.samples = int(samples)
        self.interventions = 0
        self.in_core = isinstance(inner, CoreController)
        if self.in_core:
            fc = import_core()
            cfg = inner.config
            cfg.safe_distance = self.safe
            cfg.contact_distance = min(cfg.contact_distance, self.safe)  # a margin set below 0.5 m
            cfg.weight_separation = self.weight
            inner.config = cfg
            inner.ctrls = [fc.FormationController(cfg) for _ in inner.ctrls]

    def describe(self):
        return {**self.inner.describe(), "avoidance": {"safe_distance_m": self.safe,
                                                       "horizon_s": self.horizon_s, "weight": self.weight}}

    def step(self, leaders, leader_twists, own_twists, slots, neighbours=None, leader_plans=None,
             leads=None):
        if self.in_core:
            return self._step_in_core(leaders, leader_twists, own_twists, slots, neighbours,
                                      leader_plans, leads)
        out, status = self.inner.step(leaders, leader_twists, own_twists, slots,
                                      leader_plans=leader_plans, leads=leads)
        self.last_plans = self.inner.last_plans
        if neighbours is None or neighbours.shape[1] == 0:
            return out, status
        nt = self._neighbour_twists(neighbours, leaders, leader_twists)
        near = np.isfinite(neighbours[..., 0]) & (np.linalg.norm(np.nan_to_num(neighbours[..., :2], nan=1e9), axis=-1)
                                                   < self.safe + 2 * self.horizon_s * self.limits.v_max)
        k = np.nonzero(near.any(1) & (status == 0))[0]
        if len(k) == 0:
            return out, status
        pen, _ = _separation_penalty(out[k, None, :], neighbours[k], nt[k], self.horizon_s, self.safe)
        k = k[pen[:, 0] > 0]
        if len(k) == 0:
            return out, status
        self.interventions += len(k)
        own = np.where(np.isfinite(own_twists[k]), own_twists[k], 0.0)
        cands = _window(self.limits, self.period, own, self.samples, self.samples)
        cost, _ = _formation_cost(cands, leaders[k], leader_twists[k], slots[k], self.horizon_s, 0.1)
        pen, hit = _separation_penalty(cands, neighbours[k], nt[k], self.horizon_s, self.safe)
        total = cost + self.weight * pen
        some_free = (~hit).any(1, keepdims=True)
        total = np.where(hit & some_free, np.inf, total)
        best = total.argmin(1)
        out[k] = cands[np.arange(len(k)), best]
        if self.last_plans is not None:
            # the plan shared must be what the robot does: an overridden command is sent as
            # a plan that holds it
            self.last_plans = self.last_plans.copy()
            self.last_plans[k, 0:2] = out[k]   # PlanRow.V, OMEGA
            self.last_plans[k, 2:4] = 0.0      # PlanRow.ACCEL, ALPHA
        return out, status

    def _neighbour_twists(self, neighbours, leaders, leader_twists):
        """(N, K, 2) the velocity each robot in view is taken to keep: the leader itself (the
        robot nearest its estimated pose) its received velocity; any other robot the
        velocity its follower estimated from successive sightings (neighbours' columns 3-4,
        formation.sim.neighbours), or, before it has one, the leader's received speed along
        its own measured heading (the team's common motion)."""
        nt = np.zeros(neighbours.shape[:2] + (2,))
        nt[..., 0] = leader_twists[:, None, 0]
        if neighbours.shape[-1] >= 5:
            seen = np.isfinite(neighbours[..., 3]) & np.isfinite(neighbours[..., 4])
            nt[seen] = neighbours[..., 3:5][seen]
        gap = np.linalg.norm(neighbours[..., :2] - leaders[:, None, :2], axis=-1)
        gap = np.where(np.isnan(gap), np.inf, gap)
        is_leader = gap < 0.15
        nt[is_leader] = np.broadcast_to(leader_twists[:, None, :], nt.shape)[is_leader]
        return nt

    def _step_in_core(self, leaders, leader_twists, own_twists, slots, neighbours, leader_plans, leads):
        states = None
        if neighbours is not None and neighbours.shape[1] > 0:
            reach = self.safe + 2.0 * self.inner.horizon * self.period * self.limits.v_max
            dist = np.linalg.norm(np.nan_to_num(neighbours[..., :2], nan=1e9), axis=-1)
            near = np.isfinite(neighbours[..., 0]) & (dist < reach)
            if near.any():
                kmax = int(near.sum(1).max())
                order = np.argsort(np.where(near, dist, np.inf), axis=1)[:, :kmax]
                rows = np.arange(len(neighbours))[:, None]
                nt = self._neighbour_twists(neighbours, leaders, leader_twists)
                states = np.concatenate([neighbours[..., :3], nt], axis=-1)[rows, order]
                states[~near[rows, order]] = np.nan
                self.interventions += int(near.any(1).sum())
        out, status = self.inner.step(leaders, leader_twists, own_twists, slots,
                                      leader_plans=leader_plans, leads=leads, neighbour_states=states)
        self.last_plans = self.inner.last_plans
        return out, status


#: controller name -> (class or core method, allowed parameters and their types)
CONTROLLERS = {
    "paper": {"m": int, "samples_v": int, "samples_omega": int},
    "refined": {"m": int, "samples_v": int, "samples_omega": int, "weight_l": float,
                "weight_phi": float, "terminal_weight": float, "weight_omega": float,
                "refine_levels": int, "refine_samples": int, "weight_heading": float,
                "heading_own_rate": float, "weight_heading_leaf": float, "heading_band": float,
                "weight_heading_near": float},
    "desai": {"d": float, "k_l": float, "k_psi": float},
    "dwa": {"horizon_s": float, "samples_v": int, "samples_omega": int, "heading_weight": float,
            "heading_ref": str},
}

#: the paper does not give m; 10 periods (1 s) settles Table 1 quickly (FIELD_NOTES)
DEFAULT_PAPER_M = 10


def parse_spec(spec: str, where: str = "controller") -> tuple[str, dict]:
    """'paper:m=1' -> ('paper', {'m': 1}). Several parameters: 'dwa:horizon_s=2:samples_v=11'."""
    parts = [p.strip() for p in str(spec).split(":")]
    name = parts[0]
    if name not in CONTROLLERS:
        raise UserError(f"{where}: unknown controller {name!r} (known: {', '.join(CONTROLLERS)})")
    params = {}
    for p in parts[1:]:
        if "=" not in p:
            raise UserError(f"{where}: {spec!r}: expected key=value after ':', got {p!r}")
        k, v = (s.strip() for s in p.split("=", 1))
        if k not in CONTROLLERS[name]:
            raise UserError(f"{where}: {spec!r}: {name} has no parameter {k!r} "
                            f"(known: {', '.join(CONTROLLERS[name])})")
        try:
            params[k] = CONTROLLERS[name][k](v)
        except ValueError:
            raise UserError(f"{where}: {spec!r}: {k} must be a {CONTROLLERS[name][k].__name__}, got {v!r}") from None
    return name, params


def make_controller(name: str, params: dict, limits: ActuatorLimits, period: float) -> BatchController:
    params = dict(params)
    if name in ("paper", "refined"):
        m = params.pop("m", DEFAULT_PAPER_M)
        return CoreController(limits, period, method=name, horizon=m, **params)
    if name == "desai":
        return DesaiController(limits, period, **params)
    if name == "dwa":
        return DynamicWindowController(limits, period, **params)
    raise UserError(f"unknown controller {name!r}")
