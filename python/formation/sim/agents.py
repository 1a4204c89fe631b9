"""Agents: what runs on each robot. They see only local information.

A follower agent gets, each control period, an :class:`Observation`:

* its own velocity (wheel odometry),
* what its sensor returned: (ID, distance, bearing, azimuth) of the robots in view,
* the velocity messages it received.

It never sees another robot's true state. It keeps an estimate of its leader's pose in
its own frame (:class:`LeaderTracker`: predicted with its own and the leader's received
velocities, corrected by each mark reading; outliers gated) and runs its controller on
that. :class:`FollowerAgent` is the one-robot interface the on-robot app uses; the
simulator runs the same code for many robots at once through :class:`FollowerGroup`
(``FollowerAgent`` *is* a group of one, so both paths cannot drift apart).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from formation.sim import geometry as geo
from formation.sim.comms import Message, PlanRow, has_plan, no_plans, plan_sequences
from formation.sim.controllers import BatchController
from formation.sim.neighbours import NeighbourVelocities


@dataclass
class TrackerConfig:
    """Leader-pose estimator of a follower (a fixed-gain observer on its relative pose)."""

    gain_position: float = 0.6   #: [1] share of a reading's position taken per update
    #: [1] share of a reading's relative heading taken per update. Low: the heading comes
    #: from the azimuth, the noisiest reading (2 deg), and the velocities predict it well
    gain_heading: float = 0.15
    gate: float = 0.15           #: [m] readings farther than gate + 0.05 d from the prediction are outliers
    gate_heading: float = np.deg2rad(15.0)  #: [rad] ... or whose relative heading is this far off
    reacquire_after: int = 3     #: consecutive rejected readings after which the estimate restarts
    #: [s] without a reading of the leader (occluded, out of view) the estimate coasts on the
    #: velocities this long, then is dropped and the robot brakes
    lost_after: float = 10.0


@dataclass
class Observation:
    """Everything an agent learns in one period."""

    own_twist: tuple[float, float]                                   #: [m/s, rad/s]
    detections: list = field(default_factory=list)  #: (id, distance m, bearing rad, azimuth rad)
    messages: list = field(default_factory=list)    #: :class:`~formation.sim.comms.Message`
    t: float | None = None   #: [s] time of this step (dates the leader's plan; None: one period)


class LeaderTracker:
    """Vectorised estimator of each follower's leader pose in the follower's frame."""

    def __init__(self, n: int, config: TrackerConfig, period: float):
        self.config = config
        self.period = float(period)
        self.est = np.zeros((n, 3))
        self.valid = np.zeros(n, dtype=bool)
        self.since_seen = np.full(n, np.inf)
        self.rejects = np.zeros(n, dtype=np.int64)
        self.rejected_total = 0

    def reset(self, which) -> None:
        self.valid[which] = False
        self.since_seen[which] = np.inf
        self.rejects[which] = 0

    def predict(self, own_twist: np.ndarray, leader_twist: np.ndarray) -> None:
        """Moves the estimate over one period: L moves with its received velocity, F with
        its own, both exact arcs."""
        dt = self.period
        f_next = geo.predict(np.zeros_like(self.est), own_twist, dt)
        l_next = geo.predict(self.est, leader_twist, dt)
        self.est = np.where(self.valid[:, None], geo.relative(f_next, l_next), self.est)
        self.since_seen += dt

    def update(self, has: np.ndarray, z: np.ndarray) -> None:
        """Corrects with readings z (N, 3) (leader pose from the mark) where ``has``."""
        c = self.config
        init = has & ~self.valid
        upd = has & self.valid
        innov = z[:, :2] - self.est[:, :2]
        dist = np.hypot(innov[:, 0], innov[:, 1])
        rng = np.hypot(z[:, 0], z[:, 1])
        dth = np.abs(geo.wrap_pi(z[:, 2] - self.est[:, 2]))
        outlier = upd & ((dist > c.gate + 0.05 * rng) | (dth > c.gate_heading))
        self.rejects = np.where(outlier, self.rejects + 1, np.where(upd, 0, self.rejects))
        self.rejected_total += int(outlier.sum())
        restart = outlier & (self.rejects >= c.reacquire_after)
        init |= restart
        good = upd & ~outlier
        est = self.est.copy()
        est[good, :2] += c.gain_position * innov[good]
        est[good, 2] = geo.wrap_pi(est[good, 2] + c.gain_heading * geo.wrap_pi(z[good, 2] - est[good, 2]))
        est[init] = z[init]
        self.est = est
        self.valid |= init
        self.rejects[init] = 0
        self.since_seen[good | init] = 0.0
        lost = self.valid & (self.since_seen > c.lost_after)
        self.valid &= ~lost


class FollowerGroup:
    """N follower agents sharing one controller, stepped together (batch controller call).

    Per-agent state is only what a robot has: its slot, its leader's ID, its tracker, its
    last own velocity and the last velocity heard from its leader.
    """

    def __init__(self, robot_ids, leader_ids, slots, controller: BatchController,
                 tracker: TrackerConfig | None = None):
        self.robot_ids = np.asarray(robot_ids, dtype=np.int64)
        n = len(self.robot_ids)
        self.leader_ids = np.asarray(leader_ids, dtype=np.int64).copy()
        self.slots = np.asarray(slots, dtype=float).reshape(n, 2).copy()
        self.controller = controller
        self.tracker = LeaderTracker(n, tracker or TrackerConfig(), controller.period)
        self.neighbour_velocities: NeighbourVelocities | None = None   # made on first use
        self.prev_own = np.zeros((n, 2))
        self.leader_twist = np.zeros((n, 2))
        self.leader_stamp = np.full(n, -np.inf)
        self.leader_plan = no_plans(n)   # the leader's plan as a row (comms.PlanRow); steps 0: none
        self.plans = no_plans(n)         # what each agent shares with its own followers
        #: generations of followers below each agent (0: it leads nobody), the controller's ``leads``
        self.leads = np.zeros(n, dtype=np.int64)
        self.status = np.zeros(n, dtype=np.int32)
        self.controller_time = 0.0   #: [s] wall time of the last controller call
        self._t_fallback = 0.0       # the step's time when step() is not given one

    def __len__(self) -> int:
        return len(self.robot_ids)

    def reassign(self, leader_ids, slots) -> None:
        """Formation switch: new slots, and new leaders where they change (their estimate
        and received velocity restart)."""
        leader_ids = np.asarray(leader_ids, dtype=np.int64)
        changed = leader_ids != self.leader_ids
        self.leader_ids = leader_ids.copy()
        self.slots = np.asarray(slots, dtype=float).reshape(-1, 2).copy()
        self.tracker.reset(changed)
        self.leader_twist[changed] = 0.0
        self.leader_stamp[changed] = -np.inf
        self.leader_plan[changed] = 0.0

    def receive(self, which: np.ndarray, twists: np.ndarray, stamps: np.ndarray,
                plans: np.ndarray | None = None) -> None:
        """Velocity messages from each follower's leader (newest stamp wins), with the
        leader's plan rows (N, 12) where the message carried one (steps 0: none)."""
        newer = stamps > self.leader_stamp[which]
        self.leader_twist[which[newer]] = twists[newer]
        self.leader_stamp[which[newer]] = stamps[newer]
        if plans is not None:
            self.leader_plan[which[newer]] = plans[newer]

    def step(self, own_twist: np.ndarray, has_reading: np.ndarray, reading: np.ndarray,
             neighbours: np.ndarray | None = None, t: float | None = None,
             neighbour_ids: np.ndarray | None = None) -> np.ndarray:
        """One period for every agent. own_twist (N, 2); has_reading (N,) whether the leader
        was read; reading (N, 3) [distance, bearing, azimuth] of the leader's mark;
        neighbours (N, K, 3) [distance, bearing, azimuth] of all robots in view (NaN pad),
        for collision avoidance, with neighbour_ids (N, K) their IDs (-1 pad), from which each
        agent estimates their velocities (neighbours.py; without IDs the controller falls back
        to the team's common motion); t [s] the time of this step, which dates the leaders'
        plans (None: each plan is taken one period old). Returns commands (N, 2)."""
        own_twist = np.asarray(own_twist, dtype=float)
        # the estimate moved with the velocity actually driven over the last period
        # Between messages the leader is taken to keep to its plan, not to its last velocity:
        # the estimate moves with the plan's velocity of the period just gone.
        with_plan = has_plan(self.leader_plan)
        plans = None
        lead_last = lead_now = self.leader_twist
        if with_plan.any():
            dt = self.controller.period
            lag = (t - self.leader_stamp) if t is not None else np.full(len(self), dt)
            lag = np.where(with_plan & np.isfinite(lag), np.maximum(lag, 0.0), 0.0)
            plans = self.leader_plan.copy()
            plans[:, PlanRow.LAG] = lag
            plans[~with_plan, PlanRow.STEPS] = 0.0
            period = np.where(with_plan, plans[:, PlanRow.PERIOD], 1.0)
            j = np.floor(np.maximum(lag - dt, 0.0) / period + 1e-9).astype(int)
            last = plan_sequences(plans, 1, j)[:, 0]
            lead_last = np.where(with_plan[:, None], last, self.leader_twist)
            # the velocity the leader drives now, by its plan (for controllers that use
            # only a velocity, and as the plan-less fallback)
            j_now = np.floor(lag / period + 1e-9).astype(int)
            lead_now = np.where(with_plan[:, None], plan_sequences(plans, 1, j_now)[:, 0], self.leader_twist)
        moved = 0.5 * (self.prev_own + own_twist)
        self.tracker.predict(moved, lead_last)
        nb_all = None
        if neighbours is not None:
            nb_all = geo.relative_pose_from_mark(neighbours[..., 0], neighbours[..., 1], neighbours[..., 2])
            if neighbour_ids is not None:
                stamp = t if t is not None else self._t_fallback
                if self.neighbour_velocities is None:
                    self.neighbour_velocities = NeighbourVelocities(len(self), self.controller.period)
                nb_all = np.concatenate(
                    [nb_all, self.neighbour_velocities.update(stamp, moved, neighbour_ids, nb_all)], -1)
        self._t_fallback += self.controller.period
        z = geo.relative_pose_from_mark(reading[:, 0], reading[:, 1], reading[:, 2])
        z = np.where(has_reading[:, None], z, 0.0)
        self.tracker.update(np.asarray(has_reading, bool), z)
        self.prev_own = own_twist.copy()
        valid = self.tracker.valid
        cmd = self.controller.clip_window(own_twist, np.zeros_like(own_twist))  # brake
        status = np.full(len(self), 2, dtype=np.int32)   # 2: leader not seen
        k = np.nonzero(valid)[0]
        if len(k):
            nb = None if nb_all is None else nb_all[k]
            t0 = time.perf_counter()
            tw, st = self.controller.step(self.tracker.est[k], lead_now[k], own_twist[k],
                                          self.slots[k], nb,
                                          leader_plans=None if plans is None else plans[k],
                                          leads=self.leads[k])
            self.controller_time = time.perf_counter() - t0
            cmd[k] = tw
            status[k] = st
        # what each agent shares: its controller's plan, none while it is not controlling
        self.plans = no_plans(len(self))
        if len(k) and self.controller.last_plans is not None:
            self.plans[k] = self.controller.last_plans
        self.status = status
        return cmd


