"""Unbalance response: a Jeffcott rotor against its closed form (amplitude, phase,
peak speed, half-power amplification factor), the direct solve against the
undamped modal expansion, the gyroscopic peak at the Campbell forward critical
speed, and the CLI contract."""

import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from downhole_dynamics.analysis.campbell import MissedCrossingsWarning, campbell
from downhole_dynamics.analysis.unbalance_response import api684_required_margin, synchronous_response, unbalance_response
from downhole_dynamics.bha import (BHA, Bearing, GroundSpring, Imbalance, MudDamping, PointMass, Section, bha_from_dict,
                                   thesis_bha)
from downhole_dynamics.conventions import LAT_Y, LAT_Z
from downhole_dynamics.fem import assemble, cowper_shear_coefficient
from downhole_dynamics.units import RPM

ROOT = Path(__file__).resolve().parents[1]

# Jeffcott rotor: a 10 kg disk at the middle of a 1 m, 50 mm shaft of (almost) no mass,
# on two isotropic bearings, with a viscous damper on the disk
L, D, E, NU, DISK, K_BEARING = 1.0, 0.05, 2.1e11, 0.3, 10.0, 1e7
UNBALANCE, PHASE = 1e-3, 0.3


def jeffcott_stiffness():
    """Disk-node stiffness: Timoshenko shaft, pinned-pinned, mid load, in series with the two bearings."""
    area, inertia = math.pi * D**2 / 4, math.pi * D**4 / 64
    kappa = cowper_shear_coefficient(NU, D, 0.0)
    shaft = 1.0 / (L**3 / (48 * E * inertia) + L / (4 * kappa * E / (2 * (1 + NU)) * area))
    return 1.0 / (1.0 / shaft + 1.0 / (2 * K_BEARING))


def jeffcott_bha(damping):
    shaft = Section(length=L, od=D, id=0.0, youngs_modulus=E, density=1e-6, elements=2, poisson_ratio=NU)
    return BHA(sections=(shaft,), point_masses=(PointMass(node=2, mass=DISK),),
               springs=(GroundSpring(node=2, dof="lateral", damping=damping),),
               supports=(Bearing(node=1, kxx=K_BEARING, kyy=K_BEARING), Bearing(node=3, kxx=K_BEARING, kyy=K_BEARING)),
               imbalances=(Imbalance(node=2, unbalance=UNBALANCE, phase=PHASE),), name="Jeffcott rotor")


def jeffcott_closed_form(omega, k, c):
    """Complex y amplitude relative to the force direction: m e w^2 / (k - m w^2 + i c w)."""
    return UNBALANCE * omega**2 / (k - DISK * omega**2 + 1j * c * omega)


def test_jeffcott_amplitude_and_phase_match_closed_form():
    k = jeffcott_stiffness()
    omega_n = math.sqrt(k / DISK)
    c = 2 * 0.05 * math.sqrt(k * DISK)                     # 5 % damping
    rpm = np.linspace(0, 2.5 * omega_n / RPM, 301)
    result = unbalance_response(jeffcott_bha(c), rpm, nodes=[2], supports="free", axial_preload=False,
                                max_element_length=L / 2)
    expected = jeffcott_closed_form(rpm * RPM, k, c)
    # the shaft's 2e-9 kg and its shear-deformable stiffness are the only model terms: 1e-6 relative
    np.testing.assert_allclose(np.abs(result.y[:, 0]), np.abs(expected), rtol=1e-6, atol=1e-18)
    np.testing.assert_allclose(np.abs(result.z[:, 0]), np.abs(expected), rtol=1e-6, atol=1e-18)
    moving = rpm > 0
    np.testing.assert_allclose(np.radians(result.phase_deg("y")[moving, 0]), np.angle(expected[moving]), atol=1e-6)
    # circular forward orbit: z a quarter turn behind y, major = minor = |y|
    np.testing.assert_allclose(result.phase_deg("z")[moving, 0], result.phase_deg("y")[moving, 0], atol=1e-6)
    np.testing.assert_allclose(result.major_axis[:, 0], np.abs(expected), rtol=1e-6, atol=1e-18)
    # the absolute phase of y is the force's angle plus the closed-form lag
    np.testing.assert_allclose(np.angle(result.y[moving, 0] / expected[moving]), PHASE, atol=1e-6)


