"""Scenario files: every built-in loads; every mistake gives one line naming the file,
the key and the problem."""

import math
import textwrap

import numpy as np
import pytest
import yaml

from formation.errors import UserError
from formation.sim import scenario as scn

GOOD = """\
name: t
duration_s: 10
leader:
  id: 1
  path:
    - {type: line, speed_m_s: 0.3, duration_s: 10}
formation:
  - {follower: 2, leader: 1, l_m: 0.8, phi_deg: 150}
initial:
  poses:
    - {id: 2, x_m: -1.0, y_m: 0.5}
"""


def test_every_builtin_loads():
    names = scn.builtin_names()
    for required in ("exp1", "exp2", "exp3", "diamond", "turns", "sine", "stop_and_go", "large_team", "switching"):
        assert required in names
    for n in names:
        sc = scn.load(n)
        assert sc.duration > 0 and sc.follower_ids
        assert sc.leader_path.duration > 0


def test_table_1_parameters():
    for name, phis, omega in (("exp1", [150], 0.0), ("exp2", [150], 10.0), ("exp3", [150, 220], 0.0)):
        sc = scn.load(name)
        assert [round(math.degrees(e.phi)) for e in sc.edges] == phis
        assert all(e.l == 0.8 for e in sc.edges)
        assert sc.leader_path.twist_at(5.0) == pytest.approx((0.3, math.radians(omega)))


def test_shapes_are_trees_rooted_at_the_leader():
    for shape, n in (("diamond", 4), ("triangle", 3), ("column", 6), ("line", 7), ("wedge", 6), ("grid", 30)):
        ids = list(range(1, n + 1))
        edges = scn.shape_edges(shape, ids, 1.0)
        scn._check_tree(edges, 1, set(ids), "f", "k")
        assert len(edges) == n - 1


def test_leader_path_segments():
    data = yaml.safe_load(GOOD)
    data["leader"]["path"] = [{"type": "arc", "speed_m_s": 0.2, "radius_m": -2.0, "angle_deg": 90},
                              {"type": "stop", "duration_s": 2},
                              {"type": "line", "speed_m_s": 0.4, "distance_m": 2.0},
                              {"type": "circle", "speed_m_s": 0.3, "radius_m": 1.5, "turns": 1},
                              {"type": "sine", "speed_m_s": 0.3, "omega_amp_deg_s": 20, "period_s": 4, "duration_s": 4}]
    p = scn.parse(data, "t.yaml").leader_path
    arc = math.pi / 2 * 2.0 / 0.2
    assert p.twist_at(1.0) == pytest.approx((0.2, -0.1))
    assert p.twist_at(arc + 1.0) == (0.0, 0.0)
    assert p.twist_at(arc + 2.5) == pytest.approx((0.4, 0.0))
    t_circle = arc + 2 + 5 + 1
    assert p.twist_at(t_circle) == pytest.approx((0.3, 0.2))
    t_sine = arc + 7 + 2 * math.pi * 1.5 / 0.3 + 1.0
    assert p.twist_at(t_sine) == pytest.approx((0.3, math.radians(20)))
    assert p.twist_at(1e6) == (0.0, 0.0)


def test_random_starts_are_seeded_and_separated():
    sc = scn.load("diamond")
    a = scn.initial_poses(sc, np.random.default_rng(1))
    b = scn.initial_poses(sc, np.random.default_rng(1))
    c = scn.initial_poses(sc, np.random.default_rng(2))
    assert a == b and a != c
    xy = np.array([p[:2] for p in a.values()])
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(len(xy)) * 10
    assert d.min() >= 0.8


