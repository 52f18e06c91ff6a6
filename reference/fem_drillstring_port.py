"""A plain scipy port of the thesis's FEM drillstring (FEM_BHA.m + FEM_Drillstring.m(_sub), digest 3.5-3.6).

The *baseline* of bench/bench_drillstring.py, written the way the MATLAB code is: global
matrices assembled once (6 Timoshenko elements in the code's Phi-form, E = 210 GPa,
G = E / 2(1 + nu), solid-section shear factor, FEM_BHA.m's lumped mass; 42 BHA DOFs + the
4 flywheel DOFs at node 4; drill pipe M_dp, k_T, c_T, c_b on node 1; Cr and Ctf at every
node), a numpy right-hand side ``zdot = A0 z + B0 F`` with the contact and bit forces of
FEM_Drillstring_sub.m, and ode45 (scipy RK45, AbsTol 1e-4, RelTol 1e-3) restarted on the
code's 0.0025 s output grid. Nothing here is imported by the package.

Kept from the code: the regularized Stribeck law of the contacts
``mu = -(2/pi) atan(1e4 V_rel) ((mus - mu0)/(1 + 1e2 |V_rel|) + mu0)``, the tanh bit law
(eq. 98), contact forces ``Kf (r - c) + Cf rdot`` with the 1e-7 m^2 regulariser of r,
the imbalance M_BHA e phidot^2 at node 6, the delay from the stored grid history (linear
interpolation instead of the code's midpoint), contacts at nodes 1, 4, 6, 7.
Fixed (the listing does not run otherwise, digest D.16-D.18): the bit gauge's normal force
uses the bit clearance c_DB, the CG / bit Stribeck brackets are the stabilizers' ones,
and no rolling substitution (FtR) is applied.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import solve_ivp

IN = 0.0254


def thesis_parameters(rpm=120.0, mu0=0.2, kf=2e8, id_in=4.5, wob=50e3, e=0.003):
    return dict(rpm=rpm, mu0=mu0, mus=1.2 * mu0, Kf=kf, Cf=1000.0, Ctf=2000.0, Cr=10.0, Rh=9.5 / 2 * IN,
                eta=0.7, gma=1.2, eps=13.3e6 * 9, sgma=9.33e6 * 9, id=id_in * IN, od=6.75 * IN, L=200.0, noe=6,
                E=210e9, nu=0.3, rho=7850.0, Wo=wob, M_dp=7850.0 * math.pi / 4 * ((5 * IN) ** 2 - (0.375 * IN) ** 2) * 110,
                kT_dp=600.0, cT_dp=500.0, cb_dp=15e3, n=8, a=8.5 / 2 * IN, l=5e-3, e=e, R_st=8.5 / 2 * IN,
                M_fw=131.9935, Jp_fw=0.77289, kb_fw=1.3027e7, cf_fw=24880.0, kTb_fw=60.0, cTb_fw=500.0,
                kr_fw=11.88, cr_fw=2488.0, Vmin=1e-3)


def assemble(p):
    """(M, C, K) 46 x 46 of FEM_BHA.m + FEM_Drillstring.m."""
    noe, L = p["noe"], p["L"] / p["noe"]
    od, id_ = p["od"], p["id"]
    A = math.pi / 4 * (od**2 - id_**2)
    I = math.pi / 64 * (od**4 - id_**4)
    Jp = 2 * I
    E, G = p["E"], p["E"] / (2 * (1 + p["nu"]))
    ksh = 6 * (1 + p["nu"]) / (7 + 6 * p["nu"])
    phi = 12 * E * I / ksh / A / G / L**2
    ba, bb, bc = E * I / (1 + phi), (4 + phi) * E * I / (1 + phi), (2 - phi) * E * I / (1 + phi)
    Ke = np.zeros((12, 12))
    Ke[0, 0] = Ke[6, 6] = E * A / L; Ke[6, 0] = -E * A / L
    Ke[3, 3] = Ke[9, 9] = G * Jp / L; Ke[9, 3] = -G * Jp / L
    Ke[1, 1] = Ke[7, 7] = 12 * ba / L**3; Ke[7, 1] = -Ke[1, 1]
    Ke[5, 1] = 6 * ba / L**2; Ke[7, 5] = -Ke[5, 1]; Ke[11, 1] = Ke[5, 1]; Ke[11, 7] = -Ke[5, 1]
    Ke[5, 5] = Ke[11, 11] = bb / L; Ke[11, 5] = bc / L
    Ke[2, 2] = Ke[8, 8] = 12 * ba / L**3; Ke[8, 2] = -Ke[2, 2]
    Ke[4, 2] = -6 * ba / L**2; Ke[8, 4] = -Ke[4, 2]; Ke[10, 2] = Ke[4, 2]; Ke[10, 8] = -Ke[4, 2]
    Ke[4, 4] = Ke[10, 10] = bb / L; Ke[10, 4] = bc / L
    Ke = np.tril(Ke) + np.tril(Ke, -1).T
    n = 6 * (noe + 1)
    K, M, C = np.zeros((n + 4, n + 4)), np.zeros((n + 4, n + 4)), np.zeros((n + 4, n + 4))
    m_el = p["rho"] * A * L
    ip, it = m_el / 8 * (od**2 + id_**2), m_el / 12 * (0.75 * (od**2 + id_**2) + L**2)
    for e in range(noe):
        dofs = np.arange(6 * e, 6 * e + 12)
        K[np.ix_(dofs, dofs)] += Ke
        for node in (e, e + 1):
            b = 6 * node
            M[b, b] += m_el / 2; M[b + 1, b + 1] += m_el / 2; M[b + 2, b + 2] += m_el / 2
            M[b + 3, b + 3] += ip / 2; M[b + 4, b + 4] += it / 2; M[b + 5, b + 5] += it / 2
    K[0, 0] += 1.0; K[3, 3] += 1.0                  # KZ, KTHETA
    M[0, 0] += p["M_dp"]; K[3, 3] += p["kT_dp"]; C[3, 3] += p["cT_dp"]; C[0, 0] += p["cb_dp"]
    for node in range(noe + 1):
        C[6 * node + 1, 6 * node + 1] += p["Cr"]; C[6 * node + 2, 6 * node + 2] += p["Cr"]
        C[6 * node + 3, 6 * node + 3] += p["Ctf"]
    fw = n                                           # flywheel x, phi, y, z at node 4 (option 2)
    M[fw, fw], M[fw + 1, fw + 1], M[fw + 2, fw + 2], M[fw + 3, fw + 3] = p["M_fw"], p["Jp_fw"], p["M_fw"], p["M_fw"]
    for (i, j, k, c) in ((18, fw, p["kb_fw"], p["cf_fw"]), (21, fw + 1, p["kTb_fw"], p["cTb_fw"]),
                         (19, fw + 2, p["kr_fw"], p["cr_fw"]), (20, fw + 3, p["kr_fw"], p["cr_fw"])):
        for mat, value in ((K, k), (C, c)):
            mat[i, i] += value; mat[j, j] += value; mat[i, j] -= value; mat[j, i] -= value
    return M, C, K, dict(M_BHA=p["rho"] * A * p["L"], R_BHA=od / 2)


class FemDrillstringPort:
    """State z (92): displacements then velocities of the 46 DOFs (0-based DOF 6 (node - 1) + k)."""

    def __init__(self, p, start="thesis"):
        self.p = p
        M, C, K, extra = assemble(p)
        self.n = M.shape[0]
        self.C = C
        Minv = np.linalg.inv(M)
        n = self.n
        self.A0 = np.zeros((2 * n, 2 * n))
        self.A0[:n, n:] = np.eye(n)
        self.A0[n:, :n] = -Minv @ K
        self.A0[n:, n:] = -Minv @ C
        self.Minv = Minv
        self.M_BHA, self.R_BHA = extra["M_BHA"], extra["R_BHA"]
        self.w = p["rpm"] * 2 * math.pi / 60
        self.cST = p["Rh"] - p["R_st"]
        self.cBH = p["Rh"] - self.R_BHA
        self.cDB = p["Rh"] - p["a"]
        self.evaluations = 0
        # delay history on the output grid
        self.hist_t, self.hist_phi, self.hist_x = [0.0], [0.0], [0.0]
        # the table angle's lead over omega t: 0 as the code starts (the spring relaxed: the spin
        # collapses and rises again, tau ~ 25 s); "steady": C omega / k_T, the spring already
        # carrying the damping torque of the initial motion, so the string turns at omega from t = 0
        if start not in ("thesis", "steady"):
            raise ValueError(f"start = {start!r}: 'thesis' or 'steady'")
        self.table_lead = 0.0
        if start == "steady":
            velocities = self.initial_state()[n:]
            self.table_lead = float(np.sum((C @ velocities)[3::6][:7])) / p["kT_dp"]

    def _mu(self, v_rel):
        p = self.p
        return -(2 / math.pi) * math.atan(1e4 * v_rel) * ((p["mus"] - p["mu0"]) / (1 + 1e2 * abs(v_rel)) + p["mu0"])

    def _contact(self, z, node, R, c, F, imbalance=0.0):
        n = self.n
        b = 6 * (node - 1)
        y, zz, yd, zd = z[b + 1], z[b + 2], z[n + b + 1], z[n + b + 2]
        phid, phi, xd = z[n + b + 3], z[b + 3], z[n + b]
        r = math.sqrt(y * y + 1e-7 + zz * zz)
        rdot = (y * yd + zz * zd) / r
        theta = math.atan2(zz, y)
        whirl = (zd * y - yd * zz) / r**2
        v_rel = phid * R + whirl * r
        fe = imbalance * phid**2
        fey, fez = fe * math.cos(phi), fe * math.sin(phi)
        fn = ft = 0.0
        if r >= c:
            fn = self.p["Kf"] * (r - c) + self.p["Cf"] * rdot
            ft = self._mu(v_rel) * fn
        s, co = math.sin(theta), math.cos(theta)
        F[b + 1] += -ft * s - fn * co + fey
        F[b + 2] += ft * co - fn * s + fez
        F[b] += -math.copysign(1.0, xd) * self.p["mu0"] * fn if fn else 0.0
        F[b + 3] += -math.copysign(1.0, phid) * ft * R if ft else 0.0
        F[b + 4] += -math.copysign(1.0, z[n + b + 4]) * self.p["mu0"] * fn * R * abs(s) if fn else 0.0
        F[b + 5] += -math.copysign(1.0, z[n + b + 5]) * self.p["mu0"] * fn * R * abs(co) if fn else 0.0

    def _delayed_x(self, phi_now):
        target = phi_now - 2 * math.pi / self.p["n"]
        if target < 0:
            return 0.0
        phis = self.hist_phi
        k = np.searchsorted(phis, target)   # the bit angle grows while drilling
        if k == 0:
            return self.hist_x[0]
        if k >= len(phis):
            return self.hist_x[-1]
        f = (target - phis[k - 1]) / (phis[k] - phis[k - 1]) if phis[k] > phis[k - 1] else 0.0
        return self.hist_x[k - 1] + f * (self.hist_x[k] - self.hist_x[k - 1])

    def rhs(self, t, z):
        self.evaluations += 1
        p, n = self.p, self.n
        F = np.zeros(n)
        F[0] += p["Wo"]
        F[3] += p["kT_dp"] * (self.w * t + self.table_lead)
        self._contact(z, 1, p["R_st"], self.cST, F)
        self._contact(z, 4, self.R_BHA, self.cBH, F)
        self._contact(z, 6, p["R_st"], self.cST, F, imbalance=self.M_BHA * p["e"])
        self._contact(z, 7, p["a"], self.cDB, F)
        # PDC bit (node 7: x = 36, phi = 39)
        x, phi, phid = z[36], z[39], z[n + 39]
        d = p["n"] * (x - self._delayed_x(phi))
        mu = p["mu0"] * (math.tanh(phid) + 2 * phid / (1 + phid * phid) + 0.01 * phid)
        if d > 0:
            wob = p["a"] * p["eta"] * p["eps"] * d + p["a"] * p["l"] * p["sgma"]
            tob = p["a"] ** 2 / 2 * p["eps"] * d + p["a"] ** 2 / 2 * p["gma"] * mu * p["l"] * p["sgma"]
        else:
            wob = tob = 0.0
        F[36] -= wob
        F[39] -= tob
        return self.A0 @ z + np.concatenate([np.zeros(n), self.Minv @ F])

    def initial_state(self):
        p, n = self.p, self.n
        wf = p["a"] * p["l"] * p["sgma"]
        v0 = (p["Wo"] - wf) * self.w / 2 / math.pi / p["a"] / p["eta"] / p["eps"]
        z = np.zeros(2 * n)
        for node in range(7):
            z[n + 6 * node] = v0
            z[n + 6 * node + 3] = self.w
        return z

    def run(self, t_final, dt=0.0025):
        z = self.initial_state()
        start = time.perf_counter()
        t = 0.0
        steps = 0
        while t < t_final - 1e-12:
            sol = solve_ivp(self.rhs, (t, t + dt), z, method="RK45", rtol=1e-3, atol=1e-4)
            z = sol.y[:, -1]
            steps += sol.t.size - 1
            t += dt
            self.hist_t.append(t)
            self.hist_phi.append(max(z[39], self.hist_phi[-1]))
            self.hist_x.append(z[36])
        return {"wall_time_s": time.perf_counter() - start, "derivative_evaluations": self.evaluations,
                "steps": steps, "t_end": t, "state": z}
