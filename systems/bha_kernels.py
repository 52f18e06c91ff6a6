"""The FE BHA's free acceleration with fused contacts as one compiled call (numba; issue 18).

:meth:`TimoshenkoBHA._FloatKernel.free_acceleration` runs at every derivative evaluation: a
gather of the node values, each fused contact's :meth:`BoreholeContact.wrench` in Python floats
(~3 us a contact), the imbalance forces, the drive torque, then ``L @ [x; f; tau; 1]`` and the
dense gyroscopic products: ~15 numpy and Python calls of ~1 us overhead each. :func:`free_acceleration`
does the same in one call. Its contact law is BoreholeContact's ``_wrench_values`` / ``_friction``
for the modes ``free``, ``sliding_positive``, ``sliding_negative`` and ``rolling`` (1-D rolling
with the smoothed axial friction, and the 2-D stick, ``axial_stick``, whose rolling friction the
structure applies), the same formulas in the same order; the products are the same BLAS products, so results agree to round-off
(``tests/test_fast_paths.py`` checks the two paths over random states in every mode).

What it does not cover, :class:`CompiledFreeAcceleration` leaves to the Python path (its
``None`` answers; the rule is :func:`covers` at build time, plus two per-call cases):

* at build: a fused contact that is not a :class:`BoreholeContact` with ``friction_model``
  "exact"; the sparse gyroscopic product (a model too large for the dense factors);
* per call: a contact in the ``contact`` mode (regularized law, the chatter fallback), or a 2-D
  stick contact with a held slip direction.

AutoDiff never gets here (``_FloatKernel`` is float only). ``DOWNHOLE_BHA_KERNEL=0`` in the
environment (read at build) or ``kernel.compiled = None`` on a ``_FloatKernel`` switches it off.
numba is imported only when a BHA with fused contacts is built.
"""

from __future__ import annotations

import math
import os

import numpy as np

from downhole_dynamics.conventions import AXIAL, DOFS_PER_NODE, LAT_Y, LAT_Z, SPIN

__all__ = ["CompiledFreeAcceleration", "covers", "free_acceleration", "enabled"]

# the per-contact constants in the float table, in this order
_CONTACT_FIELDS = ("R", "clearance", "stiffness", "damping", "mu_static", "mu_kinetic", "stribeck_decay",
                   "axial_stick", "axial_stick_speed")
_N_CONTACT = len(_CONTACT_FIELDS)
# header of the integer table: sizes and where each block starts in the float table
(_N, _N_VALUES, _N_INPUTS, _N_FUSED, _N_IMBALANCE, _IMBALANCE_OFFSET, _N_GYRO, _IDENTITY, _HAS_DRIVE,
 _AT_L, _AT_GYRO_FACTORS, _AT_GYRO_OUT, _AT_GATHER, _AT_CONTACTS, _AT_IMBALANCES, _AT_DRIVE,
 _HEADER) = range(17)


def enabled() -> bool:
    """False with ``DOWNHOLE_BHA_KERNEL=0`` (then every BHA built keeps the Python path)."""
    return os.environ.get("DOWNHOLE_BHA_KERNEL", "1") != "0"


