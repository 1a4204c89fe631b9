"""formation sweep: a small sweep on a local Dask cluster of 2 worker processes gives the
tidy table (rows, columns, dtypes, never as NaN / empty cells) whose metrics equal direct
simulator runs; finished runs are skipped, --force redoes them, a failing run is
recorded and the sweep goes on, and bad sweep files are one-line errors."""

from __future__ import annotations

import copy
import json
import math
import sys

import pytest

pytest.importorskip("formation_cpp")
pytest.importorskip("dask.distributed")
pd = pytest.importorskip("pandas")

from formation.cli import main  # noqa: E402
from formation.errors import UserError  # noqa: E402
from formation.sim import load_scenario, parse_scenario, run_metrics, simulate  # noqa: E402
from formation.sweep import Summary, load_results, run_sweep  # noqa: E402
from formation.sweep import spec as sweep_spec  # noqa: E402
from formation.sweep import table  # noqa: E402

#: 2 scenarios x 2 controllers x 2 grid values x 2 seeds = 16 runs of 8 s simulated
SWEEP = {
    "scenarios": ["exp1", "exp3"],
    "controllers": ["refined", "dwa:heading_ref=leader"],
    "grid": {"sensor.sigma_azimuth_deg": [1.0, 6.0]},
    "seeds": {"count": 2, "start": 3},
    "duration_s": 8,
}
FOLLOWERS = {"exp1": 1, "exp3": 2}
#: columns that depend on the machine's speed, not on the inputs
TIMING = {"team_wall_time_s", "team_real_time_factor"}


