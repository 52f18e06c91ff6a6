"""The Timoshenko BHA as a Drake LeafSystem (full FE or reduced model).

::

    TimoshenkoBHA
      inputs:  nodal_forces (n_phys generalized forces on the physical DOFs, optional)
               rotary_table (angle rad, speed rad/s; optional, zero when unconnected)
               wrench_node<N> (Fx, Fy, Fz, Mx, My, Mz) at each attachment node N (optional)
               rolling_active (one 0/1 per rolling contact; present if rolling_contacts given)
               contact_modes (one mode code per fused contact; present if fused_contacts given)
               contact_slip_directions (d_t, d_x per fused 2-D stick contact: its held slip
                              direction, BoreholeContact slip_direction; present if one is fused)
               bit_dwelling, bit_dwelling_active (PdcBit dwell_row and dwelling; if dwelling_bit given)
      outputs: state (q, qdot: generalized coordinates and velocities)
               node_kinematics (y, z, ydot, zdot, phi, phidot, x, xdot for every physical node)
               kinematics_node<N> (the same 8-vector at attachment node N)
               energy (kinetic, potential, total), J
               drive_torque (torque of the drill-pipe spring on the top node, N m)
               rolling_force (tangential force lambda of each rolling contact, N; a 2-D stick
                              contact: (lambda_t, lambda_x))
               bit_dwell_force (wear-flat multiplier lambda N, compliance 1/kg; with dwelling_bit)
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

Rolling as a 2-D stick: a rolling contact given as ``(node, radius, True)`` also holds its
node's axial slip, the row ``J_x = e_x`` (xdot = 0, right-hand side ``-beta xdot``), with its
multiplier lambda_x applied as the contact's axial friction enters, at the contact point:
``B_x = e_x + R e_z e_tilt_y - R e_y e_tilt_z`` (Fx, My = R e_z Fx, Mz = -R e_y Fx). The
contact's axial slip is the node's xdot, not the contact point's xdot + R (e_z tilt_y' - e_y
tilt_z'): the row holds the slip its sliding friction opposes, so a stop from sliding starts
rolling without a constraint violation. So J_x != B_x and the KKT matrix ``J M^-1 B^T`` is not
symmetric (solved as such; the axial DOFs decouple from the lateral ones in M, so it is
regular). ``rolling_force`` then carries (lambda_t, lambda_x) for that contact.

Dwelling PDC bit (``dwelling_bit`` = its node): while the bit's ``dwell_row`` is
active the derivatives hold its zero depth of cut, one more row ``x'' - S' phi'' = rhs``
on the bit node with the rock's wrench lambda times the row's unit wrench; lambda (the
wear-flat force) from two solves of the rolling KKT (it is affine in the free
acceleration), so the rolling rows stay untouched (see ``_declare_dwelling_bit``). A 2-D stick
contact at the bit node (the bit gauge) leaves its axial row out while the dwell row is active
(the rock holds the node; the wall's axial friction is 0 then, lambda_x = 0) and holds the node
axially as elsewhere while the bit cuts or is off bottom.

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

Float derivatives and rolling forces run through ``_FloatKernel`` (precomputed products with
M^-1, closed-form KKT solves; the same numbers as the generic path, which AutoDiff uses and the
tests compare against).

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
from pydrake.common.value import Value
from pydrake.systems.framework import (BasicVector_, ContinuousStateIndex, EventStatus, LeafSystem_,
                                       NumericParameterIndex)
from pydrake.systems.scalar_conversion import TemplateSystem

from downhole_dynamics.contact_geometry import (CONSTRAINT_STABILIZATION, check_stabilization, no_slip_row,
                                                radial_position)
from downhole_dynamics.conventions import (AXIAL, DOFS_PER_NODE, LAT_Y, LAT_Z, NODE_KINEMATICS_FIELDS,
                                           NODE_KINEMATICS_SOURCE, SPIN, TILT_Y, TILT_Z)
from downhole_dynamics.fem import StructuralModel
from downhole_dynamics.guards import require_finite
from downhole_dynamics.systems import bha_kernels
from downhole_dynamics.systems.pdc_bit import DWELL_ROW_FIELDS
from downhole_dynamics.validation import ParameterError, check_integer, check_positive

__all__ = ["TimoshenkoBHA", "TimoshenkoBHA_", "default_attachment_nodes"]

_FORCE_LIMIT = DWELL_ROW_FIELDS.index("force_limit")     # the dwell row's a l sigma


# a dwelling bit's x' - S' phi' above this (m/s) is projected away at the next step start
BIT_PROJECTION_SPEED = 1e-9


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
        self.kinematics_flat = index.reshape(-1)
        # the same gather as a matrix on the state [q; v] (a C++ MatrixGain can evaluate it)
        both = np.zeros((2 * model.n_phys, 2 * n))
        both[:model.n_phys, :n] = basis
        both[model.n_phys:, n:] = basis
        self.kinematics_matrix = both[index.reshape(-1)].reshape(n_nodes, len(NODE_KINEMATICS_FIELDS), 2 * n)
        self.attachment_nodes = tuple(attachment_nodes)
        # fused contacts: (first physical DOF of the node, the contact's wrench function)
        self.fused = [(DOFS_PER_NODE * (model.node_of(node) - 1), contact.wrench) for node, contact in fused_contacts]
        # fused contacts that hold a slip direction (2-D stick): their indices in fused
        self.fused_held = [j for j, (_, contact) in enumerate(fused_contacts)
                           if getattr(getattr(contact, "params", None), "axial_stick", False)]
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
        # 2-D stick contacts: rows of T at (x, tilt_y, tilt_z), else None
        self.rolling_axial = []
        for node, radius, axial in rolling_contacts:
            physical = model.node_of(node)
            rows = model.phys_rows([model.phys_dof(physical, LAT_Y), model.phys_dof(physical, LAT_Z),
                                    model.phys_dof(physical, SPIN)])
            self.rolling.append((physical, float(radius), rows))
            self.rolling_axial.append(model.phys_rows([model.phys_dof(physical, AXIAL),
                                                       model.phys_dof(physical, TILT_Y),
                                                       model.phys_dof(physical, TILT_Z)]) if axial else None)
        self.any_axial = any(rows is not None for rows in self.rolling_axial)
        # where each contact's multipliers sit in rolling_force: lambda_t, then lambda_x if 2-D
        self.lambda_start, start = [], 0
        for rows in self.rolling_axial:
            self.lambda_start.append(start)
            start += 1 if rows is None else 2
        self.n_lambda = start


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


# The gyroscopic term as dense factors (3 x rows x n entries, rows = 8 per element) up to this
# size; a larger model keeps the sparse element product (a refined mesh: hundreds of DOFs; the
# thesis FE drillstring of Tables 5-6, 6 elements and 42 DOFs, has 3 x 86 x 42 entries: dense).
_DENSE_GYRO_MAX_ENTRIES = 400_000


def _float_no_slip_row(y, z, ydot, zdot, phidot, R, beta):
    """(w_y, w_z, b) of a rolling contact's no-slip row on (ydot, zdot, phidot) = (w_y, w_z, R),
    b = Omega rdot - beta V_rel (contact_geometry.no_slip_row in Python floats, r by sqrt as the
    kernel has always taken it: hypot would move the last bits, and so the steps); None at r = 0."""
    r = math.sqrt(y * y + z * z)
    if not r > 0:
        return None
    rdot = (y * ydot + z * zdot) / r
    tangential = (y * zdot - z * ydot) / r
    return -z / r, y / r, (tangential / r) * rdot - beta * (R * phidot + tangential)


class _FloatKernel:
    """The float derivative path in few numpy calls on small matrices (issue 18).

    One matrix-vector product ``L @ [x; f; tau; 1]`` gives the linear part
    ``A_x x``, the point forces ``f`` (fused contact wrenches, imbalance) through
    the columns of ``G = M^-1 B^T`` at their DOFs, the drive torque ``tau`` (kT theta,
    less the spring change) through ``M^-1 e_top`` and gravity (the constant column).
    The gyroscopic term is exact and bilinear: one row per element and nonzero
    local row r of G_e (8 of 12: lateral and tilt DOFs), ``g_r = (G_e[r] u'_e) Omega_e``
    with Omega_e the mean of the element's nodal spins (and one per lumped Ip), so
    ``a_gyro = -G[:, dofs_r] ((P1 v) * (Om v))``: two small products (a dense
    operator per node spin, 7 x 42 x 84, measured three times slower in a run: it
    does not stay in cache). A model too large for these factors (a refined mesh of
    hundreds of DOFs) keeps the sparse element product; the thesis FE drillstring has
    them. The no-slip rows act through ``H = B M^-1 B^T`` at the contact DOFs: the
    KKT matrix of the active contacts is ``W H_c W^T``
    (W: each contact's three weights), solved in Python floats (a few contacts).
    The generic path (``_constrained``) stays the reference; tests check them equal.
    With fused BoreholeContacts one compiled call fills ``[x; f; tau; 1]`` (``compiled``,
    systems/bha_kernels.py: the loop's numbers to the bit; None: the loop serves every call);
    with 2-D stick contacts one compiled call does the rows and KKT solves of
    ``_constrained_2d``, trial forces included (``compiled_stick``; the same numbers).
    """

    def __init__(self, pre: "_Precomputed", beta: float, rolling_nodes):
        model = pre.model
        self.pre = pre
        self.rolling_nodes = tuple(rolling_nodes)
        n = pre.n
        self.n = n
        self.beta = beta
        B = model.basis()
        self.identity = model.T is None
        G = pre.M_inv @ B.T                         # generalized acceleration per unit physical force
        self.G = G
        n_phys = model.n_phys
        n_rows = model.element_dofs.shape[0] * 12 + 2 * model.n_nodes      # at most
        self.dense_gyro = pre.has_gyro and 3 * n_rows * n <= _DENSE_GYRO_MAX_ENTRIES
        # point forces: six wrench entries per fused contact, (Fy, Fz) per imbalance
        force_dofs = [base + i for base, _ in pre.fused for i in range(DOFS_PER_NODE)]
        force_dofs += [DOFS_PER_NODE * (physical - 1) + dof for physical, _, _ in pre.imbalances
                       for dof in (LAT_Y, LAT_Z)]
        n_forces = len(force_dofs)
        self.fused = [wrench for _, wrench in pre.fused]
        self.imbalances = [(unbalance, phase) for _, unbalance, phase in pre.imbalances]
        self.n_fused_forces = DOFS_PER_NODE * len(pre.fused)
        # the input vector [x; f; tau; 1], rewritten in place each evaluation
        self.forces_at = 2 * n
        self.torque_at = 2 * n + n_forces
        self.inputs = np.zeros(2 * n + n_forces + 2)
        self.inputs[-1] = 1.0
        rows = np.zeros((n, self.inputs.size))
        rows[:, :2 * n] = pre.A_x
        rows[:, self.forces_at:self.torque_at] = G[:, force_dofs]
        self.drive_row = pre.drive_row
        if pre.drive_row is not None:
            rows[:, self.torque_at] = pre.M_inv @ pre.drive_row
        if pre.gravity:
            rows[:, -1] = G @ model.f_gravity
        self.L = rows
        if self.dense_gyro:
            # one row per (element, local row of G_e that is not zero) and per node with Ip:
            # g_phys = sum_rows (P1 u') * (Om u') scattered to the row's DOF; a_gyro = -G g_phys
            local = np.flatnonzero(np.abs(model.element_gyroscopic).max(axis=(0, 2)) > 0)
            P1, Om, out_dofs = [], [], []
            for e, dofs in enumerate(model.element_dofs):
                spin_pair = np.zeros(n_phys)
                spin_pair[[dofs[SPIN], dofs[6 + SPIN]]] = 0.5
                for r in local:
                    row = np.zeros(n_phys)
                    row[dofs] = model.element_gyroscopic[e][r]
                    P1.append(row)
                    Om.append(spin_pair)
                    out_dofs.append(dofs[r])
            for node, ip in enumerate(model.node_polar_inertia):
                if ip:
                    base = node * DOFS_PER_NODE
                    for r, c, sign in ((TILT_Y, TILT_Z, 1.0), (TILT_Z, TILT_Y, -1.0)):
                        row = np.zeros(n_phys)
                        row[base + c] = sign * ip
                        spin = np.zeros(n_phys)
                        spin[base + SPIN] = 1.0
                        P1.append(row)
                        Om.append(spin)
                        out_dofs.append(base + r)
            self.n_gyro = len(out_dofs)
            self.gyro_factors = np.vstack([np.array(P1) @ B, np.array(Om) @ B])   # on v
            self.gyro_out = -G[:, out_dofs]
        # the physical values each evaluation needs, one gather: fused (y, z, ydot, zdot, phidot, xdot),
        # rolling (y, z, ydot, zdot, phidot), imbalance (phi, phidot); indices into [u; u_dot]
        gather = []
        for base, _ in pre.fused:
            gather += [base + LAT_Y, base + LAT_Z, n_phys + base + LAT_Y, n_phys + base + LAT_Z,
                       n_phys + base + SPIN, n_phys + base + AXIAL]
        self.rolling_offset = len(gather)
        for physical, _, _ in pre.rolling:
            base = DOFS_PER_NODE * (physical - 1)
            gather += [base + LAT_Y, base + LAT_Z, n_phys + base + LAT_Y, n_phys + base + LAT_Z,
                       n_phys + base + SPIN]
            if pre.any_axial:
                gather.append(n_phys + base + AXIAL)
        self.imbalance_offset = len(gather)
        for physical, _, _ in pre.imbalances:
            base = DOFS_PER_NODE * (physical - 1)
            gather += [base + SPIN, n_phys + base + SPIN]
        gather = np.array(gather, dtype=int)
        if self.identity:
            self.gather_index = gather                  # [u; u_dot] is the state itself
            self.gather_matrix = None
        else:
            both = np.zeros((2 * n_phys, 2 * n))
            both[:n_phys, :n] = B
            both[n_phys:, n:] = B
            self.gather_matrix = both[gather]
        # rolling contacts: (y, z, phi) DOFs of each, their G columns and compliance block
        dofs = []
        for physical, _, _ in pre.rolling:
            base = DOFS_PER_NODE * (physical - 1)
            dofs += [base + LAT_Y, base + LAT_Z, base + SPIN]
        self.radii = [radius for _, radius, _ in pre.rolling]
        self.n_rolling = len(pre.rolling)
        if dofs:
            self.G_rolling = G[:, dofs]                           # (n, 3K)
            H = B[dofs] @ G[:, dofs]                              # (3K, 3K)
            # its 3 x 3 blocks by contact pair, flattened Python floats
            self.H_blocks = [[H[3 * i:3 * i + 3, 3 * j:3 * j + 3].reshape(-1).tolist()
                              for j in range(len(pre.rolling))] for i in range(len(pre.rolling))]
            self.B_rolling = None if self.identity else B[dofs]
            self.rolling_dofs = np.array(dofs, dtype=int)
        self.any_axial = pre.any_axial
        if pre.any_axial:
            # the 2-D stick: six DOFs per contact (y, z, phi, x, tilt_y, tilt_z), the compliance
            # H6 = B M^-1 B^T on them; rows and solves in small numpy arrays
            dofs6 = []
            for physical, _, _ in pre.rolling:
                base = DOFS_PER_NODE * (physical - 1)
                dofs6 += [base + LAT_Y, base + LAT_Z, base + SPIN, base + AXIAL, base + TILT_Y, base + TILT_Z]
            self.G6 = G[:, dofs6]
            H6 = B[dofs6] @ G[:, dofs6]
            # its 6 x 6 blocks by contact pair as nested Python floats (rows solved in floats)
            self.H6_blocks = [[H6[6 * i:6 * i + 6, 6 * j:6 * j + 6].tolist() for j in range(len(pre.rolling))]
                              for i in range(len(pre.rolling))]
            self.B6 = None if self.identity else B[dofs6]
            self.dofs6 = np.array(dofs6, dtype=int)
            self.axial = [rows is not None for rows in pre.rolling_axial]
            self.lambda_start = pre.lambda_start
            self.n_lambda = pre.n_lambda
            # the same solves compiled (bha_kernels.CompiledStick; None: the Python floats below)
            self.compiled_stick = None
            if bha_kernels.enabled():
                self.compiled_stick = bha_kernels.CompiledStick(self)
        # the compiled fill of [x; f; tau; 1] (None: free_acceleration's loop serves every call)
        self.compiled = self._build_compiled()

    def _build_compiled(self):
        """bha_kernels.CompiledInputs where it covers this BHA (bha_kernels.covers), else None."""
        contacts = [getattr(wrench, "__self__", None) for wrench in self.fused]
        if not bha_kernels.enabled() or not bha_kernels.covers(contacts):
            return None
        return bha_kernels.CompiledInputs(self, contacts)

    def free_acceleration(self, x, modes, table_angle, drive_gain, change, extra, held=None):
        """Acceleration without rolling constraints and the gathered physical values.

        ``modes``: fused contacts' mode codes; ``table_angle * drive_gain``: the drive
        torque's rotary-table part (kT theta); ``change``: kT - kT0 or None; ``extra``:
        generalized accelerations from the ports (or None); ``held``: per fused contact its held
        slip direction or () (None: none holds one)."""
        if self.compiled is not None:
            # one compiled call fills the inputs (the loop below) for the common case; None: a
            # case it leaves to the loop
            values = self.compiled(x, modes, table_angle * drive_gain, change, held)
            if values is not None:
                return self._accelerations(x, extra), values
        n = self.n
        inputs = self.inputs
        inputs[:2 * n] = x
        values = (x[self.gather_index] if self.identity else self.gather_matrix @ x).tolist()
        at = self.forces_at
        for j, wrench in enumerate(self.fused):
            k = 6 * j
            if held is not None and held[j]:
                w = wrench(values[k], values[k + 1], values[k + 2], values[k + 3], values[k + 4],
                           values[k + 5], int(modes[j]), held=held[j])
            else:
                w = wrench(values[k], values[k + 1], values[k + 2], values[k + 3], values[k + 4],
                           values[k + 5], int(modes[j]))
            inputs[at + k:at + k + 6] = 0.0 if w is None else w
        if self.imbalances:
            k = self.imbalance_offset
            f = at + self.n_fused_forces
            for j, (unbalance, phase) in enumerate(self.imbalances):
                phi, phidot = values[k + 2 * j], values[k + 2 * j + 1]
                force = unbalance * phidot * phidot
                inputs[f + 2 * j] = force * math.cos(phi + phase)
                inputs[f + 2 * j + 1] = force * math.sin(phi + phase)
        if self.drive_row is not None:
            torque = table_angle * drive_gain
            if change is not None:
                torque -= change * float(self.drive_row @ x[:n])
            inputs[self.torque_at] = torque
        return self._accelerations(x, extra), values

    def _accelerations(self, x, extra):
        """L @ inputs, the gyroscopic term and ``extra``: the free acceleration once ``inputs`` is filled."""
        n = self.n
        a = self.L @ self.inputs
        if self.dense_gyro:
            factors = self.gyro_factors @ x[n:]
            a += self.gyro_out @ (factors[:self.n_gyro] * factors[self.n_gyro:])
        elif self.pre.has_gyro:
            u_dot = x[n:] if self.identity else self.pre.T_dense @ x[n:]
            a -= self.G @ self.pre.gyroscopic_forces(u_dot)
        if extra is not None:
            a = a + extra
        return a

    def constrained(self, a, values, active, trial=False, axial=None):
        """(acceleration, lambda per rolling contact) as TimoshenkoBHA._constrained; ``axial``: per
        contact whether its 2-D stick's axial row is in (None: ``self.axial``; the dwelling bit's
        gauge contact leaves it out while the rock holds the node, see TimoshenkoBHA)."""
        if self.any_axial:
            return self._constrained_2d(a, values, active, trial, axial)
        K = self.n_rolling
        lam = [0.0] * K
        if not K or not (trial or True in active):
            return a, lam
        on = [k for k in range(K) if active[k]]
        a_c = (a[self.rolling_dofs] if self.identity else self.B_rolling @ a).tolist()
        weights, rhs = {}, {}
        off = self.rolling_offset
        beta = self.beta
        for k in (range(K) if trial else on):
            R = self.radii[k]
            row = _float_no_slip_row(*values[off + 5 * k:off + 5 * k + 5], R, beta)
            if row is None:
                continue
            wy, wz, b = row
            weights[k] = (wy, wz, R)
            rhs[k] = b - (wy * a_c[3 * k] + wz * a_c[3 * k + 1] + R * a_c[3 * k + 2])
        for k in on:
            if k not in weights:
                raise ParameterError(f"rolling contact at node {self.rolling_nodes[k]}: r = 0, "
                                     f"the node is not against the wall")
        # KKT matrix entries S_ij = w_i . H_ij w_j (symmetric, positive definite)
        blocks = self.H_blocks
        S = {}
        for i in weights:
            wi0, wi1, wi2 = weights[i]
            for j in weights:
                if j < i:
                    continue
                wj0, wj1, wj2 = weights[j]
                h = blocks[i][j]
                S[i, j] = S[j, i] = (wi0 * (h[0] * wj0 + h[1] * wj1 + h[2] * wj2)
                                     + wi1 * (h[3] * wj0 + h[4] * wj1 + h[5] * wj2)
                                     + wi2 * (h[6] * wj0 + h[7] * wj1 + h[8] * wj2))
        if on:
            solution = _solve_symmetric(S, rhs, on)
            combination = [0.0] * (3 * K)
            for k, value in zip(on, solution):
                lam[k] = value
                wy, wz, R = weights[k]
                combination[3 * k:3 * k + 3] = value * wy, value * wz, value * R
            a = a + self.G_rolling @ np.array(combination)
        if trial:
            for k in weights:
                if not active[k]:
                    lam[k] = _solve_symmetric(S, rhs, on + [k])[-1]
        return a, lam

    def _constrained_2d(self, a, values, active, trial, axial=None):
        """constrained() with 2-D stick contacts: per contact its no-slip row and, for a 2-D
        stick, the axial row xdot = 0 (J = e_x) whose force enters as the contact's axial friction
        does (B = e_x + R e_z e_tilt_y - R e_y e_tilt_z: the force acts at the contact point), so
        the KKT matrix J H B^T is not symmetric; lambda flat, (lambda_t[, lambda_x]) per contact.
        ``compiled_stick`` does the rows and solves in one compiled call, to the bit. ``axial``:
        per contact whether its axial row is in (None: ``self.axial``)."""
        if axial is None:
            axial = self.axial
        K = self.n_rolling
        if not K or not (trial or True in active):
            return a, [0.0] * self.n_lambda
        if self.compiled_stick is not None:
            a_c = a[self.dofs6] if self.identity else self.B6 @ a
            lam, combination = self.compiled_stick(a_c, values, active, trial, axial)
            if True in active:
                a = a + self.G6 @ combination
            return a, lam
        lam = [0.0] * self.n_lambda
        on = [k for k in range(K) if active[k]]
        a_c = (a[self.dofs6] if self.identity else self.B6 @ a).tolist()
        rows = {}       # contact -> its rows, each (J entries, B entries, rhs); entries (local DOF, weight)
        off = self.rolling_offset
        beta = self.beta
        for k in (range(K) if trial else on):
            y, z, ydot, zdot, phidot, xdot = values[off + 6 * k:off + 6 * k + 6]
            R = self.radii[k]
            row = _float_no_slip_row(y, z, ydot, zdot, phidot, R, beta)
            if row is None:
                continue
            wy, wz, b = row
            c = 6 * k
            no_slip = ((0, wy), (1, wz), (2, R))
            these = [(no_slip, no_slip, b - (wy * a_c[c] + wz * a_c[c + 1] + R * a_c[c + 2]))]
            if axial[k]:
                # J = e_x; B = (1, R e_z, -R e_y) on (x, tilt_y, tilt_z), e_z = -wy, e_y = wz
                these.append((((3, 1.0),), ((3, 1.0), (4, -R * wy), (5, -R * wz)), -beta * xdot - a_c[c + 3]))
            rows[k] = these
        for k in on:
            if k not in rows:
                raise ParameterError(f"rolling contact at node {self.rolling_nodes[k]}: r = 0, "
                                     f"the node is not against the wall")
        if on:
            solution = self._solve_2d(rows, on)
            combination = [0.0] * (6 * K)
            at = 0
            for k in on:
                start = self.lambda_start[k]
                for i, (_, B, _) in enumerate(rows[k]):
                    value = solution[at]
                    lam[start + i] = value
                    at += 1
                    for dof, weight in B:
                        combination[6 * k + dof] += value * weight
            a = a + self.G6 @ np.array(combination)
        if trial:
            for k in rows:
                if not active[k]:
                    m = len(rows[k])
                    lam[self.lambda_start[k]:self.lambda_start[k] + m] = self._solve_2d(rows, on + [k])[-m:]
        return a, lam

    def _solve_2d(self, rows, chosen):
        """Multipliers of the rows of the contacts ``chosen`` (flat list): S = J H B^T in Python floats
        (not symmetric: an axial row's J and B differ)."""
        flat = [(k, row) for k in chosen for row in rows[k]]
        blocks = self.H6_blocks
        S = []
        for ka, (J, _, _) in flat:
            line = []
            for kb, (_, B, _) in flat:
                h = blocks[ka][kb]
                line.append(sum(wi * sum(h[i][j] * wj for j, wj in B) for i, wi in J))
            S.append(line)
        return _solve_floats(S, [row[2] for _, row in flat])


def _solve_symmetric(S, b, chosen):
    """Solve the symmetric system S[chosen, chosen] x = b[chosen] (S, b: dicts by contact) in
    Python floats: closed forms up to three unknowns (S is positive definite: the compliance
    of the structure seen through the no-slip rows), elimination beyond."""
    n = len(chosen)
    if n == 1:
        i, = chosen
        return [b[i] / S[i, i]]
    if n == 2:
        i, j = chosen
        a, c, d = S[i, i], S[i, j], S[j, j]
        det = a * d - c * c
        return [(d * b[i] - c * b[j]) / det, (a * b[j] - c * b[i]) / det]
    if n == 3:
        i, j, k = chosen
        a, d, e = S[i, i], S[i, j], S[i, k]
        f, g, h = S[j, j], S[j, k], S[k, k]
        # cofactors of the symmetric [[a, d, e], [d, f, g], [e, g, h]]
        A, B, C = f * h - g * g, e * g - d * h, d * g - e * f
        D, E, F = a * h - e * e, d * e - a * g, a * f - d * d
        det = a * A + d * B + e * C
        bi, bj, bk = b[i], b[j], b[k]
        return [(A * bi + B * bj + C * bk) / det, (B * bi + D * bj + E * bk) / det,
                (C * bi + E * bj + F * bk) / det]
    return _solve_floats([[S[p, q] for q in chosen] for p in chosen], [b[p] for p in chosen])


def _solve_floats(A, b):
    """Gaussian elimination with partial pivoting on a few Python floats (no numpy call)."""
    n = len(b)
    if n == 1:
        return [b[0] / A[0][0]]
    A = [row[:] for row in A]
    b = list(b)
    for i in range(n):
        p = max(range(i, n), key=lambda r: abs(A[r][i]))
        if p != i:
            A[i], A[p] = A[p], A[i]
            b[i], b[p] = b[p], b[i]
        pivot = A[i][i]
        for r in range(i + 1, n):
            factor = A[r][i] / pivot
            if factor:
                row_i, row_r = A[i], A[r]
                for c in range(i, n):
                    row_r[c] -= factor * row_i[c]
                b[r] -= factor * b[i]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        x[i] = (b[i] - sum(A[i][c] * x[c] for c in range(i + 1, n))) / A[i][i]
    return x


# float and AutoDiffXd only: a symbolic instantiation would make Drake probe the
# derivatives with Expressions (branches on r > 0 cannot be symbolic).
@TemplateSystem.define("TimoshenkoBHA_", T_list=[float, AutoDiffXd])
def TimoshenkoBHA_(T):

    class Impl(LeafSystem_[T]):
        __doc__ = __doc__

        def _construct(self, model: StructuralModel, attachment_nodes=None, rolling_contacts=(),
                       gravity: bool = False, include_imbalance: bool = True,
                       constraint_stabilization: float = CONSTRAINT_STABILIZATION, fused_contacts=(),
                       dwelling_bit=None, converter=None, _shared=None):
            LeafSystem_[T].__init__(self, converter)
            if dwelling_bit is not None and T != float:
                raise ParameterError("dwelling_bit: float only")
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
            # (node, radius) or (node, radius, axial): axial True holds the 2-D stick (V_rel = 0
            # and the node's xdot = 0), lambda = (lambda_t, lambda_x)
            rolling_contacts = tuple((int(entry[0]), float(entry[1]), bool(entry[2]) if len(entry) > 2 else False)
                                     for entry in rolling_contacts)
            for node, radius, _ in rolling_contacts:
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
            # float: the fast derivative path (_FloatKernel); AutoDiff: the generic one
            self._kernel = (_FloatKernel(pre, self.beta, [node for node, _, _ in rolling_contacts])
                            if T == float else None)
            n = model.n
            self.DeclareContinuousState(n, n, 0)
            self._stuck_index = None
            if T == float and pre.any_axial:
                # a 2-D stick starts with the slip its stop left (|sdot| x the event isolation
                # window, and the slip across the held direction): at the next step's start the
                # BHA's velocities are projected onto the rows of the rolling set, an impulse at
                # the contact points (J v = 0; B: where the impulse acts), instead of leaving the
                # residual to the constraint stabilization (100/s)
                self._stuck_index = self.DeclareAbstractState(Value((False,) * len(pre.rolling)))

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
            # the held slip directions (d_t, d_x) of the fused 2-D stick contacts (BoreholeContact
            # slip_direction), in the order of fused_contacts
            self.slip_directions_port = None
            if pre.fused_held:
                self.slip_directions_port = self.DeclareVectorInputPort("contact_slip_directions",
                                                                        2 * len(pre.fused_held))
            self._declare_dwelling_bit(dwelling_bit, n_desc)
            if self._stuck_index is not None or self.bit_dwelling_port is not None:
                self.DeclarePerStepUnrestrictedUpdateEvent(self._per_step_projections)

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
                self.DeclareVectorOutputPort("rolling_force", pre.n_lambda, self._calc_rolling_force,
                                             prerequisites_of_calc={self.all_sources_ticket()})

            self.output_fields = {
                "state": tuple(f"q{i}" for i in range(n)) + tuple(f"qdot{i}" for i in range(n)),
                "node_kinematics": tuple(f"n{k + 1}.{f}" for k in range(n_nodes) for f in NODE_KINEMATICS_FIELDS),
                "energy": ("kinetic", "potential", "total"),
                "drive_torque": ("torque",),
                "rolling_force": tuple(name for node, _, axial in rolling_contacts
                                       for name in ((f"node{node}", f"node{node}_axial") if axial
                                                    else (f"node{node}",))),
            }
            for node in pre.attachment_nodes:
                self.output_fields[f"kinematics_node{node}"] = NODE_KINEMATICS_FIELDS
            if self.bit_dwelling_port is not None:
                self.output_fields["bit_dwell_force"] = ("wear_flat_force", "compliance")

        def _construct_copy(self, other, converter=None):
            model, nodes, rolling, gravity, imbalance, beta, fused = other._args
            Impl._construct(self, model, nodes, rolling, gravity, imbalance, beta, fused, converter=converter,
                            _shared=other._pre, dwelling_bit=other._dwelling_bit_node)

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
                held = self._held_directions(context) or [()] * len(pre.fused)
                position = u[pre.fused_positions].tolist()
                velocity = u_dot[pre.fused_velocities].tolist()
                for j, ((base, wrench), mode) in enumerate(zip(pre.fused, modes)):
                    values = wrench(position[2 * j], position[2 * j + 1], velocity[4 * j], velocity[4 * j + 1],
                                    velocity[4 * j + 2], velocity[4 * j + 3], int(mode), held=held[j])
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

        def _check_on_wall(self, rows, on):
            """A rolling contact needs r > 0 (its row is None at the hole's centre)."""
            for k in on:
                if rows[k] is None:
                    raise ParameterError(f"rolling contact at node {self._args[2][k][0]}: r = 0, "
                                         f"the node is not against the wall")

        def _constrained(self, context, trial: bool = False):
            """(acceleration, lambda per rolling contact).

            With ``trial``, lambda of a contact that is not rolling is its trial
            force: the multiplier it would carry if it started rolling now (the
            KKT system of the active contacts plus itself); 0 where r = 0.
            """
            pre = self._pre
            a, q, v, u, u_dot = self._free_acceleration(context)
            if pre.any_axial:
                return self._constrained_2d(context, a, u, u_dot, trial)
            lam = np.zeros(len(pre.rolling), dtype=a.dtype)
            if not pre.rolling:
                return a, lam
            active = self._active(context)
            if not (trial or active.any()):
                return a, lam
            on = [k for k in range(len(pre.rolling)) if active[k]]
            rows = self._rolling_rows(u, u_dot, a, None if trial else on)
            self._check_on_wall(rows, on)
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

        def _held_directions(self, context):
            """Per fused contact its held slip direction (d_t, d_x) or () (None without the port, or
            where no contact holds one: the same for the callers)."""
            pre = self._pre
            if self.slip_directions_port is None or not self.slip_directions_port.HasValue(context):
                return None
            values = self.slip_directions_port.EvalBasicVector(context).value().tolist()
            if not any(values):
                return None
            held = [()] * len(pre.fused)
            for i, j in enumerate(pre.fused_held):
                if values[2 * i] != 0.0 or values[2 * i + 1] != 0.0:
                    held[j] = (values[2 * i], values[2 * i + 1])
            return held

        def _stick_rows(self, k, u, u_dot, a, axial=None):
            """Rows of rolling contact k as (J, B, rhs) in generalized coordinates (B: how its
            force enters; J = B for the no-slip row), or None where r = 0. A 2-D stick adds the
            axial row xdot = 0, J = e_x, B = e_x + R e_z e_tilt_y - R e_y e_tilt_z (the axial
            force acts at the contact point, as the contact's axial friction)."""
            pre = self._pre
            physical, radius, T_rows = pre.rolling[k]
            base = DOFS_PER_NODE * (physical - 1)
            y, z = u[base + LAT_Y], u[base + LAT_Z]
            row = no_slip_row(y, z, u_dot[base + LAT_Y], u_dot[base + LAT_Z], u_dot[base + SPIN], radius, self.beta)
            if row is None:
                return None
            (jy, jz, jphi), rhs, _ = row
            J = jy * T_rows[0] + jz * T_rows[1] + jphi * T_rows[2]
            rows = [(J, J, rhs - J @ a)]
            if axial is not None and not axial[k]:
                return rows             # the axial row left out (the dwelling bit's gauge)
            axial = pre.rolling_axial[k]
            if axial is not None:
                r = radial_position(y, z)
                J_x = axial[0]
                B_x = axial[0] + (radius * z / r) * axial[1] - (radius * y / r) * axial[2]
                rows.append((J_x, B_x, -self.beta * u_dot[base + AXIAL] - J_x @ a))
            return rows

        def _kkt_2d(self, rows, chosen):
            """Multipliers of the contacts ``chosen`` (flat) and M^-1 B^T."""
            J = np.array([row[0] for k in chosen for row in rows[k]])
            B = np.array([row[1] for k in chosen for row in rows[k]])
            rhs = np.array([row[2] for k in chosen for row in rows[k]])
            MB = self._pre.M_inv @ B.T
            S = J @ MB
            if S.dtype == object:
                return _solve_object(S, rhs), MB
            return np.linalg.solve(S, rhs.astype(float)), MB

        def _constrained_2d(self, context, a, u, u_dot, trial):
            """_constrained with 2-D stick contacts (see _stick_rows); lambda flat, per contact
            (lambda_t[, lambda_x])."""
            pre = self._pre
            lam = np.zeros(pre.n_lambda, dtype=a.dtype)
            active = self._active(context)
            if not (trial or active.any()):
                return a, lam
            on = [k for k in range(len(pre.rolling)) if active[k]]
            rows = {k: self._stick_rows(k, u, u_dot, a) for k in (range(len(pre.rolling)) if trial else on)}
            self._check_on_wall(rows, on)
            constrained = a
            if on:
                solution, MB = self._kkt_2d(rows, on)
                constrained = a + MB @ solution
                at = 0
                for k in on:
                    for i in range(len(rows[k])):
                        lam[pre.lambda_start[k] + i] = solution[at]
                        at += 1
            if trial:
                for k, these in rows.items():
                    if not active[k] and these is not None:
                        solution = self._kkt_2d(rows, on + [k])[0]
                        for i in range(len(these)):
                            lam[pre.lambda_start[k] + i] = solution[len(solution) - len(these) + i]
            return constrained, lam

        def _per_step_projections(self, context, state):
            """The per-step event of both velocity projections, a new 2-D stick's and a dwelling
            bit's entry, in turn on one state: Drake hands each per-step handler of a system the
            step-start Context, so two handlers would overwrite each other's velocities. Also the
            bit gauge's stick when the bit's dwelling ends (see ``_dwelling_ends_now``)."""
            x = context.get_continuous_state_vector().CopyToVector()
            changed = False
            if self._stuck_index is not None:
                now = tuple(bool(flag) for flag in self._active(context))
                before = context.get_abstract_state(self._stuck_index).get_value()
                if now != before:
                    state.get_mutable_abstract_state(self._stuck_index).set_value(now)
                    changed = True
                    if any(on and not was for on, was in zip(now, before)):
                        x = self._project_new_sticks(now, x, self._dwelling_now(context))
            written = False         # the dwelling flag only (the bit's entry projection still runs)
            if self._dwelt_index is not None:
                dwelling = self._dwelling_now(context) and not self._dwelling_ends_now(context)
                if dwelling != context.get_abstract_state(self._dwelt_index).get_value():
                    state.get_mutable_abstract_state(self._dwelt_index).set_value(dwelling)
                    written = True
                    if not dwelling and self._gauge_slips(context, x):
                        # after any new stick's projection above (x): every axial row in now
                        x = self._project_new_sticks(tuple(bool(f) for f in self._active(context)), x)
                        changed = True
            # the bit's entry velocity is of the step-start Context: after a stick's projection
            # it is out of date, so the bit's waits for the next step (it is still there then)
            if self.bit_dwelling_port is not None and not changed:
                projected = self._project_bit_velocity(context, x)
                if projected is not None:
                    x, changed = projected, True
            if not changed:
                return EventStatus.Succeeded() if written else EventStatus.DidNothing()
            state.get_mutable_continuous_state().get_mutable_vector().SetFromVector(x)
            return EventStatus.Succeeded()

        def _dwelling_ends_now(self, context):
            """Whether the dwelling bit leaves dwelling at this instant: its wear-flat force (this
            BHA's multiplier) at or past an end of its range [0, a l sigma]. That is where PdcBit
            switches, by its LiftsOffGuard or StartsCuttingGuard (isolated where the guard is <= 0)
            or by its per-step check of a force that jumped (a stick starting or breaking), in an
            update of this same instant from the same Context. The gauge's axial row then comes
            back with the node creeping at S' phi' (~5e-6 m/s, Table 6): projected at this instant
            (``_per_step_projections``) instead of decaying through the stabilization (100 /s)."""
            force = self._bit_dwell_force_port.Eval(context)[0]
            return not 0.0 < force < self._bit_row(context)[_FORCE_LIMIT]

        def _gauge_slips(self, context, x):
            """Whether a rolling 2-D stick whose axial row was left out while the bit dwelt (the
            gauge) slips axially faster than BIT_PROJECTION_SPEED in the state ``x``."""
            active = self._active(context)
            u_dot = self._physical(x[self._pre.n:])
            return any(active[k] and not self._dwell_axial[k]
                       and abs(u_dot[DOFS_PER_NODE * (self._pre.rolling[k][0] - 1) + AXIAL]) > BIT_PROJECTION_SPEED
                       for k in range(len(self._pre.rolling)))

        def _dwelling_now(self, context):
            """Whether the bit's dwell row is active (False without a dwelling bit)."""
            row = self._bit_row(context)
            return row is not None and row[0] > 0.5

        def _project_new_sticks(self, now, x, dwelling=False):
            """When a contact has joined the rolling set ``now``: v <- v - M^-1 B^T (J M^-1 B^T)^-1
            J v over the rows of every rolling contact (J v: their V_rel and xdot), so the new
            stick starts with zero slip (``dwelling``: without the gauge's axial row, the rock's).
            Returns the state (unchanged where some r = 0: the derivatives report it)."""
            pre = self._pre
            q, v = x[:pre.n], x[pre.n:]
            u, u_dot = self._physical(q), self._physical(v)
            on = [k for k in range(len(pre.rolling)) if now[k]]
            axial = self._dwell_axial if dwelling else None
            rows = {k: self._stick_rows(k, u, u_dot, np.zeros(pre.n), axial) for k in on}
            if any(these is None for these in rows.values()):
                return x
            J = np.array([row[0] for k in on for row in rows[k]])
            B = np.array([row[1] for k in on for row in rows[k]])
            MB = pre.M_inv @ B.T
            v = v - MB @ np.linalg.solve(J @ MB, J @ v)
            return np.concatenate([q, v])


        # --- the PDC bit's dwelling constraint (zero depth of cut) ---------------------
        def _declare_dwelling_bit(self, node, n_desc):
            """Input ``bit_dwelling`` (PdcBit.dwell_row) and output ``bit_dwell_force`` (the
            wear-flat multiplier lambda, N, and the compliance: the row's acceleration per
            newton of it, 1/kg) for a PDC bit at description node ``node``. While the
            row is active the derivatives hold the bit on the rock surface,

                x'' - S' phi'' = feedforward - 2 beta (x' - S' phi') - beta^2 (x - P),

            with the rock's wrench lambda * unit_wrench at the bit node. The rolling rows stay
            as they are: the acceleration they give is affine in the free acceleration, so two
            of their solves (without and with a unit wear-flat force) give lambda exactly,
            whatever rolling set is active. Inactive: the port reports the trial lambda."""
            self._dwelling_bit_node = None if node is None else int(node)
            self.bit_dwelling_port = self.bit_dwelling_active_port = None
            # per rolling contact whether its axial row is in while the bit dwells (None: all as
            # without dwelling): the bit gauge's 2-D stick leaves its axial row to the rock
            self._dwell_axial = None
            self._dwelt_index = None
            if node is None:
                return
            check_integer("dwelling bit node", node, low=1, high=n_desc)
            gauge = [k for k, (n, _, axial) in enumerate(self._args[2]) if int(n) == int(node) and axial]
            if gauge:
                # a 2-D stick at the bit node (the gauge) and the dwell row both hold the node's
                # axial velocity: with both rows the KKT system is singular (the dwell force's
                # response is 0). While the bit dwells the rock holds the node and the gauge
                # rolls with its lateral row only, axial wall friction 0: the split of the axial
                # load between a unilateral rock contact and a static friction reaction is
                # indeterminate, and the least friction that satisfies both (0, as long as the
                # rock's force is in its dwelling range, PdcBit's events) is chosen; static
                # friction arises only where needed to prevent slip, and the rock prevents it.
                # With a sloped rock surface (S' != 0) both rows would also pin the spin
                # (x' = 0 = S' phi'): the gauge then slides axially at the creep S' phi' without
                # friction. Cutting or off bottom the 2-D stick holds the node as elsewhere.
                dwell_axial = list(self._kernel.axial)
                for k in gauge:
                    dwell_axial[k] = False
                self._dwell_axial = np.array(dwell_axial, dtype=bool)
                # whether the velocities were last made consistent with the bit dwelling: where that
                # ends with the gauge rolling, its stick's rows are projected (_per_step_projections)
                self._dwelt_index = self.DeclareAbstractState(Value(False))
            model = self.model
            first = DOFS_PER_NODE * (model.node_of(int(node)) - 1)
            B = model.basis()
            self._bit_G = self._pre.M_inv @ B[first:first + DOFS_PER_NODE].T   # (n, 6): a per unit wrench
            self._bit_axial_row = np.array(B[first + AXIAL], dtype=float)
            self._bit_spin_row = np.array(B[first + SPIN], dtype=float)
            self.bit_dwelling_port = self.DeclareVectorInputPort("bit_dwelling", len(DWELL_ROW_FIELDS))
            # PdcBit.dwelling: the mode alone, read every evaluation (the row only when needed)
            self.bit_dwelling_active_port = self.DeclareVectorInputPort("bit_dwelling_active", 1)
            # the bit enters dwelling with x' - S' phi' up to its entry tolerance: one velocity
            # projection at the next step start takes it to 0 (an inelastic stop along the
            # constrained response to the wear-flat force, which keeps the rolling rows);
            # DidNothing otherwise (no state write, no cache invalidation: results unchanged)
            self._bit_dwell_force_port = self.DeclareVectorOutputPort(
                "bit_dwell_force", 2, self._calc_bit_dwell_force, prerequisites_of_calc={self.all_sources_ticket()})

        def _bit_row(self, context, needed: bool = False):
            """The bit's dwell row as floats; None without a connected dwelling bit, or when the
            bit does not dwell and the row is not ``needed`` (for a trial force)."""
            port = self.bit_dwelling_port
            if port is None:
                return None
            # (HasValue evaluates a connected port: ask the cheap one first)
            active = self.bit_dwelling_active_port
            if not needed and active.HasValue(context) and active.EvalBasicVector(context).GetAtIndex(0) < 0.5:
                return None
            if not port.HasValue(context):
                return None
            return port.EvalBasicVector(context).value().tolist()

        def _hold_bit(self, row, constrain, a, trial):
            """(acceleration, rolling lambdas, wear-flat lambda, compliance) with the bit held on
            the rock; compliance = -(row's acceleration per unit lambda), 1/kg."""
            a0, lam0 = constrain(a, trial)
            a1, lam1 = constrain(a + self._bit_G @ np.array(row[5:11]), trial)
            slope = row[1]
            e0 = float(self._bit_axial_row @ a0) - slope * float(self._bit_spin_row @ a0)
            e1 = float(self._bit_axial_row @ a1) - slope * float(self._bit_spin_row @ a1) - e0
            beta = self.beta
            target = row[2] - 2.0 * beta * row[3] - beta * beta * row[4]
            force = (target - e0) / e1
            lam = [l0 + force * (l1 - l0) for l0, l1 in zip(lam0, lam1)]
            return a0 + force * (a1 - a0), lam, force, -e1, a1 - a0

        def _project_bit_velocity(self, context, x):
            """The state with the dwelling bit's entry velocity x' - S' phi' (row[3], of the
            step-start Context) taken to 0, or None where there is nothing to project."""
            row = self._bit_row(context)
            if row is None or row[0] < 0.5 or abs(row[3]) <= BIT_PROJECTION_SPEED:
                return None
            *_, compliance, response = self._fast_constrained(context, x, bit_force=True, response=True)
            # J (v + p response) = 0 with J response = -compliance
            x = x.copy()
            x[self._pre.n:] += (row[3] / compliance) * response
            return x

        def _calc_bit_dwell_force(self, context, output):
            x = context.get_continuous_state_vector().CopyToVector()
            output.SetFromVector(self._fast_constrained(context, x, bit_force=True)[2:4])

        # --- dynamics -----------------------------------------------------------
        def _kernel_inputs(self, context):
            """What the float kernel reads besides x: (modes, rolling set, table angle, kT,
            port forces or None)."""
            modes = (self.contact_modes_port.EvalBasicVector(context).value().tolist()
                     if self.contact_modes_port is not None else [])
            active = (self.rolling_active_port.EvalBasicVector(context).value().tolist()
                      if self.rolling_active_port is not None and self.rolling_active_port.HasValue(context)
                      else [0.0] * len(self._pre.rolling))
            angle = gain = 0.0
            if self._drive_index is not None:
                gain = context.get_numeric_parameter(self._drive_index).GetAtIndex(0)
                if self.rotary_table_port.HasValue(context):
                    angle = self.rotary_table_port.EvalBasicVector(context).GetAtIndex(0)
            return modes, active, angle, gain, self._port_forces(context)

        def _fast_constrained(self, context, x, trial: bool = False, bit_force: bool = False,
                              response: bool = False):
            """_constrained through the float kernel: (acceleration, list of lambda); with a
            dwelling bit whose row is active, held on the rock (``bit_force``: also return its
            lambda, the trial force if the row is not active)."""
            pre = self._pre
            kernel = self._kernel
            modes, active, angle, gain, extra = self._kernel_inputs(context)
            change = None               # kT - kT0: K holds kT0
            if self._drive_index is not None and gain != pre.drive_stiffness:
                change = gain - pre.drive_stiffness
            a, values = kernel.free_acceleration(x, modes, angle, gain, change,
                                                 None if extra is None else kernel.G @ extra,
                                                 self._held_directions(context))
            rolling = [value > 0.5 for value in active]

            row = self._bit_row(context, needed=bit_force)
            held = row is not None and (bit_force or row[0] > 0.5)
            # the bit held on the rock (or its trial force): the gauge's axial row is the rock's
            axial = self._dwell_axial if held else None

            def constrain(acceleration, trial_forces):
                if not pre.rolling:
                    return acceleration, []
                return kernel.constrained(acceleration, values, rolling, trial_forces, axial)
            if not held:
                return constrain(a, trial)
            return self._hold_bit(row, constrain, a, trial)[:5 if response else 4 if bit_force else 2]

        def _port_forces(self, context):
            """Physical forces from the nodal_forces and wrench_node<N> ports (None if none connected)."""
            f = None
            if self.nodal_forces_port.HasValue(context):
                f = np.array(self.nodal_forces_port.Eval(context))
            for node, physical in zip(self._pre.attachment_nodes, self._pre.attachment_phys_node):
                port = self.wrench_ports[node]
                if port.HasValue(context):
                    if f is None:
                        f = np.zeros(self.model.n_phys)
                    start = DOFS_PER_NODE * (physical - 1)
                    f[start:start + DOFS_PER_NODE] += port.Eval(context)
            return f

        def DoCalcTimeDerivatives(self, context, derivatives):
            if self._kernel is not None:
                x = context.get_continuous_state_vector().CopyToVector()
                a, _ = self._fast_constrained(context, x)
                xdot = np.concatenate([x[self._pre.n:], a])
                if not math.isfinite(xdot.sum()):       # one reduction; the guard names the entries
                    require_finite(self, context, xdot)
                derivatives.get_mutable_vector().SetFromVector(xdot)
                return
            a, _ = self._constrained(context)       # AutoDiff: no dwelling bit (float only)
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
            if self._pre.T_is_identity:
                # [u; u'] is the state itself: one gather (the bit reads this port every evaluation)
                output.SetFromVector(context.get_continuous_state_vector().CopyToVector()[self._pre.kinematics_flat])
                return
            output.SetFromVector(self._all_kinematics(context).reshape(-1))

        def _make_node_kinematics(self, physical):
            index = self._pre.kinematics_index[physical - 1]
            if self._pre.T_is_identity:
                def gather(context, output):
                    output.SetFromVector(context.get_continuous_state_vector().CopyToVector()[index])
                return gather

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
            if self._kernel is not None:
                lam = self._fast_constrained(context, context.get_continuous_state_vector().CopyToVector(),
                                             trial=True)[1]
                output.SetFromVector(lam)
                return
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