def _free_acceleration(x, dynamic, F, I, out):
    """Fill ``out`` = [a (n); values (gathered node values); inputs (the vector [x; f; tau; 1])].

    ``dynamic`` = [kT theta (the drive torque's table part), kT - kT0, the fused contacts' mode
    codes]. Returns 0, or 1 where a mode is not covered (then ``out`` is not complete)."""
    n = I[_N]
    n_values = I[_N_VALUES]
    n_inputs = I[_N_INPUTS]
    n_fused = I[_N_FUSED]
    a_at = 0
    values_at = n
    inputs_at = n + n_values
    for j in range(n_fused):
        mode = dynamic[2 + j]
        if mode != 0.0 and mode != 1.0 and mode != 2.0 and mode != 3.0:
            return 1
    # gathered values: fused (y, z, ydot, zdot, phidot, xdot), rolling, imbalance (phi, phidot)
    gather = I[_HEADER:_HEADER + n_values]
    if I[_IDENTITY] == 1:
        for i in range(n_values):
            out[values_at + i] = x[gather[i]]
    else:
        g = I[_AT_GATHER]
        for i in range(n_values):
            out[values_at + i] = 0.0
        for j in range(2 * n):
            xj = x[j]
            column = g + j * n_values
            for i in range(n_values):
                out[values_at + i] += F[column + i] * xj
    for i in range(2 * n):
        out[inputs_at + i] = x[i]
    forces_at = inputs_at + 2 * n
    # fused contacts: BoreholeContact._wrench_values (wall_kinematics, _normal_force, _friction)
    c0 = I[_AT_CONTACTS]
    for j in range(n_fused):
        k = values_at + 6 * j
        w = forces_at + 6 * j
        for i in range(6):
            out[w + i] = 0.0
        mode = dynamic[2 + j]
        if mode == 0.0:
            continue
        c = c0 + _N_CONTACT * j
        R = F[c]
        y, z, ydot, zdot, phidot, xdot = out[k], out[k + 1], out[k + 2], out[k + 3], out[k + 4], out[k + 5]
        r = math.hypot(y, z)
        if r == 0.0:
            continue
        rdot = (y * ydot + z * zdot) / r
        tangential_speed = (y * zdot - z * ydot) / r
        v_rel = R * phidot + tangential_speed
        normal = F[c + 2] * (r - F[c + 1]) + F[c + 3] * rdot
        tangential = 0.0
        axial = 0.0
        if normal > 0.0:
            mu_static = F[c + 4]
            mu_kinetic = F[c + 5]
            decay = F[c + 6]
            if mode == 3.0:
                if F[c + 7] == 0.0 and xdot != 0.0:
                    axial = -mu_kinetic * normal * xdot / max(abs(xdot), F[c + 8])
            else:
                sign = 1.0 if mode == 1.0 else -1.0
                along = max(sign * v_rel, 0.0)
                excess = mu_static - mu_kinetic
                if xdot == 0.0:
                    speed = along
                else:
                    speed = math.hypot(along, xdot)
                if excess == 0.0:
                    coefficient = mu_kinetic + 0.0 * speed
                else:
                    coefficient = mu_kinetic + excess / (1.0 + decay * speed)
                if xdot == 0.0:
                    tangential = -sign * coefficient * normal
                else:
                    magnitude = coefficient * normal
                    tangential = -sign * magnitude * along / speed
                    axial = -magnitude * xdot / speed
        ey = y / r
        ez = z / r
        out[w] = axial
        out[w + 1] = -normal * ey - tangential * ez
        out[w + 2] = -normal * ez + tangential * ey
        out[w + 3] = R * tangential
        out[w + 4] = R * ez * axial
        out[w + 5] = -R * ey * axial
    # imbalance: m e phidot^2 along the rotating direction phi + phase
    m0 = I[_AT_IMBALANCES]
    k = values_at + I[_IMBALANCE_OFFSET]
    f = forces_at + 6 * n_fused
    for j in range(I[_N_IMBALANCE]):
        phi = out[k + 2 * j]
        phidot = out[k + 2 * j + 1]
        force = F[m0 + 2 * j] * phidot * phidot
        out[f + 2 * j] = force * math.cos(phi + F[m0 + 2 * j + 1])
        out[f + 2 * j + 1] = force * math.sin(phi + F[m0 + 2 * j + 1])
    # drive torque: kT theta, less (kT - kT0) times the top angle (K holds kT0)
    torque_at = inputs_at + n_inputs - 2
    if I[_HAS_DRIVE] == 1:
        torque = dynamic[0]
        if dynamic[1] != 0.0:
            d0 = I[_AT_DRIVE]
            top = 0.0
            for i in range(n):
                top += F[d0 + i] * x[i]
            torque -= dynamic[1] * top
        out[torque_at] = torque
    else:
        out[torque_at] = 0.0
    out[inputs_at + n_inputs - 1] = 1.0
    # a = L @ inputs and the gyroscopic a += gyro_out @ ((P1 v) * (Om v)), [P1; Om] v = gyro_factors v:
    # BLAS products as in numpy (row-major blocks of the float table)
    inputs = out[inputs_at:inputs_at + n_inputs]
    l0 = I[_AT_L]
    a = np.dot(F[l0:l0 + n * n_inputs].reshape((n, n_inputs)), inputs)
    n_gyro = I[_N_GYRO]
    if n_gyro > 0:
        g0 = I[_AT_GYRO_FACTORS]
        factors = np.dot(F[g0:g0 + 2 * n_gyro * n].reshape((2 * n_gyro, n)), x[n:2 * n])
        o0 = I[_AT_GYRO_OUT]
        a += np.dot(F[o0:o0 + n * n_gyro].reshape((n, n_gyro)), factors[:n_gyro] * factors[n_gyro:])
    out[a_at:a_at + n] = a
    return 0


