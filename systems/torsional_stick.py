"""Exact stick mode for a torsional contact, embedded in the system that owns the spin DOF.

:class:`TorsionalStick` is not a LeafSystem of its own: the constraint
``phidot = 0`` must be enforced by the system whose state holds ``phidot``
(only that system's unrestricted update may zero it, and only its
derivatives know every torque on the DOF). So a structure (a lumped string,
the FE BHA at its bit node, a 1-DOF test oscillator) creates one
``TorsionalStick`` per contact and hands it three callables::

    speed(context)           -> phidot of the DOF (rad/s)
    holding_torque(context)  -> lambda: the torque the contact must resist to keep
                                the DOF at rest, given every other load (N m,
                                positive when the rest of the system drives it forward)
    capacity(context)        -> (forward, backward) >= 0: static torque the
                                contact can hold against forward / backward motion

Modes (abstract state of the host, the sign lives here, never ``sign(phidot)``)::

    sliding_positive (+1) --[SlipStopsGuard: phidot -> 0]--> stuck | sliding_negative
    sliding_negative (-1) --[SlipStopsGuard: -phidot -> 0]--> stuck | sliding_positive
    stuck            ( 0) --[BreaksForwardGuard: forward - lambda -> 0]--> sliding_positive
                          --[BreaksBackwardGuard: backward + lambda -> 0]--> sliding_negative

When slip stops, the reset sets ``phidot = 0`` exactly and chooses the next
mode from ``lambda`` against the capacities: stuck if
``-backward <= lambda <= forward``, else slip in the direction ``lambda``
pushes. In ``stuck`` the host integrates ``phidoubledot = 0`` and reports
``lambda`` as the contact torque. Loads that jump at other systems' events
(a bit leaving the bottom drops its capacity to zero) cannot be seen by a
witness, so a per-step check re-validates the mode at the start of every
step and breaks a stick whose torque is out of range.
"""

from __future__ import annotations

from typing import Callable

from pydrake.common.value import Value
from pydrake.systems.framework import EventStatus, UnrestrictedUpdateEvent, WitnessFunctionDirection


__all__ = ["TorsionalStick", "StuckBitString", "SLIDING_POSITIVE", "STUCK", "SLIDING_NEGATIVE", "MODE_NAMES"]

SLIDING_NEGATIVE, STUCK, SLIDING_POSITIVE = -1, 0, 1
MODE_NAMES = {SLIDING_POSITIVE: "sliding_positive", STUCK: "stuck", SLIDING_NEGATIVE: "sliding_negative"}
_MODE_BY_NAME = {name: mode for mode, name in MODE_NAMES.items()}


