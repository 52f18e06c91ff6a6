"""PDC (drag) bit with the state-dependent delay of Richard, Germay and Detournay (2007).

Thesis eqs. 37-46 (digest §2.2.1, §3.6.4). The depth of cut of all blades is
``d = n (x(t) - x(t - t_n))`` with ``phi(t) - phi(t - t_n) = 2 pi / n``; it is
kept exact by a bottom-hole profile over the bit angle
(:class:`downhole_dynamics.bit_rock.BottomHoleProfile`) held in discrete
state and written once per accepted step, never from a derivative.

::

    PdcBit
      inputs:  node_kinematics (y, z, ydot, zdot, phi, phidot, x, xdot) of the bit node,
               spin_mode (+1 forward slip, 0 stuck, -1 backward slip; from TorsionalStick)
      outputs: bit_wrench (fx, fy, fz, mx, my, mz)  rock on bit, node-wrench layout
               torque_capacity (forward, backward)   static torque the rock holds a stuck bit with
               bit_loads (wob, tob, wob_cutting, wob_friction, tob_cutting, tob_friction,
                          depth_of_cut, rop, power)

Laws while on bottom (d > 0; x positive down-hole, WOB pushes the bit up):

* ``W = a xi eps d + a l sigma``, ``T = a^2/2 eps d + a^2/2 gamma l sigma mu(|phidot|)``,
  the torque opposing the slip direction given by ``spin_mode``.
* Stuck: the bit applies no kinetic torque; the host holds it with the
  reaction torque while ``-backward <= lambda <= forward``, where
  ``forward = T_c(d) + T_f(mu_static)`` (cutting face and wear flats) and
  ``backward = T_c(d_behind) + T_f(mu_static)``.
* Backward slip: the blades face the rock their own previous pass left
  (``d_behind``, usually ~0), so no rock is cut twice.
* Lateral components from a bit tilt alpha: ``W tan(alpha) (cos phi, sin phi)``
  (eqs. 95-96; the FEM code uses sin(psi), the same at psi = 0, the only value
  the thesis runs).

Modes: ``on_bottom`` / ``off_bottom`` (bit bounce), switched by witness
functions on ``d`` (``LeavesBottomGuard``, ``LandsGuard``). Off bottom every
load is zero (thesis: "bounce" when ``d <= 0``). A per-step check also
switches the mode when ``d`` changed sign by a jump at another system's
event (a witness cannot see a jump).

Step-size rule: one accepted step must not turn the bit by more than a blade
pitch 2 pi / n (see BottomHoleProfile); the system refuses such a step with
a message. Bound ``max_step_size`` by ``pitch / (largest bit speed)``.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus

from downhole_dynamics.bit_rock import BottomHoleProfile, PdcBitParams
from downhole_dynamics.systems._bit_base import OFF_BOTTOM, ON_BOTTOM, PHI, PHIDOT, X, XDOT, BitSystem
from downhole_dynamics.systems.borehole_contact import STEP_HINT_FRACTION

__all__ = ["PdcBit", "PdcLaws", "ProfileStepError", "OFF_BOTTOM", "ON_BOTTOM"]

_DEPTH = 6 + 6    # index of depth_of_cut in the cached results


class ProfileStepError(RuntimeError):
    """An integrator step turned the bit by more than one blade pitch."""


class PdcLaws:
    """The PDC bit-rock laws on plain floats, shared by :class:`PdcBit` and the fused
    2-DOF system (:mod:`downhole_dynamics.systems.fused_axial_torsional`): one kernel,
    two ways to wire it. ``data`` is the bottom-hole profile vector, ``direction`` the
    spin mode (+1 / 0 / -1), ``on_bottom`` the contact mode."""

    def __init__(self, params: PdcBitParams):
        self.params = params
        self.profile = BottomHoleProfile(params.blades, params.profile_nodes)
        self.cut_force = params.cutting_force_per_depth
        self.cut_torque = params.cutting_torque_per_depth
        self.flat_force = params.wear_flat_force
        self.flat_torque = params.wear_flat_torque_per_mu
        self.static_friction = params.wear_flat_torque_per_mu * params.friction.static_coefficient
        self.tan_tilt = math.tan(params.tilt)
        self.friction = params.friction.coefficient

    def depth(self, data, phi: float, x: float, direction: int) -> float:
        """Depth of cut d (m, all blades) on the side the bit moves to; < 0 off bottom."""
        return self.profile.depth_of_cut(data, phi, x, "behind" if direction < 0 else "ahead")

    def wob_tob(self, d: float, direction: int, speed: float) -> tuple:
        """(wob, tob, w_c, w_f, t_c, t_f) on bottom; the stuck bit applies no kinetic torque."""
        w_c, t_c, w_f = self.cut_force * d, self.cut_torque * d, self.flat_force
        if direction == 0:
            t_c = t_f = 0.0          # stuck: the host applies the reaction torque
        else:
            t_c = direction * t_c
            t_f = direction * self.flat_torque * self.friction(direction * speed)
        return w_c + w_f, t_c + t_f, w_c, w_f, t_c, t_f

    def results(self, on_bottom: bool, d: float, direction: int, phi: float, speed: float,
                xdot: float) -> np.ndarray:
        """``[wrench(6), PdcBit.LOAD_FIELDS...]``."""
        if not on_bottom:
            out = np.zeros(6 + len(PdcBit.LOAD_FIELDS))
            out[_DEPTH] = d
            return out
        wob, tob, w_c, w_f, t_c, t_f = self.wob_tob(d, direction, speed)
        lateral = wob * self.tan_tilt
        rop = d * speed / (2.0 * math.pi) if direction > 0 else 0.0
        # one array from one list (wrench_from's layout): cheaper than filling slices of zeros
        return np.array([-wob, -lateral * math.cos(phi), -lateral * math.sin(phi), -tob, 0.0, 0.0,
                         wob, tob, w_c, w_f, t_c, t_f, d, rop, wob * xdot + tob * speed])

    def capacity(self, on_bottom: bool, data, phi: float, x: float) -> tuple[float, float]:
        """Static torque the rock holds a stuck bit with: forward T_c(d ahead) + T_f(mu_s),
        backward T_c(d behind) + T_f(mu_s); zero off bottom."""
        if not on_bottom:
            return 0.0, 0.0
        ahead = self.profile.depth_of_cut(data, phi, x, "ahead")
        behind = self.profile.depth_of_cut(data, phi, x, "behind")
        return (self.cut_torque * max(ahead, 0.0) + self.static_friction,
                self.cut_torque * max(behind, 0.0) + self.static_friction)

    def step_hint(self, on_bottom: bool, data, depth: float, direction: int, phi: float, phidot: float,
                  xdot: float) -> float | None:
        """STEP_HINT_FRACTION of the linearly predicted time to the bit leaving or landing on
        the bottom: ``d / (-d')`` with ``d' = n (xdot - S' phidot)``, S' the slope of the rock
        surface the blade faces (see :meth:`PdcBit.max_step_hint`)."""
        side = "behind" if direction < 0 else "ahead"
        h = self.profile.spacing
        # the surface is linear inside a grid cell: its slope from the cell's two ends
        cell = math.floor(phi / h) if side == "ahead" else math.ceil(phi / h) - 1
        left = self.profile.surface(data, cell * h + 0.25 * h, side)
        right = self.profile.surface(data, cell * h + 0.75 * h, side)
        slope = (right - left) / (0.5 * h)
        rate = self.profile.blades * (xdot - slope * phidot)
        closing = -rate if on_bottom else rate
        distance = depth if on_bottom else -depth
        if closing <= 0.0 or distance <= 0.0:
            return None
        return STEP_HINT_FRACTION * distance / closing


class PdcBit(BitSystem):
    LOAD_FIELDS = ("wob", "tob", "wob_cutting", "wob_friction", "tob_cutting", "tob_friction",
                   "depth_of_cut", "rop", "power")

    def __init__(self, params: PdcBitParams = PdcBitParams(), label: str = "bit"):
        if not isinstance(params, PdcBitParams):
            raise TypeError("params must be a PdcBitParams")
        super().__init__(label)
        self.params = params
        self.laws = PdcLaws(params)
        self.profile = self.laws.profile
        self.profile_index = self.DeclareDiscreteState(BasicVector(self.profile.flat(0.0, 0.0)))
        self.DeclarePerStepUnrestrictedUpdateEvent(self._record_step)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._start_record)

    # ----------------------------------------------------------- set up / state
    def set_steady_drilling(self, context, angle: float, position: float, depth_of_cut: float) -> None:
        """Bottom of steady drilling with depth of cut ``depth_of_cut`` (m, all blades)
        for the bit at (``angle``, ``position``) (the helix the blades leave)."""
        context.SetDiscreteState(self.profile_index, self.profile.steady(angle, position, depth_of_cut))

    def set_flat_bottom(self, context, angle: float, bottom: float) -> None:
        """A flat, uncut bottom at axial position ``bottom`` (m); the bit at ``angle``."""
        context.SetDiscreteState(self.profile_index, self.profile.flat(angle, bottom))

    def profile_data(self, context) -> np.ndarray:
        return context.get_discrete_state(self.profile_index).value()

    # ------------------------------------------------------------------- laws
    def penetration(self, context) -> float:
        """Depth of cut d (m, all blades) on the side the bit moves to; < 0 off bottom."""
        return float(self.results(context)[_DEPTH])

    def evaluate(self, context) -> np.ndarray:
        kin, direction = self.inputs(context)
        d = self.laws.depth(self.profile_data(context), kin[PHI], kin[X], direction)
        return self.laws.results(self.contact_mode(context) == ON_BOTTOM, d, direction, kin[PHI], kin[PHIDOT],
                                 kin[XDOT])

    def capacity(self, context) -> tuple[float, float]:
        """Static torque the rock holds a stuck bit with (:meth:`PdcLaws.capacity`)."""
        if self.contact_mode(context) == OFF_BOTTOM:
            return 0.0, 0.0
        kin, _ = self.inputs(context)
        return self.laws.capacity(True, self.profile_data(context), kin[PHI], kin[X])

    # ------------------------------------------------------------ step hint
    def max_step_hint(self, context) -> float | None:
        """STEP_HINT_FRACTION of the linearly predicted time to the bit leaving or landing on
        the bottom (simulate() protocol): ``d / (-d')`` with ``d' = n (xdot - S' phidot)``, S'
        the slope of the rock surface the blade faces. Approaching the crossing with shrinking
        steps makes its isolation cheap (see diagrams.simulate)."""
        kin, direction = self.inputs(context)
        return self.laws.step_hint(self.contact_mode(context) == ON_BOTTOM, self.profile_data(context),
                                   self.penetration(context), direction, kin[PHI], kin[PHIDOT], kin[XDOT])

    # ------------------------------------------------------------ events
    def _start_record(self, context, state):
        # start the record at the actual bit state (the profile may have been set for
        # the bottom only); nothing is cut by this
        kin, _ = self.inputs(context)
        data = self.profile.set_record(self.profile_data(context), context.get_time(), kin[PHI], kin[X],
                                       kin[PHIDOT], kin[XDOT])
        state.get_mutable_discrete_state().get_mutable_vector(self.profile_index).set_value(data)
        return EventStatus.Succeeded()

    def _record_step(self, context, state):
        kin, _ = self.inputs(context)
        try:
            data = self.profile.record(self.profile_data(context), context.get_time(), kin[PHI], kin[X],
                                       kin[PHIDOT], kin[XDOT])
        except ValueError as error:
            raise ProfileStepError(f"{self.get_name()!r} at t = {context.get_time():.9g} s: {error}") from None
        state.get_mutable_discrete_state().get_mutable_vector(self.profile_index).set_value(data)
        mode = self.consistent_contact(context)
        if mode != self.contact_mode(context):
            state.get_mutable_abstract_state(self.contact_index).set_value(mode)
        return EventStatus.Succeeded()
