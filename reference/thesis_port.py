"""A plain scipy port of the thesis's rotor-stator code (Appendix B, Lumped_RotorStator_sub.m).

This is the *baseline* the benchmark measures against and the witness of what
the thesis figures were made with. It is written the way the MATLAB code is:
one scalar Python function per right-hand side, `scipy.integrate.solve_ivp`
with RK45 (Dormand-Prince, like ode45) and the thesis tolerances (rtol 1e-5,
atol 1e-6, first step 0.01 s, max step 0.01 s). Nothing here is imported by
the package.

Switches (the thesis code's behaviour is the default where it says "thesis"):

``friction``
    ``"sign"``: the listing, F_t = -mu sign(V_rel) F_N, with the V_min rolling
    band (|V_rel| <= 1e-3 m/s and the rolling-force test -> F_t = eq. 26).
    ``"regularized"``: eq. 17, the smooth Stribeck law of the commented
    post-processing (steepness 1e4 s/m, decay 1e3 s/m), no rolling band.
``torque_sign``
    ``-1``: the listing's J phi'' = ... - F_t R (eq. 23). ``+1``: physical.
``chained``
    MATLAB's ``-(mu F_N) <= F_tR <= (mu F_N)`` is ``((-mu F_N <= F_tR) <= mu F_N)``,
    true whenever mu F_N >= 1 N; ``True`` reproduces it, ``False`` uses the
    real bound.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import solve_ivp

# Table 2 with the listing's exact values (J = 0.5 m R^2 + m e^2).
TABLE2 = dict(m=1.0, e=0.001, R=0.05, Rc=0.0025, K=40.0, K_phi=0.6, Kb=4e5, C=1.0, Cphi=0.2,
              J=0.5 * 1.0 * 0.05 ** 2 + 1.0 * 0.001 ** 2, w=12.6491, Vmin=0.001)
X0 = (1e-6, 0.0, 1e-5, 0.0, 0.0, 12.6491)


def regularized_mu(v_rel, mu_static, mu_kinetic, steepness=1e4, decay=1e3):
    """Eq. 17: signed coefficient, F_t = mu F_N."""
    return -(2.0 / math.pi) * math.atan(steepness * v_rel) * (
        (mu_static - mu_kinetic) / (1.0 + decay * abs(v_rel)) + mu_kinetic)


def make_rhs(mu, *, omega=None, friction="sign", torque_sign=-1, chained=True, mu_static=None,
             steepness=1e4, decay=1e3, params=TABLE2, counter=None):
    p = dict(params)
    w = p["w"] if omega is None else omega
    m, e, R, Rc, K, K_phi, Kb, C, Cphi, J, Vmin = (p[k] for k in
                                                   ("m", "e", "R", "Rc", "K", "K_phi", "Kb", "C", "Cphi", "J", "Vmin"))
    mus = mu if mu_static is None else mu_static
    calls = counter if counter is not None else [0]

    def rhs(t, x):
        calls[0] += 1
        x1, x2, x3, x4, x5, x6 = x
        r = math.sqrt(x1 * x1 + x3 * x3)
        omega_whirl = (x1 * x4 - x3 * x2) / (r * r)
        v_rel = x6 * R + omega_whirl * r
        fe = e * m * x6 * x6
        fe_x, fe_y = fe * math.cos(x5), fe * math.sin(x5)
        if r <= Rc:
            fbn = fbt = 0.0
        else:
            fbn = Kb * (r - Rc)
            if friction == "sign":
                fbt = -mu * float(np.sign(v_rel)) * fbn
                # eq. 26 as listed (derived with the listing's torque sign)
                fbt_r = ((m * K_phi * R / J) * (w * t - x5) + C * omega_whirl * r
                         - Cphi * m * R * x6 / J) / (1.0 + m * R * R / J)
                if abs(v_rel) > Vmin and np.sign(x6) == np.sign(omega_whirl):
                    pass  # sliding, forward whirl
                elif abs(v_rel) <= Vmin and (
                        (float(-(mu * fbn) <= fbt_r) <= mu * fbn) if chained
                        else (-(mu * fbn) <= fbt_r <= mu * fbn)):
                    fbt = fbt_r  # "pure rolling"
            else:
                fbt = regularized_mu(v_rel, mus, mu, steepness, decay) * fbn
        fb_x = (-fbt * x3 - fbn * x1) / r
        fb_y = (fbt * x1 - fbn * x3) / r
        tb = fbt * R
        return [x2, (-C * x2 - K * x1 + fe_x + fb_x) / m,
                x4, (fe_y + fb_y - C * x4 - K * x3) / m,
                x6, (-K_phi * (x5 - w * t) - Cphi * x6 + torque_sign * tb) / J]

    return rhs, calls


def run(mu, *, omega=None, t_final=10.0, friction="sign", torque_sign=-1, chained=True,
        mu_static=None, rtol=1e-5, atol=1e-6, first_step=0.01, max_step=0.01, x0=None,
        t_eval=None, params=TABLE2, method="RK45", dense_output=False):
    """Integrate the port; returns a dict of arrays and the cost."""
    rhs, calls = make_rhs(mu, omega=omega, friction=friction, torque_sign=torque_sign,
                          chained=chained, mu_static=mu_static, params=params)
    start = list(X0) if x0 is None else list(x0)
    if omega is not None and x0 is None:
        start[5] = omega
    wall = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, t_final), start, method=method, rtol=rtol, atol=atol,
                    first_step=first_step, max_step=max_step, t_eval=t_eval, dense_output=dense_output)
    wall = time.perf_counter() - wall
    return dict(t=sol.t, x=sol.y, derivative_evaluations=calls[0], wall_time_s=wall,
                steps=sol.t.size - 1 if t_eval is None else None, status=sol.status, message=sol.message,
                dense=sol.sol)

