"""Communication model: leaders tell their followers their velocity over a lossy,
delayed wireless link.

The paper's point (section I): a follower needs its leader's velocity, but only when it
changes, so a leader sends ``(v, omega)`` only when it differs from the last value it sent
by more than a threshold. Periodic sending, every period, is there for comparison.

A robot whose controller makes a plan (``formation_cpp.Plan``, docs/controller.md) sends
it in the same message. On change, it then sends when its new plan differs from what the
last plan it sent predicts for the same periods by more than the same thresholds, at any
period of the plan: a robot that keeps doing what it announced sends nothing.
Each message is one broadcast; every subscriber receives it after ``latency`` (plus
uniform jitter) unless it is lost (independently per subscriber, ``loss_prob``).

``reliable`` (the default) models what ``formation-robot`` does on Cyclone DDS (reliable,
keep-last 1, docs/deployment.md): a lost sample is repaired by the transport, not dropped.
The writer announces its samples with a heartbeat every ``repair_s``; a reader that missed
one answers with a NACK and the writer sends it again, each attempt lost with the same
chance. A repaired sample thus arrives after the first heartbeat (uniform in
[0, repair_s]), one more ``repair_s`` for each further attempt, and two more latencies
(NACK back, resend forth) per attempt. A newer sample that arrives first wins, as with
keep-last 1. Repairs are transport traffic: they are counted apart (``repaired``), not as
messages sent. ``reliable: false`` is best effort: a lost message is gone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class CommsConfig:
    mode: str = "on_change"       #: "on_change" (the paper) or "periodic"
    threshold_v: float = 0.01     #: [m/s] on_change: send when |v - v_sent| exceeds this
    threshold_omega: float = np.deg2rad(0.5)  #: [rad/s] ... or |omega - omega_sent| this
    #: [s] on_change: resend the current value if nothing was sent for this long (0: never),
    #: so that one lost message does not leave a follower with a stale velocity for ever
    heartbeat: float = 2.0
    period: float = 0.1           #: [s] periodic: one message per this interval
    latency: float = 0.03         #: [s] delivery delay
    jitter: float = 0.0           #: [s] extra uniform delay in [0, jitter]
    loss_prob: float = 0.01       #: [1] chance a subscriber misses a message
    #: send the controller's plan with the velocity (when the controller makes one)
    share_plan: bool = True
    #: lost samples are repaired by the transport (DDS reliable), see the module docstring
    reliable: bool = True
    repair_s: float = 0.1         #: [s] reliable: the writer's heartbeat interval


class PlanRow:
    """Columns of a plan as a float64 row (``formation_cpp.Plan.to_row``, ``step_batch``)."""

    V, OMEGA, ACCEL, ALPHA, V_LO, V_HI, OMEGA_LO, OMEGA_HI, PERIOD, STEPS, LAG, HOLD = range(12)
    COLUMNS = 12


def no_plans(n: int) -> np.ndarray:
    """(n, 12) rows that carry no plan (steps 0)."""
    return np.zeros((n, PlanRow.COLUMNS))


def has_plan(plans: np.ndarray) -> np.ndarray:
    """(N,) bool: the rows that carry a plan."""
    return np.asarray(plans)[:, PlanRow.STEPS] >= 1


def plan_sequences(plans: np.ndarray, periods: int, offset=0) -> np.ndarray:
    """(N, periods, 2) velocities of plan rows (N, 12) at periods offset .. offset+periods-1
    (``offset`` (N,) or scalar, in the plan's own periods), clipped and held after the
    plan's last period as ``formation_cpp.Plan.at`` does."""
    p = np.asarray(plans, dtype=float)
    R = PlanRow
    j = np.arange(periods)[None, :] + np.asarray(offset).reshape(-1, 1)
    steps = np.maximum(np.nan_to_num(p[:, R.STEPS, None], nan=1.0), 1.0)
    j = np.clip(j, 0, steps - 1)
    j = np.maximum(j - np.nan_to_num(p[:, R.HOLD, None]), 0)
    tj = p[:, R.PERIOD, None] * j
    v = np.clip(p[:, R.V, None] + p[:, R.ACCEL, None] * tj, p[:, R.V_LO, None], p[:, R.V_HI, None])
    w = np.clip(p[:, R.OMEGA, None] + p[:, R.ALPHA, None] * tj, p[:, R.OMEGA_LO, None], p[:, R.OMEGA_HI, None])
    return np.stack([v, w], -1)


@dataclass
class Message:
    """A velocity broadcast as an agent receives it."""

    sender: int      #: sender's robot ID
    v: float         #: [m/s]
    omega: float     #: [rad/s]
    stamp: float     #: [s] send time (sender's clock; clocks are ideal in the simulator)
    plan: object = None  #: the sender's plan as a row (12,) (``formation_cpp.Plan.to_row``), or None


class Network:
    """Velocity broadcasts between robots (indexed 0..N-1) along subscriptions.

    ``subscriptions`` is a list of (receiver, sender) index pairs. ``offer`` is called once
    per control period with every robot's new velocity; ``deliver`` hands out what has
    arrived by a time. Counters: ``sent`` (per sender), ``delivered``, ``lost`` (never
    delivered), ``repaired`` (reliable: transmissions the transport had to repeat).
    """

    def __init__(self, n: int, subscriptions, config: CommsConfig, rng: np.random.Generator):
        self.config = config
        self.rng = rng
        subs = np.asarray(list(subscriptions), dtype=np.int64).reshape(-1, 2)
        self.sub_rx, self.sub_tx = subs[:, 0], subs[:, 1]
        self.senders = np.unique(self.sub_tx)
        self.is_sender = np.zeros(n, dtype=bool)
        self.is_sender[self.senders] = True
        self.last_sent = np.full((n, 2), np.nan)   # nothing sent yet
        self.last_time = np.full(n, -np.inf)
        self.last_plan = no_plans(n)  # steps 0: no plan sent
        self.sent = np.zeros(n, dtype=np.int64)
        self.delivered = 0
        self.lost = 0
        self.repaired = 0
        # per subscription: the newest velocity received and its stamp
        self.inbox = np.zeros((len(subs), 2))
        self.inbox_stamp = np.full(len(subs), -np.inf)
        self.inbox_plan = no_plans(len(subs))  # steps 0: none received
        self._pending: list[tuple[np.ndarray, ...]] = []

    def offer(self, t: float, twists: np.ndarray, plans: np.ndarray | None = None) -> np.ndarray:
        """Robots decide whether to send their velocity ``twists`` (N, 2) at time t [s], with
        their plans (N, 12) rows where given (steps 0: none). Returns the indices that sent."""
        c = self.config
        tw = np.asarray(twists, dtype=float)
        n = len(tw)
        if plans is None or not c.share_plan:
            plans = no_plans(n)
        plans = np.asarray(plans, dtype=float)
        with_plan = has_plan(plans)
        if c.mode == "periodic":
            due = (t - self.last_time) >= c.period - 1e-9
        elif c.mode == "on_change":
            never = np.isnan(self.last_sent[:, 0])
            change = (np.abs(tw[:, 0] - self.last_sent[:, 0]) > c.threshold_v) | \
                     (np.abs(tw[:, 1] - self.last_sent[:, 1]) > c.threshold_omega)
            if with_plan.any():
                # with a plan, "changed" means "not what the last plan sent said"
                change = np.where(with_plan, self._plan_changed(t, plans, with_plan), change)
            due = never | change
            if c.heartbeat > 0:
                due |= (t - self.last_time) >= c.heartbeat - 1e-9
        else:
            raise ValueError(f"unknown comms mode {c.mode!r}")
        due &= self.is_sender
        who = np.nonzero(due)[0]
        if len(who) == 0:
            return who
        self.last_sent[who] = tw[who]
        self.last_plan[who] = plans[who]
        self.last_time[who] = t
        self.sent[who] += 1
        mask = due[self.sub_tx]
        subs = np.nonzero(mask)[0]
        lost = self.rng.random(len(subs)) < c.loss_prob
        delay = np.full(len(subs), c.latency)
        if c.jitter > 0:
            delay += self.rng.uniform(0, c.jitter, len(subs))
        if c.reliable and c.loss_prob < 1 and lost.any():
            delay[lost] += self._repair_delay(int(lost.sum()))
            lost[:] = False
        self.lost += int(lost.sum())
        subs, delay = subs[~lost], delay[~lost]
        if len(subs):
            self._pending.append((subs, tw[self.sub_tx[subs]].copy(), np.full(len(subs), t),
                                  t + delay, plans[self.sub_tx[subs]].copy()))
        return who

    def _repair_delay(self, n: int) -> np.ndarray:
        """(n,) extra delay [s] of samples whose first transmission was lost, repaired by
        a reliable transport (the module docstring): k further attempts, k >= 1 geometric
        in the chance of loss, after the next heartbeat and one heartbeat apart, each
        with a NACK back and a resend forth."""
        c = self.config
        attempts = self.rng.geometric(1.0 - c.loss_prob, n)
        self.repaired += int(attempts.sum())
        return (self.rng.uniform(0, c.repair_s, n) + (attempts - 1) * c.repair_s
                + attempts * 2 * c.latency)

    def _plan_changed(self, t: float, plans: np.ndarray, with_plan: np.ndarray) -> np.ndarray:
        """(N,) bool: the new plan departs from what the last plan sent predicts (or there
        was none) by more than the thresholds at some period."""
        c = self.config
        out = np.zeros(len(plans), dtype=bool)
        k = np.nonzero(with_plan & self.is_sender)[0]
        if len(k) == 0:
            return out
        old = self.last_plan[k]
        fresh = ~has_plan(old) | ~np.isfinite(self.last_time[k])
        steps = int(np.max(plans[k, PlanRow.STEPS]))
        period = np.where(old[:, PlanRow.PERIOD] > 0, old[:, PlanRow.PERIOD], 1.0)
        age = np.where(fresh, 0.0, t - np.where(fresh, t, self.last_time[k]))
        shift = np.rint(age / period).astype(np.int64)
        # The first half of the new plan against what the old one (held after its end) says
        # for the same periods: a receiver leans most on the near periods, and a robot that
        # keeps accelerating as announced then resends only when the old plan runs out.
        span = max(1, (steps + 1) // 2)
        new_seq = plan_sequences(plans[k], span)
        old_seq = plan_sequences(np.where(fresh[:, None], plans[k], old), span, shift)
        dev = np.abs(new_seq - old_seq).max(1)
        out[k] = fresh | (dev[:, 0] > c.threshold_v) | (dev[:, 1] > c.threshold_omega)
        return out

    def deliver(self, t: float) -> np.ndarray:
        """Moves messages that arrived by time t [s] into the inboxes; returns the
        subscription indices that got something new."""
        fresh = []
        keep = []
        for subs, tw, stamp, arrive, plan in self._pending:
            now = arrive <= t + 1e-9
            if now.any():
                s, w, st, pl = subs[now], tw[now], stamp[now], plan[now]
                newer = st > self.inbox_stamp[s]   # a late old message must not win
                # several messages for one subscription in one batch: last (newest) wins
                self.inbox[s[newer]] = w[newer]
                self.inbox_stamp[s[newer]] = st[newer]
                self.inbox_plan[s[newer]] = pl[newer]
                self.delivered += int(now.sum())
                fresh.append(s[newer])
            if (~now).any():
                keep.append((subs[~now], tw[~now], stamp[~now], arrive[~now], plan[~now]))
        self._pending = keep
        return np.unique(np.concatenate(fresh)) if fresh else np.zeros(0, dtype=np.int64)

    def messages_for(self, receiver: int, ids: np.ndarray) -> list[Message]:
        """The newest message per sender this receiver holds (the agent's inbox view)."""
        k = np.nonzero((self.sub_rx == receiver) & np.isfinite(self.inbox_stamp))[0]
        return [Message(int(ids[self.sub_tx[m]]), float(self.inbox[m, 0]), float(self.inbox[m, 1]),
                        float(self.inbox_stamp[m]),
                        self.inbox_plan[m].copy() if self.inbox_plan[m, PlanRow.STEPS] >= 1 else None)
                for m in k]
