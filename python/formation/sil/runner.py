"""``formation sil SCENARIO --out DIR``: the real `formation-robot` binaries in closed loop.

One `formation-robot` process per robot, each with a config written from the scenario
(:mod:`formation.sil.configs`, checked with ``formation-robot --check`` first), on
loopback DDS (apps/config/cyclone_lo.xml), and one world process
(:mod:`formation.sil.world_process`) that simulates the robots, renders their cameras,
emulates their ODrives behind SLCAN on pseudo-terminals and publishes the clock. The
robots run on that clock (``robot.clock: ros``) until the scenario's duration; their
velocities reach each other over their own DDS traffic.

Every process started here is ended here: at the end of the run, on a failure (naming
the robot or the world that failed) and on Ctrl-C.
"""

from __future__ import annotations

import json
import os
import pty
import queue
import shutil
import signal
import subprocess
import sys
import threading
import time
import tty
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from formation.errors import UserError

#: apps/config of a source checkout; an installed package has none, and then the copies
#: below stand in (tests/python/test_sil.py checks that they are the same)
REPO_CONFIG_DIR = Path(__file__).resolve().parents[3] / "apps" / "config"
#: apps/config/cyclone_lo.xml
LOOPBACK_CYCLONE_XML = """\
<?xml version="1.0" encoding="UTF-8"?>
<!-- Cyclone DDS restricted to the loopback interface: for a bench test of leader and
     followers on one computer. On robots, name the Wi-Fi interface instead of lo and
     drop the Peers/multicast lines if multicast works on your network. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface name="lo" multicast="false"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
      <Peers><Peer address="127.0.0.1"/></Peers>
    </Discovery>
    <!-- Warnings to stderr (the journal under systemd), not a file in the cwd. -->
    <Tracing><Verbosity>warning</Verbosity><OutputFile>stderr</OutputFile></Tracing>
  </Domain>
</CycloneDDS>
"""
FAULT_KINDS = ("odrive_silent",)
#: [s] real time the robots get to stop on their own at the end before SIGTERM
STOP_GRACE_S = 30.0


class SilError(RuntimeError):
    """A process of the run failed: the message names it and says what it printed."""


@dataclass
class Fault:
    kind: str
    robot: int
    t: float   #: [s] sim time


def parse_fault(text: str) -> Fault:
    """`odrive_silent:ROBOT@T` (T in seconds of sim time)."""
    kind, _, rest = text.partition(":")
    robot, _, t = rest.partition("@")
    if kind not in FAULT_KINDS:
        raise UserError(f"--fault {text}: unknown fault {kind!r} (known: {', '.join(FAULT_KINDS)})")
    try:
        rid, tt = int(robot), float(t)
    except ValueError:
        raise UserError(f"--fault {text}: expected {kind}:ROBOT@T, e.g. {kind}:2@5 "
                        "(robot ID, sim time in seconds)") from None
    if not tt >= 0:
        raise UserError(f"--fault {text}: the time must be >= 0 s")
    return Fault(kind, rid, tt)


def find_robot_binary(explicit: str | None = None) -> Path:
    """--robot-binary, else $FORMATION_ROBOT, else formation-robot on PATH, else
    $FORMATION_BUILD_DIR/apps/formation-robot."""
    cands = []
    if explicit:
        cands.append(("--robot-binary", Path(explicit)))
    elif os.environ.get("FORMATION_ROBOT"):
        cands.append(("FORMATION_ROBOT", Path(os.environ["FORMATION_ROBOT"])))
    else:
        on_path = shutil.which("formation-robot")
        if on_path:
            cands.append(("PATH", Path(on_path)))
        if os.environ.get("FORMATION_BUILD_DIR"):
            cands.append(("FORMATION_BUILD_DIR", Path(os.environ["FORMATION_BUILD_DIR"]) / "apps" / "formation-robot"))
    for _, p in cands:
        if p.is_file() and os.access(p, os.X_OK):
            return p
    if cands:
        where, p = cands[0]
        raise UserError(f"formation-robot not found at {p} ({where}): build it "
                        "(cmake --build BUILD --target formation-robot)")
    raise UserError("formation-robot not found: give --robot-binary PATH, set FORMATION_ROBOT, put it on "
                    "PATH, or set FORMATION_BUILD_DIR to the CMake build directory")


