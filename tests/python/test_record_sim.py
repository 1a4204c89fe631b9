"""formation simulate --mcap: run.mcap opened with the mcap reader, its channels, schemas
and message counts checked against the run's own timeseries.csv and metrics.json, and
sampled messages decoded (rosbags) and compared with the CSV's values."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("formation_cpp")
pytest.importorskip("mcap")
pytest.importorskip("rosbags")

import yaml  # noqa: E402
from mcap.reader import make_reader  # noqa: E402

from formation.cli import main  # noqa: E402
from formation.record import types  # noqa: E402
from formation.record.channels import state_changes  # noqa: E402
from formation.record.sim import STATUS_MODE  # noqa: E402
from formation.sim.world import ROBOT_RADIUS_M  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
DURATION_S = 12.0


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("rec")
    sc = yaml.safe_load((ROOT / "python/formation/sim/scenarios/diamond.yaml").read_text())
    sc["duration_s"] = DURATION_S
    (d / "short.yaml").write_text(yaml.safe_dump(sc))
    assert main(["simulate", str(d / "short.yaml"), "--out", str(d / "out"), "--no-plots", "--mcap"]) == 0
    out = d / "out"
    with (out / "timeseries.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    csvcols = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    metrics = json.loads((out / "metrics.json").read_text())
    with (out / "run.mcap").open("rb") as fh:
        reader = make_reader(fh)
        header, summary = reader.get_header(), reader.get_summary()
        msgs = {}
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            msgs.setdefault(channel.topic, []).append((schema.name, message))
    return dict(out=out, csv=csvcols, metrics=metrics, header=header, summary=summary, msgs=msgs)


def decoded(run, topic):
    return [(m.log_time, types.deserialize(m.data, name)) for name, m in run["msgs"][topic]]


def yaw(q):
    return 2 * np.arctan2(q.z, q.w)


def test_file_is_ros2_mcap_with_summary_and_compressed_chunks(run):
    s = run["summary"]
    assert run["header"].profile == "ros2"
    assert s.statistics.message_count == sum(len(v) for v in run["msgs"].values())
    assert {c.topic: s.statistics.channel_message_counts[c.id] for c in s.channels.values()} == \
        {t: len(v) for t, v in run["msgs"].items()}
    assert s.chunk_indexes and {c.compression for c in s.chunk_indexes} <= {"zstd", "lz4"}
    assert all(sc.encoding == "ros2msg" for sc in s.schemas.values())
    assert all(c.message_encoding == "cdr" for c in s.channels.values())
    for name, m in run["msgs"]["/robot1/formation/command"][:3]:
        assert m.log_time == m.publish_time


def test_channels_and_schema_names(run):
    s = run["summary"]
    kinds = {c.topic: s.schemas[c.schema_id].name for c in s.channels.values()}
    for r in (1, 2, 3, 4):
        assert kinds[f"/robot{r}/truth/pose"] == "geometry_msgs/msg/PoseStamped"
        assert kinds[f"/robot{r}/formation/command"] == "geometry_msgs/msg/TwistStamped"
        assert kinds[f"/robot{r}/odom"] == "nav_msgs/msg/Odometry"
        assert kinds[f"/robot{r}/formation/state"] == "formation_msgs/msg/SafetyState"
        assert kinds[f"/robot{r}/formation/detection"] == "formation_msgs/msg/Detection"
    for r in (2, 3, 4):
        assert kinds[f"/robot{r}/formation/error"] == "formation_msgs/msg/FormationError"
        assert kinds[f"/robot{r}/formation/leader_pose"] == "geometry_msgs/msg/PoseStamped"
    assert kinds["/robot1/formation/velocity"] == "geometry_msgs/msg/TwistStamped"
    assert kinds["/tf"] == kinds["/tf_static"] == "tf2_msgs/msg/TFMessage"
    assert kinds["/scene"] == "foxglove_msgs/msg/SceneUpdate"
    qos = {c.topic: yaml.safe_load(c.metadata["offered_qos_profiles"])[0] for c in s.channels.values()}
    assert qos["/tf_static"]["durability"] == 1 and qos["/tf"]["durability"] == 2   # transient-local, volatile


def test_out_dir_is_a_rosbag2_bag_that_rosbags_reads(run):
    from rosbags.rosbag2 import Reader

    want = {t: len(v) for t, v in run["msgs"].items()}
    with Reader(run["out"]) as bag:      # metadata.yaml + run.mcap, read by rosbags' own MCAP reader
        assert bag.message_count == sum(want.values())
        assert {c.topic: c.msgcount for c in bag.connections} == want
        kinds = {c.topic: c.msgtype for c in bag.connections}
        last = {}
        for conn, t, raw in bag.messages():
            last[conn.topic] = (t, types.deserialize(raw, conn.msgtype))
    assert kinds["/robot2/formation/error"] == "formation_msgs/msg/FormationError"
    t, e = last["/robot2/formation/error"]
    assert t == round(run["csv"]["t_s"][-1] * 1e9)
    assert e.e_l == pytest.approx(run["csv"]["f2_e_l_m"][-1], rel=2e-5, abs=1e-6)


def test_counts_match_the_run(run):
    T = len(run["csv"]["t_s"])
    assert T == round(DURATION_S / 0.1)
    n = {t: len(v) for t, v in run["msgs"].items()}
    for r in (1, 2, 3, 4):
        assert n[f"/robot{r}/truth/pose"] == n[f"/robot{r}/formation/command"] == n[f"/robot{r}/odom"] == T
    for r in (2, 3, 4):
        assert n[f"/robot{r}/formation/error"] == T
        modes = [STATUS_MODE[int(s)] for s in run["csv"][f"f{r}_status"]]
        assert n[f"/robot{r}/formation/state"] == len(state_changes(run["csv"]["t_s"], modes))
    assert n["/tf"] == T and n["/tf_static"] == 1
    assert n["/scene"] == len(range(0, T, 10)) + (0 if (T - 1) % 10 == 0 else 1)
    sent = sum(v for t, v in n.items() if t.endswith("/formation/velocity"))
    assert sent == run["metrics"]["team"]["messages_sent"]


def test_truth_commands_errors_and_tf_equal_the_csv(run):
    c = run["csv"]
    for k in (0, 37, len(c["t_s"]) - 1):
        t_ns = round(c["t_s"][k] * 1e9)
        for r in (1, 2, 3, 4):
            stamp, p = decoded(run, f"/robot{r}/truth/pose")[k]
            assert stamp == t_ns and p.header.frame_id == "world"
            got = [p.pose.position.x, p.pose.position.y]
            np.testing.assert_allclose(got, [c[f"r{r}_x_m"][k], c[f"r{r}_y_m"][k]], rtol=2e-5, atol=1e-6)
            assert abs(np.angle(np.exp(1j * (yaw(p.pose.orientation) - c[f"r{r}_theta_rad"][k])))) < 1e-5
            _, cmd = decoded(run, f"/robot{r}/formation/command")[k]
            np.testing.assert_allclose([cmd.twist.linear.x, cmd.twist.angular.z],
                                       [c[f"r{r}_cmd_v_m_s"][k], c[f"r{r}_cmd_omega_rad_s"][k]], rtol=2e-5, atol=1e-6)
        for r in (2, 3, 4):
            _, e = decoded(run, f"/robot{r}/formation/error")[k]
            np.testing.assert_allclose([e.l_desired, e.phi_desired, e.l, e.phi, e.e_l, e.e_phi],
                                       [c[f"f{r}_{x}"][k] for x in ("l_d_m", "phi_d_rad", "l_m", "phi_rad",
                                                                    "e_l_m", "e_phi_rad")], rtol=2e-5, atol=1e-6)
            assert e.leader == f"robot{int(c[f'f{r}_leader'][k])}"
        _, tf = decoded(run, "/tf")[k]
        assert [x.child_frame_id for x in tf.transforms] == [f"robot{r}/base_link" for r in (1, 2, 3, 4)]
        np.testing.assert_allclose([x.transform.translation.x for x in tf.transforms],
                                   [c[f"r{r}_x_m"][k] for r in (1, 2, 3, 4)], rtol=2e-5, atol=1e-6)


def test_odometry_is_the_truth_from_the_start_pose(run):
    c = run["csv"]
    k = len(c["t_s"]) - 1
    _, o = decoded(run, "/robot3/odom")[k]
    assert (o.header.frame_id, o.child_frame_id) == ("robot3/odom", "robot3/base_link")
    x0, y0, th0 = c["r3_x_m"][0], c["r3_y_m"][0], c["r3_theta_rad"][0]
    dx, dy = c["r3_x_m"][k] - x0, c["r3_y_m"][k] - y0
    want = [np.cos(th0) * dx + np.sin(th0) * dy, -np.sin(th0) * dx + np.cos(th0) * dy]
    np.testing.assert_allclose([o.pose.pose.position.x, o.pose.pose.position.y], want, atol=2e-5)
    assert o.twist.twist.linear.x == pytest.approx(c["r3_v_m_s"][k], rel=2e-5, abs=1e-6)


def test_sent_velocities_are_the_commands_of_their_tick(run):
    c = run["csv"]
    t_index = {round(t * 1e9): k for k, t in enumerate(c["t_s"])}
    for stamp, m in decoded(run, "/robot2/formation/velocity"):
        k = t_index[stamp]
        assert m.twist.linear.x == pytest.approx(c["r2_cmd_v_m_s"][k], rel=2e-5, abs=1e-6)
        assert m.header.frame_id == "robot2/base_link"


def test_detections_see_the_other_robots_where_they_are(run):
    c = run["csv"]
    t_index = {round(t * 1e9): k for k, t in enumerate(c["t_s"])}
    dets = decoded(run, "/robot2/formation/detection")
    assert dets and all(m.header.frame_id == "robot2/camera_0" for _, m in dets)
    for stamp, m in dets[::25]:
        k = t_index[stamp]
        true_d = np.hypot(c[f"r{m.id}_x_m"][k] - c["r2_x_m"][k], c[f"r{m.id}_y_m"][k] - c["r2_y_m"][k])
        assert m.id in (1, 3, 4) and abs(m.distance - true_d) < 0.15 * true_d   # sensor noise


def test_scene_has_robots_ids_slots_and_trails(run):
    _, first = decoded(run, "/scene")[0]
    ents = {e.id: e for e in first.entities}
    assert first.deletions[0].type == 1                       # ALL: a fresh scene
    for r in (1, 2, 3, 4):
        e = ents[f"robot{r}"]
        assert e.frame_id == f"robot{r}/base_link" and e.frame_locked
        assert e.cylinders[0].size.x == pytest.approx(2 * ROBOT_RADIUS_M)
        assert e.texts[0].text == f"R{r}"
    slot = ents["slot/robot2"]
    assert slot.frame_id == "robot1/base_link"
    l_d, phi_d = run["csv"]["f2_l_d_m"][0], run["csv"]["f2_phi_d_rad"][0]
    np.testing.assert_allclose([slot.cylinders[0].pose.position.x, slot.cylinders[0].pose.position.y],
                               [l_d * np.cos(phi_d), l_d * np.sin(phi_d)], atol=1e-5)
    _, second = decoded(run, "/scene")[1]
    trail = {e.id: e for e in second.entities}["trail/robot1/1"]
    assert trail.frame_id == "world" and len(trail.lines[0].points) == 11   # ticks 0..10
    assert trail.lines[0].points[10].x == pytest.approx(run["csv"]["r1_x_m"][10], rel=2e-5, abs=1e-6)


def test_missing_extra_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "mcap" else real(name, *a))
    assert main(["simulate", "exp1", "--out", str(tmp_path), "--no-plots", "--mcap"]) == 2
    err = capsys.readouterr().err
    assert "pip install formation[record]" in err and "mcap" in err and "Traceback" not in err
    assert not (tmp_path / "metrics.json").exists()           # refused before the run


def test_shipped_foxglove_layout_reads_channels_the_run_has(run, tmp_path):
    from formation.record import layout

    shipped = json.loads(layout.SHIPPED.read_text())
    assert layout.SHIPPED.read_text() == layout.layout_text(layout.SHIPPED_NAMESPACES)   # regenerated, not edited
    assert layout.topics_used(shipped) <= set(run["msgs"])
    three_d = shipped["configById"]["3D!formation"]
    assert three_d["topics"]["/scene"]["visible"] and three_d["followTf"] == "world"
    assert [p["value"] for p in shipped["configById"]["Plot!e_l"]["paths"]] == \
        [f"/robot{r}/formation/error.e_l" for r in (2, 3, 4)]
    assert main(["log", "layout", "--ns", "robot1,robot7", "--out", str(tmp_path / "l.json")]) == 0
    two = json.loads((tmp_path / "l.json").read_text())
    assert layout.topics_used(two) == {"/scene", "/robot7/formation/leader_pose",
                                       "/robot7/formation/error", "/robot1/formation/command",
                                       "/robot7/formation/command", "/robot1/formation/state",
                                       "/robot7/formation/state"}


def test_state_is_published_on_change_and_every_second():
    t = np.arange(30) * 0.1
    modes = ["ok"] * 12 + ["leader_lost"] * 3 + ["ok"] * 15
    assert state_changes(t, modes).tolist() == [0, 10, 12, 15, 25]
