"""Lyapunov spectra against published values, closed forms and conservation laws.

Published spectra (Sprott 2003, table A.1): Lorenz (10, 28, 8/3) 0.9056, 0,
-14.5723; Rossler (0.2, 0.2, 5.7) 0.0714, 0, -5.3943; Henon (1.4, 0.3)
0.41922, -1.62319. The sum of a flow's exponents is the time average of the
trace of its Jacobian (-13.667 for Lorenz at every instant); a map's is the
average log |det J| (ln 0.3 for Henon). At an impact with restitution r the
saltation matrix has determinant r^2, so a forced impact oscillator's exponents
sum to -2 zeta + 2 ln r x (its impact rate).

Finite-time spread, measured here (tangent method, 6 initial conditions,
T = 100 after a 5 s transient): Lorenz lambda_1 0.901 +- 0.030 (std). The
tolerances below are about 3 of those standard deviations; the old
two-trajectory settings (RK3, accuracy 1e-7, d0 1e-8) gave 1.178 at T = 110
and 1.023 at T = 210, outside them.
"""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from downhole_dynamics.analysis.lyapunov import (HybridEventError, lyapunov_spectrum, map_lyapunov_spectrum, saltation_matrix,
                               tangent_map)
from downhole_dynamics.analysis.reference_systems import (HENON_SPECTRUM, LORENZ_SPECTRUM, ROSSLER_SPECTRUM, BouncingBall,
                                        ImpactOscillator, Lorenz, Rossler, henon_jacobian, henon_map)
from downhole_dynamics.validation import ParameterError

LORENZ_TRACE = -(10 + 1 + 8 / 3)


def diagram_of(system):
    builder = DiagramBuilder()
    builder.AddSystem(system)
    return builder.Build()


class Oscillator(LeafSystem):
    def __init__(self, omega, zeta):
        super().__init__()
        self.omega, self.zeta = omega, zeta
        self.DeclareContinuousState(1, 1, 0)

    def DoCalcTimeDerivatives(self, context, derivatives):
        x, v = context.get_continuous_state_vector().CopyToVector()
        derivatives.get_mutable_vector().SetFromVector([v, -2 * self.zeta * self.omega * v - self.omega**2 * x])


def lorenz_start(context):
    context.SetContinuousState([1.0, 1.0, 20.0])


def test_damped_oscillator_exponents_are_minus_zeta_omega():
    omega, zeta = 3.0, 0.05
    result = lyapunov_spectrum(diagram_of(Oscillator(omega, zeta)), 20.0, n_exponents=2,
                               set_initial_conditions=lambda c: c.SetContinuousState([1.0, 0.0]))
    # the finite-time estimate converges like 1/T (phase of the decay); 20 s = 9.5 periods
    np.testing.assert_allclose(result.exponents, [-zeta * omega, -zeta * omega], atol=0.01)
    # the sum is the trace -2 zeta omega exactly (up to the tangent integration error)
    assert result.exponents.sum() == pytest.approx(-2 * zeta * omega, rel=1e-4)


def test_finite_difference_jacobian_matches_autodiff_and_closed_form():
    from downhole_dynamics.analysis.lyapunov import VectorField
    diagram = diagram_of(Lorenz())
    context = diagram.CreateDefaultContext()
    x = np.array([3.0, -2.0, 25.0])
    closed_form = np.array([[-10.0, 10.0, 0.0], [28.0 - x[2], -1.0, -x[0]], [x[1], x[0], -8.0 / 3.0]])
    for jacobian in ("analytic", "autodiff", "finite_difference"):
        field = VectorField(diagram, 3, jacobian, np.ones(3))
        assert (field.autodiff is not None) == (jacobian == "autodiff")
        assert (field.analytic is not None) == (jacobian == "analytic")
        np.testing.assert_allclose(field.jacobian(context, 0.0, x), closed_form, atol=1e-6)
    assert VectorField(diagram, 3, "auto", np.ones(3)).analytic is not None      # preferred when given


