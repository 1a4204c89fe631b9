"""The simulation loop: world truth -> sensor -> agents -> actuators, once per period."""

from __future__ import annotations

import sys
import time as _time
from dataclasses import dataclass, field

import numpy as np

from formation.errors import UserError
from formation.sim import geometry as geo
from formation.sim.agents import FollowerGroup, LeaderAgent
from formation.sim.comms import Network, no_plans
from formation.sim.controllers import CollisionAvoidance, make_controller, parse_spec
from formation.sim.scenario import Scenario, initial_poses
from formation.sim.sensors import MarkSensor, SensorModel, Truth
from formation.sim.world import World


@dataclass
class Result:
    """Everything recorded at each control tick t_k = k * period (before the step)."""

    scenario: Scenario
    controller: dict
    ids: np.ndarray            #: (N,) robot IDs; index 0 is the leader
    follower_ids: np.ndarray   #: (F,)
    t: np.ndarray              #: (T,) [s]
    poses: np.ndarray          #: (T, N, 3) true [x, y, theta]
    twists: np.ndarray         #: (T, N, 2) true [v, omega]
    commands: np.ndarray       #: (T, N, 2) commanded for the next period
    leader_of: np.ndarray      #: (T, F) index (into ids) of each follower's leader
    desired: np.ndarray        #: (T, F, 2) desired [l, phi]
    measured: np.ndarray       #: (T, F, 2) true [l, phi]
    errors: np.ndarray         #: (T, F, 2) true [e_l, e_phi] of eq. (6)
    status: np.ndarray         #: (T, F) controller status (0 ok, 1 invalid input, 2 leader not seen)
    nearest: np.ndarray        #: (T, N) [m] distance to the nearest robot (inf if none within 2 m)
    collisions: list           #: (t, id_a, id_b) when two discs start touching
    messages_sent: np.ndarray  #: (N,)
    messages_delivered: int
    messages_lost: int
    periodic_equivalent: int   #: messages periodic sending would have sent (senders x periods)
    peak_accel: np.ndarray     #: (N,) [m/s^2] peak |dv/dt| the actuators produced
    peak_alpha: np.ndarray     #: (N,) [rad/s^2]
    phase_starts: list         #: [s] start of each formation phase
    wall_time: float = 0.0     #: [s]
    controller_time: float = 0.0   #: [s] spent inside controller calls
    messages_repaired: int = 0     #: reliable comms: transmissions the transport repeated
    extra: dict = field(default_factory=dict)

    @property
    def real_time_factor(self) -> float:
        return float(self.t[-1] + self.scenario.period) / self.wall_time if self.wall_time > 0 else float("inf")


