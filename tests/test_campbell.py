"""Campbell analysis: CLI contract, solver agreement, tracking through crossings,
critical speeds, whirl physics and the thesis BHA's mesh convergence."""

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from downhole_dynamics.analysis.campbell import (CAMPBELL_COLUMNS, CRITICAL_COLUMNS, MissedCrossingsWarning, campbell, converged_mesh,
                               main)
from downhole_dynamics.analysis.modal import DampedModeSolver, damped_modes, undamped_frequencies
from downhole_dynamics.bha import BHA, Bit, GaugeWellbore, GroundSpring, PointMass, Section, thesis_bha
from downhole_dynamics.conventions import AXIAL, LAT_Y, LAT_Z, SPIN, TILT_Y, TILT_Z
from downhole_dynamics.fem import assemble, cowper_shear_coefficient
from downhole_dynamics.units import RPM
from downhole_dynamics.validation import ParameterError
from reference.timoshenko_beam import natural_frequencies

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, str(ROOT / "analysis" / "campbell.py")]


def run_cli(*args):
    return subprocess.run(CLI + list(args), capture_output=True, text=True, timeout=600)


def read_csv(path):
    with open(path, newline="") as handle:
        reader = csv.DictReader(handle)
        return reader.fieldnames, list(reader)


def independent_crossing_counts(bha, orders, top_rpm):
    """Crossings each line k must have below ``top_rpm``, counted without the Campbell sweep: a mode
    whose frequency lies below the line's top, k * top_rpm / 60, starts above the line at 0 rpm and
    crosses it once. Lateral modes (a forward and a backward one per bending shape, nearly
    spin-independent here): the undamped non-spinning lateral frequencies. Axial and torsional modes
    (spin-independent): the damped frequencies of the axial and torsional coordinates, dense solve.
    On 0.8 m elements (252): those frequencies are within 1e-4 of converged, and the mode nearest a
    line's top is 0.5 % from it."""
    model = assemble(bha, max_element_length=0.8, supports="pinned")
    lateral = model.restrict([i for i in range(model.n) if model.T[i] % 6 not in (AXIAL, SPIN)])
    axial_torsional = model.restrict([i for i in range(model.n) if model.T[i] % 6 in (AXIAL, SPIN)])
    f_lateral = undamped_frequencies(lateral, 160)
    f_axial_torsional = damped_modes(axial_torsional, 0.0, 60, method="dense").frequency_hz
    assert f_lateral[-1] > max(orders) * top_rpm / 60 and f_axial_torsional[-1] > max(orders) * top_rpm / 60
    return {k: (int(np.sum(f_lateral < k * top_rpm / 60)), int(np.sum(f_axial_torsional < k * top_rpm / 60)))
            for k in orders}


