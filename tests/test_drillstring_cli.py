"""The drillstring CLI: outputs of a short run, and one-line errors with exit code 2."""

import csv
import json

import pytest

from downhole_dynamics.analysis import drillstring
from downhole_dynamics.analysis._cli import run
from downhole_dynamics.diagrams.drillstring import SCENARIO_DIR


def test_short_lumped_run_writes_every_output(tmp_path):
    out = tmp_path / "lumped"
    assert run(drillstring.main, ["--model", "lumped", "--t-final", "0.02", "--out", str(out)]) == 0
    header = next(csv.reader(open(out / "timeseries.csv")))
    for component in ("upper_stabilizer", "bha_collar", "bit_gauge"):
        for field in ("y_m", "z_m", "r_m", "phi_dot_rad_s", "whirl_speed_rad_s", "v_rel_m_s", "normal_force_N",
                      "mode"):
            assert f"{component}.{field}" in header
    assert {"t_s", "bit.depth_m", "bit.rop_m_s", "bit.wob_N", "bit.tob_N_m"} <= set(header)
    assert next(csv.reader(open(out / "events.csv"))) == ["t", "contact", "from_mode", "to_mode"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["t_end_s"] == pytest.approx(0.02)
    fractions = summary["components"]["bha_collar"]["time_fraction"]
    assert fractions["free"] + fractions["sliding"] + fractions["rolling"] == pytest.approx(1.0)
    assert {"mean_rop_m_s", "bounce_fraction", "ssi", "mse_Pa"} <= set(summary["bit"])
    panels = sorted(p.name for p in out.glob("fig46_*.png"))
    assert [name.split("_")[1] for name in panels] == list("abcdefghijk")     # Fig. 46 (a)-(k)
    assert "meshcat" in (out / "drillstring.html").read_text().lower()


@pytest.mark.parametrize("argv, message", [
    (["--scenario", "thesis_table99"], "unknown"),
    (["--scenario", "thesis_table6", "--contact-nodes", "1,9"], "node = 9"),
    (["--scenario", "thesis_table6", "--eccentricity-node", "8"], "eccentricity-node = 8"),
    (["--model", "lumped", "--reduced", "4"], "only for the FEM model"),
    (["--scenario", "thesis_table3", "--model", "fem"], "lumped model"),
    (["--scenario", "thesis_table6", "--t-final", "-1"], "t-final"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, message):
    assert run(drillstring.main, argv + ["--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err


def test_negative_clearance_in_a_scenario_file_is_refused(tmp_path, capsys):
    text = (SCENARIO_DIR / "thesis_table3.toml").read_text()
    bad = tmp_path / "tight.toml"
    bad.write_text(text.replace("pipe_radius_in = 3.5", "pipe_radius_in = 3.9"))
    assert run(drillstring.main, ["--scenario", str(bad), "--out", str(tmp_path / "x")]) == 2
    assert "clearance" in capsys.readouterr().err


def test_reduced_option_keeps_the_contact_nodes_physical():
    """--refine 3 --reduced 6: Craig-Bampton keeps the 7 contact nodes' 42 DOFs physical and adds
    6 interior modes (114 -> 48 DOFs); the contact kinematics stay those of the physical nodes."""
    import argparse
    from downhole_dynamics.diagrams.drillstring import build_fem_drillstring
    args = argparse.Namespace(model="fem", scenario="thesis_table6", t_final=None, reduced=6, refine=3,
                              contact_nodes=None, eccentricity_node=None, start=None, code_kf=False)
    scenario, reduction = drillstring._prepare(args)
    built = build_fem_drillstring(scenario, reduction=reduction)
    assert (built.full_model.n, built.model.n) == (114, 48)
    assert built.model.info["reduction"] == "craig_bampton"
