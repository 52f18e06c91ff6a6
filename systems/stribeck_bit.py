"""Bit on a sinusoidal formation with Stribeck bit-rock friction (lumped model, thesis §6.2).

Thesis eqs. 47-53 and 93-100 (digest §2.2.2; Lumped_Drillstring_sub.m block E)::

    StribeckBit
      inputs:  node_kinematics (y, z, ydot, zdot, phi, phidot, x, xdot) of the bit node,
               spin_mode (+1 forward slip, 0 stuck, -1 backward slip; from TorsionalStick)
      outputs: bit_wrench (fx, fy, fz, mx, my, mz)  rock on bit, node-wrench layout
               torque_capacity (forward, backward)   static torque the rock holds a stuck bit with
               bit_loads (wob, tob, rop, depth_of_cut, surface, power)

* WOB = K_c (x - S), S = S0 sin(b phi), on bottom (x > S); 0 off bottom (bit
  bounce). Modes ``on_bottom`` / ``off_bottom`` switch by witness functions
  on ``x - S`` (``LeavesBottomGuard``, ``LandsGuard``); WOB is continuous
  there, the event locates the kink.
* TOB = WOB a (mu(|phidot|) + sqrt(d_c / a)) opposing the slip direction,
  with d_c = 2 pi ROP / |phidot| and ROP = max(0, C1 W0 sqrt(|phidot|) + C2)
  for forward slip only (see :mod:`downhole_dynamics.bit_rock` for why this
  is the model at zero and reverse rotation). Backward slip: TOB = -WOB a mu.
* Stuck: no kinetic torque; capacity WOB a mu_static both ways (d_c = 0 at
  rest): mu0 for the exact-sign friction, 0 for the thesis's smooth laws.
* Lateral WOB from the bit tilt alpha: WOB tan(alpha) (cos phi, sin phi)
  (eqs. 95-96), acting against the bit like the axial WOB.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.systems.framework import BasicVector

from downhole_dynamics.bit_rock import StribeckBitParams
from downhole_dynamics.validation import check_nonnegative
from downhole_dynamics.systems._bit_base import OFF_BOTTOM, PHI, PHIDOT, X, XDOT, BitSystem, wrench_from

__all__ = ["StribeckBit"]


class StribeckBit(BitSystem):
    LOAD_FIELDS = ("wob", "tob", "rop", "depth_of_cut", "surface", "power")

    def __init__(self, params: StribeckBitParams = StribeckBitParams(), label: str = "bit"):
        if not isinstance(params, StribeckBitParams):
            raise TypeError("params must be a StribeckBitParams")
        super().__init__(label)
        self.params = params
        self._tan_tilt = math.tan(params.tilt)
        self._static_mu = params.friction.static_coefficient
        # W0 of the ROP law, in the Context: a sweep over WOB reuses one diagram
        self._load_index = self.DeclareNumericParameter(BasicVector([params.applied_load]))
        self._params_by_load = {params.applied_load: params}

    def set_applied_load(self, context, applied_load: float) -> None:
        """W0 of the ROP law (N) in this Context (``params.applied_load`` by default)."""
        check_nonnegative("stribeck.applied_load", applied_load, "N")
        context.get_mutable_numeric_parameter(self._load_index).SetAtIndex(0, applied_load)

    def _params_in(self, context) -> StribeckBitParams:
        """The Params with this Context's W0 (one copy per W0, made once)."""
        load = context.get_numeric_parameter(self._load_index).GetAtIndex(0)
        params = self._params_by_load.get(load)
        if params is None:
            params = self._params_by_load[load] = dataclasses.replace(self.params, applied_load=load)
        return params

    def penetration(self, context) -> float:
        """x - S(phi): how far the bit is pressed into the formation surface (m)."""
        kin = self.kinematics_port.Eval(context)
        return kin[X] - self.params.surface(kin[PHI])

    def evaluate(self, context) -> np.ndarray:
        p = self._params_in(context)
        kin, direction = self.inputs(context)
        phi, speed = kin[PHI], kin[PHIDOT]
        surface = p.surface(phi)
        out = np.zeros(6 + len(self.LOAD_FIELDS))
        out[6 + 4] = surface
        if self.contact_mode(context) == OFF_BOTTOM:
            return out
        wob = p.formation_stiffness * (kin[X] - surface)
        rop = depth = 0.0
        if direction > 0:
            rop = float(p.rop(speed))
            depth = float(p.depth_of_cut(speed))
            tob = wob * p.radius * (p.friction.coefficient(speed) + math.sqrt(depth / p.radius))
        elif direction < 0:
            tob = -wob * p.radius * p.friction.coefficient(-speed)
        else:
            tob = 0.0                  # stuck: the host applies the reaction torque
        out[0:6] = wrench_from(wob, tob, self._tan_tilt, phi)
        out[6:] = (wob, tob, rop, depth, surface, wob * kin[XDOT] + tob * speed)
        return out

    def capacity(self, context) -> tuple[float, float]:
        """WOB a mu_static both ways (d_c = 0 at rest); zero off bottom."""
        if self.contact_mode(context) == OFF_BOTTOM:
            return 0.0, 0.0
        hold = max(self.loads(context)[0], 0.0) * self.params.radius * self._static_mu
        return hold, hold
