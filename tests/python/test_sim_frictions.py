"""What a new user hit in `formation simulate` and `compare` (issue 26, section 5): the
help's usage, summary lines, compare's table footer and CSV, compare.png, run.gif and
the depth warning."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("formation_cpp")

from formation import plot  # noqa: E402
from formation.sim import scenario as scn  # noqa: E402
from formation.sim.run import simulate  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]

#: a column of five (four leaders deep), short
COLUMN = {"name": "col", "duration_s": 6,
          "leader": {"id": 1, "path": [{"type": "line", "speed_m_s": 0.3, "duration_s": 6}]},
          "formation": {"shape": "column", "ids": [1, 2, 3, 4, 5], "spacing_m": 0.8},
          "initial": {"in_formation": {"offset_m": 0.05}}, "output": {"gif": False}}


def run(*args):
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([p for p in (env.get("PYTHONPATH"), str(ROOT / "python")) if p])
    return subprocess.run([sys.executable, "-m", "formation", *args], capture_output=True, text=True,
                          env=env, timeout=300)


def test_simulate_usage_shows_out_as_required():
    r = run("simulate", "--help")
    usage = r.stdout.split("\n\n")[0]
    assert "SCENARIO --out OUT" in usage and "[--out OUT]" not in usage
    assert "--list" in usage


def test_summary_prints_the_last_half_rms_of_a_follower_that_never_settles(tmp_path):
    r = run("simulate", "exp1", "--controller", "paper:m=1", "--out", str(tmp_path), "--no-plots")
    assert r.returncode == 0, r.stderr
    line = next(x for x in r.stdout.splitlines() if x.strip().startswith("R2 <- R1"))
    assert "settled never" in line and " - " not in line
    m = json.loads((tmp_path / "metrics.json").read_text())
    rms = m["followers"][0]["last_half_rms_e_l_m"] * 1000
    assert f"last-half RMS e_l {rms:.1f} mm" in line
    assert m["warnings"] == []
    team = next(x for x in r.stdout.splitlines() if x.strip().startswith("team:"))
    assert "settled never (1 of 1 followers did not)" in team and "- s" not in team, team


def test_team_line_says_when_all_settled_or_how_many_never_did():
    from formation.sim.cli import _team_times  # noqa: PLC0415

    fs = [{"settle_time_s": 4.0}, {"settle_time_s": 6.34}]
    m = {"team": {"formed_time_s": 3.0, "all_settled": True, "settle_time_s": 6.34}, "followers": fs}
    assert _team_times(m) == "formed at 3.0 s, all settled at 6.3 s"
    fs[1]["settle_time_s"] = None
    m["team"].update(formed_time_s=None, all_settled=False, settle_time_s=None)
    assert _team_times(m) == "formed never, settled never (1 of 2 followers did not)"


def test_compare_footer_explains_never_and_the_csv_loads_as_numbers(tmp_path):
    pd = pytest.importorskip("pandas")
    r = run("compare", "exp1", "--controllers", "paper:m=1,refined", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "| never (1/1) |" in r.stdout
    assert "never (k/n): k of the n followers never formed" in r.stdout
    assert "never (k/n)" in (tmp_path / "compare.md").read_text()
    df = pd.read_csv(tmp_path / "compare.csv")
    assert list(df.columns)[:6] == ["controller", "followers", "unformed_followers", "unsettled_followers",
                                    "formed_s", "settle_s"]
    assert "rms_e_l_mm" in df.columns and not any("[" in c or " " in c for c in df.columns)
    numeric = df.drop(columns="controller")
    assert all(np.issubdtype(t, np.number) for t in numeric.dtypes), numeric.dtypes
    row = df.set_index("controller")
    assert np.isnan(row.loc["paper:m=1", "settle_s"]) and row.loc["paper:m=1", "unsettled_followers"] == 1
    assert row.loc["refined", "settle_s"] > 0 and row.loc["refined", "rms_e_l_mm"] < 20
    assert row.loc["paper:m=1", "last_half_rms_e_l_mm"] > 50   # defined although it never settled


@pytest.fixture(scope="module")
def exp3():
    sc = scn.load("exp3")
    sc.duration = 6.0
    return simulate(sc)


def test_compare_figure_tells_followers_apart(exp3):
    fig = plot.compare_figure({"refined": exp3, "again": exp3})
    colours = plot._colours(len(exp3.ids))
    for ax in fig.axes:
        lines = [ln for ln in ax.get_lines() if ln.get_label().startswith("R")]
        assert [ln.get_label() for ln in lines] == ["R2", "R3"]
        assert [ln.get_color() for ln in lines] == [colours[1], colours[2]]   # overview.png's
    legend = fig.axes[len(fig.axes) // 2 - 1].get_legend()
    assert [t.get_text() for t in legend.get_texts()] == ["R2", "R3"]
    plot.plt.close(fig)


def test_gif_has_each_robot_in_its_overview_colour_with_a_legend(exp3, tmp_path):
    from PIL import Image  # noqa: PLC0415

    path = plot.animation(exp3, tmp_path / "run.gif", fps=10, max_frames=20)
    im = Image.open(path)
    assert im.n_frames == 20
    im.seek(im.n_frames - 1)
    rgb = np.asarray(im.convert("RGB")).astype(int)
    _, to_px, ppm, _ = plot._gif_background(exp3, "x")
    for k, c in enumerate(plot._colours(len(exp3.ids))):
        want = np.array([round(255 * v) for v in c[:3]])
        hits = np.argwhere(np.all(rgb == want, axis=-1))
        assert len(hits), f"robot {k}'s colour is not in the frame exactly"
        # ... at the robot's last pose (disc, heading, ID) and in the legend
        x, y = to_px(exp3.poses[-1, k, :2])[0]
        r = max(2.0, plot.ROBOT_RADIUS_M * ppm)
        d = np.hypot(hits[:, 1] - x, hits[:, 0] - y)
        assert ((d > r - 1.5) & (d < r + 1.5)).sum() >= 10            # the disc
        label = ((hits[:, 1] > x + r) & (hits[:, 1] < x + r + 25) & (hits[:, 0] > y - r - 14)
                 & (hits[:, 0] < y - r + 1))
        assert label.sum() >= 10                                     # its ID beside it
        assert (d > 3 * r).sum() >= 10                               # the legend (and the trail)


def test_depth_warning_names_the_deepest_followers():
    sc = scn.parse(COLUMN, "col.yaml")
    assert scn.follower_depths(sc.edges, 1) == {2: 1, 3: 2, 4: 3, 5: 4}
    assert scn.depth_warning(sc) is None                      # refined shares plans
    w = scn.depth_warning(sc, "paper")
    assert "col.yaml: the formation is 4 leaders deep (R5)" in w and "controller paper" in w
    assert "does not share plans" in scn.depth_warning(sc, "dwa")
    no_plans = dict(COLUMN, comms={"share_plan": False})
    assert "comms.share_plan is false" in scn.depth_warning(scn.parse(no_plans, "col.yaml"))
    assert scn.depth_warning(scn.load("diamond"), "paper") is None   # the paper's own Fig. 6


def test_depth_warning_is_on_stderr_and_in_metrics(tmp_path):
    f = tmp_path / "col.yaml"
    f.write_text(yaml.safe_dump(COLUMN))
    r = run("simulate", str(f), "--controller", "paper", "--out", str(tmp_path / "o"), "--no-plots")
    assert r.returncode == 0, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("formation: warning: ") and "(R5)" in lines[0]
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["warnings"] == [lines[0][len("formation: warning: "):]]


def test_gif_legend_lines_keep_the_robots_colours(exp3):
    """The legend's lines are a few dozen pixels each: the background's quantizing alone
    merged R3's green into a grey."""
    background = plot._gif_background(exp3, "x")[0]
    colours = plot._colours(len(exp3.ids))
    index = np.asarray(plot._gif_palette(background, colours))
    for k, c in enumerate(colours):
        legend = np.all(background == [round(255 * v) for v in c[:3]], axis=-1)
        assert legend.sum() >= 20, f"R{exp3.ids[k]}'s legend line is not drawn in its colour"
        assert np.all(index[legend] == plot.GIF_BACKGROUND_COLOURS + k)
