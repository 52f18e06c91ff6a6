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
from pydrake.common.value import Value
from pydrake.systems.framework import (BasicVector, EventStatus, LeafSystem, UnrestrictedUpdateEvent,
                                       WitnessFunctionDirection)

from downhole_dynamics.bit_rock import BottomHoleProfile, PdcBitParameters
from downhole_dynamics.conventions import NODE_KINEMATICS_FIELDS, NODE_WRENCH_FIELDS

__all__ = ["PdcBit", "ProfileStepError", "OFF_BOTTOM", "ON_BOTTOM"]

OFF_BOTTOM, ON_BOTTOM = 0, 1
CONTACT_NAMES = {OFF_BOTTOM: "off_bottom", ON_BOTTOM: "on_bottom"}
_PHI, _PHIDOT, _X, _XDOT = (NODE_KINEMATICS_FIELDS.index(f) for f in ("phi", "phidot", "x", "xdot"))


class ProfileStepError(RuntimeError):
    """An integrator step turned the bit by more than one blade pitch."""


class PdcBit(LeafSystem):
    output_fields = {
        "bit_wrench": NODE_WRENCH_FIELDS,
        "torque_capacity": ("forward", "backward"),
        "bit_loads": ("wob", "tob", "wob_cutting", "wob_friction", "tob_cutting", "tob_friction",
                      "depth_of_cut", "rop", "power"),
    }

    def __init__(self, params: PdcBitParameters = PdcBitParameters(), label: str = "bit"):
        super().__init__()
        if not isinstance(params, PdcBitParameters):
            raise TypeError("params must be a PdcBitParameters")
        self.params = params
        self.label = label
        self.profile = BottomHoleProfile(params.blades, params.profile_nodes)
        self._cut_force = params.cutting_force_per_depth
        self._cut_torque = params.cutting_torque_per_depth
        self._flat_force = params.wear_flat_force
        self._flat_torque = params.wear_flat_torque_per_mu
        self._static_mu = params.friction.static_coefficient
        self._tan_tilt = math.tan(params.tilt)

        self.kinematics_port = self.DeclareVectorInputPort("node_kinematics", 8)
        self.spin_mode_port = self.DeclareVectorInputPort("spin_mode", 1)
        self.profile_index = self.DeclareDiscreteState(BasicVector(self.profile.flat(0.0, 0.0)))
        self.contact_index = self.DeclareAbstractState(Value(ON_BOTTOM))
        needs = {self.kinematics_port.ticket(), self.spin_mode_port.ticket(), self.xd_ticket(),
                 self.abstract_state_ticket(self.contact_index)}
        self.DeclareVectorOutputPort("bit_wrench", 6, self._calc_wrench, prerequisites_of_calc=needs)
        self.DeclareVectorOutputPort("torque_capacity", 2, self._calc_capacity, prerequisites_of_calc=needs)
        self.DeclareVectorOutputPort("bit_loads", 9, self._calc_loads, prerequisites_of_calc=needs)

        falls = WitnessFunctionDirection.kPositiveThenNonPositive
        self._leaves_bottom = self.MakeWitnessFunction(
            f"{label}: leaves the bottom (LeavesBottomGuard)", falls, self._depth_of_cut,
            UnrestrictedUpdateEvent(self._on_leaves_bottom))
        self._lands = self.MakeWitnessFunction(
            f"{label}: lands on the bottom (LandsGuard)", falls, lambda c: -self._depth_of_cut(c),
            UnrestrictedUpdateEvent(self._on_lands))
        self.DeclarePerStepUnrestrictedUpdateEvent(self._record_step)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)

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

    def contact_mode(self, context) -> int:
        return context.get_abstract_state(self.contact_index).get_value()

    def get_modes(self, context) -> dict:
        return {self.label: CONTACT_NAMES[self.contact_mode(context)]}

    def DoGetWitnessFunctions(self, context):
        return [self._leaves_bottom] if self.contact_mode(context) == ON_BOTTOM else [self._lands]

    # ------------------------------------------------------------------- laws
    def _inputs(self, context):
        kin = self.kinematics_port.Eval(context)
        direction = int(round(self.spin_mode_port.Eval(context)[0]))
        return kin, direction

    def _depth_of_cut(self, context, side: str | None = None) -> float:
        kin, direction = self._inputs(context)
        if side is None:
            side = "behind" if direction < 0 else "ahead"
        return self.profile.depth_of_cut(self.profile_data(context), kin[_PHI], kin[_X], side)

    def loads(self, context) -> np.ndarray:
        """(wob, tob, wob_cutting, wob_friction, tob_cutting, tob_friction, depth_of_cut, rop, power)."""
        kin, direction = self._inputs(context)
        side = "behind" if direction < 0 else "ahead"
        d = self.profile.depth_of_cut(self.profile_data(context), kin[_PHI], kin[_X], side)
        if self.contact_mode(context) == OFF_BOTTOM:
            return np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, d, 0.0, 0.0])
        speed = kin[_PHIDOT]
        w_c, t_c = self._cut_force * d, self._cut_torque * d
        w_f = self._flat_force
        if direction == 0:
            t_c = t_f = 0.0          # stuck: the host applies the reaction torque
        else:
            t_f = self._flat_torque * self.params.friction.coefficient(direction * speed)
            t_c, t_f = direction * t_c, direction * t_f
        wob, tob = w_c + w_f, t_c + t_f
        rop = d * speed / (2.0 * math.pi) if direction > 0 else 0.0
        power = wob * kin[_XDOT] + tob * speed
        return np.array([wob, tob, w_c, w_f, t_c, t_f, d, rop, power])

    def _calc_loads(self, context, output):
        output.SetFromVector(self.loads(context))

    def _calc_wrench(self, context, output):
        kin, _ = self._inputs(context)
        wob, tob = self.loads(context)[:2]
        lateral = wob * self._tan_tilt
        phi = kin[_PHI]
        output.SetFromVector([-wob, -lateral * math.cos(phi), -lateral * math.sin(phi), -tob, 0.0, 0.0])

    def _calc_capacity(self, context, output):
        if self.contact_mode(context) == OFF_BOTTOM:
            output.SetFromVector([0.0, 0.0])
            return
        kin, _ = self._inputs(context)
        data = self.profile_data(context)
        ahead = self.profile.depth_of_cut(data, kin[_PHI], kin[_X], "ahead")
        behind = self.profile.depth_of_cut(data, kin[_PHI], kin[_X], "behind")
        friction = self._flat_torque * self._static_mu
        output.SetFromVector([self._cut_torque * max(ahead, 0.0) + friction,
                              self._cut_torque * max(behind, 0.0) + friction])

    # ------------------------------------------------------------ events
    def _on_leaves_bottom(self, context, event, state):
        state.get_mutable_abstract_state(self.contact_index).set_value(OFF_BOTTOM)

    def _on_lands(self, context, event, state):
        state.get_mutable_abstract_state(self.contact_index).set_value(ON_BOTTOM)

    def _consistent_contact(self, context, mode: int) -> int:
        d = self._depth_of_cut(context)
        if mode == ON_BOTTOM and d < 0.0:
            return OFF_BOTTOM
        if mode == OFF_BOTTOM and d > 0.0:
            return ON_BOTTOM
        return mode

    def _initialize(self, context, state):
        mode = ON_BOTTOM if self._depth_of_cut(context) > 0.0 else OFF_BOTTOM
        state.get_mutable_abstract_state(self.contact_index).set_value(mode)
        # start the record at the actual bit state (the profile may have been set for
        # the bottom only); nothing is cut by this
        kin, _ = self._inputs(context)
        data = self.profile.set_record(self.profile_data(context), context.get_time(), kin[_PHI], kin[_X],
                                       kin[_PHIDOT], kin[_XDOT])
        state.get_mutable_discrete_state().get_mutable_vector(self.profile_index).set_value(data)
        return EventStatus.Succeeded()

    def _record_step(self, context, state):
        kin, _ = self._inputs(context)
        try:
            data = self.profile.record(self.profile_data(context), context.get_time(), kin[_PHI], kin[_X],
                                       kin[_PHIDOT], kin[_XDOT])
        except ValueError as error:
            raise ProfileStepError(f"{self.get_name()!r} at t = {context.get_time():.9g} s: {error}") from None
        state.get_mutable_discrete_state().get_mutable_vector(self.profile_index).set_value(data)
        mode = self.contact_mode(context)
        new = self._consistent_contact(context, mode)
        if new != mode:
            state.get_mutable_abstract_state(self.contact_index).set_value(new)
        return EventStatus.Succeeded()
