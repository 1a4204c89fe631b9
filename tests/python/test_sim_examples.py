"""The numbered simulator examples run headless, so they never rot (STYLE.md 12)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("formation_cpp")

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name,args,expect", [
    ("03_simulate_diamond.py", ["OUT"], "wrote"),
    ("04_compare_controllers.py", ["exp1"], "refined"),
    ("05_agent_and_sensor.py", [], "after 6 s by hand"),
    ("06_formation_switching.py", ["OUT"], "formed after each switch"),
])
def test_example_runs(tmp_path, name, args, expect):
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([p for p in (env.get("PYTHONPATH"), str(ROOT / "python")) if p])
    args = [str(tmp_path) if a == "OUT" else a for a in args]
    r = subprocess.run([sys.executable, str(ROOT / "examples" / name), *args], capture_output=True, text=True,
                       env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert expect in r.stdout
    if "OUT" in args or name.startswith(("03", "06")):
        assert (tmp_path / "overview.png").stat().st_size > 0
