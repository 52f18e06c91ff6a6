"""The FE BHA's free-acceleration inputs with fused contacts in one compiled call (numba; issue 18).

:meth:`TimoshenkoBHA._FloatKernel.free_acceleration` runs at every derivative evaluation. It
fills the vector ``[x; f; tau; 1]`` (the gathered node values, each fused contact's
:meth:`BoreholeContact.wrench` in Python floats, ~3 us a contact, the imbalance forces, the drive
torque: ~8 Python and numpy calls of ~1 us overhead each), then multiplies it by ``L`` and adds
the gyroscopic products. :func:`fill_inputs` fills the vector in one call; the products stay
the same numpy calls for both paths. Its contact law is BoreholeContact's ``_wrench_values`` /
``_friction`` for the modes ``free``, ``sliding_positive``, ``sliding_negative`` and ``rolling``
(1-D rolling with the smoothed axial friction; the 2-D stick, ``axial_stick``, whose rolling
friction the structure applies), the same formulas in the same order, and ``math.hypot``'s
algorithm: the vector equals the Python path's to the bit, so a run takes the same steps and
events (``tests/test_bha_kernels.py`` checks it over random states in every mode). Not the
products: numba's ``np.dot`` calls scipy's BLAS, whose sums differ in the last bit from numpy's
for some shapes (the 42 x 48 gyroscopic factor), and a naive loop differs from both; a
last-bit difference changes the error-controlled steps (the 1 s whirl run: 4,437 steps
instead of 4,457, events up to 2e-8 s apart).

What it does not cover, :class:`CompiledInputs` leaves to the Python path (its ``None``
answers): at build, a fused contact that is not a :class:`BoreholeContact` with
``friction_model`` "exact" (:func:`covers`); per call, a contact in the ``contact`` mode
(regularized law, the chatter fallback) or a 2-D stick contact with a held slip direction.
AutoDiff never gets here (``_FloatKernel`` is float only). It is on by default (numba is a
dependency); ``DOWNHOLE_BHA_KERNEL=0`` in the environment (read when a BHA is built) or
``kernel.compiled = None`` on a ``_FloatKernel`` switches it off. numba is imported at the
first call, so a process that never builds a fused BHA does not pay for it.

Measured (``bench/bench_bha_kernel.py``, CPU, on/off interleaved in one process, 2 shared cores):
the fill 13.7 -> 3.2 us, ``free_acceleration`` 20.6 -> 10.4 us (the numpy products, ~6.8 us, are
what is left); the BHA whirl 1 s run 2.36-2.64 -> 1.96-2.19 s (at a quieter moment 2.19 -> 1.90 s)
with the same 4,457 steps, 33,740 evaluations and 252 events (time difference 0); the FEM
drillstring, Table 6 0.3 s, the same 383 steps and 8 events, CPU 0.65-0.85 -> 0.56-0.59 s. A new
process pays once: importing numba 0.16-0.20 s, the first call 0.23-0.27 s (numba installs its
implementation registries: ~60 more modules, scipy.linalg among them for its BLAS check, ~950
registrations; with or without an explicit signature alike, the cached code itself is small),
so the kernel pays back after ~40,000 evaluations (~1.3 s of whirl). The whirl 1 s run alone
in a new process (numba's load included) took 2.65-2.78 s on against 2.43-2.47 s off: a single
short run in a fresh process is the one case it does not pay. Without numba, the same
law inlined in Python floats would fill in ~8.8 us (no load cost; not done: a third copy of it).

The 2-D stick's solves (:class:`CompiledStick`, ``_FloatKernel.compiled_stick``): with 2-D stick
contacts (``(node, R, True)`` rolling contacts, the FEM drillstring's) ``_constrained_2d`` builds
each contact's rows, the KKT matrices ``J H B^T`` and eliminates them in Python floats, once for
the rolling set and once more per other contact for its trial force (``rolling_force``, which the
rolling contact's margin witness reads twice per step). :func:`_constrained_stick` does the same
operations in the same order, with CPython 3.12's ``sum`` (Neumaier's compensated sum, ported)
where the Python path sums: lambda and the acceleration equal the Python path's to the bit
(tests). Measured on the thesis BHA's three contacts (one rolling): 26 -> 8 us without trial
forces, 133 -> 9 us with; Table 6 with 7 contacts, node 6 rolling: the ``rolling_force`` port
384 -> 99 us (CPU, one process). Its cached code loads in ~40 ms at the first call.
"""

