"""The CLI end to end, headless, as a user runs it."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("formation_cpp")

ROOT = Path(__file__).resolve().parents[2]


def run(*args, cwd=None):
    env = dict(os.environ, MPLBACKEND="Agg")
    py = str(ROOT / "python")
    env["PYTHONPATH"] = os.pathsep.join([p for p in (env.get("PYTHONPATH"), py) if p])
    return subprocess.run([sys.executable, "-m", "formation", *args], capture_output=True, text=True,
                          env=env, cwd=cwd, timeout=300)


def test_list():
    r = run("simulate", "--list")
    assert r.returncode == 0
    names = [line.split()[0] for line in r.stdout.splitlines()]
    assert {"exp1", "exp2", "exp3", "diamond", "large_team"} <= set(names)


def test_the_main_job_diamond_writes_plots_gif_csv_and_metrics(tmp_path):
    out = tmp_path / "diamond"
    r = run("simulate", "diamond", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""                     # no progress bar when not a terminal
    for f in ("metrics.json", "timeseries.csv", "overview.png", "run.gif", "scenario.yaml"):
        assert (out / f).stat().st_size > 0, f
    assert (out / "run.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    assert (out / "overview.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    m = json.loads((out / "metrics.json").read_text())
    assert m["scenario"] == "diamond" and len(m["followers"]) == 3 and m["seed"] == 1
    assert m["team"]["collisions"] == 0
    rows = list(csv.reader((out / "timeseries.csv").open()))
    assert rows[0][:4] == ["t_s", "r1_x_m", "r1_y_m", "r1_theta_rad"] and "f4_e_phi_rad" in rows[0]
    assert len(rows) == 1 + 720
    assert "formed" in r.stdout and "wrote" in r.stdout


def test_seed_changes_the_random_start(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert run("simulate", "diamond", "--out", str(a), "--seed", "3", "--no-plots").returncode == 0
    assert run("simulate", "diamond", "--out", str(b), "--seed", "4", "--no-plots").returncode == 0
    ra = next(csv.reader((a / "timeseries.csv").open().readlines()[1:2]))
    rb = next(csv.reader((b / "timeseries.csv").open().readlines()[1:2]))
    assert ra != rb and json.loads((a / "metrics.json").read_text())["seed"] == 3


def test_compare_writes_a_table_and_a_plot(tmp_path):
    r = run("compare", "exp1", "--controllers", "paper,paper:m=1,refined,desai,dwa", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    table = (tmp_path / "compare.md").read_text()
    for c in ("| paper |", "| paper:m=1 |", "| refined |", "| desai |", "| dwa |"):
        assert c in table
    assert (tmp_path / "compare.png").stat().st_size > 0
    data = json.loads((tmp_path / "compare.json").read_text())
    assert data["refined"]["team"]["all_settled"]
    assert data["paper:m=1"]["team"]["settle_time_s"] is None   # the one-step method weaves
    assert "| refined |" in r.stdout


def test_a_yaml_file_runs(tmp_path):
    f = tmp_path / "mine.yaml"
    f.write_text("""\
name: mine
duration_s: 8
leader: {id: 7, path: [{type: twist, speed_m_s: 0.2, omega_deg_s: -5, duration_s: 8}]}
formation: {shape: wedge, ids: [7, 8, 9], spacing_m: 0.9}
initial: {in_formation: {offset_m: 0.1}}
sensor: {fov_deg: 180}
comms: {mode: periodic}
controller: 'paper:m=5'
output: {gif: false}
""")
    r = run("simulate", str(f), "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert [x["id"] for x in m["followers"]] == [8, 9] and m["controller"]["horizon"] == 5
    assert not (tmp_path / "o" / "run.gif").exists()
    assert m["team"]["messages_sent"] == 80   # periodic: one per period from the one leader


@pytest.mark.parametrize("args,needle", [
    (["simulate", "BAD", "--out", "o"], "BAD.yaml: formation[0].phi_deg: expected a number, got 'left'"),
    (["simulate", "exp7", "--out", "o"], "exp7: no such built-in scenario"),
    (["simulate", "nope.yaml", "--out", "o"], "nope.yaml: no such file"),
    (["compare", "exp1", "--controllers", "paper,pid", "--out", "o"], "--controllers: unknown controller 'pid'"),
    (["simulate", "exp1"], "--out DIR is required"),
    (["simulate", "BADCTRL", "--out", "o"], "BADCTRL.yaml: controller: controller refined: ControllerConfig.horizon = 0"),
])
def test_bad_input_is_one_line_exit_2_no_traceback(tmp_path, args, needle):
    (tmp_path / "BAD.yaml").write_text("""\
duration_s: 5
leader: {id: 1, path: [{type: line, speed_m_s: 0.3, duration_s: 5}]}
formation: [{follower: 2, leader: 1, l_m: 0.8, phi_deg: left}]
initial: {in_formation: {}}
""")
    (tmp_path / "BADCTRL.yaml").write_text("""\
duration_s: 5
controller: 'refined:m=0'
leader: {id: 1, path: [{type: line, speed_m_s: 0.3, duration_s: 5}]}
formation: [{follower: 2, leader: 1, l_m: 0.8, phi_deg: 150}]
initial: {in_formation: {}}
""")
    args = [str(tmp_path / f"{a}.yaml") if a in ("BAD", "BADCTRL") else a for a in args]
    r = run(*args, cwd=tmp_path)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("formation: error: ")
    assert needle in lines[0]


def test_progress_bar_on_request_only(tmp_path):
    r = run("simulate", "exp1", "--out", str(tmp_path), "--no-plots", "--progress")
    assert r.returncode == 0 and "100%" in r.stderr and "exp1/refined" in r.stderr
    r = run("simulate", "exp1", "--out", str(tmp_path), "--no-plots")
    assert r.returncode == 0 and r.stderr == ""
