"""formation-robot's command line: --help, --version, --check, and bad configs (exit 2,
the message names the key)."""
import json
import os
import signal
import time
import subprocess

import pytest

import formation_cpp

from robot_helpers import (EXAMPLE_CONFIG_DIR, Robot, leader_config, read_log, robot_binary,
                           run_check, write_config)


def test_help_and_version():
    out = subprocess.run([str(robot_binary()), "--help"], capture_output=True, text=True,
                         timeout=10)
    assert out.returncode == 0
    for flag in ("--config", "--check", "--dry-run", "--help", "--version"):
        assert flag in out.stdout
    ver = subprocess.run([str(robot_binary()), "--version"], capture_output=True, text=True,
                         timeout=10)
    assert ver.returncode == 0 and ver.stdout.startswith("formation-robot ")


def _frames(tmp_path):
    """A one-image sequence, so that --check finds a camera source on any machine."""
    import cv2
    import numpy as np
    frames = tmp_path / "frames"
    frames.mkdir(exist_ok=True)
    cv2.imwrite(str(frames / "img_0000.png"), np.zeros((480, 640, 3), np.uint8))
    return frames


def test_check_prints_resolved_example_configs(tmp_path):
    # The examples name the robot's own camera (/dev/video0) and log directory, which
    # --check rightly refuses where they do not exist: here they point at ones that do.
    import yaml
    for name in ("leader.yaml", "follower.yaml"):
        cfg = yaml.safe_load((EXAMPLE_CONFIG_DIR / name).read_text())
        cfg["log"]["path"] = str(tmp_path / "robot.jsonl")
        for cam in cfg.get("cameras", []):
            cam["source"] = str(_frames(tmp_path) / "img_%04d.png")
            cam["camera_info"] = str(EXAMPLE_CONFIG_DIR / cam["camera_info"])
        if "follower" in cfg:
            cfg["follower"]["mark_spec"] = str(EXAMPLE_CONFIG_DIR / cfg["follower"]["mark_spec"])
        r = run_check(write_config(tmp_path / name, cfg))
        assert r.returncode == 0, r.stderr
        assert "namespace: robot" in r.stdout
        assert "wheel_radius_m:" in r.stdout  # defaults filled in


def test_check_makes_the_log_directory_or_says_why(tmp_path):
    # A run by hand has no systemd LogsDirectory=: --check makes log.path's directory.
    log = tmp_path / "logs" / "robot1" / "robot.jsonl"
    cfg = write_config(tmp_path / "leader.yaml", leader_config(tmp_path, log={"path": str(log)}))
    r = run_check(cfg)
    assert r.returncode == 0, r.stderr
    assert log.parent.is_dir() and not log.exists()
    # One it cannot make (a file where a directory should be; root passes permission
    # bits): exit 2 at --check and at the run, naming the key, the directory and the fix.
    (tmp_path / "blocker").write_text("")
    bad = tmp_path / "blocker" / "logs" / "robot.jsonl"
    cfg = write_config(tmp_path / "bad.yaml", leader_config(tmp_path, log={"path": str(bad)}))
    for mode in ("--check", "--dry-run"):
        r = subprocess.run([str(robot_binary()), "--config", str(cfg), mode, "--duration", "1"],
                           capture_output=True, text=True, timeout=20)
        assert r.returncode == 2, (mode, r.stderr)
        assert "log.path" in r.stderr and str(bad.parent) in r.stderr, r.stderr
        assert "--log FILE" in r.stderr and "Traceback" not in r.stderr