from __future__ import annotations

import math
import os

import numpy as np

__all__ = ["CompiledInputs", "covers", "fill_inputs", "enabled"]

# the per-contact constants in the float table, in this order
_CONTACT_FIELDS = ("R", "clearance", "stiffness", "damping", "mu_static", "mu_kinetic", "stribeck_decay",
                   "axial_stick", "axial_stick_speed")
_N_CONTACT = len(_CONTACT_FIELDS)
# header of the integer table: sizes and where each block starts in the float table
(_N, _N_VALUES, _N_INPUTS, _N_FUSED, _N_IMBALANCE, _IMBALANCE_OFFSET, _IDENTITY, _HAS_DRIVE,
 _AT_CONTACTS, _AT_IMBALANCES, _HEADER) = range(11)


def enabled() -> bool:
    """False with ``DOWNHOLE_BHA_KERNEL=0`` (then every BHA built keeps the Python path)."""
    return os.environ.get("DOWNHOLE_BHA_KERNEL", "1") != "0"

# math.hypot as CPython 3.12 computes it (mathmodule.c vector_norm: scaled squares summed in
# double-double, a corrected sqrt), so the kernel's r and slip speed equal the Python path's to
# the bit (the C library's hypot differs in the last bit in ~0.6 % of cases, and that changed the
# whirl run's steps: events 2e-8 s apart). Products' low parts by Veltkamp splitting (exact, as
# CPython's fma). Compiled with the kernel (_compile); tests check them against math.hypot.
_SPLIT = 134217729.0          # 2^27 + 1
_DBL_MIN = 2.2250738585072014e-308


def _square(x):
    """(hi, lo): x * x = hi + lo exactly (Dekker)."""
    hi = x * x
    t = _SPLIT * x
    high = t - (t - x)
    low = x - high
    return hi, ((high * high - hi) + 2.0 * high * low) + low * low


def _fast_sum(a, b):
    """(hi, lo): a + b = hi + lo exactly, |a| >= |b|."""
    hi = a + b
    return hi, b - (hi - a)


def _norm(a, b, biggest):
    """CPython's vector_norm of two finite coordinates 0 <= a, b <= biggest, biggest normal > 0."""
    scale = math.ldexp(1.0, -math.frexp(biggest)[1])
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    hi, lo = _square(a * scale)
    csum, low = _fast_sum(csum, hi)
    frac1 += lo
    frac2 += low
    hi, lo = _square(b * scale)
    csum, low = _fast_sum(csum, hi)
    frac1 += lo
    frac2 += low
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _square(h)
    csum, low = _fast_sum(csum, -hi)
    frac1 -= lo
    frac2 += low
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)
    return h / scale


def _hypot(a, b):
    """math.hypot(a, b), the same bits."""
    a = abs(a)
    b = abs(b)
    biggest = 0.0
    if a > biggest:
        biggest = a
    if b > biggest:
        biggest = b
    if math.isinf(biggest):
        return biggest
    if a != a or b != b:
        return math.nan
    if biggest == 0.0:
        return biggest
    if biggest < _DBL_MIN:       # subnormal: scale up first (CPython does the same)
        return _DBL_MIN * _norm(a / _DBL_MIN, b / _DBL_MIN, biggest / _DBL_MIN)
    return _norm(a, b, biggest)


