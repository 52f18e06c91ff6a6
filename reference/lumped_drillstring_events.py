"""Independent high-accuracy reference of the lumped 3-mass drillstring up to its first impact.

Plain scipy (solve_ivp, DOP853, rtol 1e-12) with event functions; no code of the package
is used, only the equations of the thesis (eqs. 54-71, 84-86, 93-100, digest 2.3) written
out again per lump i = 1 (pipe), 2 (BHA), 3 (bit), DOFs (x axial, y, z, phi spin, tilt a, b)::

    m_1 x1'' = W0 - Kz_dp x1 - Cz_dp x1' - Kz_B (x1 - x2) - Cz_B (x1' - x2')
    m_2 x2'' = - Kz_B (2 x2 - x1 - x3) - Cz_B (2 x2' - x1' - x3')
    m_3 x3'' = - Kz_B (x3 - x2) - Cz_B (x3' - x2') - WOB
    (y, z the same with the lateral springs and dampers, no load, + F_e on lump 2)
    F_e = e m_2 phi2'^2 (cos phi2, sin phi2)
    J_1 phi1'' = k_T (omega t - phi1) - K_B (phi1 - phi2) - C_f phi1'
    J_2 phi2'' = - K_B (2 phi2 - phi1 - phi3) - C_f phi2'
    J_3 phi3'' = - K_B (phi3 - phi2) - C_f phi3' - TOB
    (tilts: springs K_dp to ground on lump 1, K_B couplings, C_fz on every tilt)
    WOB = K_c (x3 - S0 sin(b phi3)) on bottom, 0 off;
    TOB = WOB a (mu(phi3') + sqrt(d_c / a)), d_c = 2 pi max(0, C1 W0 sqrt(v) + C2) / v,
    mu(v) = mu0 (1 + alpha v / (1 + beta v^2) + nu v)  (forward slip; exact-sign friction)

Events: the bit lands (x3 - S rises through 0), the bit leaves the bottom (x3 - S falls
through 0: a bounce), and the first lateral impact of any lump (r_i reaches its clearance),
at which the run stops (what follows needs the contact laws). Returns the events
``[(t, what)]`` with what in "lands", "bounce", "impact:<lump index>".
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp


def simulate_reference(p: dict, t_final: float, q0, v0, rtol=1e-12, atol=1e-15):
    """``p``: masses m1..m3, J1..J3, I1..I3, Kz_dp, Cz_dp, Kxy_dp, Cxy_dp, Kt_dp (tilt), Kz_B,
    Cz_B, Kxy_B, Cxy_B, Kt_B (tilt), Kphi_B (torsion), k_T, omega, C_f, C_fz, e (unbalance
    e m_2), W0, K_c, S0, lobes, a, C1, C2, mu0, alpha, beta, nu, clearances (c1, c2, c3).
    ``q0``, ``v0``: per lump (x, y, z, phi, tilt_a, tilt_b), shape (3, 6)."""
    m = np.array([p["m1"], p["m2"], p["m3"]])
    J = np.array([p["J1"], p["J2"], p["J3"]])
    I = np.array([p["I1"], p["I2"], p["I3"]])

    def chain(u, ud, k_ground, c_ground, k_b, c_b):
        """Spring/damper forces on a 3-lump chain with a ground spring on lump 1."""
        f = np.zeros(3)
        f[0] = -k_ground * u[0] - c_ground * ud[0] - k_b * (u[0] - u[1]) - c_b * (ud[0] - ud[1])
        f[1] = -k_b * (2 * u[1] - u[0] - u[2]) - c_b * (2 * ud[1] - ud[0] - ud[2])
        f[2] = -k_b * (u[2] - u[1]) - c_b * (ud[2] - ud[1])
        return f

    def bit_loads(x3, phi3, v, on):
        if not on:
            return 0.0, 0.0
        wob = p["K_c"] * (x3 - p["S0"] * math.sin(p["lobes"] * phi3))
        rop = max(0.0, p["C1"] * p["W0"] * math.sqrt(max(v, 0.0)) + p["C2"])
        depth = 2 * math.pi * rop / v if rop > 0 else 0.0
        mu = p["mu0"] * (1.0 + p["alpha"] * v / (1.0 + p["beta"] * v * v) + p["nu"] * v)
        return wob, wob * p["a"] * (mu + math.sqrt(depth / p["a"]))

    def rhs(t, s, on):
        q, v = s[:18].reshape(3, 6), s[18:].reshape(3, 6)
        acc = np.zeros((3, 6))
        wob, tob = bit_loads(q[2, 0], q[2, 3], v[2, 3], on)
        fx = chain(q[:, 0], v[:, 0], p["Kz_dp"], p["Cz_dp"], p["Kz_B"], p["Cz_B"])
        fx[0] += p["W0"]
        fx[2] -= wob
        acc[:, 0] = fx / m
        unbalance_force = p["e"] * v[1, 3] ** 2
        for dof, trig in ((1, math.cos), (2, math.sin)):
            f = chain(q[:, dof], v[:, dof], p["Kxy_dp"], p["Cxy_dp"], p["Kxy_B"], p["Cxy_B"])
            f[1] += unbalance_force * trig(q[1, 3])
            acc[:, dof] = f / m
        f = chain(q[:, 3], v[:, 3], 0.0, 0.0, p["Kphi_B"], 0.0) - p["C_f"] * v[:, 3]
        f[0] += p["k_T"] * (p["omega"] * t - q[0, 3])
        f[2] -= tob
        acc[:, 3] = f / J
        for dof in (4, 5):
            f = chain(q[:, dof], v[:, dof], p["Kt_dp"], 0.0, p["Kt_B"], 0.0) - p["C_fz"] * v[:, dof]
            acc[:, dof] = f / I
        return np.concatenate([s[18:], acc.reshape(-1)])

    def penetration(t, s, on):
        return s[12] - p["S0"] * math.sin(p["lobes"] * s[15])

    def impact(k):
        def g(t, s, on):
            return math.hypot(s[6 * k + 1], s[6 * k + 2]) - p["clearances"][k]
        g.terminal, g.direction = True, 1.0
        return g

    state = np.concatenate([np.asarray(q0, float).reshape(-1), np.asarray(v0, float).reshape(-1)])
    t, on = 0.0, penetration(0.0, state, False) > 0
    events = []
    while t < t_final:
        change = (lambda tt, s, on=on: penetration(tt, s, on))
        change.terminal, change.direction = True, (-1.0 if on else 1.0)
        sol = solve_ivp(rhs, (t, t_final), state, method="DOP853", rtol=rtol, atol=atol, args=(on,),
                        events=[change] + [impact(k) for k in range(3)])
        if sol.status != 1:
            break
        hits = [(sol.t_events[j][0], j) for j in range(4) if sol.t_events[j].size]
        t_hit, which = min(hits)
        state = sol.y_events[which][0]
        t = float(t_hit)
        if which == 0:
            on = not on
            events.append((t, "lands" if on else "bounce"))
        else:
            events.append((t, f"impact:{which - 1}"))
            break
    return events
