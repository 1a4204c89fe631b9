"""The numbered core examples and `formation demo` run headless and do what they say."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _run(args, **kw):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env,
                          timeout=120, **kw)


@pytest.mark.parametrize("name", ["01_predict.py", "02_follow_leader.py"])
def test_core_examples_run(name):
    r = _run([str(ROOT / "examples" / name)])
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip()


def test_follow_leader_example_error_shrinks():
    r = _run([str(ROOT / "examples" / "02_follow_leader.py"), "--seconds", "20"])
    rows = [l.split() for l in r.stdout.splitlines()[1:]]
    first, last = abs(float(rows[0][1])), abs(float(rows[-1][1]))
    assert first > 500 and last < 2.0  # mm: from ~1 m off to the slot


def test_demo_command_prints_shrinking_error_and_plots(tmp_path):
    r = _run(["-m", "formation", "demo", "--seconds", "20", "--out", str(tmp_path)])
    assert r.returncode == 0, r.stderr
    lines = [l.split() for l in r.stdout.splitlines()[2:]]
    assert abs(float(lines[0][1])) > 500 and abs(float(lines[-1][1])) < 2.0
    assert (tmp_path / "demo_errors.png").stat().st_size > 10_000


def test_demo_bad_argument_is_one_clear_line():
    r = _run(["-m", "formation", "demo", "--horizon", "0"])
    assert r.returncode == 2
    assert "--horizon" in r.stderr and "Traceback" not in r.stderr


def test_column_example_plans_hold_the_column():
    r = _run([str(ROOT / "examples" / "08_column_with_plans.py"), "--robots", "5", "--seconds", "30"])
    assert r.returncode == 0, r.stderr
    rows = {l[:24].strip(): [float(x) for x in l[24:].split()] for l in r.stdout.splitlines()[1:]}
    before, after = rows["velocity only"], rows["plans + heading term"]
    assert len(before) == len(after) == 5
    assert max(after[1:]) < 20.0 and all(a < b for a, b in zip(after, before))
