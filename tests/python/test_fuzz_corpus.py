"""The scenario fuzz corpus (fuzz/corpus/scenario_yaml), run once through the fuzz target's
own function, as ctest does for the C++ targets (label fuzz): every input either loads and
runs a few periods or gives a UserError; nothing else escapes."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CORPUS = ROOT / "fuzz" / "corpus" / "scenario_yaml"


def _target():
    spec = importlib.util.spec_from_file_location("fuzz_scenario_yaml", ROOT / "fuzz" / "scenario_yaml.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_corpus_is_there():
    assert len(list(CORPUS.iterdir())) >= 4


@pytest.mark.parametrize("path", sorted(CORPUS.iterdir()), ids=lambda p: p.name)
def test_scenario_corpus_input(path):
    _target().one_input(path.read_bytes())
