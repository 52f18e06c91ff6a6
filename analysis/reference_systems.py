"""Small reference systems with published or closed-form Lyapunov spectra.

They validate the stability tools (``analysis.lyapunov``, ``analysis.poincare``)
before those are trusted on the drilling models, as DynamicalSystems.jl's
predefined systems do. Each flow is a Drake LeafSystem, so the tools see it
exactly as they see a drilling diagram.

::

    Lorenz            3 states (x, y, z); float and AutoDiffXd (TemplateSystem)
    Rossler           3 states (x, y, z)
    ImpactOscillator  2 states (x, v): x'' + 2 zeta x' + x = A cos(omega t), a rigid
                      stop at x = gap with restitution r (ImpactGuard / ImpactReset)
    BouncingBall      2 states (h, v): h'' = -g above a floor h = 0, restitution r
    henon_map / henon_jacobian   the Henon map (a, b) = (1.4, 0.3)

Published spectra (Sprott, *Chaos and Time-Series Analysis*, 2003, table A.1,
and Wolf et al. 1985): Lorenz (10, 28, 8/3) 0.9056, 0, -14.5723; Rossler
(0.2, 0.2, 5.7) 0.0714, 0, -5.3943; Henon 0.41922, -1.62319 (per iteration).

Each flow also gives ``jacobian(context)`` (df/dx in closed form), which
``analysis.lyapunov`` uses instead of AutoDiff or finite differences; a test
checks the two agree. The two impact systems implement the hybrid protocol ``analysis.lyapunov``
reads: ``guard_values``, ``event_count`` and ``event_reset`` (the reset's
state and Jacobian at the pre-impact context).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem, LeafSystem_, UnrestrictedUpdateEvent, WitnessFunctionDirection
from pydrake.systems.scalar_conversion import TemplateSystem

from downhole_dynamics.validation import check_nonnegative, check_positive, check_range

__all__ = ["Lorenz", "Rossler", "ImpactOscillator", "BouncingBall", "henon_map", "henon_jacobian",
           "LORENZ_SPECTRUM", "ROSSLER_SPECTRUM", "HENON_SPECTRUM"]

LORENZ_SPECTRUM = (0.9056, 0.0, -14.5723)     # 1/s, sigma 10, rho 28, beta 8/3
ROSSLER_SPECTRUM = (0.0714, 0.0, -5.3943)     # 1/s, a = b = 0.2, c = 5.7
HENON_SPECTRUM = (0.41922, -1.62319)          # per iteration, a = 1.4, b = 0.3


@TemplateSystem.define("Lorenz_", T_list=[float, AutoDiffXd])
def Lorenz_(T):
    class Impl(LeafSystem_[T]):
        """Lorenz flow; ``output``: none. Parameters sigma, rho, beta."""

        def _construct(self, sigma=10.0, rho=28.0, beta=8.0 / 3.0, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.parameters = (float(sigma), float(rho), float(beta))
            self.DeclareContinuousState(3)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, *other.parameters, converter=converter)

        def DoCalcTimeDerivatives(self, context, derivatives):
            state = context.get_continuous_state_vector()
            x, y, z = state[0], state[1], state[2]      # indexing: no numpy array per call
            sigma, rho, beta = self.parameters
            out = derivatives.get_mutable_vector()
            out.SetAtIndex(0, sigma * (y - x))
            out.SetAtIndex(1, x * (rho - z) - y)
            out.SetAtIndex(2, x * y - beta * z)

        def jacobian(self, context):
            """df/dx at the context's state (analysis.lyapunov's analytic path)."""
            state = context.get_continuous_state_vector()
            x, y, z = state[0], state[1], state[2]
            sigma, rho, beta = self.parameters
            return np.array([[-sigma, sigma, 0.0], [rho - z, -1.0, -x], [y, x, -beta]])

    return Impl


Lorenz = Lorenz_[None]


class Rossler(LeafSystem):
    """Rossler flow x' = -y - z, y' = x + a y, z' = b + z (x - c)."""

    def __init__(self, a=0.2, b=0.2, c=5.7):
        super().__init__()
        self.parameters = (float(a), float(b), float(c))
        self.DeclareContinuousState(3)

    def DoCalcTimeDerivatives(self, context, derivatives):
        state = context.get_continuous_state_vector()
        x, y, z = state[0], state[1], state[2]
        a, b, c = self.parameters
        out = derivatives.get_mutable_vector()
        out.SetAtIndex(0, -y - z)
        out.SetAtIndex(1, x + a * y)
        out.SetAtIndex(2, b + z * (x - c))

    def jacobian(self, context):
        """df/dx at the context's state (analysis.lyapunov's analytic path)."""
        state = context.get_continuous_state_vector()
        x, z = state[0], state[2]
        a, _, c = self.parameters
        return np.array([[0.0, -1.0, -1.0], [1.0, a, 0.0], [z, 0.0, x - c]])


