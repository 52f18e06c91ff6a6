"""The Timoshenko BHA as a Drake LeafSystem (full FE or reduced model).

::

    TimoshenkoBHA
      inputs:  nodal_forces (n_phys generalized forces on the physical DOFs, optional)
               rotary_table (angle rad, speed rad/s; optional, zero when unconnected)
               wrench_node<N> (Fx, Fy, Fz, Mx, My, Mz) at each attachment node N (optional)
               rolling_active (one 0/1 per rolling contact; present if rolling_contacts given)
               contact_modes (one mode code per fused contact; present if fused_contacts given)
      outputs: state (q, qdot: generalized coordinates and velocities)
               node_kinematics (y, z, ydot, zdot, phi, phidot, x, xdot for every physical node)
               kinematics_node<N> (the same 8-vector at attachment node N)
               energy (kinetic, potential, total), J
               drive_torque (torque of the drill-pipe spring on the top node, N m)
               rolling_force (tangential force lambda of each rolling contact, N)
      parameters: drive_stiffness (kT, N m/rad, of the drill-pipe spring to the rotary table;
                                   only with a drive), Context numeric parameter; default
                                   model.drive_stiffness; ``set_drive_stiffness(context, kT)``

Equations: ``M q'' + (C + sum_e Omega_e G_e) q' + K q = T^T (f + f_gravity + f_imbalance) + kT theta_table e_top``
with q the model's generalized coordinates (physical DOFs for a full model,
modal/Craig-Bampton coordinates for a reduced one; ports are the same).
The gyroscopic term uses each element's actual spin speed from the state,
``Omega_e`` = the mean of its nodes' spin speeds; it is skew, so it does no
work. Node numbers N are the BHA description's (1 = top); see
:mod:`downhole_dynamics.conventions` for axes and layouts.

Exact rolling (issue 3 interface). A contact in rolling mode asks the
structure to hold its no-slip constraint
``V_rel = R phidot + (y zdot - z ydot)/r = 0``. With J the constraint row on
the node's (ydot, zdot, phidot), ``[-z/r, y/r, R]`` mapped through T, and
``Jdot v = -Omega rdot``, the derivatives solve

    M a = f + J^T lambda,     J a = -Jdot v - beta V_rel

(one small KKT system for all active contacts; beta = ``constraint_stabilization``
pulls integration drift back). ``rolling_force`` outputs lambda, the
tangential force along e_t = (-z, y)/r that the structure applies at the
node together with the torque R lambda about +x. A contact compares lambda
against mu_s F_N to leave rolling. For a contact that is not rolling the port
reports its trial force: the lambda it would need to start rolling now (the
KKT system of the active contacts plus itself), with 0 where r = 0.

Fused contacts (``fused_contacts`` = [(node, contact), ...]): the BHA computes
those contacts' wrenches itself inside its derivatives, from its own state and
each contact's ``mode_code`` (input ``contact_modes``), calling the contact's
``wrench`` (the calculation of its ``contact_wrench`` port). Same forces as
wiring ``contact_wrench`` to ``wrench_node<N>``, without a Python callback per
contact and evaluation, and without reading the node kinematics through a
cache: Drake's error-controlled RK5 writes the step-start state back after a
rejected step without marking state-only caches out of date, so a contact
reading a state-only port would see the rejected step's last stage in the
retry's first stage. Fused nodes have no ``wrench_node<N>`` port. Float only.

Scalar types: float and AutoDiffXd (TemplateSystem), so Drake's
``Linearize`` works on diagrams that contain it (without fused contacts), and AutoDiff through the
``drive_stiffness`` parameter gives derivatives with respect to kT. The
model's K holds the spring at model.drive_stiffness kT0; another kT in the
Context adds ``(kT - kT0)`` times the spring's row (nothing when kT = kT0, so
a default Context gives the assembled model's numbers exactly).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import BasicVector_, ContinuousStateIndex, LeafSystem_, NumericParameterIndex
from pydrake.systems.scalar_conversion import TemplateSystem

from downhole_dynamics.contact_geometry import CONSTRAINT_STABILIZATION, check_stabilization, no_slip_row
from downhole_dynamics.conventions import (AXIAL, DOFS_PER_NODE, LAT_Y, LAT_Z, NODE_KINEMATICS_FIELDS,
                                           NODE_KINEMATICS_SOURCE, SPIN)
from downhole_dynamics.fem import StructuralModel
from downhole_dynamics.guards import require_finite
from downhole_dynamics.validation import ParameterError, check_integer, check_positive

__all__ = ["TimoshenkoBHA", "TimoshenkoBHA_", "default_attachment_nodes"]


def default_attachment_nodes(model: StructuralModel) -> tuple[int, ...]:
    """Stabilizer, bit and imbalance nodes (description numbers), top to bottom."""
    if model.bha is None:
        return ()
    bha = model.bha
    nodes = {s.node for s in bha.stabilizers} | {bha.bit_node} | {i.node for i in bha.imbalances}
    return tuple(sorted(nodes))


class _Precomputed:
    """Float matrices and index maps shared by all scalar instantiations."""

    def __init__(self, model: StructuralModel, attachment_nodes, rolling_contacts, gravity, include_imbalance,
                 fused_contacts=()):
        self.model = model
        n = model.n
        self.n = n
        self.M_inv = np.linalg.inv(0.5 * (model.M + model.M.T))
        self.A_q = -self.M_inv @ model.K
        self.A_v = -self.M_inv @ model.C
        self.A_x = np.hstack([self.A_q, self.A_v])     # a_linear = A_x @ [q; v]: one product per evaluation
        basis = model.basis()                           # u = basis @ q (n_phys x n)
        self.has_gyro = bool(np.any(model.element_gyroscopic) or np.any(model.node_polar_inertia))
        self._prepare_gyroscopic(model)
        self.T_is_identity = model.T is None
        self.T_dense = None if model.T is None else model.basis()
        n_nodes = model.n_nodes
        # node kinematics gather: index into concatenate([u, udot])
        index = np.zeros((n_nodes, len(NODE_KINEMATICS_FIELDS)), dtype=int)
        for j, (dof, order) in enumerate(NODE_KINEMATICS_SOURCE):
            index[:, j] = np.arange(n_nodes) * DOFS_PER_NODE + dof + order * model.n_phys
        self.kinematics_index = index
        # the same gather as a matrix on the state [q; v] (a C++ MatrixGain can evaluate it)
        both = np.zeros((2 * model.n_phys, 2 * n))
        both[:model.n_phys, :n] = basis
        both[model.n_phys:, n:] = basis
        self.kinematics_matrix = both[index.reshape(-1)].reshape(n_nodes, len(NODE_KINEMATICS_FIELDS), 2 * n)
        self.attachment_nodes = tuple(attachment_nodes)
        # fused contacts: (first physical DOF of the node, the contact's wrench function)
        self.fused = [(DOFS_PER_NODE * (model.node_of(node) - 1), contact.wrench) for node, contact in fused_contacts]
        # their kinematics in one gather each: (y, z) from u, (ydot, zdot, phidot, xdot) from u'
        self.fused_positions = np.array([[base + LAT_Y, base + LAT_Z] for base, _ in self.fused], dtype=int).reshape(-1)
        self.fused_velocities = np.array([[base + LAT_Y, base + LAT_Z, base + SPIN, base + AXIAL]
                                          for base, _ in self.fused], dtype=int).reshape(-1)
        self.attachment_phys_node = [model.node_of(node) for node in self.attachment_nodes]
        self.gravity = bool(gravity)
        self.f_gravity_gen = model.to_generalized(model.f_gravity) if gravity else np.zeros(n)
        # imbalance: (physical node, unbalance, phase)
        self.imbalances = []
        if include_imbalance and model.bha is not None:
            for imb in model.bha.imbalances:
                self.imbalances.append((model.node_of(imb.node), imb.unbalance, imb.phase))
        self.drive_dof = model.drive_dof
        self.drive_stiffness = model.drive_stiffness
        self.drive_row = (model.phys_rows([model.drive_dof])[0] if model.drive_dof is not None else None)
        # rolling constraints: rows of T at (y, z, phi) of each contact node
        self.rolling = []
        for node, radius in rolling_contacts:
            physical = model.node_of(node)
            rows = model.phys_rows([model.phys_dof(physical, LAT_Y), model.phys_dof(physical, LAT_Z),
                                    model.phys_dof(physical, SPIN)])
            self.rolling.append((physical, float(radius), rows))


    def _prepare_gyroscopic(self, model: StructuralModel):
        """Float fast path of model.gyroscopic_forces: g = S ((W u') * Omega_e) + nodal terms.

        W stacks every element's G_e against the physical velocities, Omega_e
        is each element's mean spin speed, S scatters back. Dense below 300
        physical DOFs (a few microseconds), sparse above.
        """
        import scipy.sparse as sp
        n_el = model.element_dofs.shape[0]
        stacked = np.arange(n_el * 12)
        cols = np.repeat(model.element_dofs, 12, axis=0).reshape(n_el, 12, 12)
        W = sp.csr_matrix((model.element_gyroscopic.reshape(-1), (np.repeat(stacked, 12), cols.reshape(-1))),
                          shape=(n_el * 12, model.n_phys))
        S = sp.csr_matrix((np.ones(n_el * 12), (model.element_dofs.reshape(-1), stacked)),
                          shape=(model.n_phys, n_el * 12))
        spin_dofs = model.element_dofs[:, [SPIN, 6 + SPIN]]
        Om = sp.csr_matrix((np.full(2 * n_el, 0.5), (np.repeat(np.arange(n_el), 2), spin_dofs.reshape(-1))),
                           shape=(n_el, model.n_phys))
        if model.n_phys < 300:
            W, S, Om = W.toarray(), S.toarray(), Om.toarray()
        self.gyro_W, self.gyro_S, self.gyro_spin = W, S, Om
        # float fast path: [W; each element's spin repeated over its 12 rows] in one product
        self.gyro_stacked = sp.vstack([sp.csr_matrix(W), sp.csr_matrix(Om)[np.repeat(np.arange(n_el), 12)]])
        if model.n_phys < 300:
            self.gyro_stacked = self.gyro_stacked.toarray()
        self.gyro_rows = n_el * 12
        base = np.arange(model.n_nodes) * DOFS_PER_NODE
        self.node_ip = model.node_polar_inertia
        self.node_has_ip = bool(np.any(self.node_ip))
        self.node_base = base

    def gyroscopic_forces(self, u_dot: np.ndarray) -> np.ndarray:
        both = self.gyro_stacked @ u_dot
        out = self.gyro_S @ (both[:self.gyro_rows] * both[self.gyro_rows:])
        if self.node_has_ip:
            base = self.node_base
            node_spin = u_dot[base + SPIN]
            out[base + 4] += self.node_ip * node_spin * u_dot[base + 5]
            out[base + 5] -= self.node_ip * node_spin * u_dot[base + 4]
        return out


# float and AutoDiffXd only: a symbolic instantiation would make Drake probe the
# derivatives with Expressions (branches on r > 0 cannot be symbolic).
@TemplateSystem.define("TimoshenkoBHA_", T_list=[float, AutoDiffXd])
def TimoshenkoBHA_(T):

    class Impl(LeafSystem_[T]):
        __doc__ = __doc__

        def _construct(self, model: StructuralModel, attachment_nodes=None, rolling_contacts=(),
                       gravity: bool = False, include_imbalance: bool = True,
                       constraint_stabilization: float = CONSTRAINT_STABILIZATION, fused_contacts=(),
                       converter=None, _shared=None):
            LeafSystem_[T].__init__(self, converter)
            fused_contacts = tuple((int(node), contact) for node, contact in fused_contacts)
            if fused_contacts and T != float:
                raise ParameterError("fused_contacts: float only (build the BHA with its contacts wired "
                                     "to wrench_node<N> to linearize or differentiate)")
            if not isinstance(model, StructuralModel):
                raise ParameterError("model: expected a downhole_dynamics.fem.StructuralModel (use fem.assemble)")
            if attachment_nodes is None:
                attachment_nodes = default_attachment_nodes(model)
            n_desc = (model.description_node.size - 1) if model.description_node is not None else model.n_nodes
            for node in attachment_nodes:
                check_integer("attachment node", node, low=1, high=n_desc)
            rolling_contacts = tuple((int(node), float(radius)) for node, radius in rolling_contacts)
            for node, radius in rolling_contacts:
                check_integer("rolling contact node", node, low=1, high=n_desc)
                check_positive(f"rolling contact radius at node {node}", radius, "m")
            check_stabilization(constraint_stabilization)
            for node, contact in fused_contacts:
                check_integer("fused contact node", node, low=1, high=n_desc)
                if node in attachment_nodes:
                    raise ParameterError(f"fused contact node {node}: also in attachment_nodes; its wrench "
                                         f"would be applied twice")
                if not callable(getattr(contact, "wrench", None)):
                    raise ParameterError(f"fused contact at node {node}: {contact!r} has no wrench(...) method")
            self._args = (model, tuple(attachment_nodes), rolling_contacts, gravity, include_imbalance,
                          constraint_stabilization, fused_contacts)
            pre = _shared or _Precomputed(model, attachment_nodes, rolling_contacts, gravity, include_imbalance,
                                          fused_contacts)
            self._pre = pre
            self.model = model
            self.beta = float(constraint_stabilization)
            n = model.n
            self.DeclareContinuousState(n, n, 0)

            self.nodal_forces_port = self.DeclareVectorInputPort("nodal_forces", model.n_phys)
            self.rotary_table_port = self.DeclareVectorInputPort("rotary_table", 2)
            self.wrench_ports = {}
            for node in pre.attachment_nodes:
                self.wrench_ports[node] = self.DeclareVectorInputPort(f"wrench_node{node}", 6)
            self.rolling_active_port = None
            if pre.rolling:
                self.rolling_active_port = self.DeclareVectorInputPort("rolling_active", len(pre.rolling))
            self.contact_modes_port = None
            if pre.fused:
                self.contact_modes_port = self.DeclareVectorInputPort("contact_modes", len(pre.fused))

            state_only = {self.xc_ticket(), self.time_ticket()}
            with_table = {self.xc_ticket(), self.input_port_ticket(self.rotary_table_port.get_index())}
            self._drive_index = None
            if pre.drive_row is not None:
                # Context parameter kT: a sweep over the drill-pipe stiffness reuses the system
                self._drive_index = self.DeclareNumericParameter(BasicVector_[T]([pre.drive_stiffness]))
                with_table.add(self.numeric_parameter_ticket(NumericParameterIndex(self._drive_index)))
            self.DeclareStateOutputPort("state", ContinuousStateIndex(0))   # C++: no Python callback
            n_nodes = model.n_nodes
            self.DeclareVectorOutputPort("node_kinematics", 8 * n_nodes, self._calc_node_kinematics,
                                         prerequisites_of_calc=state_only)
            self.kinematics_ports = {}
            for node, physical in zip(pre.attachment_nodes, pre.attachment_phys_node):
                self.kinematics_ports[node] = self.DeclareVectorOutputPort(
                    f"kinematics_node{node}", 8, self._make_node_kinematics(physical), prerequisites_of_calc=state_only)
            self.DeclareVectorOutputPort("energy", 3, self._calc_energy, prerequisites_of_calc=with_table)
            self.DeclareVectorOutputPort("drive_torque", 1, self._calc_drive_torque, prerequisites_of_calc=with_table)
            if pre.rolling:
                self.DeclareVectorOutputPort("rolling_force", len(pre.rolling), self._calc_rolling_force,
                                             prerequisites_of_calc={self.all_sources_ticket()})

            self.output_fields = {
                "state": tuple(f"q{i}" for i in range(n)) + tuple(f"qdot{i}" for i in range(n)),
                "node_kinematics": tuple(f"n{k + 1}.{f}" for k in range(n_nodes) for f in NODE_KINEMATICS_FIELDS),
                "energy": ("kinetic", "potential", "total"),
                "drive_torque": ("torque",),
                "rolling_force": tuple(f"node{node}" for node, _ in rolling_contacts),
            }
            for node in pre.attachment_nodes:
                self.output_fields[f"kinematics_node{node}"] = NODE_KINEMATICS_FIELDS

        def _construct_copy(self, other, converter=None):
            model, nodes, rolling, gravity, imbalance, beta, fused = other._args
            Impl._construct(self, model, nodes, rolling, gravity, imbalance, beta, fused, converter=converter,
                            _shared=other._pre)

        # --- parameters -------------------------------------------------------
        def drive_stiffness(self, context):
            """kT (N m/rad) of this context (T: a float or an AutoDiffXd)."""
            if self._drive_index is None:
                raise ParameterError("drive_stiffness: this model has no drill-pipe spring to the rotary table")
            return context.get_numeric_parameter(self._drive_index).GetAtIndex(0)

        def set_drive_stiffness(self, context, stiffness) -> None:
            """Use kT = ``stiffness`` (N m/rad, > 0; an AutoDiffXd on an AutoDiff system) in ``context``."""
            self.drive_stiffness(context)          # refuses a model without a drive
            value = stiffness.value() if isinstance(stiffness, AutoDiffXd) else stiffness
            check_positive("drive_stiffness", value, "N*m/rad")
            context.get_mutable_numeric_parameter(self._drive_index).SetAtIndex(0, stiffness)

        def _stiffness_change(self, context):
            """kT - kT0, or None when kT = kT0 (floats: the assembled K is exact as it is)."""
            if self._drive_index is None:
                return None
            change = self.drive_stiffness(context) - self._pre.drive_stiffness
            if T == float and change == 0.0:
                return None
            return change

        # --- helpers ----------------------------------------------------------
        def _q_v(self, context):
            x = context.get_continuous_state_vector().CopyToVector()
            n = self._pre.n
            return x[:n], x[n:]

        def _physical(self, x):
            pre = self._pre
            if pre.T_is_identity:
                return x
            if self.model.T.ndim == 1:
                out = np.zeros(self.model.n_phys, dtype=x.dtype)
                out[self.model.T] = x
                return out
            return pre.T_dense @ x

        def _generalized(self, f):
            pre = self._pre
            if pre.T_is_identity:
                return f
            if self.model.T.ndim == 1:
                return f[self.model.T]
            return pre.T_dense.T @ f

        def _table(self, context):
            if self.rotary_table_port.HasValue(context):
                return self.rotary_table_port.Eval(context)
            return np.zeros(2)

        def _physical_forces(self, context, u, u_dot):
            """External + gravity + imbalance forces on the physical DOFs (or None if none)."""
            pre = self._pre
            model = self.model
            f = None
            if self.nodal_forces_port.HasValue(context):
                f = np.array(self.nodal_forces_port.Eval(context))
            for node, physical in zip(pre.attachment_nodes, pre.attachment_phys_node):
                port = self.wrench_ports[node]
                if port.HasValue(context):
                    if f is None:
                        f = np.zeros(model.n_phys, dtype=object if T != float else float)
                    start = DOFS_PER_NODE * (physical - 1)
                    f[start:start + DOFS_PER_NODE] = f[start:start + DOFS_PER_NODE] + port.Eval(context)
            if pre.fused:
                # Python floats in two gathers (a numpy scalar per index costs several times more)
                modes = self.contact_modes_port.EvalBasicVector(context).value().tolist()
                position = u[pre.fused_positions].tolist()
                velocity = u_dot[pre.fused_velocities].tolist()
                for j, ((base, wrench), mode) in enumerate(zip(pre.fused, modes)):
                    values = wrench(position[2 * j], position[2 * j + 1], velocity[4 * j], velocity[4 * j + 1],
                                    velocity[4 * j + 2], velocity[4 * j + 3], int(mode))
                    if values is not None:
                        if f is None:
                            f = np.zeros(model.n_phys)
                        f[base:base + DOFS_PER_NODE] += values
            if pre.imbalances:
                if f is None:
                    f = np.zeros(model.n_phys, dtype=u.dtype)
                for physical, unbalance, phase in pre.imbalances:
                    base = DOFS_PER_NODE * (physical - 1)
                    phi, phidot = u[base + SPIN], u_dot[base + SPIN]
                    if T == float:      # Python floats: math is several times cheaper than numpy scalars
                        phi, phidot = float(phi), float(phidot)
                        force = unbalance * phidot * phidot
                        f[base + LAT_Y] += force * math.cos(phi + phase)
                        f[base + LAT_Z] += force * math.sin(phi + phase)
                        continue
                    force = unbalance * phidot**2
                    f[base + LAT_Y] = f[base + LAT_Y] + force * np.cos(phi + phase)
                    f[base + LAT_Z] = f[base + LAT_Z] + force * np.sin(phi + phase)
            return f

        def _free_acceleration(self, context):
            """(a_free, q, v, u, u_dot): acceleration without rolling constraints."""
            pre = self._pre
            x = context.get_continuous_state_vector().CopyToVector()
            q, v = x[:pre.n], x[pre.n:]
            u, u_dot = self._physical(q), self._physical(v)
            force = pre.A_x @ x
            rhs = None
            f_phys = self._physical_forces(context, u, u_dot)
            if pre.has_gyro:
                g = pre.gyroscopic_forces(u_dot) if u_dot.dtype != object else self.model.gyroscopic_forces(u_dot)
                f_phys = -g if f_phys is None else f_phys - g
            if f_phys is not None:
                rhs = self._generalized(f_phys)
            if pre.gravity:
                rhs = pre.f_gravity_gen if rhs is None else rhs + pre.f_gravity_gen
            if pre.drive_row is not None and self.rotary_table_port.HasValue(context):
                drive = self.drive_stiffness(context) * self._table(context)[0] * pre.drive_row
                rhs = drive if rhs is None else rhs + drive
            change = self._stiffness_change(context)
            if change is not None:       # K holds kT0 top^2 / 2: the rest of the spring on the top angle
                extra = -change * (pre.drive_row @ q) * pre.drive_row
                rhs = extra if rhs is None else rhs + extra
            if rhs is not None:
                force = force + pre.M_inv @ rhs
            return force, q, v, u, u_dot

        def _rolling_rows(self, u, u_dot, a, which=None):
            """Per rolling contact (those in ``which``, default all): (constraint row J,
            right-hand side) or None where r = 0 or not asked for."""
            pre = self._pre
            rows = []
            for k, (physical, radius, T_rows) in enumerate(pre.rolling):
                if which is not None and k not in which:
                    rows.append(None)
                    continue
                base = DOFS_PER_NODE * (physical - 1)
                row = no_slip_row(u[base + LAT_Y], u[base + LAT_Z], u_dot[base + LAT_Y], u_dot[base + LAT_Z],
                                  u_dot[base + SPIN], radius, self.beta)
                if row is None:
                    rows.append(None)
                    continue
                (jy, jz, jphi), rhs, _ = row
                if pre.T_is_identity and T == float:
                    # J has three entries (y, z, phi of the node): keep them sparse
                    dofs = (base + LAT_Y, base + LAT_Z, base + SPIN)
                    weights = (float(jy), float(jz), float(jphi))
                    rows.append((dofs, weights, float(rhs) - (weights[0] * a[dofs[0]] + weights[1] * a[dofs[1]]
                                                              + weights[2] * a[dofs[2]])))
                    continue
                J = jy * T_rows[0] + jz * T_rows[1] + jphi * T_rows[2]
                rows.append((J, rhs - J @ a))
            return rows

        def _kkt_sparse(self, rows, chosen):
            """_kkt for sparse rows (dofs, weights, rhs): M^-1 J^T from three columns of M^-1."""
            M_inv = self._pre.M_inv
            MJ = np.empty((M_inv.shape[0], len(chosen)))
            for j, k in enumerate(chosen):
                dofs, w, _ = rows[k]
                MJ[:, j] = w[0] * M_inv[:, dofs[0]] + w[1] * M_inv[:, dofs[1]] + w[2] * M_inv[:, dofs[2]]
            S = np.empty((len(chosen), len(chosen)))
            for i, k in enumerate(chosen):
                dofs, w, _ = rows[k]
                S[i] = w[0] * MJ[dofs[0]] + w[1] * MJ[dofs[1]] + w[2] * MJ[dofs[2]]
            rhs = np.array([rows[k][2] for k in chosen])
            if len(chosen) == 1:
                return rhs / S[0, 0], MJ
            return np.linalg.solve(S, rhs), MJ

        def _active(self, context):
            if self.rolling_active_port.HasValue(context):
                if T == float:      # a view instead of Eval's copy
                    return self.rolling_active_port.EvalBasicVector(context).value() > 0.5
                return self.rolling_active_port.Eval(context) > 0.5
            return np.zeros(len(self._pre.rolling), dtype=bool)

        def _kkt(self, rows, chosen):
            """Multipliers of the constraints ``chosen`` and M^-1 J^T."""
            if len(rows[chosen[0]]) == 3:       # sparse rows (see _rolling_rows)
                return self._kkt_sparse(rows, chosen)
            J = np.array([rows[k][0] for k in chosen])
            rhs = np.array([rows[k][1] for k in chosen])
            MJ = self._pre.M_inv @ J.T
            S = J @ MJ
            if S.dtype == object:
                return _solve_object(S, rhs), MJ
            return np.linalg.solve(S, rhs.astype(float)), MJ

        def _constrained(self, context, trial: bool = False):
            """(acceleration, lambda per rolling contact).

            With ``trial``, lambda of a contact that is not rolling is its trial
            force: the multiplier it would carry if it started rolling now (the
            KKT system of the active contacts plus itself); 0 where r = 0.
            """
            pre = self._pre
            a, q, v, u, u_dot = self._free_acceleration(context)
            lam = np.zeros(len(pre.rolling), dtype=a.dtype)
            if not pre.rolling:
                return a, lam
            active = self._active(context)
            if not (trial or active.any()):
                return a, lam
            on = [k for k in range(len(pre.rolling)) if active[k]]
            rows = self._rolling_rows(u, u_dot, a, None if trial else on)
            for k in on:
                if rows[k] is None:
                    raise ParameterError(f"rolling contact at node {self._args[2][k][0]}: r = 0, "
                                         f"the node is not against the wall")
            constrained = a
            if on:
                solution, MJ = self._kkt(rows, on)
                constrained = a + MJ @ solution
                for k, value in zip(on, solution):
                    lam[k] = value
            if trial:
                for k in range(len(rows)):
                    if not active[k] and rows[k] is not None:
                        lam[k] = self._kkt(rows, on + [k])[0][-1]
            return constrained, lam

        # --- dynamics -----------------------------------------------------------
        def DoCalcTimeDerivatives(self, context, derivatives):
            a, _ = self._constrained(context)
            _, v = self._q_v(context)
            xdot = np.concatenate([v, a])
            require_finite(self, context, xdot)
            derivatives.get_mutable_vector().SetFromVector(xdot)

        # --- outputs --------------------------------------------------------------
        def _all_kinematics(self, context):
            q, v = self._q_v(context)
            both = np.concatenate([self._physical(q), self._physical(v)])
            return both[self._pre.kinematics_index]

        def _calc_node_kinematics(self, context, output):
            output.SetFromVector(self._all_kinematics(context).reshape(-1))

        def _make_node_kinematics(self, physical):
            index = self._pre.kinematics_index[physical - 1]

            def calc(context, output):
                q, v = self._q_v(context)
                both = np.concatenate([self._physical(q), self._physical(v)])
                output.SetFromVector(both[index])
            return calc

        def _calc_energy(self, context, output):
            pre = self._pre
            q, v = self._q_v(context)
            model = self.model
            kinetic = 0.5 * v @ (model.M @ v)
            potential = 0.5 * q @ (model.K @ q)
            if pre.drive_row is not None:
                table = self._table(context)[0]
                top = pre.drive_row @ q
                # K holds 1/2 kT0 top^2; complete the spring 1/2 kT (top - table)^2
                potential = potential + self.drive_stiffness(context) * (0.5 * table * table - table * top)
                change = self._stiffness_change(context)
                if change is not None:
                    potential = potential + 0.5 * change * top * top
            if pre.gravity:
                potential = potential - pre.f_gravity_gen @ q
            output.SetFromVector([kinetic, potential, kinetic + potential])

        def _calc_drive_torque(self, context, output):
            pre = self._pre
            if pre.drive_row is None:
                output.SetFromVector(np.zeros(1))
                return
            q, _ = self._q_v(context)
            output.SetFromVector([self.drive_stiffness(context) * (self._table(context)[0] - pre.drive_row @ q)])

        def _calc_rolling_force(self, context, output):
            # inactive contacts get their trial force: a contact whose slip stops
            # compares it with mu_s F_N to decide whether it rolls
            output.SetFromVector(self._constrained(context, trial=True)[1])

        # --- conveniences -----------------------------------------------------------
        def kinematics_matrix(self, node: int) -> np.ndarray:
            """(8, 2n) matrix taking the ``state`` output [q; v] to ``kinematics_node<node>``
            (description node number): a C++ ``MatrixGain`` on ``state`` gives the node
            kinematics without a Python callback per evaluation."""
            return self._pre.kinematics_matrix[self.model.node_of(node) - 1].copy()

        def node_kinematics(self, context) -> np.ndarray:
            """(n_nodes, 8) array of node kinematics (see conventions)."""
            return self._all_kinematics(context)

        def set_state(self, context, q, v) -> None:
            context.SetContinuousState(np.concatenate([np.asarray(q), np.asarray(v)]))

        def generalized_from_physical(self, u) -> np.ndarray:
            """Least-squares generalized coordinates reproducing physical DOFs ``u``."""
            model = self.model
            if model.T is None:
                return np.asarray(u, float)
            if model.T.ndim == 1:
                return np.asarray(u, float)[model.T]
            return np.linalg.lstsq(model.T, np.asarray(u, float), rcond=None)[0]

        def set_spinning(self, context, spin_speed: float, axial_speed: float = 0.0) -> None:
            """At rest laterally, every node spinning at ``spin_speed`` (rad/s),
            moving axially at ``axial_speed`` (m/s), zero displacement."""
            u_dot = np.zeros(self.model.n_phys)
            base = np.arange(self.model.n_nodes) * DOFS_PER_NODE
            u_dot[base + SPIN] = spin_speed
            u_dot[base + AXIAL] = axial_speed
            self.set_state(context, np.zeros(self.model.n), self.generalized_from_physical(u_dot))

    return Impl


def _solve_object(S, b):
    """Gaussian elimination for small object (AutoDiff) systems."""
    n = S.shape[0]
    A = np.array(S, dtype=object)
    x = np.array(b, dtype=object)
    for i in range(n):
        pivot = A[i, i]
        for j in range(i + 1, n):
            factor = A[j, i] / pivot
            A[j, i:] = A[j, i:] - factor * A[i, i:]
            x[j] = x[j] - factor * x[i]
    out = np.empty(n, dtype=object)
    for i in range(n - 1, -1, -1):
        out[i] = (x[i] - A[i, i + 1:] @ out[i + 1:]) / A[i, i]
    return out


TimoshenkoBHA = TimoshenkoBHA_[None]
