"""The lumped 2-DOF axial-torsional drill string (methodology step 2; the 4-DOF single
rotor of step 3 is :mod:`downhole_dynamics.systems.single_rotor`).

The bit and the BHA are one rigid body with an axial DOF x (down-hole
positive) and a spin DOF phi, driven through the drill-pipe spring by the
top drive and pushed down by the static load W0 (the Richard-Germay-
Detournay 2007 discrete model with the thesis's top boundary)::

    M xddot   = W0 + F_x,bit - c_a xdot
    J phiddot = T_drive + M_x,bit - c_m phidot           (slipping)
    phidot    = 0, the rock holds lambda = T_drive - c_m phidot   (stuck)

    AxialTorsionalString
      inputs:  drive_torque (torque) from TopDrive, hook_load (force) from TopDrive,
               bit_wrench (fx, fy, fz, mx, my, mz) from the bit,
               torque_capacity (forward, backward) from the bit
      outputs: bit_kinematics (y, z, ydot, zdot, phi, phidot, x, xdot)   state only (y = z = 0)
               string_top (angle, speed)     state only: the DOF the pipe spring drives
               spin_mode (direction)         +1 / 0 / -1, abstract state only
               bit_torque (torque)           torque the rock applies against the spin
                                             (kinetic TOB slipping, reaction lambda stuck)
               energy (kinetic, dissipation_rate)  kinetic energy, power of the mud dampers
               state (x, phi, xdot, phidot)

The stick of the bit is exact: :class:`systems.torsional_stick.TorsionalStick`
switches ``sliding_positive`` / ``stuck`` / ``sliding_negative`` with witness
functions.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.systems.framework import ContinuousStateIndex, LeafSystem

from downhole_dynamics.conventions import NODE_KINEMATICS_FIELDS
from downhole_dynamics.guards import require_finite
from downhole_dynamics.validation import check_nonnegative, check_positive
from downhole_dynamics.systems.borehole_contact import STEP_HINT_FRACTION
from downhole_dynamics.systems.torsional_stick import StuckBitString, TorsionalStick

__all__ = ["AxialTorsionalString", "AxialTorsionalStringParams"]


@dataclasses.dataclass(frozen=True)
class AxialTorsionalStringParams:
    """Lumped BHA + drill pipe seen from the bit. Thesis FEM values (Table 4 and
    FEM_Drillstring.m): M = M_BHA + M_dp = 20,137 + 10,877 kg, J = the BHA's polar
    inertia 106.9 kg m^2, c_a = cb_dp = 15e3 N s/m, c_m = 7 nodes x Ctf = 14e3 N m s/rad."""

    axial_mass: float = 31014.0           # M, kg
    spin_inertia: float = 106.9           # J, kg m^2
    axial_damping: float = 15e3           # c_a, N s/m (to ground)
    spin_damping: float = 14e3            # c_m, N m s/rad (mud, to ground)

    def __post_init__(self):
        check_positive("string.axial_mass", self.axial_mass, "kg")
        check_positive("string.spin_inertia", self.spin_inertia, "kg m^2")
        check_nonnegative("string.axial_damping", self.axial_damping, "N s/m")
        check_nonnegative("string.spin_damping", self.spin_damping, "N m s/rad")


class AxialTorsionalString(StuckBitString, LeafSystem):
    output_fields = {
        "bit_kinematics": NODE_KINEMATICS_FIELDS,
        "string_top": ("angle", "speed"),
        "spin_mode": ("direction",),
        "bit_torque": ("torque",),
        "energy": ("kinetic", "dissipation_rate"),
        "state": ("x", "phi", "xdot", "phidot"),
    }
    SPEED_INDEX = 3     # phidot in the continuous state (x, phi, xdot, phidot)

    def __init__(self, params: AxialTorsionalStringParams = AxialTorsionalStringParams(),
                 label: str = "bit_spin"):
        super().__init__()
        if not isinstance(params, AxialTorsionalStringParams):
            raise TypeError("params must be an AxialTorsionalStringParams")
        self.params = params
        self.DeclareContinuousState(2, 2, 0)
        self.drive_torque_port = self.DeclareVectorInputPort("drive_torque", 1)
        self.hook_load_port = self.DeclareVectorInputPort("hook_load", 1)
        self.bit_wrench_port = self.DeclareVectorInputPort("bit_wrench", 6)
        self.capacity_port = self.DeclareVectorInputPort("torque_capacity", 2)
        self.stick = TorsionalStick(self, label, speed=lambda c: c.get_continuous_state_vector()[3],
                                    holding_torque=self.holding_torque,
                                    capacity=lambda c: self.capacity_port.Eval(c),
                                    speed_index=self.SPEED_INDEX)
        state_only = {self.xc_ticket(), self.time_ticket()}  # and time: see CONTRIBUTING (a rejected RK5 step restores xc unnoticed)
        mode_only = {self.abstract_state_ticket(self.stick.mode_index)}
        torque_needs = {self.xc_ticket(), self.abstract_state_ticket(self.stick.mode_index),
                        self.drive_torque_port.ticket(), self.bit_wrench_port.ticket()}
        self.DeclareVectorOutputPort("bit_kinematics", 8, self._calc_kinematics, prerequisites_of_calc=state_only)
        self.DeclareVectorOutputPort("string_top", 2, self._calc_top, prerequisites_of_calc=state_only)
        self.DeclareVectorOutputPort("spin_mode", 1, lambda c, o: o.SetFromVector([self.stick.direction(c)]),
                                     prerequisites_of_calc=mode_only)
        self.DeclareVectorOutputPort("bit_torque", 1, self._calc_bit_torque, prerequisites_of_calc=torque_needs)
        self.DeclareVectorOutputPort("energy", 2, self._calc_energy, prerequisites_of_calc=state_only)
        self.DeclareStateOutputPort("state", ContinuousStateIndex(0))   # C++: no Python callback

    def max_step_hint(self, context) -> float | None:
        """STEP_HINT_FRACTION of the linearly predicted time to the bit's slip stopping,
        phidot / (-phiddot) (simulate() protocol); None while stuck or accelerating."""
        direction = self.stick.direction(context)
        if direction == 0:
            return None
        phidot = context.get_continuous_state_vector().GetAtIndex(3)
        phiddot = (self.drive_torque_port.EvalBasicVector(context).GetAtIndex(0)
                   + self.bit_wrench_port.EvalBasicVector(context).GetAtIndex(3)
                   - self.params.spin_damping * phidot) / self.params.spin_inertia
        closing = -direction * phiddot
        if closing <= 0.0 or direction * phidot <= 0.0:
            return None
        return STEP_HINT_FRACTION * direction * phidot / closing

    def holding_torque(self, context) -> float:
        """Torque the rock must resist to keep the bit at rest (lambda)."""
        phidot = context.get_continuous_state_vector().GetAtIndex(3)
        return self.drive_torque_port.EvalBasicVector(context).GetAtIndex(0) - self.params.spin_damping * phidot

    def DoCalcTimeDerivatives(self, context, derivatives):
        # Python floats throughout: numpy scalar arithmetic and port copies cost several
        # times more than the physics in this scalar right-hand side (indexing a vector
        # reads a float directly; SetAtIndex avoids building an array)
        p = self.params
        state = context.get_continuous_state_vector()
        xdot, phidot = state[2], state[3]
        wrench = self.bit_wrench_port.EvalBasicVector(context)
        xddot = (self.hook_load_port.EvalBasicVector(context).GetAtIndex(0) + wrench.GetAtIndex(0)
                 - p.axial_damping * xdot) / p.axial_mass
        if self.stick.is_stuck(context):
            phiddot = 0.0
        else:
            phiddot = (self.drive_torque_port.EvalBasicVector(context).GetAtIndex(0) + wrench.GetAtIndex(3)
                       - p.spin_damping * phidot) / p.spin_inertia
        if not math.isfinite(xdot + phidot + xddot + phiddot):
            require_finite(self, context, (xdot, phidot, xddot, phiddot), names=self.output_fields["state"])
        out = derivatives.get_mutable_vector()
        out.SetAtIndex(0, xdot)
        out.SetAtIndex(1, phidot)
        out.SetAtIndex(2, xddot)
        out.SetAtIndex(3, phiddot)

    def _calc_kinematics(self, context, output):
        x, phi, xdot, phidot = context.get_continuous_state_vector().value().tolist()
        output.SetFromVector(np.array([0.0, 0.0, 0.0, 0.0, phi, phidot, x, xdot]))

    def _calc_top(self, context, output):
        _, phi, _, phidot = context.get_continuous_state_vector().value().tolist()
        output.SetFromVector(np.array([phi, phidot]))

    def _calc_energy(self, context, output):
        p = self.params
        _, _, xdot, phidot = context.get_continuous_state_vector().value()
        output.SetFromVector([0.5 * p.axial_mass * xdot ** 2 + 0.5 * p.spin_inertia * phidot ** 2,
                              p.axial_damping * xdot ** 2 + p.spin_damping * phidot ** 2])
