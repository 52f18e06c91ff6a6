"""Independent high-accuracy reference of the exact hybrid rotor-stator model (scipy).

Written from the equations, not from the package: one closed-form right-hand
side per mode, scipy ``solve_ivp`` (DOP853, rtol 1e-10) with terminal event
functions, and a restart with the new mode at every event. Used by the event
time tests and by the benchmark's accuracy figures.

Model (physical torque sign), state s = (y, z, phi, ydot, zdot, phidot)::

    m y''   = -K y - C y' + m e phi'^2 cos(phi) + F_y
    m z''   = -K z - C z' + m e phi'^2 sin(phi) + F_z
    J phi'' = -K_phi (phi - omega t) - C_phi phi' + R F_t

    F = -F_N e_r + F_t e_t,  e_r = (y, z)/r,  e_t = (-z, y)/r
    F_N = k (r - c) + d rdot in contact (never < 0: separation at F_N = 0)
    V_rel = R phi' + (y z' - z y')/r
    sliding (sign s): F_t = -s mu(|V_rel|) F_N,  mu(v) = mu_k + (mu_s - mu_k)/(1 + delta v)
    rolling: F_t = lambda, the force that keeps dV_rel/dt = 0 (closed form below)

Modes switch exactly as documented in systems/borehole_contact.py (the
specification, not the code, is shared).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.integrate import solve_ivp

FREE, SLIDE_POS, SLIDE_NEG, ROLL = "free", "sliding_positive", "sliding_negative", "rolling"


@dataclasses.dataclass(frozen=True)
class Model:
    m: float = 1.0
    J: float = 0.5 * 1.0 * 0.05 ** 2 + 1.0 * 0.001 ** 2
    K: float = 40.0
    K_phi: float = 0.6
    C: float = 1.0
    C_phi: float = 0.2
    e: float = 0.001
    omega: float = 12.6491
    R: float = 0.05
    c: float = 0.0025
    k: float = 4e5
    d: float = 0.0
    mu_s: float = 0.15
    mu_k: float = 0.15
    delta: float = 1e3
    torque_sign: float = 1.0      # -1: the thesis code's J phi'' = ... - R F_t (then no rolling)

    def mu(self, speed):
        return self.mu_k + (self.mu_s - self.mu_k) / (1.0 + self.delta * speed)


def _geometry(s):
    y, z, phi, yd, zd, phid = s
    r = math.hypot(y, z)
    rdot = (y * yd + z * zd) / r
    whirl = (y * zd - z * yd) / (r * r)
    return r, rdot, whirl


def v_rel(model, s):
    y, z, phi, yd, zd, phid = s
    r = math.hypot(y, z)
    return model.R * phid + (y * zd - z * yd) / r


def normal_force(model, s):
    r, rdot, _ = _geometry(s)
    return model.k * (r - model.c) + model.d * rdot


def rolling_force(model, t, s):
    """Tangential force keeping dV_rel/dt = 0 (polar form of eq. 26, physical sign, all terms)."""
    M = model
    y, z, phi, yd, zd, phid = s
    r, rdot, whirl = _geometry(s)
    imbalance = M.m * M.e * phid ** 2
    tangential_imbalance = imbalance * (-math.cos(phi) * z + math.sin(phi) * y) / r
    windup = phi - M.omega * t
    return ((M.m * whirl * rdot + M.C * whirl * r - tangential_imbalance
             + (M.m * M.R / M.J) * (M.K_phi * windup + M.C_phi * phid))
            / (1.0 + M.m * M.R ** 2 / M.J))


def rhs(model, mode, t, s):
    M = model
    y, z, phi, yd, zd, phid = s
    imbalance = M.m * M.e * phid ** 2
    fy = -M.K * y - M.C * yd + imbalance * math.cos(phi)
    fz = -M.K * z - M.C * zd + imbalance * math.sin(phi)
    torque = -M.K_phi * (phi - M.omega * t) - M.C_phi * phid
    if mode != FREE:
        r = math.hypot(y, z)
        er, et = (y / r, z / r), (-z / r, y / r)
        fn = normal_force(M, s)
        if mode == ROLL:
            ft = rolling_force(M, t, s)
        else:
            sign = 1.0 if mode == SLIDE_POS else -1.0
            ft = -sign * M.mu(abs(v_rel(M, s))) * fn
        fy += -fn * er[0] + ft * et[0]
        fz += -fn * er[1] + ft * et[1]
        torque += M.torque_sign * M.R * ft
    return [yd, zd, phid, fy / M.m, fz / M.m, torque / M.J]


def _events(model, mode):
    M = model
    if mode == FREE:
        def impact(t, s):
            r, rdot, _ = _geometry(s)
            return min(r - M.c, r - M.c + (M.d / M.k) * rdot)
        impact.terminal, impact.direction = True, 1
        return [impact]

    def separation(t, s):
        return normal_force(M, s) / M.k
    separation.terminal, separation.direction = True, -1
    if mode == ROLL:
        def rolling_breaks(t, s):
            return M.mu_s * normal_force(M, s) - abs(rolling_force(M, t, s))
        rolling_breaks.terminal, rolling_breaks.direction = True, -1
        return [separation, rolling_breaks]
    sign = 1.0 if mode == SLIDE_POS else -1.0

    def slip_stops(t, s):
        return sign * v_rel(M, s)
    slip_stops.terminal, slip_stops.direction = True, -1
    return [separation, slip_stops]


def _after_slip_stops(model, t, s, sliding_before=None):
    """Roll if mu_s F_N holds the rolling force, else the slip reverses."""
    lam = rolling_force(model, t, s)
    if model.torque_sign > 0 and abs(lam) <= model.mu_s * normal_force(model, s):
        return ROLL
    if sliding_before is not None:
        return SLIDE_NEG if sliding_before == SLIDE_POS else SLIDE_POS
    return SLIDE_NEG if lam > 0 else SLIDE_POS


def _entry_mode(model, t, s):
    v = v_rel(model, s)
    if v > 0:
        return SLIDE_POS
    if v < 0:
        return SLIDE_NEG
    return _after_slip_stops(model, t, s)


def initial_mode(model, s):
    r, rdot, _ = _geometry(s)
    if min(r - model.c, r - model.c + (model.d / model.k) * rdot) > 0:
        return _entry_mode(model, 0.0, s)
    return FREE


def simulate(model, s0, t_final, *, rtol=1e-10, atol=1e-13, max_events=10_000, max_step=1e-3,
             sample_dt=None):
    """Integrate the hybrid model; returns (events, samples).

    events: list of (t, from_mode, to_mode). samples: dict with t, state (6 x n), mode.
    """
    t, s = 0.0, np.array(s0, dtype=float)
    mode = initial_mode(model, s)
    events, ts, states, modes = [], [], [], []
    while t < t_final and len(events) < max_events:
        sol = solve_ivp(lambda tt, ss: rhs(model, mode, tt, ss), (t, t_final), s, method="DOP853",
                        rtol=rtol, atol=atol, events=_events(model, mode), max_step=max_step,
                        dense_output=sample_dt is not None)
        if sample_dt is None:
            ts.append(sol.t)
            states.append(sol.y)
        else:
            grid = np.arange(math.ceil(t / sample_dt) * sample_dt, sol.t[-1], sample_dt)
            ts.append(grid)
            states.append(sol.sol(grid) if grid.size else np.zeros((6, 0)))
        modes.extend([mode] * ts[-1].size)
        if sol.status != 1:
            break
        which = next(i for i, te in enumerate(sol.t_events) if te.size)
        t = float(sol.t_events[which][0])
        s = sol.y_events[which][0].copy()
        name = _events(model, mode)[which].__name__
        if name == "impact":
            new = _entry_mode(model, t, s)
        elif name == "separation":
            new = FREE
        elif name == "slip_stops":
            new = _after_slip_stops(model, t, s, sliding_before=mode)
        else:  # rolling_breaks
            new = SLIDE_NEG if rolling_force(model, t, s) > 0 else SLIDE_POS
        events.append((t, mode, new))
        mode = new
    samples = dict(t=np.concatenate(ts), state=np.concatenate(states, axis=1), mode=np.array(modes))
    return events, samples
