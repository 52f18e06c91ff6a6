"""Plumbing shared by the bit systems (PdcBit, StribeckBit).

Ports, the on-bottom / off-bottom contact mode with its two witness
functions, and one cache entry: a subclass computes the wrench and the
diagnostics of the bit once per context in :meth:`BitSystem.evaluate` and
the output ports read slices of it, so a derivative evaluation that needs
the wrench and a witness that needs the penetration do not recompute the
bit-rock laws. The static torque capacity (:meth:`BitSystem.capacity`) is
its own output: only a stuck bit or a slip-stop decision reads it.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import (EventStatus, LeafSystem, UnrestrictedUpdateEvent, ValueProducer,
                                       WitnessFunctionDirection)

from downhole_dynamics.conventions import NODE_KINEMATICS_FIELDS, NODE_WRENCH_FIELDS

OFF_BOTTOM, ON_BOTTOM, DWELLING = 0, 1, 2
# dwelling: zero depth of cut held by the host, the wear-flat force its multiplier (PdcBit only)
CONTACT_NAMES = {OFF_BOTTOM: "off_bottom", ON_BOTTOM: "on_bottom", DWELLING: "dwelling"}
PHI, PHIDOT, X, XDOT = (NODE_KINEMATICS_FIELDS.index(f) for f in ("phi", "phidot", "x", "xdot"))
WRENCH = slice(0, 6)


class BottomContactEvents:
    """The bit-rock contact's two resets, for a system holding the contact mode in
    ``self.contact_index`` (BitSystem, and the fused 2-DOF system that hosts the bit)."""

    def _on_leaves_bottom(self, context, event, state):
        state.get_mutable_abstract_state(self.contact_index).set_value(OFF_BOTTOM)

    def _on_lands(self, context, event, state):
        state.get_mutable_abstract_state(self.contact_index).set_value(ON_BOTTOM)


class BitSystem(BottomContactEvents, LeafSystem):
    """Base of the bit systems. Subclasses set ``LOAD_FIELDS`` and implement
    :meth:`evaluate` (``[wrench(6), loads...]``), :meth:`capacity` ((forward,
    backward) static torque) and :meth:`penetration` (> 0 on bottom; its zero
    is the contact event)."""

    LOAD_FIELDS: tuple = ()

    def __init__(self, label: str, wear_flat_input: bool = False):
        super().__init__()
        self.label = label
        self.output_fields = {"bit_wrench": NODE_WRENCH_FIELDS, "torque_capacity": ("forward", "backward"),
                              "bit_loads": self.LOAD_FIELDS}
        self.kinematics_port = self.DeclareVectorInputPort("node_kinematics", 8)
        self.spin_mode_port = self.DeclareVectorInputPort("spin_mode", 1)
        # the host's wear-flat multiplier (PdcBit with a dwelling mode): read by bit_loads and the
        # guards only, never by the wrench (the host computes it from the wrench: no loop)
        # (lambda N, compliance 1/kg: the bit's axial acceleration relative to the rock per newton)
        self.wear_flat_port = self.DeclareVectorInputPort("wear_flat_force", 2) if wear_flat_input else None
        self.contact_index = self.DeclareAbstractState(Value(ON_BOTTOM))
        size = 6 + len(self.LOAD_FIELDS)
        needs = {self.kinematics_port.ticket(), self.spin_mode_port.ticket(),
                 self.abstract_state_ticket(self.contact_index), self.xd_ticket(), self.all_parameters_ticket()}
        self._results = self.DeclareCacheEntry(
            "bit-rock loads", ValueProducer(allocate=lambda: Value[object](np.zeros(size)),
                                            calc=lambda c, v: v.set_value(self.evaluate(c))),
            prerequisites_of_calc=needs)
        cached = {self._results.ticket()}
        loads = slice(6, size)
        self.DeclareVectorOutputPort("bit_wrench", 6, lambda c, o: o.SetFromVector(self.results(c)[WRENCH]),
                                     prerequisites_of_calc=cached)
        self.DeclareVectorOutputPort("torque_capacity", 2, lambda c, o: o.SetFromVector(self.capacity(c)),
                                     prerequisites_of_calc=needs)
        if self.wear_flat_port is not None:
            cached = cached | {self.wear_flat_port.ticket()}
        self.DeclareVectorOutputPort("bit_loads", len(self.LOAD_FIELDS),
                                     lambda c, o: o.SetFromVector(self.load_values(c)),
                                     prerequisites_of_calc=cached)
        falls = WitnessFunctionDirection.kPositiveThenNonPositive
        self._leaves_bottom = self.MakeWitnessFunction(
            f"{label}: leaves the bottom (LeavesBottomGuard)", falls, self._leaves_bottom_witness,
            UnrestrictedUpdateEvent(self._on_leaves_bottom))
        self._lands = self.MakeWitnessFunction(
            f"{label}: lands on the bottom (LandsGuard)", falls, self._lands_witness,
            UnrestrictedUpdateEvent(self._on_lands))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize_contact)

    # -- to implement
    def evaluate(self, context) -> np.ndarray:
        raise NotImplementedError

    def capacity(self, context) -> tuple[float, float]:
        raise NotImplementedError

    def penetration(self, context) -> float:
        raise NotImplementedError

    # -- shared
    def results(self, context) -> np.ndarray:
        """``[wrench(6), loads...]`` for this context (cached)."""
        return self._results.Eval(context)

    def loads(self, context) -> np.ndarray:
        return self.load_values(context)

    def load_values(self, context) -> np.ndarray:
        """The bit_loads output (a subclass with a dwelling mode adds the host's multiplier)."""
        return self.results(context)[6:]

    def inputs(self, context):
        """(node kinematics, spin direction +1/0/-1)."""
        direction = self.spin_mode_port.EvalBasicVector(context).GetAtIndex(0)
        kinematics = self.kinematics_port.EvalBasicVector(context).value().tolist()   # floats: fast scalar math
        return kinematics, (1 if direction > 0.5 else -1 if direction < -0.5 else 0)

    def contact_mode(self, context) -> int:
        return context.get_abstract_state(self.contact_index).get_value()

    def get_modes(self, context) -> dict:
        return {self.label: CONTACT_NAMES[self.contact_mode(context)]}

    def DoGetWitnessFunctions(self, context):
        return [self._leaves_bottom] if self.contact_mode(context) == ON_BOTTOM else [self._lands]

    def DoCalcTimeDerivatives(self, context, derivatives):
        # No continuous state: nothing to compute. Defined because pydrake looks for a Python
        # override of this method at every derivative evaluation of the diagram, and a lookup
        # that finds none costs more than calling this one (as BoreholeContact's; FEM
        # drillstring, Table 6: ~12 us of ~85 us per evaluation)
        pass

    def guard_values(self, context) -> dict:
        """The active witness function's value by guard name (for ``analysis.lyapunov``)."""
        if self.contact_mode(context) == ON_BOTTOM:
            return {"LeavesBottomGuard": self.penetration(context)}
        return {"LandsGuard": -self.penetration(context)}

    def consistent_contact(self, context) -> int:
        """The contact mode the penetration's sign says (for jumps no witness sees)."""
        mode, depth = self.contact_mode(context), self.penetration(context)
        if mode == ON_BOTTOM and depth < 0.0:
            return OFF_BOTTOM
        if mode == OFF_BOTTOM and depth > 0.0:
            return ON_BOTTOM
        return mode

    def _leaves_bottom_witness(self, context) -> float:
        return self.penetration(context)

    def _lands_witness(self, context) -> float:
        return -self.penetration(context)

    def _initialize_contact(self, context, state):
        mode = ON_BOTTOM if self.penetration(context) > 0.0 else OFF_BOTTOM
        state.get_mutable_abstract_state(self.contact_index).set_value(mode)
        return EventStatus.Succeeded()


def wrench_from(wob: float, tob: float, lateral_ratio: float, phi: float) -> np.ndarray:
    """Rock-on-bit node wrench: -WOB axially, -WOB tan(tilt) (cos phi, sin phi) laterally,
    -TOB about the axis."""
    lateral = wob * lateral_ratio
    return np.array([-wob, -lateral * math.cos(phi), -lateral * math.sin(phi), -tob, 0.0, 0.0])
