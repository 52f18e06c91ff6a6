"""Independent high-accuracy reference of the FEM drillstring up to its first wall impact.

Plain scipy (solve_ivp, DOP853, rtol 1e-12) with event functions. From the package it takes
only the assembled structural matrices (M, K with the drill-pipe spring k_T and the geometric
stiffness K_G, C, the element gyroscopic matrices G_e per unit spin and the buoyed gravity
load of :class:`downhole_dynamics.fem.StructuralModel`: the FE itself is validated against an
independent rotordynamics code elsewhere) and numbers (initial state, parameters). The drive,
the imbalance, the gyroscopic coupling at the actual spin, the PDC bit with its delay and
the guards are written out again here from the thesis (digest 2.2.1, 2.4, 3.6.4) and the
docstrings, with physical DOFs u (6 per node: x axial down-hole, y, z, phi spin, tilts)::

    M u'' + C u' + sum_e Omega_e G_e u'_e + K u = f_g + H e_x(top) + k_T (theta0 + omega t) e_phi(top)
                                                  + U phi_k'^2 (cos(phi_k + p), sin(phi_k + p)) on (y, z) of node k
                                                  - WOB e_x(bit) - TOB e_phi(bit)
    Omega_e = mean spin speed of element e's two nodes; H = W0 - buoyed weight (the bit carries W0)
    on bottom (d > 0):  WOB = a xi eps d + a l sigma,   TOB = a^2/2 eps d + a^2/2 gamma l sigma mu(phi_b')
                        mu(v) = mu0 (tanh v + alpha v / (1 + beta v^2) + nu v)        (eq. 98, as coded)
    off bottom: WOB = TOB = 0

Depth of cut (eqs. 37-39): d(t) = n (x_b(t) - X(t)), X the rock surface the blades face: the
bit position x_b(s) at the latest time s at which a blade passed the same angle while on
bottom, phi_b(s) = phi_b(t) - k 2 pi / n with the smallest k >= 1 whose s lies in an
on-bottom interval (k = 1, i.e. eq. 38's delay, while the bit never left the bottom for more
than a blade pitch; off bottom nothing is cut, so the surface stays). Method of steps: the
integration runs in chunks shorter than the shortest delay, each chunk's DOP853 dense output
is kept, and s is solved for by Newton on the stored dense output of phi_b. Before t = 0 the
bit drilled steadily with depth of cut d_hist (the helix ``PdcBit.set_steady_drilling``
leaves): x_b(phi) = x_b0 + (phi - phi_b0) d_hist / (2 pi) for phi <= phi_b0.

Events: the bit leaves the bottom (d falls through 0: "bounce"), lands (d rises through 0:
"lands"), and the first wall impact of any contact node (r = sqrt(y^2 + z^2) reaches its
clearance: "impact:<node>", description node number), at which the run stops (what follows
needs the contact laws). The bit must turn forward throughout (checked).
"""

from __future__ import annotations

import bisect
import math

import numpy as np
from scipy.integrate import solve_ivp

# DOFs inside a node's 6 (downhole_dynamics.conventions: x, y, z, spin, tilt_y, tilt_z)
X, Y, Z, PHI = 0, 1, 2, 3