def test_example_follower_dry_run_works_out_of_the_box(tmp_path):
    # apps/config/follower.yaml as shipped: its camera is the rendered sample sequence
    # (tools/make_sample_frames.py), the leader closing in from 1.6 m to 1.0 m. Only the
    # log goes elsewhere (into a directory that does not exist yet), and DDS stays on lo.
    import robot_helpers
    log = tmp_path / "new_dir" / "robot2.jsonl"
    env = {**os.environ, "CYCLONEDDS_URI": robot_helpers.cyclone_config(tmp_path).as_uri()}
    r = subprocess.run([str(robot_binary()), "--config", str(EXAMPLE_CONFIG_DIR / "follower.yaml"),
                        "--dry-run", "--duration", "1.5", "--log", str(log)],
                       capture_output=True, text=True, timeout=30, env=env)
    assert r.returncode == 0, r.stderr
    periods, events = read_log(log)
    assert events[0]["event"] == "start" and "driver null" in events[0]["detail"]
    assert len(periods) >= 8, r.stderr
    dist = []
    for p in periods:
        assert p["frames"] == 1 and p["leader"]["seen"], p
        (det,) = [d for d in p["detections"] if d["id"] == 1]
        dist.append(det["d"])
    assert dist[0] == pytest.approx(1.6, rel=0.03)
    assert dist[-1] == pytest.approx(1.0, rel=0.03)  # the last frame is held


def test_bad_config_exits_2_naming_the_key(tmp_path):
    cases = [
        ({"drive": {"wheel_radius_m": -0.05}}, "drive.wheel_radius_m"),
        ({"limits": {"a_max": 0}}, "limits.a_max"),
        ({"drive": {"driver": "odrive_ascii"}}, "drive.port"),
        ({"drive": {"driver": "roboclaw"}}, "drive.driver"),
        ({"communication": {"domain": 999}}, "communication.domain"),
        ({"robot": {"id": 1, "role": "captain"}}, "robot.role"),
        ({"speling": 1}, "speling"),
    ]
    for over, key in cases:
        cfg = write_config(tmp_path / "bad.yaml", leader_config(tmp_path, **over))
        r = subprocess.run([str(robot_binary()), "--config", str(cfg), "--dry-run"],
                           capture_output=True, text=True, timeout=20)
        assert r.returncode == 2, (over, r.stderr)
        assert key in r.stderr, (over, r.stderr)
        r = run_check(cfg)
        assert r.returncode == 2 and key in r.stderr
    missing = subprocess.run([str(robot_binary()), "--config", str(tmp_path / "nope.yaml")],
                             capture_output=True, text=True, timeout=10)
    assert missing.returncode == 2 and "nope.yaml" in missing.stderr


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_gives_zero_command_and_exit_0(tmp_path, sig):
    cfg = write_config(tmp_path / "leader.yaml", leader_config(tmp_path))
    with Robot(cfg, "--dry-run") as robot:
        log = tmp_path / "robot.jsonl"

        def moving():
            if not log.exists():
                return False
            periods, _ = read_log(log)
            return any(p["cmd"]["v"] > 0.2 for p in periods)

        import robot_helpers
        assert robot_helpers.wait_for(moving, 10.0), robot.stderr
        rc = robot.stop(sig)
    assert rc == 0, robot.stderr
    periods, events = read_log(log)
    # The start event names the instruction-set variants, so logs of two robots compare.
    start = events[0]
    assert start["event"] == "start"
    kv = formation_cpp.kernel_variants()
    assert (f"kernels: controller {kv['controller']}, ring decoder {kv['ring_decoder']}, "
            f"colour classification {kv['colour_classification']}") in start["detail"]
    stop = events[-1]
    assert stop["event"] == "stop" and stop["detail"] == "signal"
    assert stop["cmd"] == {"v": 0, "omega": 0}
    assert periods[-1]["driver"]["state"]["left"] != 0  # it was moving until the signal


# Every catchable signal whose default action ends (or stops) the process: the motors get
# zero and idle first (issue 22, item 5). SIGTSTP ends the robot (exit 148): a stopped
# process would leave the motors at their last command.
STOP_SIGNALS = [signal.SIGHUP, signal.SIGQUIT, signal.SIGUSR1, signal.SIGUSR2, signal.SIGALRM,
                signal.SIGVTALRM, signal.SIGPROF, signal.SIGXCPU, signal.SIGXFSZ, signal.SIGPWR,
                signal.SIGSTKFLT, signal.SIGIO, signal.SIGTRAP, signal.SIGSYS, signal.SIGTSTP,
                signal.SIGRTMIN, signal.SIGRTMIN + 5, signal.SIGRTMAX]


