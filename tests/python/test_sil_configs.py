"""`formation sil`'s config writer: the scenario's avoidance and tree depth reach the robots.

Each config is written from a scenario and then read back by the real binary's `--check`
(FORMATION_BUILD_DIR), whose resolved config says what the robot will run with.
"""
from __future__ import annotations

import math
import subprocess

import yaml

from formation.sil import configs
from formation.sim import scenario as scn
from robot_helpers import robot_binary, sil_configs

TREE = """name: tree
description: a column of three with a side follower on the second robot
duration_s: 10
leader:
  id: 1
  accel_m_s2: 0.2
  path:
    - {type: line, speed_m_s: 0.3, duration_s: 3}
    - {type: arc, speed_m_s: 0.3, radius_m: -2.0, angle_deg: 45}
    - {type: stop, duration_s: 1}
    - {type: sine, speed_m_s: 0.2, omega_amp_deg_s: 10, period_s: 2, duration_s: 1}
formation:
  - {follower: 2, leader: 1, l_m: 0.9, phi_deg: 180}
  - {follower: 3, leader: 2, l_m: 0.9, phi_deg: 180}
  - {follower: 4, leader: 2, l_m: 0.9, phi_deg: 135}
controller: refined:m=8:weight_l=2
avoidance: {enabled: true, safe_distance_m: 0.7, weight: 40}
initial:
  in_formation: {offset_m: 0.1}
"""


def written(tmp_path, text):
    (tmp_path / "tree.yaml").write_text(text)
    sc = scn.load(str(tmp_path / "tree.yaml"))
    return sc, sil_configs(sc, tmp_path, "one")


def test_generations_below_follow_the_tree(tmp_path):
    sc, _ = written(tmp_path, TREE)
    assert configs.generations_below(sc) == {1: 2, 2: 1, 3: 0, 4: 0}


def test_the_binary_reads_avoidance_and_leads_as_the_scenario_says(tmp_path):
    sc, plans = written(tmp_path, TREE)
    binary = robot_binary()
    for p in plans:
        r = subprocess.run([str(binary), "--config", str(p.config), "--check"], capture_output=True,
                           text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        resolved = yaml.safe_load(r.stdout)
        assert resolved["avoidance"] == {"enabled": True, "safe_distance_m": 0.7, "contact_distance_m": 0.5,
                                         "weight": 40.0, "horizon_s": 1.0}
        assert resolved["controller"]["leads"] == {1: 2, 2: 1, 3: 0, 4: 0}[p.id]
        assert resolved["controller"]["horizon"] == 8
        assert resolved["controller"]["weight_l"] == 2.0
        assert resolved["limits"]["v_max"] == sc.limits.v_max
        if p.id != sc.leader_id:
            continue
        # the leader's path, written in the scenario's vocabulary, is the scenario's motion
        lead = resolved["leader"]
        assert math.isclose(lead["accel_m_s2"], 0.2) and math.isclose(lead["alpha_deg_s2"],
                                                                     math.degrees(sc.leader_alpha))
        script = lead["script"]
        steps = int(round(1.0 / sc.period))
        assert len(script) == 3 + steps
        for entry, seg in zip(script[:3], sc.leader_path.segments[:3]):
            assert math.isclose(entry["v"], seg.v) and math.isclose(entry["duration_s"], seg.duration, rel_tol=1e-8)
            assert math.isclose(entry["omega"], seg.omega, abs_tol=1e-9)
        t0 = sum(seg.duration for seg in sc.leader_path.segments[:3])
        for k, entry in enumerate(script[3:]):
            v, w = sc.leader_path.twist_at(t0 + (k + 0.5) * sc.period)
            assert math.isclose(entry["v"], v) and math.isclose(entry["omega"], w, abs_tol=1e-9)
