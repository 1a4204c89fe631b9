"""Fuzz target: a simulator scenario YAML (formation.sim.scenario.load), the Python
counterpart of the C++ targets in this directory.

Contract: any bytes give a Scenario or a formation.errors.UserError (one line naming the
file, the key and the value); any other exception is a defect. A scenario that loads must
also run: the first few control periods of formation.sim.run.simulate (small teams and the
noise sensor only, so that one input stays fast) must not raise.

    python fuzz/scenario_yaml.py -max_total_time=60 fuzz/corpus/scenario_yaml   # atheris
    python fuzz/scenario_yaml.py FILE...                                        # replay

The replay (no atheris needed) is what tests/python/test_fuzz_corpus.py runs on the corpus.
"""

import dataclasses
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

MAX_INPUT = 64 * 1024  # [B] real scenarios are a few kB
MAX_ROBOTS = 12        # bigger teams are parsed, not run (one input must stay fast)
RUN_PERIODS = 3        # control periods simulated per accepted scenario

_tmp = tempfile.NamedTemporaryFile(prefix="fuzz_scenario_", suffix=".yaml", delete=False)
_tmp.close()


def _modules():
    from formation.errors import UserError
    from formation.sim import run, scenario

    return UserError, run, scenario


def one_input(data: bytes) -> None:
    if len(data) > MAX_INPUT:
        return
    UserError, run, scenario = _modules()
    Path(_tmp.name).write_bytes(data)
    try:
        sc = scenario.load(_tmp.name)
    except UserError:
        return
    if sc.vision is not None or len(sc.robot_ids) > MAX_ROBOTS:
        return
    short = dataclasses.replace(sc, duration=RUN_PERIODS * sc.period)
    try:
        run.simulate(short, progress=False)
    except UserError:
        pass  # a combination only the run checks (named like a parse error)


def main(argv):
    files = [a for a in argv[1:] if not a.startswith("-") and os.path.isfile(a)]
    if files and len(files) == len([a for a in argv[1:] if not a.startswith("-")]):
        for f in files:
            one_input(Path(f).read_bytes())
        print(f"replay: {len(files)} inputs ran")
        return
    import atheris  # noqa: PLC0415  (PyPI; only for fuzzing, not for the replay)

    with atheris.instrument_imports():
        _modules()
    # libFuzzer's -merge runs argv[0] again as a command: tools/fuzz.sh names an executable
    # wrapper that starts this script with the right interpreter.
    argv = [os.environ.get("FUZZ_SCENARIO_EXE", argv[0]), *argv[1:]]
    atheris.Setup(argv, one_input)
    atheris.Fuzz()


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "python"))  # the source tree's formation, when run as a script
    try:
        main(sys.argv)
    finally:
        os.unlink(_tmp.name)
