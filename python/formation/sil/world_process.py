"""The SIL world: physics, cameras, ODrive emulation and the clock, in one process.

``python -m formation.sil.world_process SPEC.json`` (the runner starts it; the spec names
the scenario, the robots, their pseudo-terminals' master ends, inherited as file
descriptors, and the faults). Each control period t_k = k * period it

1. renders every follower camera at the world's state at t_k and publishes the frames as
   sensor_msgs/Image on the robots' `dds:` topics, then rosgraph_msgs/Clock t_k on
   rt/clock: the robots, on `robot.clock: ros`, wake and run their period k on frames
   of t_k;
2. waits (in real time) until every running robot has published its command of period
   k (rt/<ns>/formation/command, stamped t_k): lockstep, so a run does not depend on
   how fast the computer is, and a slow period is simply a slower run;
3. reads the set-points the robots wrote to their ODrives, and advances the physics in
   substeps to t_{k+1}, the emulated ODrives answering (heartbeats, encoder estimates,
   the watchdog) on the world's time, the clock published at every substep.

With ``rate`` > 0 the world also keeps sim time from running ahead of rate x real time.
It reports on stdout, one JSON object a line: ``ready``, ``progress``, ``fault``,
``late`` (a robot's command did not come in time) and ``done``; at the end it writes the
truth (poses, twists and commands at every t_k) to the spec's ``truth`` file (.npz).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time

import numpy as np

#: [s] real time a robot's command may take before the world goes on without it
LOCKSTEP_TIMEOUT_S = 10.0
#: [s] real time after which a robot still waiting gets the same clock tick again
CLOCK_RESEND_S = 0.05
#: [s] real time the robots have to start (DDS discovery, opening the ODrives)
START_TIMEOUT_S = 60.0
#: [s] real time after the world's reader matched a robot's command writer with no
#: command yet: the robot made that writer on clock 0 and published its period-0
#: command before the match (a volatile topic keeps nothing for a late reader), so none
#: will come; it is taken as (0, 0), which a robot waiting for its ODrives' first
#: heartbeats commands anyway, and the run starts (seen once in 4-robot runs under load)
FIRST_COMMAND_LOST_S = 2.0
#: [s] of sim time between heartbeats and encoder estimates of each axis (ODrive default)
HEARTBEAT_PERIOD_S = 0.1


def say(**kw) -> None:
    print(json.dumps(kw), flush=True)


class Dds:
    """The world's DDS participant: the clock, the images, and the robots' commands."""

    def __init__(self, domain: int, robots, frame_topics):
        from cyclonedds.core import Policy, Qos  # noqa: PLC0415
        from cyclonedds.domain import DomainParticipant  # noqa: PLC0415
        from cyclonedds.pub import DataWriter  # noqa: PLC0415
        from cyclonedds.sub import DataReader  # noqa: PLC0415
        from cyclonedds.topic import Topic  # noqa: PLC0415

        from formation.sil import ros_types as rt  # noqa: PLC0415

        self.rt = rt
        self.dp = DomainParticipant(domain)
        qos = Qos(Policy.Reliability.Reliable(0), Policy.Durability.Volatile, Policy.History.KeepLast(1))
        self.clock = DataWriter(self.dp, Topic(self.dp, "rt/clock", rt.Clock_), qos)
        self.images = {t: DataWriter(self.dp, Topic(self.dp, "rt/" + t.lstrip("/"), rt.Image_), qos)
                       for t in frame_topics}
        rq = Qos(Policy.Reliability.Reliable(0), Policy.Durability.Volatile, Policy.History.KeepLast(8))
        self.commands = {r["id"]: DataReader(self.dp, Topic(self.dp, f"rt/{r['ns']}/formation/command",
                                                            rt.TwistStamped_), rq) for r in robots}
        self.newest = {r["id"]: (-1, 0.0, 0.0) for r in robots}   # (stamp ns, v, omega)
        self.seen = {r["id"]: False for r in robots}

    def publish_clock(self, t_ns: int) -> None:
        self.clock.write(self.rt.Clock_(self.rt.Time_.from_ns(t_ns)))

    def publish_image(self, topic: str, t_ns: int, image: np.ndarray, frame_id: str) -> None:
        h, w = image.shape[:2]
        msg = self.rt.Image_(self.rt.Header_(self.rt.Time_.from_ns(t_ns), frame_id), h, w, "bgr8", 0, 3 * w,
                             np.ascontiguousarray(image).tobytes())
        self.images[topic].write(msg)

    def take_commands(self) -> None:
        for rid, rd in self.commands.items():
            for s in rd.take(N=16):
                if not hasattr(s, "header"):
                    continue
                stamp = s.header.stamp.to_ns()
                if stamp >= self.newest[rid][0]:
                    self.newest[rid] = (stamp, s.twist.linear.x, s.twist.angular.z)

    def running(self, rid: int) -> bool:
        """The robot's command writer is matched (once seen, its loss means it ended)."""
        n = self.commands[rid].get_subscription_matched_status().current_count
        if n > 0:
            self.seen[rid] = True
        return n > 0 or not self.seen[rid]

    def matched(self, rid: int) -> bool:
        """The world's reader has matched the robot's command writer."""
        return self.commands[rid].get_subscription_matched_status().current_count > 0

    def readers_matched(self) -> bool:
        return all(w.get_publication_matched_status().current_count > 0 for w in self.images.values())


