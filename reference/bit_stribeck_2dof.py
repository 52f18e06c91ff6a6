"""Independent high-accuracy reference of the 2-DOF model with the Stribeck bit.

Plain scipy (solve_ivp, DOP853, rtol 1e-12) with terminal events; no code
of the package is used, only the same equations written out again::

    M xddot   = W0 - WOB - c_a xdot,        WOB = K_c (x - S0 sin(b phi)) on bottom, 0 off
    J phiddot = T_drive - TOB - c_m phidot  (slipping; phidot = 0 while stuck)
    T_drive   = k (omega t + windup0 - phi) - c_g phidot
    TOB       = s WOB a (mu(s phidot) + sqrt(d_c / a)) forward, s = slip direction;
                d_c = 2 pi max(0, C1 W0 sqrt(v) + C2) / v, only forward
    mu(v)     = mu0 (1 + alpha v / (1 + beta v^(2 gamma)) + nu v)   (exact-sign regularization)
    stuck while -cap <= lambda <= cap, lambda = T_drive - c_m phidot, cap = WOB a mu0

Returns the list of mode switches (t, what, new mode), like SimulationResults.events.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp


def simulate_reference(p: dict, t_final: float, x0, rtol=1e-12, atol=1e-14):
    """``p``: M, J, c_a, c_m, c_g, k, omega, windup0, W0, K_c, S0, lobes, a, C1, C2,
    mu0, alpha, beta, gamma, nu. ``x0`` = (x, phi, xdot, phidot)."""

    def surface(phi):
        return p["S0"] * math.sin(p["lobes"] * phi)

    def wob(t, y, on):
        return p["K_c"] * (y[0] - surface(y[1])) if on else 0.0

    def drive(t, y):
        return p["k"] * (p["omega"] * t + p["windup0"] - y[1]) - p["c_g"] * y[3]

    def holding(t, y):
        return drive(t, y) - p["c_m"] * y[3]

    def capacity(t, y, on):
        return max(wob(t, y, on), 0.0) * p["a"] * p["mu0"]

    def mu(v):
        return p["mu0"] * (1.0 + p["alpha"] * v / (1.0 + p["beta"] * (v * v) ** p["gamma"]) + p["nu"] * v)

    def tob(t, y, on, s):
        w = wob(t, y, on)
        if s > 0:
            v = y[3]
            rate = p["C1"] * p["W0"] * math.sqrt(max(v, 0.0)) + p["C2"]
            depth = 2 * math.pi * rate / v if rate > 0 else 0.0
            return w * p["a"] * (mu(v) + math.sqrt(depth / p["a"]))
        if s < 0:
            return -w * p["a"] * mu(-y[3])
        return 0.0

    def rhs(t, y, on, s):
        xddot = (p["W0"] - wob(t, y, on) - p["c_a"] * y[2]) / p["M"]
        phiddot = 0.0 if s == 0 else (drive(t, y) - tob(t, y, on, s) - p["c_m"] * y[3]) / p["J"]
        return [y[2], 0.0 if s == 0 else y[3], xddot, phiddot]

    def at_rest_mode(t, y, on):
        lam, cap = holding(t, y), capacity(t, y, on)
        return 1 if lam > cap else -1 if lam < -cap else 0

    def make_events(on, s):
        events = []

        def contact(t, y):
            g = y[0] - surface(y[1])
            return g if on else -g
        contact.terminal, contact.direction = True, -1
        events.append(("contact", contact))
        if s != 0:
            def stops(t, y):
                return s * y[3]
            stops.terminal, stops.direction = True, -1
            events.append(("stops", stops))
        else:
            def forward(t, y):
                return capacity(t, y, on) - holding(t, y)
            forward.terminal, forward.direction = True, -1

            def backward(t, y):
                return capacity(t, y, on) + holding(t, y)
            backward.terminal, backward.direction = True, -1
            events += [("breaks_forward", forward), ("breaks_backward", backward)]
        return events

    names = {1: "sliding_positive", 0: "stuck", -1: "sliding_negative"}
    t, y = 0.0, np.array(x0, dtype=float)
    on = y[0] - surface(y[1]) > 0
    s = 1 if y[3] > 0 else -1 if y[3] < 0 else at_rest_mode(t, y, on)
    log = []
    while t < t_final:
        events = make_events(on, s)
        sol = solve_ivp(lambda tt, yy: rhs(tt, yy, on, s), (t, t_final), y, method="DOP853", rtol=rtol,
                        atol=atol, events=[e for _, e in events], max_step=1e-3)
        hit = [(ts[0], name) for (name, _), ts in zip(events, sol.t_events) if ts.size]
        if not hit:
            break
        t_event, name = min(hit)
        y = sol.y_events[[n for n, _ in events].index(name)][0].copy()
        t = t_event
        if name == "contact":
            on = not on
            log.append((t, "bit", "on_bottom" if on else "off_bottom"))
            if s == 0:                     # a stuck bit whose load jumped
                new = at_rest_mode(t, y, on)
                if new != s:
                    s = new
                    log.append((t, "bit_spin", names[s]))
        elif name == "stops":
            y[3] = 0.0
            new = at_rest_mode(t, y, on)
            if new != s:
                log.append((t, "bit_spin", names[new]))
            s = new
        else:
            s = 1 if name == "breaks_forward" else -1
            log.append((t, "bit_spin", names[s]))
    return log
