"""A sweep file (SWEEP.yaml) in, the list of runs it stands for out, every run validated
by the scenario loader before anything runs (docs/simulator.md, "Sweeps").

A run is one scenario (after the grid's overrides) x one controller spec x one seed. Its
id is a hash of those resolved inputs, so the same inputs always get the same id, and a
changed scenario file gets a new one (its old result is never taken for the new run).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from formation.errors import UserError
from formation.sim import scenario as scn
from formation.sim.controllers import parse_spec
from formation.user_yaml import load_yaml, read_user_text

#: Most runs in one sweep: at the built-in scenarios' 1-10 s a run, 100,000 runs are
#: days on a small cluster; more is a typo (seeds: {count: 1e7}).
MAX_RUNS = 100_000
#: Grid keys that have their own axis in the sweep file.
RESERVED_KEYS = {"seed": "seeds", "controller": "controllers", "name": "scenarios"}
#: Bumped when the meaning of a run's inputs changes, so older results are not reused.
RUN_ID_VERSION = 1

#: Every key a sweep file may hold, by section (the scenario loader's SCHEMA idea).
SCHEMA = {"": ("scenarios", "controllers", "grid", "seeds", "duration_s", "outputs"),
          "seeds": ("count", "start"), "outputs": ("plots", "timeseries")}


class Reader(scn.Reader):
    """The scenario loader's reader (typed values, errors naming file and key, unknown
    keys refused with a near match) against the sweep file's own SCHEMA."""

    def __init__(self, data, file: str, path: str = ""):
        self.file, self.path = file, path
        if not isinstance(data, dict):
            self.fail(f"expected a mapping, got {scn._show(data)}")
        self.data, self.used = data, set()
        self.known = SCHEMA.get(path)
        for k in data:
            if self.known is not None and k not in self.known:
                self.unknown(k)

    def sub(self, k, default=scn._MISSING) -> "Reader":
        v = self.raw(k, default)
        return Reader({} if v is None else v, self.file, self.key(k))


_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


@dataclass
class Run:
    """One simulation of a sweep, resolved: everything its result depends on."""

    id: str
    scenario: str          #: the scenario's name (unique in the sweep)
    controller: str        #: controller spec
    seed: int
    grid: dict             #: dotted key -> value of this run
    data: dict             #: the scenario mapping after the overrides (what is simulated)
    file: str              #: where the scenario came from, for messages
    estimate_s: float = 0.0    #: [s] rough wall time (formation.sim.limits)


@dataclass
class SweepSpec:
    file: str
    scenarios: list        #: [(entry as written, loaded Scenario)]
    controllers: list
    grid: dict             #: dotted key -> [values]
    seeds: list | None     #: None: each scenario's own seed
    duration: float | None
    plots: bool = False    #: keep each run's overview.png
    timeseries: bool = False   #: keep each run's timeseries.csv
    source: dict = field(default_factory=dict)


def load(spec_or_path, base_dir=None) -> SweepSpec:
    """A sweep from a YAML path or an already parsed mapping (paths of scenario files in a
    mapping are relative to ``base_dir``, default the working directory)."""
    if isinstance(spec_or_path, dict):
        return parse(spec_or_path, "<sweep>", Path(base_dir or "."))
    path = Path(spec_or_path)
    data = load_yaml(read_user_text(path), str(path))
    if data is None:
        raise UserError(f"{path}: the file is empty")
    return parse(data, str(path), path.parent)


def parse(data, file: str, base: Path) -> SweepSpec:
    top = Reader(data, file)
    scenarios = _scenarios(top, base)
    controllers = _controllers(top)
    grid = _grid(top)
    seeds = _seeds(top)
    duration = top.num("duration_s", None, lo=0, lo_open=True)
    out = top.sub("outputs", {})
    plots = out.boolean("plots", False)
    timeseries = out.boolean("timeseries", False)
    out.done()
    top.done()
    return SweepSpec(file, scenarios, controllers, grid, seeds, duration, plots, timeseries, data)