@pytest.mark.parametrize("system, state", [(Lorenz(), [-7.0, 4.0, 31.0]), (Rossler(), [2.0, -3.0, 0.7]),
                                           (ImpactOscillator(zeta=0.07), [-0.3, 1.1]), (BouncingBall(), [0.4, -2.0])])
def test_analytic_jacobians_of_the_reference_systems_agree_with_differentiation(system, state):
    """Each reference system's jacobian(context) against AutoDiff (Lorenz) or forward differences
    (relative error ~1e-8 of the entries): a wrong sign or entry is off by O(1)."""
    from downhole_dynamics.analysis.lyapunov import VectorField
    diagram = diagram_of(system)
    context = diagram.CreateDefaultContext()
    x = np.array(state, float)
    t = 0.37                               # the impact oscillator's forcing depends on time
    analytic = VectorField(diagram, x.size, "analytic", np.ones(x.size)).jacobian(context, t, x)
    reference = "autodiff" if isinstance(system, Lorenz) else "finite_difference"
    expected = VectorField(diagram, x.size, reference, np.ones(x.size)).jacobian(context, t, x)
    np.testing.assert_allclose(analytic, expected, rtol=1e-6, atol=1e-6)


def test_analytic_jacobian_is_refused_where_the_diagram_does_not_give_one():
    with pytest.raises(ParameterError, match="analytic"):
        lyapunov_spectrum(diagram_of(Oscillator(3.0, 0.05)), 1.0, jacobian="analytic")


def test_batched_propagators_and_gram_schmidt_give_the_per_step_rk4_and_householder_numbers():
    """The fast path (RK4 propagators stacked between QRs, Gram-Schmidt) must give the numbers
    of RK4 on the vectors step by step and numpy's QR, to round-off: same steps, same sums."""
    from downhole_dynamics.analysis import lyapunov as module
    rng = np.random.default_rng(1)
    vectors = rng.standard_normal((5, 3)) @ np.diag([1e3, 1.0, 1e-4])       # growth ratios of 1e7
    Q, R, growth = module._gram_schmidt(vectors)
    Q_ref, R_ref = np.linalg.qr(vectors)
    signs = np.sign(np.diag(R_ref))
    np.testing.assert_allclose(Q, Q_ref * signs, atol=1e-10)
    np.testing.assert_allclose(growth, np.log(np.abs(np.diag(R_ref))), rtol=1e-12)
    assert np.abs(Q.T @ Q - np.eye(3)).max() < 1e-14
    assert module._gram_schmidt(np.array([[1.0, 2.0], [0.0, 0.0]])) is None         # a vanished vector

    def run():
        return lyapunov_spectrum(diagram_of(Lorenz()), 5.0, n_exponents=3, transient=1.0, accuracy=1e-6,
                                 set_initial_conditions=lorenz_start, progress=False)
    fast = run()
    try:
        module._TangentMonitor.BATCH_UP_TO, module._GRAM_SCHMIDT_UP_TO = 0, 0
        step_by_step = run()
    finally:
        module._TangentMonitor.BATCH_UP_TO, module._GRAM_SCHMIDT_UP_TO = 12, 6
    assert fast.steps == step_by_step.steps
    np.testing.assert_allclose(fast.exponents, step_by_step.exponents, rtol=1e-9, atol=1e-11)


def test_lorenz_third_exponent_and_trace_sum():
    result = lyapunov_spectrum(diagram_of(Lorenz()), 30.0, n_exponents=3, transient=5.0, accuracy=1e-6,
                               set_initial_conditions=lorenz_start, progress=False)
    # the trace is constant, so the sum is exact up to the tangent integration error
    assert result.exponents.sum() == pytest.approx(LORENZ_TRACE, rel=2e-3)
    # lambda_3 fluctuates little (measured spread 0.02 at T = 100): 1 % at T = 30
    assert result.exponents[2] == pytest.approx(LORENZ_SPECTRUM[2], rel=0.01)
    assert abs(result.exponents[1]) < 0.1          # the flow direction
    assert np.all(result.standard_errors > 0) and result.blocks == 200      # t_final / 200 by default