def _fill_inputs(x, dynamic, F, I, values, inputs):
    """Fill ``inputs`` = [x; f; tau; 1] (f: fused contact wrenches, imbalance forces) and, for an
    identity basis, ``values`` (the gathered node values; else the caller gives them).

    ``dynamic`` = [the drive torque, the fused contacts' mode codes]. Returns 0, or 1 where a
    mode is not covered (then ``inputs`` is not complete)."""
    n = I[_N]
    n_values = I[_N_VALUES]
    n_inputs = I[_N_INPUTS]
    n_fused = I[_N_FUSED]
    for j in range(n_fused):
        mode = dynamic[1 + j]
        if mode != 0.0 and mode != 1.0 and mode != 2.0 and mode != 3.0:
            return 1
    # gathered values: fused (y, z, ydot, zdot, phidot, xdot), rolling, imbalance (phi, phidot)
    if I[_IDENTITY] == 1:
        for i in range(n_values):
            values[i] = x[I[_HEADER + i]]
    for i in range(2 * n):
        inputs[i] = x[i]
    forces_at = 2 * n
    # fused contacts: BoreholeContact._wrench_values (wall_kinematics, _normal_force, _friction)
    c0 = I[_AT_CONTACTS]
    for j in range(n_fused):
        k = 6 * j
        w = forces_at + 6 * j
        for i in range(6):
            inputs[w + i] = 0.0
        mode = dynamic[1 + j]
        if mode == 0.0:
            continue
        c = c0 + _N_CONTACT * j
        R = F[c]
        y, z, ydot, zdot, phidot, xdot = values[k], values[k + 1], values[k + 2], values[k + 3], values[k + 4], \
            values[k + 5]
        r = _hypot(y, z)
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
            if mode == 3.0:
                # rolling: the structure applies the tangential force (and a 2-D stick's axial one)
                if F[c + 7] == 0.0 and xdot != 0.0:
                    axial = -mu_kinetic * normal * xdot / max(abs(xdot), F[c + 8])
            else:
                sign = 1.0 if mode == 1.0 else -1.0
                along = max(sign * v_rel, 0.0)
                speed = along if xdot == 0.0 else _hypot(along, xdot)
                excess = mu_static - mu_kinetic          # friction.stribeck_coefficient
                if excess == 0.0:
                    coefficient = mu_kinetic + 0.0 * speed
                else:
                    coefficient = mu_kinetic + excess / (1.0 + F[c + 6] * speed)
                if xdot == 0.0:
                    tangential = -sign * coefficient * normal
                else:
                    magnitude = coefficient * normal
                    tangential = -sign * magnitude * along / speed
                    axial = -magnitude * xdot / speed
        ey = y / r
        ez = z / r
        inputs[w] = axial
        inputs[w + 1] = -normal * ey - tangential * ez
        inputs[w + 2] = -normal * ez + tangential * ey
        inputs[w + 3] = R * tangential
        inputs[w + 4] = R * ez * axial
        inputs[w + 5] = -R * ey * axial
    # imbalance: m e phidot^2 along the rotating direction phi + phase
    m0 = I[_AT_IMBALANCES]
    k = I[_IMBALANCE_OFFSET]
    f = forces_at + 6 * n_fused
    for j in range(I[_N_IMBALANCE]):
        phi = values[k + 2 * j]
        phidot = values[k + 2 * j + 1]
        force = F[m0 + 2 * j] * phidot * phidot
        inputs[f + 2 * j] = force * math.cos(phi + F[m0 + 2 * j + 1])
        inputs[f + 2 * j + 1] = force * math.sin(phi + F[m0 + 2 * j + 1])
    # drive torque (kT theta, less (kT - kT0) times the top angle: the caller's numpy sum)
    if I[_HAS_DRIVE] == 1:
        inputs[n_inputs - 2] = dynamic[0]
    inputs[n_inputs - 1] = 1.0
    return 0


_compiled = None


def fill_inputs(x, dynamic, F, I, values, inputs):
    """:func:`_fill_inputs` compiled (numba imported, and the cached kernel loaded, at the first
    call; one explicit signature: no type inference, one cache entry)."""
    global _compiled
    if _compiled is None:
        _compiled = _compile()
    return _compiled(x, dynamic, F, I, values, inputs)


def _compile():
    import numba
    # the kernel's helpers: compiled where the kernel is (numba resolves them as globals)
    for name in ("_square", "_fast_sum", "_norm", "_hypot"):
        if not isinstance(globals()[name], numba.core.dispatcher.Dispatcher):
            globals()[name] = numba.njit(cache=True, nogil=True)(globals()[name])
    array = numba.float64[::1]
    signature = numba.int64(array, array, array, numba.int64[::1], array, array)
    return numba.njit(signature, cache=True, nogil=True, error_model="numpy")(_fill_inputs)


def covers(fused_contacts) -> bool:
    """Whether the compiled kernel serves this BHA (else the Python path): every fused contact a
    BoreholeContact with the exact law."""
    from downhole_dynamics.systems.borehole_contact import BoreholeContact
    return bool(fused_contacts) and all(type(contact) is BoreholeContact and contact.params.friction_model == "exact"
                                        for contact in fused_contacts)


