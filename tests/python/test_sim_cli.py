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


# --- Mistakes found before the run, as one line and exit 2 (issue 22, item 10).

SMALL = """\
duration_s: {duration}
leader: {{id: 1, path: [{{type: line, speed_m_s: 0.3, duration_s: 5}}]}}
formation: [{{follower: 2, leader: 1, l_m: 0.8, phi_deg: 150}}]
initial: {{in_formation: {{}}}}
"""


def _one_line_error(r):
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("formation: error: "), r.stderr[-2000:]
    return lines[0]


def test_an_unwritable_out_is_found_before_the_run(tmp_path):
    (tmp_path / "s.yaml").write_text(SMALL.format(duration=5))
    (tmp_path / "file").write_text("")
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "metrics.json").mkdir()  # where the run would write a file
    for out, needle in [("/proc/self", "/proc/self: cannot write in the output directory"),
                        ("/proc/self/new", "cannot create the output directory"),
                        (str(tmp_path / "file"), "cannot create the output directory"),
                        (str(tmp_path / "busy"), "metrics.json: exists and is not a file")]:
        r = run("simulate", str(tmp_path / "s.yaml"), "--out", out)
        assert needle in _one_line_error(r)
        assert "formed" not in r.stdout  # refused before simulating, not after
    r = run("compare", str(tmp_path / "s.yaml"), "--out", "/proc/self")
    assert "/proc/self: cannot write" in _one_line_error(r)


def test_a_run_too_long_is_refused_and_a_long_one_announced(tmp_path):
    # A rendered camera costs about 0.13 s a period: 10^6 periods would take a day and a half.
    (tmp_path / "s.yaml").write_text(SMALL.format(duration=1e5) + "sensor: {model: vision}\n")
    line = _one_line_error(run("simulate", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "o")))
    assert ("duration_s: 100000 s simulated (1e+06 periods) with 2 robots, rendered cameras would take "
            "about 36.6 h here (the limit is 24.0 h)") in line
    # Records beyond the memory available: refused before numpy is asked for them.
    (tmp_path / "big.yaml").write_text(SMALL.format(duration=1e9))
    line = _one_line_error(run("simulate", str(tmp_path / "big.yaml"), "--out", str(tmp_path / "o")))
    assert "duration_s: 1e+09 s is 1e+10 control periods of 2 robots: about" in line
    assert "GiB available; shorten the run" in line
    # duration_s: 1e6 (hours of noise-model simulation) goes ahead, saying first how long.
    import io
    import yaml
    from formation.sim import limits, scenario
    sc = scenario.parse(yaml.safe_load(SMALL.format(duration=1e6)), "s.yaml")
    note = io.StringIO()
    assert 3600 < limits.check_time(sc, [None], out=note) < 24 * 3600
    assert note.getvalue() == ("formation: note: 1e+06 s simulated (1e+07 periods) with 2 robots: "
                               "expect about 4.4 h\n")


def test_hostile_scenarios_are_one_line_errors(tmp_path):
    import os
    os.mkfifo(tmp_path / "fifo.yaml")
    (tmp_path / "deep.yaml").write_text("duration_s: " + "[" * 100_000 + "]" * 100_000 + "\n")
    (tmp_path / "id.yaml").write_text(SMALL.format(duration=5).replace("id: 1,", "id: 1000000000000000000000000000000,"))
    (tmp_path / "dup.yaml").write_text(SMALL.format(duration=5) + "duration_s: 6\n")
    (tmp_path / "grid.yaml").write_text(SMALL.format(duration=5).replace(
        "[{follower: 2, leader: 1, l_m: 0.8, phi_deg: 150}]", "{shape: grid, n: 1000000}"))
    for name, needle in [("fifo.yaml", "is a FIFO, not a regular file"), ("deep.yaml", "nested too deeply"),
                         ("id.yaml", "leader.id: must be <= 2147483647, got 1e+30"),
                         ("dup.yaml", "key 'duration_s' given twice (first on line 1)"),
                         ("grid.yaml", "formation.n: must be <= 10000, got 1000000")]:
        r = run("simulate", str(tmp_path / name), "--out", str(tmp_path / "o"))
        assert needle in _one_line_error(r), name
    assert "/dev/zero: is a device" in _one_line_error(run("simulate", "/dev/zero", "--out", str(tmp_path / "o")))


def test_seed_and_controller_parameters_out_of_range_are_one_line_errors(tmp_path):
    for args, needle in [(["--seed", "-1"], "--seed -1: must be >= 0"),
                         (["--controller", "dwa:samples_v=1000000"], "samples_v and samples_omega must be in 2..201"),
                         (["--controller", "dwa:horizon_s=1e9"], "horizon_s must be in (0, 60]")]:
        r = run("simulate", "exp1", "--out", str(tmp_path), "--no-plots", *args)
        assert needle in _one_line_error(r), args


def test_outlines_are_capped_on_a_long_run(tmp_path):
    # 2000 periods at outline_every_s 0.1: 2000 outlines of each robot asked for, 200 drawn.
    (tmp_path / "s.yaml").write_text(SMALL.format(duration=200) + "output: {gif: false, outline_every_s: 0.1}\n")
    import matplotlib
    matplotlib.use("Agg")
    from formation import plot
    from formation.sim import scenario
    from formation.sim.run import simulate
    res = simulate(scenario.load(str(tmp_path / "s.yaml")), progress=False)
    drawn = []
    real = plot._draw_robot
    plot._draw_robot = lambda *a, **k: (drawn.append(1), real(*a, **k))
    try:
        plot.overview(res, tmp_path / "o.png")
    finally:
        plot._draw_robot = real
    assert 2 * 190 <= len(drawn) <= 2 * 210, len(drawn)  # two robots, and the initial-pose panel