def test_jeffcott_peak_and_half_power_amplification_factor():
    k = jeffcott_stiffness()
    omega_n = math.sqrt(k / DISK)
    zeta = 0.02
    c = 2 * zeta * math.sqrt(k * DISK)
    rpm = np.linspace(0, 2 * omega_n / RPM, 201)
    result = unbalance_response(jeffcott_bha(c), rpm, nodes=[2], supports="free", axial_preload=False,
                                max_element_length=L / 2, operating_range=(0.5 * omega_n / RPM, 0.75 * omega_n / RPM))
    (peak,) = result.peaks()
    # unbalance forcing (~w^2): the peak is above omega_n, at omega_n / sqrt(1 - 2 zeta^2)
    assert peak["peak_rpm"] == pytest.approx(omega_n / math.sqrt(1 - 2 * zeta**2) / RPM, rel=1e-6)

    def closed(w):
        return abs(jeffcott_closed_form(w, k, c))
    w_peak = peak["peak_rpm"] * RPM
    level = closed(w_peak) / math.sqrt(2)
    low = brentq(lambda w: closed(w) - level, 0.5 * omega_n, w_peak)
    high = brentq(lambda w: closed(w) - level, w_peak, 1.5 * omega_n)
    assert peak["peak_amplitude_m"] == pytest.approx(closed(w_peak), rel=1e-6)
    assert peak["half_power_low_rpm"] == pytest.approx(low / RPM, rel=1e-6)
    assert peak["half_power_high_rpm"] == pytest.approx(high / RPM, rel=1e-6)
    assert peak["amplification_factor"] == pytest.approx(w_peak / (high - low), rel=1e-5)
    assert peak["amplification_factor"] == pytest.approx(1 / (2 * zeta), rel=0.05)   # the small-damping rule
    # AF 25 > 2.5: the critical above the operating range needs min(26, 10 + 17 (1 - 1/(AF - 1.5))) %
    af = peak["amplification_factor"]
    assert peak["required_margin_above_pct"] == pytest.approx(min(26, 10 + 17 * (1 - 1 / (af - 1.5))))
    assert peak["actual_margin_pct"] == pytest.approx(100 * (peak["peak_rpm"] / (0.75 * omega_n / RPM) - 1))
    assert peak["margin_ok"] == "yes"          # 33 % > 26 %
    closer = unbalance_response(jeffcott_bha(c), rpm, nodes=[2], supports="free", axial_preload=False,
                                max_element_length=L / 2, operating_range=(0.5 * omega_n / RPM, 0.8 * omega_n / RPM))
    assert closer.peaks()[0]["margin_ok"] == "no"   # 25 % < 26 %


def test_api684_margin_rules():
    assert api684_required_margin(2.4, True) == 0.0 and api684_required_margin(2.4, False) == 0.0
    assert api684_required_margin(3.0, True) == pytest.approx(0.17 * (1 - 1 / 1.5))
    assert api684_required_margin(100.0, True) == pytest.approx(0.16)          # capped
    assert api684_required_margin(100.0, False) == pytest.approx(0.26)         # capped


def test_direct_solve_equals_undamped_modal_expansion():
    """Without damping or gyroscopics U = sum_r phi_r phi_r^T F / (w_r^2 - W^2) over mass-normalized modes."""
    bha = thesis_bha().with_changes(mud_damping=MudDamping(), drill_pipe=type(thesis_bha().drill_pipe)())
    model = assemble(bha, max_element_length=12.5, supports="pinned", gyroscopic=False)
    w2, phi = np.linalg.eigh(np.linalg.solve(np.linalg.cholesky(model.M), np.eye(model.n)) @ model.K @
                             np.linalg.solve(np.linalg.cholesky(model.M), np.eye(model.n)).T)
    L_inv = np.linalg.solve(np.linalg.cholesky(model.M), np.eye(model.n))
    modes = L_inv.T @ phi                                    # M-orthonormal: modes^T M modes = I
    speeds = np.array([5.0, 37.0, 111.0, 190.0]) * RPM
    direct = synchronous_response(model, bha.imbalances, speeds)
    for row, w in zip(direct, speeds):
        from downhole_dynamics.analysis.unbalance_response import unbalance_force
        f = model.to_generalized(unbalance_force(model, bha.imbalances, w))
        q = modes @ ((modes.T @ f) / (w2 - w**2))
        expansion = model.to_physical(q)
        np.testing.assert_allclose(row, expansion, rtol=1e-7, atol=1e-9 * np.abs(expansion).max())