class CompiledInputs:
    """The packed tables of one ``_FloatKernel`` and the call (see the module docstring)."""

    def __init__(self, kernel, contacts):
        n = kernel.n
        self.identity = kernel.identity
        self.gather_matrix = kernel.gather_matrix
        gather = kernel.gather_index if kernel.identity else np.zeros(0, dtype=int)
        n_values = kernel.gather_index.size if kernel.identity else kernel.gather_matrix.shape[0]
        header = np.zeros(_HEADER, dtype=np.int64)
        header[_N], header[_N_VALUES], header[_N_INPUTS] = n, n_values, kernel.inputs.size
        header[_N_FUSED], header[_N_IMBALANCE] = len(contacts), len(kernel.imbalances)
        header[_IMBALANCE_OFFSET] = kernel.imbalance_offset
        header[_IDENTITY] = 1 if kernel.identity else 0
        header[_HAS_DRIVE] = 1 if kernel.drive_row is not None else 0
        table = []
        for contact in contacts:
            p = contact.params
            law = contact._law           # the friction the fused wrench uses (BoreholeContact.wrench)
            table += [p.contact_radius, p.clearance, p.wall_stiffness, p.contact_damping, law.mu_static,
                      law.mu_kinetic, law.stribeck_decay, 1.0 if p.axial_stick else 0.0, p.axial_stick_speed]
        header[_AT_CONTACTS] = 0
        header[_AT_IMBALANCES] = len(table)
        table += [value for unbalance, phase in kernel.imbalances for value in (unbalance, phase)]
        self.floats = np.array(table + [0.0])
        self.ints = np.concatenate([header, np.asarray(gather, dtype=np.int64)])
        self.values = np.zeros(n_values)
        self.dynamic = np.zeros(1 + len(contacts))
        self.inputs = kernel.inputs        # the Python path's vector, filled in place
        self.drive_row = kernel.drive_row
        self.n = n

    def __call__(self, x, modes, table_torque, change, held):
        """Fill the kernel's ``inputs`` as ``_FloatKernel.free_acceleration`` does and return the
        gathered values (a list), or None where the kernel does not cover this call (a held slip
        direction, a mode it does not port)."""
        if held is not None and any(held):
            return None
        dynamic = self.dynamic
        if change is not None:          # the Python path's sum, to the bit
            table_torque -= change * float(self.drive_row @ x[:self.n])
        dynamic[0] = table_torque
        dynamic[1:] = modes
        values = self.values
        if not self.identity:
            values[:] = self.gather_matrix @ x          # numpy's product, as the Python path
        if fill_inputs(x, dynamic, self.floats, self.ints, values, self.inputs):
            return None
        return values.tolist()


# ------------------------------------------------------------------ the 2-D stick's KKT solves
# TimoshenkoBHA._FloatKernel._constrained_2d compiled (the rolling rows, the KKT matrices J H B^T,
# their eliminations, the trial forces): the same operations in the same order, and Python's
# builtin sum as CPython 3.12 computes it for floats (start 0, Neumaier's compensated sum), so
# lambda and the rows' combination equal the Python path's to the bit. The product G6 @ combination
# stays numpy's (as for fill_inputs).

def _python_sum(terms, count):
    """sum(terms[:count]) of floats as CPython 3.12's builtin sum (bltinmodule.c): 0 + the first
    term, then Neumaier's compensated sum; the compensation added at the end if it is finite."""
    if count == 0:
        return 0.0
    total = 0.0 + terms[0]
    compensation = 0.0
    for i in range(1, count):
        x = terms[i]
        t = total + x
        if abs(total) >= abs(x):
            compensation += (total - t) + x
        else:
            compensation += (x - t) + total
        total = t
    if compensation != 0.0 and math.isfinite(compensation):
        total += compensation
    return total


def _solve_floats(A, b, n, x, terms):
    """_solve_floats of timoshenko_bha (Gaussian elimination with partial pivoting, first largest
    pivot, rows with a zero factor skipped) on A[:n, :n], b[:n] (both overwritten) into x[:n]."""
    if n == 1:
        x[0] = b[0] / A[0, 0]
        return
    for i in range(n):
        p = i
        largest = abs(A[i, i])
        for r in range(i + 1, n):
            if abs(A[r, i]) > largest:        # max(..., key=abs): the first of the largest
                p = r
                largest = abs(A[r, i])
        if p != i:
            for c in range(n):
                A[i, c], A[p, c] = A[p, c], A[i, c]
            b[i], b[p] = b[p], b[i]
        pivot = A[i, i]
        for r in range(i + 1, n):
            factor = A[r, i] / pivot
            if factor != 0.0:
                for c in range(i, n):
                    A[r, c] -= factor * A[i, c]
                b[r] -= factor * b[i]
    for i in range(n - 1, -1, -1):
        count = 0
        for c in range(i + 1, n):
            terms[count] = A[i, c] * x[c]
            count += 1
        x[i] = (b[i] - _python_sum(terms, count)) / A[i, i]