@pytest.fixture(scope="module")
def client():
    import logging

    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def swept(client, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    s = Summary()
    df = run_sweep(SWEEP, out, client=client, summary=s)
    return out, df, s


def test_the_table_has_one_row_per_run_and_follower(swept):
    out, df, s = swept
    assert (s.total, s.done, s.skipped, s.failed) == (16, 16, 0, 0)
    assert s.workers == 2
    assert len(df) == sum(8 * FOLLOWERS[n] for n in FOLLOWERS) == 24
    assert df["run_id"].nunique() == 16
    assert df.groupby("run_id").size().to_dict() == {
        r: FOLLOWERS[n] for r, n in df.drop_duplicates("run_id")[["run_id", "scenario"]].itertuples(index=False)}
    assert list(df.columns) == table.columns(["sensor.sigma_azimuth_deg"])
    assert sorted(df["seed"].unique()) == [3, 4]
    assert set(df["controller"]) == set(SWEEP["controllers"])
    assert sorted(df["sensor.sigma_azimuth_deg"].unique()) == [1.0, 6.0]
    assert set(df[df["scenario"] == "exp3"]["follower_id"]) == {2, 3}
    for c in df.columns:
        if c in ("run_id", "scenario", "controller"):
            assert df[c].dtype == object, c
        elif c in table.INT_COLUMNS:
            assert df[c].dtype == "int64", c
        else:
            assert df[c].dtype == "float64", c
    units = json.loads((out / "units.json").read_text())
    assert list(units) == list(df.columns)
    assert units["settle_time_s"] == "s" and units["rms_e_l_m"] == "m" and units["sensor.sigma_azimuth_deg"] == "deg"
    for name in ("results.csv", "distributions.png", "followers.png", "manifest.json", "sweep.yaml"):
        assert (out / name).is_file(), name
    assert not (out / "failures.csv").exists()
    assert len(list((out / "runs").glob("*.json"))) == 16


def test_never_is_nan_in_the_frame_and_an_empty_cell_in_the_csv(swept):
    out, df, _ = swept
    never = df["settle_time_s"].isna()
    assert never.any() and (~never).any()   # 8 s: some followers settle, some do not
    assert df.loc[never, "rms_e_l_m"].isna().all()   # errors after settling: none
    assert df["last_half_rms_e_l_m"].notna().all()
    csv = pd.read_csv(out / "results.csv", keep_default_na=False, dtype=str)
    assert (csv.loc[never.to_numpy(), "settle_time_s"] == "").all()
    assert (csv.loc[~never.to_numpy(), "settle_time_s"] != "").all()
    back = pd.read_csv(out / "results.csv")
    pd.testing.assert_frame_equal(back, df, check_dtype=False, check_exact=False, rtol=1e-12)


def _direct(name: str, controller: str, seed: int, sigma_az: float) -> dict:
    """formation simulate for the same inputs, without the sweep's code."""
    data = copy.deepcopy(load_scenario(name).source)
    data["duration_s"] = SWEEP["duration_s"]
    data.setdefault("sensor", {})["sigma_azimuth_deg"] = sigma_az
    return run_metrics(simulate(parse_scenario(data, name), controller=controller, seed=seed))


@pytest.mark.parametrize("name,controller,seed,sigma", [("exp1", "refined", 3, 6.0),
                                                        ("exp3", "dwa:heading_ref=leader", 4, 1.0)])
def test_each_row_equals_a_direct_run(swept, name, controller, seed, sigma):
    _, df, _ = swept
    m = _direct(name, controller, seed, sigma)
    sel = df[(df["scenario"] == name) & (df["controller"] == controller) & (df["seed"] == seed)
             & (df["sensor.sigma_azimuth_deg"] == sigma)]
    assert len(sel) == len(m["followers"])
    for (_, row), f in zip(sel.iterrows(), m["followers"]):
        assert row["follower_id"] == f["id"] and row["leader_id"] == f["leader"]
        for c in table.FOLLOWER_COLUMNS:
            assert _same(row[c], f[c]), (c, row[c], f[c])
        for c in table.TEAM_COLUMNS:
            if f"team_{c}" not in TIMING:
                assert _same(row[f"team_{c}"], m["team"][c]), c


def _same(cell, value) -> bool:
    return math.isnan(cell) if value is None else cell == value


def test_resume_skips_finished_runs_and_force_redoes_them(swept, client):
    out, df, _ = swept
    s = Summary()
    again = run_sweep(SWEEP, out, client=client, summary=s, plots=False)
    assert (s.done, s.skipped, s.failed) == (0, 16, 0)
    pd.testing.assert_frame_equal(again, df)
    pd.testing.assert_frame_equal(load_results(out), df)
    # one more seed: only its 8 runs are new
    more = dict(SWEEP, seeds=[3, 4, 5])
    s = Summary()
    grown = run_sweep(more, out, client=client, summary=s, plots=False)
    assert (s.total, s.done, s.skipped) == (24, 8, 16)
    assert len(grown) == 36
    small = dict(SWEEP, scenarios=["exp1"], controllers=["refined"], seeds=[3])
    s = Summary()
    forced = run_sweep(small, out, client=client, summary=s, force=True, plots=False)
    assert (s.total, s.done, s.skipped) == (2, 2, 0)
    cols = [c for c in df.columns if c not in TIMING]
    pd.testing.assert_frame_equal(forced[cols].reset_index(drop=True),
                                  df[df["run_id"].isin(forced["run_id"])][cols].reset_index(drop=True))


#: the second grid value cannot place diamond's robots: the loader accepts it, the run fails
FAILING = {"scenarios": ["diamond"], "controllers": ["dwa"], "seeds": [1], "duration_s": 3,
           "grid": {"initial.random.min_separation_m": [0.8, 40.0]}}


def test_a_failing_run_is_recorded_and_the_sweep_goes_on(client, tmp_path):
    s = Summary()
    df = run_sweep(FAILING, tmp_path, client=client, summary=s)
    assert (s.done, s.failed) == (1, 1)
    assert len(df) == 3 and set(df["initial.random.min_separation_m"]) == {0.8}
    (rid, err), = s.failures
    assert "UserError" in err and "cannot place robot" in err
    rec = json.loads((tmp_path / "runs" / f"{rid}.json").read_text())
    assert rec["ok"] is False and rec["error"] == err and rec["grid"] == {"initial.random.min_separation_m": 40.0}
    fails = pd.read_csv(tmp_path / "failures.csv")
    assert fails["run_id"].tolist() == [rid] and "cannot place robot" in fails["error"][0]
    assert df.attrs["failures"][0]["run_id"] == rid
    s = Summary()
    run_sweep(FAILING, tmp_path, client=client, summary=s, plots=False)
    assert (s.done, s.skipped, s.failed) == (0, 1, 1)   # a failed run is tried again


def test_the_cli_runs_a_sweep_and_resumes_without_a_cluster(tmp_path, capsys):
    spec = tmp_path / "s.yaml"
    spec.write_text("scenarios: [exp1]\ncontrollers: [desai]\nseeds: [1]\nduration_s: 3\n")
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--no-progress", "--no-plots"]) == 0
    text = capsys.readouterr().out
    assert "1 runs: 1 done, 0 skipped" in text and "1 workers" in text
    assert (out / "results.csv").is_file() and not (out / "distributions.png").exists()
    assert main(["sweep", str(spec), "--out", str(out), "--no-progress", "--no-plots"]) == 0
    assert "1 runs: 0 done, 1 skipped" in capsys.readouterr().out


BAD = [
    ({"scenarios": ["nosuch"], "controllers": ["refined"]}, "scenarios[0]: nosuch: no such built-in scenario"),
    ({"scenarios": ["exp1"], "controllers": ["refined:m=x"]}, "controllers[0]: 'refined:m=x': m must be"),
    ({"scenarios": ["exp1"], "controllers": ["nope"]}, "controllers[0]: unknown controller 'nope'"),
    ({"scenarios": ["exp1"], "controllers": ["refined", "paper:m=0"]},
     "exp1 with no overrides: controller paper: ControllerConfig.horizon = 0: must be in [1, 1000]"),
    ({"scenarios": ["exp1"], "controllers": []}, "controllers: give at least one"),
    ({"scenarios": ["exp1"], "controllers": ["refined"], "grid": {}}, "grid: expected a mapping"),
    ({"scenarios": ["exp1"], "controllers": ["refined"], "grid": {"limits.v_max_m_s": []}},
     "grid.limits.v_max_m_s: expected a non-empty list of values, got []"),
    ({"scenarios": ["exp1"], "controllers": ["refined"], "grid": {"limits.vmax": [1]}},
     "exp1 with limits.vmax = 1: unknown key 'vmax' in exp1 (built-in): limits; did you mean 'v_max_m_s'?"),
    ({"scenarios": ["exp1"], "controllers": ["refined"], "grid": {"limits.v_max_m_s": [0.5, "fast"]}},
     "exp1 with limits.v_max_m_s = 'fast': exp1 (built-in): limits.v_max_m_s: expected a number, got 'fast'"),
    ({"scenarios": ["exp1"], "controllers": ["refined"], "grid": {"formation[4].l_m": [1]}},
     "grid.formation[4].l_m = 1 on exp1: formation[4]: the scenario's list has 1 items"),
    ({"scenarios": ["exp1"], "controllers": ["refined"], "grid": {"seed": [1]}}, "grid.seed: set seed with seeds:"),
    ({"scenarios": ["exp1"], "controllers": ["refined"], "seeds": {"count": 0}}, "seeds.count: must be >= 1"),
    ({"scenarios": ["exp1"], "controllers": ["refined"], "seeds": [1, -2]}, "seeds[1]: expected an integer >= 0"),
    ({"scenarios": ["exp1"], "controllers": ["refined"], "seed": [1]}, "unknown key 'seed'"),
    ({"scenarios": ["exp1"], "controllers": ["refined"], "duration_s": 0}, "duration_s: must be > 0"),
    ({"scenarios": ["exp1"], "controllers": ["refined"], "duration_s": 1e8},
     "exp1 with no overrides: exp1 (built-in): duration_s:"),
]


@pytest.mark.parametrize("data,message", BAD, ids=[m[:30] for _, m in BAD])
def test_bad_sweep_files_are_one_line_errors(data, message):
    with pytest.raises(UserError) as exc:
        sweep_spec.expand(sweep_spec.load(data))
    assert message in str(exc.value)
    assert "\n" not in str(exc.value)


def test_kept_run_outputs_and_a_missing_one_is_redone(client, tmp_path):
    small = {"scenarios": ["exp1"], "controllers": ["desai"], "seeds": [1], "duration_s": 3,
             "outputs": {"plots": True, "timeseries": True}}
    run_sweep(small, tmp_path, client=client, plots=False)
    (png,), (csv,) = (tmp_path / "runs").glob("*.png"), (tmp_path / "runs").glob("*.csv")
    assert png.read_bytes().startswith(b"\x89PNG") and csv.read_text().startswith("t_s,")
    csv.unlink()   # (without a plot this time: the same sweep, as its runs' ids do not depend on outputs)
    s = Summary()
    run_sweep(dict(small, outputs={"timeseries": True}), tmp_path, client=client, plots=False, summary=s)
    assert (s.done, s.skipped) == (1, 0) and csv.is_file()


def test_the_cli_names_the_file_and_exits_2(tmp_path, capsys):
    spec = tmp_path / "bad.yaml"
    spec.write_text("scenarios: [exp1]\ncontrollers: [refined]\ngrid: {limits.v_max_m_s: [-1]}\n")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"formation: error: {spec}: exp1 with limits.v_max_m_s = -1:") and "\n" not in err
    assert not (tmp_path / "out" / "runs").exists()   # nothing ran, nothing was written
    assert main(["sweep", str(tmp_path / "none.yaml"), "--out", str(tmp_path / "out")]) == 2
    assert "none.yaml: no such file" in capsys.readouterr().err