class _RestitutionImpact:
    """Guard ``distance(x) -> 0`` from above, reset v+ = -r v- (shared by the two impact systems)."""

    restitution: float

    def _declare_impact(self):
        self.DeclareContinuousState(1, 1, 0)
        self.impacts_index = self.DeclareAbstractState(Value(0))       # impacts so far (diagnostic)
        self._impact = self.MakeWitnessFunction(
            "ImpactGuard", WitnessFunctionDirection.kPositiveThenNonPositive, self._distance,
            UnrestrictedUpdateEvent(self._on_impact))

    def DoGetWitnessFunctions(self, context):
        return [self._impact]

    def _on_impact(self, context, event, state):
        x_plus, _ = self.event_reset(context)
        state.get_mutable_continuous_state().get_mutable_vector().SetFromVector(x_plus)
        count = state.get_mutable_abstract_state(self.impacts_index)
        count.set_value(context.get_abstract_state(self.impacts_index).get_value() + 1)

    def event_reset(self, context):
        """ImpactReset at the pre-impact context: (x+, dx+/dx-) for (position, velocity)."""
        position, velocity = context.get_continuous_state_vector().CopyToVector()
        r = self.restitution
        return np.array([position, -r * velocity]), np.diag([1.0, -r])

    def max_step_hint(self, context):
        """0.9 of the predicted time to impact (diagrams.simulate's step-hint protocol)."""
        distance = self._distance(context)
        closing = -self._distance_rate(context)            # d(distance)/dt < 0 while approaching
        return 0.9 * distance / closing if distance > 0.0 and closing > 0.0 else None

    def event_count(self, context) -> int:
        """Impacts so far (the reset keeps the mode, so this marks each event)."""
        return context.get_abstract_state(self.impacts_index).get_value()

    def guard_values(self, context) -> dict:
        return {"ImpactGuard": self._distance(context)}


class ImpactOscillator(_RestitutionImpact, LeafSystem):
    """Harmonically forced oscillator against a rigid stop (nondimensional time).

    ``x'' + 2 zeta x' + x = amplitude cos(omega t)`` for x < gap; at x = gap the
    velocity is reversed and scaled by the restitution r. The exponents sum to
    -2 zeta (the flow's trace) plus 2 ln r per impact: the saltation matrix at
    an impact has determinant r^2 (derived in ``analysis.lyapunov``).
    """

    def __init__(self, zeta=0.05, amplitude=1.0, omega=2.5, gap=0.5, restitution=0.8):
        super().__init__()
        self.zeta = check_nonnegative("zeta", zeta)
        self.amplitude = float(amplitude)
        self.omega = check_positive("omega", omega)
        self.gap = float(gap)
        self.restitution = check_range("restitution", restitution, 0.0, 1.0, low_inclusive=False)
        self._declare_impact()

    def _distance(self, context):
        return self.gap - context.get_continuous_state_vector()[0]

    def _distance_rate(self, context):
        return -context.get_continuous_state_vector()[1]

    def DoCalcTimeDerivatives(self, context, derivatives):
        x = context.get_continuous_state_vector()
        position, velocity = x[0], x[1]
        acceleration = (-2.0 * self.zeta * velocity - position
                        + self.amplitude * math.cos(self.omega * context.get_time()))
        out = derivatives.get_mutable_vector()
        out.SetAtIndex(0, velocity)
        out.SetAtIndex(1, acceleration)

    def jacobian(self, context):
        """df/dx (constant between impacts)."""
        return np.array([[0.0, 1.0], [-1.0, -2.0 * self.zeta]])


class BouncingBall(_RestitutionImpact, LeafSystem):
    """A ball (height h, velocity v) under gravity g bouncing on a floor with restitution r."""

    def __init__(self, gravity=9.81, restitution=0.8):
        super().__init__()
        self.gravity = check_positive("gravity", gravity, "m/s^2")
        self.restitution = check_range("restitution", restitution, 0.0, 1.0, low_inclusive=False)
        self._declare_impact()

    def _distance(self, context):
        return context.get_continuous_state_vector()[0]

    def _distance_rate(self, context):
        return context.get_continuous_state_vector()[1]

    def DoCalcTimeDerivatives(self, context, derivatives):
        out = derivatives.get_mutable_vector()
        out.SetAtIndex(0, context.get_continuous_state_vector()[1])
        out.SetAtIndex(1, -self.gravity)

    def jacobian(self, context):
        """df/dx (constant between impacts)."""
        return np.array([[0.0, 1.0], [0.0, 0.0]])


def henon_map(state, a=1.4, b=0.3):
    """One iteration of the Henon map (x, y) -> (1 - a x^2 + y, b x)."""
    x, y = state
    return np.array([1.0 - a * x * x + y, b * x])


def henon_jacobian(state, a=1.4, b=0.3):
    x, _ = state
    return np.array([[-2.0 * a * x, 1.0], [b, 0.0]])