def _ascii_leader(tmp_path, port):
    return write_config(tmp_path / "leader.yaml", leader_config(
        tmp_path, drive={"driver": "odrive_ascii", "port": port, "axes": [0, 1],
                         "watchdog_timeout_s": 0.5}))


def _drain(fd, stop):
    """A healthy ODrive on the far end of the cable: reads everything (so the robot's writes
    never block) and answers its `r` queries (axis state 8 = closed loop, error 0)."""
    import os
    import select
    buf = b""
    while not stop.is_set():
        if select.select([fd], [], [], 0.05)[0]:
            try:
                buf += os.read(fd, 4096)
            except OSError:
                return
            *lines, buf = buf.split(b"\n")
            for line in lines:
                if line.startswith(b"r "):
                    os.write(fd, b"8\n" if line.endswith(b"current_state") else b"0\n")


def _run_until_moving_then(tmp_path, sig):
    """(exit status, lines the robot wrote to its ODrive) for one signal."""
    import os
    import resource
    import threading
    import robot_helpers
    resource.setrlimit(resource.RLIMIT_CORE, (0, resource.getrlimit(resource.RLIMIT_CORE)[1]))
    with robot_helpers.PtyBridge() as cable:
        peer = os.open(cable.peer_port, os.O_RDWR | os.O_NOCTTY)
        stop = threading.Event()
        drain = threading.Thread(target=_drain, args=(peer, stop), daemon=True)
        drain.start()
        try:
            with Robot(_ascii_leader(tmp_path, cable.robot_port)) as robot:
                moving = lambda: any(line.startswith("v 0 ") and line != "v 0 0.0000 0"  # noqa: E731
                                     for line in cable.robot_bytes.decode().split("\n"))
                assert robot_helpers.wait_for(moving, 10.0), robot.stderr
                rc = robot.stop(sig)
            # the bridge copies the last bytes: wait until nothing new has come for 0.3 s
            # (a fixed pause lost the final zero under CI load)
            seen = [-1, time.monotonic()]

            def quiet():
                n = len(cable.robot_bytes)
                if n != seen[0]:
                    seen[:] = [n, time.monotonic()]
                return time.monotonic() - seen[1] >= 0.3

            robot_helpers.wait_for(quiet, 5.0)
        finally:
            stop.set()
            drain.join(timeout=2)
            os.close(peer)
        return rc, robot, [x for x in cable.robot_bytes.decode().split("\n") if x]


@pytest.mark.parametrize("sig", STOP_SIGNALS, ids=[f"signal{int(s)}" for s in STOP_SIGNALS])
def test_any_terminating_signal_stops_the_motors_first(tmp_path, sig):
    rc, robot, lines = _run_until_moving_then(tmp_path, sig)
    # Zero velocity then idle for both axes are the very last things sent.
    assert lines[-4:] == ["v 0 0.0000 0", "w axis0.requested_state 1",
                          "v 1 0.0000 0", "w axis1.requested_state 1"], (lines[-6:], robot.stderr)
    # Then the process ends as the signal asked (SIGTSTP: exit 148, it cannot pause).
    assert rc == (128 + signal.SIGTSTP if sig == signal.SIGTSTP else -sig), robot.stderr
    _, events = read_log(tmp_path / "robot.jsonl")
    assert events[-1]["event"] == "stop" and events[-1]["detail"] == "signal"
    assert events[-1]["exit_code"] == 128 + sig  # what the shell shows for either ending
    name = events[-1]["signal"]  # the C library's name: SIGPOLL for SIGIO, SIGRTMIN+5
    base, _, offset = name.partition("+")
    assert signal.Signals[base] + int(offset or 0) == sig, name


# --- What --check must refuse because the run would fail, crash or hang on it (issue 22,
# items 7 and 8). Every case exits 2 and names the key, for --check and for a run.