def _scenarios(top, base: Path) -> list:
    entries = top.items("scenarios")
    if not entries:
        top.fail("give at least one scenario (a built-in name or a YAML file)", "scenarios")
    out, names = [], {}
    for k, e in enumerate(entries):
        if not isinstance(e, str) or not e.strip():
            top.fail(f"expected a built-in name or a file path, got {scn._show(e)}", f"scenarios[{k}]")
        p = Path(e)
        # a path is taken relative to the sweep file; a bare word is a built-in name
        target = str(p if p.is_absolute() else base / p) if p.suffix or p.is_absolute() or (base / p).exists() else e
        try:
            sc = scn.load(target)
        except UserError as exc:
            raise UserError(f"{top.file}: scenarios[{k}]: {exc}") from None
        if e in names.values():
            top.fail(f"{e!r} is listed twice", f"scenarios[{k}]")
        if sc.name in names:
            top.fail(f"{e!r} and {names[sc.name]!r} are both named {sc.name!r} (give each scenario its own name)",
                     f"scenarios[{k}]")
        names[sc.name] = e
        out.append((e, sc))
    return out


def _controllers(top) -> list:
    specs = top.items("controllers")
    if not specs:
        top.fail("give at least one controller spec, e.g. refined or dwa:heading_ref=leader", "controllers")
    for k, s in enumerate(specs):
        if not isinstance(s, str):
            top.fail(f"expected a controller spec, got {scn._show(s)}", f"controllers[{k}]")
        parse_spec(s, f"{top.file}: controllers[{k}]")
    if len(set(specs)) != len(specs):
        dup = next(s for s in specs if specs.count(s) > 1)
        top.fail(f"{dup!r} is listed twice", "controllers")
    return list(specs)


def _grid(top) -> dict:
    if not top.has("grid"):
        top.raw("grid", {})
        return {}
    g = top.raw("grid")
    if not isinstance(g, dict) or not g:
        top.fail("expected a mapping of dotted.scenario.key: [values] (leave grid out to run each "
                 f"scenario as it is), got {'an empty mapping' if g == {} else scn._show(g)}", "grid")
    for key, values in g.items():
        where = f"grid.{key}"
        if not isinstance(key, str) or not key.strip():
            top.fail(f"expected a dotted scenario key, got {key!r}", "grid")
        split_key(key, f"{top.file}: {where}")
        if key in RESERVED_KEYS:
            top.fail(f"set {key} with {RESERVED_KEYS[key]}: in the sweep file, not in the grid", where)
        if not isinstance(values, list) or not values:
            top.fail(f"expected a non-empty list of values, got {'[]' if values == [] else scn._show(values)}",
                     where)
        canon = [json.dumps(v, sort_keys=True) for v in values]
        if len(set(canon)) != len(canon):
            top.fail("a value is listed twice", where)
    return dict(g)


def _seeds(top):
    if not top.has("seeds"):
        top.raw("seeds", None)
        return None
    v = top.raw("seeds")
    if isinstance(v, dict):
        sr = top.sub("seeds")
        count = sr.num("count", integer=True, lo=1, hi=MAX_RUNS)
        start = sr.num("start", 1, integer=True, lo=0)
        sr.done()
        return list(range(start, start + count))
    if not isinstance(v, list) or not v:
        top.fail(f"expected a list of seeds or {{count: N, start: S}}, got {scn._show(v)}", "seeds")
    for k, s in enumerate(v):
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            top.fail(f"expected an integer >= 0, got {scn._show(s)}", f"seeds[{k}]")
    if len(set(v)) != len(v):
        top.fail("a seed is listed twice", "seeds")
    return list(v)


def split_key(key: str, where: str) -> list:
    """'sensor.cameras[0].fov_deg' -> ['sensor', 'cameras', 0, 'fov_deg'] (also 'formation.0.l_m')."""
    tokens, pos = [], 0
    for m in _TOKEN.finditer(key):
        if m.start() != pos and key[pos:m.start()] != ".":
            break
        name, index = m.group(1), m.group(2)
        tokens.append(int(index) if index is not None else (int(name) if name.isdigit() else name))
        pos = m.end()
    if pos != len(key) or not tokens or isinstance(tokens[0], int):
        raise UserError(f"{where}: not a dotted scenario key (e.g. limits.v_max_m_s or formation[0].l_m)")
    return tokens


