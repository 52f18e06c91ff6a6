"""Geometry of a node section against the borehole wall, and its exact no-slip row.

One place for what every rolling-capable system needs (RotorStator,
SingleRotor, TimoshenkoBHA, BoreholeContact, the fused BHA-whirl kernel)::

    r      = |(y, z)|                         radial position of the node centre
    rdot   = (y ydot + z zdot) / r            radial speed
    whirl  = (y zdot - z ydot) / r^2          whirl speed Omega (conventions.py)
    V_rel  = R phidot + Omega r               slip speed of the section's point at the wall, along e_t

With e_t = (-z, y) / r the no-slip constraint ``V_rel = 0`` is the row
``J = (-z/r, y/r, R)`` on the node's (ydot, zdot, phidot) and its time
derivative ``dV_rel/dt = J a + Jdot v`` with ``Jdot v = -Omega rdot``. A
structure holding the constraint solves ``J a = -Jdot v - beta V_rel``:
``beta`` (:data:`CONSTRAINT_STABILIZATION`, 1/s) is the Baumgarte rate that
pulls integration drift of V_rel back to zero; the exact solution has
V_rel = 0 and does not depend on it.

Scalars: Python floats (math, the fast path of the hot loops) and AutoDiffXd
or other objects (numpy ufuncs), so the same functions serve ``Linearize``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["CONSTRAINT_STABILIZATION", "radial_position", "wall_kinematics", "no_slip_row",
           "check_stabilization"]

#: Baumgarte rate (1/s) of every exact kinematic constraint in the project (rolling no-slip of
#: the rigid rotors and the FE BHA, the wireline's stuck entries). 100/s damps drift within
#: ~10 ms, far above the structures' rates that matter here and well inside explicit stability
#: limits; the exact solution does not depend on it.
CONSTRAINT_STABILIZATION = 100.0


def radial_position(y, z):
    """r = |(y, z)| (m)."""
    square = y * y + z * z
    return math.sqrt(square) if isinstance(square, float) else np.sqrt(square)


def wall_kinematics(y, z, ydot, zdot, phidot, radius):
    """(r, rdot, whirl, v_rel) of a section of radius ``radius``; rdot = whirl = 0 at r = 0
    (centred: any direction; the slip speed is then R phidot)."""
    # hypot, not sqrt(y^2 + z^2): the squares underflow below ~1e-154 m and lose r's digits there
    # (fuzz seed 2598072043: z = 4e-162 gave r 8 % off)
    # (AutoDiff scalars and arrays keep the square root, which they define)
    r = math.hypot(y, z) if isinstance(y, float) and isinstance(z, float) else np.sqrt(y * y + z * z)
    if not r > 0:
        return r, 0.0 * r, 0.0 * r, radius * phidot
    rdot = (y * ydot + z * zdot) / r
    tangential = (y * zdot - z * ydot) / r          # Omega r
    return r, rdot, tangential / r, radius * phidot + tangential


def no_slip_row(y, z, ydot, zdot, phidot, radius, stabilization=CONSTRAINT_STABILIZATION):
    """The no-slip row and its right-hand side, or None at r = 0.

    Returns ``((J_y, J_z, J_phi), b, v_rel)`` with J the row on (ydot, zdot, phidot) and
    ``b = -Jdot v - beta V_rel = Omega rdot - beta V_rel``: the constraint is ``J a = b``.
    """
    r, rdot, whirl, v_rel = wall_kinematics(y, z, ydot, zdot, phidot, radius)
    if not r > 0:
        return None
    return (-z / r, y / r, radius), whirl * rdot - stabilization * v_rel, v_rel


def check_stabilization(value, name: str = "constraint_stabilization") -> float:
    """A Baumgarte rate: finite and >= 0 (1/s)."""
    from downhole_dynamics.validation import check_nonnegative
    return float(check_nonnegative(name, value, "1/s"))
