"""Top drive / rotary table driving the string through the drill-pipe torsional spring.

Thesis: the rotary table turns at constant speed omega and drives the top
of the string through the drill pipe's torsional stiffness kT_dp and
damping cT_dp, with the static load W0 at the top (FEM_Drillstring.m: F(4)
= kT_dp w t with KC(4,4) += kT_dp, CC(4,4) += cT_dp, F(1) = Wo; digest
§3.6). The pipe damping acts on the string-top speed against the ground in
the thesis code; ``damping_reference = "relative"`` makes it act on the
speed difference to the table instead (material damping of the pipe).

::

    TopDrive
      inputs:  string_top (angle, speed) of the DOF the drill-pipe spring drives
      outputs: rotary_table (angle, speed)     state only; the FE BHA's ``rotary_table`` input
               drive_torque (torque)           pipe spring + damper torque on the string top
               hook_load (force)               W0, down-hole positive, on the string top
               motor (torque, power)           motor torque on the table and its power
               energy (spring, table_kinetic, dissipation_rate)  pipe spring energy, table
                                               kinetic energy, power the pipe damper dissipates

Controllers (``controller``):

* ``constant_speed``: the table is kinematic, angle = omega t (thesis).
* ``pi``: a table of inertia J_t driven by a PI speed controller
  ``T_m = kp (omega - w_t) + ki int (omega - w_t)``, against the pipe torque,
  with an optional motor torque limit (integration stops while saturated).
* ``soft_torque``: the same PI loop tuned as an impedance-matched (soft
  torque / soft speed style) drive: ``kp = Z``, a damping rate matched to
  the pipe, so the drive absorbs torsional oscillation instead of
  reflecting it, and ``ki = J_t omega_s^2``, which cancels the table inertia
  at the stick-slip frequency omega_s.
  :func:`downhole_dynamics.analysis.soft_torque.soft_torque_tuning` computes
  both for a lumped string.

State: (table angle, table speed, speed-error integral); for ``constant_speed``
the speed stays omega and the integral 0.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem, NumericParameterIndex

from downhole_dynamics.guards import require_finite
from downhole_dynamics.validation import (ParameterError, check_choice, check_finite, check_nonnegative,
                                          check_positive)

__all__ = ["TopDrive", "TopDriveParams", "DriveOperatingPoint", "CONTROLLERS", "pipe_torques", "motor_torque", "table_rates"]

CONTROLLERS = ("constant_speed", "pi", "soft_torque")


@dataclasses.dataclass(frozen=True)
class TopDriveParams:
    """Top drive, drill-pipe spring and hook load. Thesis (Table 4, FEM code):
    120 rpm, kT_dp = 600 N m/rad, cT_dp = 500 N m s/rad (to ground), W0 = 50 kN."""

    speed: float = 4 * math.pi                 # omega, rad/s
    pipe_stiffness: float = 600.0              # kT_dp, N m/rad
    pipe_damping: float = 500.0                # cT_dp, N m s/rad
    damping_reference: str = "ground"          # "ground" (thesis code) | "relative" (to the table)
    hook_load: float = 50e3                    # W0, N (static load applied at the top, down-hole)
    controller: str = "constant_speed"
    table_inertia: float = 930.0               # J_t, kg m^2 (thesis lumped code J_rt)
    proportional_gain: float = 0.0             # kp, N m s/rad (pi)
    integral_gain: float = 0.0                 # ki, N m/rad (pi)
    soft_torque_impedance: float = 0.0         # Z, N m s/rad (soft_torque)
    soft_torque_frequency: float = 0.0         # omega_s, rad/s (soft_torque)
    motor_torque_limit: float = math.inf       # N m

    def __post_init__(self):
        check_finite("top_drive.speed", self.speed, "rad/s")
        check_positive("top_drive.pipe_stiffness", self.pipe_stiffness, "N m/rad")
        check_nonnegative("top_drive.pipe_damping", self.pipe_damping, "N m s/rad")
        check_choice("top_drive.damping_reference", self.damping_reference, ("ground", "relative"))
        check_nonnegative("top_drive.hook_load", self.hook_load, "N")
        check_choice("top_drive.controller", self.controller, CONTROLLERS)
        check_positive("top_drive.table_inertia", self.table_inertia, "kg m^2")
        check_nonnegative("top_drive.proportional_gain", self.proportional_gain, "N m s/rad")
        check_nonnegative("top_drive.integral_gain", self.integral_gain, "N m/rad")
        check_nonnegative("top_drive.soft_torque_impedance", self.soft_torque_impedance, "N m s/rad")
        check_nonnegative("top_drive.soft_torque_frequency", self.soft_torque_frequency, "rad/s")
        if not self.motor_torque_limit > 0:
            raise ParameterError(f"top_drive.motor_torque_limit = {self.motor_torque_limit:g} N m: must be > 0")
        if self.controller == "pi" and self.proportional_gain == 0 and self.integral_gain == 0:
            raise ParameterError("top_drive.controller = 'pi' needs proportional_gain > 0 or integral_gain > 0")
        if self.controller == "soft_torque" and not (self.soft_torque_impedance > 0 and
                                                     self.soft_torque_frequency > 0):
            raise ParameterError("top_drive.controller = 'soft_torque' needs soft_torque_impedance > 0 N m s/rad "
                                 "and soft_torque_frequency > 0 rad/s (see analysis.soft_torque.soft_torque_tuning)")

    @property
    def gains(self) -> tuple[float, float]:
        """(kp, ki) of the speed loop in use."""
        if self.controller == "soft_torque":
            return self.soft_torque_impedance, self.table_inertia * self.soft_torque_frequency ** 2
        return self.proportional_gain, self.integral_gain


def pipe_torques(params: TopDriveParams, angle: float, speed: float, top_angle: float,
                 top_speed: float) -> tuple[float, float, float]:
    """(spring windup, torque on the string top, torque on the table) of the drill pipe,
    the table at (``angle``, ``speed``), the string top at (``top_angle``, ``top_speed``).
    Shared by :class:`TopDrive` and the fused 2-DOF system."""
    windup = angle - top_angle
    spring = params.pipe_stiffness * windup
    if params.damping_reference == "relative":
        damper = params.pipe_damping * (speed - top_speed)
        return windup, spring + damper, spring + damper
    return windup, spring - params.pipe_damping * top_speed, spring


def motor_torque(params: TopDriveParams, gains: tuple[float, float], speed: float, integral: float,
                 on_table: float, set_speed: float | None = None) -> tuple[float, bool]:
    """Motor torque and whether it is saturated (the kinematic table: whatever the pipe takes);
    ``set_speed`` (rad/s) defaults to ``params.speed``."""
    if params.controller == "constant_speed":
        return on_table, False
    kp, ki = gains
    command = kp * ((params.speed if set_speed is None else set_speed) - speed) + ki * integral
    limit = params.motor_torque_limit
    if abs(command) > limit:
        return math.copysign(limit, command), True
    return command, False


def table_rates(params: TopDriveParams, gains: tuple[float, float], speed: float, integral: float,
                on_table: float, set_speed: float | None = None) -> tuple[float, float, float]:
    """d/dt of (table angle, table speed, speed-error integral); ``set_speed`` as in motor_torque."""
    if params.controller == "constant_speed":
        return speed, 0.0, 0.0
    torque, saturated = motor_torque(params, gains, speed, integral, on_table, set_speed)
    error = (params.speed if set_speed is None else set_speed) - speed
    # conditional integration: no windup while the motor saturates in the error's direction
    integrate = 0.0 if saturated and error * torque > 0 else error
    return speed, (torque - on_table) / params.table_inertia, integrate


class DriveOperatingPoint:
    """The drive's operating point (set speed, W0) as a numeric parameter ``_operating_index`` of
    the Context: TopDrive's, and the lumped string's when it hosts the drive."""

    def set_operating_point(self, context, speed: float, hook_load: float) -> None:
        """The set speed (rad/s) and static load W0 (N) in this Context (Params' values by default)."""
        check_finite("top_drive.speed", speed, "rad/s")
        check_nonnegative("top_drive.hook_load", hook_load, "N")
        context.get_mutable_numeric_parameter(self._operating_index).SetFromVector([speed, hook_load])

    def set_speed(self, context) -> float:
        """The set speed (rad/s) of this Context."""
        return context.get_numeric_parameter(self._operating_index).GetAtIndex(0)


class TopDrive(DriveOperatingPoint, LeafSystem):
    output_fields = {
        "rotary_table": ("angle", "speed"),
        "drive_torque": ("torque",),
        "hook_load": ("force",),
        "motor": ("torque", "power"),
        "energy": ("spring", "table_kinetic", "dissipation_rate"),
    }

    def __init__(self, params: TopDriveParams = TopDriveParams()):
        super().__init__()
        if not isinstance(params, TopDriveParams):
            raise TypeError("params must be a TopDriveParams")
        self.params = params
        self._kp, self._ki = params.gains
        self._relative = params.damping_reference == "relative"
        self._controlled = params.controller != "constant_speed"
        self.DeclareContinuousState(BasicVector([0.0, params.speed, 0.0]), 1, 1, 1)
        # the operating point a sweep varies, in the Context: one diagram serves every cell
        self._operating_index = self.DeclareNumericParameter(BasicVector([params.speed, params.hook_load]))
        operating = self.numeric_parameter_ticket(NumericParameterIndex(self._operating_index))
        self.string_top_port = self.DeclareVectorInputPort("string_top", 2)
        state_only = {self.xc_ticket(), self.time_ticket()}  # and time: see CONTRIBUTING (a rejected RK5 step restores xc unnoticed)
        with_input = {self.xc_ticket(), self.string_top_port.ticket()}
        self.DeclareVectorOutputPort("rotary_table", 2, self._calc_table, prerequisites_of_calc=state_only)
        self.DeclareVectorOutputPort("drive_torque", 1, self._calc_drive_torque, prerequisites_of_calc=with_input)
        self.DeclareVectorOutputPort(
            "hook_load", 1, lambda c, o: o.SetAtIndex(0, c.get_numeric_parameter(self._operating_index).GetAtIndex(1)),
            prerequisites_of_calc={operating})
        self.DeclareVectorOutputPort("motor", 2, self._calc_motor, prerequisites_of_calc=with_input | {operating})
        self.DeclareVectorOutputPort("energy", 3, self._calc_energy, prerequisites_of_calc=with_input)

    def set_table(self, context, angle: float, speed: float | None = None, integral: float = 0.0) -> None:
        """Initial table angle (rad), speed (rad/s, default the set speed) and PI integral."""
        speed = self.set_speed(context) if speed is None else speed
        context.get_mutable_continuous_state_vector().SetFromVector([angle, speed, integral])

    # ------------------------------------------------------------------ physics
    def _pipe(self, context):
        """(spring windup, torque on the string top, torque on the table)."""
        # indexing / GetAtIndex read floats directly (value().tolist() builds a numpy view first)
        state = context.get_continuous_state_vector()
        top = self.string_top_port.EvalBasicVector(context)
        return pipe_torques(self.params, state[0], state[1], top.GetAtIndex(0), top.GetAtIndex(1))

    def _motor_torque(self, context, on_table: float) -> tuple[float, bool]:
        """Motor torque and whether it is saturated."""
        if not self._controlled:
            return on_table, False       # kinematic table: the motor supplies whatever the pipe takes
        _, speed, integral = context.get_continuous_state_vector().value().tolist()
        return motor_torque(self.params, (self._kp, self._ki), speed, integral, on_table, self.set_speed(context))

    def DoCalcTimeDerivatives(self, context, derivatives):
        speed = context.get_continuous_state_vector().GetAtIndex(1)
        if self._controlled:
            _, _, on_table = self._pipe(context)
            integral = context.get_continuous_state_vector().GetAtIndex(2)
            xdot = np.array(table_rates(self.params, (self._kp, self._ki), speed, integral, on_table,
                                        self.set_speed(context)))
        else:
            out = derivatives.get_mutable_vector()    # kinematic table: three SetAtIndex, no array
            if not math.isfinite(speed):
                require_finite(self, context, (speed, 0.0, 0.0))
            out.SetAtIndex(0, speed)
            out.SetAtIndex(1, 0.0)
            out.SetAtIndex(2, 0.0)
            return
        if not math.isfinite(xdot.sum()):
            require_finite(self, context, xdot)
        derivatives.get_mutable_vector().SetFromVector(xdot)

    # ------------------------------------------------------------------ outputs
    def _calc_table(self, context, output):
        output.SetFromVector(context.get_continuous_state_vector().value()[:2])

    def _calc_drive_torque(self, context, output):
        output.SetAtIndex(0, self._pipe(context)[1])

    def _calc_motor(self, context, output):
        _, _, on_table = self._pipe(context)
        torque, _ = self._motor_torque(context, on_table)
        output.SetFromVector([torque, torque * context.get_continuous_state_vector()[1]])

    def _calc_energy(self, context, output):
        windup, _, _ = self._pipe(context)
        speed = context.get_continuous_state_vector().value()[1]
        top_speed = self.string_top_port.Eval(context)[1]
        slip = speed - top_speed if self._relative else top_speed
        kinetic = 0.5 * self.params.table_inertia * speed ** 2 if self._controlled else 0.0
        output.SetFromVector([0.5 * self.params.pipe_stiffness * windup ** 2, kinetic,
                              self.params.pipe_damping * slip ** 2])
