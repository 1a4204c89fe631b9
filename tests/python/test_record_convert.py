"""formation log convert and formation log plot on a real robot log (the follower log of
test_robot_camera's known-poses test, kept in data/robot_log): the MCAP's channels and
values against the JSON lines they came from."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mcap")
pytest.importorskip("rosbags")

from mcap.reader import make_reader  # noqa: E402

from formation.cli import main  # noqa: E402
from formation.record import types  # noqa: E402

DATA = Path(__file__).resolve().parent / "data" / "robot_log"
LOG, CFG = DATA / "follower.jsonl", DATA / "follower.yaml"


def periods():
    rows = [json.loads(x) for x in LOG.read_text().splitlines() if x.strip()]
    return [r for r in rows if "k" in r and "event" not in r]


@pytest.fixture(scope="module")
def converted(tmp_path_factory):
    out = tmp_path_factory.mktemp("conv") / "run.mcap"
    assert main(["log", "convert", str(LOG), "--config", str(CFG), "--out", str(out)]) == 0
    msgs = {}
    with out.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        for schema, channel, m in reader.iter_messages(log_time_order=True):
            msgs.setdefault(channel.topic, []).append((m.log_time, types.deserialize(m.data, schema.name)))
    return summary, msgs


def test_channels_and_counts_follow_the_log(converted):
    summary, msgs = converted
    ps = periods()
    n = {t: len(v) for t, v in msgs.items()}
    assert n["/robot2/formation/command"] == len(ps) == n["/robot2/odom"] == n["/tf"]
    assert n["/robot2/formation/velocity"] == sum(p["dds"]["published"] for p in ps)
    with_leader = [p for p in ps if "x" in p["leader"]]
    assert n["/robot2/formation/leader_pose"] == n["/robot2/formation/error"] == len(with_leader)
    assert n["/robot2/formation/detection"] == sum(len(p["detections"]) for p in ps)
    assert n["/tf_static"] == 1 and n["/scene"] >= 5
    assert summary.statistics.message_count == sum(n.values())


def test_values_equal_the_log_lines(converted):
    _, msgs = converted
    ps = periods()
    for k in (0, 17, len(ps) - 1):
        stamp, cmd = msgs["/robot2/formation/command"][k]
        assert stamp == round(ps[k]["t"] * 1e9)
        assert (cmd.twist.linear.x, cmd.twist.angular.z) == (ps[k]["cmd"]["v"], ps[k]["cmd"]["omega"])
    dets = [(p["t"], d) for p in ps for d in p["detections"]]
    stamp, m = msgs["/robot2/formation/detection"][3]
    t, d = dets[3]
    assert stamp == round(t * 1e9) and m.header.frame_id == f"robot2/camera_{d['cam']}"
    assert (m.id, m.distance, m.bearing, m.azimuth, m.quality) == (d["id"], d["d"], d["bearing"], d["azimuth"], d["q"])


def test_errors_are_eq6_against_the_configs_slot(converted):
    _, msgs = converted
    p = [p for p in periods() if "x" in p["leader"]][5]
    stamp, e = [x for x in msgs["/robot2/formation/error"] if x[0] == round(p["t"] * 1e9)][0]
    x, y, th = p["leader"]["x"], p["leader"]["y"], p["leader"]["theta"]
    fx, fy = -math.cos(th) * x - math.sin(th) * y, math.sin(th) * x - math.cos(th) * y   # F in L's frame
    l, phi = math.hypot(fx, fy), math.atan2(fy, fx) % (2 * math.pi)
    assert (e.leader, e.header.frame_id, e.l_desired) == ("robot1", "robot1/base_link", 0.8)
    assert e.phi_desired == pytest.approx(math.pi)
    assert (e.l, e.phi) == (pytest.approx(l), pytest.approx(phi))
    assert e.e_l == pytest.approx(0.8 - l)
    assert e.e_phi == pytest.approx(math.remainder(math.pi - phi, 2 * math.pi))


def test_states_follow_the_modes_and_camera_mount_is_static(converted):
    _, msgs = converted
    ps = periods()
    modes = [m.mode for _, m in msgs["/robot2/formation/state"]]
    changes = [ps[0]["mode"]] + [b["mode"] for a, b in zip(ps, ps[1:]) if a["mode"] != b["mode"]]
    assert [m for i, m in enumerate(modes) if i == 0 or m != modes[i - 1]] == changes
    assert "leader_lost" in changes
    _, tf = msgs["/tf_static"][0]
    cam = tf.transforms[0]
    assert (cam.header.frame_id, cam.child_frame_id) == ("robot2/base_link", "robot2/camera_0")
    assert (cam.transform.translation.x, cam.transform.translation.y) == (0.1, 0.05)
    assert 2 * math.atan2(cam.transform.rotation.z, cam.transform.rotation.w) == pytest.approx(math.radians(10))


def test_odometry_integrates_the_commands(converted):
    _, msgs = converted
    ps = periods()
    x = y = th = 0.0
    for a, b in zip(ps, ps[1:]):
        dt, v, w = b["t"] - a["t"], a["cmd"]["v"], a["cmd"]["omega"]
        x, y, th = x + v * dt * np.sinc(w * dt / 2 / np.pi) * math.cos(th + w * dt / 2), \
            y + v * dt * np.sinc(w * dt / 2 / np.pi) * math.sin(th + w * dt / 2), th + w * dt
    _, o = msgs["/robot2/odom"][-1]
    assert (o.pose.pose.position.x, o.pose.pose.position.y) == (pytest.approx(x), pytest.approx(y))


def test_plot_from_the_log_and_from_the_mcap(tmp_path, converted):
    assert main(["log", "plot", str(LOG), "--config", str(CFG), "--out", str(tmp_path / "a")]) == 0
    assert (tmp_path / "a" / "log_overview.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    mc = tmp_path / "f.mcap"
    assert main(["log", "convert", str(LOG), "--config", str(CFG), "--out", str(mc)]) == 0
    assert main(["log", "plot", str(mc), "--out", str(tmp_path / "b")]) == 0
    assert (tmp_path / "b" / "log_overview.png").stat().st_size > 10_000


def test_plot_helpers_return_figures_with_the_runs_data(converted):
    from formation.record import plots
    from formation.record.convert import read_config, read_log

    traces = plots.traces_from_log(read_log(LOG), read_config(CFG))
    fig = plots.run_figure(traces, "t")
    ax_l = fig.axes[0]
    t, e_l = ax_l.lines[0].get_data()
    _, msgs = converted
    np.testing.assert_allclose(e_l, [m.e_l for _, m in msgs["/robot2/formation/error"]], atol=1e-12)
    plots.plt.close(fig)


@pytest.mark.parametrize("content,msg", [("not json\n{}\n", "follower.jsonl:1: not a JSON object"),
                                         ('{"a": 1}\n', "no number 't'"),
                                         ('{"t": 0, "event": "start", "detail": "x"}\n', "no period lines")])
def test_bad_logs_are_one_line_errors(tmp_path, capsys, content, msg):
    bad = tmp_path / "follower.jsonl"
    bad.write_text(content)
    assert main(["log", "convert", str(bad), "--out", str(tmp_path / "x.mcap")]) == 2
    err = capsys.readouterr().err
    assert msg in err and "Traceback" not in err


def test_a_log_cut_mid_line_converts(tmp_path):
    cut = tmp_path / "cut.jsonl"
    cut.write_text(LOG.read_text()[:-40])
    assert main(["log", "convert", str(cut), "--out", str(tmp_path / "cut.mcap")]) == 0
