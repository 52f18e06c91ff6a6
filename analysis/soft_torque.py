"""Soft-torque design of the top drive's PI speed loop for a lumped string.

The controller itself is :class:`downhole_dynamics.systems.top_drive.TopDrive`
(``controller = "soft_torque"`` or ``"pi"``); this module chooses its gains:
:func:`soft_torque_tuning` gives the impedance kp and the frequency omega_s
that cancels the table inertia, :func:`torsional_damping_ratio` the damping
ratio of the linear closed loop (PI table + pipe spring + string inertia)
the tuning maximizes.

    from downhole_dynamics.analysis.soft_torque import soft_torque_tuning
    tuning = soft_torque_tuning(pipe_stiffness=600.0, string_inertia=107.0, table_inertia=930.0)
    top_drive = dataclasses.replace(top_drive, controller="soft_torque", **tuning)
"""

from __future__ import annotations

import math

import numpy as np

from downhole_dynamics.validation import check_nonnegative, check_positive

__all__ = ["soft_torque_tuning", "torsional_damping_ratio"]


def _closed_loop(pipe_stiffness, string_inertia, table_inertia, string_damping, kp, ki):
    """Linear PI-table + pipe spring + string inertia; state (phi_t, w_t, e, phi, phidot)."""
    k, J, J_t = pipe_stiffness, string_inertia, table_inertia
    return np.array([[0, 1, 0, 0, 0], [-k / J_t, -kp / J_t, ki / J_t, k / J_t, 0], [0, -1, 0, 0, 0],
                     [0, 0, 0, 0, 1], [k / J, 0, 0, -k / J, -string_damping / J]])


def torsional_damping_ratio(pipe_stiffness, string_inertia, table_inertia, kp, ki, string_damping=0.0):
    """Smallest damping ratio of the oscillating modes of the PI-controlled lumped string."""
    eigenvalues = np.linalg.eigvals(_closed_loop(pipe_stiffness, string_inertia, table_inertia,
                                                 string_damping, kp, ki))
    moving = eigenvalues[np.abs(eigenvalues) > 1e-9 * math.sqrt(pipe_stiffness / string_inertia)]
    return float(np.min(-moving.real / np.abs(moving)))


def soft_torque_tuning(pipe_stiffness: float, string_inertia: float, table_inertia: float,
                       string_damping: float = 0.0) -> dict:
    """Soft-torque settings for a lumped string (spring k, inertia J) on a table of inertia J_t.

    The I gain follows the soft-torque rule: ``ki = J_t omega_s^2`` with the
    string's torsional frequency ``omega_s = sqrt(k / J)``, so the table's
    inertia cancels there and the drive acts as a damper of rate kp. On a
    continuous pipe kp is the pipe's characteristic impedance; on a lumped
    string the table's impedance ``J_t s + kp + ki / s`` is only real on the
    imaginary axis, so kp is chosen to maximize the damping ratio of the
    closed loop (a 1-D search of its eigenvalues; the optimum lies a few
    times above ``sqrt(k J)`` for a heavy table)."""
    check_positive("pipe_stiffness", pipe_stiffness, "N m/rad")
    check_positive("string_inertia", string_inertia, "kg m^2")
    check_positive("table_inertia", table_inertia, "kg m^2")
    check_nonnegative("string_damping", string_damping, "N m s/rad")
    frequency = math.sqrt(pipe_stiffness / string_inertia)
    ki = table_inertia * frequency ** 2
    impedance = math.sqrt(pipe_stiffness * string_inertia)
    candidates = impedance * np.geomspace(0.1, 100.0, 121)
    ratios = [torsional_damping_ratio(pipe_stiffness, string_inertia, table_inertia, kp, ki, string_damping)
              for kp in candidates]
    best = int(np.argmax(ratios))
    low, high = candidates[max(best - 1, 0)], candidates[min(best + 1, len(candidates) - 1)]
    for _ in range(40):      # golden-section refinement between the neighbours of the best
        a, b = high - 0.618 * (high - low), low + 0.618 * (high - low)
        if (torsional_damping_ratio(pipe_stiffness, string_inertia, table_inertia, a, ki, string_damping) >
                torsional_damping_ratio(pipe_stiffness, string_inertia, table_inertia, b, ki, string_damping)):
            high = b
        else:
            low = a
    return {"soft_torque_impedance": 0.5 * (low + high), "soft_torque_frequency": frequency}