@pytest.mark.slow
def test_lorenz_largest_exponent_matches_published_value():
    result = lyapunov_spectrum(diagram_of(Lorenz()), 100.0, n_exponents=3, transient=5.0, accuracy=1e-6,
                               set_initial_conditions=lorenz_start, progress=False)
    # 3 finite-time standard deviations at T = 100 (see the module docstring): 10 %
    assert result.exponents[0] == pytest.approx(LORENZ_SPECTRUM[0], rel=0.1)
    assert abs(result.exponents[0] - LORENZ_SPECTRUM[0]) < 3 * result.standard_errors[0]
    assert result.exponents.sum() == pytest.approx(LORENZ_TRACE, rel=1e-3)


@pytest.mark.slow
def test_rossler_spectrum_matches_published_values():
    result = lyapunov_spectrum(diagram_of(Rossler()), 300.0, n_exponents=3, transient=50.0, accuracy=1e-6,
                               progress=False,
                               set_initial_conditions=lambda c: c.SetContinuousState([1.0, 1.0, 0.0]))
    # measured spread at T = 300 over three starts: lambda_1 0.057-0.070 (block SE 0.015), lambda_3 0.3 %.
    # A tangent step not limited by |eig A| (Drake's 1.5 s steps) gave lambda_3 = -4.58: 15 % off.
    assert result.exponents[0] == pytest.approx(ROSSLER_SPECTRUM[0], abs=3 * result.standard_errors[0])
    assert 0 < result.exponents[0] and abs(result.exponents[1]) < 0.03
    assert result.exponents[2] == pytest.approx(ROSSLER_SPECTRUM[2], rel=0.02)


def test_two_trajectory_refuses_accuracy_not_far_below_d0():
    with pytest.raises(ParameterError, match="d0 / 100"):
        lyapunov_spectrum(diagram_of(Lorenz()), 10.0, method="two_trajectory", accuracy=1e-7, d0=1e-8,
                          set_initial_conditions=lorenz_start)


def test_henon_spectrum_matches_published_values():
    result = map_lyapunov_spectrum(henon_map, henon_jacobian, [0.1, 0.1], 20000, transient=100)
    # the map's |det J| = b everywhere: the sum is ln 0.3 to round-off
    assert result.exponents.sum() == pytest.approx(np.log(0.3), abs=1e-9)
    # block standard error 0.002 at 20,000 iterations: 1.5 % is 3 of them
    np.testing.assert_allclose(result.exponents, HENON_SPECTRUM, rtol=0.015)
    assert result.time_unit == "iteration"


def test_map_run_stops_when_tolerance_is_reached():
    result = map_lyapunov_spectrum(henon_map, henon_jacobian, [0.1, 0.1], 200000, transient=100,
                                   tolerance=0.01, block_iterations=500)
    assert result.converged
    assert np.all(result.standard_errors < 0.01)
    assert result.steps < 200000                     # it stopped early
    assert result.blocks >= 10


def test_flow_run_stops_when_tolerance_is_reached():
    result = lyapunov_spectrum(diagram_of(Oscillator(3.0, 0.05)), 200.0, n_exponents=2, block_time=2.0,
                               tolerance=0.01, set_initial_conditions=lambda c: c.SetContinuousState([1.0, 0.0]))
    assert result.converged and np.all(result.standard_errors < 0.01)
    assert 20.0 <= result.averaging_time < 200.0            # at least min_blocks = 10 blocks, then it stopped
    np.testing.assert_allclose(result.exponents, -0.15, atol=3 * 0.01)


