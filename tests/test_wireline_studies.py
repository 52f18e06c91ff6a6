"""The studies CLI: the thesis orderings on the quick matrix, its files, Table 1 logic, the animation."""

import csv
import json

import pytest

from downhole_dynamics import units
from downhole_dynamics.analysis import wireline_study as ws
from downhole_dynamics.diagrams.wireline import animate, load_scenario, run_wireline

ORDERING_RUNS = ["bare_steel", "bare_coated", "teflon_fluted_1.5_5k", "teflon_fluted_0.75_5k",
                 "steel_fluted_0.75_5k", "steel_fluted_1.5_5k", "coated_steel_0.75_5k"]


@pytest.fixture(scope="module")
def quick_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    return out, ws.run_study(out, quick=True, jobs=1, only=ORDERING_RUNS, table1=False)


@pytest.mark.slow
def test_quick_matrix_reproduces_the_friction_orderings(quick_study):
    """Low-friction centralizers beat bare steel, steel centralizers are worse than Teflon, coating helps.

    (The stand-off and cable-depth orderings depend on which ledges a run meets; they are reported by the
    CLI, not asserted: see the study's orderings.csv.)
    """
    _, study = quick_study
    checks = {key: (holds, values) for key, _, holds, values in study["orderings"]}
    for key in ("centralizers_beat_bare", "steel_worse", "coating"):
        assert checks[key][0] is True, (key, checks[key][1])


