"""Exact natural frequencies of a uniform Timoshenko beam (independent of our FE code).

The continuous equations, for harmonic motion at omega,

    kGA (w'' - psi') + rho A omega^2 w = 0
    EI psi'' + kGA (w' - psi) + rho I omega^2 psi = 0

are a linear ODE y' = A(omega) y in y = (w, psi, M, V), moment M = EI psi',
shear V = kGA (w' - psi); the transfer matrix expm(A L) carries the left
boundary conditions to the right end, and the frequency equation is a 2x2
determinant, solved by bracketing and Brent.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq

# In the state y = (w, psi, M, V) (moment M = EI psi', shear force V = kGA (w' - psi)), made
# dimensionless with the length and EI (z = (w/L, psi, M L/EI, V L^2/EI), xi = x/L), an end
# condition is two components that vanish. (The state (w, psi, w', psi') would make a free end's
# V = 0 the difference w' - psi of two nearly equal numbers in a slender beam: roots then scatter
# by 1e-5 and false ones appear near omega = 0.)
_CONDITIONS = {"clamped": (0, 1), "pinned": (0, 2), "free": (2, 3)}


def _system(omega, L, E, G, kappa, A, I, rho):
    shear_flexibility = E * I / (kappa * G * A * L**2)
    rotary = rho * I * omega**2 * L**2 / (E * I)
    translational = rho * A * omega**2 * L**4 / (E * I)
    return np.array([
        [0, 1.0, 0, shear_flexibility],     # w' = psi + V / kGA
        [0, 0, 1.0, 0],                     # psi' = M / EI
        [0, -rotary, 0, -1.0],              # M' = -V - rho I omega^2 psi
        [-translational, 0, 0, 0],          # V' = -rho A omega^2 w
    ])


def frequency_determinant(omega, L, left, right, **props):
    P = sla.expm(_system(omega, L, **props))
    free_at_left = [k for k in range(4) if k not in _CONDITIONS[left]]     # y(0) spans these
    return np.linalg.det(P[np.ix_(_CONDITIONS[right], free_at_left)])


def natural_frequencies(n, L, left, right, *, E, G, kappa, A, I, rho, omega_max=None, samples=4000):
    """Lowest ``n`` nonzero natural frequencies (rad/s)."""
    props = dict(E=E, G=G, kappa=kappa, A=A, I=I, rho=rho)
    if omega_max is None:
        # Euler-Bernoulli estimate of mode n+2, free-free beta L ~ (n + 2.5) pi
        omega_max = ((n + 2.5) * np.pi / L) ** 2 * np.sqrt(E * I / (rho * A)) * 1.5
    grid = np.linspace(omega_max * 1e-4, omega_max, samples)
    values = np.array([frequency_determinant(w, L, left, right, **props) for w in grid])
    roots = []
    for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1], values[1:]):
        if fa == 0.0:
            roots.append(a)
        elif fa * fb < 0:
            roots.append(brentq(lambda w: frequency_determinant(w, L, left, right, **props), a, b,
                                xtol=1e-12, rtol=1e-14))
        if len(roots) == n:
            break
    if len(roots) < n:
        raise RuntimeError(f"found {len(roots)} of {n} roots below {omega_max:.4g} rad/s")
    return np.array(roots)