def _follower(tmp_path, **over):
    cfg = {
        "robot": {"id": 2, "role": "follower", "period_s": 0.05},
        "follower": {"leader_id": 1, "slot": {"l_m": 1.0, "phi_deg": 180},
                     "mark_spec": str(EXAMPLE_CONFIG_DIR / "mark.json")},
        "cameras": [{"source": str(_frames(tmp_path) / "img_%04d.png"),
                     "camera_info": str(EXAMPLE_CONFIG_DIR / "camera_front.yaml")}],
        "safety": {"require_leader_velocity": False},
        "communication": {"enabled": False},
        "drive": {"driver": "null"},
        "log": {"path": str(tmp_path / "robot.jsonl")},
    }
    for k, v in over.items():
        cfg[k] = {**cfg[k], **v} if isinstance(v, dict) and isinstance(cfg.get(k), dict) else v
    return cfg


def _limit_memory():
    # A binary from before these checks read /dev/zero without end: 4 GiB, then it fails.
    import resource
    resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))


def _refused(path, key, *args, timeout=20):
    """--check and a dry run both exit 2 naming `key`; returns --check's stderr."""
    for extra in (["--check"], ["--dry-run", "--duration", "1"]):
        r = subprocess.run([str(robot_binary()), "--config", str(path), *extra, *args],
                           capture_output=True, text=True, timeout=timeout, preexec_fn=_limit_memory)
        assert r.returncode == 2, (extra, r.returncode, r.stderr[-2000:])
        assert key in r.stderr, (extra, r.stderr[-2000:])
        assert len(r.stderr.splitlines()) == 1, r.stderr[-2000:]  # one line, no dump
        check_err = check_err if extra == ["--dry-run", "--duration", "1"] else r.stderr
    return check_err


def test_follower_template_passes(tmp_path):
    r = run_check(write_config(tmp_path / "f.yaml", _follower(tmp_path)))
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("ns, why", [
    ("a#b", "character '#'"), ("a:b", "character ':'"), ("..", "character '.'"),
    ("rob\u00f4t", "character 0xC3"), ("robot 1", "character ' '"), ("9robot", "start with a digit"),
    ("a__b", '"__"'), ("/robot1", "start or end with '/'"), ("a//b", '"//"'), ("", "empty"),
    ("a" * 65_600, "at most 230 characters")])
def test_namespace_must_be_a_ros_name(tmp_path, ns, why):
    cfg = write_config(tmp_path / "ns.yaml", leader_config(tmp_path, robot={
        "id": 1, "role": "leader", "period_s": 0.05, "namespace": ns}))
    assert why in _refused(cfg, "robot.namespace")
    lf = write_config(tmp_path / "lns.yaml", _follower(tmp_path, follower={"leader_namespace": ns}))
    assert why in _refused(lf, "follower.leader_namespace")


def test_nested_namespace_is_accepted(tmp_path):
    cfg = write_config(tmp_path / "ns.yaml", leader_config(tmp_path, robot={
        "id": 1, "role": "leader", "period_s": 0.05, "namespace": "team_a/robot1"}))
    r = run_check(cfg)
    assert r.returncode == 0 and "namespace: team_a/robot1" in r.stdout, r.stderr


def test_leader_namespace_must_not_be_its_own(tmp_path):
    cfg = write_config(tmp_path / "f.yaml", _follower(tmp_path, follower={"leader_namespace": "robot2"}))
    assert "own namespace" in _refused(cfg, "follower.leader_namespace")


def test_duplicate_keys_are_refused(tmp_path):
    base = ("robot: {id: 1, role: leader}\nleader: {script: [{v: 0.1, duration_s: 1}]}\n"
            "communication: {enabled: false}\nlog: {path: " + str(tmp_path / "r.jsonl") + "}\n")
    (tmp_path / "a.yaml").write_text(base + "limits: {v_max: 0.5, v_max: 9.0}\n")
    assert "limits.v_max = 9.0: given twice" in _refused(tmp_path / "a.yaml", "limits.v_max")
    (tmp_path / "b.yaml").write_text(base + "drive: {driver: 'null'}\ndrive: {driver: odrive_ascii}\n")
    assert "again on line 6" in _refused(tmp_path / "b.yaml", "drive")
    (tmp_path / "c.yaml").write_text(base + "drive:\n  options: {address: 128, address: 129}\n")
    _refused(tmp_path / "c.yaml", "drive.options.address")