class Progress:
    """A one-line progress bar on stderr, only when stderr is a terminal."""

    def __init__(self, total: int, label: str, enabled: bool | None = None):
        self.total, self.label = total, label
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.last = -1

    def update(self, k: int):
        if not self.enabled:
            return
        pct = int(100 * k / max(1, self.total))
        if pct != self.last:
            self.last = pct
            bar = "#" * (pct // 4)
            sys.stderr.write(f"\r{self.label} [{bar:<25}] {pct:3d}%")
            sys.stderr.flush()

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _edges_arrays(edges, follower_ids, index_of):
    by_f = {e.follower: e for e in edges}
    leaders = np.array([by_f[f].leader for f in follower_ids], dtype=np.int64)
    slots = np.array([[by_f[f].l, by_f[f].phi] for f in follower_ids], dtype=float)
    return leaders, slots, np.array([index_of[int(x)] for x in leaders], dtype=np.int64)


def generations_below(n: int, follower_idx: np.ndarray, leader_idx: np.ndarray) -> np.ndarray:
    """(n,) int: for every robot (index 0..n-1), the generations of followers below it in
    the formation tree whose edges are follower_idx[k] -> leader_idx[k]: 0 for a robot
    that leads nobody, 1 for one whose followers lead nobody, and so on (the controller's
    ``leads``, docs/controller.md, "Teams")."""
    below = np.zeros(n, dtype=np.int64)
    f = np.asarray(follower_idx, dtype=np.int64)
    lead = np.asarray(leader_idx, dtype=np.int64)
    for _ in range(len(f)):   # a tree of N edges settles within N sweeps
        new = below.copy()
        np.maximum.at(new, lead, below[f] + 1)
        if np.array_equal(new, below):
            break
        below = new
    return below


def simulate(sc: Scenario, controller: str | None = None, seed: int | None = None,
             sensor: SensorModel | None = None, avoidance: bool | None = None,
             progress: bool | None = None, comms_mode: str | None = None, tap=None) -> Result:
    """Runs a scenario. ``controller`` overrides the scenario's spec (e.g. "paper:m=1"),
    ``seed`` its seed, ``sensor`` the sensor model (default: :class:`MarkSensor` with the
    scenario's settings, or :class:`~formation.sim.vision.VisionSensor` for
    ``sensor: {model: vision}``), ``avoidance`` its collision-avoidance switch, ``comms_mode``
    the comms mode ("on_change" or "periodic"). ``tap``, if given, is called once per tick
    with what the Result does not keep (:class:`formation.record.capture.Capture` records
    it for run.mcap): keywords k, t, detections, sent (indices of the robots that sent),
    plans (N, 12), leader_estimate (F, 3) and estimate_valid (F,)."""
    seed = sc.seed if seed is None else int(seed)
    ss = np.random.SeedSequence(seed)
    rng_init, rng_sense, rng_comms = (np.random.default_rng(s) for s in ss.spawn(3))
    spec = controller or sc.controller
    try:
        name, params = parse_spec(spec)
        ctrl = make_controller(name, params, sc.limits, sc.period)
    except UserError as exc:
        if controller is None:   # the scenario's own spec: name the file and key
            raise UserError(f"{sc.file}: controller: {exc}") from None
        raise

    use_avoid = sc.avoidance.enabled if avoidance is None else bool(avoidance)
    if use_avoid:
        ctrl = CollisionAvoidance(ctrl, sc.avoidance.safe_distance, sc.avoidance.horizon, sc.avoidance.weight)

    ids = np.array([sc.leader_id] + sc.follower_ids, dtype=np.int64)
    index_of = {int(r): k for k, r in enumerate(ids)}
    fids = ids[1:]
    fidx = np.arange(1, len(ids))
    start = initial_poses(sc, rng_init)
    if sc.world is not None:   # world: mujoco (formation.sim.mujoco; the optional extra)
        from formation.sim.mujoco.world import MujocoWorld  # noqa: PLC0415
        world = MujocoWorld.from_scenario(sc, ids, [start[int(r)] for r in ids])
    else:
        world = World(ids, [start[int(r)] for r in ids], [sc.limits] * len(ids))
    if sensor is None and sc.vision is not None and sc.world is not None:
        from formation.sim.mujoco.camera import MujocoVisionSensor  # noqa: PLC0415
        sensor = MujocoVisionSensor(world, sc.vision)
    elif sensor is None and sc.vision is not None:
        from formation.sim.vision import VisionSensor  # noqa: PLC0415 (needs formation_cpp)
        sensor = VisionSensor(sc.vision)
    sensor = sensor or MarkSensor(sc.sensor)

    phases = sc.phases()
    leader_ids, slots, leader_idx = _edges_arrays(phases[0][1], fids, index_of)
    group = FollowerGroup(fids, leader_ids, slots, ctrl, sc.tracker)
    lead = LeaderAgent(sc.leader_path, sc.leader_accel, sc.leader_alpha, sc.period)

    # every (follower, leader) link of any phase is a subscription; senders are the robots
    # that lead someone in the current phase
    links = sorted({(index_of[e.follower], index_of[e.leader]) for _, edges in phases for e in edges})
    comms_cfg = sc.comms
    if comms_mode is not None:
        from dataclasses import replace  # noqa: PLC0415
        comms_cfg = replace(sc.comms, mode=comms_mode)
    net = Network(len(ids), links, comms_cfg, rng_comms)
    sub_key = {lk: s for s, lk in enumerate(links)}

    def set_senders(leader_idx):
        net.is_sender[:] = False
        net.is_sender[np.unique(leader_idx)] = True
        # a robot knows how many generations follow it (formation-robot: controller.leads)
        group.leads = generations_below(len(ids), fidx, leader_idx)[fidx]

    set_senders(leader_idx)
    follower_sub = np.array([sub_key[(int(f), int(l))] for f, l in zip(fidx, leader_idx)])

    steps = int(round(sc.duration / sc.period))
    n, nf = len(ids), len(fids)
    rec_t = np.arange(steps) * sc.period
    rec = dict(poses=np.zeros((steps, n, 3)), twists=np.zeros((steps, n, 2)), commands=np.zeros((steps, n, 2)),
               leader_of=np.zeros((steps, nf), np.int64), desired=np.zeros((steps, nf, 2)),
               measured=np.zeros((steps, nf, 2)), errors=np.zeros((steps, nf, 2)),
               status=np.zeros((steps, nf), np.int32), nearest=np.zeros((steps, n)))
    collisions = []
    touching: set = set()
    senders_per_tick = 0
    phase_k = 0
    bar = Progress(steps, f"{sc.name}/{name}", progress)
    t_wall = _time.perf_counter()
    t_ctrl = 0.0
    timing = dict.fromkeys(("sense", "comms", "agents", "record", "contacts", "physics"), 0.0)
    clock = _time.perf_counter
    want_neighbours = use_avoid
    for k in range(steps):
        t = k * sc.period
        while phase_k + 1 < len(phases) and t >= phases[phase_k + 1][0] - 1e-9:
            phase_k += 1
            leader_ids, slots, leader_idx = _edges_arrays(phases[phase_k][1], fids, index_of)
            group.reassign(leader_ids, slots)
            set_senders(leader_idx)
            follower_sub = np.array([sub_key[(int(f), int(l))] for f, l in zip(fidx, leader_idx)])
        # 1. sensing: the only path from truth to the agents
        c0 = clock()
        det = sensor.sense(Truth(ids, world.poses.copy(), world.radius, t), rng_sense)
        c1 = clock()
        timing["sense"] += c1 - c0
        # 2. messages that arrived by now
        net.deliver(t)
        has_msg = np.isfinite(net.inbox_stamp[follower_sub])
        if has_msg.any():
            w = np.nonzero(has_msg)[0]
            group.receive(w, net.inbox[follower_sub[w]], net.inbox_stamp[follower_sub[w]],
                          net.inbox_plan[follower_sub[w]])
        # 3. each follower's reading of its own leader's mark
        has = np.zeros(nf, dtype=bool)
        reading = np.zeros((nf, 3))
        if len(det):
            key = det.observer * (1 << 32) + det.target_id
            order = np.argsort(key)
            want = fidx * (1 << 32) + leader_ids
            pos = np.searchsorted(key[order], want)
            pos = np.minimum(pos, len(key) - 1)
            hit = key[order][pos] == want
            rows = order[pos[hit]]
            has[hit] = True
            reading[hit] = np.stack([det.distance[rows], det.bearing[rows], det.azimuth[rows]], -1)
        neighbours = neighbour_ids = None
        if want_neighbours:
            table, table_ids = _neighbour_table(det, n)
            neighbours, neighbour_ids = table[fidx], table_ids[fidx]
        # 4. decisions
        own = world.twists.copy()  # odometry: each robot knows its own velocity
        cmd = np.zeros((n, 2))
        cmd[0] = lead.step(t)
        c2 = clock()
        cmd[1:] = group.step(own[1:], has, reading, neighbours, t=t, neighbour_ids=neighbour_ids)
        c3 = clock()
        t_ctrl += group.controller_time
        timing["agents"] += c3 - c2
        # 5. velocity broadcasts
        plans = no_plans(n)
        plans[0] = lead.plan(t)
        plans[1:] = group.plans
        sent = net.offer(t, cmd, plans)
        senders_per_tick += int(net.is_sender.sum())
        if tap is not None:
            tap(k=k, t=t, detections=det, sent=sent, plans=plans, leader_estimate=group.tracker.est,
                estimate_valid=group.tracker.valid)
        c4 = clock()
        timing["comms"] += (c4 - c3) + (c2 - c1)
        # 6. record truth
        rel = geo.relative(world.poses[fidx], world.poses[leader_idx])   # leader in follower frame
        meas = geo.slot_from_relative(rel)
        rec["poses"][k] = world.poses
        rec["twists"][k] = world.twists
        rec["commands"][k] = cmd
        rec["leader_of"][k] = leader_idx
        rec["desired"][k] = slots
        rec["measured"][k] = meas
        rec["errors"][k] = geo.slot_error(slots, meas)
        rec["status"][k] = group.status
        c5 = clock()
        timing["record"] += c5 - c4
        pairs, nearest = world.contacts()
        rec["nearest"][k] = nearest
        now = {(int(a), int(b)) for a, b in pairs}
        for a, b in sorted(now - touching):
            collisions.append((t, int(ids[a]), int(ids[b])))
        touching = now
        c6 = clock()
        timing["contacts"] += c6 - c5
        # 7. physics
        world.step(cmd, sc.period, sc.substeps)
        timing["physics"] += clock() - c6
        bar.update(k + 1)
    bar.close()
    wall = _time.perf_counter() - t_wall
    if sc.world is not None:
        world.close()   # the renderers' GL contexts
    res = Result(scenario=sc, controller={**ctrl.describe(), "spec": spec, "avoidance": use_avoid},
                 ids=ids, follower_ids=fids, t=rec_t, collisions=collisions,
                 messages_sent=net.sent.copy(), messages_delivered=net.delivered, messages_lost=net.lost,
                 messages_repaired=net.repaired,
                 periodic_equivalent=int(round(senders_per_tick * sc.period / comms_cfg.period)),
                 peak_accel=world.peak_accel.copy(), peak_alpha=world.peak_alpha.copy(),
                 phase_starts=[p[0] for p in phases], wall_time=wall, controller_time=t_ctrl,
                 extra={"seed": seed, "comms_mode": comms_cfg.mode, "timing_s": timing,
                        "world": "mujoco" if sc.world is not None else "kinematic",
                        "tracker_rejected": group.tracker.rejected_total,
                        "avoidance_interventions": getattr(ctrl, "interventions", 0)},
                 **rec)
    return res


def _neighbour_table(det, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Detections grouped per observer: (n, K, 3) [distance, bearing, azimuth], NaN pad,
    and (n, K) the IDs read, -1 pad."""
    if len(det) == 0:
        return np.full((n, 0, 3), np.nan), np.full((n, 0), -1, np.int64)
    counts = np.bincount(det.observer, minlength=n)
    k = int(counts.max())
    order = np.argsort(det.observer, kind="stable")
    obs = det.observer[order]
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    col = np.arange(len(obs)) - starts[obs]
    out = np.full((n, k, 3), np.nan)
    out[obs, col] = np.stack([det.distance[order], det.bearing[order], det.azimuth[order]], -1)
    ids = np.full((n, k), -1, np.int64)
    ids[obs, col] = det.target_id[order]
    return out, ids