_compiled = None


def free_acceleration(x, dynamic, F, I, out):
    """:func:`_free_acceleration` compiled (numba imported, and the cached kernel loaded, at the
    first call; one explicit signature)."""
    global _compiled
    if _compiled is None:
        _compiled = _compile()
    return _compiled(x, dynamic, F, I, out)


def _compile():
    import numba
    signature = numba.int64(numba.float64[::1], numba.float64[::1], numba.float64[::1], numba.int64[::1],
                            numba.float64[::1])
    return numba.njit(signature, cache=True, nogil=True, error_model="numpy")(_free_acceleration)


def covers(fused_contacts, dense_gyro: bool, has_gyro: bool) -> bool:
    """Whether the compiled kernel serves this BHA (else the Python path): every fused contact a
    BoreholeContact with the exact law, and the gyroscopic term dense (or absent)."""
    from downhole_dynamics.systems.borehole_contact import BoreholeContact
    if not fused_contacts or (has_gyro and not dense_gyro):
        return False
    return all(type(contact) is BoreholeContact and contact.params.friction_model == "exact"
               for contact in fused_contacts)


class CompiledFreeAcceleration:
    """The packed tables of one ``_FloatKernel`` and the call (see the module docstring)."""

    def __init__(self, kernel, contacts):
        pre = kernel.pre
        n = kernel.n
        gather = kernel.gather_index if kernel.identity else np.arange(kernel.gather_matrix.shape[0])
        n_values = gather.size
        n_inputs = kernel.inputs.size
        header = np.zeros(_HEADER, dtype=np.int64)
        header[_N], header[_N_VALUES], header[_N_INPUTS] = n, n_values, n_inputs
        header[_N_FUSED], header[_N_IMBALANCE] = len(contacts), len(kernel.imbalances)
        header[_IMBALANCE_OFFSET] = kernel.imbalance_offset
        header[_IDENTITY] = 1 if kernel.identity else 0
        header[_HAS_DRIVE] = 1 if kernel.drive_row is not None else 0
        blocks = []
        at = 0

        def add(block, *where):
            nonlocal at
            block = np.asarray(block, dtype=float).reshape(-1)
            for index in where:
                header[index] = at
            blocks.append(block)
            at += block.size

        add(kernel.L, _AT_L)
        header[_N_GYRO] = kernel.n_gyro if kernel.dense_gyro else 0
        if kernel.dense_gyro:
            add(kernel.gyro_factors, _AT_GYRO_FACTORS)
            add(kernel.gyro_out, _AT_GYRO_OUT)
        if not kernel.identity:
            add(np.asfortranarray(kernel.gather_matrix).T, _AT_GATHER)
        table = []
        for contact in contacts:
            p = contact.params
            law = contact._law           # the friction the fused wrench uses (BoreholeContact.wrench)
            table += [p.contact_radius, p.clearance, p.wall_stiffness, p.contact_damping, law.mu_static,
                      law.mu_kinetic, law.stribeck_decay, 1.0 if p.axial_stick else 0.0, p.axial_stick_speed]
        add(table, _AT_CONTACTS)
        add([value for unbalance, phase in kernel.imbalances for value in (unbalance, phase)], _AT_IMBALANCES)
        add(kernel.drive_row if kernel.drive_row is not None else [], _AT_DRIVE)
        self.floats = np.ascontiguousarray(np.concatenate(blocks))
        self.ints = np.concatenate([header, np.asarray(gather, dtype=np.int64)])
        self.out = np.zeros(n + n_values + n_inputs)
        self.dynamic = np.zeros(2 + len(contacts))
        self.n = n
        self.values_at, self.values_end = n, n + n_values

    def __call__(self, x, modes, table_torque, change, held):
        """(a, values) as ``_FloatKernel.free_acceleration`` without ``extra``, or None where the
        kernel does not cover this call (a held slip direction, a mode it does not port)."""
        if held is not None and any(held):
            return None
        dynamic = self.dynamic
        dynamic[0] = table_torque
        dynamic[1] = 0.0 if change is None else change
        dynamic[2:] = modes
        out = self.out
        if free_acceleration(np.ascontiguousarray(x, dtype=float), dynamic, self.floats, self.ints, out):
            return None
        return out[:self.n].copy(), out[self.values_at:self.values_end].tolist()