@pytest.mark.parametrize("source, why", [
    ("frames/%s.png", "one number field"), ("frames/%n.png", "one number field"),
    ("frames/%d_%d.png", "one number field"), ("frames/%x.png", "one number field"),
    ("frames/%04d%%.png", "one number field"),
    ("nothing_%04d.png", "matches no file"), ("nothing/*.png", "matches no file"),
    ("/dev/video99", "no such camera device"), ("missing.mp4", "no such video file"),
    ("/dev/zero", "no such video file")])
def test_camera_source_is_checked(tmp_path, source, why):
    _frames(tmp_path)
    cfg = write_config(tmp_path / "f.yaml", _follower(tmp_path))
    data = json.loads(cfg.read_text())
    data["cameras"][0]["source"] = source  # relative: resolved against the file's directory
    cfg.write_text(json.dumps(data))
    assert why in _refused(cfg, "cameras[0].source")


def test_camera_source_fifo_is_refused_not_waited_on(tmp_path):
    fifo = tmp_path / "video.mp4"
    os.mkfifo(fifo)
    cfg = write_config(tmp_path / "f.yaml", _follower(tmp_path))
    data = json.loads(cfg.read_text())
    data["cameras"][0]["source"] = str(fifo)
    cfg.write_text(json.dumps(data))
    _refused(cfg, "cameras[0].source", timeout=10)


def test_log_path_is_checked(tmp_path):
    fifo = tmp_path / "log.fifo"
    os.mkfifo(fifo)
    (tmp_path / "plain").write_text("")
    for path, why in [(tmp_path, "is a directory"), (tmp_path / "plain" / "r.jsonl", "Not a directory"),
                      (fifo, "FIFO"), ("/proc/self/status/x", "Not a directory"),
                      ("/proc/self/robot.jsonl", "cannot be created")]:
        cfg = write_config(tmp_path / "l.yaml", leader_config(tmp_path, log={"path": str(path)}))
        assert why in _refused(cfg, "log.path", timeout=10), path
    # a missing directory is made, as mkdir -p
    cfg = write_config(tmp_path / "l.yaml", leader_config(tmp_path, log={"path": str(tmp_path / "a" / "b" / "r.jsonl")}))
    r = subprocess.run([str(robot_binary()), "--config", str(cfg), "--check"], capture_output=True, text=True,
                       timeout=10)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "a" / "b").is_dir()
    # --log overrides the file's log.path, and is checked the same way.
    cfg = write_config(tmp_path / "l.yaml", leader_config(tmp_path))
    assert "is a directory" in _refused(cfg, "log.path", "--log", str(tmp_path))


def test_cyclone_config_must_be_a_cyclone_xml_file(tmp_path):
    fifo = tmp_path / "c.fifo"
    os.mkfifo(fifo)
    (tmp_path / "empty.xml").write_text("")
    (tmp_path / "blank.xml").write_text("  \n")
    (tmp_path / "other.xml").write_text("<Foo><Bar/></Foo>")
    (tmp_path / "text.xml").write_text("General: lo\n")
    (tmp_path / "open.xml").write_text("<CycloneDDS><Domain>")
    (tmp_path / "two.xml").write_text("<CycloneDDS/><CycloneDDS/>")
    for name, why in [(tmp_path, "is a directory"), (fifo, "a FIFO"),
                      ("/dev/zero", "a character device"),
                      (tmp_path / "empty.xml", "no XML element"), (tmp_path / "blank.xml", "no XML element"),
                      (tmp_path / "other.xml", "root element is <Foo>"),
                      (tmp_path / "text.xml", "text outside the root element"),
                      (tmp_path / "open.xml", "<Domain> is never closed"),
                      (tmp_path / "two.xml", "a second root element"),
                      (tmp_path / "missing.xml", "No such file")]:
        cfg = write_config(tmp_path / "l.yaml", leader_config(tmp_path, communication={
            "enabled": False, "cyclone_config": str(name)}))
        assert why in _refused(cfg, "communication.cyclone_config", timeout=10), name
    cfg = write_config(tmp_path / "l.yaml", leader_config(tmp_path, communication={
        "enabled": False, "cyclone_config": str(EXAMPLE_CONFIG_DIR / "cyclone_lo.xml")}))
    assert run_check(cfg).returncode == 0