BAD = [
    ("duration_s: -1", "t.yaml: duration_s: must be > 0"),
    ("duration_s: abc", "t.yaml: duration_s: expected a number, got 'abc'"),
    ("duraton_s: 10", "unknown key 'duraton_s' in t.yaml: top level; did you mean 'duration_s'?"),
    ("formation: [{follower: 2, leader: 1, l_m: 0.8, phi_deg: xx}]", "t.yaml: formation[0].phi_deg: expected a number, got 'xx'"),
    ("formation: [{follower: 2, leader: 1, phi_deg: 150}]", "t.yaml: formation[0].l_m: missing (required)"),
    ("formation: [{follower: 2, leader: 3, l_m: 0.8, phi_deg: 150}]", "robot 2 is not connected to the leader 1"),
    ("formation: [{follower: 2, leader: 2, l_m: 0.8, phi_deg: 150}]", "formation[0].leader: a robot cannot follow itself"),
    ("formation: {shape: hexagon}", "t.yaml: formation.shape: expected one of"),
    ("formation: {shape: diamond, ids: [1, 2, 3]}", "formation.ids: a diamond needs exactly 4 robots"),
    ("leader: {id: 1, path: [{type: zigzag}]}", "t.yaml: leader.path[0].type: expected one of"),
    ("leader: {id: 1, path: [{type: line, speed_m_s: 0.9, duration_s: 5}]}", "leader.path[0].speed_m_s: 0.9 is above limits.v_max_m_s"),
    ("leader: {id: 1, path: [{type: arc, speed_m_s: 0.3, radius_m: 0, angle_deg: 90}]}", "leader.path[0].radius_m: must not be 0"),
    ("leader: {id: 1, path: []}", "t.yaml: leader.path: the path has no segments"),
    ("limits: {v_max_m_s: 0}", "t.yaml: limits.v_max_m_s: must be > 0"),
    ("sensor: {dropout_prob: 2}", "t.yaml: sensor.dropout_prob: must be <= 1"),
    ("sensor: {occlusion: maybe}", "t.yaml: sensor.occlusion: expected true or false, got 'maybe'"),
    ("comms: {mode: carrier_pigeon}", "t.yaml: comms.mode: expected one of on_change, periodic"),
    ("controller: pid", "t.yaml: controller: unknown controller 'pid'"),
    ("controller: 'paper:m=x'", "t.yaml: controller: 'paper:m=x': m must be a int"),
    ("switches: [{time_s: 50, formation: {shape: column}}]", "t.yaml: switches[0].time_s: is not before duration_s"),
    ("switches: [{time_s: 5, formation: [{follower: 3, leader: 1, l_m: 1, phi_deg: 180}]}]", "switches[0].formation: must use the same robots"),
    ("initial: {poses: [{id: 9, x_m: 0, y_m: 0}]}", "t.yaml: initial.poses[0].id: robot 9 is not in the formation"),
    ("initial: {}", "t.yaml: initial: no start for robot(s) [2]"),
    ("initial: {random: {x_m: [1, -1], y_m: [0, 1]}}", "t.yaml: initial.random.x_m: low 1 is above high -1"),
    ("sensor: [1, 2]", "t.yaml: sensor: expected a mapping, got a list"),
    ("sensor: {model: camera}", "t.yaml: sensor.model: expected one of noise, vision"),
    ("sensor: {model: vision, sigma_bearing_deg: 0.1}", "t.yaml: sensor.sigma_bearing_deg: belongs to the noise model"),
    ("sensor: {model: vision, cameras: [{yaw_deg: 0, fov_deg: 90}]}", "t.yaml: sensor.cameras[0].fov_deg: the field of view comes from"),
    ("sensor: {model: vision, cameras: [{yaw: 0}]}", "unknown key 'yaw' in t.yaml: sensor.cameras[0]; did you mean 'yaw_deg'?"),
    ("sensor: {model: vision, supersample: 0}", "t.yaml: sensor.supersample: must be >= 1"),
    ("sensor: {model: vision, min_azimuth_margin: 2}", "t.yaml: sensor.min_azimuth_margin: must be <= 1"),
]


@pytest.mark.parametrize("patch,message", BAD, ids=[b[1][:40] for b in BAD])
def test_bad_scenarios_name_file_key_and_problem(tmp_path, patch, message):
    data = yaml.safe_load(GOOD)
    data.update(yaml.safe_load(patch))
    f = tmp_path / "t.yaml"
    f.write_text(yaml.safe_dump(data))
    with pytest.raises(UserError) as e:
        scn.load(str(f))
    text = str(e.value).replace(str(tmp_path) + "/", "")
    assert message in text
    assert "\n" not in text


