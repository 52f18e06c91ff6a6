"""The 4-DOF single rotor (methodology step 3): the BHA as one rigid rotor at the bit
node with lateral, axial and torsional motion, the 2-DOF string of
:mod:`downhole_dynamics.systems.lumped_string` plus lateral motion and a wall contact.
The equations and ports are in :class:`SingleRotor`'s docstring; the bit's stick is
exact (:class:`~downhole_dynamics.systems.torsional_stick.TorsionalStick`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.systems.framework import ContinuousStateIndex, LeafSystem

from downhole_dynamics.contact_geometry import CONSTRAINT_STABILIZATION, check_stabilization, no_slip_row
from downhole_dynamics.conventions import NODE_KINEMATICS_FIELDS
from downhole_dynamics.guards import require_finite
from downhole_dynamics.validation import check_nonnegative, check_positive
from downhole_dynamics.systems.torsional_stick import StuckBitString, TorsionalStick

__all__ = ["SingleRotor", "SingleRotorParams"]


@dataclasses.dataclass(frozen=True)
class SingleRotorParams:
    """The BHA as one rigid rotor at the bit node (4 DOF: axial x, lateral y, z, spin phi).

    ``lateral_mass`` m moves laterally on a shaft of stiffness K (the BHA's bending
    stiffness seen at that node), ``axial_mass`` M axially (BHA and drill pipe),
    ``polar_inertia`` J is about the mass centre, which sits ``eccentricity`` e from
    the geometric centre where the shaft, the bit and the wall act."""

    lateral_mass: float            # m, kg
    axial_mass: float              # M, kg
    polar_inertia: float           # J (about the mass centre), kg m^2
    lateral_stiffness: float       # K, N/m
    lateral_damping: float = 0.0   # C (mud), N s/m
    axial_damping: float = 0.0     # c_a, N s/m
    spin_damping: float = 0.0      # c_m, N m s/rad
    eccentricity: float = 0.0      # e, m
    imbalance_coupling: bool = True  # False: the thesis's force-only imbalance (eqs. 30-31)

    def __post_init__(self):
        check_positive("rotor.lateral_mass", self.lateral_mass, "kg")
        check_positive("rotor.axial_mass", self.axial_mass, "kg")
        check_positive("rotor.polar_inertia", self.polar_inertia, "kg m^2")
        check_nonnegative("rotor.lateral_stiffness", self.lateral_stiffness, "N/m")
        check_nonnegative("rotor.lateral_damping", self.lateral_damping, "N s/m")
        check_nonnegative("rotor.axial_damping", self.axial_damping, "N s/m")
        check_nonnegative("rotor.spin_damping", self.spin_damping, "N m s/rad")
        check_nonnegative("rotor.eccentricity", self.eccentricity, "m")


class SingleRotor(StuckBitString, LeafSystem):
    """The 4-DOF single-rotor model: 2-DOF axial-torsional string plus lateral motion.

    ::

        SingleRotor
          inputs:  drive_torque (torque), hook_load (force)     from TopDrive
                   bit_wrench (fx, fy, fz, mx, my, mz), torque_capacity (forward, backward)  from the bit
                   contact_wrench (fx, fy, fz, mx, my, mz)      from a BoreholeContact (optional)
                   rolling_active (0/1)                         from that contact (with contact_radius)
          outputs: node_kinematics (y, z, ydot, zdot, phi, phidot, x, xdot)  state only: for bit and contact
                   string_top (angle, speed), spin_mode (direction), bit_torque (torque)
                   rolling_force (lambda)       tangential force holding the contact rolling (with contact_radius)
                   energy (kinetic, lateral_strain, dissipation_rate)
                   state (x, y, z, phi, xdot, ydot, zdot, phidot)

    Rigid-body equations (Lagrange, mass centre e from the geometric centre)::

        M(phi) qdd = f + m e phidot^2 (0, cos phi, sin phi, 0) + G^T lambda
        M = [[M_ax, 0, 0, 0], [0, m, 0, -m e sin phi], [0, 0, m, m e cos phi],
             [0, -m e sin phi, m e cos phi, J + m e^2]]
        f = (W0 + F_x - c_a xdot, -K y - C ydot + F_y, -K z - C zdot + F_z, T_drive + M_x - c_m phidot)

    The centrifugal term is the thesis's imbalance force (eqs. 30-31, 84-86); the
    coupling in M is the reaction the thesis drops, so energy balances exactly.
    ``imbalance_coupling = False`` drops it as the thesis does (M diagonal with
    J + m e^2 = the thesis's J_t = J_c + J_e; the imbalance then does work the
    spin does not pay for).
    Two exact constraints, solved together in one small KKT system
    ``M a = f + G^T lambda, G a = b``:

    * the bit stuck (``TorsionalStick``): row (0, 0, 0, 1), ``phidot = 0``;
    * the wall contact rolling (issue-3 interface, ``rolling_active``): row
      (0, -z/r, y/r, R), ``V_rel = R phidot + Omega r = 0``,
      ``b = Omega rdot - beta V_rel`` (``beta``: ``constraint_stabilization``, see
      :mod:`downhole_dynamics.contact_geometry`; ``rolling_drift_rate`` is its earlier name).

    ``rolling_force`` is the rolling lambda while rolling and, while not, the
    force that would be needed to start rolling now; the stick's holding
    torque is likewise solved with the stick row added.
    """

    output_fields = {
        "node_kinematics": NODE_KINEMATICS_FIELDS,
        "string_top": ("angle", "speed"),
        "spin_mode": ("direction",),
        "bit_torque": ("torque",),
        "rolling_force": ("rolling_force",),
        "energy": ("kinetic", "lateral_strain", "dissipation_rate"),
        "state": ("x", "y", "z", "phi", "xdot", "ydot", "zdot", "phidot"),
    }
    SPEED_INDEX = 7

    def __init__(self, params: SingleRotorParams, *, contact_radius: float | None = None,
                 constraint_stabilization: float = CONSTRAINT_STABILIZATION,
                 rolling_drift_rate: float | None = None, label: str = "bit_spin"):
        super().__init__()
        if not isinstance(params, SingleRotorParams):
            raise TypeError("params must be a SingleRotorParams")
        self.params = params
        self._radius = None if contact_radius is None else check_positive("contact_radius", contact_radius, "m")
        self._beta = (check_stabilization(rolling_drift_rate, "rolling_drift_rate") if rolling_drift_rate is not None
                      else check_stabilization(constraint_stabilization))
        self.DeclareContinuousState(4, 4, 0)
        self.drive_torque_port = self.DeclareVectorInputPort("drive_torque", 1)
        self.hook_load_port = self.DeclareVectorInputPort("hook_load", 1)
        self.bit_wrench_port = self.DeclareVectorInputPort("bit_wrench", 6)
        self.capacity_port = self.DeclareVectorInputPort("torque_capacity", 2)
        self.contact_wrench_port = self.DeclareVectorInputPort("contact_wrench", 6)
        self.rolling_active_port = (self.DeclareVectorInputPort("rolling_active", 1)
                                    if self._radius is not None else None)
        self.stick = TorsionalStick(self, label, speed=lambda c: c.get_continuous_state_vector()[7],
                                    holding_torque=self.holding_torque,
                                    capacity=lambda c: self.capacity_port.Eval(c),
                                    speed_index=self.SPEED_INDEX)
        state_only = {self.xc_ticket(), self.time_ticket()}  # and time: see CONTRIBUTING (a rejected RK5 step restores xc unnoticed)
        self.DeclareVectorOutputPort("node_kinematics", 8, self._calc_kinematics, prerequisites_of_calc=state_only)
        self.DeclareVectorOutputPort("string_top", 2, self._calc_top, prerequisites_of_calc=state_only)
        self.DeclareVectorOutputPort("spin_mode", 1, lambda c, o: o.SetFromVector([self.stick.direction(c)]),
                                     prerequisites_of_calc={self.abstract_state_ticket(self.stick.mode_index)})
        self.DeclareVectorOutputPort("bit_torque", 1, self._calc_bit_torque,
                                     prerequisites_of_calc={self.all_sources_ticket()})
        if self._radius is not None:
            self.DeclareVectorOutputPort("rolling_force", 1, self._calc_rolling_force,
                                         prerequisites_of_calc={self.all_sources_ticket()})
        self.DeclareVectorOutputPort("energy", 3, self._calc_energy, prerequisites_of_calc=state_only)
        self.DeclareStateOutputPort("state", ContinuousStateIndex(0))   # C++: no Python callback

    # ------------------------------------------------------------------ mechanics
    def _mass_matrix(self, phi):
        p = self.params
        me = p.lateral_mass * p.eccentricity
        s, c = (math.sin(phi), math.cos(phi)) if p.imbalance_coupling else (0.0, 0.0)
        return np.array([[p.axial_mass, 0.0, 0.0, 0.0], [0.0, p.lateral_mass, 0.0, -me * s],
                         [0.0, 0.0, p.lateral_mass, me * c], [0.0, -me * s, me * c, p.polar_inertia + me * p.eccentricity]])

    def _forces(self, context, v, held: bool):
        """Generalized forces; ``held``: the stick row replaces the bit's torque about the axis
        (at a slip-stop decision the bit still reports its kinetic torque)."""
        p = self.params
        x, y, z, phi, xdot, ydot, zdot, phidot = v
        bit = np.array(self.bit_wrench_port.Eval(context))
        if held:
            bit[3] = 0.0
        if self.contact_wrench_port.HasValue(context):
            bit = bit + self.contact_wrench_port.Eval(context)
        centrifugal = p.lateral_mass * p.eccentricity * phidot * phidot
        return np.array([
            self.hook_load_port.Eval(context)[0] + bit[0] - p.axial_damping * xdot,
            -p.lateral_stiffness * y - p.lateral_damping * ydot + bit[1] + centrifugal * math.cos(phi),
            -p.lateral_stiffness * z - p.lateral_damping * zdot + bit[2] + centrifugal * math.sin(phi),
            self.drive_torque_port.Eval(context)[0] + bit[3] - p.spin_damping * phidot])

    def _rolling_row(self, v):
        x, y, z, phi, xdot, ydot, zdot, phidot = v
        row = no_slip_row(y, z, ydot, zdot, phidot, self._radius, self._beta)
        if row is None:
            return None
        (jy, jz, jphi), rhs, _ = row
        return np.array([0.0, jy, jz, jphi]), rhs

    def solve(self, context, rolling: bool, stuck: bool):
        """(generalized acceleration, rolling lambda, stick torque) with the chosen constraints."""
        v = context.get_continuous_state_vector().value().tolist()
        M = self._mass_matrix(v[3])
        f = self._forces(context, v, held=stuck)
        rows, rhs, kinds = [], [], []
        if rolling and self._radius is not None:
            rolling_row = self._rolling_row(v)
            if rolling_row is not None:
                rows.append(rolling_row[0])
                rhs.append(rolling_row[1])
                kinds.append("rolling")
        if stuck:
            rows.append(np.array([0.0, 0.0, 0.0, 1.0]))
            rhs.append(0.0)
            kinds.append("stick")
        free = np.linalg.solve(M, f)
        if not rows:
            return free, 0.0, 0.0
        G = np.array(rows)
        Minv_Gt = np.linalg.solve(M, G.T)
        lam = np.linalg.solve(G @ Minv_Gt, np.array(rhs) - G @ free)
        accel = free + Minv_Gt @ lam
        values = dict(zip(kinds, lam))
        return accel, float(values.get("rolling", 0.0)), float(values.get("stick", 0.0))

    def _rolling(self, context) -> bool:
        return self.rolling_active_port is not None and self.rolling_active_port.Eval(context)[0] > 0.5

    def holding_torque(self, context) -> float:
        """Torque the rock must resist to keep the bit at rest (lambda of the stick row, negated)."""
        return -self.solve(context, self._rolling(context), stuck=True)[2]

    def DoCalcTimeDerivatives(self, context, derivatives):
        v = context.get_continuous_state_vector().value()
        accel, _, _ = self.solve(context, self._rolling(context), self.stick.is_stuck(context))
        xdot = np.concatenate([v[4:], accel])
        if self.stick.is_stuck(context):
            xdot[3] = xdot[7] = 0.0     # held exactly (the KKT row gives it to round-off)
        require_finite(self, context, xdot, names=self.output_fields["state"])
        derivatives.get_mutable_vector().SetFromVector(xdot)

    # ------------------------------------------------------------------ outputs
    def _calc_kinematics(self, context, output):
        x, y, z, phi, xdot, ydot, zdot, phidot = context.get_continuous_state_vector().value()
        output.SetFromVector([y, z, ydot, zdot, phi, phidot, x, xdot])

    def _calc_top(self, context, output):
        v = context.get_continuous_state_vector().value()
        output.SetFromVector([v[3], v[7]])

    def _calc_rolling_force(self, context, output):
        output.SetFromVector([self.solve(context, True, self.stick.is_stuck(context))[1]])

    def _calc_energy(self, context, output):
        p = self.params
        v = context.get_continuous_state_vector().value()
        speeds = v[4:]
        kinetic = 0.5 * speeds @ self._mass_matrix(v[3]) @ speeds
        strain = 0.5 * p.lateral_stiffness * (v[1] ** 2 + v[2] ** 2)
        dissipation = (p.axial_damping * speeds[0] ** 2 + p.lateral_damping * (speeds[1] ** 2 + speeds[2] ** 2)
                       + p.spin_damping * speeds[3] ** 2)
        output.SetFromVector([kinetic, strain, dissipation])