class _History:
    """Bit angle/position history: the closed-form steady helix before t = 0, then the stored
    dense outputs of the accepted chunks, and the on-bottom intervals."""

    def __init__(self, phi0, x0, depth, pitch, phi_index, x_index, n_dof):
        self.phi0, self.x0, self.slope, self.pitch = phi0, x0, depth / (2.0 * math.pi), pitch
        self.phi_index, self.x_index, self.v_index = phi_index, x_index, n_dof + phi_index
        self.segments = []           # (t0, t1, phi(t0), phi(t1), dense output)
        self.end_angles = []
        self.on_bottom = [[-math.inf, math.inf]]   # intervals [start, end]; the last one open while on bottom

    def add(self, t0, t1, sol):
        a0, a1 = float(sol(t0)[self.phi_index]), float(sol(t1)[self.phi_index])
        if a1 < a0:
            raise RuntimeError(f"reference: the bit turned backward between t = {t0:.9g} and {t1:.9g} s")
        self.segments.append((t0, t1, a0, a1, sol))
        self.end_angles.append(a1)

    def leaves(self, t):
        self.on_bottom[-1][1] = t

    def lands(self, t):
        self.on_bottom.append([t, math.inf])

    def was_on_bottom(self, s) -> bool:
        return any(a <= s <= b for a, b in self.on_bottom)

    def pass_at(self, angle, t_known):
        """(time s, position x_b(s)) where the bit passed ``angle``; s must be <= t_known."""
        if angle <= self.phi0:
            return -math.inf, self.x0 + (angle - self.phi0) * self.slope
        j = bisect.bisect_left(self.end_angles, angle)
        if j == len(self.segments):
            raise RuntimeError("reference: the delay reaches into the chunk being integrated; shorten the chunk")
        t0, t1, a0, a1, sol = self.segments[j]
        s = t0 + (angle - a0) / (a1 - a0) * (t1 - t0) if a1 > a0 else t0
        for _ in range(50):                  # Newton on the dense output of phi_b (phi_b' > 0)
            y = sol(s)
            error = y[self.phi_index] - angle
            s_new = min(max(s - error / y[self.v_index], t0), t1)
            if abs(s_new - s) <= 1e-15 * max(1.0, abs(s)):
                s = s_new
                break
            s = s_new
        if s > t_known:
            raise RuntimeError("reference: the delay reaches into the chunk being integrated")
        return s, float(sol(s)[self.x_index])

    def surface(self, angle, t_known):
        """Rock surface X at bit angle ``angle``: the latest on-bottom pass one or more pitches back."""
        k = 1
        while True:
            s, x = self.pass_at(angle - k * self.pitch, t_known)
            if self.was_on_bottom(s):
                return x
            k += 1