def test_bad_yaml_syntax_and_missing_files(tmp_path):
    f = tmp_path / "broken.yaml"
    f.write_text(textwrap.dedent("""\
        name: x
        leader: {id: 1
        """))
    with pytest.raises(UserError, match=r"broken.yaml: line \d+, column \d+: invalid YAML"):
        scn.load(str(f))
    with pytest.raises(UserError, match="no such file"):
        scn.load(str(tmp_path / "nope.yaml"))
    with pytest.raises(UserError, match="no such built-in scenario"):
        scn.load("exp9")
    (tmp_path / "empty.yaml").write_text("")
    with pytest.raises(UserError, match="empty.yaml: the file is empty"):
        scn.load(str(tmp_path / "empty.yaml"))


# --- Hostile scenario files (issue 22, items 8 and 10): one line naming the file and key,
# never a traceback, a hang or an allocation that cannot succeed.

def _load_text(tmp_path, text, name="t.yaml"):
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(UserError) as e:
        scn.load(str(f))
    msg = str(e.value).replace(str(tmp_path) + "/", "")
    assert "\n" not in msg
    return msg


def _patched(patch):
    data = yaml.safe_load(GOOD)
    data.update(yaml.safe_load(patch))
    return yaml.safe_dump(data)


def test_a_key_given_twice_is_refused(tmp_path):
    msg = _load_text(tmp_path, GOOD + "limits: {v_max_m_s: 0.5, v_max_m_s: 9.0}\n")
    assert "t.yaml: line 12, column 26: invalid YAML: key 'v_max_m_s' given twice (first on line 12)" in msg
    msg = _load_text(tmp_path, GOOD.replace("name: t\n", "name: t\nname: u\n"))
    assert "key 'name' given twice (first on line 1)" in msg