@pytest.mark.parametrize("what", ["/dev/zero", "/dev/urandom", "fifo", "directory", "2 MiB"])
def test_config_path_must_be_a_small_regular_file(tmp_path, what):
    if what == "fifo":
        path = tmp_path / "robot.yaml"
        os.mkfifo(path)
    elif what == "directory":
        path = tmp_path
    elif what == "2 MiB":
        path = write_config(tmp_path / "robot.yaml", leader_config(tmp_path))
        path.write_text(path.read_text() + "\n#" + "x" * (2 << 20) + "\n")
    else:
        path = what
    r = subprocess.run([str(robot_binary()), "--config", str(path), "--check"],
                       capture_output=True, text=True, timeout=10, preexec_fn=_limit_memory)
    assert r.returncode == 2 and "--config" in r.stderr, r.stderr
    assert ("larger than 1048576 bytes" if what == "2 MiB" else "not a regular file") in r.stderr


def test_deep_nesting_is_an_error_not_a_crash(tmp_path):
    (tmp_path / "deep.yaml").write_text("robot: " + "[" * 50_000 + "]" * 50_000 + "\n")
    assert "nested more than" in _refused(tmp_path / "deep.yaml", "(file)")
    (tmp_path / "block.yaml").write_text("robot:\n" + "- " * 50_000 + "1\n")
    assert "nested more than" in _refused(tmp_path / "block.yaml", "(file)")
    # The camera_info goes to OpenCV's recursive parser: checked before it gets there.
    info = tmp_path / "cam.yaml"
    info.write_text((EXAMPLE_CONFIG_DIR / "camera_front.yaml").read_text()
                    + "extra: " + "[" * 50_000 + "]" * 50_000 + "\n")
    cfg = write_config(tmp_path / "f.yaml", _follower(tmp_path))
    data = json.loads(cfg.read_text())
    data["cameras"][0]["camera_info"] = str(info)
    cfg.write_text(json.dumps(data))
    assert "nested more than 64 levels" in _refused(cfg, "cameras[0].camera_info")


CRASH_SIGNALS = [signal.SIGSEGV, signal.SIGBUS, signal.SIGFPE, signal.SIGILL, signal.SIGABRT]


@pytest.mark.parametrize("sig", CRASH_SIGNALS, ids=[signal.Signals(s).name for s in CRASH_SIGNALS])
def test_a_crash_signal_still_writes_zero_to_the_odrive(tmp_path, sig):
    # The process cannot be trusted after a fault: its handler writes the driver's armed
    # zero command with write(2) on its own stack, then dies by the same signal.
    rc, robot, lines = _run_until_moving_then(tmp_path, sig)
    assert lines[-2:] == ["v 0 0.0000 0", "v 1 0.0000 0"], (lines[-6:], robot.stderr)
    assert rc == -sig, robot.stderr
    assert f"fatal {signal.Signals(sig).name}: zero command written to the driver" in robot.stderr


@pytest.mark.parametrize("key", ["camera_info", "mark_spec"])
def test_camera_info_and_mark_spec_must_be_regular_files(tmp_path, key):
    fifo = tmp_path / "file.fifo"
    os.mkfifo(fifo)
    for path, why in [("/dev/zero", "not a regular file"), ("/dev/urandom", "not a regular file"),
                      (fifo, "not a regular file"), (tmp_path, "is a directory")]:
        cfg = _follower(tmp_path)
        if key == "camera_info":
            cfg["cameras"][0]["camera_info"] = str(path)
            name = "cameras[0].camera_info"
        else:
            cfg["follower"]["mark_spec"] = str(path)
            name = "follower.mark_spec"
        f = write_config(tmp_path / "f.yaml", cfg)
        assert why in _refused(f, name, timeout=10), path
