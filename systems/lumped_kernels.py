"""The fused lumped drillstring's derivative as one compiled loop (numba; issue 12, speed).

:func:`fused_derivatives_kernel` is :meth:`LumpedDrillstring.DoCalcTimeDerivatives` of the
fused build (contacts' wrenches and the Stribeck bit inside the string) in its common case:
no constraint held (the bit not stuck, no contact rolling) and every contact free or sliding.
The other cases (stuck bit, rolling, the regularized contact law) stay on the Python path.

The floats are the Python path's, operation for operation: the loads are summed in the same
order, ``(-K q - C v)`` is a BLAS product as numpy's (numba's ``np.dot`` calls scipy's BLAS; a
loop rounds differently and moves event times), and ``r = hypot(y, z)`` is CPython's ``math.hypot`` algorithm (the C library's
hypot differs from it in the last bit for ~0.2 % of arguments). ``tests/test_drillstring_lumped.py``
checks the two paths equal bit for bit; the Python path stays the reference and the fallback
without numba.

Measured (bench/bench_drillstring.py, README "Lumped speed"): the string's derivative callback
32 -> 13 us under load; Table 3 over 2 s 1.35 -> 0.78 s CPU, over 50 s 27.7 -> 20.4 s (medians
under load), the same events bit for bit. Importing numba and loading the cached kernel cost
~0.7 s CPU per process (at the first compiled build); the first run after a change compiles it
(a few seconds, then cached in ``__pycache__``).
"""

from __future__ import annotations

import math

import numpy as np

try:
    import numba
except ImportError:           # the Python path serves
    numba = None

__all__ = ["fused_derivatives_kernel", "pack_parameters", "python_hypot", "AVAILABLE", "CONTACT_FIELDS", "BIT_FIELDS"]

AVAILABLE = numba is not None

#: columns of the (3, n) contact table: one row per lump (pipe, bha, bit)
CONTACT_FIELDS = ("radius", "clearance", "wall_stiffness", "contact_damping", "mu_static", "mu_kinetic",
                  "stribeck_decay")
#: entries of the bit vector (StribeckBitParams and its StribeckFriction; regularization 0 sign, 1 tanh, 2 atan)
BIT_FIELDS = ("formation_stiffness", "surface_amplitude", "lobes", "radius", "rop_gain", "applied_load",
              "rop_offset", "cut_floor", "tan_tilt", "mu0", "alpha", "beta", "gamma", "nu", "regularization")

_DBL_MIN = 2.2250738585072014e-308
_SPLIT = 134217729.0          # 2^27 + 1 (Veltkamp split)


def _max(a, b):
    """Python's max(a, b): the first unless the second is larger (so max(-0.0, 0.0) is -0.0)."""
    return b if b > a else a