def test_the_example_sweeps_expand_to_their_runs():
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "examples" / "sweeps"
    counts = {p.name: len(sweep_spec.expand(sweep_spec.load(p))) for p in sorted(root.glob("*.yaml"))}
    assert counts == {"full.yaml": 320, "small.yaml": 16}


def test_overrides_index_lists_and_create_mappings():
    data = copy.deepcopy(load_scenario("exp1").source)
    sweep_spec.apply_override(data, "formation.0.l_m", 1.1, "s.yaml")
    sweep_spec.apply_override(data, "sensor.cameras", [{"yaw_deg": 0, "fov_deg": 90}], "s.yaml")
    sweep_spec.apply_override(data, "sensor.cameras[0].fov_deg", 60, "s.yaml")
    sc = parse_scenario(data, "exp1")
    assert sc.edges[0].l == 1.1 and sc.sensor.cameras == [(0.0, math.radians(60))]
    assert load_scenario("exp1").source.get("sensor") is None   # the loaded scenario is untouched
    ids = {sweep_spec.run_id(data, "refined", 1), sweep_spec.run_id(data, "refined", 2),
           sweep_spec.run_id(data, "dwa", 1)}
    assert len(ids) == 3 and sweep_spec.run_id(copy.deepcopy(data), "refined", 1) in ids


def test_a_sweep_on_a_running_scheduler(client, tmp_path):
    small = dict(SWEEP, scenarios=["exp1"], controllers=["desai"], seeds=[1],
                 grid={"sensor.sigma_azimuth_deg": [2.0]}, duration_s=2)
    s = Summary()
    df = run_sweep(small, tmp_path, scheduler=client.scheduler.address, summary=s, plots=False)
    assert (s.done, s.workers, len(df)) == (1, 2, 1)


def test_load_results_of_a_directory_that_is_not_a_sweep(tmp_path):
    with pytest.raises(UserError, match="not a sweep's output directory"):
        load_results(tmp_path)


def test_missing_extras_name_the_pip_extra(monkeypatch):
    from formation.sweep.runner import require_extras

    monkeypatch.setitem(sys.modules, "pandas", None)   # import pandas now raises ImportError
    with pytest.raises(UserError, match=r"pip install formation\[sweep\]"):
        require_extras()


def test_the_plot_helpers_return_figures(swept):
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    from formation.sweep import distributions, follower_errors

    _, df, _ = swept
    for fig in (distributions(df), follower_errors(df, "final_e_l_m", "final e_l [mm]")):
        assert isinstance(fig, Figure) and len(fig.axes) >= 2
        plt.close(fig)