class FollowerAgent:
    """One follower robot: the interface the on-robot app uses.

    >>> agent = FollowerAgent(2, leader_id=1, slot=(0.8, np.deg2rad(150)), controller=ctrl)
    >>> v, omega = agent.step(Observation(own_twist=(0.1, 0.0), detections=[(1, 0.9, 0.5, 2.6)],
    ...                                   messages=[Message(1, 0.3, 0.0, 12.3)]))
    """

    def __init__(self, robot_id: int, leader_id: int, slot, controller: BatchController,
                 tracker: TrackerConfig | None = None, use_neighbours: bool = False):
        self.group = FollowerGroup([robot_id], [leader_id], [slot], controller, tracker)
        self.use_neighbours = use_neighbours

    @property
    def robot_id(self) -> int:
        return int(self.group.robot_ids[0])

    @property
    def leader_id(self) -> int:
        return int(self.group.leader_ids[0])

    @property
    def status(self) -> int:
        return int(self.group.status[0])

    def set_slot(self, leader_id: int, slot) -> None:
        self.group.reassign([leader_id], [slot])

    def step(self, obs: Observation) -> tuple[float, float]:
        """One control period; returns (v [m/s], omega [rad/s]) to apply during the next."""
        g = self.group
        mine = [m for m in obs.messages if m.sender == self.leader_id]
        if mine:
            newest = max(mine, key=lambda m: m.stamp)
            plan = None if newest.plan is None else np.asarray(newest.plan, dtype=float).reshape(1, PlanRow.COLUMNS)
            g.receive(np.array([0]), np.array([[newest.v, newest.omega]]), np.array([newest.stamp]), plan)
        reading = np.zeros((1, 3))
        has = np.zeros(1, dtype=bool)
        for det in obs.detections:
            if int(det[0]) == self.leader_id:
                reading[0] = det[1:4]
                has[0] = True
        nb = nb_ids = None
        if self.use_neighbours:
            rows = [d[1:4] for d in obs.detections]
            nb = np.array(rows, dtype=float).reshape(1, -1, 3) if rows else np.zeros((1, 0, 3))
            nb_ids = np.array([[int(d[0]) for d in obs.detections]], dtype=np.int64).reshape(1, -1)
        cmd = g.step(np.array([obs.own_twist], dtype=float), has, reading, nb, t=obs.t,
                     neighbour_ids=nb_ids)
        return float(cmd[0, 0]), float(cmd[0, 1])

    @property
    def plan(self):
        """What this agent shares with its own followers: a plan row (12,), or None."""
        row = self.group.plans[0]
        return row.copy() if row[PlanRow.STEPS] >= 1 else None