class SilWorld:
    """The loop of the module docstring, from the runner's spec (a dict)."""

    def __init__(self, spec: dict):
        from formation.sil.backends import make_backend  # noqa: PLC0415
        from formation.sil.odrive_emulator import OdriveEmulator  # noqa: PLC0415
        from formation.sim import scenario as scn  # noqa: PLC0415
        import formation_cpp as fc  # noqa: PLC0415

        self.spec = spec
        self.sc = sc = scn.load(spec["scenario"])
        self.period = float(sc.period)
        self.substeps = int(spec.get("substeps", 10))
        self.rate = float(spec.get("rate", 0.0))
        self.robots = spec["robots"]
        self.ids = [r["id"] for r in self.robots]
        poses = [tuple(r["start"]) for r in self.robots]
        self.cams = [(k, c["name"], c["mount"], c["topic"]) for k, r in enumerate(self.robots) for c in r["cameras"]]
        mspec = fc.MarkSpec.from_json(spec["mark_json"])
        from formation.sil.backends import camera_setup  # noqa: PLC0415

        model, mounts, _ = camera_setup(sc, spec.get("cameras", "all_round"))
        self.world = make_backend(sc, self.ids, poses, [(k, n, m) for k, n, m, _ in self.cams], mspec, model,
                                  mounts)
        self.emus = [OdriveEmulator(nodes=(0, 1), fd=r["fd"], heartbeat_period=HEARTBEAT_PERIOD_S)
                     for r in self.robots]
        for r in self.robots:
            os.set_blocking(r["fd"], False)
        self.faults = sorted(spec.get("faults", []), key=lambda f: f["t"])
        self.dds = Dds(int(spec["domain"]), self.robots, [c[3] for c in self.cams])
        self.drive = spec["drive"]
        self.render_time = 0.0    # [s] rendering the frames
        self.publish_time = 0.0   # [s] writing them to DDS
        self.wait_time = 0.0
        self.waits: list[float] = []   # [s] real time of each period's lockstep wait
        self.first_commands_lost: list[int] = []   # robots whose period-0 command never came

    # -- wheels -----------------------------------------------------------------------
    def _apply_motors(self) -> None:
        """Each robot's motors as its ODrive drives them: motor turns/s -> wheel rad/s."""
        d = self.drive["direction"]
        for k, e in enumerate(self.emus):
            left, right = e.driven()
            self.world.set_wheel_targets(k, 2 * math.pi * left / d[0], 2 * math.pi * right / d[1])

    def _advance_emulators(self, t: float) -> None:
        d = self.drive["direction"]
        for k, e in enumerate(self.emus):
            (al, ar), (wl, wr) = self.world.wheel_states(k)
            e.advance(t, ((al / (2 * math.pi) * d[0], wl / (2 * math.pi) * d[0]),
                          (ar / (2 * math.pi) * d[1], wr / (2 * math.pi) * d[1])))
            e.flush()

    def _poll(self, t: float) -> None:
        for e in self.emus:
            e.poll(t)
            e.flush()

    # -- the loop ---------------------------------------------------------------------
    def wait_for_robots(self) -> None:
        """Clock 0 until every robot runs (its first command came) and reads its frames."""
        end = time.monotonic() + START_TIMEOUT_S
        matched_at: dict[int, float] = {}
        self._advance_emulators(0.0)
        while True:
            self.dds.publish_clock(0)
            self._poll(0.0)
            self.dds.take_commands()
            now = time.monotonic()
            for rid in self.ids:
                if rid not in matched_at and self.dds.matched(rid):
                    matched_at[rid] = now
                if (self.dds.newest[rid][0] < 0 and rid in matched_at
                        and now - matched_at[rid] > FIRST_COMMAND_LOST_S):
                    self.dds.newest[rid] = (0, 0.0, 0.0)
                    self.first_commands_lost.append(rid)
                    say(event="note", detail=f"robot {rid}: its period-0 command came before the world "
                                             "matched its writer; taken as (0, 0)")
            missing = [rid for rid in self.ids if self.dds.newest[rid][0] < 0]
            if not missing and self.dds.readers_matched():
                return
            if time.monotonic() > end:
                say(event="error", detail=f"robots {missing} sent no command within {START_TIMEOUT_S:.0f} s "
                                          "(rt/<ns>/formation/command): did they start?")
                raise SystemExit(1)
            time.sleep(0.02)

    def lockstep(self, k: int, t_ns: int) -> None:
        """Waits until every running robot's command of period k (stamp t_k) came."""
        t0 = time.monotonic()
        end = t0 + LOCKSTEP_TIMEOUT_S
        resend = t0 + CLOCK_RESEND_S
        while True:
            self.dds.take_commands()
            waiting = [rid for rid in self.ids if self.dds.newest[rid][0] < t_ns - 1000 and self.dds.running(rid)]
            if not waiting:
                break
            now = time.monotonic()
            if now > end:
                say(event="late", k=k, t=t_ns * 1e-9, robots=waiting)
                break
            if now > resend:   # the robots read rt/clock best effort: a lost tick is sent again
                self.dds.publish_clock(t_ns)
                resend = now + CLOCK_RESEND_S
            time.sleep(0.0005)
        self.wait_time += time.monotonic() - t0
        self.waits.append(time.monotonic() - t0)

    def run(self) -> None:
        sc, n = self.sc, len(self.ids)
        steps = int(round(float(self.spec["duration"]) / self.period))
        period_ns = int(round(self.period * 1e9))
        sub_ns = period_ns // self.substeps
        rec = dict(poses=np.zeros((steps, n, 3)), twists=np.zeros((steps, n, 2)),
                   commands=np.zeros((steps, n, 2)), nearest=np.zeros((steps, n)))
        collisions, touching = [], set()
        fault_i = 0
        say(event="ready")
        self.wait_for_robots()
        say(event="started")
        wall0 = time.monotonic()
        for k in range(steps):
            t_ns = k * period_ns
            t = t_ns * 1e-9
            while fault_i < len(self.faults) and self.faults[fault_i]["t"] <= t + 1e-9:
                f = self.faults[fault_i]
                self.emus[self.ids.index(f["robot"])].silence()
                say(event="fault", kind=f["kind"], robot=f["robot"], t=t)
                fault_i += 1
            for index, name, _, topic in self.cams:
                c0 = time.perf_counter()
                frame = self.world.render(index, name)
                c1 = time.perf_counter()
                self.dds.publish_image(topic, t_ns, frame, f"{self.robots[index]['ns']}/{name}")
                self.render_time += c1 - c0
                self.publish_time += time.perf_counter() - c1
            self.dds.publish_clock(t_ns)
            self.lockstep(k, t_ns)
            self._poll(t)
            rec["poses"][k] = self.world.poses
            rec["twists"][k] = self.world.twists
            rec["commands"][k] = [self.dds.newest[rid][1:] for rid in self.ids]
            pairs, nearest = self.world.contacts()
            rec["nearest"][k] = nearest
            now = {(int(a), int(b)) for a, b in pairs}
            for a, b in sorted(now - touching):
                collisions.append((t, int(self.ids[a]), int(self.ids[b])))
            touching = now
            for j in range(self.substeps):
                self._apply_motors()
                self.world.advance(sub_ns * 1e-9)
                ts_ns = t_ns + (j + 1) * sub_ns
                self._advance_emulators(ts_ns * 1e-9)
                if j + 1 < self.substeps:
                    self.dds.publish_clock(ts_ns)
                    self._poll(ts_ns * 1e-9)
            if self.rate > 0:
                ahead = (t + self.period) / self.rate - (time.monotonic() - wall0)
                if ahead > 0:
                    time.sleep(ahead)
            if k % 10 == 0:
                say(event="progress", t=t, wall=time.monotonic() - wall0)
        wall = time.monotonic() - wall0
        self.dds.publish_clock(steps * period_ns)   # the robots' duration ends here
        np.savez(self.spec["truth"], ids=np.array(self.ids), t=np.arange(steps) * self.period,
                 collisions=np.array(collisions, dtype=float).reshape(-1, 3),
                 peak_accel=np.asarray(self.world.peak_accel), peak_alpha=np.asarray(self.world.peak_alpha),
                 **rec)
        stats = [{"robot": rid, "frames_in": e.stats.frames_in, "frames_out": e.stats.frames_out,
                  "watchdog_trips": e.stats.watchdog_trips, "opened": e.stats.opened, "silent": e.silent}
                 for rid, e in zip(self.ids, self.emus)]
        w = np.array(self.waits) * 1e3 if self.waits else np.zeros(1)
        say(event="done", wall=wall, render_s=self.render_time, publish_s=self.publish_time,
            lockstep_wait_s=self.wait_time,
            lockstep_wait_ms={"p50": round(float(np.percentile(w, 50)), 2), "p95": round(float(np.percentile(w, 95)), 2)},
            odrives=stats, first_commands_lost=self.first_commands_lost)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m formation.sil.world_process SPEC.json", file=sys.stderr)
        return 2
    spec = json.loads(open(argv[0]).read())
    w = SilWorld(spec)
    try:
        w.run()
    finally:
        close = getattr(w.world, "close", None)
        if close:
            close()
    # Keep the clock's last value and the ptys up until the runner ends us: robots that
    # are still stopping send their last zero to a reading ODrive.
    deadline = time.monotonic() + float(spec.get("linger_s", 30.0))
    while time.monotonic() < deadline:
        w._poll(w.world.time)
        time.sleep(0.02)
    return 0


if __name__ == "__main__":
    sys.exit(main())
