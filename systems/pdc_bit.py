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
               wear_flat_force (lambda N, compliance 1/kg; from the host; dwelling bit only)
      outputs: bit_wrench (fx, fy, fz, mx, my, mz)  rock on bit, node-wrench layout
               dwell_row (DWELL_ROW_FIELDS; dwelling bit only) the constraint the host holds
               dwelling (1 while dwelling, else 0; dwelling bit only)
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

Dwelling (``PdcBit(..., dwell_entry_height=L)``, a host that holds ``dwell_row``:
TimoshenkoBHA ``dwelling_bit``): at ``d = 0`` the wear-flat force is set-valued,
anywhere in ``[0, a l sigma]`` (the force jumps from 0 to ``a l sigma`` there). In
``dwelling`` the host holds ``d = 0``, i.e. the bit on the rock surface the blades
face, ``x = P(psi)``: ``x'' - S' phi'' = S'' phi'^2`` (S', S'' of
:meth:`PdcLaws.dwell_path`, plus the host's drift stabilization), with the rock's
wrench ``lambda * unit_wrench`` (axial -lambda, the wear flats' friction torque
``mu gamma a / 2 lambda``); lambda, the wear-flat force, is the multiplier the host
computes from every other load. Nothing is cut (the profile keeps the deepest pass).
Guards: ``StartsCuttingGuard`` ``a l sigma - lambda`` (to ``on_bottom``) and
``LiftsOffGuard`` ``lambda`` (to ``off_bottom``). Entry: where ``d`` reaches 0
(from cutting or landing) with the holding force in ``[0, a l sigma]`` and the
bounce the bit would otherwise make no larger than ``L`` (:meth:`PdcBit.excursion`);
``d'`` is continuous, so ``d = 0`` and ``d' = 0`` never come together exactly, and
without the mode such a bit bounces on the rock without end (Table 6 at 0.79 s:
2,001 bounces in 1.2 ms). Without ``dwell_entry_height`` the bit has no dwelling mode
(no extra ports: results as before).

Step-size rule: one accepted step must not turn the bit by more than a blade
pitch 2 pi / n (see BottomHoleProfile); the system refuses such a step with
a message. Bound ``max_step_size`` by ``pitch / (largest bit speed)``.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus

from downhole_dynamics.bit_rock import BottomHoleProfile, PdcBitParams
from pydrake.systems.framework import UnrestrictedUpdateEvent, WitnessFunctionDirection

from downhole_dynamics.systems._bit_base import DWELLING, OFF_BOTTOM, ON_BOTTOM, PHI, PHIDOT, X, XDOT, BitSystem
from downhole_dynamics.systems.borehole_contact import STEP_HINT_FRACTION
from downhole_dynamics.validation import check_nonnegative

__all__ = ["PdcBit", "PdcLaws", "ProfileStepError", "OFF_BOTTOM", "ON_BOTTOM", "DWELLING", "DWELL_ROW_FIELDS"]

_DEPTH = 6 + 6    # index of depth_of_cut in the cached results
# the dwell_row output (see PdcBit, dwelling): the host holds
#   x'' - slope phi'' = feedforward - 2 beta velocity_error - beta^2 position_error
# with the rock applying lambda * unit_wrench (lambda = the wear-flat force, in [0, force_limit]:
# force_limit = a l sigma, where StartsCuttingGuard ends the dwelling, LiftsOffGuard at 0)
DWELL_ROW_FIELDS = ("active", "slope", "feedforward", "velocity_error", "position_error",
                    "unit_fx", "unit_fy", "unit_fz", "unit_mx", "unit_my", "unit_mz", "force_limit")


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

    def dwell_path(self, data, phi: float, direction: int) -> tuple[float, float]:
        """(slope S' m/rad, curvature S'' m/rad^2) of the rock surface the blade rides on
        while dwelling: a cubic Hermite through the grid nodes with one-sided (forward,
        second-order) node slopes, from the blade's leading node on: rock the blade has not
        passed (the node just crossed keeps its value from before the crossing; the nodes
        behind hold the blade's own pass, which would feed its drift back into the path).
        S' is continuous (the interpolated surface's own slope jumps by h S'' at every node,
        which would ask the host for a velocity jump there, and slopes that jump by
        O(h^2) per node add up to a lag of half a cell); S'' jumps at the nodes. The path
        departs from the interpolated surface by O(h^2 S'')."""
        profile = self.profile
        n, h = profile.nodes, profile.spacing
        item = data.item if isinstance(data, np.ndarray) else data.__getitem__
        u = phi / h
        forward = direction >= 0
        lead = math.floor(u) if forward else math.ceil(u)          # the blade's leading node
        step = 1 if forward else -1
        p0 = item(lead % n)
        if item(n + profile._CROSSED) == lead and item(n + profile._CROSSED_DIRECTION) == float(step):
            p0 = item(n + profile._CROSSED_OLD)
        p1, p2, p3 = (item((lead + j * step) % n) for j in (1, 2, 3))
        s = (u - lead) * step                                        # in cells, toward the rock ahead
        m0 = 0.5 * (4.0 * p1 - 3.0 * p0 - p2)                        # node slopes, per cell
        m1 = 0.5 * (4.0 * p2 - 3.0 * p1 - p3)
        first = (6.0 * s * s - 6.0 * s) * (p0 - p1) + (3.0 * s * s - 4.0 * s + 1.0) * m0 + (3.0 * s * s - 2.0 * s) * m1
        second = (12.0 * s - 6.0) * (p0 - p1) + (6.0 * s - 4.0) * m0 + (6.0 * s - 2.0) * m1
        return step * first / h, second / (h * h)

    def unit_wrench(self, direction: int, phi: float, speed: float) -> list:
        """Rock-on-bit wrench per newton of wear-flat force (d = 0: no cutting): -1 axially,
        the tilt's lateral share, the wear-flat friction torque mu gamma a / 2 opposing the slip."""
        torque = 0.0
        if direction != 0:
            torque = direction * self.flat_torque / self.flat_force * self.friction(direction * speed)
        return [-1.0, -self.tan_tilt * math.cos(phi), -self.tan_tilt * math.sin(phi), -torque, 0.0, 0.0]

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

    def __init__(self, params: PdcBitParams = PdcBitParams(), label: str = "bit", *,
                 dwell_entry_height: float | None = None):
        if not isinstance(params, PdcBitParams):
            raise TypeError("params must be a PdcBitParams")
        self.dwell_entry_height = None
        if dwell_entry_height is not None:
            check_nonnegative("dwell_entry_height", dwell_entry_height, "m")
            self.dwell_entry_height = float(dwell_entry_height)
        super().__init__(label, wear_flat_input=dwell_entry_height is not None)
        self.params = params
        self.laws = PdcLaws(params)
        self.profile = self.laws.profile
        self.profile_index = self.DeclareDiscreteState(BasicVector(self.profile.flat(0.0, 0.0)))
        self.DeclarePerStepUnrestrictedUpdateEvent(self._record_step)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._start_record)
        if self.dwell_entry_height is not None:
            self.output_fields["dwell_row"] = DWELL_ROW_FIELDS
            needs = {self.kinematics_port.ticket(), self.spin_mode_port.ticket(),
                     self.abstract_state_ticket(self.contact_index), self.xd_ticket(), self.all_parameters_ticket()}
            self.DeclareVectorOutputPort("dwell_row", len(DWELL_ROW_FIELDS), self._calc_dwell_row,
                                         prerequisites_of_calc=needs)
            # the mode alone (1 while dwelling): what the host reads every evaluation
            self.output_fields["dwelling"] = ("dwelling",)
            self.DeclareVectorOutputPort(
                "dwelling", 1, lambda c, o: o.SetAtIndex(0, 1.0 if self.contact_mode(c) == DWELLING else 0.0),
                prerequisites_of_calc={self.abstract_state_ticket(self.contact_index)})
            falls = WitnessFunctionDirection.kPositiveThenNonPositive
            self._starts_cutting = self.MakeWitnessFunction(
                f"{label}: dwelling bit starts cutting (StartsCuttingGuard)", falls, self._cutting_margin,
                UnrestrictedUpdateEvent(self._on_lands))
            self._lifts_off = self.MakeWitnessFunction(
                f"{label}: dwelling bit lifts off (LiftsOffGuard)", falls, self.wear_flat_force,
                UnrestrictedUpdateEvent(self._on_leaves_bottom))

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
        # dwelling: the host applies the wear-flat force (its multiplier); the wrench here is zero
        return self.laws.results(self.contact_mode(context) == ON_BOTTOM, d, direction, kin[PHI], kin[PHIDOT],
                                 kin[XDOT])

    # ------------------------------------------------------------ dwelling
    def wear_flat_force(self, context) -> float:
        """The host's wear-flat multiplier lambda (N): while dwelling the force holding d = 0;
        otherwise the trial force it would need on top of the bit's present wrench."""
        return float(self.wear_flat_port.Eval(context)[0])

    def compliance(self, context) -> float:
        """The host's axial acceleration of the bit relative to the rock per newton of
        wear-flat force (1/kg; 1/m for a rigid mass m)."""
        return float(self.wear_flat_port.Eval(context)[1])

    def excursion(self, context) -> float:
        """How far (m) the bit at d = 0 moving at x' - S' phi' = v would leave the rock
        surface before the loads bring it back: off bottom (v < 0) the holding force H
        returns it, v^2 / (2 c H) (c: compliance); into the rock (v > 0) the wear flats'
        a l sigma - H and the cutting face's stiffness k = n a xi epsilon stop it,
        1/2 k s^2 + (a l sigma - H) s = v^2 / (2 c). Infinite where nothing brings it back."""
        v = self.dwell_speed(context)
        c, hold = self.compliance(context), self.holding_force(context)
        if not c > 0.0:
            return math.inf
        energy = 0.5 * v * v / c
        if v <= 0.0:
            return energy / hold if hold > 0.0 else (0.0 if energy == 0.0 else math.inf)
        margin = max(self.laws.flat_force - hold, 0.0)
        k = self.profile.blades * self.laws.cut_force
        return (math.sqrt(margin * margin + 2.0 * k * energy) - margin) / k

    def _cutting_margin(self, context) -> float:
        return self.laws.flat_force - self.wear_flat_force(context)

    def holding_force(self, context) -> float:
        """Wear-flat force the host needs to hold d = 0 now: its multiplier, plus the bit's
        own wrench when on bottom (the host's trial force acts on top of it; at d = 0 that
        wrench is the wear-flat force times the unit wrench)."""
        force = self.wear_flat_force(context)
        if self.contact_mode(context) == ON_BOTTOM:
            force += float(self.results(context)[6])
        return force

    def dwell_speed(self, context) -> float:
        """Axial speed of the bit relative to the rock surface it rides on, x' - S' phi' (m/s);
        d' = n times it."""
        kin, direction = self.inputs(context)
        slope, _ = self.laws.dwell_path(self.profile_data(context), kin[PHI], direction)
        return kin[XDOT] - slope * kin[PHIDOT]

    def dwells(self, context) -> bool:
        """Whether the bit at d = 0 enters dwelling: the host connected, the holding force
        within [0, a l sigma], and the bounce the bit would make otherwise no higher (or
        deeper) than dwell_entry_height (:meth:`excursion`). A stop tolerance, like
        BoreholeContactParams.slip_stop_speed: d' is continuous, so d = 0 and d' = 0 never
        come exactly together; without it such a bit bounces on the rock in excursions that
        do not decay (Table 6, 0.79 s: 2,001 bounces of ~1e-12 m in 1.2 ms)."""
        if self.dwell_entry_height is None or not self.wear_flat_port.HasValue(context):
            return False
        if not 0.0 <= self.holding_force(context) <= self.laws.flat_force:
            return False
        return self.excursion(context) <= self.dwell_entry_height

    def _calc_dwell_row(self, context, output):
        kin, direction = self.inputs(context)
        data = self.profile_data(context)
        slope, curvature = self.laws.dwell_path(data, kin[PHI], direction)
        phidot = kin[PHIDOT]
        position_error = self.laws.depth(data, kin[PHI], kin[X], direction) / self.profile.blades
        output.SetFromVector([1.0 if self.contact_mode(context) == DWELLING else 0.0, slope,
                              curvature * phidot * phidot, kin[XDOT] - slope * phidot, position_error,
                              *self.laws.unit_wrench(direction, kin[PHI], phidot), self.laws.flat_force])

    def load_values(self, context) -> np.ndarray:
        loads = self.results(context)[6:]
        if self.contact_mode(context) != DWELLING:
            return loads
        kin, direction = self.inputs(context)
        force = self.wear_flat_force(context)
        torque = -force * self.laws.unit_wrench(direction, kin[PHI], kin[PHIDOT])[3]
        loads = loads.copy()
        loads[:6] = force, torque, 0.0, force, 0.0, torque    # wob, tob, cutting 0, wear flat
        loads[7] = 0.0                                         # rop: no rock cut
        loads[8] = force * kin[XDOT] + torque * kin[PHIDOT]
        return loads

    def DoGetWitnessFunctions(self, context):
        if self.contact_mode(context) == DWELLING:
            return [self._starts_cutting, self._lifts_off]
        return super().DoGetWitnessFunctions(context)

    def guard_values(self, context) -> dict:
        if self.contact_mode(context) == DWELLING:
            return {"StartsCuttingGuard": self._cutting_margin(context),
                    "LiftsOffGuard": self.wear_flat_force(context)}
        return super().guard_values(context)

    def consistent_contact(self, context) -> int:
        mode = self.contact_mode(context)
        if mode == DWELLING:
            # the multiplier can jump at another system's event (no witness sees that)
            force = self.wear_flat_force(context)
            if force < 0.0:
                return OFF_BOTTOM
            if force > self.laws.flat_force:
                return ON_BOTTOM
            return mode
        return super().consistent_contact(context)

    def _on_leaves_bottom(self, context, event, state):
        # from cutting (d -> 0) or from dwelling (LiftsOffGuard: the multiplier -> 0)
        dwelling = self.contact_mode(context) == ON_BOTTOM and self.dwells(context)
        state.get_mutable_abstract_state(self.contact_index).set_value(DWELLING if dwelling else OFF_BOTTOM)

    def _on_lands(self, context, event, state):
        # from off bottom (d -> 0) or from dwelling (StartsCuttingGuard: the multiplier -> a l sigma)
        dwelling = self.contact_mode(context) == OFF_BOTTOM and self.dwells(context)
        state.get_mutable_abstract_state(self.contact_index).set_value(DWELLING if dwelling else ON_BOTTOM)

    def _initialize_contact(self, context, state):
        d = self.penetration(context)
        mode = ON_BOTTOM if d > 0.0 else OFF_BOTTOM
        if abs(d) <= 1e-12 and self.dwells(context):
            mode = DWELLING
        state.get_mutable_abstract_state(self.contact_index).set_value(mode)
        return EventStatus.Succeeded()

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
        if self.contact_mode(context) == DWELLING:
            return None      # d is held at 0; the guards are forces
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
