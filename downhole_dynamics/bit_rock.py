"""Bit-rock interaction laws shared by the bit systems (thesis §6.2, digest §2.2).

Three pieces, all plain numpy (no Drake), so the systems, the references in
``reference`` and the benchmarks read the same formulas:

* :class:`StribeckFriction`: the thesis's bit-rock friction coefficient
  (eq. 53; eq. 98 with alpha = 2, beta = 1, gamma = 1, nu = 0.01).
* :class:`PdcBitParams` with the Detournay/Richard cutting and wear-flat
  laws (eqs. 40-46) and :class:`BottomHoleProfile`, the memory of the rock
  surface over the bit angle that gives the depth of cut (eqs. 37-39).
* :class:`StribeckBitParams` with the sinusoidal-formation laws
  (eqs. 47-52, 93-100).

Zero and reverse rotation
-------------------------
The thesis writes ``sqrt(phidot)`` and ``1/phidot`` (eqs. 50-51, 99-100) and
a friction law whose ``tanh(phidot)`` term is a smoothed sign with a 1 rad/s
width (eq. 98). Here:

* The direction of rotation is a *mode* (+1 forward slip, 0 stuck, -1
  backward slip) owned by the torsional stick logic
  (:mod:`systems.torsional_stick`); the laws take the speed magnitude
  ``s * phidot`` in a slip mode and never call ``sign``.
* Friction: ``regularization = "sign"`` (default) replaces the smoothed sign
  by the exact one: the coefficient at 0+ is ``mu0`` and the bit can stick
  with a static coefficient ``mu0``. ``"tanh"`` (thesis code) and ``"atan"``
  (thesis eq. 53 as printed) keep the thesis curves; they vanish at zero
  speed, so the static friction limit is 0 and only the cutting face can
  hold a bit at rest.
* Stribeck bit ROP: ``ROP = max(0, C1 W0 sqrt(v) + C2)`` for forward slip,
  0 otherwise, with ``C2 < 0`` required, so ROP vanishes below the threshold
  speed ``(C2 / (C1 W0))**2 > 0`` and ``d_c = 2 pi ROP / v`` is finite and
  continuous (0 at the threshold). A bit that does not turn forward does not
  cut, which is what a positive ROP at zero speed would contradict.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from downhole_dynamics.profile_kernel import cut_nodes
from downhole_dynamics.validation import (ParameterError, check_choice, check_finite, check_integer,
                                          check_nonnegative, check_positive, check_range)

__all__ = ["StribeckFriction", "PdcBitParams", "StribeckBitParams", "BottomHoleProfile",
           "REGULARIZATIONS"]

REGULARIZATIONS = ("sign", "tanh", "atan")


@dataclasses.dataclass(frozen=True)
class StribeckFriction:
    """Bit-rock friction coefficient mu(v) for a speed magnitude v = |phidot| >= 0 (eq. 53).

    ``mu(v) = mu0 * (R(v) + alpha v / (1 + beta (v^2)^gamma) + nu v)`` with
    ``R = 1`` (``regularization = "sign"``), ``tanh`` or ``atan``. Thesis
    eq. 98: alpha = 2, beta = 1, gamma = 1, nu = 0.01; the code uses tanh.
    """

    mu0: float = 0.2
    alpha: float = 2.0
    beta: float = 1.0
    gamma: float = 1.0
    nu: float = 0.01
    regularization: str = "sign"

    def __post_init__(self):
        check_nonnegative("friction.mu0", self.mu0)
        check_nonnegative("friction.alpha", self.alpha)
        check_nonnegative("friction.beta", self.beta)
        check_positive("friction.gamma", self.gamma)
        check_nonnegative("friction.nu", self.nu)
        check_choice("friction.regularization", self.regularization, REGULARIZATIONS)

    def coefficient(self, speed):
        """mu at speed magnitude ``speed`` (rad/s); also accepts small negative values
        (a slip mode a hair past its zero before the event is isolated): the law
        is extended smoothly there."""
        v = speed
        scalar = isinstance(v, float)       # Python floats: math is ~10x cheaper than numpy ufuncs
        if self.regularization == "sign":
            base = 1.0
        elif self.regularization == "tanh":
            base = math.tanh(v) if scalar else np.tanh(v)
        else:
            base = math.atan(v) if scalar else np.arctan(v)
        # (v^2)^gamma, not v^(2 gamma): defined for v slightly below 0 with any gamma
        hump = self.alpha * v / (1.0 + self.beta * (v * v) ** self.gamma)
        return self.mu0 * (base + hump + self.nu * v)

    @property
    def static_coefficient(self) -> float:
        """Friction coefficient available to hold a bit at rest (mu at 0+)."""
        return self.mu0 if self.regularization == "sign" else 0.0


@dataclasses.dataclass(frozen=True)
class PdcBitParams:
    """Detournay/Richard PDC bit (eqs. 37-46; Richard, Germay and Detournay 2007).

    Thesis values (FEM_Drillstring.m blocks A and E): n = 8, a = 4.25 in,
    xi = 0.7, gamma = 1.2, epsilon = 1.197e8 Pa, sigma = 8.397e7 Pa,
    l = 5e-3 m (OCR prints it as ``1``), friction mu0 = 0.2 with eq. 98.
    """

    blades: int = 8
    radius: float = 4.25 * 0.0254              # a, m
    cutting_inclination: float = 0.7           # xi, -
    wear_flat_factor: float = 1.2              # gamma (orientation of the wear flats), -
    intrinsic_specific_energy: float = 1.197e8  # epsilon, Pa
    contact_stress: float = 8.397e7            # sigma, Pa
    wear_flat_length: float = 5e-3             # l = n l_n, m
    friction: StribeckFriction = StribeckFriction(mu0=0.2)
    tilt: float = 0.0                          # bit tilt (bent angle psi), rad
    profile_nodes: int = 512                   # grid points of the bottom-hole profile per blade pitch

    def __post_init__(self):
        check_integer("pdc.blades", self.blades, low=1)
        check_positive("pdc.radius", self.radius, "m")
        check_range("pdc.cutting_inclination", self.cutting_inclination, 0.0, 1.0, "(xi)",
                    low_inclusive=False)
        check_positive("pdc.wear_flat_factor", self.wear_flat_factor, "(gamma)")
        check_nonnegative("pdc.intrinsic_specific_energy", self.intrinsic_specific_energy, "Pa")
        check_nonnegative("pdc.contact_stress", self.contact_stress, "Pa")
        check_nonnegative("pdc.wear_flat_length", self.wear_flat_length, "m")
        check_range("pdc.tilt", self.tilt, -math.pi / 2, math.pi / 2, "rad",
                    low_inclusive=False, high_inclusive=False)
        check_integer("pdc.profile_nodes", self.profile_nodes, low=8)
        if not isinstance(self.friction, StribeckFriction):
            raise ParameterError(f"pdc.friction = {self.friction!r}: must be a StribeckFriction")

    @property
    def pitch(self) -> float:
        """Angle between blades, 2 pi / n (rad)."""
        return 2.0 * math.pi / self.blades

    @property
    def wear_flat_force(self) -> float:
        """W_f = a l sigma (eq. 44), N."""
        return self.radius * self.wear_flat_length * self.contact_stress

    @property
    def wear_flat_torque_per_mu(self) -> float:
        """T_f / mu = a^2/2 gamma l sigma (eq. 45), N m."""
        return 0.5 * self.radius ** 2 * self.wear_flat_factor * self.wear_flat_length * self.contact_stress

    @property
    def cutting_force_per_depth(self) -> float:
        """W_c / d = a xi epsilon (eq. 42), N/m."""
        return self.radius * self.cutting_inclination * self.intrinsic_specific_energy

    @property
    def cutting_torque_per_depth(self) -> float:
        """T_c / d = a^2/2 epsilon (eq. 43), N."""
        return 0.5 * self.radius ** 2 * self.intrinsic_specific_energy

    def steady_depth_of_cut(self, applied_load: float, speed: float, axial_damping: float = 0.0) -> float:
        """Depth of cut d (all blades, m) of steady drilling at ``speed`` rad/s under ``applied_load`` N.

        Axial balance ``W0 - c v = W_c + W_f`` with ``v = d speed / (2 pi)``
        (ROP of a bit that advances d per revolution).
        """
        return (applied_load - self.wear_flat_force) / (
            self.cutting_force_per_depth + axial_damping * speed / (2.0 * math.pi))

    def steady_state(self, applied_load: float, speed: float, axial_damping: float = 0.0) -> dict:
        """Closed-form steady drilling: depth of cut, ROP, WOB, TOB (and their parts)."""
        d = self.steady_depth_of_cut(applied_load, speed, axial_damping)
        if d <= 0:
            raise ParameterError(f"applied load = {applied_load:.6g} N: must exceed the wear-flat force "
                                 f"W_f = a l sigma = {self.wear_flat_force:.6g} N for steady drilling")
        mu = float(self.friction.coefficient(speed))
        w_c, t_c = self.cutting_force_per_depth * d, self.cutting_torque_per_depth * d
        w_f, t_f = self.wear_flat_force, self.wear_flat_torque_per_mu * mu
        return {"depth_of_cut": d, "rop": d * speed / (2 * math.pi), "wob": w_c + w_f, "tob": t_c + t_f,
                "wob_cutting": w_c, "wob_friction": w_f, "tob_cutting": t_c, "tob_friction": t_f, "mu": mu}


@dataclasses.dataclass(frozen=True)
class StribeckBitParams:
    """Bit on a sinusoidal formation with the Stribeck friction (eqs. 47-53, 93-100).

    Thesis values (Lumped_Drillstring.m blocks C, D, J; Table 3): K_c = 6.7e6
    N/m, S0 = 1 mm, one lobe per revolution (b = 1), a = 3.5 in, mu0 = 0.3,
    C1 = 1.35e-8, C2 = -1.9e-4 m/s, W0 = 50 kN, bit tilt alpha = 0.
    """

    formation_stiffness: float = 6.7e6    # K_c, N/m
    surface_amplitude: float = 1e-3       # S0, m
    lobes: int = 1                        # b: formation lobes per revolution
    radius: float = 3.5 * 0.0254          # a, m
    rop_gain: float = 1.35e-8             # C1, m/s per N per sqrt(rad/s)
    rop_offset: float = -1.9e-4           # C2, m/s (< 0: ROP vanishes below a threshold speed)
    applied_load: float = 50e3            # W0 in the ROP law (eq. 51), N
    tilt: float = 0.0                     # bit tilt alpha, rad
    friction: StribeckFriction = StribeckFriction(mu0=0.3)

    def __post_init__(self):
        check_positive("stribeck.formation_stiffness", self.formation_stiffness, "N/m")
        check_nonnegative("stribeck.surface_amplitude", self.surface_amplitude, "m")
        check_integer("stribeck.lobes", self.lobes, low=0)
        check_positive("stribeck.radius", self.radius, "m")
        check_nonnegative("stribeck.rop_gain", self.rop_gain, "m/s/(N sqrt(rad/s))")
        check_finite("stribeck.rop_offset", self.rop_offset, "m/s")
        if not self.rop_offset < 0:
            raise ParameterError(f"stribeck.rop_offset = {self.rop_offset:.6g} m/s: must be < 0 (a bit "
                                 f"that does not turn cannot penetrate; C2 < 0 puts ROP = 0 below a "
                                 f"threshold speed)")
        check_nonnegative("stribeck.applied_load", self.applied_load, "N")
        check_range("stribeck.tilt", self.tilt, -math.pi / 2, math.pi / 2, "rad",
                    low_inclusive=False, high_inclusive=False)
        if not isinstance(self.friction, StribeckFriction):
            raise ParameterError(f"stribeck.friction = {self.friction!r}: must be a StribeckFriction")

    def surface(self, angle):
        """Formation surface S = S0 sin(b phi) (eq. 49), m (down-hole positive)."""
        return self.surface_amplitude * np.sin(self.lobes * angle)

    @property
    def threshold_speed(self) -> float:
        """Speed below which the ROP law gives no penetration, (C2 / (C1 W0))^2, rad/s."""
        gain = self.rop_gain * self.applied_load
        return math.inf if gain == 0 else (self.rop_offset / gain) ** 2

    def rop(self, forward_speed):
        """ROP (m/s) for a forward speed magnitude (eq. 51, clipped at 0)."""
        v = np.maximum(forward_speed, 0.0)
        return np.maximum(self.rop_gain * self.applied_load * np.sqrt(v) + self.rop_offset, 0.0)

    def depth_of_cut(self, forward_speed):
        """d_c = 2 pi ROP / v (eq. 50): 0 wherever ROP = 0, so never divides by zero."""
        rate = self.rop(forward_speed)
        v = np.maximum(forward_speed, self.threshold_speed if math.isfinite(self.threshold_speed) else 1.0)
        return np.where(rate > 0.0, 2.0 * math.pi * rate / v, 0.0)


# BottomHoleProfile.record: a step crossing fewer nodes goes node by node in Python floats (about
# 1.5 us a node against numpy's fixed ~100 us on these few-element arrays)
_SCALAR_NODES = 64


class BottomHoleProfile:
    """Rock surface under the blades over one blade pitch: the PDC bit's delay memory.

    By symmetry all n blades sit at the same *reduced* angle
    ``psi = phi mod (2 pi / n)`` and see the same rock; the rock at ``psi``
    just ahead of a blade was last cut by the blade in front, one pitch
    earlier in bit angle. So the state-dependent delay of eqs. 37-38,
    ``d = n (x(t) - x(t - t_n))`` with ``phi(t) - phi(t - t_n) = 2 pi / n``,
    is ``d = n (x - P(psi))`` with ``P`` the surface the previous pass left.
    Keeping the surface (instead of a time history) handles stops and
    backward rotation without a search: nothing is written while the bit
    stands still, and a blade that turns back meets the rock it cut itself,
    so it never re-cuts rock already removed. Every write keeps the deepest
    position reached at each angle (max), so rock removed stays removed (the
    multiple-regeneration effect after a bounce).

    Storage (one flat float vector, the system's discrete state)::

        [0:N]   surface at grid nodes k h, h = pitch / N (node k stored at k mod N)
        N+0..4  the last record: angle (unwrapped, rad), position (m), speed (rad/s),
                axial velocity (m/s), time (s)
        N+5     the last node crossed (unwrapped index k)
        N+6     that node's surface before the crossing wrote it
        N+7     the direction of that crossing (+1 forward, -1 backward)

    Reading at the blade interpolates the two nodes around it. The node on
    the trailing side was usually just crossed and overwritten by the
    blade's own pass; for the leading side the value from before that
    crossing is used, which keeps the step the blade leaves in the rock
    exact inside a grid cell. Only within the grid cell where the bit turned
    round is the surface interpolated between two passes (resolution
    ``h = 2 pi / (n N)``).

    Writes happen once per accepted integrator step (the PdcBit's per-step
    update) from the last record to the current state. Within the step the
    angle and the position are cubic Hermite polynomials in time through both
    ends' values and rates (error O(h^4) in the step h; linear if the Hermite
    angle would not be monotone, so a step must end where the bit turns round,
    which the stick logic's zero-speed event does). Rule: a step must not
    sweep more than one blade pitch, or a blade would meet rock that the
    blade ahead cut during the same step, which no stored surface holds yet;
    :meth:`record` refuses such a step.
    """

    EXTRA = 8
    _ANGLE, _POSITION, _SPEED, _VELOCITY, _TIME, _CROSSED, _CROSSED_OLD, _CROSSED_DIRECTION = range(8)

    def __init__(self, blades: int, nodes: int):
        self.blades = int(blades)
        self.nodes = int(nodes)
        self.pitch = 2.0 * math.pi / self.blades
        self.spacing = self.pitch / self.nodes
        self.size = self.nodes + self.EXTRA

    # ------------------------------------------------------------------ set up
    def flat(self, angle: float, bottom: float) -> np.ndarray:
        """A flat bottom at ``bottom`` (m) with the bit at ``angle``."""
        data = np.empty(self.size)
        data[:self.nodes] = bottom
        data[self.nodes:] = (angle, bottom, 0.0, 0.0, 0.0, math.floor(angle / self.spacing), bottom, 1.0)
        return data

    def steady(self, angle: float, position: float, depth_of_cut: float) -> np.ndarray:
        """The helical bottom of steady drilling: depth of cut ``d`` (all blades), bit at
        (``angle``, ``position``). The rock ahead rises linearly from ``position - d/n``
        just ahead of the blade to ``position`` one pitch ahead (the blade's own cut)."""
        per_blade = depth_of_cut / self.blades
        node_angle = np.arange(self.nodes) * self.spacing
        ahead = np.mod(node_angle - angle, self.pitch)   # how far each node lies ahead of the blade
        data = np.empty(self.size)
        data[:self.nodes] = position - per_blade + ahead / self.pitch * per_blade
        behind_node = math.floor(angle / self.spacing)
        lag = angle - behind_node * self.spacing          # the blade is this far past its node
        # the node behind the blade holds this blade's own cut; before, the previous pass
        data[behind_node % self.nodes] = position - lag / self.pitch * per_blade
        data[self.nodes:] = (angle, position, 0.0, 0.0, 0.0, behind_node,
                             position - per_blade - lag / self.pitch * per_blade, 1.0)
        return data

    # ------------------------------------------------------------------ read
    def surface(self, data, angle: float, side: str = "ahead") -> float:
        """Rock surface (m) the blade at ``angle`` (unwrapped) faces when it moves forward
        (``side = "ahead"``, also for a bit at rest) or backward (``"behind"``)."""
        n, h = self.nodes, self.spacing
        u = angle / h
        forward = side == "ahead"
        cell = math.floor(u) if forward else math.ceil(u) - 1
        trailing = cell if forward else cell + 1
        item = data.item if isinstance(data, np.ndarray) else data.__getitem__   # item(): a Python float
        left, right = item(cell % n), item((cell + 1) % n)
        if item(n + self._CROSSED) == trailing and item(n + self._CROSSED_DIRECTION) == (1.0 if forward else -1.0):
            if forward:
                left = item(n + self._CROSSED_OLD)
            else:
                right = item(n + self._CROSSED_OLD)
        t = u - cell
        return float(left + t * (right - left))

    def depth_of_cut(self, data, angle: float, position: float, side: str = "ahead") -> float:
        """d = n (x - P) for all blades (m); negative when the bit is off bottom."""
        return self.blades * (position - self.surface(data, angle, side))

    # ------------------------------------------------------------------ write
    def set_record(self, data: np.ndarray, time: float, angle: float, position: float,
                   speed: float, velocity: float) -> np.ndarray:
        """Move the last record to the given bit state without cutting anything."""
        out = np.array(data, dtype=float, copy=True)
        out[self.nodes:self.nodes + 5] = (angle, position, speed, velocity, time)
        return out

    def record(self, data: np.ndarray, time: float, angle: float, position: float,
               speed: float = 0.0, velocity: float = 0.0) -> np.ndarray:
        """Return the profile after the blades moved from the last record to the bit state
        (``angle``, ``position``, ``speed``, ``velocity``) at ``time``. Raises ValueError
        if that sweeps more than a pitch."""
        n, h = self.nodes, self.spacing
        out = np.array(data, dtype=float, copy=True)
        angle0, position0, speed0, velocity0, time0 = out[n:n + 5].tolist()
        sweep = angle - angle0
        if abs(sweep) > self.pitch:
            raise ValueError(f"the bit turned {sweep:.6g} rad in one integrator step, more than the blade "
                             f"pitch 2 pi / n = {self.pitch:.6g} rad; bound max_step_size by pitch / "
                             f"(largest bit speed)")
        if sweep > 0.0:      # nodes with angle0 < k h <= angle
            first, last, direction = math.floor(angle0 / h) + 1, math.floor(angle / h), 1.0
        elif sweep < 0.0:    # nodes with angle <= k h < angle0
            first, last, direction = math.ceil(angle / h), math.ceil(angle0 / h) - 1, -1.0
        else:
            first, last, direction = 1, 0, 0.0
        if last >= first:
            nearest = last if direction > 0 else first       # the node next to the blade now
            start, end = (angle0, position0, speed0, velocity0), (angle, position, speed, velocity)
            if last - first < _SCALAR_NODES:
                # the nodes one by one in Python floats (a fraction of numpy's per-call overhead
                # for the few nodes a step crosses): the operations of _positions_at, the same numbers
                crossed_old = float(out[nearest % n])
                cut_nodes(out, n, first, last, h, *start, *end, time - time0)
                out[n + self._CROSSED:n + self.EXTRA] = (nearest, crossed_old, direction)
            else:
                k = np.arange(first, last + 1)
                x_pass = self._positions_at(k * h, start, end, time - time0)
                out[n + self._CROSSED:n + self.EXTRA] = (nearest, out[nearest % n], direction)
                index = k % n
                out[index] = np.maximum(out[index], x_pass)
        out[n:n + 5] = (angle, position, speed, velocity, time)
        return out

    @staticmethod
    def _positions_at(angles, start, end, duration):
        """Bit position where the blade passed ``angles`` between two step ends.

        Angle and position are cubic Hermite in time s = (t - t0) / duration; the
        time of each angle comes from Newton on the Hermite angle. Linear in angle
        when the Hermite angle is not monotone (Fritsch-Carlson test) or the
        step has no duration."""
        phi0, x0, w0, v0 = start
        phi1, x1, w1, v1 = end
        sweep = phi1 - phi0
        s = (angles - phi0) / sweep
        linear = x0 + s * (x1 - x0)
        if not duration > 0.0:
            return linear
        m0, m1 = w0 * duration / sweep, w1 * duration / sweep   # end slopes, in units of the mean
        if m0 < 0.0 or m1 < 0.0 or m0 * m0 + m1 * m1 > 9.0:
            return linear
        # Hermite angle and position as cubics in s (Horner form); angle = phi0 + sweep * p(s)
        # with p(s) = m0 s + (3 - 2 m0 - m1) s^2 + (m0 + m1 - 2) s^3, p(0) = 0, p(1) = 1
        b1, b2, b3 = m0, 3.0 - 2.0 * m0 - m1, m0 + m1 - 2.0
        target = s
        for _ in range(3):
            value = ((b3 * s + b2) * s + b1) * s - target
            slope = (3.0 * b3 * s + 2.0 * b2) * s + b1
            s = np.clip(s - value / np.where(slope > 0.0, slope, 1.0), 0.0, 1.0)
        dx, g0, g1 = x1 - x0, v0 * duration, v1 * duration
        c2, c3 = 3.0 * dx - 2.0 * g0 - g1, g0 + g1 - 2.0 * dx
        return x0 + ((c3 * s + c2) * s + g0) * s