def _stick_entry(H6, ka, kb, J_axial, B_axial, wy_a, wz_a, R_a, wy_b, wz_b, R_b, terms, inner):
    """One entry of J H B^T: sum(wi * sum(h[i][j] * wj for j, wj in B) for i, wi in J) with the
    no-slip row ((0, wy), (1, wz), (2, R)) or the axial rows (J ((3, 1),), B ((3, 1), (4, -R wy),
    (5, -R wz)))."""
    if J_axial:
        rows_i = 1
    else:
        rows_i = 3
    for m in range(rows_i):
        i = 3 if J_axial else m
        if B_axial:
            inner[0] = H6[ka, kb, i, 3] * 1.0
            inner[1] = H6[ka, kb, i, 4] * (-R_b * wy_b)
            inner[2] = H6[ka, kb, i, 5] * (-R_b * wz_b)
        else:
            inner[0] = H6[ka, kb, i, 0] * wy_b
            inner[1] = H6[ka, kb, i, 1] * wz_b
            inner[2] = H6[ka, kb, i, 2] * R_b
        s = _python_sum(inner, 3)
        if J_axial:
            terms[m] = 1.0 * s
        elif m == 0:
            terms[m] = wy_a * s
        elif m == 1:
            terms[m] = wz_a * s
        else:
            terms[m] = R_a * s
    return _python_sum(terms, rows_i)


def _solve_stick(H6, chosen, n_chosen, row_contact, row_axial, wy, wz, radii, rhs_of, first_row, n_rows,
                 A, b, x, terms, inner):
    """_solve_2d: the multipliers of the rows of the contacts chosen[:n_chosen] into x; returns
    how many."""
    m = 0
    for c in range(n_chosen):
        k = chosen[c]
        for i in range(n_rows[k]):
            row_contact[m] = k
            row_axial[m] = i == 1
            b[m] = rhs_of[first_row[k] + i]
            m += 1
    for p in range(m):
        ka = row_contact[p]
        for q in range(m):
            kb = row_contact[q]
            A[p, q] = _stick_entry(H6, ka, kb, row_axial[p], row_axial[q], wy[ka], wz[ka], radii[ka],
                                   wy[kb], wz[kb], radii[kb], terms, inner)
    _solve_floats(A, b, m, x, terms)
    return m


def _constrained_stick(a_c, values, radii, axial, H6, active, trial, beta, lambda_start, lam, combination,
                       scratch):
    """The Python path's _constrained_2d without the final product: fills ``lam`` and
    ``combination`` (zeroed here). ``values``: per contact (y, z, ydot, zdot, phidot, xdot).
    Returns 0, or k + 1 for a rolling contact k with r = 0."""
    K = radii.size
    for i in range(lam.size):
        lam[i] = 0.0
    for i in range(combination.size):
        combination[i] = 0.0
    wy = scratch[0, :K]
    wz = scratch[1, :K]
    rhs_of = scratch[2, :2 * K]
    has_row = np.zeros(K, dtype=np.bool_)
    n_rows = np.zeros(K, dtype=np.int64)
    first_row = np.zeros(K, dtype=np.int64)
    for k in range(K):
        if not (trial or active[k]):
            continue
        v = 6 * k
        y, z, ydot, zdot, phidot, xdot = values[v], values[v + 1], values[v + 2], values[v + 3], values[v + 4], \
            values[v + 5]
        R = radii[k]
        r = math.sqrt(y * y + z * z)          # _float_no_slip_row
        if not r > 0:
            continue
        rdot = (y * ydot + z * zdot) / r
        tangential = (y * zdot - z * ydot) / r
        row_y = -z / r
        row_z = y / r
        bias = (tangential / r) * rdot - beta * (R * phidot + tangential)
        c = 6 * k
        has_row[k] = True
        wy[k] = row_y
        wz[k] = row_z
        first_row[k] = 2 * k
        rhs_of[2 * k] = bias - (row_y * a_c[c] + row_z * a_c[c + 1] + R * a_c[c + 2])
        n_rows[k] = 1
        if axial[k]:
            rhs_of[2 * k + 1] = -beta * xdot - a_c[c + 3]
            n_rows[k] = 2
    chosen = np.zeros(K, dtype=np.int64)
    n_on = 0
    for k in range(K):
        if active[k]:
            if not has_row[k]:
                return k + 1
            chosen[n_on] = k
            n_on += 1
    size = 2 * K
    A = np.empty((size, size))
    b = np.empty(size)
    x = np.empty(size)
    terms = np.empty(max(size, 3))
    inner = np.empty(3)
    row_contact = np.empty(size, dtype=np.int64)
    row_axial = np.empty(size, dtype=np.bool_)
    if n_on > 0:
        m = _solve_stick(H6, chosen, n_on, row_contact, row_axial, wy, wz, radii, rhs_of, first_row, n_rows,
                         A, b, x, terms, inner)
        at = 0
        for c in range(n_on):
            k = chosen[c]
            start = lambda_start[k]
            R = radii[k]
            for i in range(n_rows[k]):
                value = x[at]
                lam[start + i] = value
                at += 1
                if i == 0:
                    combination[6 * k] += value * wy[k]
                    combination[6 * k + 1] += value * wz[k]
                    combination[6 * k + 2] += value * R
                else:
                    combination[6 * k + 3] += value * 1.0
                    combination[6 * k + 4] += value * (-R * wy[k])
                    combination[6 * k + 5] += value * (-R * wz[k])
    if trial:
        for k in range(K):
            if has_row[k] and not active[k]:
                chosen[n_on] = k
                m = _solve_stick(H6, chosen, n_on + 1, row_contact, row_axial, wy, wz, radii, rhs_of, first_row,
                                 n_rows, A, b, x, terms, inner)
                for i in range(n_rows[k]):
                    lam[lambda_start[k] + i] = x[m - n_rows[k] + i]
    return 0


