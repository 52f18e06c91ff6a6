"""Every bad input is one clear error naming key, value and what is valid (issue 14, item 2).

Scenario files go through one reader (downhole_dynamics/scenario.py), so a hole is fixed once
for the BHA, rotor-stator, 2-DOF and wireline loaders; CLIs turn the error into one line on
stderr and exit code 2 before any simulation starts.
"""

import math

import pytest

from downhole_dynamics.analysis import differential_sticking, rotor_stator, stick_slip_map, wireline_study
from downhole_dynamics.analysis._cli import run
from downhole_dynamics.diagrams import axial_torsional
from downhole_dynamics.diagrams import rotor_stator as rs_diagram
from downhole_dynamics.diagrams.wireline import load_scenario as load_wireline
from downhole_dynamics.bha import THESIS_BHA_FILE, bha_from_dict, load_bha
from downhole_dynamics.scenario import read_toml
from downhole_dynamics.validation import ParameterError


def one_line_exit_2(main, argv, capsys) -> str:
    try:
        code = run(main, argv)
    except SystemExit as stop:          # argparse's own errors (our parser prints one line)
        code = stop.code
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


# ------------------------------------------------------------------------------ TOML types
@pytest.mark.parametrize("key, value, message", [
    ("sections", 5, r"sections = 5: expected an array of tables \(\[\[sections\]\]\)"),
    ("stabilizers", [1, 2], r"stabilizers = \[1, 2\]: expected an array of tables"),
    ("bit", 5, r"bit = 5: expected a table"),
    ("loads", 5, r"loads = 5: expected a table"),
    ("drill_pipe", "heavy", r"drill_pipe = 'heavy': expected a table"),
    ("rayleigh", {"mass_coefficient_1_s": "abc"}, r"rayleigh.mass_coefficient_1_s = 'abc': expected a number"),
])
def test_bha_tables_of_the_wrong_type_are_named(key, value, message):
    data = read_toml(THESIS_BHA_FILE)
    data[key] = value
    with pytest.raises(ParameterError, match=message):
        bha_from_dict(data)


def test_a_string_where_a_number_belongs_is_refused_in_every_loader(tmp_path):
    with pytest.raises(ParameterError, match=r"pdc.string.axial_mass_kg = 'abc': expected a number"):
        axial_torsional.load_scenario(_edited(tmp_path, axial_torsional.DEFAULT_SCENARIO,
                                              "axial_mass_kg = ", 'axial_mass_kg = "abc" #'))
    with pytest.raises(ParameterError, match=r"rotor.mass_kg = 'abc': expected a number"):
        rs_diagram.load_scenario(_edited(tmp_path, rs_diagram.THESIS_TABLE2, "mass_kg = ", 'mass_kg = "abc" #'))
    with pytest.raises(ParameterError, match=r"contact.exponent = 'abc': expected a number"):
        load_wireline("thesis_wireline", {"contact": {"exponent": "abc"}})


def _edited(tmp_path, source, old, new):
    text = source.read_text()
    assert old in text
    path = tmp_path / source.name
    path.write_text(text.replace(old, new, 1))
    return path


# ------------------------------------------------------------------------------ files
def test_binary_and_non_utf8_files_are_refused_and_a_bom_is_accepted(tmp_path):
    binary = tmp_path / "bha.toml"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR")
    with pytest.raises(ParameterError, match=r"bha.toml: not a text file \(byte 8 is NUL\)"):
        load_bha(binary)
    latin1 = tmp_path / "latin1.toml"
    latin1.write_bytes(THESIS_BHA_FILE.read_bytes() + "# r\xe9sum\xe9\n".encode("latin-1"))
    with pytest.raises(ParameterError, match=r"latin1.toml: not UTF-8 text \(byte \d+ = 0xe9\)"):
        load_bha(latin1)
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + THESIS_BHA_FILE.read_bytes())
    assert load_bha(bom) == load_bha(THESIS_BHA_FILE)      # the same BHA, field by field


@pytest.mark.parametrize("text, message", [
    ("", r"no data \(expected a header"),
    ("md_ft,inclination_deg,azimuth_deg\n", r"0 survey station\(s\) below the header; give at least 2"),
    ("md_ft,inclination_deg,azimuth_deg\n0,60,0\n", r"1 survey station\(s\) below the header"),
])
def test_empty_survey_csv_is_refused(tmp_path, text, message):
    survey = tmp_path / "survey.csv"
    survey.write_text(text)
    with pytest.raises(ParameterError, match=message):
        load_wireline("thesis_wireline", {"wellbore": {"survey_csv": str(survey)}})


@pytest.mark.parametrize("main, argv", [
    (rotor_stator.main, ["--mu", "0.1"]),
    (stick_slip_map.main, ["--rpm", "30:140:2", "--wob", "5e3:50e3:2"]),
])
def test_toml_syntax_errors_in_scenario_files_are_one_line(tmp_path, capsys, main, argv):
    bad = tmp_path / "bad.toml"
    bad.write_text("[rotor]\nmass_kg = = 3\n")
    err = one_line_exit_2(main, argv + ["--scenario", str(bad), "--out", str(tmp_path / "out")], capsys)
    assert "bad.toml: not valid TOML" in err and "line 2" in err
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------ booleans and integers
@pytest.mark.parametrize("overrides, message", [
    ({"tool_string": {"coated": "false"}}, r"tool_string.coated = 'false': must be true or false"),
    ({"cable": {"slack": "no"}}, r"cable.slack = 'no': must be true or false"),
    ({"centralizer": {"count": 2.7}}, r"centralizer.count = 2.7: must be an integer"),
    ({"wellbore": {"seed": 1.5}}, r"wellbore.seed = 1.5: must be an integer"),
    ({"centralizer": {"count": True}}, r"centralizer.count = True: must be an integer"),
])
def test_wireline_booleans_and_integers_are_not_coerced(overrides, message):
    with pytest.raises(ParameterError, match=message):
        load_wireline("thesis_wireline", overrides)