@pytest.mark.slow
def test_study_writes_the_files_the_issue_names(quick_study):
    out, study = quick_study
    with (out / "summary.csv").open() as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["run", "mean_tension_lbf", "min_tension_lbf", "stuck_seconds", "depth_reached_ft",
                       "seconds_below_600_lbf", "tension_std_lbf"]
    assert {r[0] for r in rows[1:]} == set(ORDERING_RUNS)
    for name in ORDERING_RUNS:
        with (out / name / "tension.csv").open() as handle:
            table = list(csv.DictReader(handle))
        assert list(table[0]) == ["t_s", "depth_ft", "tension_lbf", "speed_in_s", "descent_m", "tension_N",
                                  "surface_tension_N", "speed_m_s", "nose_md_m"]
        # the field-unit columns are the SI ones converted at the edge (to the digits they are written with)
        for row in table[:: max(1, len(table) // 50)]:
            assert float(row["tension_lbf"]) == pytest.approx(float(row["tension_N"]) / units.LBF, abs=0.01)
            assert float(row["depth_ft"]) == pytest.approx(float(row["descent_m"]) / units.FT, abs=0.01)
        assert (out / name / "tension.png").stat().st_size > 0
    for figure in ("fig9.png", "fig17.png", "fig20.png", "fig22.png", "fig27.png"):
        assert (out / figure).stat().st_size > 0
    # mean tension is bounded by the flat-hole hand calculation of the best friction (Teflon 0.05): W(cos - mu sin)
    for name, s in study["summaries"].items():
        assert 0.0 <= s["min_tension_lbf"] <= s["mean_tension_lbf"]


def test_recommendation_is_the_cheapest_within_tolerance():
    candidates = [{"name": "small"}, {"name": "big"}, {"name": "wheel"}, {"name": "coated"}]
    assert ws.recommend({"small": 960, "big": 1000, "wheel": 990, "coated": 1001}, candidates, 0.05)["name"] == "small"
    assert ws.recommend({"small": 900, "big": 1000, "wheel": 990, "coated": 1001}, candidates, 0.05)["name"] == "big"
    assert ws.recommend({"small": 500, "big": 600, "wheel": 700, "coated": 1001}, candidates, 0.05)["name"] == "coated"


def test_stuck_time_lowers_the_score():
    s = {"mean_tension_lbf": 1000.0, "stuck_seconds": 6.0}
    assert ws.score(s, 60.0) == pytest.approx(900.0)


def test_cli_bad_input_is_one_line(tmp_path, capsys):
    assert ws.run_cli(ws.main, ["--out", str(tmp_path), "--jobs", "0"]) == 2
    assert ws.run_cli(ws.main, ["--out", str(tmp_path), "--only", "no_such_run"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2 and "no_such_run" in lines[1]


def test_every_study_run_parses():
    study = ws.load_study()
    assert len(study["runs"]) == 24
    for run in study["runs"]:
        scenario = load_scenario(study["base"], run.overrides)
        if "cable" in run.overrides and "depth_ft" in run.overrides["cable"]:
            depth_ft = run.overrides["cable"]["depth_ft"]
            # K = 1 / (el L): 4.8 N/mm at 5,000 ft, 2.4 at 10,000 ft, 1.2 at 20,000 ft (digest 1.2)
            assert scenario.cable.stiffness == pytest.approx(4800.0 * 5000.0 / depth_ft, rel=2e-3)


def test_animation_writes_a_standalone_html(tmp_path):
    result = run_wireline(load_scenario("thesis_wireline", {"run": {"t_final_s": 0.5, "start_nose_md_ft": 250.0}}),
                          progress=False)
    meshcat = animate(result, fps=4.0, html_path=tmp_path / "run.html")
    for path in ("/wireline/hole", "/wireline/string/nose", "/wireline/string/centralizer8",
                 "/wireline/string/segment6"):
        assert meshcat.HasPath(path)
    # the standalone page embeds the scene and the recorded animation (megabytes, not the empty viewer)
    assert (tmp_path / "run.html").stat().st_size > 1_000_000


def test_run_plots(tmp_path):
    result = run_wireline(load_scenario("thesis_wireline", {"run": {"t_final_s": 0.3, "start_nose_md_ft": 250.0}}),
                          progress=False)
    files = result.save(tmp_path)
    result.plot_snapshot(0.2, tmp_path / "snapshot.png")
    assert files["tension.png"].stat().st_size > 0 and (tmp_path / "snapshot.png").stat().st_size > 0
    rows = files["tension.csv"].read_text().splitlines()
    # the thesis figures' field-unit columns first, then the same quantities in SI
    assert rows[0] == ("t_s,depth_ft,tension_lbf,speed_in_s,descent_m,tension_N,surface_tension_N,speed_m_s,"
                       "nose_md_m") and len(rows) == result.t.size + 1
    first = dict(zip(rows[0].split(","), map(float, rows[1].split(","))))
    assert first["tension_lbf"] == pytest.approx(units.n_to_lbf(first["tension_N"]), rel=1e-12)
    assert first["depth_ft"] == pytest.approx(units.m_to_ft(first["descent_m"]), rel=1e-12, abs=1e-12)
    summary = json.loads(files["summary.json"].read_text())
    assert summary["depth_reached_ft"] == pytest.approx(result.depth_reached_ft)


def test_soft_cable_claim_is_checked_on_all_four_teflon_designs():
    """The cable-depth claim sums the four designs (thesis Figs. 17/19); one metric not larger fails it."""
    def summary(std, below, stuck, deepest):
        return {"tension_std_lbf": std, "seconds_below_600_lbf": below, "stuck_seconds": stuck,
                "min_tension_lbf": deepest, "mean_tension_lbf": 1100.0}
    s = {}
    for design in ws.TEFLON_DESIGNS:
        s[f"{design}_5k"] = summary(150.0, 2.0, 0.5, 400.0)
        s[f"{design}_20k"] = summary(250.0, 6.0, 8.0, 100.0)
    claims = {key: (holds, values) for key, _, holds, values in ws.orderings(s)}
    assert claims["soft_cable"][0] is True
    assert "deeper in 4 of 4 designs" in claims["soft_cable"][1]
    for design in ws.TEFLON_DESIGNS:                      # no more stops at 20,000 ft than at 5,000 ft
        s[f"{design}_20k"]["stuck_seconds"] = 0.5
    assert {k: h for k, _, h, _ in ws.orderings(s)}["soft_cable"] is False
    del s["teflon_fluted_0.75_5k"]
    assert {k: h for k, _, h, _ in ws.orderings(s)}["soft_cable"] is None