_compiled_stick = None


def _stick_kernel():
    """:func:`_constrained_stick` compiled (numba loaded, and the cached kernel, at the first call)."""
    global _compiled_stick
    if _compiled_stick is None:
        _compiled_stick = _compile_stick()
    return _compiled_stick


def _compile_stick():
    import numba
    for name in ("_python_sum", "_solve_floats", "_stick_entry", "_solve_stick"):
        if not isinstance(globals()[name], numba.core.dispatcher.Dispatcher):
            globals()[name] = numba.njit(cache=True, nogil=True)(globals()[name])
    array = numba.float64[::1]
    signature = numba.int64(array, array, array, numba.boolean[::1], numba.float64[:, :, :, ::1],
                            numba.boolean[::1], numba.boolean, numba.float64, numba.int64[::1], array, array,
                            numba.float64[:, ::1])
    return numba.njit(signature, cache=True, nogil=True, error_model="numpy")(_constrained_stick)


class CompiledStick:
    """The tables of one ``_FloatKernel``'s 2-D stick solves and the call (see _constrained_stick)."""

    def __init__(self, kernel):
        self.radii = np.array(kernel.radii, dtype=float)
        self.axial = np.array(kernel.axial, dtype=np.bool_)
        K = self.radii.size
        self.H6 = np.array(kernel.H6_blocks, dtype=float).reshape(K, K, 6, 6)
        self.beta = float(kernel.beta)
        self.lambda_start = np.array(kernel.lambda_start, dtype=np.int64)
        self.offset = kernel.rolling_offset
        self.lam = np.zeros(kernel.n_lambda)
        self.combination = np.zeros(6 * K)
        self.scratch = np.zeros((3, 2 * K))
        self.nodes = kernel.rolling_nodes

    def __call__(self, a_c, values, active, trial, axial=None):
        """(lambda as a list, the rows' combination) as the Python path computes them; ``values``:
        the kernel's gathered values (rolling contacts at ``offset``); ``a_c``: a float array;
        ``axial``: per contact whether its axial row is in (None: the kernel's). The
        combination is this object's array, rewritten by the next call."""
        solve = _compiled_stick or _stick_kernel()
        rolling = np.array(values[self.offset:self.offset + self.combination.size], dtype=float)
        if axial is None:
            axial = self.axial
        elif not isinstance(axial, np.ndarray):
            axial = np.array(axial, dtype=np.bool_)
        status = solve(a_c, rolling, self.radii, axial, self.H6, np.array(active, dtype=np.bool_),
                       bool(trial), self.beta, self.lambda_start, self.lam, self.combination, self.scratch)
        if status:
            from downhole_dynamics.validation import ParameterError
            raise ParameterError(f"rolling contact at node {self.nodes[status - 1]}: r = 0, "
                                 f"the node is not against the wall")
        return self.lam.tolist(), self.combination
