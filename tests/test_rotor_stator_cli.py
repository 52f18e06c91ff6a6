"""The rotor-stator CLI: output files, bad input, sweep."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from downhole_dynamics.analysis.rotor_stator import TIMESERIES_COLUMNS, main

SCRIPT = Path(__file__).resolve().parents[1] / "analysis" / "rotor_stator.py"


def test_single_run_writes_timeseries_events_summary_and_nine_panels(tmp_path):
    assert main(["--mu", "0.15", "--t-final", "1.0", "--out", str(tmp_path)]) == 0
    with open(tmp_path / "timeseries.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0]) == TIMESERIES_COLUMNS
    assert float(rows[-1]["t_s"]) == pytest.approx(1.0)
    # every column but the mode label carries its unit (issue 16): the same names the Results tables use
    assert all(name == "mode" or name.rsplit("_", 1)[-1] in ("s", "m", "rad", "N", "W") for name in rows[0])
    events = list(csv.DictReader(open(tmp_path / "events.csv")))
    assert events[0]["from_mode"] == "free" and events[0]["contact"] == "stator"
    summary = json.loads((tmp_path / "summary.json").read_text())
    # the first impact of Table 2 is at 0.7200874 s (scipy reference, test_rotor_stator_events.py)
    assert summary["first_contact_time_s"] == pytest.approx(0.7200874, abs=1e-6)
    assert sum(summary["time_fraction"].values()) == pytest.approx(1.0)
    for key in ("mean_whirl_speed_last_rad_s", "derivative_evaluations", "wall_time_s", "first_rolling_time_s"):
        assert key in summary
    assert len(list(tmp_path.glob("panel_*.png"))) == 9 and (tmp_path / "panels.png").exists()


@pytest.mark.parametrize("args, text", [
    (["--mu", "-0.1"], "mu_kinetic = -0.1"),
    (["--mu", "0.2", "--mu-static", "0.1"], "mu_static = 0.1: must be >= mu_kinetic = 0.2"),
    (["--mu", "2.5"], "valid range is [0, 2]"),
    (["--mu", "0.1", "--t-final", "-1"], "--t-final -1 s: valid range is (0, 10000] s"),
    (["--mu", "0.1", "--omega", "nan"], "--omega nan rad/s: valid range is (0, 1000] rad/s"),
    (["--mu", "0.1", "--friction", "smooth"], "invalid choice"),
    (["--sweep", "--mu-range", "0:0.1"], "expected START:STOP:N"),
])
def test_bad_input_is_one_line_and_exit_code_2(tmp_path, args, text):
    out = subprocess.run([sys.executable, str(SCRIPT), *args, "--out", str(tmp_path)], capture_output=True, text=True)
    assert out.returncode == 2
    assert text in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_sweep_writes_the_regime_map(tmp_path):
    code = main(["--sweep", "--mu-range", "0.001:0.15:2", "--omega-range", "13:13:1", "--t-final", "1.0",
                 "--out", str(tmp_path)])
    assert code == 0
    rows = list(csv.DictReader(open(tmp_path / "sweep.csv")))
    assert [(float(r["mu"]), float(r["omega_rad_s"])) for r in rows] == [(0.001, 13.0), (0.15, 13.0)]
    assert all(r["status"] == "done" and r["run_status"] == "completed" for r in rows)
    for name in ("sweep_regimes.png", "fig42_friction.png", "fig43_speed.png"):
        assert (tmp_path / name).exists()


def test_log_energy_false_leaves_out_only_the_energy_signals():
    # the CLI and the benchmark skip the energy ports they do not use; the run itself is unchanged
    from downhole_dynamics.diagrams.rotor_stator import CONTACT, load_scenario, run_rotor_stator
    scenario = load_scenario().with_changes(mu=0.15, t_final=0.8)
    full = run_rotor_stator(scenario, progress=False, log_period=1e-3)
    lean = run_rotor_stator(scenario, progress=False, log_period=1e-3, log_energy=False)
    assert "energy.energy" in full.signals and "wall_energy.wall_energy" in full.signals
    assert "energy.energy" not in lean.signals and "wall_energy.wall_energy" not in lean.signals
    assert lean.stats["derivative_evaluations"] == full.stats["derivative_evaluations"]
    np.testing.assert_array_equal(lean[f"{CONTACT}.r"], full[f"{CONTACT}.r"])
