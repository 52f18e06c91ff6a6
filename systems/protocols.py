"""What a LeafSystem of ours may offer the runners: the protocols
:func:`downhole_dynamics.diagrams.simulate.simulate` and the tangent-dynamics
analysis (:mod:`downhole_dynamics.analysis.lyapunov`) look for.

Each is a ``typing.Protocol`` checked at run time (``isinstance(system,
HybridModes)``): a system implements the methods, nothing to inherit. The
runners test every leaf system of a diagram against them, so a new model gets
an event log, step hints or named columns by defining the members below.

``NamedOutputs``       ``output_fields: dict[str, Sequence[str]]``
                       column names of each vector output port, by port name;
                       logged ports get columns ``"<label>.<field>"``.
``HybridModes``        ``get_modes(context) -> {label: mode_name}``
                       the hybrid mode of each contact/element the system owns,
                       read from its abstract state (names follow
                       :mod:`downhole_dynamics.conventions`, "Mode names");
                       simulate() compares them step to step for the event log
                       and the chatter guard.
``StepHints``          ``max_step_hint(context) -> float | None``
                       the longest next step the system wants (s), typically a
                       fraction (``STEP_HINT_FRACTION``) of the predicted time to
                       its next witness crossing; None: no limit.
``FallbackReport``     ``get_fallback_report(context) -> list[str]``
                       documented fallbacks the system took, for the results.
``GuardValues``        ``guard_values(context) -> {name: float}``
                       the values of its active witness functions; the
                       Lyapunov analysis differentiates them for the saltation
                       matrix of each event.
``EventCount``         ``event_count(context) -> int``
                       resets so far, for a reset that can leave the modes
                       unchanged (an impact with restitution).
``EventReset``         ``event_reset(context) -> (x_plus, jacobian)``
                       its own continuous state after the reset and the reset's
                       Jacobian; without it the reset is the identity.
``StepReport``         ``step_report(context, guards) -> (modes, guard values, step hint)``
                       what ``get_modes``, ``guard_values`` (only if ``guards``, else
                       None) and ``max_step_hint`` return (None for a member the
                       system lacks), in one call:
                       simulate() calls it once per accepted step instead of the
                       three (each a Python callback of a few microseconds, each
                       reading the same kinematics). The returned dicts are read,
                       never changed, so a system may return the same dict object
                       every step (a mode's dict built once). A system without it
                       is asked member by member.
"""

from __future__ import annotations

from typing import Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

__all__ = ["NamedOutputs", "HybridModes", "StepHints", "FallbackReport", "GuardValues", "EventCount",
           "EventReset", "StepReport"]


@runtime_checkable
class NamedOutputs(Protocol):
    """Column names of the vector output ports, by port name."""

    output_fields: Mapping[str, Sequence[str]]


@runtime_checkable
class HybridModes(Protocol):
    def get_modes(self, context) -> dict[str, str]:
        """The current mode of each contact/element the system owns, by label."""


@runtime_checkable
class StepHints(Protocol):
    def max_step_hint(self, context) -> float | None:
        """The longest next step the system wants (s); None for no limit."""


@runtime_checkable
class FallbackReport(Protocol):
    def get_fallback_report(self, context) -> list[str]:
        """Fallbacks the system took that the results must report."""


@runtime_checkable
class GuardValues(Protocol):
    def guard_values(self, context) -> dict[str, float]:
        """The values of the system's active witness functions, by name."""


@runtime_checkable
class EventCount(Protocol):
    def event_count(self, context) -> int:
        """The number of the system's resets so far."""


@runtime_checkable
class EventReset(Protocol):
    def event_reset(self, context) -> tuple[np.ndarray, np.ndarray]:
        """(own continuous state after the reset, the reset's Jacobian) at the pre-event context."""



@runtime_checkable
class StepReport(Protocol):
    def step_report(self, context, guards: bool) -> tuple[dict[str, str] | None, dict[str, float] | None,
                                                          float | None]:
        """(get_modes, guard_values if ``guards`` else None, max_step_hint) of this context, in one
        call (see the module docstring)."""
