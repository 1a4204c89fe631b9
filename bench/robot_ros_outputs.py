"""What the ROS 2 topics and the MCAP recording cost formation-robot's loop.

Runs a follower (dry run, a still camera image of its leader drawn by formation.render,
DDS on loopback) for --seconds in three set-ups: no extra topics and no recording
(`communication.publish: []`), every topic, and every topic plus recording with camera
frames. From its JSON log: the `publish` stage (velocity, plan, the ROS 2 topics and the
hand-over to the recorder) and the whole period, mean and p99, and overruns; from the
files, the recording's size per second. Writes a markdown table to --out.

    FORMATION_BUILD_DIR=build/r2t PYTHONPATH=build/r2t/cpp/bindings:python \\
        .venv/bin/python bench/robot_ros_outputs.py --seconds 20 \\
        --out bench/results/robot_ros_outputs.md
"""
import argparse
import json
import math
import platform
import signal
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "python"))

from robot_helpers import (EXAMPLE_CONFIG_DIR, Robot, cyclone_config, leader_config,  # noqa: E402
                           write_config)
from dds_helpers import camera_on  # noqa: E402


def percentile(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, max(0, int(math.ceil(q / 100.0 * len(xs))) - 1))] if xs else math.nan


def cpu_name():
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown CPU"


def leader_image(tmp):
    import cv2
    import formation_cpp as fc
    from formation import render
    spec = fc.MarkSpec.from_json(str(EXAMPLE_CONFIG_DIR / "mark.json"))
    scene = render.Scene()
    scene.cam_x = scene.cam_y = scene.cam_yaw = 0.0
    scene.cam_z = spec.base_height_m + 0.5 * spec.height_m
    scene.noise = 1.0
    scene.robots.append(render.Robot(id=1, x=0.85, y=0.0, theta=0.0))
    img, _ = render.render(scene, spec)
    path = tmp / "leader.png"
    cv2.imwrite(str(path), img)
    return path


def run(tmp, image, name, seconds, period, publish, recording):
    d = tmp / name
    d.mkdir()
    cfg = leader_config(d, log={"path": str(d / "robot.jsonl"), "flush_interval_s": 1.0},
                        communication={"enabled": True, "domain": 150,
                                       "cyclone_config": str(cyclone_config(d)),
                                       **({} if publish else {"publish": []})})
    cfg["robot"] = {"id": 2, "role": "follower", "period_s": period}
    del cfg["leader"]
    cfg["follower"] = {"leader_id": 1, "slot": {"l_m": 0.8, "phi_deg": 180},
                       "mark_spec": str(EXAMPLE_CONFIG_DIR / "mark.json")}
    cfg["safety"] = {"require_leader_velocity": False}
    cfg["cameras"] = [camera_on(d, image)]
    if recording:
        (d / "rec").mkdir()
        cfg["recording"] = {"dir": str(d / "rec"), "images": True}
    with Robot(write_config(d / "robot.yaml", cfg), "--dry-run") as robot:
        time.sleep(seconds)
        assert robot.stop(signal.SIGTERM) == 0, robot.stderr
    lines = [json.loads(x) for x in (d / "robot.jsonl").read_text().splitlines() if x.strip()]
    periods = [p for p in lines if "event" not in p]
    pub = [p["stage_ms"]["publish"] for p in periods]
    tot = [p["stage_ms"]["total"] for p in periods]
    size = sum(f.stat().st_size for f in (d / "rec").glob("*.mcap")) if recording else 0
    stop = lines[-1]
    return {"name": name, "periods": len(periods), "pub_mean": sum(pub) / len(pub),
            "pub_p99": percentile(pub, 99), "tot_mean": sum(tot) / len(tot),
            "tot_p99": percentile(tot, 99), "overruns": periods[-1]["overruns"],
            "kb_s": size / 1024 / (len(periods) * period) if recording else 0.0,
            "rec": stop.get("rec", {})}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--period", type=float, default=0.05)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        img = leader_image(tmp)
        rows = [run(tmp, img, "velocity and plan only", a.seconds, a.period, False, False),
                run(tmp, img, "every ROS 2 topic", a.seconds, a.period, True, False),
                run(tmp, img, "every topic + MCAP with frames", a.seconds, a.period, True, True)]
    out = [f"# formation-robot: cost of the ROS 2 topics and the MCAP recording",
           "",
           f"`python bench/robot_ros_outputs.py --seconds {a.seconds:g} --period {a.period:g}`: a "
           f"follower (dry run, VGA still image of its leader, DDS on loopback, no reader "
           f"matched), {a.seconds:g} s per set-up, on {cpu_name()} "
           f"({platform.machine()}, shared and noisy).",
           "",
           "| set-up | periods | publish mean / p99 [ms] | period total mean / p99 [ms] | "
           "overruns | recording [KiB/s] | recorded / dropped |",
           "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        rec = r["rec"]
        out.append(f"| {r['name']} | {r['periods']} | {r['pub_mean']:.3f} / {r['pub_p99']:.3f} | "
                   f"{r['tot_mean']:.2f} / {r['tot_p99']:.2f} | {r['overruns']} | "
                   f"{r['kb_s']:.0f} | "
                   f"{(str(rec.get('n_messages')) + ' / ' + str(rec.get('n_dropped'))) if rec else '-'} |")
    text = "\n".join(out) + "\n"
    print(text)
    if a.out:
        a.out.write_text(text)


if __name__ == "__main__":
    main()