def test_wireline_true_and_integral_values_still_read():
    # the same scenario with the strict types given correctly: coated, and count 9.0 read as 9
    scenario = load_wireline("thesis_wireline", {"tool_string": {"coated": True}, "centralizer": {"count": 9.0}})
    assert scenario.tool_string.coated is True and scenario.tool_string.centralizer_count == 9


def test_thesis_torque_sign_must_be_a_boolean(tmp_path):
    with pytest.raises(ParameterError, match=r"thesis_torque_sign = 'no': must be true or false"):
        rs_diagram.load_scenario().with_changes(thesis_torque_sign="no")
    path = _edited(tmp_path, rs_diagram.THESIS_TABLE2, "[run]\n", '[run]\nthesis_torque_sign = "no"\n')
    with pytest.raises(ParameterError, match=r"run.thesis_torque_sign = 'no': must be true or false"):
        rs_diagram.load_scenario(path)


# ------------------------------------------------------------------------------ event accuracy
@pytest.mark.parametrize("value, message", [(0.0, "event_accuracy = 0: must be > 0"),
                                            (-1e-6, "event_accuracy = -1e-06: must be > 0"),
                                            (math.nan, "event_accuracy = nan: must be a finite number")])
def test_event_accuracy_is_validated_not_a_process_abort(value, message):
    scenario = rs_diagram.load_scenario().with_changes(mu=0.1, t_final=0.1)
    with pytest.raises(ParameterError, match=message):
        rs_diagram.run_rotor_stator(scenario, event_accuracy=value, progress=False)


# ------------------------------------------------------------------------------ plausibility limits
@pytest.mark.parametrize("main, argv, message", [
    (stick_slip_map.main, ["--rpm", "30:140:2", "--wob", "5e3:50e3:2", "--t-final", "1e9"],
     "--t-final 1e+09 s: valid range is (0, 10000] s"),
    (stick_slip_map.main, ["--rpm", "30:1e5:2", "--wob", "5e3:50e3:2"], "--rpm 100000 rpm: valid range is (0, 1000] rpm"),
    (rotor_stator.main, ["--mu", "0.1", "--omega", "1e6"], "--omega 1e+06 rad/s: valid range is (0, 1000] rad/s"),
    (rotor_stator.main, ["--mu", "0.1", "--accuracy", "10"], "--accuracy 10: valid range is (0, 0.01]"),
    (rotor_stator.main, ["--mu", "0.1", "--t-final", "1e9"], "--t-final 1e+09 s: valid range is (0, 10000] s"),
    (differential_sticking.main, ["--max-dp-psi", "1e308"], "--max-dp-psi = 1e+308 psi: valid range is (0, 30000] psi"),
    (wireline_study.main, ["--only", ","], "--only: give at least one run name"),
])
def test_implausible_cli_values_name_the_range(tmp_path, capsys, main, argv, message):
    err = one_line_exit_2(main, argv + ["--out", str(tmp_path / "out")], capsys)
    assert message in err
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------ --out
@pytest.mark.parametrize("make, message", [
    (lambda p: (p.write_text("data"), p)[1], "is a file, not a folder"),
    (lambda p: (p.write_text("data"), p / "run")[1], "is a file, not a folder"),
    (lambda p: (p.mkdir(), (p / "old.csv").write_text("1"), p)[2], "folder exists and is not empty"),
    (lambda p: "", "give an output folder"),
])
def test_bad_out_is_refused_before_a_run_starts(tmp_path, capsys, make, message):
    out = make(tmp_path / "taken")
    err = one_line_exit_2(rotor_stator.main, ["--mu", "0.1", "--out", str(out)], capsys)
    assert message in err
    assert not list(tmp_path.glob("**/timeseries.csv"))


# every CLI's minimal arguments; a new CLI must be added here (the test below checks the list is whole)
CLI_ARGUMENTS = {
    "campbell": [],
    "rotor-stator": ["--mu", "0.1"],
    "stick-slip-map": ["--rpm", "60:80:2", "--wob", "50e3:60e3:2"],
    "soft-string": ["--thesis"],
    "wireline-study": ["--quick"],
    "differential-sticking": [],
    "unbalance-response": [],
    "drillstring": ["--model", "lumped"],
}


def test_every_cli_is_in_the_out_check():
    from downhole_dynamics.cli import COMMANDS
    assert set(CLI_ARGUMENTS) == set(COMMANDS)


@pytest.mark.parametrize("command", sorted(CLI_ARGUMENTS))
@pytest.mark.parametrize("make, message", [
    (lambda p: (p.mkdir(), (p / "old.csv").write_text("1"), p)[2], "folder exists and is not empty"),
    (lambda p: (p.write_text("data"), p / "run")[1], "is a file, not a folder"),
])
def test_every_cli_refuses_a_taken_out_before_it_computes(tmp_path, capsys, command, make, message):
    import importlib
    from downhole_dynamics.cli import COMMANDS
    main = importlib.import_module(f"downhole_dynamics.analysis.{COMMANDS[command][0]}").main
    out = make(tmp_path / "taken")
    err = one_line_exit_2(main, CLI_ARGUMENTS[command] + ["--out", str(out)], capsys)
    assert message in err
    # nothing was computed: the taken folder holds only what was there
    assert sorted(p.name for p in tmp_path.rglob("*")) in (["old.csv", "taken"], ["taken"])
