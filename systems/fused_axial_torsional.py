"""The 2-DOF PDC drilling diagram (TopDrive + AxialTorsionalString + PdcBit) as one LeafSystem.

Same physics, same kernels, one Python callback per derivative evaluation
instead of five (issue 18): the top drive's pipe and motor laws
(:func:`systems.top_drive.pipe_torques`, :func:`~systems.top_drive.table_rates`),
the PDC bit's laws and bottom-hole profile (:class:`systems.pdc_bit.PdcLaws`),
the exact stick (:class:`systems.torsional_stick.TorsionalStick`, hosted here)
and the string's two equations of motion::

    M xddot   = W0 - WOB - c_a xdot
    J phiddot = T_drive - TOB - c_m phidot        (slipping; 0 while stuck)

The composed diagram stays the way models are built; this system is what
``build_axial_torsional(scenario, fused=True)`` builds for a PDC scenario.
``tests/test_fused_axial_torsional.py`` checks the two give the same
derivatives, the same events and the same trajectory.

::

    FusedAxialTorsional
      state:   continuous (x, phi, xdot, phidot, table angle, table speed, speed-error
               integral), the diagram's order; discrete: the bottom-hole profile;
               abstract: the spin mode (TorsionalStick) and the contact mode
      outputs: the composed diagram's logged ports, with the same fields:
               rotary_table, drive_torque, pipe_energy (TopDrive energy), motor,
               state (x, phi, xdot, phidot), bit_torque, spin_mode,
               string_energy (string energy), bit_loads (PdcBit bit_loads)

Events, as in the composed diagram: witnesses ``SlipStopsGuard`` /
``BreaksForwardGuard`` / ``BreaksBackwardGuard`` (the stick) and
``LeavesBottomGuard`` / ``LandsGuard`` (the bit's depth of cut); one per-step
update writes the profile and re-checks the contact mode, the stick's own
per-step check re-validates a stick. Modes: ``bit_spin`` and ``bit``.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import (BasicVector, EventStatus, LeafSystem, UnrestrictedUpdateEvent,
                                       WitnessFunctionDirection)

from downhole_dynamics.bit_rock import PdcBitParams
from downhole_dynamics.guards import require_finite
from downhole_dynamics.systems._bit_base import CONTACT_NAMES, OFF_BOTTOM, ON_BOTTOM, BottomContactEvents
from downhole_dynamics.systems.borehole_contact import STEP_HINT_FRACTION
from downhole_dynamics.systems.lumped_string import AxialTorsionalStringParams
from downhole_dynamics.systems.pdc_bit import PdcBit, PdcLaws, ProfileStepError
from downhole_dynamics.systems.top_drive import TopDriveParams, motor_torque, pipe_torques, table_rates
from downhole_dynamics.systems.torsional_stick import TorsionalStick

__all__ = ["FusedAxialTorsional", "STATE_FIELDS"]

STATE_FIELDS = ("x", "phi", "xdot", "phidot", "table_angle", "table_speed", "speed_error_integral")
X, PHI, XDOT, PHIDOT, ANGLE, SPEED, INTEGRAL = range(7)


class FusedAxialTorsional(BottomContactEvents, LeafSystem):
    output_fields = {      # (copied per instance: "logged" is added in __init__)
        "rotary_table": ("angle", "speed"),
        "drive_torque": ("torque",),
        "pipe_energy": ("spring", "table_kinetic", "dissipation_rate"),
        "motor": ("torque", "power"),
        "state": ("x", "phi", "xdot", "phidot"),
        "bit_torque": ("torque",),
        "spin_mode": ("direction",),
        "string_energy": ("kinetic", "dissipation_rate"),
        "bit_loads": PdcBit.LOAD_FIELDS,
        "full_state": STATE_FIELDS,
    }
    SPEED_INDEX = PHIDOT

    def __init__(self, string: AxialTorsionalStringParams, top_drive: TopDriveParams,
                 bit: PdcBitParams, *, spin_label: str = "bit_spin", bit_label: str = "bit"):
        super().__init__()
        if not isinstance(string, AxialTorsionalStringParams):
            raise TypeError("string must be an AxialTorsionalStringParams")
        if not isinstance(top_drive, TopDriveParams):
            raise TypeError("top_drive must be a TopDriveParams")
        if not isinstance(bit, PdcBitParams):
            raise TypeError("bit must be a PdcBitParams")
        self.output_fields = dict(self.output_fields)
        self.string_params, self.top_params, self.bit_params = string, top_drive, bit
        self.bit_label = bit_label
        self.laws = PdcLaws(bit)
        self.profile = self.laws.profile
        self._gains = top_drive.gains
        self._controlled = top_drive.controller != "constant_speed"
        # the string's constants as floats, read once
        self._M, self._J = string.axial_mass, string.spin_inertia
        self._ca, self._cm = string.axial_damping, string.spin_damping
        self._W0 = top_drive.hook_load
        self.DeclareContinuousState(BasicVector([0.0, 0.0, 0.0, 0.0, 0.0, top_drive.speed, 0.0]))
        self.profile_index = self.DeclareDiscreteState(BasicVector(self.profile.flat(0.0, 0.0)))
        self.contact_index = self.DeclareAbstractState(Value(ON_BOTTOM))
        self.stick = TorsionalStick(self, spin_label, speed=lambda c: c.get_continuous_state_vector()[PHIDOT],
                                    holding_torque=self.holding_torque, capacity=self.capacity,
                                    speed_index=PHIDOT, per_step_check=False)   # checked in _record_step
        everything = {self.all_state_ticket()}
        state_only = {self.xc_ticket(), self.time_ticket()}  # and time: see CONTRIBUTING (a rejected RK5 step restores xc unnoticed)
        ports = {
            "rotary_table": (2, lambda c: self._state(c)[ANGLE:SPEED + 1], state_only),
            "drive_torque": (1, lambda c: [self._pipe(self._state(c))[1]], state_only),
            "pipe_energy": (3, self._pipe_energy, state_only),
            "motor": (2, self._motor, state_only),
            "state": (4, lambda c: self._state(c)[:4], state_only),
            "bit_torque": (1, self._bit_torque, everything),
            "spin_mode": (1, lambda c: [self.stick.direction(c)], everything),
            "string_energy": (2, self._string_energy, state_only),
            "bit_loads": (len(PdcBit.LOAD_FIELDS), lambda c: self.results(c)[6:], everything),
            "full_state": (7, self._state, state_only),
        }
        for name, (size, value, needs) in ports.items():
            self.DeclareVectorOutputPort(name, size, lambda c, o, value=value: o.SetFromVector(value(c)),
                                         prerequisites_of_calc=needs)
        # every logged port in one vector: one callback per logged sample instead of nine
        self.logged_ports = [name for name in ports if name != "full_state"]
        self.output_fields["logged"] = tuple(f"{name}.{field}" for name in self.logged_ports
                                             for field in self.output_fields[name])
        self.DeclareVectorOutputPort("logged", len(self.output_fields["logged"]), self._calc_logged,
                                     prerequisites_of_calc=everything)
        falls = WitnessFunctionDirection.kPositiveThenNonPositive
        self._leaves_bottom = self.MakeWitnessFunction(
            f"{bit_label}: leaves the bottom (LeavesBottomGuard)", falls, self.penetration,
            UnrestrictedUpdateEvent(self._on_leaves_bottom))
        self._lands = self.MakeWitnessFunction(
            f"{bit_label}: lands on the bottom (LandsGuard)", falls, lambda c: -self.penetration(c),
            UnrestrictedUpdateEvent(self._on_lands))
        self.DeclarePerStepUnrestrictedUpdateEvent(self._record_step)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize_bit)

    # ---------------------------------------------------------------- set up
    def set_table(self, context, angle: float, speed: float | None = None, integral: float = 0.0) -> None:
        """Initial table angle (rad), speed (rad/s, default the set speed) and PI integral."""
        state = context.get_mutable_continuous_state_vector()
        state.SetAtIndex(ANGLE, angle)
        state.SetAtIndex(SPEED, self.top_params.speed if speed is None else speed)
        state.SetAtIndex(INTEGRAL, integral)

    def set_string(self, context, x: float, phi: float, xdot: float, phidot: float) -> None:
        """Initial bit position (m), angle (rad), axial velocity (m/s) and spin speed (rad/s)."""
        state = context.get_mutable_continuous_state_vector()
        for index, value in zip((X, PHI, XDOT, PHIDOT), (x, phi, xdot, phidot)):
            state.SetAtIndex(index, value)

    def set_steady_drilling(self, context, angle: float, position: float, depth_of_cut: float) -> None:
        """The bottom of steady drilling (see :meth:`PdcBit.set_steady_drilling`)."""
        context.SetDiscreteState(self.profile_index, self.profile.steady(angle, position, depth_of_cut))

    def set_flat_bottom(self, context, angle: float, bottom: float) -> None:
        context.SetDiscreteState(self.profile_index, self.profile.flat(angle, bottom))

    # ---------------------------------------------------------------- queries
    @staticmethod
    def _state(context) -> list:
        return context.get_continuous_state_vector().value().tolist()

    def profile_data(self, context) -> np.ndarray:
        return context.get_discrete_state(self.profile_index).value()

    def _profile(self, context):
        """The profile for reading a few entries: the BasicVector itself, indexed entry by entry
        (the kernels take any indexable). value() builds a numpy view first (~3 us, several
        times the five entries a depth reads)."""
        return context.get_discrete_state(self.profile_index)

    def contact_mode(self, context) -> int:
        return context.get_abstract_state(self.contact_index).get_value()

    def _pipe(self, v):
        return pipe_torques(self.top_params, v[ANGLE], v[SPEED], v[PHI], v[PHIDOT])

    def penetration(self, context) -> float:
        """Depth of cut d (m, all blades) on the side the bit moves to; < 0 off bottom."""
        v = context.get_continuous_state_vector()
        return self.laws.depth(self._profile(context), v[PHI], v[X], self.stick.direction(context))

    def results(self, context) -> np.ndarray:
        """The bit's ``[wrench(6), loads...]`` (as PdcBit's cache)."""
        v = self._state(context)
        direction = self.stick.direction(context)
        d = self.laws.depth(self._profile(context), v[PHI], v[X], direction)
        return self.laws.results(self.contact_mode(context) == ON_BOTTOM, d, direction, v[PHI], v[PHIDOT], v[XDOT])

    def holding_torque(self, context) -> float:
        """Torque the rock must resist to keep the bit at rest (lambda)."""
        v = self._state(context)
        return self._pipe(v)[1] - self._cm * v[PHIDOT]

    def capacity(self, context) -> tuple[float, float]:
        if self.contact_mode(context) == OFF_BOTTOM:
            return 0.0, 0.0
        v = context.get_continuous_state_vector()
        return self.laws.capacity(True, self._profile(context), v[PHI], v[X])

    def get_modes(self, context) -> dict:
        return {**self.stick.get_modes(context), self.bit_label: CONTACT_NAMES[self.contact_mode(context)]}

    def guard_values(self, context) -> dict:
        depth = self.penetration(context)
        contact = ({"LeavesBottomGuard": depth} if self.contact_mode(context) == ON_BOTTOM
                   else {"LandsGuard": -depth})
        return {**self.stick.guard_values(context), **contact}

    def DoGetWitnessFunctions(self, context):
        contact = self._leaves_bottom if self.contact_mode(context) == ON_BOTTOM else self._lands
        return self.stick.witnesses(context) + [contact]

    # ---------------------------------------------------------------- dynamics
    def DoCalcTimeDerivatives(self, context, derivatives):
        # one callback: every law on Python floats (see the module docstring)
        x, phi, xdot, phidot, angle, speed, integral = context.get_continuous_state_vector().value().tolist()
        direction = context.get_abstract_state(self.stick.mode_index).get_value()
        _, drive, on_table = pipe_torques(self.top_params, angle, speed, phi, phidot)
        if context.get_abstract_state(self.contact_index).get_value() == ON_BOTTOM:
            d = self.laws.depth(context.get_discrete_state(self.profile_index), phi, x, direction)
            wob, tob = self.laws.wob_tob(d, direction, phidot)[:2]
        else:
            wob = tob = 0.0
        xddot = (self._W0 + -wob - self._ca * xdot) / self._M
        phiddot = 0.0 if direction == 0 else (drive + -tob - self._cm * phidot) / self._J
        rates = table_rates(self.top_params, self._gains, speed, integral, on_table)
        out = (xdot, phidot, xddot, phiddot) + rates
        if not math.isfinite(sum(out)):
            require_finite(self, context, out, names=STATE_FIELDS)
        derivatives.get_mutable_vector().SetFromVector(np.array(out))   # an array converts in a third of a tuple's time

    def max_step_hint(self, context) -> float | None:
        """The smaller of the string's slip-stop hint and the bit's lift-off / landing hint
        (the composed diagram's two hints, simulate() protocol)."""
        v = self._state(context)
        x, phi, xdot, phidot = v[:4]
        direction = self.stick.direction(context)
        data = self._profile(context)
        on_bottom = self.contact_mode(context) == ON_BOTTOM
        depth = self.laws.depth(data, phi, x, direction)
        hint = self.laws.step_hint(on_bottom, data, depth, direction, phi, phidot, xdot)
        if direction != 0 and direction * phidot > 0.0:
            tob = self.laws.wob_tob(depth, direction, phidot)[1] if on_bottom else 0.0
            phiddot = (self._pipe(v)[1] - tob - self._cm * phidot) / self._J
            closing = -direction * phiddot
            if closing > 0.0:
                slip_stop = STEP_HINT_FRACTION * direction * phidot / closing
                hint = slip_stop if hint is None or slip_stop < hint else hint
        return hint

    # ---------------------------------------------------------------- outputs
    def _calc_logged(self, context, output):
        # the nine ports' values from one state read (the ports' own callbacks, inlined)
        v = self._state(context)
        x, phi, xdot, phidot, angle, speed, integral = v
        top = self.top_params
        windup, drive, on_table = self._pipe(v)
        direction = self.stick.direction(context)
        d = self.laws.depth(self._profile(context), phi, x, direction)
        bit = self.laws.results(self.contact_mode(context) == ON_BOTTOM, d, direction, phi, phidot, xdot)
        slip = speed - phidot if top.damping_reference == "relative" else phidot
        kinetic = 0.5 * top.table_inertia * speed ** 2 if self._controlled else 0.0
        torque, _ = motor_torque(top, self._gains, speed, integral, on_table)
        rock = drive - self._cm * phidot if direction == 0 else -bit[3]
        values = [angle, speed, drive, 0.5 * top.pipe_stiffness * windup ** 2, kinetic,
                  top.pipe_damping * slip ** 2, torque, torque * speed, x, phi, xdot, phidot, rock, direction,
                  0.5 * self._M * xdot ** 2 + 0.5 * self._J * phidot ** 2,
                  self._ca * xdot ** 2 + self._cm * phidot ** 2]
        values.extend(bit[6:].tolist())
        output.SetFromVector(np.array(values))     # an array converts in a third of a list's time

    def _pipe_energy(self, context):
        v = self._state(context)
        windup = v[ANGLE] - v[PHI]
        relative = self.top_params.damping_reference == "relative"
        slip = v[SPEED] - v[PHIDOT] if relative else v[PHIDOT]
        kinetic = 0.5 * self.top_params.table_inertia * v[SPEED] ** 2 if self._controlled else 0.0
        return [0.5 * self.top_params.pipe_stiffness * windup ** 2, kinetic, self.top_params.pipe_damping * slip ** 2]

    def _motor(self, context):
        v = self._state(context)
        torque, _ = motor_torque(self.top_params, self._gains, v[SPEED], v[INTEGRAL], self._pipe(v)[2])
        return [torque, torque * v[SPEED]]

    def _bit_torque(self, context):
        if self.stick.is_stuck(context):
            return [self.holding_torque(context)]
        return [-self.results(context)[3]]

    def _string_energy(self, context):
        v = self._state(context)
        return [0.5 * self._M * v[XDOT] ** 2 + 0.5 * self._J * v[PHIDOT] ** 2,
                self._ca * v[XDOT] ** 2 + self._cm * v[PHIDOT] ** 2]

    # ---------------------------------------------------------------- events
    def consistent_contact(self, context, depth: float | None = None) -> int:
        """The contact mode the penetration's sign says (for jumps no witness sees)."""
        mode = self.contact_mode(context)
        depth = self.penetration(context) if depth is None else depth
        if mode == ON_BOTTOM and depth < 0.0:
            return OFF_BOTTOM
        if mode == OFF_BOTTOM and depth > 0.0:
            return ON_BOTTOM
        return mode

    def _initialize_bit(self, context, state):
        # contact from the initial penetration, the profile's record at the actual bit state
        mode = ON_BOTTOM if self.penetration(context) > 0.0 else OFF_BOTTOM
        state.get_mutable_abstract_state(self.contact_index).set_value(mode)
        v = self._state(context)
        data = self.profile.set_record(self.profile_data(context), context.get_time(), v[PHI], v[X],
                                       v[PHIDOT], v[XDOT])
        state.get_mutable_discrete_state().get_mutable_vector(self.profile_index).set_value(data)
        return EventStatus.Succeeded()

    def _record_step(self, context, state):
        self.stick.check_mode(context, state)      # the stick's per-step check (it reads the context only)
        x, phi, xdot, phidot = self._state(context)[:4]
        before = self.profile_data(context)
        try:
            data = self.profile.record(before, context.get_time(), phi, x, phidot, xdot)
        except ValueError as error:
            raise ProfileStepError(f"{self.get_name()!r} at t = {context.get_time():.9g} s: {error}") from None
        state.get_mutable_discrete_state().get_mutable_vector(self.profile_index).set_value(data)
        # the contact mode from the penetration before this write (as PdcBit's per-step check)
        mode = self.consistent_contact(context, self.laws.depth(before, phi, x, self.stick.direction(context)))
        if mode != self.contact_mode(context):
            state.get_mutable_abstract_state(self.contact_index).set_value(mode)
        return EventStatus.Succeeded()