def simulate_reference(p: dict, t_final: float, u0, v0, *, chunk: float = 5e-3, max_step: float = 2e-5,
                       rtol: float = 1e-12, atol: float = 1e-15, passes: list | None = None):
    """Events ``[(t, what)]`` from t = 0 to the first wall impact or ``t_final``.

    ``p``: M, K, C (physical), element_dofs (n_el, 12), element_gyroscopic (n_el, 12, 12, per
    unit spin), f_gravity (physical, N), top_node, bit_node (0-based physical nodes), hook_force
    (N, on the top axial DOF), drive_stiffness k_T, table_angle theta0, omega, imbalance (node
    0-based, unbalance kg m, phase rad) or None, contacts [(description node, 0-based node,
    clearance m)], bit: blades n, radius a, xi, epsilon, sigma, l, gamma, mu0, alpha, beta, nu;
    history: (phi_b0, x_b0, d_hist) of the steady drilling before t = 0.
    ``u0``, ``v0``: physical displacements and velocities at t = 0. ``chunk`` must be shorter
    than the shortest delay (checked). ``max_step``: solve_ivp sees a guard's sign only at step
    ends, so a flight shorter than a step (Table 5 variant: 0.35 ms) would go unseen; the
    steps are held well below the shortest flight. ``passes``: a list that gets, for every bit
    event, the time of the pass that left the rock surface the blades meet there (< 0: the
    closed-form helix before t = 0; > 0: the integrated history)."""
    M, K, C = (np.asarray(p[k], float) for k in ("M", "K", "C"))
    n = M.shape[0]
    M_inv = np.linalg.inv(M)
    dofs = np.asarray(p["element_dofs"], int)
    G = np.asarray(p["element_gyroscopic"], float)
    spin_a, spin_b = dofs[:, PHI], dofs[:, 6 + PHI]
    f_const = np.asarray(p["f_gravity"], float).copy()
    top, bit = 6 * p["top_node"], 6 * p["bit_node"]
    f_const[top + X] += p["hook_force"]
    drive = top + PHI
    b = p["bit"]
    blades, a = b["blades"], b["radius"]
    cut_force, cut_torque = a * b["xi"] * b["epsilon"], 0.5 * a * a * b["epsilon"]
    flat_force = a * b["l"] * b["sigma"]
    flat_torque = 0.5 * a * a * b["gamma"] * b["l"] * b["sigma"]
    pitch = 2.0 * math.pi / blades
    history = _History(*p["history"], pitch, bit + PHI, bit + X, n)
    imbalance = p.get("imbalance")

    def mu(v):
        return b["mu0"] * (math.tanh(v) + b["alpha"] * v / (1.0 + b["beta"] * v * v) + b["nu"] * v)

    def depth(t, y, t_known):
        return blades * (y[bit + X] - history.surface(y[bit + PHI], t_known))

    def rhs(t, y, on, t_known):
        u, v = y[:n], y[n:]
        f = f_const - C @ v - K @ u
        f[drive] += p["drive_stiffness"] * (p["table_angle"] + p["omega"] * t)
        ve = v[dofs]
        spin = 0.5 * (v[spin_a] + v[spin_b])
        np.add.at(f, dofs, -np.einsum("eij,ej->ei", G, ve) * spin[:, None])
        if imbalance is not None:
            node, unbalance, phase = imbalance
            k = 6 * node
            force = unbalance * v[k + PHI] ** 2
            f[k + Y] += force * math.cos(u[k + PHI] + phase)
            f[k + Z] += force * math.sin(u[k + PHI] + phase)
        if on:
            d = depth(t, y, t_known)
            f[bit + X] -= cut_force * d + flat_force
            f[bit + PHI] -= cut_torque * d + flat_torque * mu(v[bit + PHI])
        return np.concatenate([v, M_inv @ f])

    def impact_guard(node0, clearance):
        def g(t, y, on, t_known):
            return math.hypot(y[6 * node0 + Y], y[6 * node0 + Z]) - clearance
        g.terminal, g.direction = True, 1.0
        return g

    impacts = [impact_guard(node0, c) for _, node0, c in p["contacts"]]
    state = np.concatenate([np.asarray(u0, float), np.asarray(v0, float)])
    t, on = 0.0, True
    if not depth(0.0, state, 0.0) > 0:
        raise ValueError("reference: the bit must start on bottom (d > 0)")
    events = []
    while t < t_final:
        t_end = min(t + chunk, t_final)

        def bottom(tt, y, on, t_known):
            return depth(tt, y, t_known)
        bottom.terminal, bottom.direction = True, (-1.0 if on else 1.0)
        sol = solve_ivp(rhs, (t, t_end), state, method="DOP853", rtol=rtol, atol=atol, args=(on, t),
                        max_step=max_step,
                        events=[bottom] + impacts, dense_output=True)
        if sol.status == -1:
            raise RuntimeError(f"reference: solve_ivp failed at t = {t}: {sol.message}")
        hits = [(float(sol.t_events[j][0]), j) for j in range(len(impacts) + 1) if sol.t_events[j].size]
        if not hits:
            history.add(t, t_end, sol.sol)
            t, state = t_end, sol.y[:, -1]
            continue
        t_hit, which = min(hits)
        history.add(t, t_hit, sol.sol)
        state, t = sol.y_events[which][0], t_hit
        if which == 0:
            if passes is not None:
                k = 1
                while not history.was_on_bottom(history.pass_at(state[bit + PHI] - k * pitch, t)[0]):
                    k += 1
                passes.append(history.pass_at(state[bit + PHI] - k * pitch, t)[0])
            if on:
                history.leaves(t)
            else:
                history.lands(t)
            on = not on
            events.append((t, "lands" if on else "bounce"))
        else:
            events.append((t, f"impact:{p['contacts'][which - 1][0]}"))
            break
    return events