def test_saltation_matrix_of_an_impact_maps_the_flow_and_has_determinant_r_squared():
    r, velocity, a_minus, a_plus = 0.7, 1.3, -0.4, 0.9
    S = saltation_matrix(np.diag([1.0, -r]), [velocity, a_minus], [-r * velocity, a_plus], [-1.0, 0.0])
    assert np.linalg.det(S) == pytest.approx(r ** 2, rel=1e-12)
    np.testing.assert_allclose(S @ [velocity, a_minus], [-r * velocity, a_plus], rtol=1e-12)
    with pytest.raises(HybridEventError, match="grazes"):
        saltation_matrix(np.eye(2), [0.0, 1.0], [0.0, 1.0], [1.0, 0.0])


def test_bouncing_ball_tangent_map_matches_closed_form():
    """Three bounces of a ball dropped from H: flights are [[1, tau], [0, 1]] and each impact
    at speed V is S = [[-r, 0], [g (1 + r) / V, -r]] (the saltation formula worked by hand)."""
    g, r, height, t_final = 9.81, 0.8, 1.0, 2.0
    x, phi = tangent_map(diagram_of(BouncingBall(g, r)), t_final, accuracy=1e-10, max_step_size=0.05,
                         set_initial_conditions=lambda c: c.SetContinuousState([height, 0.0]))

    def flight(tau):
        return np.array([[1.0, tau], [0.0, 1.0]])

    t = np.sqrt(2 * height / g)
    speed, expected = g * t, flight(t)
    bounces = 0
    while True:
        expected = np.array([[-r, 0.0], [g * (1 + r) / speed, -r]]) @ expected
        bounces += 1
        tau = 2 * r * speed / g
        if t + tau > t_final:
            break
        expected, t, speed = flight(tau) @ expected, t + tau, r * speed
    expected = flight(t_final - t) @ expected
    assert bounces == 3
    np.testing.assert_allclose(phi, expected, rtol=1e-6, atol=1e-8)
    assert np.linalg.det(phi) == pytest.approx(r ** (2 * bounces), rel=1e-6)


def _impact_oscillator_run(method, **options):
    oscillator = ImpactOscillator(zeta=0.05, amplitude=1.0, omega=2.8, gap=0.0, restitution=0.8)
    period = 2 * np.pi / oscillator.omega
    result = lyapunov_spectrum(diagram_of(oscillator), options.pop("periods", 60) * period, n_exponents=2,
                               method=method, transient=10 * period, max_step_size=period / 20,
                               set_initial_conditions=lambda c: c.SetContinuousState([0.0, 0.0]),
                               progress=False, **options)
    return oscillator, result


def test_impact_oscillator_exponents_obey_the_impact_sum_rule():
    oscillator, result = _impact_oscillator_run("tangent", accuracy=1e-8)
    impact_rate = result.events / result.averaging_time
    assert impact_rate > 0.3                         # this orbit impacts about once per period
    expected = -2 * oscillator.zeta + 2 * np.log(oscillator.restitution) * impact_rate
    # 1 %: leaving the saltation out (S = DR: ln r per impact) would be off by 35 %, S = I by 70 %
    assert result.exponents.sum() == pytest.approx(expected, rel=0.01)
    assert result.exponents[0] > 0.05                # chaotic: measured 0.16 +- 0.03


@pytest.mark.slow
def test_impact_oscillator_largest_exponent_agrees_with_two_trajectory_method():
    _, tangent = _impact_oscillator_run("tangent", accuracy=1e-9, periods=150)
    _, copies = _impact_oscillator_run("two_trajectory", accuracy=1e-11, d0=1e-7, renormalize_every=0.5,
                                       event_accuracy=1e-11, periods=150)
    spread = np.hypot(tangent.standard_errors[0], copies.standard_errors[0])
    assert abs(tangent.exponents[0] - copies.exponents[0]) < 3 * spread