class LeaderAgent:
    """The root of a formation: it drives a scripted path (no sensing needed). Its command
    moves towards the path's velocity at most ``accel`` [m/s^2] and ``alpha`` [rad/s^2],
    so its speed profile (and what it tells its followers) stays within the limits."""

    def __init__(self, path, accel: float, alpha: float, period: float):
        self.path = path
        self.accel, self.alpha, self.period = float(accel), float(alpha), float(period)
        self.command = np.zeros(2)

    #: periods a root's plan covers (as a follower's plan covers its horizon)
    PLAN_STEPS = 10

    def step(self, t: float) -> np.ndarray:
        target = np.asarray(self.path.twist_at(t), dtype=float)
        dv = np.clip(target[0] - self.command[0], -self.accel * self.period, self.accel * self.period)
        dw = np.clip(target[1] - self.command[1], -self.alpha * self.period, self.alpha * self.period)
        self.command = self.command + np.array([dv, dw])
        return self.command.copy()

    def plan(self, t: float) -> np.ndarray:
        """What the root shares beyond its velocity (a ``formation_cpp.Plan`` row): its own
        next PLAN_STEPS commands, which it knows from its script. Per component, the first
        change among them is announced (held until it starts, then its rate), clipped to the
        range those commands span: a ramp to a new velocity is exact even when it starts
        later in the horizon; a smooth change is followed to first order. One hold serves
        both components: the earlier change's."""
        seq = np.empty((self.PLAN_STEPS + 1, 2))
        seq[0] = self.command
        u = self.command.copy()
        lim = np.array([self.accel, self.alpha]) * self.period
        for j in range(1, self.PLAN_STEPS + 1):
            target = np.asarray(self.path.twist_at(t + j * self.period), dtype=float)
            u = u + np.clip(target - u, -lim, lim)
            seq[j] = u
        step = np.diff(seq, axis=0)                       # (PLAN_STEPS, 2) change per period
        moving = np.abs(step) > 1e-12
        first = np.where(moving.any(0), moving.argmax(0), self.PLAN_STEPS)
        hold = int(min(first.min(), self.PLAN_STEPS - 1))
        R = PlanRow
        row = no_plans(1)[0]
        row[[R.V, R.OMEGA]] = self.command
        row[[R.ACCEL, R.ALPHA]] = step[hold] / self.period
        row[[R.V_LO, R.OMEGA_LO]] = seq.min(0)
        row[[R.V_HI, R.OMEGA_HI]] = seq.max(0)
        row[R.PERIOD] = self.period
        row[R.STEPS] = self.PLAN_STEPS
        row[R.HOLD] = hold
        return row


__all__ = ["FollowerAgent", "FollowerGroup", "LeaderAgent", "LeaderTracker", "Message",
           "Observation", "TrackerConfig"]