def test_cli_defaults_write_the_three_files_and_find_every_crossing(tmp_path):
    out = tmp_path / "campbell"
    proc = run_cli("--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "warning" not in proc.stderr          # nothing missed, so no MissedCrossingsWarning
    fields, rows = read_csv(out / "campbell.csv")
    assert tuple(fields) == CAMPBELL_COLUMNS
    n_modes = max(int(r["mode"]) for r in rows)
    assert len(rows) == 41 * n_modes             # defaults: 0:200:41 rpm, every mode tracked at each
    assert {r["whirl"] for r in rows} <= {"forward", "backward", "mixed", "axial", "torsional"}
    assert float(rows[-1]["rpm"]) == 200.0
    fields, crit = read_csv(out / "critical_speeds.csv")
    assert tuple(fields) == CRITICAL_COLUMNS
    assert {r["excitation"] for r in crit} == {"1", "8"}   # 1X and the 8-blade bit's blade pass
    for r in crit:  # each crossing lies on its excitation line, below the top speed
        assert float(r["frequency_hz"]) == pytest.approx(int(r["excitation"]) * float(r["rpm"]) / 60, rel=1e-6)
        assert 0 < float(r["rpm"]) < 200
    # every crossing below the top speed is there: as many per line as modes lie below its top
    expected = independent_crossing_counts(thesis_bha(), (1, 8), 200.0)
    for k, (n_lateral, n_axial_torsional) in expected.items():
        line = [r for r in crit if r["excitation"] == str(k)]
        assert sum(r["whirl"] in ("forward", "backward", "mixed") for r in line) == n_lateral
        assert sum(r["whirl"] in ("axial", "torsional") for r in line) == n_axial_torsional
    assert expected[8][0] > 60                  # more than the old default cap of 60 modes
    assert (out / "campbell.png").stat().st_size > 10_000
    assert (out / "speed_windows.csv").exists()


@pytest.mark.parametrize("args,message", [
    (["--rpm", "0:200"], "--rpm '0:200': expected START:STOP:N"),
    (["--rpm=-10:200:5"], "START = -10 rpm must be >= 0"),
    (["--rpm", "100:50:5"], "STOP must be greater than START"),
    (["--modes", "0"], "--modes 0: valid range is 1..500"),
    (["--excitation", "1,x"], "expected comma-separated integers"),
    (["--excitation", "0"], "orders must be >= 1"),
    (["no_such_file.toml"], "no_such_file.toml: No such file or directory"),
    (["--supports", "glued"], "invalid choice: 'glued'"),
])
def test_cli_bad_arguments_exit_2_with_one_line(tmp_path, args, message):
    proc = run_cli(*args, "--out", str(tmp_path / "x"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert not (tmp_path / "x").exists()


def test_results_object_and_plot_labels():
    with pytest.warns(MissedCrossingsWarning):  # the small cap is deliberate (speed); it must say so
        result = campbell(thesis_bha(), rpm=np.linspace(0, 120, 7), n_modes=4)
    ax = result.plot()
    assert ax.get_xlabel() == "rotary speed (rpm)" and ax.get_ylabel() == "damped natural frequency (Hz)"
    assert result.frequency_hz.shape == (7, 4) and len(list(result.rows())) == 28


def test_projected_solver_equals_dense_on_the_thesis_bha():
    model = assemble(thesis_bha(), max_element_length=12.5, supports="pinned")
    dense, projected = DampedModeSolver(model, "dense"), DampedModeSolver(model, "projected")
    projected.calibrate(200 * RPM, 16)
    for rpm in (0.0, 110.0, 200.0):
        a, b = dense.solve(rpm * RPM, 16), projected.solve(rpm * RPM, 16)
        # the projected basis is chosen for 1e-7 relative eigenvalue accuracy
        np.testing.assert_allclose(b.eigenvalues, a.eigenvalues, rtol=1e-6)
        assert list(a.whirl) == list(b.whirl)


def test_recalibrated_projected_solver_and_restricted_gyroscopic_matrix():
    model = assemble(thesis_bha(), max_element_length=12.5, supports="pinned")
    # a restricted model's G is the physical G's rows and columns it keeps
    full = assemble(thesis_bha(), max_element_length=12.5, supports="free")
    G_phys = full.gyroscopic_matrix()          # free supports: no DOF removed, T is None
    B = model.basis()
    np.testing.assert_array_equal(model.gyroscopic_matrix(), B.T @ G_phys @ B)
    # sized for 40 modes, then afresh for 16 on the bases it already has: still the dense answer
    dense, projected = DampedModeSolver(model, "dense"), DampedModeSolver(model, "projected")
    projected.calibrate(200 * RPM, 40)
    large = projected.basis_size
    projected.calibrate(200 * RPM, 16, fresh=True)
    assert projected.basis_size < large
    for rpm in (0.0, 200.0):
        np.testing.assert_allclose(projected.solve(rpm * RPM, 16).eigenvalues, dense.solve(rpm * RPM, 16).eigenvalues,
                                   rtol=1e-6)


def overhung_rotor(torsion=False):
    """Light cantilever shaft with a large disk at the tip: strong gyroscopics.

    With ``torsion`` the spin DOFs stay: the disk's torsional mode (18.4 Hz,
    independent of speed) is then crossed by the rising first forward mode."""
    disk = PointMass(node=11, mass=20.0, polar_inertia=0.8, transverse_inertia=0.45)
    section = Section(length=0.6, od=0.03, id=0.0, youngs_modulus=210e9, density=7850, elements=10, poisson_ratio=0.3)
    bha = BHA(sections=(section,), bit=Bit(od=0.03), wellbore=GaugeWellbore(diameter=0.3), point_masses=(disk,))
    model = assemble(bha, axial_preload=False)
    kinds = (LAT_Y, LAT_Z, TILT_Y, TILT_Z) + ((SPIN,) if torsion else ())
    keep = [i for i in range(model.n_phys) if i // 6 != 0 and i % 6 in kinds]
    return model.restrict(keep)


def test_tracking_keeps_identity_through_crossings():
    model = overhung_rotor(torsion=True)
    rpm = np.linspace(0, 40000, 81)
    with pytest.warns(MissedCrossingsWarning):  # the small cap is deliberate (speed); it must say so
        result = campbell(model, rpm, n_modes=4, excitations=(1,))
    f = result.frequency_hz
    # each tracked curve keeps one label over the whole sweep
    for j in range(4):
        assert len(set(result.whirl[:, j])) == 1, result.whirl[:, j]
    labels = list(result.whirl[0])
    torsional = labels.index("torsional")
    forward = labels.index("forward")
    # the torsional mode does not depend on spin; the forward one rises through it
    assert np.ptp(f[:, torsional]) < 1e-6 * f[0, torsional]
    assert (f[0, forward] - f[0, torsional]) * (f[-1, forward] - f[-1, torsional]) < 0
    # forward curves rise, backward curves fall (gyroscopic stiffening/softening)
    for j, label in enumerate(labels):
        if label in ("forward", "backward"):
            assert np.sign(f[-1, j] - f[0, j]) == (1 if label == "forward" else -1)
    # and stay smooth across the crossing (no jump to the neighbour curve)
    assert np.max(np.abs(np.diff(f[:, forward], 2))) < 0.05 * np.ptp(f[:, forward])


def test_critical_speed_of_overhung_rotor_matches_direct_solve():
    model = overhung_rotor()
    with pytest.warns(MissedCrossingsWarning):  # the small cap is deliberate (speed); it must say so
        result = campbell(model, np.linspace(0, 30000, 31), n_modes=2, excitations=(1,))
    crit = [c for c in result.critical_speeds() if c["whirl"] == "forward"][0]
    # synchronous forward whirl: the mode frequency at that speed equals the speed itself
    solver = DampedModeSolver(model, "dense")
    modes = solver.solve(crit["rpm"] * RPM, 4)
    forward = modes.frequency_hz[[i for i, w in enumerate(modes.whirl) if w == "forward"][0]]
    assert forward == pytest.approx(crit["rpm"] / 60, rel=1e-8)


def test_thesis_bha_backward_below_forward_when_spinning():
    with pytest.warns(MissedCrossingsWarning):  # the small cap is deliberate (speed); it must say so
        result = campbell(thesis_bha(), rpm=np.array([0.0, 200.0]), n_modes=10)
    assert set(result.whirl[-1]) == {"forward", "backward"}
    f, w = result.frequency_hz[-1], result.whirl[-1]
    for j in range(0, 10, 2):  # pairs of one bending shape
        pair = {w[j]: f[j], w[j + 1]: f[j + 1]}
        assert pair["backward"] < pair["forward"]


def test_thesis_bha_mesh_convergence_and_default_mesh():
    bha = thesis_bha()
    h, change = converged_mesh(bha, 10)
    assert change < 1e-3

    def f10(length):
        f = undamped_frequencies(assemble(bha, max_element_length=length, supports="pinned"), 20)
        return f[f > 1e-4 * f.max()][:10]

    reference = f10(h / 4)
    default_error = np.max(np.abs(f10(h) - reference) / reference)
    thesis_error = np.max(np.abs(f10(200 / 6) - reference) / reference)
    assert default_error < 5e-3          # the 0.5%; measured ~1e-5
    assert thesis_error > 5e-2           # FEM_BHA.m's 6 elements are far from converged
    errors = [np.max(np.abs(f10(length) - reference) / reference) for length in (200 / 6, 200 / 12, 200 / 24, h)]
    assert np.all(np.diff(errors) < 0)


def test_unstable_assembly_is_refused():
    # free-free with the WOB on its free bottom end: unstable, the message says why
    with pytest.raises(Exception, match="unstable under its static axial load"):
        campbell(thesis_bha(), rpm=[0.0, 10.0], n_modes=4, supports="free")


def test_main_returns_zero(tmp_path):
    assert main(["--rpm", "0:100:3", "--modes", "2", "--out", str(tmp_path)]) == 0


# --- rigid-body modes, mode count, refinement limits (issue 15) ----------------------------


def free_free_beam(elements=40):
    """Slender steel tube, no supports, no drill pipe: six rigid-body modes."""
    section = Section(length=10.0, od=0.05, id=0.03, youngs_modulus=210e9, density=7850, elements=elements,
                      poisson_ratio=0.3)
    return BHA(sections=(section,), bit=Bit(od=0.05), wellbore=GaugeWellbore(diameter=0.2))


def test_free_free_beam_has_no_rigid_body_critical_speeds():
    bha = free_free_beam()
    s = bha.sections[0]
    # exact free-free Timoshenko frequency (transfer matrix of the continuous equations)
    kappa = float(cowper_shear_coefficient(s.poisson_ratio, s.od, s.id))
    f1 = natural_frequencies(1, s.length, "free", "free", E=s.youngs_modulus, G=s.G, kappa=kappa, A=s.area,
                             I=s.second_moment, rho=s.density)[0] / (2 * np.pi)
    result = campbell(bha, rpm=np.linspace(0, 1.2 * 60 * f1, 25), excitations=(1,), supports="free",
                      axial_preload=False, max_element_length=0.25)
    assert result.info["n_rigid_eigenvalues"] > 0            # they were there, and left out
    assert result.frequency_hz[0, 0] == pytest.approx(f1, rel=2e-6)   # 40 elements (h^4): 2.6e-7 measured
    assert np.all(result.damping_ratio > -1e-9)             # no fake unstable (zeta = -1) mode
    crit = result.critical_speeds()
    assert crit, "the first bending pair crosses 1X below 1.2 f1"
    # the lowest critical speed is the first elastic pair's (gyroscopic split of a slender tube: ~1e-4)
    assert min(c["rpm"] for c in crit) == pytest.approx(60 * f1, rel=1e-3)


def test_rotor_on_springs_with_free_axial_and_spin_equals_its_lateral_model():
    """Two disks on y/z springs, axial and spin unrestrained (rigid): the lateral critical speeds
    are those of the same rotor with the axial and spin DOFs removed, to solver precision; the
    only other crossings are its elastic axial/torsional modes, none near 0 rpm."""
    disks = (PointMass(node=3, mass=30.0, polar_inertia=0.6, transverse_inertia=0.3),
             PointMass(node=7, mass=30.0, polar_inertia=0.6, transverse_inertia=0.3))
    springs = tuple(GroundSpring(node=n, dof="lateral", stiffness=5e6, damping=50.0) for n in (1, 9))
    section = Section(length=1.2, od=0.06, id=0.0, youngs_modulus=210e9, density=7850, elements=8, poisson_ratio=0.3)
    bha = BHA(sections=(section,), point_masses=disks, springs=springs)
    model = assemble(bha, axial_preload=False, supports="free")
    lateral = model.restrict([i for i in range(model.n_phys) if i % 6 not in (AXIAL, SPIN)])
    rpm = np.linspace(0, 30000, 31)
    full = campbell(model, rpm, excitations=(1,), method="dense")
    reference = campbell(lateral, rpm, excitations=(1,), method="dense")
    assert full.info["n_rigid_eigenvalues"] > 0
    a = [c for c in full.critical_speeds() if c["whirl"] not in ("axial", "torsional")]
    b = reference.critical_speeds()
    assert len(a) == len(b) > 0
    assert [c["whirl"] for c in a] == [c["whirl"] for c in b]
    np.testing.assert_allclose([c["rpm"] for c in a], [c["rpm"] for c in b], rtol=1e-8)
    assert min(c["rpm"] for c in full.critical_speeds()) > 1000      # no false "critical speed" near 0 rpm


def test_default_mode_count_finds_every_1x_crossing_and_a_cap_warns():
    bha = thesis_bha()
    rpm = np.linspace(0, 200, 41)
    auto = campbell(bha, rpm, excitations=(1,))
    forward = [c for c in auto.critical_speeds() if c["whirl"] == "forward"]
    # independent count: pinned lateral bending pairs below 200 rpm = 3.33 Hz (undamped, no spin)
    model = auto.model
    lateral = model.restrict([i for i in range(model.n) if model.T[i] % 6 in (LAT_Y, LAT_Z, TILT_Y, TILT_Z)])
    pairs = np.sum(undamped_frequencies(lateral, 80) < 200 / 60) // 2
    assert len(forward) == pairs == 16            # the 16 forward crossings below 200 rpm
    assert auto.info["missed_crossings"] == 0
    with pytest.warns(MissedCrossingsWarning) as caught:
        capped = campbell(bha, rpm, n_modes=10, excitations=(1,), max_element_length=auto.info["max_element_length_m"])
    missed = len(auto.critical_speeds()) - len(capped.critical_speeds())
    assert capped.info["missed_crossings"] == missed > 0
    assert f"n_modes = 10 stops short: at least {missed} crossing(s)" in str(caught[0].message)
    # the default's safety stop (500, the largest n_modes) warns too when it is hit; its count,
    # from a counting solve it also bounds, is a lower bound ("at least")
    with pytest.warns(MissedCrossingsWarning, match="safety stop max_auto_modes = 10 stops short: at least"):
        stopped = campbell(bha, rpm, excitations=(1,), max_auto_modes=10)
    assert stopped.n_modes == 10 and 0 < stopped.info["missed_crossings"] <= missed


def test_mesh_convergence_on_the_crossings_stops_at_the_first_halving_that_meets_it():
    """The thesis BHA's 1 N/m axial spring is an elastic mode on 258 elements but under the rigid
    threshold of the stiffer K of 516: counted per mesh it shifted the frequency lists by one, the
    spurious 98 % change forced a needless halving to 1,026 elements (returned change 2.6e-5)."""
    bha = thesis_bha()
    h, change = converged_mesh(bha, None, below_hz=8 * 200 / 60)
    # cubic elements: one halving divides the change by at most ~2^4, so a change below
    # tolerance / 20 would mean the refinement went a halving past the first one meeting it
    assert 1e-3 / 20 < change < 1e-3


def test_lumped_mass_refinement_stops_with_a_message():
    with pytest.raises(ParameterError, match="lumped mass converges like h\\^2"):
        converged_mesh(thesis_bha(), 38, mass="lumped", max_elements=200)


def test_too_large_mesh_is_refused_with_the_memory_it_needs():
    with pytest.raises(ParameterError, match=r"2000\d elements .* would need about [0-9.]+ GB"):
        assemble(thesis_bha(), max_element_length=0.01)


def test_cli_free_supports_without_preload_title_and_no_rigid_crossings(tmp_path):
    out = tmp_path / "free"
    proc = run_cli("--supports", "free", "--no-preload", "--rpm", "0:60:13", "--excitation", "1",
                   "--max-element-length", "12.5", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    _, crit = read_csv(out / "critical_speeds.csv")
    assert crit and min(float(r["rpm"]) for r in crit) > 1.0     # rigid modes gave 1e-8..0.002 rpm
    assert "free-free" in proc.stdout
    fields, windows = read_csv(out / "speed_windows.csv")
    assert {r["kind"] for r in windows} <= {"avoid", "use"}
