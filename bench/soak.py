"""Soak test of formation-robot: a leader and two followers over Cyclone DDS for a long
run (default an hour) while the network loses packets, one follower's serial link to its
ODrive keeps dropping out and coming back, and hostile DDS peers come and go. Not in CI.

    python bench/soak.py --out results/soak                  # 3600 s
    python bench/soak.py --out /tmp/soak --duration 120      # a quick run

What runs (everything in a network namespace of its own when root, so that nothing else
on the machine sees this DDS traffic, and this run sees none of theirs):
  - robot 1, leader: scripted path (drive, turn, stop, in a loop), null driver;
  - robot 2, follower of 1: ODrive ASCII over a pseudo-terminal to an emulated ODrive
    (tests/python/robot_helpers.py); every --flap-every s the cable is pulled for
    --flap-down s (the robot sees a hang-up) and a new pty takes its place under the same
    path (a symlink, as a udev rule gives a fixed name);
  - robot 3, follower of 1: null driver;
  - both followers' cameras: an image sequence of the leader drawn by formation.render,
    seen for 40 s of every minute at changing poses, then gone for 8 s (coasting, leader
    lost, found again), the rest held;
  - message loss: Cyclone's Internal/Test/XmitLossiness drops --loss-permille of every
    robot's outgoing packets (this kernel has no netem);
  - every --hostile-every s one hostile peer for a while, in turn: a writer of garbage
    velocities (NaN, infinities, 1e9) on the leader's topic, a participant announcing the
    leader's type name with another definition (tests/python/dds_hostile_peer.py), and
    one asking for that type.

Recorded: each robot's RSS, peak RSS, threads and open files every --sample-every s; its
exits (a robot that dies is restarted, as systemd would, and the exit is reported); from
its JSON log every event (mode changes, driver errors and recoveries, ...), the time in
each mode, loop overruns and lateness, stage times and the DDS counters. The report is
<out>/soak.md and <out>/soak.json; the logs stay in <out>.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "python"))  # robot_helpers: pty bridge, ODrive emulator

PERIOD = 0.1             # [s] every robot's control period
CYCLE_S = 60.0           # [s] one cycle of the camera sequence
SEEN_S, GONE_S = 40.0, 8.0  # [s] leader visible, then gone, in each cycle
WARMUP_S = 30.0          # [s] RSS before this is start-up, not growth


def parse_args():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=Path, help="results directory (created)")
    ap.add_argument("--duration", type=float, default=3600.0, help="[s] length of the soak")
    ap.add_argument("--build-dir", type=Path,
                    default=Path(os.environ.get("FORMATION_BUILD_DIR", REPO / "build" / "cpp")),
                    help="CMake build directory with apps/formation-robot")
    ap.add_argument("--loss-permille", type=int, default=100,
                    help="outgoing DDS packets each robot drops, per thousand")
    ap.add_argument("--flap-every", type=float, default=60.0, help="[s] between serial dropouts")
    ap.add_argument("--flap-down", type=float, default=5.0, help="[s] the serial link stays down")
    ap.add_argument("--hostile-every", type=float, default=90.0, help="[s] between hostile peers")
    ap.add_argument("--hostile-for", type=float, default=10.0, help="[s] a hostile peer stays")
    ap.add_argument("--sample-every", type=float, default=5.0, help="[s] between RSS samples")
    ap.add_argument("--domain", type=int, default=77, help="DDS domain id")
    ap.add_argument("--no-netns", action="store_true", help="run on the host's loopback")
    return ap.parse_args()


# ---------------------------------------------------------------------------- set-up

def camera_info(path: Path) -> Path:
    path.write_text("image_width: 640\nimage_height: 480\ncamera_name: soak\n"
                    "camera_matrix: {rows: 3, cols: 3, data: [525.0, 0, 319.5, 0, 525.0, 239.5, 0, 0, 1]}\n"
                    "distortion_model: plumb_bob\n"
                    "distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n")
    return path


def render_frames(out: Path, n_frames: int) -> Path:
    """frames/frame_NNNNNN.png: cycles of the leader seen at 8 poses (5 s each), then gone,
    then held at the first pose; each distinct image drawn once, the rest hard links."""
    import cv2
    import formation_cpp as fc
    from formation import render

    spec = fc.MarkSpec.from_json(str(REPO / "apps" / "config" / "mark.json"))
    poses = [(1.2, 0.1, 0.0), (1.0, -0.15, 0.25), (1.5, 0.25, -0.3), (0.9, 0.05, 0.1),
             (1.8, -0.3, 0.4), (1.1, 0.2, -0.2), (1.4, 0.0, 0.0), (0.8, -0.1, 0.3)]
    distinct = out / "frames_distinct"
    distinct.mkdir(exist_ok=True)
    images = []
    for i, pose in enumerate(poses + [None]):
        scene = render.Scene()
        scene.cam_x, scene.cam_y, scene.cam_yaw = 0.1, 0.0, 0.0
        scene.cam_z = spec.base_height_m + 0.5 * spec.height_m
        scene.noise = 1.0
        if pose is not None:
            x, y, th = pose
            scene.robots.append(render.Robot(id=1, x=x, y=y, theta=th))
        img, _ = render.render(scene, spec)
        p = distinct / (f"pose_{i}.png" if i < len(poses) else "empty.png")
        cv2.imwrite(str(p), img)
        images.append(p)
    frames = out / "frames"
    if frames.exists():
        shutil.rmtree(frames)
    frames.mkdir()
    per_cycle = int(round(CYCLE_S / PERIOD))
    seen, gone = int(round(SEEN_S / PERIOD)), int(round(GONE_S / PERIOD))
    hold = seen // len(poses)
    for k in range(n_frames):
        j = k % per_cycle
        src = images[min(j // hold, len(poses) - 1)] if j < seen else (
            images[-1] if j < seen + gone else images[0])
        os.link(src, frames / f"frame_{k:06d}.png")
    return frames


def robot_configs(out: Path, xml: Path, frames: Path, serial_link: Path, domain: int):
    comm = {"enabled": True, "domain": domain, "cyclone_config": str(xml),
            "liveliness_lease_s": 1.0, "lifespan_s": 2.0, "republish_interval_s": 1.0}
    limits = {"v_min": 0.0, "v_max": 0.6, "omega_max": 1.5, "a_max": 0.5, "alpha_max": 3.0}
    null_drive = {"driver": "null", "wheel_radius_m": 0.05, "wheel_separation_m": 0.3,
                  "max_wheel_turns_s": 5.0}
    leader = {
        "robot": {"id": 1, "role": "leader", "period_s": PERIOD},
        "leader": {"source": "script", "loop": True, "script": [
            {"v": 0.3, "omega": 0.0, "duration_s": 10.0}, {"v": 0.3, "omega": 0.3, "duration_s": 5.0},
            {"v": 0.0, "omega": 0.0, "duration_s": 5.0}, {"v": 0.2, "omega": -0.3, "duration_s": 5.0}]},
        "limits": limits, "drive": null_drive, "communication": comm,
        "log": {"path": str(out / "robot1.jsonl"), "flush_interval_s": 1.0},
    }

    def follower(rid, drive):
        return {
            "robot": {"id": rid, "role": "follower", "period_s": PERIOD},
            "follower": {"leader_id": 1, "slot": {"l_m": 0.8, "phi_deg": 150 if rid == 2 else 210},
                         "mark_spec": str(REPO / "apps" / "config" / "mark.json")},
            "limits": limits,
            "controller": {"horizon": 10, "samples_v": 21, "samples_omega": 21},
            "cameras": [{"name": "front", "source": str(frames / "frame_%06d.png"),
                         "camera_info": str(camera_info(out / "camera.yaml")),
                         "mount": {"x_m": 0.1, "y_m": 0.0, "yaw_deg": 0.0}}],
            "drive": drive,
            "safety": {"leader_lost_timeout_s": 0.5, "velocity_stale_s": 2.5},
            "communication": comm,
            "log": {"path": str(out / f"robot{rid}.jsonl"), "flush_interval_s": 1.0},
        }

    ascii_drive = {"driver": "odrive_ascii", "port": str(serial_link), "axes": [0, 1],
                   "watchdog_timeout_s": 0.5, "wheel_radius_m": 0.05, "wheel_separation_m": 0.3,
                   "direction": [1, -1], "max_wheel_turns_s": 5.0,
                   "retry_initial_s": 0.2, "retry_max_s": 1.0,
                   # Longer than any dropout, so that the robot rides the flaps out
                   # (its exit 3 would be a finding of its own).
                   "error_exit_s": 600.0}
    cfgs = {1: leader, 2: follower(2, ascii_drive), 3: follower(3, null_drive)}
    paths = {}
    for rid, c in cfgs.items():
        p = out / f"robot{rid}.yaml"
        p.write_text(json.dumps(c, indent=2))  # JSON is YAML
        paths[rid] = p
    return paths


# ---------------------------------------------------------------------------- the run

class Soak:
    def __init__(self, a):
        self.a = a
        self.out = a.out.resolve()
        self.t0 = time.monotonic()
        self.stop = threading.Event()
        self.lock = threading.Lock()
        self.samples = []     # {t, robot, rss_kb, hwm_kb, threads, fds}
        self.exits = []       # {t, robot, code, stderr}
        self.incidents = []   # {t, what, detail}: flaps and hostile peers, as injected
        self.procs = {}       # robot id -> Popen
        self.started = {}     # robot id -> [soak time of each start]
        self.netns = None
        self.exe = (a.build_dir / "apps" / "formation-robot").resolve()

    def now(self) -> float:
        return time.monotonic() - self.t0

    def note(self, what, detail=""):
        with self.lock:
            self.incidents.append({"t": round(self.now(), 2), "what": what, "detail": detail})

    def wrap(self, args):
        return ["ip", "netns", "exec", self.netns, *args] if self.netns else list(args)

    # -- robots
    def start_robot(self, rid):
        err = open(self.out / f"robot{rid}.stderr", "a")
        env = dict(os.environ)
        self.procs[rid] = subprocess.Popen(self.wrap([str(self.exe), "--config", str(self.cfgs[rid])]),
                                           stdout=subprocess.DEVNULL, stderr=err, env=env)
        self.started.setdefault(rid, []).append(round(self.now(), 2))

    def sample(self):
        for rid, p in list(self.procs.items()):
            code = p.poll()
            if code is not None:
                tail = (self.out / f"robot{rid}.stderr").read_text(errors="replace")[-1500:]
                with self.lock:
                    self.exits.append({"t": round(self.now(), 2), "robot": rid, "code": code, "stderr": tail})
                print(f"[{self.now():7.1f} s] robot {rid} exited with {code}; restarting", flush=True)
                self.start_robot(rid)
                continue
            try:
                status = Path(f"/proc/{p.pid}/status").read_text()
                fds = len(os.listdir(f"/proc/{p.pid}/fd"))
            except OSError:
                continue
            f = {}
            for ln in status.splitlines():
                k, _, v = ln.partition(":")
                if v.split():
                    f[k] = v.split()[0]
            with self.lock:
                # RssAnon is what a leak grows; VmRSS also counts file pages (libraries,
                # OpenCV) that the kernel drops and maps again under memory pressure.
                self.samples.append({"t": round(self.now(), 2), "robot": rid, "rss_kb": int(f["VmRSS"]),
                                     "anon_kb": int(f.get("RssAnon", 0)), "hwm_kb": int(f["VmHWM"]),
                                     "threads": int(f["Threads"]), "fds": fds})

    # -- the flapping serial link
    def plug(self):
        from robot_helpers import OdriveAsciiEmulator, PtyBridge
        bridge = PtyBridge()
        odrive = OdriveAsciiEmulator(bridge.peer_port)
        tmp = self.link.with_suffix(".new")
        if tmp.is_symlink() or tmp.exists():
            tmp.unlink()
        tmp.symlink_to(bridge.robot_port)
        os.replace(tmp, self.link)  # atomic: the robot opens the old or the new pty, never none
        return bridge, odrive

    def flapper(self):
        bridge, odrive = self.plug()
        next_flap = self.a.flap_every
        while not self.stop.wait(0.2):
            if self.now() < next_flap:
                continue
            self.note("serial_unplugged", f"for {self.a.flap_down:g} s")
            odrive.close()
            bridge.unplug()
            if self.stop.wait(self.a.flap_down):
                return
            bridge, odrive = self.plug()
            self.note("serial_plugged", os.readlink(self.link))
            next_flap = self.now() + self.a.flap_every
        odrive.close()
        bridge.close()

    # -- hostile peers
    def hostile(self):
        kinds = ["garbage_writer", "type_announce", "type_ask"]
        k = 0
        next_at = self.a.hostile_every
        env = dict(os.environ, CYCLONEDDS_URI="file://" + str(self.peer_xml),
                   PYTHONPATH=os.pathsep.join([str(REPO / "tests" / "python"), os.environ.get("PYTHONPATH", "")]))
        topic = "rt/robot1/formation/velocity"
        while not self.stop.wait(0.5):
            if self.now() < next_at:
                continue
            kind = kinds[k % len(kinds)]
            k += 1
            secs = f"{self.a.hostile_for:g}"
            if kind == "garbage_writer":
                args = [sys.executable, str(Path(__file__).resolve()), "--garbage-writer",
                        str(self.a.domain), topic, secs]
            else:
                args = [sys.executable, str(REPO / "tests" / "python" / "dds_hostile_peer.py"),
                        str(self.a.domain), topic, "geometry_msgs::msg::dds_::TwistStamped_", secs,
                        "--role", "announce" if kind == "type_announce" else "ask", "--variant", str(k % 2)]
            self.note("hostile_peer", kind)
            log = open(self.out / "hostile.log", "a")
            p = subprocess.Popen(self.wrap(args), stdout=log, stderr=log, env=env)
            deadline = time.monotonic() + self.a.hostile_for + 20
            while p.poll() is None and time.monotonic() < deadline and not self.stop.is_set():
                time.sleep(0.2)
            if p.poll() is None:
                p.kill()
                p.wait()
            self.note("hostile_peer_gone", f"{kind} (exit {p.returncode})")
            next_at = self.now() + self.a.hostile_every

    def run(self):
        a = self.a
        if not self.exe.is_file():
            sys.exit(f"soak: {self.exe} is not built (cmake --build {a.build_dir} --target formation-robot)")
        self.out.mkdir(parents=True, exist_ok=True)
        for old in self.out.glob("robot*.jsonl"):
            old.unlink()
        for old in list(self.out.glob("robot*.stderr")) + [self.out / "hostile.log"]:
            if old.exists():
                old.unlink()
        if not a.no_netns and os.geteuid() == 0:
            self.netns = f"formation-soak-{os.getpid()}"
            subprocess.run(["ip", "netns", "add", self.netns], check=True)
            subprocess.run(["ip", "netns", "exec", self.netns, "ip", "link", "set", "lo", "up"], check=True)
        try:
            self.run_in_place()
        finally:
            if self.netns:
                subprocess.run(["ip", "netns", "delete", self.netns], capture_output=True)

    def run_in_place(self):
        a = self.a
        from robot_helpers import cyclone_config  # noqa: PLC0415 (tests/python is on sys.path)
        xml = cyclone_config(self.out, "cyclone_robots.xml", self.out / "cyclone_robots.log", a.loss_permille)
        self.peer_xml = cyclone_config(self.out, "cyclone_peers.xml", self.out / "cyclone_peers.log")
        print(f"soak: rendering the camera sequence ({a.duration:g} s)", flush=True)
        frames = render_frames(self.out, int(a.duration / PERIOD) + 600)
        self.link = self.out / "odrive0"
        self.cfgs = robot_configs(self.out, xml, frames, self.link, a.domain)
        threads = [threading.Thread(target=self.flapper, daemon=True)]
        threads[0].start()
        time.sleep(0.5)
        self.t0 = time.monotonic()
        for rid in (1, 2, 3):
            self.start_robot(rid)
        threads.append(threading.Thread(target=self.hostile, daemon=True))
        threads[-1].start()
        print(f"soak: 3 robots for {a.duration:g} s, loss {a.loss_permille / 10:g} %, "
              f"{'netns ' + self.netns if self.netns else 'host loopback'}; logs in {self.out}", flush=True)
        next_sample, next_print = 0.0, 60.0
        try:
            while self.now() < a.duration:
                if self.now() >= next_sample:
                    self.sample()
                    next_sample += a.sample_every
                if self.now() >= next_print:
                    last = {s["robot"]: s["anon_kb"] for s in self.samples[-3:]}
                    print(f"[{self.now():7.1f} s] anonymous rss kB {last}, exits {len(self.exits)}", flush=True)
                    next_print += 60.0
                time.sleep(0.2)
        except KeyboardInterrupt:
            print("soak: interrupted, reporting what ran", flush=True)
        finally:
            self.stop.set()
            ended = self.now()
            final = {}
            for rid, p in self.procs.items():
                if p.poll() is None:
                    p.send_signal(signal.SIGTERM)
            for rid, p in self.procs.items():
                try:
                    final[rid] = p.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    p.kill()
                    final[rid] = f"killed after 15 s ({p.wait()})"
            for t in threads:
                t.join(timeout=25)
        report(self, ended, final)


# ---------------------------------------------------------------------------- report

def pct(xs, q):
    if not xs:
        return None
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * (len(xs) - 1) + 0.5))]


def read_robot_log(path: Path):
    """Streams one JSON-lines log into its summary (a log of an hour is tens of MB)."""
    s = {"periods": 0, "events": [], "mode_periods": {}, "late_ms": [], "total_ms": [], "detect_ms": [],
         "overruns": 0, "dds": {}, "driver_faults": 0, "bad_lines": 0, "cmd_out_of_limits": 0}
    if not path.exists():
        return s
    with path.open() as f:
        for line in f:
            if not line.endswith("\n"):
                break  # the robot was killed mid-line
            try:
                rec = json.loads(line)
            except ValueError:
                s["bad_lines"] += 1
                continue
            if "event" in rec:
                s["events"].append({"t": rec.get("t"), "event": rec["event"], "detail": rec.get("detail", "")})
                if rec["event"] == "stop" and "overruns" in rec:
                    s["overruns"] = max(s["overruns"], rec["overruns"])
                continue
            s["periods"] += 1
            m = rec.get("mode", "?")
            s["mode_periods"][m] = s["mode_periods"].get(m, 0) + 1
            s["late_ms"].append(rec.get("late_ms", 0.0))
            st = rec.get("stage_ms", {})
            s["total_ms"].append(st.get("total", 0.0))
            if "detect" in st:
                s["detect_ms"].append(st["detect"])
            s["overruns"] = max(s["overruns"], rec.get("overruns", 0))
            s["driver_faults"] = max(s["driver_faults"], rec.get("driver_faults", 0))
            s["dds"] = rec.get("dds", s["dds"])
            cmd = rec.get("cmd", {})
            v, w = cmd.get("v", 0.0), cmd.get("omega", 0.0)
            if not (math.isfinite(v) and math.isfinite(w) and 0.0 <= v <= 0.6 + 1e-9 and abs(w) <= 1.5 + 1e-9):
                s["cmd_out_of_limits"] += 1
    return s


def slope_mb_per_h(points):
    """Least-squares slope of RSS [MB] over time [h]."""
    if len(points) < 3:
        return None
    ts = [t / 3600 for t, _ in points]
    ys = [kb / 1024 for _, kb in points]
    mt, my = sum(ts) / len(ts), sum(ys) / len(ys)
    den = sum((t - mt) ** 2 for t in ts)
    return sum((t - mt) * (y - my) for t, y in zip(ts, ys)) / den if den > 0 else None


def report(soak: Soak, ended: float, final: dict):
    a, out = soak.a, soak.out
    cpu = next((ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")), "?")
    robots = {}
    for rid in (1, 2, 3):
        log = read_robot_log(out / f"robot{rid}.jsonl")
        samples = [s for s in soak.samples if s["robot"] == rid]
        warm = [(s["t"], s["rss_kb"]) for s in samples if s["t"] >= WARMUP_S] or [(s["t"], s["rss_kb"]) for s in samples]
        anon = [(s["t"], s["anon_kb"]) for s in samples if s["t"] >= WARMUP_S] or [(s["t"], s["anon_kb"]) for s in samples]
        kinds = {}
        for e in log["events"]:
            kinds[e["event"]] = kinds.get(e["event"], 0) + 1
        robots[rid] = {
            "role": "leader" if rid == 1 else "follower",
            "driver": "odrive_ascii (flapping pty)" if rid == 2 else "null",
            "starts": soak.started.get(rid, []),
            "final_exit": final.get(rid),
            "periods": log["periods"],
            "overruns": log["overruns"],
            "late_ms_p99": pct(log["late_ms"], 0.99), "late_ms_max": max(log["late_ms"], default=None),
            "total_ms_p50": pct(log["total_ms"], 0.5), "total_ms_p99": pct(log["total_ms"], 0.99),
            "total_ms_max": max(log["total_ms"], default=None),
            "detect_ms_p99": pct(log["detect_ms"], 0.99),
            "mode_periods": log["mode_periods"],
            "events_by_kind": kinds,
            "events": log["events"],
            "dds": log["dds"],
            "driver_faults": log["driver_faults"],
            "cmd_out_of_limits": log["cmd_out_of_limits"],
            "bad_log_lines": log["bad_lines"],
            "rss_mb_after_warmup": warm[0][1] / 1024 if warm else None,
            "rss_mb_end": warm[-1][1] / 1024 if warm else None,
            "rss_mb_max": max((s["rss_kb"] for s in samples), default=0) / 1024,
            "rss_slope_mb_per_h": slope_mb_per_h(warm),
            "anon_mb_after_warmup": anon[0][1] / 1024 if anon else None,
            "anon_mb_end": anon[-1][1] / 1024 if anon else None,
            "anon_mb_max": max((s["anon_kb"] for s in samples), default=0) / 1024,
            "anon_slope_mb_per_h": slope_mb_per_h(anon),
            "threads_max": max((s["threads"] for s in samples), default=None),
            "fds_first_last": [samples[0]["fds"], samples[-1]["fds"]] if samples else None,
        }
    result = {"duration_s": round(ended, 1), "requested_s": a.duration, "cpu": cpu, "cores": os.cpu_count(),
              "loss_permille": a.loss_permille, "netns": soak.netns is not None,
              "flap_every_s": a.flap_every, "flap_down_s": a.flap_down,
              "hostile_every_s": a.hostile_every, "hostile_for_s": a.hostile_for,
              "robots": robots, "exits": soak.exits, "injected": soak.incidents, "rss_samples": soak.samples}
    (out / "soak.json").write_text(json.dumps(result, indent=1))

    def f(x, fmt="{:.2f}"):
        return "-" if x is None else fmt.format(x)

    lines = [
        "# Soak report", "",
        f"Ran {ended:.0f} s of {a.duration:g} s requested on {cpu} ({os.cpu_count()} cores), "
        f"{'in a network namespace' if soak.netns else 'on the host loopback'}; "
        f"DDS loss {a.loss_permille / 10:g} % of each robot's packets, serial dropout of "
        f"{a.flap_down:g} s every {a.flap_every:g} s (robot 2), a hostile peer for {a.hostile_for:g} s "
        f"every {a.hostile_every:g} s. Generated by `python bench/soak.py`; the raw numbers are in soak.json.", "",
        "| robot | role, driver | periods | overruns | late p99 / max [ms] | total p50 / p99 / max [ms] "
        "| anonymous RSS after warm-up / end / max [MB] | its slope [MB/h] | RSS after warm-up / end / max [MB] "
        "| restarts | final exit |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for rid, r in robots.items():
        lines.append(
            f"| {rid} | {r['role']}, {r['driver']} | {r['periods']} | {r['overruns']} | "
            f"{f(r['late_ms_p99'])} / {f(r['late_ms_max'])} | {f(r['total_ms_p50'])} / {f(r['total_ms_p99'])} / "
            f"{f(r['total_ms_max'])} | {f(r['anon_mb_after_warmup'], '{:.1f}')} / {f(r['anon_mb_end'], '{:.1f}')} / "
            f"{f(r['anon_mb_max'], '{:.1f}')} | {f(r['anon_slope_mb_per_h'], '{:+.2f}')} | "
            f"{f(r['rss_mb_after_warmup'], '{:.1f}')} / {f(r['rss_mb_end'], '{:.1f}')} / {f(r['rss_mb_max'], '{:.1f}')} | "
            f"{len(r['starts']) - 1} | {r['final_exit']} |")
    lines += ["", "## Time in each mode (periods)", ""]
    for rid, r in robots.items():
        lines.append(f"- robot {rid}: " + ", ".join(f"{m} {n}" for m, n in sorted(r["mode_periods"].items())))
    lines += ["", "## DDS counters and driver faults (end of each log)", ""]
    for rid, r in robots.items():
        lines.append(f"- robot {rid}: dds {json.dumps(r['dds'])}; driver faults {r['driver_faults']}; "
                     f"commands out of limits {r['cmd_out_of_limits']}; unreadable log lines {r['bad_log_lines']}")
    lines += ["", "## Exits (a robot that exits is restarted)", ""]
    lines += [f"- {e['t']:.1f} s: robot {e['robot']} exit {e['code']}: "
              f"`{e['stderr'].strip().splitlines()[-1] if e['stderr'].strip() else ''}`" for e in soak.exits] or ["- none"]
    lines += ["", "## Events (every state change in the logs; time is the robot's own)", ""]
    for rid, r in robots.items():
        lines.append(f"### robot {rid}: " + ", ".join(f"{k} {n}" for k, n in sorted(r["events_by_kind"].items())))
        lines.append("")
        shown = r["events"][:300]
        lines += [f"- {e['t']:.2f} s {e['event']}: {e['detail']}" for e in shown]
        if len(r["events"]) > len(shown):
            lines.append(f"- ... {len(r['events']) - len(shown)} more in soak.json")
        lines.append("")
    lines += ["## Injected (soak time)", ""]
    lines += [f"- {i['t']:.1f} s {i['what']} {i['detail']}" for i in soak.incidents] or ["- none"]
    (out / "soak.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:12 + len(robots)]))
    print(f"soak: report in {out / 'soak.md'} and {out / 'soak.json'}")


# ---------------------------------------------------------------------------- garbage writer

def garbage_writer(domain: int, topic: str, seconds: float):
    """A peer with the real type writing values no robot may use, 50 times a second."""
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration
    from ros2_types import Twist_, TwistStamped_, Vector3_

    dp = DomainParticipant(domain)
    w = DataWriter(dp, Topic(dp, topic, TwistStamped_),
                   qos=Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
                           Policy.Durability.TransientLocal, Policy.History.KeepLast(1)))
    bad = [math.nan, math.inf, -math.inf, 1e9, -1e9]
    end, i = time.monotonic() + seconds, 0
    while time.monotonic() < end:
        v, om = bad[i % len(bad)], bad[(i + 2) % len(bad)]
        w.write(TwistStamped_(twist=Twist_(linear=Vector3_(x=v), angular=Vector3_(z=om))))
        i += 1
        time.sleep(0.02)
    print(f"garbage writer: {i} samples")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--garbage-writer":
        garbage_writer(int(sys.argv[2]), sys.argv[3], float(sys.argv[4]))
    else:
        Soak(parse_args()).run()