def _two_product(a, b):
    """(a b rounded, its exact rounding error): Dekker's product (what an FMA gives)."""
    p = a * b
    c = _SPLIT * a
    a_hi = c - (c - a)
    a_lo = a - a_hi
    c = _SPLIT * b
    b_hi = c - (c - b)
    b_lo = b - b_hi
    return p, ((a_hi * b_hi - p) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo


def python_hypot(x, y):
    """CPython 3.12's ``math.hypot(x, y)`` (Modules/mathmodule.c ``vector_norm``, n = 2): scaled,
    with the squares summed in double length and one differential correction."""
    x = abs(x)
    y = abs(y)
    if math.isinf(x) or math.isinf(y):
        return math.inf
    if math.isnan(x) or math.isnan(y):
        return math.nan
    largest = _max(x, y)
    if largest == 0.0:
        return largest
    scale_to = 1.0
    exponent = math.frexp(largest)[1]
    if exponent < -1023:          # subnormal: bring to normal first (as CPython)
        x /= _DBL_MIN
        y /= _DBL_MIN
        scale_to = _DBL_MIN
        exponent = math.frexp(largest / _DBL_MIN)[1]
    scale = math.ldexp(1.0, -exponent)
    csum = 1.0
    frac1 = 0.0
    frac2 = 0.0
    for v in (x, y):
        v *= scale
        hi, lo = _two_product(v, v)
        total = csum + hi
        frac2 += (csum - total) + hi
        csum = total
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _two_product(-h, h)
    total = csum + hi
    frac2 += (csum - total) + hi
    csum = total
    frac1 += lo
    v = csum - 1.0 + (frac1 + frac2)
    h += v / (2.0 * h)
    return scale_to * (h / scale)


def pack_parameters(contacts, bit, m_inv, unbalance, torque_sign, table):
    """The kernel's constants in one vector (one argument instead of six: numba's dispatch costs
    per argument, ~0.07 us each, on every evaluation): the (3, 7) contact table (CONTACT_FIELDS),
    the bit vector (BIT_FIELDS), M^-1 (18), e m_BHA, the contact torque sign, then the hosted
    drive's (kT, cT, relative) or nothing."""
    return np.concatenate([np.asarray(contacts, float).reshape(-1), bit, m_inv, [unbalance, torque_sign], table])


# offsets in the packed vector (pack_parameters)
_BIT0 = 3 * len(CONTACT_FIELDS)
_MINV0 = _BIT0 + len(BIT_FIELDS)
_UNBALANCE = _MINV0 + 18
_TABLE0 = _UNBALANCE + 2


def _fused_derivatives(x, inputs, drive, params, minus_kc, xdot):
    """Fill ``xdot`` (36, or 39 with a hosted drive) from the state ``x`` (the same size); returns
    sum(xdot) (NaN/inf when an entry is), or inf without computing when this loop does not cover
    the case (a contact rolling or on the regularized law: ``modes``, the three contacts' codes as
    floats, above 2; the bit stuck: ``direction`` 0). ``minus_kc``: (-K, -C) as one (18, 36)
    matrix. ``table``: empty (the pipe torque is ``drive``), or the hosted constant-speed drive's
    (kT, cT, 1.0 for damping relative to the table): x[36:39] = (table angle, speed, integral) and
    the pipe torque is TopDrive's pipe_torques. ``params``: pack_parameters' vector. ``inputs``:
    (the three contacts' mode codes, the spin direction, bit on bottom 1/0, W0), what changes only
    at events (one cached vector: one argument instead of four)."""
    modes = inputs
    direction = inputs[3]
    on_bottom = inputs[4] != 0.0
    hook = inputs[5]
    contacts = params                         # contacts[7 k + field]
    bit = params[_BIT0:_MINV0]
    m_inv = params[_MINV0:_UNBALANCE]
    unbalance = params[_UNBALANCE]
    torque_sign = params[_UNBALANCE + 1]
    table = params[_TABLE0:]
    for k in range(3):
        if modes[k] > 2.0:
            return math.inf
    if direction == 0:
        return math.inf
    f = np.dot(minus_kc, x[:36])              # BLAS dgemv, as numpy's product (a loop rounds differently)
    g = np.zeros(18)
    g[0] = hook                               # pipe axial
    if table.size:                            # the hosted drive (top_drive.pipe_torques)
        spring = table[0] * (x[36] - x[3])
        if table[2] == 1.0:
            drive = spring + table[1] * (x[37] - x[21])
        else:
            drive = spring - table[1] * x[21]
    g[3] = drive                              # pipe spin
    # the hosted Stribeck bit (LumpedDrillstring._bit_wob_tob / _bit_wrench)
    if on_bottom:
        phi = x[15]
        speed = x[33]
        surface = bit[1] * math.sin(bit[2] * phi)
        wob = bit[0] * (x[12] - surface)
        tob = 0.0
        if True:                              # sliding either way (stuck returned above)
            v = speed if direction == 1 else -speed
            if bit[14] == 0.0:
                base = 1.0
            elif bit[14] == 1.0:
                base = math.tanh(v)
            else:
                base = math.atan(v)
            mu = bit[9] * (base + bit[10] * v / (1.0 + bit[11] * (v * v) ** bit[12]) + bit[13] * v)
            if direction == 1:
                rop = _max(bit[4] * bit[5] * math.sqrt(_max(speed, 0.0)) + bit[6], 0.0)
                depth = 2.0 * math.pi * rop / _max(speed, bit[7]) if rop > 0.0 else 0.0
                tob = wob * bit[3] * (mu + math.sqrt(depth / bit[3]))
            else:
                tob = -wob * bit[3] * mu
        if not (wob == 0.0 and tob == 0.0):
            lateral = wob * bit[8]
            g[12] += -wob
            g[13] += -lateral * math.cos(phi)
            g[14] += -lateral * math.sin(phi)
            g[15] += -tob
            g[16] += 0.0
            g[17] += 0.0
    # the sliding contacts (BoreholeContact.wrench: wall_kinematics, _normal_force, _friction)
    for k in range(3):
        mode = modes[k]
        if mode == 0.0:
            continue
        base = 6 * k
        y = x[base + 1]
        z = x[base + 2]
        ydot = x[18 + base + 1]
        zdot = x[18 + base + 2]
        phidot = x[18 + base + 3]
        xdot_axial = x[18 + base]
        R = contacts[7 * k + 0]
        r = python_hypot(y, z)
        if r == 0.0:
            continue                          # centred: no wrench (None)
        rdot = (y * ydot + z * zdot) / r
        tangential_speed = (y * zdot - z * ydot) / r
        v_rel = R * phidot + tangential_speed
        normal = contacts[7 * k + 2] * (r - contacts[7 * k + 1]) + contacts[7 * k + 3] * rdot
        tangential = 0.0
        axial = 0.0
        if not normal <= 0.0:
            mu_s = contacts[7 * k + 4]
            mu_k = contacts[7 * k + 5]
            decay = contacts[7 * k + 6]
            sign = 1.0 if mode == 1.0 else -1.0
            along = _max(sign * v_rel, 0.0)
            excess = mu_s - mu_k
            if xdot_axial == 0.0:
                c = mu_k + 0.0 * along if excess == 0.0 else mu_k + excess / (1.0 + decay * along)
                tangential = -sign * c * normal
            else:
                speed = python_hypot(along, xdot_axial)
                c = mu_k + 0.0 * speed if excess == 0.0 else mu_k + excess / (1.0 + decay * speed)
                magnitude = c * normal
                tangential = -sign * magnitude * along / speed
                axial = -magnitude * xdot_axial / speed
        ey = y / r
        ez = z / r
        g[base] += axial
        g[base + 1] += -normal * ey - tangential * ez
        g[base + 2] += -normal * ez + tangential * ey
        g[base + 3] += torque_sign * (R * tangential)
        g[base + 4] += R * ez * axial
        g[base + 5] += -R * ey * axial
    if unbalance != 0.0:
        phi = x[9]
        phidot = x[27]
        force = unbalance * phidot * phidot
        g[7] += force * math.cos(phi)
        g[8] += force * math.sin(phi)
    total = 0.0
    for i in range(18):
        xdot[i] = x[18 + i]
        xdot[18 + i] = m_inv[i] * (f[i] + g[i])
        total += xdot[i] + xdot[18 + i]
    if table.size:                            # the constant-speed table (top_drive.table_rates)
        xdot[36] = x[37]
        xdot[37] = 0.0
        xdot[38] = 0.0
        total += xdot[36]
    return total


if AVAILABLE:
    _max = numba.njit(cache=True, nogil=True, inline="always")(_max)
    _two_product = numba.njit(cache=True, nogil=True, inline="always")(_two_product)
    python_hypot = numba.njit(cache=True, nogil=True)(python_hypot)
    fused_derivatives_kernel = numba.njit(cache=True, nogil=True)(_fused_derivatives)
else:
    fused_derivatives_kernel = None
