"""Vectorised numpy reference of the acceleration-window l-phi controller search.

This is an independent float64 re-implementation of the search that
``formation::FormationController`` runs (paper section III, eqs. 6-10, plus the
``Refined`` method's weights and grid refinement).  It serves two purposes:

1. the baseline the C++ controller is benchmarked against (``bench/bench_controller.py``),
   so it is written to be a *good* numpy version: every candidate of a grid and every
   step of the horizon are scored in one broadcast, the leader trajectory is predicted
   once per control step, the follower's heading trig is computed once per angular
   acceleration and shared by every linear acceleration (the velocity only scales the
   unit-speed arc), and the rotation into the leader frame is folded into per-step
   constants;
2. an independent cross-check of the C++ results
   (``tests/python/test_controller_vs_numpy.py``).

The search, in the follower's body frame at time k (follower at the origin, heading 0):

* grid a_k = -a_max + 2 a_max k/(Na-1), alpha_j likewise over [-alpha_max, alpha_max];
* velocity sequence (eq. 10, each component clipped to its own limit), i = 1..m:
  v_i = clip(v0 + a delta i, v_min, v_max), w_i = clip(w0 + alpha delta i, +-omega_max);
  (the C++ widens that box towards v0/w0 when the current twist lies outside the limits,
  so that it returns into them at the acceleration limit instead of jumping; the two
  agree whenever own_twist is within the limits, the only case the cross-check uses);
* exact-arc prediction per period (eq. 4) for follower and leader (leader twist held);
* q_i = R(-thL_i)(pF_i - pL_i), l_i = |q_i|, phi_i = atan2(q_y, q_x),
  e_l = l_d - l_i, e_phi = wrap_pi(phi_d - phi_i);
* term_i = wl e_l^2 + wp (s e_phi)^2, s = l_d if phi_as_arc else 1;
* V = tw term_m + mean(term_1..term_{m-1}) (V = tw term_1 for m = 1);
* ``PAPER``: wl = wp = tw = 1, s = 1, no refinement.  ``REFINED``: the configured
  weights, then ``refine_levels`` levels of ``refine_samples`` x ``refine_samples``
  points centred on the best so far, spanning the previous level's cell (+-1/2 of its
  spacing, so the spacing shrinks by refine_samples - 1 per level), clipped into the
  acceleration box; a level's best replaces the incumbent only if strictly lower.
  Ties go to the lowest row-major index (a outer, alpha inner); costs within a relative
  1e-12 (``TIE_RTOL``) count as tied, so that float64 rounding noise between identical
  plans does not decide the tie.

No command-line interface: import it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

import numpy as np

__all__ = [
    "NumpyConfig",
    "make_config",
    "numpy_step",
    "numpy_cost",
    "numpy_cost_fast",
    "numpy_step_batch",
    "leader_trajectory",
    "wrap_pi",
    "sinc",
    "random_inputs",
]

TWO_PI = 2.0 * math.pi


@dataclasses.dataclass
class NumpyConfig:
    """The controller configuration (same fields and defaults as ``ControllerConfig``)."""

    period: float = 0.1
    horizon: int = 10
    samples_v: int = 21
    samples_omega: int = 21
    v_min: float = 0.0
    v_max: float = 0.6
    omega_max: float = 1.5
    a_max: float = 0.5
    alpha_max: float = 3.0
    method: str = "REFINED"  # "PAPER" or "REFINED"
    weight_l: float = 1.0
    weight_phi: float = 1.0
    phi_as_arc: bool = True
    terminal_weight: float = 1.0
    weight_omega: float = 0.0
    #: the heading term of a robot with no followers (the core's weight_heading_leaf): its
    #: reference is the slot's direction of motion under the leader's velocity
    weight_heading_leaf: float = 0.01
    heading_band: float = 0.3   #: [m] the heading term fades with the current slot error
    refine_levels: int = 5
    refine_samples: int = 5

    @property
    def is_paper(self) -> bool:
        return self.method == "PAPER"

    def effective_omega(self) -> float:
        """Weight of (omega_F - omega_L)^2 actually used (0 for the paper's method)."""
        return 0.0 if self.is_paper else float(self.weight_omega)

    def effective_heading(self) -> float:
        """Weight of (l_d (theta_F - theta_ref))^2 actually used (0 for the paper's method)."""
        return 0.0 if self.is_paper else float(self.weight_heading_leaf)

    def effective(self):
        """(wl, wp, phi_scale_is_l_d, tw, refine_levels) actually used by the search."""
        if self.is_paper:
            return 1.0, 1.0, False, 1.0, 0
        return (float(self.weight_l), float(self.weight_phi), bool(self.phi_as_arc),
                float(self.terminal_weight), int(self.refine_levels))


#: [m/s] the core's floor on the slot's forward speed in the heading reference
REF_MIN_SPEED = 0.02


def heading_band_factor(leader, slot, band):
    """band^2 / (band^2 + e^2), e = the current distance from the slot (the core's fade)."""
    xl, yl, thl = (float(q) for q in leader)
    # the follower (origin) seen from the leader
    fx = -(math.cos(thl) * xl + math.sin(thl) * yl)
    fy = math.sin(thl) * xl - math.cos(thl) * yl
    l_d, phi_d = float(slot[0]), float(slot[1])
    l = math.hypot(fx, fy)
    e_l = l_d - l
    e_phi = float(wrap_pi(phi_d - math.atan2(fy, fx)))
    return band * band / (band * band + e_l * e_l + (l_d * e_phi) ** 2)


def heading_reference(slot, leader_twist, leader_theta):
    """theta_ref at each step: the leader's heading plus the direction of the slot's
    motion when the formation turns rigidly at the leader's rate (the core's kernel)."""
    l_d, phi_d = float(slot[0]), float(slot[1])
    vl, wlr = float(leader_twist[0]), float(leader_twist[1])
    xs, ys = l_d * math.cos(phi_d), l_d * math.sin(phi_d)
    return leader_theta + math.atan2(wlr * xs, max(vl - wlr * ys, REF_MIN_SPEED))


_LIMIT_FIELDS = ("v_min", "v_max", "omega_max", "a_max", "alpha_max")


def _method_name(m: Any) -> str:
    s = str(getattr(m, "name", m)).upper()
    s = s.rsplit(".", 1)[-1]
    if s in ("0", "PAPER"):
        return "PAPER"
    if s in ("1", "REFINED"):
        return "REFINED"
    raise ValueError(f"method: unknown controller method {m!r} (PAPER or REFINED)")


def make_config(cfg: Any = None, **overrides) -> NumpyConfig:
    """Build a :class:`NumpyConfig` from None, a dict, a NumpyConfig, or any object with
    the ``ControllerConfig`` attributes (e.g. ``formation_cpp.ControllerConfig``; its
    ``limits`` sub-object is flattened).  A dict may give the limits either flat or as a
    ``limits`` mapping/object.  Keyword overrides are applied last."""
    out = NumpyConfig()
    fields = {f.name for f in dataclasses.fields(NumpyConfig)}
    src: dict = {}
    if cfg is None:
        pass
    elif isinstance(cfg, NumpyConfig):
        src = dataclasses.asdict(cfg)
    elif isinstance(cfg, Mapping):
        src = dict(cfg)
    else:  # attribute object (formation_cpp.ControllerConfig or a dataclass)
        for name in list(fields) + ["limits"]:
            if hasattr(cfg, name):
                src[name] = getattr(cfg, name)
    src.update(overrides)
    lim = src.pop("limits", None)
    if lim is not None:
        for name in _LIMIT_FIELDS:
            val = lim.get(name) if isinstance(lim, Mapping) else getattr(lim, name, None)
            if val is not None and name not in overrides:
                src.setdefault(name, val)
    for key, val in src.items():
        if key not in fields:
            raise ValueError(f"{key}: not a controller config field")
        setattr(out, key, val)
    out.method = _method_name(out.method)
    for name in ("horizon", "samples_v", "samples_omega", "refine_levels", "refine_samples"):
        setattr(out, name, int(getattr(out, name)))
    if out.horizon < 1:
        raise ValueError(f"horizon: must be >= 1, got {out.horizon}")
    if out.samples_v < 2 or out.samples_omega < 2:
        raise ValueError("samples_v/samples_omega: must be >= 2")
    if out.refine_samples < 2:
        raise ValueError(f"refine_samples: must be >= 2, got {out.refine_samples}")
    return out


# ----------------------------------------------------------------------------- helpers

def sinc(h):
    """sin(h)/h with sinc(0) = 1 (unnormalised; np.sinc is sin(pi x)/(pi x))."""
    return np.sinc(np.asarray(h, dtype=np.float64) / math.pi)


def _sinc_fast(h):
    """sin(h)/h elementwise (1 at 0): sin(x) == x for |x| < 1e-8 in double, so a zero
    is replaced by a tiny value instead of branching."""
    hh = np.where(h == 0.0, 1e-300, h)
    s = np.sin(hh)
    s /= hh
    return s


def wrap_pi(a):
    """Wrap angles to (-pi, pi]."""
    return math.pi - np.mod(math.pi - np.asarray(a, dtype=np.float64), TWO_PI)


def leader_trajectory(leader, leader_twist, period: float, horizon: int):
    """Leader poses at steps 1..m (x, y, theta arrays of length m), exact arcs with the
    leader's twist held constant, starting from ``leader`` = (x, y, theta)."""
    xl, yl, thl = (float(c) for c in leader)
    vl, wl = (float(c) for c in leader_twist)
    m = int(horizon)
    h = 0.5 * wl * period
    chord = vl * period * float(sinc(h))  # same for every step
    # heading at the start of step i (0-based) is thl + i*wl*delta
    th0 = thl + wl * period * np.arange(m, dtype=np.float64)
    x = xl + np.cumsum(chord * np.cos(th0 + h))
    y = yl + np.cumsum(chord * np.sin(th0 + h))
    th = thl + wl * period * np.arange(1, m + 1, dtype=np.float64)
    return x, y, th


class _Frame:
    """Per-control-step precomputation shared by every candidate and every level.

    Formulation (exact rewrites of the definition above, float64; positions as complex
    numbers x + iy):
    * the follower position after step i is sum_{k<=i} v_k u_k with u_k the unit-speed
      arc of period k, which depends on alpha only; so for a tensor grid it is one small
      matrix product v (n_a, m) @ U (m, n_w*m) with U[k, (j, i)] = u_jk [k <= i];
    * the rotation into the leader frame of step i, and additionally by -phi_d, is folded
      into U, and the leader's position into an extra row (against a column of ones in
      v), so q' = R(-thL_i - phi_d)(pF_i - pL_i) comes straight out of two products
      (x and y, each contiguous).  |q'| = l_i and atan2(q'_y, q'_x) = -wrap(phi_d - phi_i) (up to
      the sign at exactly +-pi), which enters the cost squared.
    """

    __slots__ = ("cfg", "v0", "w0", "l_d", "wl", "wp2", "levels", "steps_dt", "neg_off_x", "neg_off_y",
                 "rot_tri", "step_w", "wo", "omega_l", "wh", "th_ref")

    def __init__(self, leader, leader_twist, own_twist, slot, cfg: NumpyConfig):
        self.cfg = cfg
        m = cfg.horizon
        self.v0, self.w0 = float(own_twist[0]), float(own_twist[1])
        self.l_d, phi_d = float(slot[0]), float(slot[1])
        wl, wp, arc, tw, levels = cfg.effective()
        self.wo, self.omega_l = cfg.effective_omega(), float(leader_twist[1])
        s = self.l_d if arc else 1.0
        self.wl, self.wp2, self.levels = wl, wp * s * s, levels
        self.steps_dt, tri, self.step_w = _horizon_constants(m, cfg.period, tw)
        lx, ly, lth = leader_trajectory(leader, leader_twist, cfg.period, m)
        self.wh = cfg.effective_heading() * self.l_d * self.l_d
        if self.wh:
            self.wh *= heading_band_factor(leader, slot, cfg.heading_band)
        self.th_ref = heading_reference(slot, leader_twist, lth)
        rot = np.exp(-1j * (lth + phi_d))          # R(-thL_i - phi_d) as a complex factor
        off = rot * (lx + 1j * ly)                 # (m,)
        self.neg_off_x, self.neg_off_y = -off.real, -off.imag
        self.rot_tri = (rot * tri)[:, None, :]     # (m, 1, m): [k <= i] * rot_i

    def v_seq(self, accels):
        """(n_a, m + 1): v_i per plan, and a last column of ones (carries the offset)."""
        cfg = self.cfg
        m = cfg.horizon
        out = np.empty((len(accels), m + 1))
        v = np.multiply.outer(accels, self.steps_dt, out=out[:, :m])
        v += self.v0
        np.maximum(v, cfg.v_min, out=v)
        np.minimum(v, cfg.v_max, out=v)
        out[:, m] = 1.0
        return out

    def w_seq(self, alphas):
        cfg = self.cfg
        w = np.multiply.outer(alphas, self.steps_dt)
        w += self.w0
        np.maximum(w, -cfg.omega_max, out=w)
        return np.minimum(w, cfg.omega_max, out=w)

    def arc_operators(self, alphas):
        """(m + 1, n_w*m) real operators Ax, Ay with q'x = [v, 1] @ Ax (and y), laid out
        [alpha][step]; the last row holds minus the leader's rotated position."""
        delta = self.cfg.period
        w = self.w_seq(alphas)                     # (n_w, m)
        nw, m = w.shape
        h = w * (0.5 * delta)
        mid = np.cumsum(w, axis=-1)
        mid *= delta
        mid -= h                                   # heading at mid-arc: theta_{k-1} + h_k
        u = np.exp(1j * mid)
        u *= _sinc_fast(h)
        u *= delta                                 # unit-speed displacement of period k
        a = u.T[:, :, None] * self.rot_tri         # (m, n_w, m) complex: [k, j, i]
        ax = np.empty((m + 1, nw, m))
        ay = np.empty((m + 1, nw, m))
        ax[:m] = a.real
        ay[:m] = a.imag
        ax[m] = self.neg_off_x
        ay[m] = self.neg_off_y
        return ax.reshape(m + 1, -1), ay.reshape(m + 1, -1)

    def cost_grid(self, accels, alphas):
        """V for the tensor grid accels (n_a,) x alphas (n_w,) -> (n_a, n_w)."""
        shape = (len(accels), len(alphas), self.cfg.horizon)
        v = self.v_seq(accels)
        ax, ay = self.arc_operators(alphas)
        qx = (v @ ax).reshape(shape)
        qy = (v @ ay).reshape(shape)
        ang = np.arctan2(qy, qx)                   # = -e_phi
        qx *= qx
        qy *= qy
        qx += qy
        e_l = np.sqrt(qx, out=qx)
        e_l -= self.l_d                            # = -e_l
        e_l *= e_l
        if self.wl != 1.0:
            e_l *= self.wl
        ang *= ang
        ang *= self.wp2
        e_l += ang
        if self.wo:
            dw = self.w_seq(alphas) - self.omega_l        # (n_w, m)
            e_l += self.wo * dw * dw
        if self.wh:
            th = np.cumsum(self.w_seq(alphas), axis=-1) * self.cfg.period   # (n_w, m)
            dth = wrap_pi(th - self.th_ref)
            e_l += self.wh * dth * dth
        return e_l @ self.step_w


_CACHE: dict = {}


def _horizon_constants(m: int, delta: float, tw: float):
    """(delta*i for i=1..m, upper-triangular ones, per-step weights of V), cached."""
    key = ("h", m, delta, tw)
    got = _CACHE.get(key)
    if got is None:
        steps_dt = delta * np.arange(1, m + 1, dtype=np.float64)
        tri = np.triu(np.ones((m, m)))
        got = _CACHE[key] = (steps_dt, tri, _step_weights(m, tw))
    return got


def _grids(cfg: NumpyConfig):
    key = ("g", cfg.samples_v, cfg.samples_omega, cfg.a_max, cfg.alpha_max, cfg.refine_samples)
    got = _CACHE.get(key)
    if got is None:
        a_max, al_max = float(cfg.a_max), float(cfg.alpha_max)
        na, nw = cfg.samples_v, cfg.samples_omega
        ga = -a_max + 2.0 * a_max * np.arange(na) / (na - 1)
        gw = -al_max + 2.0 * al_max * np.arange(nw) / (nw - 1)
        n = cfg.refine_samples
        lin = np.arange(n) - 0.5 * (n - 1)  # offsets in units of the level's spacing
        got = _CACHE[key] = (ga, gw, lin)
    return got


def _step_weights(m: int, tw: float):
    if m == 1:
        return np.array([tw], dtype=np.float64)
    w = np.full(m, 1.0 / (m - 1))
    w[-1] = tw
    return w


#: Costs within this relative distance of each other count as tied.  Plans whose velocity
#: sequences coincide (a saturated speed or turn rate makes whole rows or columns of the
#: grid the same plan) have identical costs by definition, but the BLAS product that
#: scores them may round them differently by an ulp or two depending on their position;
#: without this tolerance the tie-break (lowest row-major index) and "replace only if
#: strictly lower" would follow that rounding noise, and the refinement would then start
#: from an arbitrary member of the tied set.
TIE_RTOL = 1e-12


def _first_min(cost) -> int:
    """Row-major index of the first cost tied (TIE_RTOL) with the minimum."""
    flat = cost.ravel()
    lo = flat.min()
    return int((flat <= lo + TIE_RTOL * lo).argmax())


def _first_min_rows(V):
    lo = V.min(axis=1, keepdims=True)
    return (V <= lo + TIE_RTOL * lo).argmax(axis=1)


def _search(fr: _Frame):
    cfg = fr.cfg
    a_max, al_max = float(cfg.a_max), float(cfg.alpha_max)
    na, nw = cfg.samples_v, cfg.samples_omega
    ga, gw, lin = _grids(cfg)
    cost = fr.cost_grid(ga, gw)
    k = _first_min(cost)
    ia, iw = divmod(k, nw)
    best_a, best_w, best_c = float(ga[ia]), float(gw[iw]), float(cost[ia, iw])
    ha = 2.0 * a_max / (na - 1)
    hw = 2.0 * al_max / (nw - 1)
    n = cfg.refine_samples
    evals = na * nw
    for _ in range(fr.levels):
        # n points spanning the previous level's cell: the spacing shrinks by n - 1.
        ha /= (n - 1)
        hw /= (n - 1)
        ra = np.clip(best_a + ha * lin, -a_max, a_max)
        rw = np.clip(best_w + hw * lin, -al_max, al_max)
        cost = fr.cost_grid(ra, rw)
        evals += n * n
        k = _first_min(cost)
        ia, iw = divmod(k, n)
        c = float(cost[ia, iw])
        if c < best_c - TIE_RTOL * best_c:
            best_a, best_w, best_c = float(ra[ia]), float(rw[iw]), c
    return best_a, best_w, best_c, evals


def numpy_step(leader, leader_twist, own_twist, slot, cfg=None) -> dict:
    """One control step of the reference search.

    leader = (xL, yL, thL) in the follower's body frame; leader_twist = (vL, wL);
    own_twist = (v0, w0); slot = (l_d, phi_d); cfg: dict / NumpyConfig /
    ``formation_cpp.ControllerConfig`` / None (defaults).
    Returns dict(v=, omega=, cost=, accel=, alpha=, evaluations=)."""
    c = cfg if isinstance(cfg, NumpyConfig) else make_config(cfg)
    fr = _Frame(leader, leader_twist, own_twist, slot, c)
    a, al, cost, evals = _search(fr)
    v1 = min(max(fr.v0 + a * c.period, c.v_min), c.v_max)
    w1 = min(max(fr.w0 + al * c.period, -c.omega_max), c.omega_max)
    return dict(v=v1, omega=w1, cost=cost, accel=a, alpha=al, evaluations=evals)


def numpy_cost(leader, leader_twist, own_twist, slot, accel, alpha, cfg=None) -> float:
    """V of eq. (8) (with the method's weights) of one constant-acceleration plan.

    Written literally from the definition (step-by-step arcs, R(-thL_i), hypot, atan2,
    wrap_pi), independently of the rewritten formulation the search uses."""
    c = cfg if isinstance(cfg, NumpyConfig) else make_config(cfg)
    m, delta = c.horizon, c.period
    v0, w0 = float(own_twist[0]), float(own_twist[1])
    l_d, phi_d = float(slot[0]), float(slot[1])
    wl, wp, arc, tw, _ = c.effective()
    wo = c.effective_omega()
    wh = c.effective_heading() * l_d * l_d
    if wh:
        wh *= heading_band_factor(leader, slot, c.heading_band)
    s = l_d if arc else 1.0
    xl, yl, thl = (float(q) for q in leader)
    vl, wlr = (float(q) for q in leader_twist)
    xf = yf = thf = 0.0
    terms = []
    for i in range(1, m + 1):
        v = min(max(v0 + float(accel) * delta * i, c.v_min), c.v_max)
        w = min(max(w0 + float(alpha) * delta * i, -c.omega_max), c.omega_max)
        h = 0.5 * w * delta
        xf += v * delta * float(sinc(h)) * math.cos(thf + h)
        yf += v * delta * float(sinc(h)) * math.sin(thf + h)
        thf += w * delta
        h = 0.5 * wlr * delta
        xl += vl * delta * float(sinc(h)) * math.cos(thl + h)
        yl += vl * delta * float(sinc(h)) * math.sin(thl + h)
        thl += wlr * delta
        dx, dy = xf - xl, yf - yl
        qx = math.cos(thl) * dx + math.sin(thl) * dy
        qy = -math.sin(thl) * dx + math.cos(thl) * dy
        e_l = l_d - math.hypot(qx, qy)
        e_phi = float(wrap_pi(phi_d - math.atan2(qy, qx)))
        dth = float(wrap_pi(thf - heading_reference(slot, leader_twist, thl)))
        terms.append(wl * e_l * e_l + wp * (s * e_phi) ** 2 + wo * (w - wlr) ** 2 + wh * dth * dth)
    if m == 1:
        return tw * terms[0]
    return tw * terms[-1] + math.fsum(terms[:-1]) / (m - 1)


def numpy_cost_fast(leader, leader_twist, own_twist, slot, accel, alpha, cfg=None) -> float:
    """The same V through the search's vectorised formulation (for self-checks)."""
    c = cfg if isinstance(cfg, NumpyConfig) else make_config(cfg)
    fr = _Frame(leader, leader_twist, own_twist, slot, c)
    return float(fr.cost_grid(np.array([float(accel)]), np.array([float(alpha)]))[0, 0])


# ------------------------------------------------------------------- batched variant

def numpy_step_batch(leaders, leader_twists, own_twists, slots, cfg=None, chunk: int = 32):
    """The same search for N independent followers at once, vectorised across followers
    too (the numpy counterpart of ``FormationController.step_batch``).

    leaders (N,3), leader_twists (N,2), own_twists (N,2), slots (N,2) ->
    dict(twists (N,2), costs (N,), accel (N,), alpha (N,)).  Followers are processed in
    chunks of ``chunk`` to keep the (chunk, Na, Nw, m) temporaries cache-sized."""
    c = cfg if isinstance(cfg, NumpyConfig) else make_config(cfg)
    L = np.asarray(leaders, dtype=np.float64).reshape(-1, 3)
    LT = np.asarray(leader_twists, dtype=np.float64).reshape(-1, 2)
    OT = np.asarray(own_twists, dtype=np.float64).reshape(-1, 2)
    S = np.asarray(slots, dtype=np.float64).reshape(-1, 2)
    n_all = L.shape[0]
    out_tw = np.empty((n_all, 2))
    out_c = np.empty(n_all)
    out_a = np.empty(n_all)
    out_w = np.empty(n_all)
    for lo in range(0, n_all, chunk):
        hi = min(n_all, lo + chunk)
        a, w, cost = _search_batch(L[lo:hi], LT[lo:hi], OT[lo:hi], S[lo:hi], c)
        out_a[lo:hi], out_w[lo:hi], out_c[lo:hi] = a, w, cost
        out_tw[lo:hi, 0] = np.clip(OT[lo:hi, 0] + a * c.period, c.v_min, c.v_max)
        out_tw[lo:hi, 1] = np.clip(OT[lo:hi, 1] + w * c.period, -c.omega_max, c.omega_max)
    return dict(twists=out_tw, costs=out_c, accel=out_a, alpha=out_w)


def _search_batch(L, LT, OT, S, c: NumpyConfig):
    m, delta = c.horizon, c.period
    n = L.shape[0]
    wl, wp, arc, tw, levels = c.effective()
    wo = c.effective_omega()
    wh = c.effective_heading()
    l_d = S[:, 0, None, None]                        # (n,1,1)
    wp2 = (wp * (S[:, 0] ** 2 if arc else np.ones(n)))[:, None, None]
    steps_dt, tri, step_w = _horizon_constants(m, delta, tw)
    # leader trajectories (n, m), as in leader_trajectory()
    h_l = 0.5 * LT[:, 1:2] * delta
    chord_l = LT[:, 0:1] * delta * _sinc_fast(h_l)
    th0 = L[:, 2:3] + LT[:, 1:2] * delta * np.arange(m)
    lx = L[:, 0:1] + np.cumsum(chord_l * np.cos(th0 + h_l), axis=1)
    ly = L[:, 1:2] + np.cumsum(chord_l * np.sin(th0 + h_l), axis=1)
    rot = np.exp(-1j * (th0 + LT[:, 1:2] * delta + S[:, 1:2]))   # (n, m)
    off = rot * (lx + 1j * ly)
    neg_off_x = -off.real[:, None, :]                               # (n, 1, m)
    neg_off_y = -off.imag[:, None, :]
    rot_tri = (rot[:, None, :] * tri)[:, :, None, :]              # (n, m, 1, m)
    v0 = OT[:, 0:1, None]
    w0 = OT[:, 1:2, None]
    if wh:
        lth = th0 + LT[:, 1:2] * delta                              # (n, m) leader heading at k+i
        xs, ys = S[:, 0:1] * np.cos(S[:, 1:2]), S[:, 0:1] * np.sin(S[:, 1:2])
        th_ref = lth + np.arctan2(LT[:, 1:2] * xs, np.maximum(LT[:, 0:1] - LT[:, 1:2] * ys, REF_MIN_SPEED))
        band = np.array([heading_band_factor(L[i], S[i], c.heading_band) for i in range(n)])
        wh_n = (wh * S[:, 0] ** 2 * band)[:, None, None]

    def cost(accels, alphas):  # accels (n, na), alphas (n, nw) -> (n, na, nw)
        na, nw = accels.shape[1], alphas.shape[1]
        vv = np.empty((n, na, m + 1))
        v = np.multiply(accels[:, :, None], steps_dt, out=vv[:, :, :m])
        v += v0
        np.maximum(v, c.v_min, out=v)
        np.minimum(v, c.v_max, out=v)                               # (n, na, m)
        vv[:, :, m] = 1.0
        w = alphas[:, :, None] * steps_dt
        w += w0
        np.maximum(w, -c.omega_max, out=w)
        np.minimum(w, c.omega_max, out=w)                           # (n, nw, m)
        h = w * (0.5 * delta)
        mid = np.cumsum(w, axis=-1)
        mid *= delta
        mid -= h
        u = np.exp(1j * mid)
        u *= _sinc_fast(h)
        u *= delta
        a = u.transpose(0, 2, 1)[:, :, :, None] * rot_tri           # (n, m, nw, m)
        ax = np.empty((n, m + 1, nw, m))
        ay = np.empty((n, m + 1, nw, m))
        ax[:, :m] = a.real
        ay[:, :m] = a.imag
        ax[:, m] = neg_off_x
        ay[:, m] = neg_off_y
        qx = np.matmul(vv, ax.reshape(n, m + 1, nw * m))            # (n, na, nw*m)
        qy = np.matmul(vv, ay.reshape(n, m + 1, nw * m))
        ang = np.arctan2(qy, qx)
        qx *= qx
        qy *= qy
        qx += qy
        e_l = np.sqrt(qx, out=qx)
        e_l -= l_d
        e_l *= e_l
        if wl != 1.0:
            e_l *= wl
        ang *= ang
        ang *= wp2
        e_l += ang
        e4 = e_l.reshape(n, na, nw, m)
        if wo:
            dw = w - LT[:, 1, None, None]                           # (n, nw, m)
            e4 += wo * (dw * dw)[:, None]
        if wh:
            dth = wrap_pi(np.cumsum(w, axis=-1) * delta - th_ref[:, None, :])   # (n, nw, m)
            e4 += (wh_n * dth * dth)[:, None]
        return e4 @ step_w

    a_max, al_max = float(c.a_max), float(c.alpha_max)
    na, nw = c.samples_v, c.samples_omega
    ga, gw, lin = _grids(c)
    V = cost(np.broadcast_to(ga, (n, na)), np.broadcast_to(gw, (n, nw))).reshape(n, -1)
    k = _first_min_rows(V)
    rows = np.arange(n)
    best_c = V[rows, k]
    best_a = ga[k // nw]
    best_w = gw[k % nw]
    ha = 2.0 * a_max / (na - 1)
    hw = 2.0 * al_max / (nw - 1)
    ns = c.refine_samples
    for _ in range(levels):
        ha /= (ns - 1)
        hw /= (ns - 1)
        ra = np.clip(best_a[:, None] + ha * lin, -a_max, a_max)
        rw = np.clip(best_w[:, None] + hw * lin, -al_max, al_max)
        V = cost(ra, rw).reshape(n, -1)
        k = _first_min_rows(V)
        cnew = V[rows, k]
        better = cnew < best_c - TIE_RTOL * best_c
        best_c = np.where(better, cnew, best_c)
        best_a = np.where(better, ra[rows, k // ns], best_a)
        best_w = np.where(better, rw[rows, k % ns], best_w)
    return best_a, best_w, best_c


def to_cpp_config(fc, cfg=None):
    """The ``formation_cpp.ControllerConfig`` (module ``fc``) equal to a numpy config."""
    c = cfg if isinstance(cfg, NumpyConfig) else make_config(cfg)
    return fc.ControllerConfig(
        period=c.period, horizon=c.horizon, samples_v=c.samples_v,
        samples_omega=c.samples_omega,
        limits=fc.Limits(v_min=c.v_min, v_max=c.v_max, omega_max=c.omega_max,
                         a_max=c.a_max, alpha_max=c.alpha_max),
        method=getattr(fc.Method, c.method), weight_l=c.weight_l, weight_phi=c.weight_phi,
        phi_as_arc=c.phi_as_arc, terminal_weight=c.terminal_weight,
        weight_omega=c.weight_omega, weight_heading_leaf=c.weight_heading_leaf,
        heading_band=c.heading_band,
        refine_levels=c.refine_levels, refine_samples=c.refine_samples)


# ------------------------------------------------------------------ shared test inputs

def random_inputs(rng, n: int, cfg=None):
    """n realistic controller inputs, as arrays: leaders (n,3) (leader 0.5-1.5 m away at
    any bearing, heading within +-60 deg of the follower's), leader_twists (n,2) and
    own_twists (n,2) within the limits, slots (n,2) (l_d 0.5-1.2 m, phi_d anywhere from
    beside to behind the leader, in [pi/3, 5pi/3]).  ``rng`` is a numpy Generator."""
    c = cfg if isinstance(cfg, NumpyConfig) else make_config(cfg)
    d = rng.uniform(0.5, 1.5, n)
    bearing = rng.uniform(-math.pi, math.pi, n)
    leaders = np.stack([d * np.cos(bearing), d * np.sin(bearing),
                        rng.uniform(-math.pi / 3, math.pi / 3, n)], axis=1)
    leader_twists = np.stack([rng.uniform(c.v_min, c.v_max, n),
                              rng.uniform(-0.7, 0.7, n) * c.omega_max], axis=1)
    own_twists = np.stack([rng.uniform(c.v_min, c.v_max, n),
                           rng.uniform(-1.0, 1.0, n) * c.omega_max], axis=1)
    slots = np.stack([rng.uniform(0.5, 1.2, n),
                      rng.uniform(math.pi / 3, 5 * math.pi / 3, n)], axis=1)
    return leaders, leader_twists, own_twists, slots
