"""Lyapunov exponents against known values.

Damped oscillator x'' + 2 zeta w x' + w^2 x = 0 (underdamped): both exponents
are exactly -zeta w. Lorenz (sigma 10, rho 28, beta 8/3): the exponents sum
to the trace of the Jacobian, -(sigma + 1 + beta) = -13.667, at every
instant; the largest is 0.9056 (Sprott 2003) and needs long runs to settle.
"""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from downhole_dynamics.analysis.lyapunov import lyapunov_spectrum


class Lorenz(LeafSystem):
    def __init__(self, sigma=10.0, rho=28.0, beta=8.0 / 3.0):
        super().__init__()
        self.p = (sigma, rho, beta)
        self.DeclareContinuousState(3)

    def DoCalcTimeDerivatives(self, context, derivatives):
        x, y, z = context.get_continuous_state_vector().CopyToVector()
        s, r, b = self.p
        derivatives.get_mutable_vector().SetFromVector([s * (y - x), x * (r - z) - y, x * y - b * z])


class Oscillator(LeafSystem):
    def __init__(self, omega, zeta):
        super().__init__()
        self.omega, self.zeta = omega, zeta
        self.DeclareContinuousState(1, 1, 0)

    def DoCalcTimeDerivatives(self, context, derivatives):
        x, v = context.get_continuous_state_vector().CopyToVector()
        derivatives.get_mutable_vector().SetFromVector([v, -2 * self.zeta * self.omega * v - self.omega**2 * x])


def diagram_of(system):
    builder = DiagramBuilder()
    builder.AddSystem(system)
    return builder.Build()


def test_damped_oscillator_exponents_are_minus_zeta_omega():
    omega, zeta = 3.0, 0.05
    diagram = diagram_of(Oscillator(omega, zeta))
    result = lyapunov_spectrum(diagram, 20.0, n_exponents=2, renormalize_every=0.5,
                               set_initial_conditions=lambda c: c.SetContinuousState([1.0, 0.0]))
    # the finite-time estimate converges like 1/T (phase of the decay); 20 s = 9.5 periods
    np.testing.assert_allclose(result.exponents, [-zeta * omega, -zeta * omega], atol=0.01)


def test_lorenz_sum_and_largest_exponent():
    diagram = diagram_of(Lorenz())
    result = lyapunov_spectrum(diagram, 45.0, n_exponents=3, renormalize_every=0.2, transient=5.0,
                               set_initial_conditions=lambda c: c.SetContinuousState([1.0, 1.0, 20.0]),
                               accuracy=1e-7, max_step_size=0.02)
    assert result.exponents.sum() == pytest.approx(-(10 + 1 + 8 / 3), rel=1e-2)
    # 40 s of averaging: finite-time fluctuations of the largest exponent are ~10% (measured 0.7%)
    assert result.exponents[0] == pytest.approx(0.9056, rel=0.1)
    assert abs(result.exponents[1]) < 0.1                           # the flow direction: zero exponent
    ax = result.plot()
    assert ax.get_xlabel() == "time (s)"
