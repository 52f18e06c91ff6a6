"""Sections, bifurcation diagrams, Lyapunov maps and the linear stability of steady drilling.

References: the steady response of a forced linear oscillator (closed form); a
harmonic oscillator's crossings of x = 0; the Floquet determinant of a
period-1 impacting orbit, exp(-2 zeta T) r^2 (Liouville between impacts, det S
= r^2 at the impact); the Drake diagram's own Jacobian for the linear
drilling model; and a nonlinear simulation for its growth rate.
"""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from downhole_dynamics.analysis.bifurcation import (bifurcation_diagram, decode_samples, encode_samples, impact_oscillator_cell,
                                  lyapunov_map)
from downhole_dynamics.analysis.drilling_stability import (PdcLinearModel, critical_wob, diagram_jacobian, linear_model,
                                                          pdc_linear_model, stability_map)
from downhole_dynamics.analysis.lyapunov import tangent_map
from downhole_dynamics.analysis.poincare import poincare_section, stroboscopic_section
from downhole_dynamics.analysis.reference_systems import ImpactOscillator
from downhole_dynamics.analysis.sweep import run_sweep
from downhole_dynamics.diagrams.axial_torsional import load_scenario
from downhole_dynamics.validation import ParameterError


def diagram_of(system):
    builder = DiagramBuilder()
    builder.AddSystem(system)
    return builder.Build()