def overhung_rotor():
    """Light cantilever shaft with a heavy disk at the tip on a lateral damper: strong gyroscopics."""
    disk = PointMass(node=11, mass=20.0, polar_inertia=0.8, transverse_inertia=0.45)
    section = Section(length=0.6, od=0.03, id=0.0, youngs_modulus=210e9, density=7850, elements=10, poisson_ratio=0.3)
    bha = BHA(sections=(section,), point_masses=(disk,), springs=(GroundSpring(node=11, dof="lateral", damping=5.0),),
              imbalances=(Imbalance(node=11, unbalance=1e-4),))
    model = assemble(bha, axial_preload=False)
    keep = [i for i in range(model.n_phys) if i // 6 != 0 and i % 6 in (LAT_Y, LAT_Z, 4, 5)]
    return model.restrict(keep)


def test_gyroscopic_peak_at_campbell_forward_critical_speed():
    model = overhung_rotor()
    with pytest.warns(MissedCrossingsWarning):  # the first pair is the one compared; it must say so
        crit = campbell(model, np.linspace(0, 30000, 31), n_modes=2, excitations=(1,)).critical_speeds()
    forward = [c["rpm"] for c in crit if c["whirl"] == "forward"][0]
    result = unbalance_response(model, np.linspace(0.8 * forward, 1.2 * forward, 81), nodes=[11])
    (peak,) = result.peaks()
    # light damping (zeta ~ 1e-3): the peak sits on the undamped-like forward critical speed
    assert peak["peak_rpm"] == pytest.approx(forward, rel=2e-3)
    # and no peak at the backward crossing: the unbalance does not excite backward whirl
    backward = [c["rpm"] for c in crit if c["whirl"] == "backward"]
    if backward:
        around = unbalance_response(model, np.linspace(0.9 * backward[0], 1.1 * backward[0], 41), nodes=[11])
        assert around.peaks() == []


def test_cli_writes_tables_and_plots(tmp_path):
    out = tmp_path / "unb"
    proc = subprocess.run([sys.executable, str(ROOT / "analysis" / "unbalance_response.py"), "--rpm", "1:60:60",
                           "--max-element-length", "12.5", "--operating", "40:60", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    with open(out / "peaks.csv", newline="") as handle:
        peaks = list(csv.DictReader(handle))
    assert peaks and {"peak_rpm", "amplification_factor", "required_margin_below_pct"} <= set(peaks[0])
    with open(out / "response.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 60 * 2          # nodes 6 (imbalance) and 7 (bit)
    assert (out / "bode.png").stat().st_size > 10_000 and (out / "polar.png").stat().st_size > 10_000


@pytest.mark.parametrize("args,message", [
    (["--unbalance", "6:x"], "NODE must be an integer"),
    (["--supports", "pinned"], "sits on a pinned support"),
    (["--unbalance", "99:0.1"], "node = 99"),
    (["--operating", "50:10"], "--operating '50:10'"),
    (["--rpm", "0:10:2"], "give at least 3 speeds"),
])
def test_cli_bad_arguments_exit_2_with_one_line(tmp_path, args, message):
    proc = subprocess.run([sys.executable, str(ROOT / "analysis" / "unbalance_response.py"), *args,
                           "--max-element-length", "20", "--out", str(tmp_path / "x")],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr


def test_bearing_table_in_a_file_without_bit_or_borehole():
    data = {"name": "machine rotor",
            "sections": [{"length_m": L, "od_mm": 1000 * D, "id_mm": 0.0, "youngs_modulus_GPa": 210.0,
                          "poisson_ratio": NU, "density_kg_m3": 1e-6, "elements": 2}],
            "point_masses": [{"node": 2, "mass_kg": DISK}],
            "supports": [{"node": 1, "kxx_N_m": K_BEARING, "kyy_N_m": K_BEARING},
                         {"node": 3, "kxx_N_m": K_BEARING, "kyy_N_m": K_BEARING, "cxx_N_s_m": 0.0}],
            "imbalances": [{"node": 2, "unbalance_kg_m": UNBALANCE, "phase_rad": PHASE}]}
    bha = bha_from_dict(data)
    assert bha.bit is None and bha.wellbore is None and len(bha.supports) == 2
    model = assemble(bha, axial_preload=False)
    # undamped: resonance of the closed-form stiffness
    w = 0.5 * math.sqrt(jeffcott_stiffness() / DISK)
    u = synchronous_response(model, bha.imbalances, [w])[0]
    expected = jeffcott_closed_form(w, jeffcott_stiffness(), 0.0) * np.exp(1j * PHASE)
    assert u[model.phys_dof(2, LAT_Y)] == pytest.approx(expected, rel=1e-6)