def test_merge_keys_may_override(tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text(GOOD.replace("formation:\n  - {follower: 2, leader: 1, l_m: 0.8, phi_deg: 150}",
                              "slot: &s {leader: 1, l_m: 0.8, phi_deg: 150}\n"
                              "formation:\n  - {<<: *s, follower: 2, l_m: 0.9}").replace("name: t\n", ""))
    with pytest.raises(UserError, match="unknown key 'slot' in .*m.yaml: top level"):  # parsed fine, then the key is unknown
        scn.load(str(f))


@pytest.mark.parametrize("nesting", ["[" * 100_000 + "]" * 100_000, "{a: " * 20_000 + "1" + "}" * 20_000,
                                     "\n" + "- " * 20_000 + "1"])
def test_deep_nesting_is_one_line_not_a_recursion_error(tmp_path, nesting):
    assert "t.yaml: nested too deeply" in _load_text(tmp_path, GOOD + "description: " + nesting + "\n")


@pytest.mark.parametrize("patch, message", [
    ("leader: {id: 1000000000000000000000000000000, path: [{type: line, speed_m_s: 0.3, duration_s: 10}]}",
     "leader.id: must be <= 2147483647, got 1e+30"),
    ("formation: [{follower: 2147483648, leader: 1, l_m: 0.8, phi_deg: 150}]",
     "formation[0].follower: must be <= 2147483647, got 2147483648"),
    ("formation: {shape: column, ids: [1, 100000000000000000000]}",
     "formation.ids: expected a list of robot IDs, integers 0..2147483647"),
    ("formation: {shape: grid, n: 1000000}", "formation.n: must be <= 10000, got 1000000"),
    ("{formation: [{follower: 300, leader: 1, l_m: 0.8, phi_deg: 150}], initial: {in_formation: {}},"
     " sensor: {model: vision}}", "sensor.model: robot 300: with model: vision every robot ID is a mark ID, 0..255"),
    ("seed: 1.0e+30", "seed: 1e+30 is out of range"),
    ("formation: [{follower: 2, leader: 1, l_m: 1.0e+300, phi_deg: 150}]", "formation[0].l_m: 1e+300 is out of range"),
    ("initial: {poses: [{id: 2, x_m: -1.0e+200, y_m: 0.5}]}", "initial.poses[0].x_m: -1e+200 is out of range (at most 1e+09 in size)"),
    ("output: {gif_max_frames: 100000000}", "output.gif_max_frames: must be <= 1000, got 100000000"),
])
def test_huge_numbers_are_refused_by_key(tmp_path, patch, message):
    assert message in _load_text(tmp_path, _patched(patch))


def test_a_run_that_cannot_fit_in_memory_is_refused_before_allocating(tmp_path):
    msg = _load_text(tmp_path, _patched("duration_s: 1.0e+9"))
    assert "t.yaml: duration_s: 1e+09 s is 1e+10 control periods of 2 robots: about" in msg
    assert "GiB available; shorten the run" in msg


def test_files_that_are_not_regular_are_refused_at_once(tmp_path):
    import os
    import threading
    fifo = tmp_path / "s.yaml"
    os.mkfifo(fifo)
    for path, kind in [("/dev/zero", "a device"), (str(fifo), "a FIFO"), (str(tmp_path), "a directory")]:
        result = {}
        t = threading.Thread(target=lambda p=path: result.update(e=_err(p)), daemon=True)
        t.start()
        t.join(timeout=10)
        assert not t.is_alive(), f"{path}: load hangs"
        assert result["e"] == f"{path}: is {kind}, not a regular file"
    big = tmp_path / "big.yaml"
    big.write_text(GOOD + "#" * (1 << 20))
    assert _err(str(big)).endswith("big.yaml: larger than 1048576 bytes (the limit for this file)")


def _err(path):
    try:
        scn.load(path)
    except UserError as exc:
        return str(exc)
    return "(no error)"



# --- Unknown keys (issue 26, section 5): the typo is named with the near key, and every
# "known here" list is the section's whole SCHEMA, not only the keys read so far.

@pytest.mark.parametrize("patch, message", [
    ("leader: {id: 1, path: [{type: line, speed_ms: 0.3, duration_s: 10}]}",
     "unknown key 'speed_ms' in t.yaml: leader.path[0]; did you mean 'speed_m_s'?"),
    ("sensor: {fov_dg: 90}", "unknown key 'fov_dg' in t.yaml: sensor; did you mean 'fov_deg'?"),
    ("sensor: {cameras: [{yaw_deg: 0, fovdeg: 90}]}",
     "unknown key 'fovdeg' in t.yaml: sensor.cameras[0]; did you mean 'fov_deg'?"),
    ("switches: [{time_s: 5, formation: {shape: column, spacing: 1}}]",
     "unknown key 'spacing' in t.yaml: switches[0].formation; did you mean 'spacing_m'?"),
    ("comms: {zzz: 1}", "unknown key 'zzz' in t.yaml: comms (known here: mode, threshold_v_m_s"),
])
def test_unknown_keys_suggest_the_near_key(tmp_path, patch, message):
    assert message in _load_text(tmp_path, _patched(patch))


def test_known_here_lists_every_key_of_the_section(tmp_path):
    msg = _load_text(tmp_path, _patched("sensor: {sigma_bearing_deg: 0.1, bogus: 1}"))
    known = msg.split("(known here: ")[1].rstrip(")").split(", ")
    assert "cameras" in known and "fov_deg" in known   # omitted before: they were not read yet
    assert known == list(scn.SCHEMA["sensor"])


def test_a_known_key_that_does_not_apply_is_named():
    data = yaml.safe_load(GOOD)
    data["leader"]["path"][0]["radius_m"] = 2.0   # a line has no radius
    with pytest.raises(UserError, match=r"t.yaml: leader.path\[0\].radius_m: does not apply here"):
        scn.parse(data, "t.yaml")


def test_every_schema_key_is_documented():
    from pathlib import Path  # noqa: PLC0415

    doc = (Path(__file__).resolve().parents[2] / "docs" / "simulator.md").read_text()
    import re  # noqa: PLC0415

    missing = [f"{sec}: {k}" for sec, keys in scn.SCHEMA.items() for k in keys
               if not re.search(rf"(?<![\w.]){k}(?!\w)", doc)]
    assert not missing