def apply_override(data: dict, key: str, value, where: str) -> None:
    """Sets ``key`` (dotted) to ``value`` in the scenario mapping ``data``, creating missing
    mappings on the way (``sensor.dropout_prob`` where the file has no ``sensor:``)."""
    tokens = split_key(key, where)
    node = data
    for depth, tok in enumerate(tokens):
        last = depth == len(tokens) - 1
        shown = key if last else _join(tokens[:depth + 1])
        if isinstance(tok, int):
            if not isinstance(node, list):
                raise UserError(f"{where}: {_join(tokens[:depth])} is not a list in this scenario")
            if tok >= len(node):
                raise UserError(f"{where}: {shown}: the scenario's list has {len(node)} items")
        elif not isinstance(node, dict):
            raise UserError(f"{where}: {_join(tokens[:depth])} is not a mapping in this scenario")
        if last:
            node[tok] = copy.deepcopy(value)
        else:
            if isinstance(node, dict) and node.get(tok) is None:
                node[tok] = {}
            node = node[tok]


def _join(tokens) -> str:
    s = ""
    for t in tokens:
        s += f"[{t}]" if isinstance(t, int) else (f".{t}" if s else t)
    return s


def _check_controller(sc, controller: str) -> None:
    """Builds the controller for the scenario's limits and period, as simulate() will: a
    parameter out of range (paper:m=0) is an error here, not 100 failed runs. Skipped where
    this process lacks formation_cpp (the workers may have it)."""
    import importlib.util  # noqa: PLC0415

    from formation.sim.controllers import make_controller  # noqa: PLC0415

    name, params = parse_spec(controller)
    if name in ("paper", "refined") and importlib.util.find_spec("formation_cpp") is None:
        return
    make_controller(name, params, sc.limits, sc.period)


def run_id(data: dict, controller: str, seed: int) -> str:
    """16 hex digits of SHA-256 over the resolved inputs (canonical JSON)."""
    blob = json.dumps({"v": RUN_ID_VERSION, "scenario": data, "controller": controller, "seed": seed},
                      sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def expand(spec: SweepSpec) -> list[Run]:
    """Every run of the sweep, each scenario variant parsed (validated) once, in a stable
    order: scenario, grid point, controller, seed."""
    import io  # noqa: PLC0415

    from formation.sim.limits import check_time  # noqa: PLC0415

    keys = list(spec.grid)
    points = list(itertools.product(*(spec.grid[k] for k in keys)))
    n_seeds = len(spec.seeds) if spec.seeds else 1
    total = len(spec.scenarios) * len(points) * len(spec.controllers) * n_seeds
    if total > MAX_RUNS:
        raise UserError(f"{spec.file}: {total} runs: at most {MAX_RUNS} in one sweep")
    runs: list[Run] = []
    for entry, sc in spec.scenarios:
        for point in points:
            grid = dict(zip(keys, point))
            data = copy.deepcopy(sc.source)
            if spec.duration is not None:
                data["duration_s"] = spec.duration
            for k, v in grid.items():
                apply_override(data, k, v, f"{spec.file}: grid.{k} = {v!r} on {entry}")
            try:
                variant = scn.parse(data, sc.file)
                estimate = {c: check_time(variant, [c], out=io.StringIO()) for c in spec.controllers}
                for c in spec.controllers:
                    _check_controller(variant, c)
            except UserError as exc:
                shown = ", ".join(f"{k} = {v!r}" for k, v in grid.items()) or "no overrides"
                raise UserError(f"{spec.file}: {entry} with {shown}: {exc}") from None
            for c in spec.controllers:
                for seed in spec.seeds or [variant.seed]:
                    runs.append(Run(run_id(data, c, seed), variant.name, c, seed, grid, data, sc.file,
                                    estimate[c]))
    return runs

