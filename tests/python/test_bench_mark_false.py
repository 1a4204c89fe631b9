"""bench/bench_mark_false.py --cache-dir stores the frames it renders, and --from-cache
scores them again to the same result (times aside), so a detector change can be scored
on 10,000 frames without rendering them; bad cache arguments are clear errors."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("formation_cpp")
ROOT = Path(__file__).resolve().parents[2]
BENCH = str(ROOT / "bench" / "bench_mark_false.py")


def run(*args):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([p for p in (env.get("PYTHONPATH"), str(ROOT / "python")) if p])
    return subprocess.run([sys.executable, BENCH, *args], capture_output=True, text=True, env=env, timeout=600)


def summary(stdout):
    s = json.loads(stdout.strip().splitlines()[-1])
    for k in ("ms_mean", "ms_p95"):
        s.pop(k)
    return s


def test_cached_frames_score_as_rendered(tmp_path):
    cache = tmp_path / "cache"
    a = run("--frames", "14", "--seed", "5", "--cache-dir", str(cache))
    assert a.returncode == 0, a.stderr
    assert sorted(p.name for p in cache.iterdir()) == ["frames_0000.pkl", "meta.json"]
    b = run("--frames", "14", "--from-cache", str(cache))
    assert b.returncode == 0, b.stderr
    sa, sb = summary(a.stdout), summary(b.stdout)
    assert sa == sb and sa["frames"] == 14 and sa["eligible"] > 0
    c = run("--frames", "6", "--from-cache", str(cache))  # fewer frames than stored
    assert c.returncode == 0, c.stderr
    assert summary(c.stdout)["frames"] == 6


def test_bad_cache_arguments_are_clear_errors(tmp_path):
    r = run("--frames", "2", "--from-cache", str(tmp_path / "nowhere"))
    assert r.returncode != 0 and "nowhere" in r.stderr and "no frames_*.pkl" in r.stderr
    r = run("--frames", "2", "--from-cache", str(tmp_path), "--cache-dir", str(tmp_path))
    assert r.returncode != 0 and "exclude each other" in r.stderr
    cache = tmp_path / "c"
    assert run("--frames", "2", "--seed", "1", "--cache-dir", str(cache)).returncode == 0
    r = run("--frames", "2", "--from-cache", str(cache), "--design", "zigzag")
    assert r.returncode != 0 and "'coded'" in r.stderr and "Traceback" not in r.stderr
