"""RotorStator: the thesis's 3-DOF Jeffcott rotor (section 6.1), a structure that rolls exactly.

::

    RotorStator
      inputs:  wrench_node1     (Fx, Fy, Fz, Mx, My, Mz) applied at the disk (contacts);
                                Fx, My, Mz have no DOF here and are ignored
               rolling_active   (1.0 while the rolling contact rolls; only with a rolling contact)
               contact_mode_and_friction  (mode code, mu_static, mu_kinetic; only with
                                ``fused_contact``, which replaces the two inputs above)
      outputs: kinematics_node1 (y, z, ydot, zdot, phi, phidot, x, xdot), x = xdot = 0
               rolling_force    (lambda, N; only with a rolling contact)
               energy           (J) kinetic + shaft strain energy (lateral and torsional)
               state            (y, z, phi, ydot, zdot, phidot)
      parameters: drive_speed   (omega, rad/s), Context numeric parameter; default
                                params.drive_speed; ``set_drive_speed(context, omega)``

A rigid disk (mass m, polar inertia J, eccentricity e) on a massless shaft of
lateral stiffness K and torsional stiffness K_phi whose top end turns at the
constant drive speed omega; mud damping C (lateral) and C_phi (torsional).
The thesis's X, Y are the lateral (y, z) plane of conventions.py. Equations
(33)-(35) with the imbalance force (30)-(31)::

    m y''   = -K y - C y' + m e phi'^2 cos(phi) + F_y
    m z''   = -K z - C z' + m e phi'^2 sin(phi) + F_z
    J phi'' = -K_phi (phi - omega t) - C_phi phi' + M_x

Exact rolling
-------------
Built with ``rolling_contacts=[(1, R)]`` (node 1 is the disk; R the
contact's radius; the same argument as TimoshenkoBHA's), the rotor owns the
no-slip constraint of that contact. The disk has one section and one wall, so
at most one rolling contact. While ``rolling_active`` is 1 it
solves, inside its derivatives, the KKT system of

    M qdd = f + G^T lambda,     J qdd = -Jdot v - beta V_rel

with M = diag(m, m, J), J = [-z/r, y/r, R] on (ydot, zdot, phidot),
V_rel = J v, Jdot v = -Omega rdot, and G = J (the tangential force lambda e_t
at the wall gives the torque +R lambda). For one contact the KKT matrix is the
scalar 1/m + R^2/J, and

    lambda = [m Omega rdot - m beta V_rel + C Omega r - F_e,t
              + (m R / J)(K_phi (phi - omega t) + C_phi phi')] / (1 + m R^2 / J)

which is the thesis's eq. (26) with the physical torque sign, plus the terms
eq. (26) drops (Omega rdot from the changing radius, the imbalance force's
tangential part F_e,t, and the drift correction). ``beta``
(``constraint_stabilization``, 1/s, default
``contact_geometry.CONSTRAINT_STABILIZATION``; ``rolling_drift_rate`` is its earlier name) only pulls round-off drift of V_rel back to
zero. ``rolling_force`` is that lambda while rolling and, while not rolling,
the tangential force that would have to be *added* to the forces now applied
(the contact's own sliding friction among them) to start rolling now; the
contact adds its friction back and decides, when slip stops, whether it rolls.

Fused contact
-------------
With ``fused_contact=contact`` (a BoreholeContact at the disk) the rotor
computes that contact's wrench inside its own derivatives, calling the
contact's ``wrench`` (the calculation of its ``contact_wrench`` port) with the
contact's mode and Context friction read from ``mode_and_friction``: the same
forces as wiring ``contact_wrench`` to ``wrench_node1`` and ``rolling_active``,
in one Python callback per evaluation instead of two. The contact keeps
its modes, witnesses, resets and outputs (fed from a MatrixGain on the ``state``
port: per step only). The composed diagram feeds the contact from
``kinematics_node1``, whose cache depends on time too: a contact wrench cached on
xc alone is stale in the first stage of a step Drake's RK5 retries (see ``__init__``).

Thesis torque sign
------------------
``thesis_torque_sign=True`` makes every applied torque about the axis (the
contact's M_x = R F_t, and the rolling torque) enter with the opposite sign,
as the thesis code does (J phi'' = ... - F_t R, eq. 23; see
shared/spec/thesis_digest.md section 2.1). Friction then feeds energy into
the spin; the thesis's Figs. 39-41 were made that way. The default is the
physical sign, for which friction only dissipates.

With the thesis sign the slip speed responds to a tangential force F with
dV_rel/dt = (1/m - R^2/J) F, and 1/m - R^2/J < 0 for the Table 2 disk: friction
pushes the slip *away* from zero, pure rolling is unstable (measured: a rolling
interval pumps the wall penetration to metres within 0.1 s) and the thesis code
never held it either (its |V_rel| <= V_min band was crossed, not kept). So a
thesis-sign rotor takes no rolling contact; its contact must be built with
``allow_rolling=False`` and slides through V_rel = 0.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.systems.framework import BasicVector, ContinuousStateIndex, LeafSystem, NumericParameterIndex

from downhole_dynamics.contact_geometry import CONSTRAINT_STABILIZATION, check_stabilization, no_slip_row
from downhole_dynamics.conventions import NODE_KINEMATICS_FIELDS
from downhole_dynamics.guards import require_finite
from downhole_dynamics.friction import stribeck_coefficient
from downhole_dynamics.systems.borehole_contact import FREE, REGULARIZED_CONTACT, ROLLING, SLIDING_POSITIVE
from downhole_dynamics.validation import ParameterError, check_finite, check_nonnegative, check_positive

__all__ = ["RotorStator", "RotorStatorParams", "STATE_FIELDS", "kinematics_from_state"]

STATE_FIELDS = ("y", "z", "phi", "ydot", "zdot", "phidot")


@dataclasses.dataclass(frozen=True)
class RotorStatorParams:
    """Disk, shaft and drive of the 3-DOF rotor (SI)."""

    mass: float                 # m (kg)
    polar_inertia: float        # J (kg m^2)
    lateral_stiffness: float    # K (N/m)
    torsional_stiffness: float  # K_phi (N m/rad)
    lateral_damping: float      # C (N s/m)
    torsional_damping: float    # C_phi (N m s/rad)
    eccentricity: float = 0.0   # e (m), imbalance force m e phidot^2
    drive_speed: float = 0.0    # omega (rad/s) of the shaft's top end

    def __post_init__(self):
        check_positive("mass", self.mass, "kg")
        check_positive("polar_inertia", self.polar_inertia, "kg*m^2")
        check_nonnegative("lateral_stiffness", self.lateral_stiffness, "N/m")
        check_nonnegative("torsional_stiffness", self.torsional_stiffness, "N*m/rad")
        check_nonnegative("lateral_damping", self.lateral_damping, "N*s/m")
        check_nonnegative("torsional_damping", self.torsional_damping, "N*m*s/rad")
        check_nonnegative("eccentricity", self.eccentricity, "m")
        check_finite("drive_speed", self.drive_speed, "rad/s")


def kinematics_from_state() -> np.ndarray:
    """The 8x6 matrix taking the state (STATE_FIELDS) to ``kinematics_node1`` (NODE_KINEMATICS_FIELDS)."""
    selection = np.zeros((len(NODE_KINEMATICS_FIELDS), len(STATE_FIELDS)))
    for row, name in enumerate(NODE_KINEMATICS_FIELDS):
        if name in STATE_FIELDS:
            selection[row, STATE_FIELDS.index(name)] = 1.0
    return selection


class RotorStator(LeafSystem):
    __doc__ = __doc__

    output_fields = {
        "kinematics_node1": NODE_KINEMATICS_FIELDS,
        "state": STATE_FIELDS,
        "energy": ("energy",),
        "rolling_force": ("rolling_force",),
    }

    def __init__(self, params: RotorStatorParams, *, rolling_contacts=(),
                 thesis_torque_sign: bool = False,
                 constraint_stabilization: float = CONSTRAINT_STABILIZATION,
                 rolling_drift_rate: float | None = None, fused_contact=None, name: str = "rotor"):
        super().__init__()
        if not isinstance(params, RotorStatorParams):
            raise ParameterError(f"params = {params!r}: must be a RotorStatorParams")
        self.params = params
        self.set_name(name)
        self.thesis_torque_sign = bool(thesis_torque_sign)
        self._torque_sign = -1.0 if thesis_torque_sign else 1.0
        # rolling_drift_rate: the earlier name of constraint_stabilization (kept for callers)
        self._beta = (check_stabilization(rolling_drift_rate, "rolling_drift_rate") if rolling_drift_rate is not None
                      else check_stabilization(constraint_stabilization))
        self._R = None
        rolling_contacts = list(rolling_contacts)
        if len(rolling_contacts) > 1:
            raise ParameterError(f"rolling_contacts = {rolling_contacts!r}: the disk has one section, "
                                 f"give at most one (node, radius)")
        if rolling_contacts:
            node, radius = rolling_contacts[0]
            if node != 1:
                raise ParameterError(f"rolling_contacts node = {node!r}: the rotor has only node 1")
            self._R = check_positive("rolling_contacts radius", radius, "m")
            if thesis_torque_sign:
                raise ParameterError("rolling_contacts: a thesis_torque_sign rotor cannot roll exactly "
                                     "(its no-slip constraint is unstable, see the class docstring); "
                                     "give no rolling contact and build the contact with allow_rolling=False")
            # effective inverse mass of the slip speed under a tangential force (> 0)
            self._slip_compliance = 1.0 / params.mass + self._R ** 2 / params.polar_inertia

        # fused contact: its wrench computed here from its mode (see the module docstring)
        self._fused_wrench = None
        if fused_contact is not None:
            if not callable(getattr(fused_contact, "wrench", None)):
                raise ParameterError(f"fused_contact = {fused_contact!r}: has no wrench(...) method")
            if self._R is not None and fused_contact.params.contact_radius != self._R:
                raise ParameterError(f"fused_contact: its contact_radius {fused_contact.params.contact_radius!r} m "
                                     f"is not the rolling contact's {self._R!r} m")
            self._fused_wrench = fused_contact.wrench
            self._rotor_constants = (params.mass, params.polar_inertia, params.lateral_stiffness,
                                     params.lateral_damping, params.torsional_stiffness, params.torsional_damping,
                                     params.mass * params.eccentricity)
            q = fused_contact.params
            self._fused_constants = (q.contact_radius, q.clearance, q.wall_stiffness, q.contact_damping,
                                     q.friction.stribeck_decay)

        self.DeclareContinuousState(3, 3, 0)
        # Context parameter: a sweep over the drive speed reuses one diagram (set_drive_speed per cell)
        self._drive_index = self.DeclareNumericParameter(BasicVector([params.drive_speed]))
        drive_ticket = self.numeric_parameter_ticket(NumericParameterIndex(self._drive_index))
        if self._fused_wrench is None:
            self._wrench_port = self.DeclareVectorInputPort("wrench_node1", 6)
            forces_ticket = self._wrench_port.ticket()
        else:
            self._contact_port = self.DeclareVectorInputPort("contact_mode_and_friction", 3)
            forces_ticket = self._contact_port.ticket()
        # kinematics_node1 feeds the composed diagram's contact, whose wrench the derivatives read: it
        # must depend on time as well as on xc. After a rejected error-controlled step Drake restores
        # the step-start state through a live reference (IntegratorBase::StepOnceErrorControlledAtMost:
        # SetTime, then xc.SetFromVector) without noting a state change, so a cache that depends on xc
        # alone (the C++ ``state`` port, a MatrixGain on it) still holds the rejected step's last RK5
        # stage, and the retry's first stage read that stage's wrench (measured, Table 2, mu = 0.15:
        # 1.2 N off at the first impact, the first separation 1.4e-7 s late, the 6th event 2.2e-5 s,
        # 136 events instead of the reference's 132). The time ticket makes the SetTime invalidate
        # this port and everything downstream of it.
        self.DeclareVectorOutputPort("kinematics_node1", 8, self._calc_kinematics,
                                     prerequisites_of_calc={self.xc_ticket(), self.time_ticket()})
        # C++ calc, no Python callback; xc-only (stale after a rejected step, see above): logging
        # and per-step readers (the fused diagram's witnesses) only, never the derivatives' inputs
        self.DeclareStateOutputPort("state", ContinuousStateIndex(0))
        self.DeclareVectorOutputPort("energy", 1, self._calc_energy,
                                     prerequisites_of_calc={self.xc_ticket(), self.time_ticket(), drive_ticket})
        if self._R is not None:
            if self._fused_wrench is None:       # fused: rolling is the contact's mode
                self._active_port = self.DeclareVectorInputPort("rolling_active", 1)
            self.DeclareVectorOutputPort("rolling_force", 1, self._calc_rolling_force,
                                         prerequisites_of_calc={self.xc_ticket(), self.time_ticket(), drive_ticket,
                                                                forces_ticket})

    # ------------------------------------------------------------------ parameters
    def drive_speed(self, context) -> float:
        """omega (rad/s) of this context (its numeric parameter)."""
        # a Python float by index, like the state (0.5 us; value() would build a numpy view)
        return context.get_numeric_parameter(self._drive_index).GetAtIndex(0)

    def set_drive_speed(self, context, omega: float) -> None:
        """Drive the shaft's top end at ``omega`` (rad/s) in ``context``."""
        check_finite("drive_speed", omega, "rad/s")
        context.get_mutable_numeric_parameter(self._drive_index).SetAtIndex(0, float(omega))

    # ------------------------------------------------------------------ physics
    def _state(self, context) -> tuple[float, ...]:
        # Python floats: numpy scalar arithmetic costs ~10x more in this scalar RHS.
        # Indexing the vector reads them directly (0.7 us); value().tolist() builds a numpy view first (1.9 us).
        x = context.get_continuous_state_vector()
        return x[0], x[1], x[2], x[3], x[4], x[5]

    def _applied_forces(self, context, x):
        """Generalized force f on (y, z, phi) without the rolling constraint force (composed
        diagram: the contact's wrench from its port; the fused path has _fused_forces)."""
        p = self.params
        y, z, phi, ydot, zdot, phidot = x
        imbalance = p.mass * p.eccentricity * phidot * phidot
        fy = -p.lateral_stiffness * y - p.lateral_damping * ydot + imbalance * math.cos(phi)
        fz = -p.lateral_stiffness * z - p.lateral_damping * zdot + imbalance * math.sin(phi)
        mx = (-p.torsional_stiffness * (phi - self.drive_speed(context) * context.get_time())
              - p.torsional_damping * phidot)
        if self._wrench_port.HasValue(context):
            # GetAtIndex on the BasicVector: value() would build a numpy view (~1 us per call)
            wrench = self._wrench_port.EvalBasicVector(context)
            fy += wrench.GetAtIndex(1)
            fz += wrench.GetAtIndex(2)
            mx += self._torque_sign * wrench.GetAtIndex(3)
        return fy, fz, mx

    def _fused_forces(self, context, x, rolling_force: bool = True):
        """(f_y, f_z, m_x, lambda, mode): the applied forces with the fused contact's wrench, the
        rolling force (``rolling_force``: lambda while the contact rolls, else the force to add
        to start rolling; None without a rolling contact or at r = 0) and the contact's mode.

        The contact's ``wrench`` for a lateral-only node (xdot = 0), written out on floats in one
        function: the same normal force, Stribeck friction along the mode's sign and torque
        R F_t (tests/test_rotor_stator_events.py checks it equal to ``BoreholeContact.wrench``);
        the regularized law calls ``wrench`` itself.
        """
        # the rotor's constants as locals (attribute reads add up at ~1e5 evaluations)
        m, J, K, C, K_phi, C_phi, unbalance = self._rotor_constants
        y, z, phi, ydot, zdot, phidot = x
        imbalance = unbalance * phidot * phidot
        fy = -K * y - C * ydot + imbalance * math.cos(phi)
        fz = -K * z - C * zdot + imbalance * math.sin(phi)
        omega = context.get_numeric_parameter(self._drive_index).GetAtIndex(0)   # drive_speed(context)
        mx = -K_phi * (phi - omega * context.get_time()) - C_phi * phidot
        contact = self._contact_port.EvalBasicVector(context)
        mode = int(contact.GetAtIndex(0))
        R = self._R
        if mode == FREE and (R is None or not rolling_force):
            return fy, fz, mx, None, mode
        r = math.sqrt(y * y + z * z)
        if not r > 0.0:                            # centred: no wall force, no no-slip row
            return fy, fz, mx, None, mode
        ey, ez = y / r, z / r
        rdot = ey * ydot + ez * zdot
        tangential_speed = ey * zdot - ez * ydot   # Omega r
        if mode != FREE:
            if mode == REGULARIZED_CONTACT:
                wrench = self._fused_wrench(y, z, ydot, zdot, phidot, 0.0, mode, contact.GetAtIndex(1),
                                            contact.GetAtIndex(2))
                fy, fz, mx = fy + wrench[1], fz + wrench[2], mx + self._torque_sign * wrench[3]
            else:
                c = self._fused_constants
                normal = c[2] * (r - c[1]) + c[3] * rdot
                friction = 0.0
                if mode != ROLLING and normal > 0.0:
                    sign = 1.0 if mode == SLIDING_POSITIVE else -1.0
                    along = sign * (c[0] * phidot + tangential_speed)
                    friction = -sign * stribeck_coefficient(contact.GetAtIndex(1), contact.GetAtIndex(2), c[4],
                                                            along if along > 0.0 else 0.0) * normal
                fy += -normal * ey - friction * ez
                fz += -normal * ez + friction * ey
                mx += self._torque_sign * c[0] * friction
        if R is None or not (rolling_force or mode == ROLLING):   # derivatives need lambda only when rolling
            return fy, fz, mx, None, mode
        # the no-slip row J = (-ez, ey, R), J a = Omega rdot - beta V_rel (contact_geometry.no_slip_row)
        rhs = tangential_speed / r * rdot - self._beta * (R * phidot + tangential_speed)
        free_slip_acceleration = (-ez * fy + ey * fz) / m + R * mx / J
        return fy, fz, mx, (rhs - free_slip_acceleration) / self._slip_compliance, mode

    def _lambda(self, x, f) -> float:
        """Force along e_t that makes dV_rel/dt = -beta V_rel (1x1 KKT solve)."""
        p = self.params
        y, z, _phi, ydot, zdot, phidot = x
        fy, fz, mx = f
        row = no_slip_row(y, z, ydot, zdot, phidot, self._R, self._beta)
        if row is None:
            return 0.0
        (ety, etz, radius), rhs, _ = row
        free_slip_acceleration = (ety * fy + etz * fz) / p.mass + radius * mx / p.polar_inertia
        # J qdd = -Jdot v - beta V_rel (contact_geometry.no_slip_row)
        return (rhs - free_slip_acceleration) / self._slip_compliance

    def DoCalcTimeDerivatives(self, context, derivatives):
        p = self.params
        x = self._state(context)
        if self._fused_wrench is not None:
            fy, fz, mx, lam, mode = self._fused_forces(context, x, rolling_force=False)
            if lam is not None and mode == ROLLING:
                r = math.sqrt(x[0] * x[0] + x[1] * x[1])
                fy += -x[1] / r * lam
                fz += x[0] / r * lam
                mx += self._R * lam
        elif self._R is not None and self._active_port.EvalBasicVector(context).GetAtIndex(0) > 0.5:
            fy, fz, mx = f = self._applied_forces(context, x)
            lam = self._lambda(x, f)
            r = math.hypot(x[0], x[1])
            fy += -x[1] / r * lam
            fz += x[0] / r * lam
            mx += self._R * lam
        else:
            fy, fz, mx = self._applied_forces(context, x)
        yddot, zddot, phiddot = fy / p.mass, fz / p.mass, mx / p.polar_inertia
        if not math.isfinite(yddot + zddot + phiddot + x[3] + x[4] + x[5]):  # cheap test; require_finite names them
            require_finite(self, context, (x[3], x[4], x[5], yddot, zddot, phiddot),
                           names=("ydot", "zdot", "phidot", "yddot", "zddot", "phiddot"))
        # six SetAtIndex calls (0.5 us) cost less than building an array for SetFromVector (1.9 us)
        out = derivatives.get_mutable_vector()
        out.SetAtIndex(0, x[3])
        out.SetAtIndex(1, x[4])
        out.SetAtIndex(2, x[5])
        out.SetAtIndex(3, yddot)
        out.SetAtIndex(4, zddot)
        out.SetAtIndex(5, phiddot)

    # ------------------------------------------------------------------ outputs
    def _calc_kinematics(self, context, output):
        # in every derivative of the composed diagram: eight SetAtIndex (2.7 us) cost less than
        # an array for SetFromVector (4.6 us)
        x = context.get_continuous_state_vector()
        output.SetAtIndex(0, x[0])      # y
        output.SetAtIndex(1, x[1])      # z
        output.SetAtIndex(2, x[3])      # ydot
        output.SetAtIndex(3, x[4])      # zdot
        output.SetAtIndex(4, x[2])      # phi
        output.SetAtIndex(5, x[5])      # phidot
        output.SetAtIndex(6, 0.0)       # x: no axial DOF
        output.SetAtIndex(7, 0.0)       # xdot

    def _calc_state(self, context, output):
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

    def _calc_energy(self, context, output):
        p = self.params
        y, z, phi, ydot, zdot, phidot = self._state(context)
        windup = phi - self.drive_speed(context) * context.get_time()
        output.SetAtIndex(0, 0.5 * p.mass * (ydot ** 2 + zdot ** 2) + 0.5 * p.polar_inertia * phidot ** 2
                          + 0.5 * p.lateral_stiffness * (y ** 2 + z ** 2)
                          + 0.5 * p.torsional_stiffness * windup ** 2)

    def _calc_rolling_force(self, context, output):
        x = self._state(context)
        if self._fused_wrench is not None:
            lam = self._fused_forces(context, x)[3]
            output.SetAtIndex(0, 0.0 if lam is None else lam)
            return
        output.SetAtIndex(0, self._lambda(x, self._applied_forces(context, x)))
