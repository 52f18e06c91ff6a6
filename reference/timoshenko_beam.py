"""Exact natural frequencies of a uniform Timoshenko beam (independent of our FE code).

The continuous equations, for harmonic motion at omega,

    kGA (w'' - psi') + rho A omega^2 w = 0
    EI psi'' + kGA (w' - psi) + rho I omega^2 psi = 0

are a linear ODE y' = A(omega) y in y = (w, psi, w', psi'); the transfer
matrix expm(A L) carries the left boundary conditions to the right end, and
the frequency equation is a 2x2 determinant, solved by bracketing and Brent.
Moment M = EI psi', shear V = kGA (w' - psi).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq

# rows selecting what vanishes at an end, acting on y = (w, psi, w', psi')
_CONDITIONS = {
    "clamped": np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]]),
    "pinned": np.array([[1.0, 0, 0, 0], [0, 0, 0, 1.0]]),
    "free": np.array([[0, 0, 0, 1.0], [0, -1.0, 1.0, 0]]),
}


def _system(omega, E, G, kappa, A, I, rho):
    kga = kappa * G * A
    return np.array([
        [0, 0, 1, 0],
        [0, 0, 0, 1],
        [-rho * A * omega**2 / kga, 0, 0, 1],
        [0, (kga - rho * I * omega**2) / (E * I), -kga / (E * I), 0],
    ])


def frequency_determinant(omega, L, left, right, **props):
    P = sla.expm(_system(omega, **props) * L)
    left_rows = _CONDITIONS[left]
    null = sla.null_space(left_rows)          # y(0) = null @ c
    D = _CONDITIONS[right] @ P @ null
    scale = np.linalg.norm(_CONDITIONS[right] @ P) + 1e-300
    return np.linalg.det(D) / scale**2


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
