"""A wireline tool string in the vertical plane of an inclined hole, with exact stick-slip.

::

    WirelineToolString
      inputs:  cable_tension (T, N), contact (from WirelineWallContact: f_s, f_y, F_n, t_s, t_y, v_t,
                                              v_t_bias per entry; the last four at touching entries),
               tangent (t_s, t_y of every entry, from WirelineWallContact; read at mode switches)
      outputs: kinematics (s, y_0..y_N, sdot, ydot_0..ydot_N): the state [state only]
               motion (head_md, nose_md, speed, mode, tension, gravity_axial, normal_axial,
                       friction_axial, static_capacity, free_force, slip_reversals, stuck_entries)
               friction_force (axial friction on each contact body, N)
               energy (kinetic, gravity_potential, joint_energy, J)      [state only]
               power (friction_power, joint_damping_power, cable_power, W)

Model
-----
The string is a chain of rigid segments joined by rotational springs
(:mod:`downhole_dynamics.wireline`). Its axial stiffness is far above the
cable's (kHz against 0.3 Hz), so the whole string moves axially as one: ``s``
is the MD of the cable head, the same axial DOF for every point. Laterally,
node i sits ``y_i`` from the hole axis towards the high side; segments are
straight between nodes (small angles: offsets of inches over 20 ft
segments), so the lateral kinetic energy of the rigid segments is exactly
``1/2 ydot^T M ydot`` with a constant consistent mass matrix. The motion is
planar, in the vertical plane through the hole axis: gravity, the ledges and
washouts of the thesis hole and the centralizer stand-off all act in it, it
keeps one lateral DOF per node (the speed goal), and positions are still
mapped to 3-D for the animation. Joint angles include the hole's inclination
change between segment midpoints, so a stiff string is bent by a dogleg.

Forces derive from one potential (gravity, joint springs, the contact elastic
energy) plus dissipation (joint damping, contact damping, friction), so the
energy outputs close the balance.

Modes (abstract state)
----------------------
String: ``sliding_positive`` / ``sliding_negative`` / ``stuck``. In ``stuck``,
``sdot = 0`` exactly and the axial static friction is whatever holds the
string, up to the capacity ``sum mu_s F_n t_s`` (lateral motion continues,
without friction). While the string slides, each contact entry either slips
(kinetic friction ``mu_k F_n`` along the wall tangent, against the entry's
own slip ``v_t``, whose sign is stored per entry so friction never does
positive work) or is stuck on a sloped wall (a nose on a ledge face): then
``v_t = 0`` is a constraint and the friction is its multiplier, from a small
KKT solve inside the derivatives, up to ``mu_s F_n``.

Guards (witness functions, one per guard, all entries at once with numpy):

* ``StringStopsGuard`` (sliding): ``sigma * sdot`` reaches 0. Reset: stuck if
  ``|free_force| < capacity``, else sliding the other way.
* ``BreaksAwayDownGuard`` / ``BreaksAwayUpGuard`` (stuck): the free axial
  force (gravity, cable, wall normals) reaches the static capacity. Reset:
  sliding in that direction.
* ``ContactSlipReversesGuard`` (sliding): ``min over slipping, touching
  entries of direction * v_t`` reaches 0 (an entry's slip reverses, or an
  entry touches while slipping against its stored direction). Reset: the
  entry sticks if the constraint force it needs is within ``mu_s F_n``,
  else its direction flips.
* ``ContactSlipsGuard`` (sliding, entries stuck): ``min of mu_s F_n - |lambda|``
  reaches 0. Reset: the entry slips against its friction.

The free force is the axial sum without friction,
``free_force = gravity_axial + joint_axial + normal_axial - tension``.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue, Value
from pydrake.systems.framework import (LeafSystem, UnrestrictedUpdateEvent, ValueProducer,
                                       WitnessFunctionDirection)

from downhole_dynamics import units
from downhole_dynamics.contact_geometry import CONSTRAINT_STABILIZATION
from downhole_dynamics.guards import require_finite
from downhole_dynamics.validation import ParameterError
from downhole_dynamics.wellbore import AxisTable
from downhole_dynamics.wireline import DiscreteString
from downhole_dynamics.systems import wireline_kernels
from downhole_dynamics.systems.wireline_wall_contact import CONTACT_BLOCKS

__all__ = ["WirelineToolString", "MODE_LABEL", "MODE_NAMES", "SLIDING_POSITIVE", "STUCK", "SLIDING_NEGATIVE"]

SLIDING_POSITIVE, STUCK, SLIDING_NEGATIVE = 1, 0, -1
MODE_NAMES = {SLIDING_POSITIVE: "sliding_positive", STUCK: "stuck", SLIDING_NEGATIVE: "sliding_negative"}
MODE_LABEL = "tool_string"           # the system's name and the label of its mode in event logs
SLIP_TOLERANCE = 1e-6          # m/s: slower entries are decided by the stick test, not by the sign of v_t
FLAT_WALL = 1e-6               # |t_y| below this: the entry's slip is the string's axial slip
MAX_REVERSALS_PER_SECOND = 5000.0


class WirelineToolString(LeafSystem):
    """Rigid-segment tool string with exact stick-slip (see the module docstring)."""

    def __init__(self, string: DiscreteString, axis: AxisTable, entry_contact: np.ndarray,
                 extra_axial_mass: float = 0.0, initial_mode: int = SLIDING_POSITIVE, entry_groups=None,
                 compiled: bool | None = None):
        """``compiled``: the time derivatives from the numba loop in a straight hole
        (:mod:`~downhole_dynamics.systems.wireline_kernels`); default: when numba is installed."""
        super().__init__()
        self.set_name(MODE_LABEL)
        self.string = string
        self.axis = axis
        n = string.n_nodes
        self.n_nodes = n
        self.n_entries = entry_contact.size
        self.entry_contact = np.asarray(entry_contact, dtype=int)
        self.entry_interp = string.interpolation[self.entry_contact]
        self.entry_interp_t = self.entry_interp.T.copy()
        friction = [string.bodies[b].friction for b in string.contact_body[self.entry_contact]]
        self.mu_static = np.array([f.mu_static for f in friction])
        self.mu_kinetic = np.array([f.mu_kinetic for f in friction])
        self.axial_mass = string.axial_mass + extra_axial_mass
        self.lateral_mass_inverse = np.linalg.inv(string.lateral_mass)
        self.joint_matrix = string.joint_angle_matrix()                     # (n_joints, n_nodes)
        self.joint_matrix_t = -self.joint_matrix.T.copy()                   # moments -> lateral node forces
        self.mid_x = 0.5 * (string.node_x[:-1] + string.node_x[1:])
        self.joint_above = string.joint_nodes - 1                           # segment above each joint
        self.joint_below = string.joint_nodes                               # segment below
        self.k_joint = string.joint_stiffness.copy()
        self.c_joint = string.joint_damping.copy()
        self.knuckle = string.knuckle_joint
        self.free_angle = string.knuckle_free_angle
        self.initial_mode = initial_mode
        self._straight = None
        if axis.straight:
            inc = float(axis.inclination[0])
            mass_g = units.G0 * string.node_mass
            zeros = np.zeros(string.joint_nodes.size)
            self._straight = (mass_g * math.cos(inc), np.zeros(n), -mass_g * math.sin(inc), zeros, zeros)
            self._gravity_axial = float(np.sum(mass_g) * math.cos(inc))
        if compiled and not (wireline_kernels.AVAILABLE and axis.straight):
            raise ParameterError("tool_string: compiled=True needs numba and a straight hole axis")
        self.compiled = (wireline_kernels.AVAILABLE and axis.straight) if compiled is None else bool(compiled)
        self._fused = None                 # (wall contact, cable) computed inside the derivatives: see fuse()
        if self.compiled:
            self._kernel_args = (self.mu_kinetic, np.ascontiguousarray(self.entry_interp), self.lateral_mass_inverse,
                                 np.ascontiguousarray(self.joint_matrix), self.k_joint, self.c_joint,
                                 -1 if self.knuckle is None else int(self.knuckle), float(self.free_angle or 0.0),
                                 float(self.axial_mass), self._gravity_axial, np.ascontiguousarray(self._straight[2]))

        self.DeclareContinuousState(1 + n, 1 + n, 0)
        self.mode_index = self.DeclareAbstractState(Value(int(initial_mode)))
        # per entry: +1 / -1 slipping along +-t, 0 stuck (meaningful while the string slides)
        self.entry_state_index = self.DeclareAbstractState(Value(np.full(self.n_entries, float(initial_mode or 1))))
        self.reversal_index = self.DeclareAbstractState(Value([0, []]))     # count, recent (time, entry)

        self.tension_port = self.DeclareVectorInputPort("cable_tension", 1)
        # one contact port per contact system (normally one for all entries); entry_groups gives their sizes
        groups = [self.n_entries] if entry_groups is None else list(entry_groups)
        if sum(groups) != self.n_entries:
            raise ValueError(f"entry_groups {groups} do not add up to {self.n_entries} entries")
        self.contact_ports = [self.DeclareVectorInputPort("contact" if len(groups) == 1 else f"contact{k}",
                                                          len(CONTACT_BLOCKS) * g)
                              for k, g in enumerate(groups)]
        self.contact_port = self.contact_ports[0]
        # the wall tangent (t_s, t_y) of every entry, read by the mode switches only (the contact port has it
        # at touching entries, the slip directions are set for every entry)
        self.tangent_ports = [self.DeclareVectorInputPort("tangent" if len(groups) == 1 else f"tangent{k}", 2 * g)
                              for k, g in enumerate(groups)]
        with_inputs = {self.all_state_ticket(), self.tension_port.ticket()} | {p.ticket() for p in self.contact_ports}
        self._dynamics = self.DeclareCacheEntry(
            "dynamics", ValueProducer(allocate=lambda: AbstractValue.Make(object()), calc=self._calc_dynamics),
            with_inputs)
        # what the witnesses read (the stuck mode's capacity and free force, the stuck entries' multipliers):
        # dynamics without the outputs' extras, a third of its cost
        self._guards = self.DeclareCacheEntry(
            "guards", ValueProducer(allocate=lambda: AbstractValue.Make(object()), calc=self._calc_guards),
            with_inputs)
        cached = {self._dynamics.ticket()}
        # the state itself; on time as well, not a C++ state port: the wall contact turns it into the
        # forces these derivatives read, and after a rejected RK5/BS3 step Drake restores xc unnoticed
        # (CONTRIBUTING; tests/test_stale_caches.py). The fused default does not read it per evaluation.
        self.DeclareVectorOutputPort(
            "kinematics", 2 + 2 * n, lambda context, output: output.SetFromVector(context.get_continuous_state_vector().CopyToVector()),
            prerequisites_of_calc={self.xc_ticket(), self.time_ticket()})
        self.DeclareVectorOutputPort("motion", 12, self._calc_motion, prerequisites_of_calc=cached)
        self.DeclareVectorOutputPort("friction_force", string.n_contacts, self._calc_friction,
                                     prerequisites_of_calc=cached)
        self.DeclareVectorOutputPort("energy", 3, self._calc_energy, prerequisites_of_calc={self.xc_ticket(), self.time_ticket()})
        self.DeclareVectorOutputPort("power", 3, self._calc_power, prerequisites_of_calc=cached)
        self.output_fields = {
            "motion": ("head_md", "nose_md", "speed", "mode", "tension", "gravity_axial", "normal_axial",
                       "friction_axial", "static_capacity", "free_force", "slip_reversals", "stuck_entries"),
            "friction_force": tuple(string.contact_label),
            "energy": ("kinetic", "gravity_potential", "joint_energy"),
            "power": ("friction_power", "joint_damping_power", "cable_power"),
        }

        # At initialization the modes are made consistent with the forces (a string set "stuck" whose free
        # force already exceeds the static capacity starts sliding): a witness that starts on the wrong side
        # of zero never triggers.
        self.DeclareInitializationUnrestrictedUpdateEvent(lambda context, state: self._switch_modes(context, None, state))
        event = UnrestrictedUpdateEvent(self._switch_modes)
        down = WitnessFunctionDirection.kPositiveThenNonPositive
        self._stops = self.MakeWitnessFunction("StringStopsGuard", down, self._stops_value, event)
        self._reverses = self.MakeWitnessFunction("ContactSlipReversesGuard", down, self._reverses_value, event)
        self._slips = self.MakeWitnessFunction("ContactSlipsGuard", down, self._slips_value, event)
        self._breaks_down = self.MakeWitnessFunction("BreaksAwayDownGuard", down, self._breaks_down_value, event)
        self._breaks_up = self.MakeWitnessFunction("BreaksAwayUpGuard", down, self._breaks_up_value, event)

    # -- state helpers ------------------------------------------------------------------
    def split(self, x):
        n = self.n_nodes
        return x[0], x[1:1 + n], x[1 + n], x[2 + n:2 + 2 * n]

    def state_vector(self, s, y, sdot, ydot) -> np.ndarray:
        return np.concatenate([[s], y, [sdot], ydot])

    def kinematics_of(self, x) -> np.ndarray:
        """The kinematics port vector: the state itself."""
        return np.asarray(x, dtype=float)

    def _contact(self, context) -> np.ndarray:
        """The contact input: per entry CONTACT_BLOCKS, gathered over the contact ports."""
        if len(self.contact_ports) == 1:
            return self.contact_port.Eval(context)
        return np.hstack([p.Eval(context).reshape(len(CONTACT_BLOCKS), -1) for p in self.contact_ports]).ravel()

    def _tangents(self, context):
        """t_s and t_y of every entry, gathered over the tangent ports."""
        if len(self.tangent_ports) == 1:
            tangent = self.tangent_ports[0].Eval(context)
        else:
            tangent = np.hstack([p.Eval(context).reshape(2, -1) for p in self.tangent_ports]).ravel()
        return tangent[:self.n_entries], tangent[self.n_entries:]

    def mode(self, context) -> int:
        return context.get_abstract_state(self.mode_index).get_value()

    def entry_state(self, context) -> np.ndarray:
        return context.get_abstract_state(self.entry_state_index).get_value()

    def get_modes(self, context):
        return {MODE_LABEL: MODE_NAMES[self.mode(context)]}

    # -- forces ---------------------------------------------------------------------------
    def axis_terms(self, s):
        """Inclination terms at the nodes and segment midpoints (constants in a straight hole)."""
        if self._straight is not None:
            return self._straight
        inc_n, dinc_n, _ = self.axis.lookup(s + self.string.node_x)
        inc_m, dinc_m, _ = self.axis.lookup(s + self.mid_x)
        mass_g = units.G0 * self.string.node_mass
        return (mass_g * np.cos(inc_n), mass_g * np.cos(inc_n) * dinc_n, -mass_g * np.sin(inc_n),
                inc_m[self.joint_below] - inc_m[self.joint_above], dinc_m[self.joint_below] - dinc_m[self.joint_above])

    def joint_moments(self, phi, phidot):
        """Joint moments (N m) and their elastic part; the knuckle is free within +-free_angle."""
        elastic = self.k_joint * phi
        if self.knuckle is not None:
            j = self.knuckle
            elastic[j] = self.k_joint[j] * (phi[j] - min(max(phi[j], -self.free_angle), self.free_angle))
        return elastic + self.c_joint * phidot, elastic

    def conservative_forces(self, x):
        """Gravity and joint forces (generalized: axial scalar, lateral per node) and joint rates."""
        n = self.n_nodes
        y, sdot, ydot = x[1:1 + n], x[1 + n], x[2 + n:]
        if self._straight is not None:           # constant inclination: no axial terms from the axis
            phi = self.joint_matrix @ y
            phidot = self.joint_matrix @ ydot
            moment, elastic = self.joint_moments(phi, phidot)
            return self._gravity_axial, self._straight[2], 0.0, self.joint_matrix_t @ moment, phi, phidot, elastic
        axial_w, axial_w_rate, lateral_w, phi0, dphi_ds = self.axis_terms(x[0])
        gravity_s = float(axial_w.sum() - axial_w_rate @ y)
        phi = self.joint_matrix @ y + phi0
        phidot = self.joint_matrix @ ydot + dphi_ds * sdot
        moment, elastic = self.joint_moments(phi, phidot)
        joint_y = self.joint_matrix_t @ moment
        joint_s = -float(moment @ dphi_ds)
        return gravity_s, lateral_w, joint_s, joint_y, phi, phidot, elastic

    def unpack_contact(self, contact):
        """The CONTACT_BLOCKS of a contact vector: f_s, f_y, normal, t_s, t_y, v_t, v_t_bias."""
        m = self.n_entries
        return tuple(contact[k * m:(k + 1) * m] for k in range(len(CONTACT_BLOCKS)))

    def constraint_forces(self, stuck, t_s, t_y, a_free, v_t, v_t_bias):
        """Multipliers (friction along t) holding ``v_t = 0`` at the ``stuck`` entries, and their acceleration.

        Solves ``J M^-1 J^T lambda = -J a_free - Jdot v - rate * J v`` (``Jdot v``
        is the wall contact's ``v_t_bias``: the tangent turns on a curved wall) with rows
        ``J_e = (t_s, t_y * interp_e)``; the rows are independent unless two
        stuck entries share a wall slope and a segment, then least squares.
        """
        rows = np.flatnonzero(stuck)
        n = self.n_nodes
        jt = np.empty((1 + n, rows.size))                    # J^T
        jt[0] = t_s[rows]
        jt[1:] = self.entry_interp_t[:, rows] * t_y[rows]
        minv_jt = np.empty_like(jt)
        minv_jt[0] = jt[0] / self.axial_mass
        minv_jt[1:] = self.lateral_mass_inverse @ jt[1:]
        a = jt.T @ minv_jt
        rhs = -(jt.T @ a_free) - v_t_bias[rows] - CONSTRAINT_STABILIZATION * v_t[rows]
        try:
            lam = np.linalg.solve(a, rhs)
        except np.linalg.LinAlgError:
            lam = np.linalg.lstsq(a, rhs, rcond=None)[0]
        return rows, lam, minv_jt @ lam

    def dynamics(self, x, tension, contact, mode, entry_state, full: bool = True) -> dict:
        """Accelerations, friction and everything the witnesses and outputs need."""
        gravity_s, gravity_y, joint_s, joint_y, phi, phidot, elastic = self.conservative_forces(x)
        m, n = self.n_entries, self.n_nodes
        f_s, f_y, normal, t_s, t_y, v_t, v_t_bias = self.unpack_contact(contact)
        normal_s = float(f_s.sum())
        free = gravity_s + joint_s + normal_s - tension
        static = capacity = None
        if full or mode == STUCK:
            static = self.mu_static * normal * t_s
            capacity = float(static.sum())
        accel = np.empty(1 + n)
        lam = None
        if mode == STUCK:
            friction_entry = np.zeros(m)
            friction_s = -free
            accel[0] = 0.0
            accel[1:] = self.lateral_mass_inverse @ (gravity_y + joint_y + self.entry_interp_t @ f_y)
        else:
            friction_entry = (-self.mu_kinetic * entry_state) * normal           # along +t; 0 where stuck
            lateral = gravity_y + joint_y + self.entry_interp_t @ (f_y + friction_entry * t_y)
            axial = free + float(friction_entry @ t_s)
            accel[0] = axial / self.axial_mass
            accel[1:] = self.lateral_mass_inverse @ lateral
            stuck = (entry_state == 0.0) & (normal > 0.0) if not entry_state.all() else None
            if stuck is not None and stuck.any():
                rows, lam_rows, extra = self.constraint_forces(stuck, t_s, t_y, accel, v_t, v_t_bias)
                accel += extra
                lam = np.zeros(m)
                lam[rows] = lam_rows
                friction_entry = friction_entry + lam
            friction_s = float(friction_entry @ t_s)
        b = {"free": free, "capacity": capacity, "friction_s": friction_s, "accel": accel, "lam": lam,
             "normal": normal, "v_t": v_t, "t_s": t_s, "t_y": t_y}
        if full:
            if mode == STUCK:
                b["fric_entry_s"] = -free * static / capacity if capacity > 0 else np.zeros(m)
                b["friction_power"] = 0.0
            else:
                b["fric_entry_s"] = friction_entry * t_s
                b["friction_power"] = float(friction_entry @ v_t)
            b.update({"gravity_s": gravity_s, "normal_s": normal_s,
                      "joint_damping_power": -float((self.c_joint * phidot) @ phidot), "phi": phi,
                      "elastic": elastic})
        return b

    def derivatives(self, x, tension, contact, mode, entry_state) -> np.ndarray:
        n = self.n_nodes
        if self.compiled:
            xdot = np.empty(2 + 2 * n)
            x = np.ascontiguousarray(x, dtype=float)
            if wireline_kernels.tool_string_kernel(x, float(tension), np.ascontiguousarray(contact, dtype=float),
                                                   int(mode), entry_state, *self._kernel_args, xdot):
                self._add_constraint_accelerations(contact, entry_state, xdot)
            return xdot
        b = self.dynamics(x, tension, contact, mode, entry_state, full=False)
        return np.concatenate([x[1 + n:], b["accel"]])

    def fuse(self, wall_contact, cable):
        """Compute the derivatives' contact and cable tension inside them (one Python callback per
        evaluation instead of three), from the very calculations of ``wall_contact``'s contact port and
        ``cable``'s tension port, which stay connected and serve the witnesses, resets and outputs.
        Needs the compiled path and one wall-contact system; the results equal the composed diagram's."""
        if not (self.compiled and getattr(wall_contact, "compiled", False)) or len(self.contact_ports) != 1:
            raise ParameterError("tool_string.fuse: needs the compiled kernels and one wall-contact system")
        self._fused = (wall_contact, cable)
        self._fused_contact = np.empty(len(CONTACT_BLOCKS) * self.n_entries)

    def _calc_guards(self, context, value):
        mode = self.mode(context)
        if mode == STUCK and self._straight is not None:
            # the break-away guards' two numbers, as dynamics computes them (straight hole: no joint axial term)
            contact = self._contact(context)
            m = self.n_entries
            normal_s = float(contact[:m].sum())
            free = self._gravity_axial + 0.0 + normal_s - self.tension_port.Eval(context)[0]
            capacity = float((self.mu_static * contact[2 * m:3 * m] * contact[3 * m:4 * m]).sum())
            value.set_value({"free": free, "capacity": capacity})
            return
        x = context.get_continuous_state_vector().CopyToVector()
        value.set_value(self.dynamics(x, self.tension_port.Eval(context)[0], self._contact(context),
                                      self.mode(context), self.entry_state(context), full=False))

    def _add_constraint_accelerations(self, contact, entry_state, xdot):
        """The stuck entries' constraint forces added to the kernel's ``xdot`` (as in :meth:`dynamics`)."""
        _, _, normal, t_s, t_y, v_t, v_t_bias = self.unpack_contact(contact)
        stuck = (entry_state == 0.0) & (normal > 0.0)
        accel = xdot[1 + self.n_nodes:]
        accel += self.constraint_forces(stuck, t_s, t_y, accel, v_t, v_t_bias)[2]

    def _calc_dynamics(self, context, value):
        x = context.get_continuous_state_vector().CopyToVector()
        value.set_value(self.dynamics(x, self.tension_port.Eval(context)[0], self._contact(context),
                                      self.mode(context), self.entry_state(context)))

    def DoCalcTimeDerivatives(self, context, derivatives):
        # computed here rather than through the cache entry: one Python callback less per evaluation
        if self.compiled:            # the kernel reads the state and contact in place and writes xdot in place
            xdot = derivatives.get_mutable_vector().get_mutable_value()
            entry_state = self.entry_state(context)
            x = context.get_continuous_state_vector().value()
            if self._fused is not None:
                # the wall contact's and the cable's own calculations, called here: one callback, not three
                wall, cable = self._fused
                contact = self._fused_contact
                wall.write_contact(x, contact)
                tension = cable.tension(context.get_time(), x[0], x[1 + self.n_nodes])
            else:
                contact = self.contact_port.EvalBasicVector(context).value() if len(self.contact_ports) == 1 \
                    else self._contact(context)
                tension = self.tension_port.Eval(context)[0]
            if wireline_kernels.tool_string_kernel(x, tension, contact, self.mode(context), entry_state,
                                                   *self._kernel_args, xdot):
                self._add_constraint_accelerations(contact, entry_state, xdot)
            require_finite(self, context, xdot)
            return
        x = context.get_continuous_state_vector().CopyToVector()
        xdot = self.derivatives(x, self.tension_port.Eval(context)[0], self._contact(context),
                                self.mode(context), self.entry_state(context))
        require_finite(self, context, xdot)
        derivatives.get_mutable_vector().SetFromVector(xdot)

    # -- witnesses --------------------------------------------------------------------------
    def DoGetWitnessFunctions(self, context):
        if self.mode(context) == STUCK:
            return [self._breaks_down, self._breaks_up]
        if (self.entry_state(context) == 0.0).any():
            return [self._stops, self._reverses, self._slips]
        return [self._stops, self._reverses]

    def _stops_value(self, context):
        return self.mode(context) * context.get_continuous_state_vector()[1 + self.n_nodes]

    def _reverses_value(self, context):
        """min of direction * v_t over touching, slipping entries slipping faster than SLIP_TOLERANCE.

        One witness serves all entries, so no entry may sit on the wrong side of
        zero (it would mask the others). Every reset leaves each counted entry
        with direction * v_t > 0; entries within the tolerance band (e.g. every
        flat-wall entry when the string has just stopped) are left out until
        they slip clearly, so a reversal is located when v_t reaches
        -SLIP_TOLERANCE: an error of SLIP_TOLERANCE / |dv_t/dt| in time.
        """
        m = self.n_entries
        contact = self._contact(context)
        state = self.entry_state(context)
        v_t = contact[5 * m:6 * m]
        counted = (contact[2 * m:3 * m] > 0.0) & (state != 0.0) & (np.abs(v_t) > SLIP_TOLERANCE)
        if not counted.any():
            return 1.0
        return float(np.min(state[counted] * v_t[counted]))

    def _slips_value(self, context):
        b = self._guards.Eval(context)
        if b["lam"] is None:
            return 1.0
        stuck = self.entry_state(context) == 0.0
        margin = self.mu_static * b["normal"] - np.abs(b["lam"])
        return float(np.min(margin[stuck]))

    def _breaks_down_value(self, context):
        b = self._guards.Eval(context)
        return b["capacity"] - b["free"]

    def _breaks_up_value(self, context):
        b = self._guards.Eval(context)
        return b["capacity"] + b["free"]

    def _stick_test(self, x, tension, contact, mode, state, candidates):
        """Entries among ``candidates`` that can stay stuck (constraint force within mu_s F_n)."""
        trial = state.copy()
        trial[candidates] = 0.0
        b = self.dynamics(x, tension, contact, mode, trial, full=False)
        if b["lam"] is None:
            return np.zeros(self.n_entries, dtype=bool), None
        holds = candidates & (np.abs(b["lam"]) < self.mu_static * b["normal"])
        return holds, b["lam"]

    def _switch_modes(self, context, event, state):
        """One reset for every guard: recompute the string mode and entry states from the context.

        Simultaneous guards (a string stopping on a flat wall stops every flat
        entry's slip at the same instant) then agree, whichever callback Drake
        runs last.
        """
        x = context.get_continuous_state_vector().CopyToVector()
        tension = self.tension_port.Eval(context)[0]
        contact = self._contact(context)
        mode = self.mode(context)
        old = self.entry_state(context)
        b = self.dynamics(x, tension, contact, mode, old)
        s, y, sdot, ydot = self.split(x)
        new_mode = mode
        if mode != STUCK and mode * sdot <= 0.0:                  # StringStopsGuard
            new_mode = STUCK if abs(b["free"]) < b["capacity"] else (SLIDING_POSITIVE if b["free"] > 0 else SLIDING_NEGATIVE)
            sdot = 0.0
        elif mode == STUCK and abs(b["free"]) >= b["capacity"]:   # BreaksAway guards
            new_mode = SLIDING_POSITIVE if b["free"] > 0 else SLIDING_NEGATIVE
        x = self.state_vector(s, y, sdot, ydot)
        normal = self.unpack_contact(contact)[2]
        t_s, t_y = self._tangents(context)
        v_t = t_s * sdot + t_y * (self.entry_interp @ ydot)       # with sdot zeroed if the string stopped
        new = old.copy()
        if new_mode != STUCK:
            touching = normal > 0.0
            clear = np.abs(v_t) > SLIP_TOLERANCE
            restart = new_mode != mode
            if restart:
                # the string (re)starts: entries go with it unless they slip clearly their own way
                new = np.where(clear, np.sign(v_t), float(new_mode))
                candidates = touching & ~clear & (np.abs(t_y) > FLAT_WALL)
            else:
                slipping = old != 0.0
                candidates = touching & slipping & (old * v_t <= 0.0)          # ContactSlipReversesGuard
                new = np.where(slipping & clear, np.sign(v_t), new)
                if (old == 0.0).any():                                          # ContactSlipsGuard
                    lam = b["lam"] if b["lam"] is not None else np.zeros(self.n_entries)
                    breaking = (old == 0.0) & ((np.abs(lam) >= self.mu_static * normal) | ~touching)
                    new = np.where(breaking, np.where(lam > 0, -1.0, 1.0), new)
            if candidates.any():
                holds, lam = self._stick_test(x, tension, contact, new_mode, new, candidates)
                slip = candidates & ~holds
                new = np.where(holds, 0.0, new)
                # an entry that cannot stick slips against the friction it would have needed
                new = np.where(slip, np.where(lam > 0, -1.0, 1.0) if lam is not None else -old, new)
        changed = (new != old) & (normal > 0)
        reversals = int(np.sum(changed))
        count, recent = context.get_abstract_state(self.reversal_index).get_value()
        t = context.get_time()
        recent = [r for r in recent if r[0] > t - 1.0] + ([(t, int(np.argmax(changed)))] if reversals else [])
        if len(recent) > MAX_REVERSALS_PER_SECOND:
            entries = np.bincount([r[1] for r in recent], minlength=self.n_entries)
            worst = int(np.argmax(entries))
            side = "low" if worst < self.string.n_contacts else "high"
            raise RuntimeError(f"tool_string: contact slip reversals chatter: {len(recent)} reversal events in "
                               f"the second before t = {t:.9g} s at head MD {units.m_to_ft(s):.2f} ft, most at "
                               f"{self.string.contact_label[self.entry_contact[worst]]} ({side} wall, "
                               f"{entries[worst]} times); string speed {sdot:.3g} m/s, mode {MODE_NAMES[new_mode]}")
        state.get_mutable_continuous_state().get_mutable_vector().SetFromVector(x)
        state.get_mutable_abstract_state(self.mode_index).set_value(int(new_mode))
        state.get_mutable_abstract_state(self.entry_state_index).set_value(new)
        state.get_mutable_abstract_state(self.reversal_index).set_value([count + reversals, recent])

    # -- outputs ----------------------------------------------------------------------------
    def _calc_motion(self, context, output):
        b = self._dynamics.Eval(context)
        x = context.get_continuous_state_vector()
        s, sdot = x[0], x[1 + self.n_nodes]
        count = context.get_abstract_state(self.reversal_index).get_value()[0]
        stuck = int(np.sum((self.entry_state(context) == 0.0) & (b["normal"] > 0))) if self.mode(context) else 0
        output.SetFromVector([s, s + self.string.length, sdot, self.mode(context),
                              self.tension_port.Eval(context)[0], b["gravity_s"], b["normal_s"], b["friction_s"],
                              b["capacity"], b["free"], count, stuck])

    def _calc_friction(self, context, output):
        per_entry = self._dynamics.Eval(context)["fric_entry_s"]
        output.SetFromVector(np.bincount(self.entry_contact, weights=per_entry, minlength=self.string.n_contacts))

    def energy(self, x) -> np.ndarray:
        s, y, sdot, ydot = self.split(x)
        kinetic = 0.5 * self.axial_mass * sdot ** 2 + 0.5 * float(ydot @ self.string.lateral_mass @ ydot)
        inc_n, _, tvd_n = self.axis.lookup(s + self.string.node_x)
        gravity = -units.G0 * float(np.sum(self.string.node_mass * (tvd_n - y * np.sin(inc_n))))
        _, _, _, _, phi, phidot, elastic = self.conservative_forces(x)
        joint = 0.5 * float(np.sum(elastic * elastic / self.k_joint))
        return np.array([kinetic, gravity, joint])

    def _calc_energy(self, context, output):
        output.SetFromVector(self.energy(context.get_continuous_state_vector().CopyToVector()))

    def _calc_power(self, context, output):
        b = self._dynamics.Eval(context)
        sdot = context.get_continuous_state_vector()[1 + self.n_nodes]
        tension = self.tension_port.Eval(context)[0]
        output.SetFromVector([b["friction_power"], b["joint_damping_power"], -tension * sdot])
