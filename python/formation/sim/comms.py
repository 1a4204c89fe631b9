"""Communication model: leaders tell their followers their velocity over a lossy,
delayed wireless link.

The paper's point (section I): a follower needs its leader's velocity, but only when it
changes, so a leader sends ``(v, omega)`` only when it differs from the last value it sent
by more than a threshold. Periodic sending, every period, is there for comparison.
Each message is one broadcast; every subscriber receives it after ``latency`` (plus
uniform jitter) unless it is lost (independently per subscriber, ``loss_prob``).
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


@dataclass
class Message:
    """A velocity broadcast as an agent receives it."""

    sender: int      #: sender's robot ID
    v: float         #: [m/s]
    omega: float     #: [rad/s]
    stamp: float     #: [s] send time (sender's clock; clocks are ideal in the simulator)


class Network:
    """Velocity broadcasts between robots (indexed 0..N-1) along subscriptions.

    ``subscriptions`` is a list of (receiver, sender) index pairs. ``offer`` is called once
    per control period with every robot's new velocity; ``deliver`` hands out what has
    arrived by a time. Counters: ``sent`` (per sender), ``delivered``, ``lost``.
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
        self.sent = np.zeros(n, dtype=np.int64)
        self.delivered = 0
        self.lost = 0
        # per subscription: the newest velocity received and its stamp
        self.inbox = np.zeros((len(subs), 2))
        self.inbox_stamp = np.full(len(subs), -np.inf)
        self._pending: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    def offer(self, t: float, twists: np.ndarray) -> np.ndarray:
        """Robots decide whether to send their velocity ``twists`` (N, 2) at time t [s].
        Returns the indices that sent."""
        c = self.config
        tw = np.asarray(twists, dtype=float)
        if c.mode == "periodic":
            due = (t - self.last_time) >= c.period - 1e-9
        elif c.mode == "on_change":
            never = np.isnan(self.last_sent[:, 0])
            change = (np.abs(tw[:, 0] - self.last_sent[:, 0]) > c.threshold_v) | \
                     (np.abs(tw[:, 1] - self.last_sent[:, 1]) > c.threshold_omega)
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
        self.last_time[who] = t
        self.sent[who] += 1
        mask = due[self.sub_tx]
        subs = np.nonzero(mask)[0]
        lost = self.rng.random(len(subs)) < c.loss_prob
        self.lost += int(lost.sum())
        subs = subs[~lost]
        if len(subs):
            delay = c.latency + (self.rng.uniform(0, c.jitter, len(subs)) if c.jitter > 0 else 0.0)
            self._pending.append((subs, tw[self.sub_tx[subs]].copy(), np.full(len(subs), t),
                                  t + delay + np.zeros(len(subs))))
        return who

    def deliver(self, t: float) -> np.ndarray:
        """Moves messages that arrived by time t [s] into the inboxes; returns the
        subscription indices that got something new."""
        fresh = []
        keep = []
        for subs, tw, stamp, arrive in self._pending:
            now = arrive <= t + 1e-9
            if now.any():
                s, w, st = subs[now], tw[now], stamp[now]
                newer = st > self.inbox_stamp[s]   # a late old message must not win
                # several messages for one subscription in one batch: last (newest) wins
                self.inbox[s[newer]] = w[newer]
                self.inbox_stamp[s[newer]] = st[newer]
                self.delivered += int(now.sum())
                fresh.append(s[newer])
            if (~now).any():
                keep.append((subs[~now], tw[~now], stamp[~now], arrive[~now]))
        self._pending = keep
        return np.unique(np.concatenate(fresh)) if fresh else np.zeros(0, dtype=np.int64)

    def messages_for(self, receiver: int, ids: np.ndarray) -> list[Message]:
        """The newest message per sender this receiver holds (the agent's inbox view)."""
        k = np.nonzero((self.sub_rx == receiver) & np.isfinite(self.inbox_stamp))[0]
        return [Message(int(ids[self.sub_tx[m]]), float(self.inbox[m, 0]), float(self.inbox[m, 1]),
                        float(self.inbox_stamp[m])) for m in k]
