"""examples/07_mark_detect.py runs headless and reads both robots correctly."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("formation_cpp")
ROOT = Path(__file__).resolve().parents[2]


def test_mark_example(tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([p for p in (env.get("PYTHONPATH"), str(ROOT / "python")) if p])
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "07_mark_detect.py"), str(tmp_path)],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "id 7:" in r.stdout and "id 42:" in r.stdout
    assert (tmp_path / "mark_7.pdf").exists() and (tmp_path / "scene_annotated.png").exists()


def test_example_docstring_gives_the_quick_start_command():
    """The command in the docstring works after tools/quickstart.sh: the venv's python,
    not a PYTHONPATH into a build directory the quick start never makes."""
    doc = (ROOT / "examples" / "07_mark_detect.py").read_text().split('"""')[1]
    assert "PYTHONPATH" not in doc and "build/" not in doc
    assert ".venv/bin/python examples/07_mark_detect.py" in doc
    assert '.venv"' in (ROOT / "tools" / "quickstart.sh").read_text()   # where the quick start puts it