class _SwitchesWithoutGuards(LeafSystem):
    """Switches its mode at x = 0.5 but publishes no guard_values."""

    def __init__(self):
        super().__init__()
        from pydrake.common.value import Value
        from pydrake.systems.framework import UnrestrictedUpdateEvent, WitnessFunctionDirection
        self.DeclareContinuousState(1)
        self.mode_index = self.DeclareAbstractState(Value(0))
        self.witness = self.MakeWitnessFunction(
            "reaches_half", WitnessFunctionDirection.kNegativeThenNonNegative,
            lambda c: c.get_continuous_state_vector()[0] - 0.5,
            UnrestrictedUpdateEvent(lambda c, e, s: s.get_mutable_abstract_state(self.mode_index).set_value(1)))

    def DoGetWitnessFunctions(self, context):
        return [self.witness] if context.get_abstract_state(self.mode_index).get_value() == 0 else []

    def get_modes(self, context):
        return {"switch": str(context.get_abstract_state(self.mode_index).get_value())}

    def DoCalcTimeDerivatives(self, context, derivatives):
        derivatives.get_mutable_vector().SetAtIndex(0, 1.0)


def test_mode_switch_without_guard_information_is_refused():
    with pytest.raises(HybridEventError, match="guard_values"):
        lyapunov_spectrum(diagram_of(_SwitchesWithoutGuards()), 2.0, max_step_size=0.1, progress=False)


def test_results_table_and_figure_have_units():
    result = lyapunov_spectrum(diagram_of(Oscillator(3.0, 0.05)), 5.0, n_exponents=2,
                               set_initial_conditions=lambda c: c.SetContinuousState([1.0, 0.0]))
    table = result.tables()["running_estimates"]
    assert set(table) == {"time_s", "lambda_1_per_s", "lambda_2_per_s"}
    ax = result.plot()["convergence"].axes[0]
    assert ax.get_xlabel() == "time (s)" and "1/s" in ax.get_ylabel()
    with pytest.raises(ParameterError, match="block_time"):
        lyapunov_spectrum(diagram_of(Oscillator(3.0, 0.05)), 5.0, block_time=10.0)


def test_autodiff_jacobian_uses_the_contexts_parameters():
    """A Context parameter set away from its default (here the drill-pipe stiffness kT of the
    Timoshenko BHA, a diagram without abstract state) must reach the AutoDiff Jacobian: it
    then equals the finite-difference one at that kT, and differs from the default-kT one
    by the spring's row (kT enters A only as -kT / J on the top spin DOF)."""
    from pydrake.systems.framework import DiagramBuilder

    from downhole_dynamics.analysis.lyapunov import VectorField
    from downhole_dynamics.bha import thesis_bha
    from downhole_dynamics.fem import assemble
    from downhole_dynamics.systems.timoshenko_bha import TimoshenkoBHA

    model = assemble(thesis_bha(), refine=1)
    builder = DiagramBuilder()
    bha = builder.AddSystem(TimoshenkoBHA(model))
    diagram = builder.Build()
    n = diagram.num_continuous_states()
    context = diagram.CreateDefaultContext()
    bha.set_drive_stiffness(bha.GetMyMutableContextFromRoot(context), 3.0 * model.drive_stiffness)
    x = 1e-3 * np.random.default_rng(5).standard_normal(n)
    ad = VectorField(diagram, n, "autodiff", np.ones(n)).jacobian(context, 0.0, x)
    fd = VectorField(diagram, n, "finite_difference", np.ones(n)).jacobian(context, 0.0, x)
    default = VectorField(diagram, n, "autodiff", np.ones(n)).jacobian(diagram.CreateDefaultContext(), 0.0, x)
    scale = np.abs(ad).max()
    assert np.abs(ad - fd).max() < 1e-6 * scale          # forward differences: ~1e-8 relative
    assert np.abs(ad - default).max() > 100 * np.abs(ad - fd).max()     # kT changes A far beyond that
