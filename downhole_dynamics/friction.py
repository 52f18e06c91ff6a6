"""Friction laws shared by every contact: Coulomb, Stribeck and the thesis's regularized law.

One parameter set, :class:`FrictionLaw`, read three ways:

``sliding_coefficient(slip_speed)``
    The coefficient while a contact *slides*, as a function of the slip
    speed (a magnitude, >= 0). Stribeck decay of the thesis (eq. 17, the
    bracket)::

        mu(v) = mu_k + (mu_s - mu_k) / (1 + delta * v)

    ``mu(0) = mu_s``, so the force is continuous when rolling breaks into
    sliding. ``mu_s = mu_k`` (or ``delta = 0``) is plain Coulomb friction.
    The direction of the force is *not* in this function: a contact with
    exact modes takes it from its mode, so no ``sign(v)`` of a slip speed
    whose zero is an event appears in any derivative.

``static_limit`` (``mu_s``)
    The largest coefficient a rolling (sticking) contact can use:
    rolling holds while ``|F_t| <= mu_s * F_N``.

``regularized_coefficient(v_rel)``
    The thesis's smooth law, eq. 17, *signed*: the friction force is
    ``F_t = regularized_coefficient(v_rel) * F_N`` (eq. 17 already carries
    the sign; eq. 18's extra ``-sign`` would count it twice)::

        mu(v) = -(2/pi) atan(eps * v) [(mu_s - mu_k) / (1 + delta |v|) + mu_k]

    It has no modes and no events; it trades them for a stiff slope
    ``~ (2/pi) eps mu F_N`` near v = 0 and a creep velocity instead of
    rolling.

Constants: the thesis uses eps = 1e4 s/m and delta = 1e3 s/m in the
rotor-stator code (commented Stribeck law of Lumped_RotorStator.m) and
delta = 1e2 s/m in the FEM code. The defaults are the rotor-stator values.

All functions accept floats or numpy arrays.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from downhole_dynamics.validation import ParameterError, check_nonnegative, check_positive, check_range

__all__ = ["FrictionLaw", "stribeck_coefficient", "regularized_magnitude", "THESIS_STEEPNESS",
           "THESIS_STRIBECK_DECAY", "MU_MAX"]

THESIS_STEEPNESS = 1e4        # s/m, eps_f of eq. 17 (rotor-stator listing)
THESIS_STRIBECK_DECAY = 1e3   # s/m, delta_f of eq. 17 (rotor-stator listing)
MU_MAX = 2.0                  # friction coefficients outside 0..2 are input mistakes


def stribeck_coefficient(mu_static, mu_kinetic, stribeck_decay, slip_speed):
    """The sliding coefficient mu_k + (mu_s - mu_k) / (1 + delta v) at slip speed v >= 0.

    :meth:`FrictionLaw.sliding_coefficient` with the coefficients given: a
    system that keeps mu_s, mu_k as Context parameters calls this with the
    values it reads (no law object built per evaluation).
    """
    excess = mu_static - mu_kinetic
    if excess == 0.0:
        return mu_kinetic + 0.0 * slip_speed
    return mu_kinetic + excess / (1.0 + stribeck_decay * slip_speed)


def regularized_magnitude(mu_static, mu_kinetic, stribeck_decay, regularization_steepness, slip_speed):
    """|eq. 17| at slip speed >= 0 with the coefficients given (see :func:`stribeck_coefficient`)."""
    coefficient = stribeck_coefficient(mu_static, mu_kinetic, stribeck_decay, slip_speed)
    if isinstance(slip_speed, float):
        return (2.0 / math.pi) * math.atan(regularization_steepness * slip_speed) * coefficient
    return (2.0 / np.pi) * np.arctan(regularization_steepness * np.asarray(slip_speed, dtype=float)) * coefficient


@dataclasses.dataclass(frozen=True)
class FrictionLaw:
    """Static/kinetic friction with Stribeck decay; see the module docstring.

    Parameters
    ----------
    mu_static, mu_kinetic:
        Coefficients (-), ``0 <= mu_kinetic <= mu_static <= 2``.
    stribeck_decay:
        delta (s/m) >= 0: how fast the coefficient falls from ``mu_static`` to
        ``mu_kinetic`` with slip speed. Irrelevant when the two are equal.
    regularization_steepness:
        eps (s/m) > 0 of the regularized law only.
    """

    mu_static: float
    mu_kinetic: float
    stribeck_decay: float = THESIS_STRIBECK_DECAY
    regularization_steepness: float = THESIS_STEEPNESS

    def __post_init__(self):
        check_range("mu_kinetic", self.mu_kinetic, 0.0, MU_MAX)
        check_range("mu_static", self.mu_static, 0.0, MU_MAX)
        if self.mu_static < self.mu_kinetic:
            raise ParameterError(f"mu_static = {self.mu_static:g}: must be >= mu_kinetic = "
                                 f"{self.mu_kinetic:g} (static friction is never below kinetic)")
        check_nonnegative("stribeck_decay", self.stribeck_decay, "s/m")
        check_positive("regularization_steepness", self.regularization_steepness, "s/m")

    @classmethod
    def coulomb(cls, mu: float, **kwargs) -> "FrictionLaw":
        """Constant coefficient ``mu`` (static = kinetic), as in the thesis runs."""
        return cls(mu_static=mu, mu_kinetic=mu, **kwargs)

    @property
    def static_limit(self) -> float:
        return self.mu_static

    def sliding_coefficient(self, slip_speed):
        """Coefficient while sliding at ``slip_speed`` (>= 0, m/s)."""
        return stribeck_coefficient(self.mu_static, self.mu_kinetic, self.stribeck_decay, slip_speed)

    def regularized_coefficient(self, v_rel):
        """Eq. 17, signed: ``F_t = regularized_coefficient(v_rel) * F_N``."""
        if isinstance(v_rel, float):
            return (-(2.0 / math.pi) * math.atan(self.regularization_steepness * v_rel)
                    * self.sliding_coefficient(abs(v_rel)))
        v_rel = np.asarray(v_rel, dtype=float)
        return (-(2.0 / np.pi) * np.arctan(self.regularization_steepness * v_rel)
                * self.sliding_coefficient(np.abs(v_rel)))

    def regularized_magnitude(self, slip_speed):
        """|eq. 17| at slip speed >= 0: the 2-D regularized law is this along -slip/|slip|."""
        if not isinstance(slip_speed, float):
            slip_speed = np.asarray(slip_speed, dtype=float)
        return regularized_magnitude(self.mu_static, self.mu_kinetic, self.stribeck_decay,
                                     self.regularization_steepness, slip_speed)