class Harmonic(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareContinuousState(1, 1, 0)

    def DoCalcTimeDerivatives(self, context, derivatives):
        x, v = context.get_continuous_state_vector().CopyToVector()
        derivatives.get_mutable_vector().SetFromVector([v, -x])


def test_stroboscopic_section_of_a_linear_oscillator_is_its_steady_response():
    zeta, omega, amplitude = 0.2, 2.5, 1.0
    oscillator = ImpactOscillator(zeta=zeta, amplitude=amplitude, omega=omega, gap=100.0)   # never impacts
    section = stroboscopic_section(diagram_of(oscillator), 2 * np.pi / omega, 5, transient_periods=40,
                                   set_initial_conditions=lambda c: c.SetContinuousState([0.3, 0.0]),
                                   names=("x", "v"), accuracy=1e-10)
    # x_p = A [(1 - w^2) cos wt + 2 zeta w sin wt] / D, D = (1 - w^2)^2 + (2 zeta w)^2, at t = k T
    D = (1 - omega**2) ** 2 + (2 * zeta * omega) ** 2
    # the transient left after 40 periods: exp(-zeta * 40 T) = 2e-9
    np.testing.assert_allclose(section.column("x"), amplitude * (1 - omega**2) / D, atol=1e-7)
    np.testing.assert_allclose(section.column("v"), amplitude * 2 * zeta * omega**2 / D, atol=1e-7)
    assert section.tables()["section"]["time_s"].size == 5


def test_poincare_section_of_a_harmonic_oscillator():
    section = poincare_section(diagram_of(Harmonic()), lambda c: c.get_continuous_state_vector()[0], 20.0,
                               direction="positive", max_step_size=0.3, accuracy=1e-10,
                               set_initial_conditions=lambda c: c.SetContinuousState([1.0, 0.0]), names=("x", "v"))
    # x = cos t crosses zero upwards at t = 3 pi / 2 + 2 pi k with v = +1
    expected = 1.5 * np.pi + 2 * np.pi * np.arange(3)
    np.testing.assert_allclose(section.times, expected, atol=1e-7)
    np.testing.assert_allclose(section.column("v"), 1.0, atol=1e-7)
    np.testing.assert_allclose(section.column("x"), 0.0, atol=1e-7)
    with pytest.raises(ParameterError, match="direction"):
        poincare_section(diagram_of(Harmonic()), lambda c: 0.0, 1.0, direction="up")


def test_period_one_impacting_orbit_floquet_determinant():
    zeta, omega, r = 0.05, 0.8, 0.8
    oscillator = ImpactOscillator(zeta=zeta, omega=omega, gap=0.5, restitution=r)
    period = 2 * np.pi / omega
    section = stroboscopic_section(diagram_of(oscillator), period, 3, transient_periods=40, accuracy=1e-10,
                                   set_initial_conditions=lambda c: c.SetContinuousState([0.0, 0.0]))
    point = section.points[-1]
    np.testing.assert_allclose(section.points, np.tile(point, (3, 1)), atol=1e-7)     # period 1
    x, monodromy = tangent_map(diagram_of(ImpactOscillator(zeta=zeta, omega=omega, gap=0.5, restitution=r)),
                               period, accuracy=1e-10, max_step_size=period / 40,
                               set_initial_conditions=lambda c: (c.SetTime(section.times[-1]),
                                                                 c.SetContinuousState(point)))
    np.testing.assert_allclose(x, point, atol=1e-6)
    # count the impacts in one period of the orbit: det = exp(-2 zeta T) r^(2 impacts)
    from pydrake.systems.analysis import Simulator
    counter = ImpactOscillator(zeta=zeta, omega=omega, gap=0.5, restitution=r)
    simulator = Simulator(diagram_of(counter))
    context = simulator.get_mutable_context()
    context.SetTime(section.times[-1])
    context.SetContinuousState(point)
    context.SetAccuracy(1e-10)
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    simulator.get_mutable_integrator().set_maximum_step_size(period / 40)
    simulator.AdvanceTo(section.times[-1] + period)
    impacts = counter.event_count(counter.GetMyContextFromRoot(context))
    assert impacts == 2                    # this orbit hits the stop twice per forcing period
    assert np.linalg.det(monodromy) == pytest.approx(np.exp(-2 * zeta * period) * r ** (2 * impacts), rel=1e-5)
    assert np.max(np.abs(np.linalg.eigvals(monodromy))) < 1.0                            # a stable orbit


def test_bifurcation_diagram_tells_a_periodic_orbit_from_chaos():
    # omega = 2.8: the free response (amplitude 0.15) never reaches a stop at 0.5; at 0 it impacts chaotically
    result = bifurcation_diagram(impact_oscillator_cell, "gap", [0.0, 0.5],
                                 base={"omega": 2.8, "n_periods": 30, "transient_periods": 40})
    assert [row["status"] for row in result.rows] == ["done", "done"]
    chaotic, periodic = result.rows
    # the periodic orbit's section is one point, up to the transient left after 40 periods,
    # exp(-zeta t) = 1.1 % of the start's 0.2 offset; its exponents are both -zeta (the linear oscillator)
    assert np.ptp(decode_samples(periodic["section_x"])) < 0.005
    assert periodic["lambda_max_per_s"] == pytest.approx(-0.05, abs=0.01) and periodic["events"] == 0
    assert np.ptp(decode_samples(chaotic["section_x"])) > 0.1 and chaotic["lambda_max_per_s"] > 0
    x, y = result.points()
    assert x.size == y.size == 60 and result.quantity == "x"
    axes = result.plot()["bifurcation"].axes
    assert axes[-1].get_xlabel() == "gap" and "1/s" in axes[1].get_ylabel()


def _plane_cell(cell):
    # a stand-in with a known answer: lambda = a - b
    return {"lambda_max_per_s": cell["a"] - cell["b"], "section_q": encode_samples([cell["a"]])}


def _failing_cell(cell):
    raise ValueError("no")


def test_lyapunov_map_grid_is_laid_out_by_parameter_and_failures_are_rows():
    result = lyapunov_map(_plane_cell, "a", [0.0, 1.0, 2.0], "b", [0.5, 1.5])
    xs, ys, values = result.grid()
    np.testing.assert_array_equal(xs, [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(ys, [0.5, 1.5])
    np.testing.assert_allclose(values, xs[None, :] - ys[:, None])
    assert result.summary()["chaotic_cells"] == 3          # a - b > 0 at (1, .5), (2, .5), (2, 1.5)
    assert result.plot()["lyapunov_map"].axes[0].get_xlabel() == "a"
    rows = run_sweep(_failing_cell, [{"a": 1.0}]).rows
    assert rows[0]["status"] == "failed" and "ValueError" in rows[0]["error"]


def test_cells_refuse_unknown_keys_before_running():
    with pytest.raises(ParameterError, match="omgea"):
        impact_oscillator_cell({"omgea": 1.0})


# --------------------------------------------------------------------------- drilling
STRIBECK = load_scenario(bit="stribeck", study=True)


def test_linear_drilling_model_matches_the_diagram_jacobian():
    scenario = STRIBECK.with_changes(rpm=60, wob=80e3)
    expected = np.sort_complex(linear_model(scenario).eigenvalues())
    values = np.linalg.eigvals(diagram_jacobian(scenario))
    # the diagram adds three zero eigenvalues: table angle and speed (kinematic table) and the PI integral
    nonzero = np.sort_complex(values[np.abs(values) > 1e-6])
    assert np.sum(np.abs(values) <= 1e-6) == 3
    np.testing.assert_allclose(nonzero, expected, rtol=1e-5)


def test_gain_margin_is_one_at_the_critical_wob():
    wob = critical_wob(STRIBECK, 60)
    model = linear_model(STRIBECK.with_changes(rpm=60, wob=wob))
    assert abs(model.effective_damping) < 1e-2 * model.damping
    assert model.margins()["gain_margin"] == pytest.approx(1.0, rel=1e-3)
    # gain margin of k_b s / (J s^2 + c s + K) with k_b < 0 is c / |k_b| at the torsional frequency
    other = linear_model(STRIBECK.with_changes(rpm=60, wob=0.6 * wob))
    margins = other.margins()
    assert margins["gain_margin"] == pytest.approx(other.damping / abs(other.bit_speed_slope), rel=1e-6)
    assert margins["phase_crossover_rad_s"] == pytest.approx(margins["torsional_frequency_rad_s"], rel=1e-6)
    assert linear_model(STRIBECK.with_changes(rpm=60, wob=0.95 * wob)).growth_rate < 0
    assert linear_model(STRIBECK.with_changes(rpm=60, wob=1.05 * wob)).growth_rate > 0


def test_stability_map_boundary_separates_stable_from_unstable():
    result = stability_map([40, 80, 120], [30e3, 150e3, 300e3], STRIBECK)
    for j, boundary in enumerate(result.boundary_wob):
        below = result.wob < boundary
        assert np.all(result.growth_rate[below, j] < 0) and np.all(result.growth_rate[~below, j] > 0)
    assert result.plot()["stability_map"].axes[0].get_ylabel() == "weight on bit W0 (kN)"
    with pytest.raises(ParameterError, match="PDC"):
        pdc_linear_model(STRIBECK)


PDC = load_scenario(bit="pdc", study=True)


@pytest.mark.parametrize("rpm", [40, 100, 160])
def test_pdc_nyquist_count_agrees_with_the_roots_and_margins_with_python_control(rpm):
    """Two independent routes to stability of the delay model: the Nyquist count of 1 + L(j w)
    and the roots of chi(s) (Pade seeds refined by Newton); margins against control.margin."""
    import control
    model = linear_model(PDC.with_changes(rpm=rpm, wob=100e3))
    assert isinstance(model, PdcLinearModel)
    roots = model.eigenvalues()
    np.testing.assert_allclose(np.abs(model.characteristic(roots)), 0.0,
                               atol=1e-8 * np.abs(model._characteristic_derivative(roots)).max())
    assert model.unstable_root_count() == int(np.sum(roots.real > 0))
    margins = model.margins()
    gain_margin, phase_margin, _, _ = control.margin(model.loop())
    # both interpolate the same grid (0.2 rad of delay phase per point), linearly here, by
    # python-control's FRD spline there: they differ by 4e-5 at most (40 rpm); a wrong
    # crossing (another phase crossover) differs by O(1)
    assert margins["gain_margin"] == pytest.approx(gain_margin, rel=1e-3)
    assert margins["phase_margin_deg"] == pytest.approx(phase_margin, rel=1e-3)


def test_pdc_axial_mode_loses_stability_at_the_closed_form_damping():
    """Without the torsional coupling (v = 0) chi = T (X + K_w Delta): the axial mode of
    M s^2 + c_a s + K_w n (1 - e^{-s tau}) crosses the axis at s = j w* when
    M w*^2 = K_w n (1 - cos w* tau) and c_a = -K_w n sin(w* tau) / w* (tau w* in (pi, 2 pi))."""
    from scipy.optimize import brentq
    base = dataclasses.replace(linear_model(PDC.with_changes(rpm=100, wob=100e3)), depth_of_cut=0.0)
    M, n, Kw, tau = base.axial_mass, base.blades, base.cutting_force_per_depth, base.delay
    w = brentq(lambda w: M * w * w - Kw * n * (1 - math.cos(w * tau)), math.pi / tau, 2 * math.pi / tau)
    critical = -Kw * n * math.sin(w * tau) / w
    on_axis = dataclasses.replace(base, axial_damping=critical)
    root = on_axis.eigenvalues()[0]
    assert abs(root.real) < 1e-6 * w and abs(root.imag) == pytest.approx(w, rel=1e-8)
    assert dataclasses.replace(base, axial_damping=0.9 * critical).growth_rate > 0
    assert dataclasses.replace(base, axial_damping=1.1 * critical).growth_rate < 0


def test_pdc_model_without_cutting_is_the_torsional_string_with_velocity_weakening():
    model = dataclasses.replace(linear_model(PDC.with_changes(rpm=100, wob=100e3)), cutting_force_per_depth=0.0,
                                cutting_torque_per_depth=0.0)
    expected = np.roots([model.spin_inertia, model.effective_damping, model.pipe_stiffness])
    assert model.growth_rate == pytest.approx(expected.real.max(), rel=1e-8)
    assert model.friction_speed_slope < 0 and model.delay == pytest.approx(2 * np.pi / (8 * 100 * np.pi / 30))


def test_pdc_stability_map_marks_the_cells_with_unstable_roots():
    result = stability_map([60, 160], [60e3, 200e3], PDC)
    for i, wob in enumerate(result.wob):
        for j, rpm in enumerate(result.rpm):
            count = linear_model(PDC.with_changes(rpm=rpm, wob=wob)).unstable_root_count()
            assert (result.growth_rate[i, j] > 0) == (count > 0)
    figures = result.plot()
    assert "PDC" in figures["stability_map"].axes[0].get_title()
    assert figures["margins"].axes[0].get_ylabel() == "gain margin of the bit loop (-)"


@pytest.mark.parametrize("rpm, wob, t_final", [(100, 100e3, 2.0), (140, 200e3, 3.0)])
def test_pdc_simulation_grows_at_the_rightmost_root_of_the_delay_model(rpm, wob, t_final):
    """The nonlinear 2-DOF run with the PdcBit (its exact bottom-hole profile, no linearization),
    started 0.1 % off steady drilling: the axial speed oscillates at the rightmost root's
    frequency and grows (100 rpm) or decays (140 rpm) at its real part. Leaving out the delay's
    dependence on the spin (v = 0) moves the 140 rpm root to -0.50 1/s, a third of the -1.45
    the run shows (at 100 rpm to 4.69, 5 % off)."""
    from downhole_dynamics.diagrams.axial_torsional import run_axial_torsional
    scenario = PDC.with_changes(rpm=rpm, wob=wob, speed_ratio=0.999)
    model = linear_model(scenario)
    root = model.eigenvalues()[0]
    res = run_axial_torsional(scenario, t_final, log_period=5e-4, progress=False)
    feed = model.depth_of_cut * model.speed / (2 * np.pi)
    y = res["bit_state.xdot"] - feed
    # peaks of the linear phase: past the start's transient, below 2 % of the feed speed
    peaks = [i for i in range(1, y.size - 1) if y[i] > y[i - 1] and y[i] >= y[i + 1] and res.t[i] > 0.3
             and abs(y[i]) < 0.02 * feed]
    assert len(peaks) >= 4
    times = res.t[peaks]
    # peaks sampled every 0.5 ms of a 9-10 Hz oscillation: growth to a few per cent, frequency to 0.5 %
    assert np.polyfit(times, np.log(y[peaks]), 1)[0] == pytest.approx(root.real, rel=0.05)
    assert 2 * np.pi / np.median(np.diff(times)) == pytest.approx(abs(root.imag), rel=0.01)


def _speed_envelope_growth(scenario, t_final):
    from downhole_dynamics.diagrams.axial_torsional import run_axial_torsional
    res = run_axial_torsional(scenario, t_final, log_period=1e-3, progress=False)
    deviation = res["bit_state.phidot"] - scenario.speed
    peaks = [i for i in range(1, deviation.size - 1)
             if deviation[i] > deviation[i - 1] and deviation[i] >= deviation[i + 1] and res.t[i] > 0.5]
    return np.polyfit(res.t[peaks], np.log(deviation[peaks]), 1)[0]


@pytest.mark.slow
@pytest.mark.parametrize("factor", [0.7, 1.3])
def test_simulated_speed_oscillation_grows_at_the_linear_rate(factor):
    """Nonlinear run on a flat formation, started 1 % off the steady speed: the torsional
    envelope grows (above the critical WOB) or decays (below) at the linear model's rate."""
    wob = factor * critical_wob(STRIBECK, 60)
    scenario = STRIBECK.with_changes(rpm=60, wob=wob)
    scenario = scenario.with_changes(bit=dataclasses.replace(scenario.bit, surface_amplitude=0.0), speed_ratio=0.99)
    predicted = linear_model(scenario).torsional_growth_rate
    # peaks sampled every 1 ms of a 5.9 Hz oscillation: the fitted rate is good to a few per cent
    assert _speed_envelope_growth(scenario, 3.0) == pytest.approx(predicted, rel=0.1)
    assert math.copysign(1.0, predicted) == (1.0 if factor > 1 else -1.0)


def test_readme_lyapunov_example_runs(capsys):
    import re
    from pathlib import Path
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = re.search(r"## Stability studies.*?```python\n(.*?)```", text, re.S).group(1)
    namespace = {}
    exec(compile(block, "README.md", "exec"), namespace)
    result = namespace["result"]
    # Lorenz's trace is constant: the sum of the three exponents is -(sigma + 1 + beta) to the tangent error
    assert result.exponents.sum() == pytest.approx(-(10 + 1 + 8 / 3), rel=2e-3)
    assert result.exponents[2] == pytest.approx(-14.5723, rel=0.02)
