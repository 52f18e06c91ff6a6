"""The wireline diagram's two derivative kernels as compiled loops (numba; issue 18).

* :func:`touching_kernel`: the wall contact of every entry
  (:meth:`WirelineWallContact.evaluate_touching`);
* :func:`tool_string_kernel`: the tool string's time derivatives in a
  straight hole (:meth:`WirelineToolString.derivatives`), but for the stuck
  entries' constraint forces, which stay in numpy.

:meth:`WirelineWallContact.evaluate_touching` runs at every derivative
evaluation: each of the ~540 entries' gap, and the contact law of the few
that touch. In numpy that is ~15 array calls over all entries plus ~5 us of
Python floats per touching entry (~50 us an evaluation); this loop does the
same in ~10 us, the call included. The formulas are those of
:meth:`WirelineWallContact._wall_terms` in the same order
(``tests/test_wireline_model.py`` checks the two paths equal); the pure
numpy path stays the reference and the fallback without numba.

Measured: the contact port 125 -> 12 us, the tool-string derivatives 31 -> 5 us; the 145 s
thesis run 38-58 s -> 20-22 s CPU (``bench/results.json`` ``wireline.kernels``: 2.4x on the 15 s
ledge window, the same 16 events). Importing numba costs ~0.3 s CPU and loading the two
cached kernels ~0.2 s per process; the first run after a change compiles them (then cached in
``__pycache__``).
"""

from __future__ import annotations

try:
    import numba
except ImportError:           # the numpy path serves
    numba = None

__all__ = ["touching_kernel", "tool_string_kernel", "AVAILABLE"]

AVAILABLE = numba is not None


def _touching_kernel(s, sdot, y, ydot, u_offset, inv_h, row_base, value_table, slope_table, side, side_interp,
                     interp, stiffness, exponent, max_damping, inv_ramp, packed, terms, touching):
    """Fill ``packed`` (7 blocks of m, zero where not touching) and, per touching entry j (in entry order),
    ``terms[:, j]`` (delta, pen, elastic, magnitude, delta_dot) and ``touching[j]``; returns their count."""
    m = u_offset.size
    n = y.size
    packed[:] = 0.0
    count = 0
    for e in range(m):
        u = u_offset[e] + s * inv_h
        i = int(u)
        t = u - i
        r = row_base[e] + i
        side_y = 0.0
        for k in range(n):
            side_y += side_interp[e, k] * y[k]
        gap = value_table[r, 0] + t * (value_table[r, 1] + t * (value_table[r, 2] + t * value_table[r, 3])) + side_y
        if not gap < 0.0:
            continue
        ydot_e = 0.0
        for k in range(n):
            ydot_e += interp[e, k] * ydot[k]
        sd = side[e]
        b1, b2, b3, c0, c1 = slope_table[r, 0], slope_table[r, 1], slope_table[r, 2], slope_table[r, 3], slope_table[r, 4]
        # WirelineWallContact._wall_terms, in floats
        g1 = b1 + t * (b2 + t * b3)
        g2 = c0 + t * c1
        cc = 1.0 + g1 * g1
        gamma = cc ** -0.5
        delta = -gap * gamma
        slope = g1 * (gap * g2 / cc - 1.0)
        grad_s = gamma * slope
        grad_y = -sd * gamma
        delta_dot = grad_s * sdot + grad_y * ydot_e
        pen = max(delta, 0.0)
        elastic = stiffness * pen ** exponent
        magnitude = max(elastic + (max_damping * min(pen * inv_ramp, 1.0)) * delta_dot, 0.0)
        inv_norm = (grad_s * grad_s + gamma * gamma) ** -0.5
        t_s = gamma * inv_norm
        t_y = sd * grad_s * inv_norm
        g3 = c1 * inv_h
        dq_dmd = g2 * (gap * g2 / cc - 1.0) + g1 * gap * (g3 - 2.0 * g1 * g2 * g2 / cc) / cc
        dq_dt = dq_dmd * sdot + (g1 * g2 / cc) * (g1 * sdot + sd * ydot_e)
        v_t_bias = dq_dt * (sd * ydot_e - slope * sdot) * (1.0 + slope * slope) ** -1.5
        pull = -magnitude
        packed[e] = pull * grad_s
        packed[m + e] = pull * grad_y
        packed[2 * m + e] = magnitude / inv_norm
        packed[3 * m + e] = t_s
        packed[4 * m + e] = t_y
        packed[5 * m + e] = t_s * sdot + t_y * ydot_e
        packed[6 * m + e] = v_t_bias
        terms[0, count] = delta
        terms[1, count] = pen
        terms[2, count] = elastic
        terms[3, count] = magnitude
        terms[4, count] = delta_dot
        touching[count] = e
        count += 1
    return count


def _tool_string_kernel(x, tension, contact, mode, entry_state, mu_kinetic, interp, lateral_mass_inverse,
                        joint_matrix, k_joint, c_joint, knuckle, free_angle, axial_mass, gravity_axial, gravity_y,
                        xdot):
    """``xdot`` of the tool string in a straight hole (WirelineToolString.dynamics with ``full=False``,
    in loops) without the stuck entries' constraint forces; returns whether a touching entry is stuck
    (then the caller adds them)."""
    n = gravity_y.size
    m = entry_state.size
    n_joints = k_joint.size
    for k in range(n + 1):
        xdot[k] = x[n + 1 + k]
    lateral = gravity_y.copy()
    # joints: moment = k phi (the knuckle free within +-free_angle) + c phidot; node forces -J^T moment
    for j in range(n_joints):
        phi = 0.0
        phidot = 0.0
        for k in range(n):
            phi += joint_matrix[j, k] * x[1 + k]
            phidot += joint_matrix[j, k] * x[n + 2 + k]
        if j == knuckle:
            elastic = k_joint[j] * (phi - min(max(phi, -free_angle), free_angle))
        else:
            elastic = k_joint[j] * phi
        moment = elastic + c_joint[j] * phidot
        for k in range(n):
            lateral[k] -= joint_matrix[j, k] * moment
    normal_s = 0.0
    friction_s = 0.0
    stuck = False
    for e in range(m):
        normal = contact[2 * m + e]
        f_s = contact[e]
        f_y = contact[m + e]
        normal_s += f_s
        if mode != 0:
            friction = (-mu_kinetic[e] * entry_state[e]) * normal
            friction_s += friction * contact[3 * m + e]
            f_y += friction * contact[4 * m + e]
            if entry_state[e] == 0.0 and normal > 0.0:
                stuck = True
        if f_y != 0.0:
            for k in range(n):
                lateral[k] += interp[e, k] * f_y
    free = gravity_axial + normal_s - tension
    xdot[n + 1] = 0.0 if mode == 0 else (free + friction_s) / axial_mass
    for k in range(n):
        a = 0.0
        for i in range(n):
            a += lateral_mass_inverse[k, i] * lateral[i]
        xdot[n + 2 + k] = a
    return stuck


touching_kernel = numba.njit(cache=True, nogil=True)(_touching_kernel) if AVAILABLE else None
tool_string_kernel = numba.njit(cache=True, nogil=True)(_tool_string_kernel) if AVAILABLE else None
