"""Lumped drill strings: the 2-DOF axial-torsional model (methodology step 2) and the
4-DOF single rotor with lateral, axial and torsional motion (step 3, below).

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
switches ``slip_forward`` / ``stuck`` / ``slip_backward`` with witness
functions.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.systems.framework import ContinuousStateIndex, LeafSystem

from downhole_dynamics.contact_geometry import LUMPED_ROTOR_STABILIZATION, check_stabilization, no_slip_row
from downhole_dynamics.conventions import NODE_KINEMATICS_FIELDS
from downhole_dynamics.guards import require_finite
from downhole_dynamics.validation import check_nonnegative, check_positive
from downhole_dynamics.systems.borehole_contact import STEP_HINT_FRACTION
from downhole_dynamics.systems.torsional_stick import TorsionalStick

__all__ = ["AxialTorsionalString", "AxialTorsionalStringParameters", "SingleRotor", "SingleRotorParameters"]


@dataclasses.dataclass(frozen=True)
class AxialTorsionalStringParameters:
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


def _selection(fields, state_fields) -> np.ndarray:
    """0/1 matrix picking ``fields`` out of ``state_fields`` (fields not in the state are 0)."""
    out = np.zeros((len(fields), len(state_fields)))
    for row, name in enumerate(fields):
        if name in state_fields:
            out[row, state_fields.index(name)] = 1.0
    return out


class _StuckBitString:
    """What both strings share about the bit's torsional stick (``self.stick``, a
    TorsionalStick) and its reaction torque (``holding_torque``)."""

    def DoGetWitnessFunctions(self, context):
        return self.stick.witnesses(context)

    def state_selection(self, port_name: str) -> np.ndarray:
        """Matrix taking the ``state`` output to the state-only output ``port_name`` (the
        kinematics port or ``string_top``): builders feed those through a C++ ``MatrixGain``
        on ``state``, which gives the same values without a Python callback per evaluation."""
        sources = NODE_KINEMATICS_FIELDS if port_name in ("bit_kinematics", "node_kinematics") else ("phi", "phidot")
        if port_name not in self.output_fields or port_name == "state":
            raise ValueError(f"port {port_name!r}: not a state-only output of {type(self).__name__}")
        return _selection(sources, self.output_fields["state"])

    def get_modes(self, context) -> dict:
        return self.stick.get_modes(context)

    def guard_values(self, context) -> dict:
        return self.stick.guard_values(context)

    def _calc_bit_torque(self, context, output):
        if self.stick.is_stuck(context):
            output.SetFromVector([self.holding_torque(context)])
        else:
            output.SetFromVector([-self.bit_wrench_port.Eval(context)[3]])


class AxialTorsionalString(_StuckBitString, LeafSystem):
    output_fields = {
        "bit_kinematics": NODE_KINEMATICS_FIELDS,
        "string_top": ("angle", "speed"),
        "spin_mode": ("direction",),
        "bit_torque": ("torque",),
        "energy": ("kinetic", "dissipation_rate"),
        "state": ("x", "phi", "xdot", "phidot"),
    }
    SPEED_INDEX = 3     # phidot in the continuous state (x, phi, xdot, phidot)

    def __init__(self, params: AxialTorsionalStringParameters = AxialTorsionalStringParameters(),
                 label: str = "bit_spin"):
        super().__init__()
        if not isinstance(params, AxialTorsionalStringParameters):
            raise TypeError("params must be an AxialTorsionalStringParameters")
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
        state_only = {self.xc_ticket()}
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


@dataclasses.dataclass(frozen=True)
class SingleRotorParameters:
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


class SingleRotor(_StuckBitString, LeafSystem):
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

    def __init__(self, params: SingleRotorParameters, *, contact_radius: float | None = None,
                 constraint_stabilization: float = LUMPED_ROTOR_STABILIZATION,
                 rolling_drift_rate: float | None = None, label: str = "bit_spin"):
        super().__init__()
        if not isinstance(params, SingleRotorParameters):
            raise TypeError("params must be a SingleRotorParameters")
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
        state_only = {self.xc_ticket()}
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