class TorsionalStick:
    """Stick/slip modes of one torsional contact of ``host`` (see module docstring).

    ``speed_index`` is the index of ``phidot`` in the host's continuous state
    vector; the stick reset writes 0 there.
    """

    def __init__(self, host, label: str, *, speed: Callable, holding_torque: Callable,
                 capacity: Callable, speed_index: int, initial: str = "sliding_positive",
                 per_step_check: bool = True, float_storage: bool = False):
        if initial not in _MODE_BY_NAME:
            raise ValueError(f"initial mode {initial!r}: must be one of {', '.join(_MODE_BY_NAME)}")
        self.host = host
        self.label = label
        self.speed = speed
        self.holding_torque = holding_torque
        self.capacity = capacity
        self.speed_index = int(speed_index)
        # float_storage: the mode code kept as a Value[float] (read back as the same int): Drake
        # copies the host's whole State before every unrestricted update, the per-step check's
        # included, and a Value[object] is copied through Python's copy.deepcopy (~1.5 us), a
        # Value[float] in C++ (Table 3, LumpedDrillstring: ~3 % of a run's CPU)
        self._stored = float if float_storage else int
        initial_mode = _MODE_BY_NAME[initial]
        self.mode_index = host.DeclareAbstractState(Value[float](float(initial_mode)) if float_storage
                                                    else Value(initial_mode))
        make = host.MakeWitnessFunction
        falls = WitnessFunctionDirection.kPositiveThenNonPositive
        self._forward_slip_stops = make(f"{label}: forward slip stops (SlipStopsGuard)", falls,
                                        self._forward_slip_witness, UnrestrictedUpdateEvent(self._on_slip_stops))
        self._backward_slip_stops = make(f"{label}: backward slip stops (SlipStopsGuard)", falls,
                                         self._backward_slip_witness, UnrestrictedUpdateEvent(self._on_slip_stops))
        self._breaks_forward = make(f"{label}: stick breaks forward (BreaksForwardGuard)", falls,
                                    self._forward_margin, UnrestrictedUpdateEvent(self._on_breaks_forward))
        self._breaks_backward = make(f"{label}: stick breaks backward (BreaksBackwardGuard)", falls,
                                     self._backward_margin, UnrestrictedUpdateEvent(self._on_breaks_backward))
        # per_step_check=False: a host with a per-step update of its own calls check_mode from it
        # (one Python callback per step instead of two; both read the context, write the state)
        if per_step_check:
            host.DeclarePerStepUnrestrictedUpdateEvent(self._check_mode)
        host.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)

    # ----------------------------------------------------------------- queries
    def direction(self, context) -> int:
        """+1 forward slip, 0 stuck, -1 backward slip."""
        return int(context.get_abstract_state(self.mode_index).get_value())

    def is_stuck(self, context) -> bool:
        return self.direction(context) == STUCK

    def mode_name(self, context) -> str:
        return MODE_NAMES[self.direction(context)]

    def get_modes(self, context) -> dict:
        return {self.label: self.mode_name(context)}

    def set_mode(self, context, name: str) -> None:
        """Set the mode in a context; zeroes phidot when stuck. (Simulator initialization
        then re-derives the mode from phidot: set phidot = 0 to start at rest.)"""
        mode = _MODE_BY_NAME[name]
        context.get_mutable_abstract_state(self.mode_index).set_value(self._stored(mode))
        if mode == STUCK:
            context.get_mutable_continuous_state_vector().SetAtIndex(self.speed_index, 0.0)

    def witnesses(self, context) -> list:
        mode = self.direction(context)
        if mode == SLIDING_POSITIVE:
            return [self._forward_slip_stops]
        if mode == SLIDING_NEGATIVE:
            return [self._backward_slip_stops]
        return [self._breaks_forward, self._breaks_backward]

    def guard_values(self, context) -> dict:
        """The active witness functions' values by guard name (for ``analysis.lyapunov``)."""
        mode = self.direction(context)
        if mode == SLIDING_POSITIVE:
            return {"SlipStopsGuard": self.speed(context)}
        if mode == SLIDING_NEGATIVE:
            return {"SlipStopsGuard": -self.speed(context)}
        return {"BreaksForwardGuard": self._forward_margin(context),
                "BreaksBackwardGuard": self._backward_margin(context)}

    # ------------------------------------------------------------ guards/resets
    def _forward_slip_witness(self, context) -> float:
        return self.speed(context)

    def _backward_slip_witness(self, context) -> float:
        return -self.speed(context)

    def _forward_margin(self, context) -> float:
        return self.capacity(context)[0] - self.holding_torque(context)

    def _backward_margin(self, context) -> float:
        return self.capacity(context)[1] + self.holding_torque(context)

    def _next_mode_at_rest(self, context) -> int:
        torque = self.holding_torque(context)
        forward, backward = self.capacity(context)
        if torque > forward:
            return SLIDING_POSITIVE
        if torque < -backward:
            return SLIDING_NEGATIVE
        return STUCK

    def _set(self, state, mode: int, zero_speed: bool) -> None:
        state.get_mutable_abstract_state(self.mode_index).set_value(self._stored(mode))
        if zero_speed:
            state.get_mutable_continuous_state().get_mutable_vector().SetAtIndex(self.speed_index, 0.0)

    def _on_slip_stops(self, context, event, state):
        self._set(state, self._next_mode_at_rest(context), zero_speed=True)

    def _on_breaks_forward(self, context, event, state):
        self._set(state, SLIDING_POSITIVE, zero_speed=False)

    def _on_breaks_backward(self, context, event, state):
        self._set(state, SLIDING_NEGATIVE, zero_speed=False)

    def _initialize(self, context, state):
        """Start in the mode the initial speed says: slipping its way, or, at rest,
        stuck unless the holding torque already exceeds a capacity."""
        speed = self.speed(context)
        mode = SLIDING_POSITIVE if speed > 0 else SLIDING_NEGATIVE if speed < 0 else self._next_mode_at_rest(context)
        state.get_mutable_abstract_state(self.mode_index).set_value(self._stored(mode))
        return EventStatus.Succeeded()

    def check_mode(self, context, state) -> None:
        """The per-step re-validation of a stick (see the module docstring), for a host that
        built this stick with ``per_step_check=False``."""
        self._check_mode(context, state)

    def _check_mode(self, context, state):
        if self.direction(context) == STUCK:
            mode = self._next_mode_at_rest(context)
            if mode != STUCK:
                self._set(state, mode, zero_speed=False)
                return EventStatus.Succeeded()
        # nothing changed: Drake then leaves the context as it is (no state write-back, no
        # cache invalidation; Table 3, 2 s: ~4 % less CPU, the same steps and events)
        return EventStatus.DidNothing()


class StuckBitString:
    """Mixin for a lumped string whose bit sticks torsionally (the 2-DOF
    :class:`~downhole_dynamics.systems.lumped_string.AxialTorsionalString` and the 4-DOF
    :class:`~downhole_dynamics.systems.single_rotor.SingleRotor`).

    The host sets ``self.stick`` (a :class:`TorsionalStick`), ``bit_wrench_port``,
    ``output_fields`` (with a ``state`` entry) and ``holding_torque(context)``; the
    mixin gives the witnesses, the simulate() protocol methods (``get_modes``,
    ``guard_values``) and the ``bit_torque`` output calculation."""

    def DoGetWitnessFunctions(self, context):
        return self.stick.witnesses(context)

    def get_modes(self, context) -> dict:
        return self.stick.get_modes(context)

    def guard_values(self, context) -> dict:
        return self.stick.guard_values(context)

    def _calc_bit_torque(self, context, output):
        if self.stick.is_stuck(context):
            output.SetFromVector([self.holding_torque(context)])
        else:
            output.SetFromVector([-self.bit_wrench_port.Eval(context)[3]])