@dataclass
class Proc:
    name: str                  #: "robot 2 (robot2)" or "world"
    popen: subprocess.Popen
    stderr_path: Path
    expect_exit: int | None = None   #: a faulted robot's expected code (3)

    def tail(self, n: int = 6) -> str:
        try:
            lines = self.stderr_path.read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return "\n".join("    " + x for x in lines[-n:])


class ProcessGroup:
    """The processes of one run; stop() ends every one still alive (TERM, then KILL)."""

    def __init__(self):
        self.procs: list[Proc] = []

    def add(self, p: Proc) -> Proc:
        self.procs.append(p)
        return p

    def stop(self, grace: float = 10.0) -> None:
        alive = [p for p in self.procs if p.popen.poll() is None]
        for p in alive:
            try:
                p.popen.send_signal(signal.SIGTERM)
            except ProcessLookupError:
                pass
        end = time.monotonic() + grace
        for p in alive:
            try:
                p.popen.wait(max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.popen.kill()
                p.popen.wait()


@dataclass
class RunFiles:
    out: Path
    configs: Path = field(init=False)
    robots: Path = field(init=False)

    def __post_init__(self):
        self.configs = self.out / "configs"
        self.robots = self.out / "robots"
        self.configs.mkdir(parents=True, exist_ok=True)
        self.robots.mkdir(parents=True, exist_ok=True)


#: [bytes] socket receive buffer of every participant: a period's frames (four VGA images
#: are 3.7 MB) arrive in one burst of UDP fragments, which Linux's default buffer (208 kB)
#: drops most of, so that most periods missed a frame
RECEIVE_BUFFER_BYTES = 8 << 20


def mark_spec():
    """apps/config/mark.json, the robots' example mark; the detector's default spec (the
    same numbers) where the package is installed without the repository."""
    import formation_cpp as fc  # noqa: PLC0415

    path = REPO_CONFIG_DIR / "mark.json"
    return fc.MarkSpec.from_json(str(path)) if path.is_file() else fc.MarkSpec()


def sil_cyclone_config(cdir: Path) -> tuple[Path, str | None]:
    """apps/config/cyclone_lo.xml with a socket receive buffer for camera frames, written
    to `cdir`; the note says when the system caps the buffer below that."""
    src = REPO_CONFIG_DIR / "cyclone_lo.xml"
    text = src.read_text() if src.is_file() else LOOPBACK_CYCLONE_XML
    want, note = RECEIVE_BUFFER_BYTES, None
    try:
        cap = 2 * int(Path("/proc/sys/net/core/rmem_max").read_text())   # Linux doubles the request
    except (OSError, ValueError):
        cap = want
    if cap < want:
        note = (f"net.core.rmem_max allows a {cap // 2} B socket buffer: camera frames may be lost "
                f"(sudo sysctl -w net.core.rmem_max={want // 2} gives the {want} B SIL asks for)")
        want = cap
    marker = "    <Tracing>"
    if marker not in text:
        raise UserError(f"{src}: expected a <Tracing> element to insert the receive buffer before")
    text = text.replace(marker, f'    <Internal><SocketReceiveBufferSize min="{want // 2}B"/></Internal>\n{marker}', 1)
    out = cdir / "cyclone_sil.xml"
    out.write_text(text)
    return out, note


def _check_config(binary: Path, plan) -> str:
    r = subprocess.run([str(binary), "--config", str(plan.config), "--check"], capture_output=True, text=True,
                       timeout=60)
    if r.returncode != 0:
        raise UserError(f"robot {plan.id}: formation-robot --check refused the config SIL wrote "
                        f"({plan.config}):\n{r.stderr.strip()}")
    return r.stdout


def _module_env(domain_xml: Path) -> dict:
    """The world process imports the same formation and formation_cpp as this one."""
    import formation  # noqa: PLC0415
    import formation_cpp  # noqa: PLC0415

    paths = [str(Path(formation.__file__).resolve().parents[1]), str(Path(formation_cpp.__file__).resolve().parent)]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(paths + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    env["CYCLONEDDS_URI"] = "file://" + str(domain_xml)
    env.setdefault("MPLBACKEND", "Agg")
    return env


def _reader(stream, q: queue.Queue) -> None:
    for line in stream:
        line = line.strip()
        if not line:
            continue
        try:
            q.put(json.loads(line))
        except json.JSONDecodeError:
            q.put({"event": "text", "detail": line})
    q.put({"event": "eof"})


@dataclass
class SilOptions:
    scenario: str
    out: Path
    faults: list = field(default_factory=list)
    rate: float = 0.0            #: sim time at most rate x real time (0: as fast as it goes)
    duration: float | None = None
    seed: int | None = None
    robot_binary: str | None = None
    domain: int | None = None
    substeps: int = 10
    progress: bool | None = None
    cameras: str = "all_round"   #: backends.CAMERA_LAYOUTS (without sensor: {model: vision})


def start_poses(sc, seed: int) -> dict:
    """The start poses `formation simulate` uses with this seed."""
    from formation.sim.scenario import initial_poses  # noqa: PLC0415

    rng_init = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[0])
    return initial_poses(sc, rng_init)


def run(opts: SilOptions) -> dict:
    """Runs the SIL and writes everything into opts.out; returns the metrics dict."""
    from formation.sil import configs as cfgs  # noqa: PLC0415
    from formation.sil import report  # noqa: PLC0415
    from formation.sil.backends import camera_setup, drive_of  # noqa: PLC0415
    from formation.sim import scenario as scn  # noqa: PLC0415

    sc = scn.load(opts.scenario)
    binary = find_robot_binary(opts.robot_binary)
    seed = sc.seed if opts.seed is None else int(opts.seed)
    duration = float(opts.duration if opts.duration is not None else sc.duration)
    if not duration > sc.period:
        raise UserError(f"--duration {duration}: must be longer than one period ({sc.period} s)")
    ids = [sc.leader_id] + sc.follower_ids
    for f in opts.faults:
        if f.robot not in ids:
            raise UserError(f"--fault {f.kind}:{f.robot}@{f.t}: no robot {f.robot} in {sc.name} "
                            f"(robots: {', '.join(map(str, ids))})")
    files = RunFiles(Path(opts.out).resolve())
    domain = opts.domain if opts.domain is not None else 120 + os.getpid() % 100
    cyclone, buffer_note = sil_cyclone_config(files.configs)
    model, _, per_follower = camera_setup(sc, opts.cameras)
    spec = mark_spec()
    drive = drive_of(sc)
    poses = start_poses(sc, seed)

    masters, slaves, plans = [], [], []
    group = ProcessGroup()
    try:
        for rid in ids:
            m, s = pty.openpty()
            tty.setraw(m)
            tty.setraw(s)
            masters.append(m)
            slaves.append(s)   # kept open: a pty whose slave nobody holds reads EIO on the master
            ns = f"robot{rid}"
            role = "leader" if rid == sc.leader_id else "follower"
            cams = [(name, mnt, f"/{ns}/{name}/image_raw") for name, mnt in per_follower.get(rid, [])]
            plans.append(cfgs.RobotPlan(rid, role, ns, os.ttyname(s), files.configs / f"{ns}.yaml",
                                        files.robots / f"{ns}.jsonl", cams))
        for p in plans:
            if p.log.exists():
                p.log.unlink()   # the robot appends: a second run into DIR starts afresh
        cfgs.write_configs(sc, plans, files.out, domain=domain, cyclone_xml=cyclone, spec=spec,
                           camera_model=model, drive=drive)
        for p in plans:
            _check_config(binary, p)
        warnings = [buffer_note] if buffer_note else []
        world_spec = {
            "scenario": opts.scenario if not Path(opts.scenario).is_file() else str(Path(opts.scenario).resolve()),
            "seed": seed, "duration": duration, "rate": opts.rate, "cameras": opts.cameras, "substeps": opts.substeps, "domain": domain,
            "mark_json": str(files.configs / "mark.json"), "truth": str(files.out / "truth.npz"),
            "drive": {"direction": [1, -1]},
            "robots": [{"id": p.id, "ns": p.ns, "fd": m, "start": list(poses[p.id]),
                        "cameras": [{"name": n, "mount": list(mt), "topic": t} for n, mt, t in p.cameras]}
                       for p, m in zip(plans, masters)],
            "faults": [{"kind": f.kind, "robot": f.robot, "t": f.t} for f in opts.faults],
        }
        spec_path = files.out / "world_spec.json"
        spec_path.write_text(json.dumps(world_spec, indent=2) + "\n")
        env = _module_env(cyclone)
        wall0 = time.monotonic()
        events = _run_processes(group, binary, plans, masters, spec_path, files, env, duration, opts)
        wall = time.monotonic() - wall0
    except KeyboardInterrupt:
        group.stop()
        raise SilError("interrupted: every robot and the world were stopped") from None
    finally:
        group.stop()
        for fd in masters + slaves:
            try:
                os.close(fd)
            except OSError:
                pass
    return report.write(sc, opts, files, plans, events, wall, seed, warnings, cfgs.conversions(sc))


def _run_processes(group, binary, plans, masters, spec_path, files, env, duration, opts) -> dict:
    """Starts the world, then the robots; watches them to the end. Returns what the world
    and the robots reported (events, exit codes)."""
    world_err = files.out / "world.log"
    with open(world_err, "w") as err:
        w = subprocess.Popen([sys.executable, "-m", "formation.sil.world_process", str(spec_path)],
                             stdout=subprocess.PIPE, stderr=err, text=True, env=env, pass_fds=masters,
                             start_new_session=True)   # Ctrl-C reaches this process only: it ends them
    world = group.add(Proc("the world process", w, world_err))
    for fd in masters:
        os.close(fd)
    masters.clear()
    q: queue.Queue = queue.Queue()
    threading.Thread(target=_reader, args=(w.stdout, q), daemon=True).start()
    got: dict = {"world": [], "exit": {}}
    faulted = {f.robot for f in opts.faults}

    def world_event(timeout: float):
        try:
            ev = q.get(timeout=timeout)
        except queue.Empty:
            return None
        got["world"].append(ev)
        return ev

    def world_failed(why: str):
        rc = w.poll()
        raise SilError(f"the world process failed ({why}{'' if rc is None else f', exit code {rc}'}); "
                       f"{world_err}:\n{world.tail(12)}")

    while True:   # the world's DDS and cameras are up: the robots may start
        ev = world_event(1.0)
        if ev and ev.get("event") == "ready":
            break
        if ev and ev.get("event") == "eof" or w.poll() is not None:
            world_failed("before it was ready")
    robots = {}
    for p in plans:
        errf = files.robots / f"{p.ns}.stderr.log"
        with open(errf, "w") as err:
            pp = subprocess.Popen([str(binary), "--config", str(p.config), "--duration", repr(duration)],
                                  stdout=subprocess.DEVNULL, stderr=err, env=env, start_new_session=True)
        robots[p.id] = group.add(Proc(f"robot {p.id} ({p.ns})", pp, errf, 3 if p.id in faulted else None))
    done = False
    last_t = 0.0
    progress = opts.progress if opts.progress is not None else sys.stderr.isatty()
    while not done:
        ev = world_event(0.2)
        if ev:
            kind = ev.get("event")
            if kind == "done":
                done = True
            elif kind == "progress":
                last_t = ev["t"]
                if progress:
                    sys.stderr.write(f"\rsil {Path(opts.scenario).stem}: t = {last_t:6.1f} / {duration:.1f} s")
                    sys.stderr.flush()
            elif kind == "error":
                world_failed(ev.get("detail", "error"))
            elif kind == "eof" and not done:
                world_failed(f"it stopped at sim time {last_t:.1f} s")
        if w.poll() is not None and not done:
            world_failed(f"it stopped at sim time {last_t:.1f} s")
        for rid, pr in robots.items():
            rc = pr.popen.poll()
            if rc is None or rid in got["exit"]:
                continue
            got["exit"][rid] = rc
            if rc != 0 and rc != pr.expect_exit:
                raise SilError(f"{pr.name} failed: exit code {rc} at sim time about {last_t:.1f} s; "
                               f"{pr.stderr_path}:\n{pr.tail()}")
    if progress:
        sys.stderr.write("\n")
    end = time.monotonic() + STOP_GRACE_S   # the robots end at their --duration by themselves
    for rid, pr in robots.items():
        try:
            got["exit"][rid] = pr.popen.wait(max(0.1, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            got["exit"][rid] = None   # stopped by the group below; reported as not ending
        rc = got["exit"][rid]
        if rc is not None and rc != 0 and rc != pr.expect_exit:
            raise SilError(f"{pr.name} failed: exit code {rc} at the end of the run; {pr.stderr_path}:\n{pr.tail()}")
    return got
