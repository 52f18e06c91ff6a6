"""Drilling metrics and the stick-slip map CLI.

The map must reproduce the thesis's qualitative trends (§6.2, conclusions):
low speed + high WOB -> stick-slip; higher speed stabilizes; low WOB -> bit
bounce. Four cells of the Stribeck-bit 2-DOF model show all three.
"""

import csv
import math

import numpy as np
import pytest

from downhole_dynamics.analysis import stick_slip_map
from downhole_dynamics.analysis._cli import run
from downhole_dynamics.analysis.drilling_metrics import (mechanical_specific_energy, mode_fraction, stick_slip_severity,
                                       time_mean)
from downhole_dynamics.diagrams.simulate import ModeEvent, SimulationResults


def test_time_mean_and_ssi_of_known_signals():
    t = np.sort(np.concatenate([np.linspace(0, 2, 2001), [0.3337, 1.2345]]))   # non-uniform samples
    speed = 10.0 + 4.0 * np.sin(2 * np.pi * t)
    # a whole number of periods: mean 10, SSI = (14 - 6) / (2 x 10) = 0.4 (sampling: 1e-5)
    assert time_mean(t, speed) == pytest.approx(10.0, abs=1e-6)
    assert stick_slip_severity(t, speed) == pytest.approx(0.4, abs=1e-5)
    assert time_mean(t, t, 0.5, 1.5) == pytest.approx(1.0, abs=1e-12)


def test_mode_fraction_uses_exact_event_times():
    t = np.linspace(0.0, 10.0, 11)
    events = [ModeEvent(2.5, "bit_spin", "sliding_positive", "stuck"), ModeEvent(3.25, "bit_spin", "stuck", "sliding_positive"),
              ModeEvent(7.0, "bit_spin", "sliding_positive", "stuck")]
    res = SimulationResults(t=t, signals={}, events=events, stats={}, modes={"bit_spin": ["sliding_positive"] * 11})
    # stuck during [2.5, 3.25] and [7, 10]
    assert mode_fraction(res, "bit_spin", "stuck") == pytest.approx((0.75 + 3.0) / 10.0, abs=1e-12)
    assert mode_fraction(res, "bit_spin", "stuck", 3.0, 8.0) == pytest.approx((0.25 + 1.0) / 5.0, abs=1e-12)


def test_mse_is_teale_formula():
    # 50 kN on a 4.25 in bit with 2 kN m at 120 rpm drilling 10 m/h
    radius, wob, torque, speed, rop = 0.10795, 50e3, 2e3, 4 * math.pi, 10 / 3600
    area = math.pi * radius ** 2
    expected = wob / area + 2 * math.pi * 2.0 * torque / (area * rop)   # N = 2 rev/s
    assert mechanical_specific_energy(wob, torque * speed, rop, radius) == pytest.approx(expected, rel=1e-12)
    assert mechanical_specific_energy(wob, torque * speed, 0.0, radius) == math.inf


@pytest.mark.parametrize("argv, message", [
    (["--rpm", "30:140:0", "--wob", "5e3:50e3:2"], "N = 0 must be >= 1"),
    (["--rpm", "30:140:2", "--wob", "5e3:50e3:0"], "N = 0 must be >= 1"),
    (["--rpm=-30:140:2", "--wob", "5e3:50e3:2"], "speeds must be > 0 rpm"),
    (["--rpm", "30:140:2", "--wob", "5e3:50e3:2", "--t-final", "0"], "--t-final 0: must be > 0 s"),
    (["--rpm", "30:140:2", "--wob", "5e3:50e3:2", "--transient", "1"], "--transient 1: must be in"),
    (["--rpm", "30:140:2", "--wob", "5e3:50e3:2", "--bit", "tricone"], "invalid choice: 'tricone'"),
    (["--rpm", "30", "--wob", "5e3:50e3:2"], "expected START:STOP:N"),
])
def test_bad_map_arguments_exit_2_with_one_line(argv, message, tmp_path, capsys):
    try:
        code = run(stick_slip_map.main, argv + ["--out", str(tmp_path)])
    except SystemExit as stop:       # argparse's own errors (our parser prints one line)
        code = stop.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "map.csv").exists()


@pytest.mark.slow
def test_map_reproduces_thesis_trends(tmp_path):
    # 2 x 2 cells on 2 worker processes: 30 and 140 rpm (thesis lumped run), 5 and 50 kN
    code = run(stick_slip_map.main, ["--bit", "stribeck", "--rpm", "30:140:2", "--wob", "5e3:50e3:2",
                                     "--t-final", "4", "--workers", "2", "--out", str(tmp_path)])
    assert code == 0
    assert (tmp_path / "map.png").stat().st_size > 10_000
    with open(tmp_path / "map.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0]) == stick_slip_map.COLUMNS
    assert all(r["status"] == "done" for r in rows)
    cell = {(float(r["rpm"]), float(r["wob_N"])): {k: float(r[k]) for k in stick_slip_map.METRICS} for r in rows}
    low_rpm_high_wob = cell[(30.0, 50e3)]
    # SSI falls as rpm rises at fixed WOB (negative friction slope fades with speed)
    assert low_rpm_high_wob["ssi"] > 0.3 > 10 * cell[(140.0, 50e3)]["ssi"]
    # SSI rises with WOB at fixed rpm (the friction torque scales with WOB)
    assert low_rpm_high_wob["ssi"] > 10 * cell[(30.0, 5e3)]["ssi"]
    # bounce at low WOB: the static compression W0 / K_c (0.75 mm) is below the response
    # to the 1 mm formation lobes at 140 rpm; at 50 kN (7.5 mm) the bit never lifts off
    assert cell[(140.0, 5e3)]["bounce_fraction"] > 0.05
    assert cell[(140.0, 50e3)]["bounce_fraction"] == 0.0
    # faster drilling at higher speed and WOB (ROP law eq. 51)
    assert cell[(140.0, 50e3)]["rop_m_per_h"] > low_rpm_high_wob["rop_m_per_h"] > 0
