"""BoreholeContact: a node touching the borehole wall, with exact hybrid friction modes.

::

    BoreholeContact
      inputs:  node_kinematics (y, z, ydot, zdot, phi, phidot, x, xdot)
               rolling_force   (lambda, N: tangential force the structure applies
                                to keep this contact rolling, or would need to
                                start rolling now; see "Rolling" below;
                                (lambda_t, lambda_x) with ``axial_stick``)
      outputs: contact_wrench  (Fx, Fy, Fz, Mx, My, Mz) on the node
               rolling_active  (1.0 while rolling, else 0.0; mode only)
               mode_code       (the mode's index in MODE_NAMES; mode only: a structure
                                that computes this contact's wrench itself reads it)
               mode_and_friction (mode_code, mu_static, mu_kinetic): the same for a structure
                                that also takes the Context's friction (fused RotorStator)
               diagnostics     (gap, r, whirl_speed, v_rel, normal_force,
                                tangential_force, axial_force, friction_power,
                                rolling_force, phidot, mode_code)
               wall_energy     (J, strain energy stored in the wall)
               slip_direction  (d_t, d_x: the held slip direction, (0, 0) if none;
                                only with ``axial_stick``)
      parameters: friction     (mu_static, mu_kinetic), Context numeric parameter; default
                               params.friction; ``set_friction(context, law)``

One system per contact location (stabilizer, collar, bit gauge). The node is
the centre of a circular section of radius ``contact_radius`` R inside a hole
of radial clearance ``clearance`` c. With e_r = (y, z)/r and e_t = (-z, y)/r:

* radial position r = |(y, z)|, gap = c - r, rdot = e_r . (ydot, zdot)
* whirl speed  Omega = (y zdot - z ydot) / r^2   (conventions.py)
* slip speed   V_rel = phidot R + Omega r  (velocity of the material point
  of the section at the wall, along e_t); axial slip = xdot.

Normal force and energy
-----------------------
``F_N = k (r - c) + d rdot`` while in contact. The wall never pulls: a contact
*separates* when F_N falls to zero (SeparationGuard), which with d > 0 can
happen while r > c. It is re-established (ImpactGuard) when both r - c and
k (r - c) + d rdot are positive again, i.e. the witness is
``min(r - c, r - c + (d/k) rdot)``. ``wall_energy = k/2 (r - c)_+^2`` in
every mode; with this choice the total mechanical energy of structure plus
wall never rises without drive (in free flight with r > c, rdot < 0).

Modes (abstract state) and the events that switch them
------------------------------------------------------
``free``                no force.
``sliding_positive``    V_rel > 0: F_t = -mu(|slip|) F_N along the slip.
``sliding_negative``    V_rel < 0: the mirror image.
``rolling``             V_rel = 0 held by the structure (exact no-slip).
``contact``             only with ``friction_model="regularized"``: eq. 17.

Witness functions (each with an UnrestrictedUpdateEvent of the same name):

* ``ImpactGuard`` (free): contact starts; the new mode is sliding in the
  direction of V_rel, or rolling if V_rel is exactly zero and the force to
  roll is available.
* ``SeparationGuard`` (any contact mode): F_N reaches zero -> free.
* ``SlipStopsGuard`` (sliding): V_rel reaches zero. Roll if the tangential
  force needed to keep rolling, |lambda|, is within mu_s F_N; otherwise the
  slip reverses (slide the other way).
* ``RollingBreaksGuard`` (rolling): |lambda| reaches mu_s F_N -> slide with
  friction along lambda's direction (mode ``-sign(lambda)``: the slip goes
  against the force).
* ``SlipGrowsGuard`` (sliding with a held slip direction, ``axial_stick`` only;
  see "Rolling as a 2-D stick").

In sliding the friction direction is the mode's sign, so no ``sign(V_rel)``
appears in any derivative.

Rolling (exact, done by the structure)
--------------------------------------
The tangential force that keeps V_rel = 0 depends on every force on the
structure and on its mass distribution, so the *structure* computes it: a
rolling-capable structure (``RotorStator`` here, ``TimoshenkoBHA`` later) is
built with this contact's node and radius, reads ``rolling_active``, and while
it is 1 adds the no-slip constraint J v = 0 with J = [-z/r, y/r, R] on the
node's (ydot, zdot, phidot), solves its KKT system inside its derivatives and
applies the force lambda e_t and torque R lambda itself. It outputs lambda per
contact on ``rolling_force``; for a contact that is not rolling it outputs
the force it would have to add to the forces now applied for that contact to
start rolling (this contact adds its own current friction to get the total).
This contact then puts *no* tangential force in its wrench while rolling (the structure does),
reads lambda for its RollingBreaksGuard and its SlipStopsGuard decision, and
reports it in the diagnostics. ``rolling_active`` depends only on the mode,
so there is no algebraic loop.

Axial friction
--------------
The slip of the contact point is (V_rel, xdot). While sliding, the Coulomb
(Stribeck) force of magnitude mu(|slip|) F_N opposes that 2-D slip: the
tangential part is -mu F_N V_rel/|slip|, the axial part -mu F_N xdot/|slip|
(exact; |slip| > 0 in a sliding mode). While rolling, the section sticks
tangentially; axial slip is opposed by kinetic friction smoothed below
``axial_stick_speed`` (this contact has no axial stick mode). The axial force
acts at the contact point R e_r, so it also gives the bending moments
My = R e_z F_x, Mz = -R e_y F_x.

The 2-D slip s = (V_rel, xdot) stops when both components reach zero together; there
-mu F_N s/|s| is a damper mu F_N/|s| that explicit RK5 cannot follow below its velocity
accuracy, and V_rel can hover above zero for thousands of nanosecond steps (README, Table 6).
With ``slip_stop_speed`` v_s > 0 the SlipStopsGuard is ``min(sign V_rel, |s| - v_s)`` while
xdot != 0: the slip also stops when |s| falls to v_s (a stop tolerance like the event isolation
window, not a change of the friction law); then the contact rolls if mu_s F_N holds it, else it
slides on against lambda. With xdot = 0 (a lateral-only structure) the guard is sign V_rel.

Rolling as a 2-D stick (``axial_stick``)
----------------------------------------
For a node with an axial DOF (the FE BHA of the FEM drillstring) rolling holds the whole slip
s = (V_rel, xdot): the structure adds a second row per rolling contact, xdot = 0 (the same
axial slip the sliding friction opposes), and applies its multiplier as the axial friction
enters, at the contact point (Fx, My = R e_z Fx, Mz = -R e_y Fx). ``rolling_force`` is then
(lambda_t, lambda_x), RollingBreaksGuard ``mu_s F_N - |lambda|``, and no axial damper remains
(``axial_stick_speed`` is unused). The 2-D slip's stop is made a sign change: in a sliding mode
the SlipStopsGuard ``min(sign V_rel, |s| - v_s)`` fires either where V_rel crosses zero with
|s| > v_s (the slip turns through the axial direction: the other sliding mode, friction
continuous) or where |s| falls to v_s; there the contact *holds the slip direction*
d = s/|s| (abstract state; friction -mu(|s|) F_N d, continuous at entry, no 1/|s| stiffness
below v_s) and its SlipStopsGuard becomes ``s . d``, which crosses zero at the stop, exactly so
when the slip comes in along d. The slip left at the stop (across d, and |sdot| times the event
isolation window along it) the structure removes: TimoshenkoBHA projects its velocities onto
the rolling rows at the next step's start. At the stop the contact rolls if
``|lambda| <= mu_s F_N``, else slides against lambda with d = -lambda/|lambda| held (also how a
2-D stick breaks: at s = 0 the friction saturates along lambda). ``SlipGrowsGuard``
``2 v_s - |s|`` releases the held direction once the slip has grown (``v_r - |s|`` with
``slip_release_speed`` v_r). A structure that computes the wrench itself reads d on
``slip_direction``.

Why a release speed above 2 v_s: near the stick limit (the force needed to stick just above
mu_s F_N) a broken stick creeps: |s| stays within a few v_s for tens of microseconds. Released
there, the free law -mu F_N s/|s| turns the slip's direction at the rate mu F_N / (m |s|)
(~1e8 /s on the node-6 stabilizer at |s| = 6e-7 m/s), which explicit RK5 follows with 1e-8 s steps
while its error keeps |s| just above v_s (Table 6, 2.25-2.45 s: 81 % of the derivative
evaluations, README). Held up to v_r the creep ends at the stop ``s . d`` instead; the friction
magnitude mu(|s|) F_N stays exact, its direction is the one held (at most v_r of slip across it,
which the structure's projection at the stop removes, as the slip across d below 2 v_s before).

A stick load that jumps (``rolling_margin_per_step``)
----------------------------------------------------
The RollingBreaksGuard sees |lambda| cross mu_s F_N inside a step. A load that jumps at another
system's event can jump past it: the FE bit gauge's lambda_x when the bit lifts off (the
wear-flat force drops from a l sigma to 0 at d = 0) or lands, or when the bit's dwelling ends and
the structure holds the gauge's axial row again. No witness sees a jump, and this contact's
unrestricted updates at that instant see the state before it (Drake computes every unrestricted
update of an instant from the same Context; the structure that holds the rows cannot switch this
contact's mode either). Drake's discrete updates of the same instant run after them, on the
state with the other system's switch: a per-step discrete update records the break there (slide
against lambda, a 2-D stick with its direction held, as RollingBreaksGuard would), and from that instant
``mode`` and ``held_direction`` (every output, witness and report) are the record's. The record
is this contact's mode until its next switch writes the abstract mode and clears it; the run's
event log has the break at the other system's event time.

Chatter
-------
``diagrams.simulate`` stops a run whose contact switches modes faster than
its ``max_events_per_second`` and names contact, time and modes. With
``chatter_fallback="regularized"`` the contact instead switches *itself* to
the regularized law (eq. 17) for the rest of the run when it sees more than
``chatter_max_events`` switches within ``chatter_window`` seconds, and reports
that through ``get_fallback_report`` (``SimulationResults.fallbacks``).
Keep simulate's limit above the contact's so the fallback comes first.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import (BasicVector, EventStatus, LeafSystem, NumericParameterIndex,
                                       UnrestrictedUpdateEvent, WitnessFunctionDirection)

from downhole_dynamics.contact_geometry import wall_kinematics
from downhole_dynamics.conventions import NODE_KINEMATICS_FIELDS, NODE_WRENCH_FIELDS
from downhole_dynamics.friction import FrictionLaw, regularized_magnitude, stribeck_coefficient
from downhole_dynamics.guards import NonFiniteError
from downhole_dynamics.validation import (ParameterError, check_choice, check_integer,
                                          check_nonnegative, check_positive)

__all__ = ["BoreholeContact", "BoreholeContactParams", "MODE_NAMES", "FREE", "SLIDING_POSITIVE",
           "SLIDING_NEGATIVE", "ROLLING", "REGULARIZED_CONTACT", "DIAGNOSTIC_FIELDS"]

FREE, SLIDING_POSITIVE, SLIDING_NEGATIVE, ROLLING, REGULARIZED_CONTACT = range(5)
MODE_NAMES = ("free", "sliding_positive", "sliding_negative", "rolling", "contact")
IN_CONTACT = (SLIDING_POSITIVE, SLIDING_NEGATIVE, ROLLING, REGULARIZED_CONTACT)
SLIDE_SIGN = {SLIDING_POSITIVE: 1.0, SLIDING_NEGATIVE: -1.0}

# Each step approaching an impact or separation ends at this fraction of the linearly predicted
# time to it, so the remaining time shrinks tenfold per step down to the isolation window.
# Measured on the rotor-stator, Table 2, 10 s (derivative evaluations at 0.5 / 0.9 / 1.0):
# mu = 0.15: 123,753 / 116,102 / 121,765; mu = 0.07: 78,540 / 69,160; mu = 0.001: 163,919 / 142,849.
# At 1.0 curvature makes steps overshoot and Drake bisects; 0.9 keeps every event and the first
# impact within 2e-9 s of the reference.
STEP_HINT_FRACTION = 0.9
_NO_WRENCH = np.zeros(6)  # read-only use: copied into the output

DIAGNOSTIC_FIELDS = ("gap", "r", "whirl_speed", "v_rel", "normal_force", "tangential_force",
                     "axial_force", "friction_power", "rolling_force", "phidot", "mode_code")


@dataclasses.dataclass(frozen=True)
class BoreholeContactParams:
    """Parameters of one contact location (SI).

    clearance          c (m) > 0, radial gap between the section and the wall at rest
    contact_radius     R (m) > 0, radius of the section that touches (stabilizer blade, collar, bit gauge)
    wall_stiffness     k (N/m) > 0
    contact_damping    d (N s/m) >= 0
    friction           FrictionLaw (mu_static >= mu_kinetic, both in 0..2; Stribeck decay)
    friction_model     "exact" (hybrid modes, exact rolling) or "regularized" (eq. 17, no friction modes)
    allow_rolling      False: when slip stops it always reverses (no rolling mode, no rolling_force
                       input needed). For structures whose no-slip constraint is not physical, such as
                       the thesis-torque-sign rotor (see RotorStator)
    axial_stick_speed  (m/s) > 0, smoothing of axial friction while rolling, only without
                       ``axial_stick`` (the lumped drillstring's contacts)
    axial_stick        True: rolling is a 2-D stick, the structure holds V_rel = 0 and xdot = 0
                       (a second no-slip row, for a node with an axial DOF: the FE BHA) and
                       ``rolling_force`` is (lambda_t, lambda_x); needs ``slip_stop_speed`` > 0
                       (see "Rolling as a 2-D stick")
    slip_stop_speed    (m/s) >= 0, the 2-D slip stop's tolerance (see "Axial friction"); 0: the
                       slip stops only when V_rel crosses zero (also the behaviour without rolling:
                       the tolerance stop decides by lambda, which only a rolling contact reads)
    slip_release_speed (m/s), ``axial_stick`` only: a held slip direction is released (friction
                       against the slip's own direction again) where |s| grows to it; 0 (default):
                       2 slip_stop_speed. At least 2 slip_stop_speed (the hold's hysteresis)
    slip_hold_speed    (m/s), ``axial_stick`` only: a sliding 2-D slip that falls to this speed
                       holds its direction down to the stop (see "Why a release speed above 2 v_s");
                       0 (default): slip_stop_speed. Between slip_stop_speed and half the release
                       speed (the hold's hysteresis)
    rolling_margin_per_step
                       default False (exact rolling only): also a rolling contact whose |lambda|
                       has jumped past mu_s F_N at another system's event breaks at that instant
                       (see "A stick load that jumps")
    chatter_fallback   "stop" (simulate's chatter guard stops the run) or "regularized"
    chatter_max_events, chatter_window
                       the fallback's trigger: more switches than this within the window (s)
    """

    clearance: float
    contact_radius: float
    wall_stiffness: float
    contact_damping: float = 0.0
    friction: FrictionLaw = FrictionLaw.coulomb(0.15)
    friction_model: str = "exact"
    allow_rolling: bool = True
    axial_stick_speed: float = 1e-4
    axial_stick: bool = False
    slip_stop_speed: float = 0.0
    slip_release_speed: float = 0.0
    slip_hold_speed: float = 0.0
    rolling_margin_per_step: bool = False
    chatter_fallback: str = "stop"
    chatter_max_events: int = 50
    chatter_window: float = 0.1

    def __post_init__(self):
        check_positive("clearance", self.clearance, "m")
        check_positive("contact_radius", self.contact_radius, "m")
        check_positive("wall_stiffness", self.wall_stiffness, "N/m")
        check_nonnegative("contact_damping", self.contact_damping, "N*s/m")
        if not isinstance(self.friction, FrictionLaw):
            raise ParameterError(f"friction = {self.friction!r}: must be a FrictionLaw")
        check_choice("friction_model", self.friction_model, ("exact", "regularized"))
        check_choice("allow_rolling", self.allow_rolling, (True, False))
        check_positive("axial_stick_speed", self.axial_stick_speed, "m/s")
        check_nonnegative("slip_stop_speed", self.slip_stop_speed, "m/s")
        check_nonnegative("slip_release_speed", self.slip_release_speed, "m/s")
        if self.slip_release_speed > 0.0 and not (self.axial_stick and
                                                  self.slip_release_speed >= 2.0 * self.slip_stop_speed):
            raise ParameterError(f"slip_release_speed = {self.slip_release_speed!r}: needs axial_stick and a value "
                                 f">= 2 slip_stop_speed ({2.0 * self.slip_stop_speed!r} m/s)")
        check_nonnegative("slip_hold_speed", self.slip_hold_speed, "m/s")
        release = self.slip_release_speed or 2.0 * self.slip_stop_speed
        if self.slip_hold_speed > 0.0 and not (self.axial_stick and self.slip_stop_speed <= self.slip_hold_speed
                                               <= 0.5 * release):
            raise ParameterError(f"slip_hold_speed = {self.slip_hold_speed!r}: needs axial_stick and a value in "
                                 f"[slip_stop_speed, slip_release_speed / 2] ([{self.slip_stop_speed!r}, "
                                 f"{0.5 * release!r}] m/s)")
        check_choice("axial_stick", self.axial_stick, (True, False))
        if self.axial_stick and not (self.slip_stop_speed > 0.0 and self.allow_rolling):
            raise ParameterError("axial_stick = True needs allow_rolling and slip_stop_speed > 0 (the speed "
                                 "below which the 2-D slip's friction direction is held)")
        check_choice("rolling_margin_per_step", self.rolling_margin_per_step, (True, False))
        if self.rolling_margin_per_step and not (self.allow_rolling and self.friction_model == "exact"):
            raise ParameterError("rolling_margin_per_step = True needs allow_rolling and the exact friction model")
        check_choice("chatter_fallback", self.chatter_fallback, ("stop", "regularized"))
        check_integer("chatter_max_events", self.chatter_max_events, low=2)
        check_positive("chatter_window", self.chatter_window, "s")


class _Kinematics:
    """Contact geometry of one node kinematics sample (floats: one contact, no numpy overhead)."""

    __slots__ = ("y", "z", "r", "rdot", "whirl", "v_rel", "phidot", "xdot", "penetration")

    def __init__(self, y, z, ydot, zdot, phidot, xdot, radius, clearance):
        # centred (r = 0): any direction; rdot = whirl = 0 and no contact is possible there
        self.r, self.rdot, self.whirl, self.v_rel = wall_kinematics(y, z, ydot, zdot, phidot, radius)
        self.y, self.z = y, z
        self.phidot, self.xdot = phidot, xdot
        self.penetration = self.r - clearance


class BoreholeContact(LeafSystem):
    __doc__ = __doc__

    output_fields = {
        "contact_wrench": NODE_WRENCH_FIELDS,
        "diagnostics": DIAGNOSTIC_FIELDS,
        "wall_energy": ("wall_energy",),
        "rolling_active": ("rolling_active",),
        "mode_code": ("mode_code",),
        "mode_and_friction": ("mode_code", "mu_static", "mu_kinetic"),
    }

    def __init__(self, params: BoreholeContactParams, name: str = "contact"):
        super().__init__()
        if not isinstance(params, BoreholeContactParams):
            raise ParameterError(f"params = {params!r}: must be a BoreholeContactParams")
        self.params = params
        self.set_name(name)
        p = params
        self._R, self._c, self._k, self._d = p.contact_radius, p.clearance, p.wall_stiffness, p.contact_damping
        self._law = p.friction     # the law's shape (Stribeck decay, steepness); mu_s, mu_k are parameters
        self._damping_time = p.contact_damping / p.wall_stiffness  # d/k (s)
        # a held 2-D slip direction is released where |s| grows to this (SlipGrowsGuard)
        self._release_speed = p.slip_release_speed or 2.0 * p.slip_stop_speed
        # ... and held where a sliding 2-D slip falls to this (SlipStopsGuard)
        self._hold_speed = p.slip_hold_speed or p.slip_stop_speed

        # Abstract state: mode; law in use ("exact"/"regularized"); recent switch
        # times (chatter fallback); fallback notes.
        self._mode_index = self.DeclareAbstractState(Value(FREE))
        self._law_index = self.DeclareAbstractState(Value(p.friction_model))
        self._recent_index = self.DeclareAbstractState(Value(()))
        self._notes_index = self.DeclareAbstractState(Value(()))
        # 2-D stick only: the friction direction held below slip_stop_speed, (d_t, d_x), or ()
        self._held_index = self.DeclareAbstractState(Value(()))

        # Context parameter (mu_static, mu_kinetic): a sweep over friction reuses one diagram,
        # each cell setting them in a fresh context (set_friction); the default is params.friction
        self._friction_index = self.DeclareNumericParameter(
            BasicVector([p.friction.mu_static, p.friction.mu_kinetic]))

        self._kin_port = self.DeclareVectorInputPort("node_kinematics", len(NODE_KINEMATICS_FIELDS))
        self._lambda_port = self.DeclareVectorInputPort("rolling_force", 2 if p.axial_stick else 1)

        # rolling_margin_per_step: a stick broken by a load jump, recorded in discrete state at the
        # instant of the jump (_see_load_jump): (1 or 0, mode, d_t, d_x); mode() and held_direction() read it
        self._jump_index = None
        jump_ticket = set()
        if p.rolling_margin_per_step:
            self._jump_index = self.DeclareDiscreteState(4)
            jump_ticket = {self.discrete_state_ticket(self._jump_index)}
        mode_ticket = self.abstract_state_ticket(self._mode_index)
        law_ticket = self.abstract_state_ticket(self._law_index)
        kin_ticket = self._kin_port.ticket()
        mu_ticket = self.numeric_parameter_ticket(NumericParameterIndex(self._friction_index))
        held_ticket = self.abstract_state_ticket(self._held_index)
        self.DeclareVectorOutputPort("contact_wrench", 6, self._calc_wrench,
                                     prerequisites_of_calc={kin_ticket, mode_ticket, law_ticket, mu_ticket,
                                                            held_ticket} | jump_ticket)
        if p.axial_stick:
            # the held friction direction, for a structure that computes this contact's wrench itself
            self.DeclareVectorOutputPort("slip_direction", 2, self._calc_slip_direction,
                                         prerequisites_of_calc={held_ticket} | jump_ticket)
        self.DeclareVectorOutputPort("rolling_active", 1, self._calc_rolling_active,
                                     prerequisites_of_calc={mode_ticket} | jump_ticket)
        self.DeclareVectorOutputPort("mode_code", 1, self._calc_mode_code,
                                     prerequisites_of_calc={mode_ticket} | jump_ticket)
        # cached: recomputed only when the mode or the friction parameter changes
        self.DeclareVectorOutputPort("mode_and_friction", 3, self._calc_mode_and_friction,
                                     prerequisites_of_calc={mode_ticket, mu_ticket} | jump_ticket)
        self.DeclareVectorOutputPort("diagnostics", len(DIAGNOSTIC_FIELDS), self._calc_diagnostics,
                                     prerequisites_of_calc={kin_ticket, mode_ticket, law_ticket, mu_ticket,
                                                            held_ticket, self._lambda_port.ticket()} | jump_ticket)
        self.DeclareVectorOutputPort("wall_energy", 1, self._calc_wall_energy,
                                     prerequisites_of_calc={kin_ticket})

        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize_mode)
        if p.rolling_margin_per_step:
            self.DeclarePerStepDiscreteUpdateEvent(self._see_load_jump)
        W = WitnessFunctionDirection
        self._impact = self.MakeWitnessFunction(
            "ImpactGuard", W.kNegativeThenNonNegative, self._impact_witness,
            UnrestrictedUpdateEvent(self._on_impact))
        self._separation = self.MakeWitnessFunction(
            "SeparationGuard", W.kPositiveThenNonPositive, self._separation_witness,
            UnrestrictedUpdateEvent(self._on_separation))
        self._slip_stops = self.MakeWitnessFunction(
            "SlipStopsGuard", W.kPositiveThenNonPositive, self._slip_witness,
            UnrestrictedUpdateEvent(self._on_slip_stops))
        self._rolling_breaks = self.MakeWitnessFunction(
            "RollingBreaksGuard", W.kPositiveThenNonPositive, self._rolling_margin_witness,
            UnrestrictedUpdateEvent(self._on_rolling_breaks))
        # 2-D stick, sliding with the friction direction held: the slip stops when it reaches
        # zero along the held direction; above the release speed its own direction takes over
        self._held_slip_stops = self.MakeWitnessFunction(
            "SlipStopsGuard", W.kPositiveThenNonPositive, self._held_slip_witness,
            UnrestrictedUpdateEvent(self._on_held_slip_stops))
        self._slip_grows = self.MakeWitnessFunction(
            "SlipGrowsGuard", W.kPositiveThenNonPositive, self._slip_grows_witness,
            UnrestrictedUpdateEvent(self._on_slip_grows))
        # _kinematics' last (values read, geometry)
        self._last_kinematics = ((), None)
        # step_report's modes: one dict per mode, built at its first call (the name is final then)
        self._mode_dicts = None
        self._witnesses_held = [self._separation, self._held_slip_stops, self._slip_grows]
        self._witnesses_by_mode = {
            FREE: [self._impact],
            SLIDING_POSITIVE: [self._separation, self._slip_stops],
            SLIDING_NEGATIVE: [self._separation, self._slip_stops],
            ROLLING: [self._separation, self._rolling_breaks],
            REGULARIZED_CONTACT: [self._separation],
        }

    # ------------------------------------------------------------------ helpers
    def mode(self, context) -> int:
        if self._jump_index is not None:        # a stick broken by a load jump (rolling_margin_per_step)
            jump = context.get_discrete_state(self._jump_index)
            if jump.GetAtIndex(0) > 0.5:
                return int(jump.GetAtIndex(1))
        return context.get_abstract_state(self._mode_index).get_value()

    def set_mode(self, context, mode_name: str) -> None:
        """Put the contact in ``mode_name`` (one of MODE_NAMES); for tests and custom set-ups.

        simulate() sets the initial mode from the initial state by itself.
        """
        check_choice("mode", mode_name, MODE_NAMES)
        context.get_mutable_abstract_state(self._mode_index).set_value(MODE_NAMES.index(mode_name))
        context.get_mutable_abstract_state(self._held_index).set_value(())
        if self._jump_index is not None:
            context.get_mutable_discrete_state(self._jump_index).SetFromVector(np.zeros(4))

    def held_direction(self, context) -> tuple:
        """(d_t, d_x): the unit slip direction held while the 2-D slip is below its release speed
        (``slip_release_speed``, default 2 slip_stop_speed; friction -mu F_N d), or () (friction
        against the slip's own direction)."""
        if self._jump_index is not None:
            jump = context.get_discrete_state(self._jump_index)
            if jump.GetAtIndex(0) > 0.5:
                held = jump.GetAtIndex(2), jump.GetAtIndex(3)
                return held if held != (0.0, 0.0) else ()
        return context.get_abstract_state(self._held_index).get_value()

    def set_held_direction(self, context, direction) -> None:
        """Hold the slip direction ``direction`` (2-vector, normalized here; () to release) in a
        sliding mode of a 2-D stick contact; for tests and custom set-ups."""
        if self._jump_index is not None and context.get_discrete_state(self._jump_index).GetAtIndex(0) > 0.5:
            raise ParameterError("set_held_direction: the contact's mode is a load-jump record (set_mode first)")
        if not direction:
            context.get_mutable_abstract_state(self._held_index).set_value(())
            return
        if not self.params.axial_stick or self.mode(context) not in SLIDE_SIGN:
            raise ParameterError("set_held_direction: only a sliding contact with axial_stick holds a direction")
        norm = math.hypot(direction[0], direction[1])
        context.get_mutable_abstract_state(self._held_index).set_value(
            (float(direction[0]) / norm, float(direction[1]) / norm))

    def friction_coefficients(self, context) -> tuple[float, float]:
        """(mu_static, mu_kinetic) of this context (its numeric parameter)."""
        # GetAtIndex reads Python floats (value() would build a numpy view, ~1 us)
        mu = context.get_numeric_parameter(self._friction_index)
        return mu.GetAtIndex(0), mu.GetAtIndex(1)

    def set_friction(self, context, law: FrictionLaw) -> None:
        """Use ``law``'s mu_static, mu_kinetic in ``context`` (its other constants must be this contact's)."""
        if not isinstance(law, FrictionLaw):
            raise ParameterError(f"friction = {law!r}: must be a FrictionLaw")
        if (law.stribeck_decay, law.regularization_steepness) != (self._law.stribeck_decay,
                                                                  self._law.regularization_steepness):
            raise ParameterError(f"friction = {law!r}: only mu_static and mu_kinetic are Context parameters; "
                                 f"a law with other constants needs a contact built with it")
        context.get_mutable_numeric_parameter(self._friction_index).SetFromVector([law.mu_static, law.mu_kinetic])

    def get_modes(self, context) -> dict[str, str]:
        return {self.get_name(): MODE_NAMES[self.mode(context)]}

    def get_fallback_report(self, context) -> list[str]:
        return list(context.get_abstract_state(self._notes_index).get_value())

    def _kinematics(self, context) -> _Kinematics:
        # Not a Drake cache entry: its Python round trip costs more than the few float
        # operations (measured ~10 % of a rotor-stator evaluation). GetAtIndex reads floats
        # directly; value() would build a numpy view (~1 us). The last geometry is kept by the
        # values it came from: a step's end is read by the witnesses there, by simulate()'s
        # step_report and again by the witnesses at the next step's start (one geometry for
        # three reads; the values are the key, so it cannot go stale).
        kin = self._kin_port.EvalBasicVector(context)
        key = (kin.GetAtIndex(0), kin.GetAtIndex(1), kin.GetAtIndex(2), kin.GetAtIndex(3),
               kin.GetAtIndex(5), kin.GetAtIndex(7))
        if key == self._last_kinematics[0]:        # (NaN is never equal: it is checked below)
            return self._last_kinematics[1]
        y, z, ydot, zdot, phidot, xdot = key
        if not math.isfinite(y + z + ydot + zdot + phidot + xdot):
            raise NonFiniteError(f"{self.get_name()!r}: non-finite node_kinematics at "
                                 f"t = {context.get_time():.9g} s: {kin.value().tolist()}")
        g = _Kinematics(y, z, ydot, zdot, phidot, xdot, self._R, self._c)
        self._last_kinematics = (key, g)
        return g

    def _normal_force(self, g: _Kinematics, mode: int) -> float:
        if mode == FREE:
            return 0.0
        return self._k * g.penetration + self._d * g.rdot

    def _rolling_force(self, context) -> float:
        """Total tangential force this contact needs to roll now (N, along e_t).

        While rolling, the structure's lambda is that force. Otherwise the
        structure reports the force it would have to *add* to the forces now
        applied, which include this contact's own sliding friction F_t (its
        wrench carries exactly J^T F_t), so the total is lambda + F_t.
        """
        extra = self._lambda_port.EvalBasicVector(context).GetAtIndex(0)
        mode = self.mode(context)
        if mode == ROLLING:
            return extra
        g = self._kinematics(context)
        return extra + self._friction(g, mode, self._normal_force(g, mode), *self.friction_coefficients(context))[0]

    def _rolling_force_2d(self, context) -> tuple[float, float]:
        """(lambda_t, lambda_x): the total force this 2-D stick contact needs to stick now (N, along
        e_t and x), as ``_rolling_force`` (the structure's lambda while rolling; else its trial force
        plus this contact's own friction)."""
        forces = self._lambda_port.EvalBasicVector(context)
        extra_t, extra_x = forces.GetAtIndex(0), forces.GetAtIndex(1)
        mode = self.mode(context)
        if mode == ROLLING:
            return extra_t, extra_x
        g = self._kinematics(context)
        own_t, own_x = self._friction(g, mode, self._normal_force(g, mode), *self.friction_coefficients(context),
                                      held=self.held_direction(context))
        return extra_t + own_t, extra_x + own_x

    def _friction(self, g: _Kinematics, mode: int, normal_force: float, mu_static: float,
                  mu_kinetic: float, held=()) -> tuple[float, float]:
        """(tangential F_t along e_t, axial F_x) friction forces in the wrench (not lambda).
        ``held``: the held slip direction of a 2-D stick contact (friction -mu F_N held)."""
        if mode == FREE or normal_force <= 0.0:
            return 0.0, 0.0
        xdot = g.xdot
        if held:
            magnitude = stribeck_coefficient(mu_static, mu_kinetic, self._law.stribeck_decay,
                                             math.hypot(g.v_rel, xdot)) * normal_force
            return -magnitude * held[0], -magnitude * held[1]
        if mode == ROLLING:
            if self.params.axial_stick:      # both components come from the structure
                return 0.0, 0.0
            # tangential force comes from the structure; axial: smoothed kinetic friction
            if xdot == 0.0:       # a lateral-only structure
                return 0.0, 0.0
            return 0.0, -mu_kinetic * normal_force * xdot / max(abs(xdot), self.params.axial_stick_speed)
        decay = self._law.stribeck_decay
        if mode == REGULARIZED_CONTACT:
            speed = math.hypot(g.v_rel, xdot)
            if speed == 0.0:
                return 0.0, 0.0
            magnitude = regularized_magnitude(mu_static, mu_kinetic, decay, self._law.regularization_steepness,
                                              speed) * normal_force
            return -magnitude * g.v_rel / speed, -magnitude * xdot / speed
        sign = SLIDE_SIGN[mode]
        along = max(sign * g.v_rel, 0.0)  # slip along the mode's direction (>= 0 in this mode)
        if xdot == 0.0:  # the 1-D case: direction purely from the mode
            return -sign * stribeck_coefficient(mu_static, mu_kinetic, decay, along) * normal_force, 0.0
        speed = math.hypot(along, xdot)
        magnitude = stribeck_coefficient(mu_static, mu_kinetic, decay, speed) * normal_force
        return -sign * magnitude * along / speed, -magnitude * xdot / speed

    def _wrench_values(self, g: _Kinematics, mode: int, mu_static: float, mu_kinetic: float, held=()):
        """(Fx, Fy, Fz, Mx, My, Mz) on the node in a contact mode, or None where r = 0.

        F = -F_N e_r + F_t e_t, e_t = (-ez, ey); torque R F_t about +x (physical sign).
        """
        if g.r == 0.0:
            return None
        normal = self._normal_force(g, mode)
        tangential, axial = self._friction(g, mode, normal, mu_static, mu_kinetic, held)
        ey, ez = g.y / g.r, g.z / g.r
        R = self._R
        return (axial, -normal * ey - tangential * ez, -normal * ez + tangential * ey,
                R * tangential, R * ez * axial, -R * ey * axial)

    # ------------------------------------------------------------------ outputs
    def _calc_wrench(self, context, output):
        mode = self.mode(context)
        values = None if mode == FREE else self._wrench_values(self._kinematics(context), mode,
                                                               *self.friction_coefficients(context),
                                                               self.held_direction(context))
        if values is None:
            output.SetFromVector(_NO_WRENCH)
            return
        # six SetAtIndex calls cost less than an array for SetFromVector (0.7 vs 2.5 us)
        for i, value in enumerate(values):
            output.SetAtIndex(i, value)

    def wrench(self, y, z, ydot, zdot, phidot, xdot, mode: int, mu_static: float | None = None,
               mu_kinetic: float | None = None, held=()):
        """The ``contact_wrench`` (Fx, Fy, Fz, Mx, My, Mz) for these node kinematics in mode
        ``mode`` (a code, see MODE_NAMES), or None where it is zero: the port's calculation.
        A structure that evaluates its contacts itself (TimoshenkoBHA's ``fused_contacts``)
        calls this instead of reading the port: no Python callback per contact and
        evaluation. Without ``mu_static``, ``mu_kinetic`` it uses the friction the contact was
        built with (the structure holds no Context of the contact): a sweep over mu then builds a
        fused diagram per value; a structure that reads ``mode_and_friction`` passes the Context's.
        ``held``: a 2-D stick contact's held slip direction (its ``slip_direction`` output; () or
        (0, 0): none)."""
        if mode == FREE:
            return None
        if mu_static is None:
            mu_static, mu_kinetic = self._law.mu_static, self._law.mu_kinetic
        if held and held[0] == 0.0 and held[1] == 0.0:
            held = ()
        return self._wrench_values(_Kinematics(y, z, ydot, zdot, phidot, xdot, self._R, self._c), mode,
                                   mu_static, mu_kinetic, held)

    def _calc_mode_code(self, context, output):
        output.SetAtIndex(0, float(self.mode(context)))

    def _calc_mode_and_friction(self, context, output):
        mu_static, mu_kinetic = self.friction_coefficients(context)
        output.SetAtIndex(0, float(self.mode(context)))
        output.SetAtIndex(1, mu_static)
        output.SetAtIndex(2, mu_kinetic)

    def _calc_slip_direction(self, context, output):
        held = self.held_direction(context)
        output.SetAtIndex(0, held[0] if held else 0.0)
        output.SetAtIndex(1, held[1] if held else 0.0)

    def _calc_rolling_active(self, context, output):
        output.SetAtIndex(0, 1.0 if self.mode(context) == ROLLING else 0.0)

    def _calc_wall_energy(self, context, output):
        g = self._kinematics(context)
        output.SetAtIndex(0, 0.5 * self._k * max(g.penetration, 0.0) ** 2)

    def _calc_diagnostics(self, context, output):
        mode = self.mode(context)
        g = self._kinematics(context)
        normal = self._normal_force(g, mode)
        tangential, axial = self._friction(g, mode, normal, *self.friction_coefficients(context),
                                           held=self.held_direction(context))
        if self.params.axial_stick:
            needed, needed_axial = (self._rolling_force_2d(context) if self._lambda_port.HasValue(context)
                                    else (math.nan, math.nan))
            if mode == ROLLING:
                axial = needed_axial
        else:
            needed = self._rolling_force(context) if self._lambda_port.HasValue(context) else math.nan
        if mode == ROLLING:
            tangential = needed
        power = tangential * g.v_rel + axial * g.xdot
        output.SetFromVector(np.array([-g.penetration, g.r, g.whirl, g.v_rel, normal, tangential, axial,
                                       power, needed, g.phidot, float(mode)]))

    # ------------------------------------------------------------------ step hint
    def max_step_hint(self, context) -> float | None:
        """STEP_HINT_FRACTION of the linearly predicted time to the next impact or separation
        (simulate() protocol).

        Only a step-size hint (see diagrams.simulate): approaching a crossing
        with shrinking steps makes its isolation cheap. Slip stops are not
        predicted (that needs the structure's accelerations); they are rare.
        """
        return self._step_hint(self._kinematics(context), self.mode(context))

    def _step_hint(self, g: _Kinematics, mode: int) -> float | None:
        if mode == FREE:
            distance = -min(g.penetration, g.penetration + self._damping_time * g.rdot)
            closing = g.rdot
        else:
            distance = g.penetration + self._damping_time * g.rdot
            closing = -g.rdot
        if closing <= 0.0 or distance <= 0.0:
            return None
        return STEP_HINT_FRACTION * distance / closing

    def step_report(self, context, guards: bool = True) -> tuple[dict, dict | None, float | None]:
        """(get_modes, guard_values or None without ``guards``, max_step_hint) from one read of the
        mode and the kinematics (simulate() protocol ``StepReport``: one callback per step instead
        of three, each of which read the kinematics). The modes dict is this mode's, built once:
        read it, never change it."""
        mode = self.mode(context)
        g = self._kinematics(context)
        if self._mode_dicts is None:
            self._mode_dicts = tuple({self.get_name(): name} for name in MODE_NAMES)
        values = None
        if guards:
            table = (_GUARDS_HELD if self.params.axial_stick and self.held_direction(context)
                     else _GUARDS_BY_MODE[mode])
            values = {name: value(self, context, g, mode) for name, value in table}
        return self._mode_dicts[mode], values, self._step_hint(g, mode)

    def DoCalcTimeDerivatives(self, context, derivatives):
        # No continuous state: nothing to compute. Defined only because pydrake looks for a
        # Python override of this method on every derivative evaluation of the diagram, and a
        # lookup that finds none costs ~4 us per contact and evaluation (one that finds this
        # one ~0.3 us; measured on the BHA whirl diagram, issue 18).
        pass

    # ------------------------------------------------------------------ witnesses
    def DoGetWitnessFunctions(self, context):
        if self.params.axial_stick and self.held_direction(context):
            return self._witnesses_held
        return self._witnesses_by_mode[self.mode(context)]

    def guard_values(self, context) -> dict:
        """The active witness functions' values by guard name (``analysis.lyapunov``
        differentiates them to build saltation matrices at mode switches; ``simulate``'s
        crossing prediction reads them after every step)."""
        mode = self.mode(context)
        g = self._kinematics(context)     # read once for all the mode's guards
        guards = _GUARDS_HELD if self.params.axial_stick and self.held_direction(context) else _GUARDS_BY_MODE[mode]
        return {name: value(self, context, g, mode) for name, value in guards}

    # Each witness value from kinematics read once (guard_values shares them between guards).
    def _impact_value(self, context, g: _Kinematics, mode: int) -> float:
        return min(g.penetration, g.penetration + self._damping_time * g.rdot)

    def _separation_value(self, context, g: _Kinematics, mode: int) -> float:
        return g.penetration + self._damping_time * g.rdot  # F_N / k (m)

    def _slip_value(self, context, g: _Kinematics, mode: int) -> float:
        along = SLIDE_SIGN[mode] * g.v_rel
        stop = self.params.slip_stop_speed
        if not self.params.axial_stick and (stop == 0.0 or g.xdot == 0.0 or not self.params.allow_rolling):
            return along
        if self.params.axial_stick:
            stop = self._hold_speed
        return min(along, math.hypot(g.v_rel, g.xdot) - stop)

    def _held_slip_value(self, context, g: _Kinematics, mode: int) -> float:
        held = self.held_direction(context)
        return held[0] * g.v_rel + held[1] * g.xdot    # the slip along the held direction

    def _slip_grows_value(self, context, g: _Kinematics, mode: int) -> float:
        return self._release_speed - math.hypot(g.v_rel, g.xdot)

    def _rolling_margin_value(self, context, g: _Kinematics, mode: int) -> float:
        normal = self._normal_force(g, ROLLING)
        if self.params.axial_stick:
            return self.friction_coefficients(context)[0] * normal - math.hypot(*self._rolling_force_2d(context))
        return self.friction_coefficients(context)[0] * normal - abs(self._rolling_force(context))

    def _impact_witness(self, context):
        return self._impact_value(context, self._kinematics(context), FREE)

    def _separation_witness(self, context):
        return self._separation_value(context, self._kinematics(context), FREE)

    def _slip_witness(self, context):
        return self._slip_value(context, self._kinematics(context), self.mode(context))

    def _held_slip_witness(self, context):
        return self._held_slip_value(context, self._kinematics(context), self.mode(context))

    def _slip_grows_witness(self, context):
        return self._slip_grows_value(context, self._kinematics(context), self.mode(context))

    def _rolling_margin_witness(self, context):
        return self._rolling_margin_value(context, self._kinematics(context), ROLLING)

    # ------------------------------------------------------------------ resets
    def _contact_mode(self, context, g: _Kinematics):
        """Mode on entering contact (impact or initialization); a 2-D stick contact: (mode, held)."""
        if context.get_abstract_state(self._law_index).get_value() == "regularized":
            return REGULARIZED_CONTACT
        if self.params.axial_stick:
            speed = math.hypot(g.v_rel, g.xdot)
            if speed > self._hold_speed:
                return (SLIDING_NEGATIVE if g.v_rel < 0.0 else SLIDING_POSITIVE), ()
            if speed > 0.0:
                return self._held_slide((g.v_rel / speed, g.xdot / speed))
            holds, needed = self._friction_holds_rolling_2d(context, g)
            return (ROLLING, ()) if holds else self._slide_against(needed)
        if g.v_rel > 0.0:
            return SLIDING_POSITIVE
        if g.v_rel < 0.0:
            return SLIDING_NEGATIVE
        return self._roll_or_slide(context, g, sliding_before=None)

    def _roll_or_slide(self, context, g: _Kinematics, sliding_before) -> int:
        """Slip has stopped: roll if mu_s F_N can hold it, else the slip reverses.

        ``sliding_before`` is the sliding mode whose slip just stopped; the
        reversal is the other sliding mode. Only without one (contact made
        at exactly V_rel = 0) is the direction taken from lambda.
        """
        if not self.params.allow_rolling:
            if sliding_before is not None:
                return SLIDING_NEGATIVE if sliding_before == SLIDING_POSITIVE else SLIDING_POSITIVE
            return SLIDING_POSITIVE  # contact made at exactly V_rel = 0: either direction is consistent
        holds, needed = self._friction_holds_rolling(context, g)
        if holds:
            return ROLLING
        if sliding_before is not None:
            return SLIDING_NEGATIVE if sliding_before == SLIDING_POSITIVE else SLIDING_POSITIVE
        return self._slide_along(needed)

    def _friction_holds_rolling(self, context, g: _Kinematics) -> tuple[bool, float]:
        """(|lambda| <= mu_s F_N, lambda): can static friction hold this contact rolling, and the
        tangential force that needs (only for a contact that may roll: lambda is its input)."""
        needed = self._rolling_force(context)
        return abs(needed) <= self.friction_coefficients(context)[0] * self._normal_force(g, ROLLING), needed

    def _friction_holds_rolling_2d(self, context, g: _Kinematics) -> tuple[bool, tuple[float, float]]:
        """(|(lambda_t, lambda_x)| <= mu_s F_N, lambda): can static friction hold the 2-D stick."""
        needed = self._rolling_force_2d(context)
        return (math.hypot(*needed) <= self.friction_coefficients(context)[0] * self._normal_force(g, ROLLING),
                needed)

    @staticmethod
    def _held_slide(direction) -> tuple[int, tuple[float, float]]:
        """Sliding with the slip direction ``direction`` (unit) held: the mode by its tangential sign."""
        return (SLIDING_NEGATIVE if direction[0] < 0.0 else SLIDING_POSITIVE), (direction[0], direction[1])

    @classmethod
    def _slide_against(cls, needed) -> tuple[int, tuple[float, float]]:
        """2-D stick broken: friction saturates along lambda, so the slip starts against it (held)."""
        norm = math.hypot(needed[0], needed[1])
        if norm == 0.0:
            return SLIDING_POSITIVE, ()
        return cls._held_slide((-needed[0] / norm, -needed[1] / norm))

    @staticmethod
    def _slide_along(needed: float) -> int:
        """Friction saturates along lambda, so the slip goes against it: mode -sign(lambda).

        (Consistent when the slip speed's response to a tangential force is
        positive, i.e. for every physical structure; with the thesis torque sign
        it is not, and there the rule is a convention.)
        """
        return SLIDING_NEGATIVE if needed > 0.0 else SLIDING_POSITIVE

    def _switch(self, context, state, new_mode, held=None):
        if isinstance(new_mode, tuple):      # a 2-D stick contact's (mode, held direction)
            new_mode, held = new_mode
        state.get_mutable_abstract_state(self._mode_index).set_value(new_mode)
        if self.params.axial_stick:
            state.get_mutable_abstract_state(self._held_index).set_value(held or ())
        if self._jump_index is not None:      # the abstract mode is this contact's mode again
            state.get_mutable_discrete_state().get_mutable_vector(self._jump_index).SetFromVector(np.zeros(4))
        if self.params.chatter_fallback != "regularized":
            return
        t = context.get_time()
        recent = tuple(s for s in context.get_abstract_state(self._recent_index).get_value()
                       if s > t - self.params.chatter_window) + (t,)
        state.get_mutable_abstract_state(self._recent_index).set_value(recent)
        law = context.get_abstract_state(self._law_index).get_value()
        if law == "exact" and len(recent) > self.params.chatter_max_events:
            state.get_mutable_abstract_state(self._law_index).set_value("regularized")
            if new_mode != FREE:
                state.get_mutable_abstract_state(self._mode_index).set_value(REGULARIZED_CONTACT)
            state.get_mutable_abstract_state(self._held_index).set_value(())
            modes = MODE_NAMES[self.mode(context)] + " -> " + MODE_NAMES[new_mode]
            note = (f"contact {self.get_name()!r}: {len(recent)} mode switches within "
                    f"{self.params.chatter_window:g} s before t = {t:.9g} s (last {modes}); "
                    f"switched to the regularized law (eq. 17) for the rest of the run")
            notes = context.get_abstract_state(self._notes_index).get_value() + (note,)
            state.get_mutable_abstract_state(self._notes_index).set_value(notes)

    def _initialize_mode(self, context, state):
        if (self.params.friction_model == "exact" and self.params.allow_rolling
                and not self._lambda_port.HasValue(context)):
            raise ParameterError(
                f"contact {self.get_name()!r}: friction_model = 'exact' with allow_rolling needs its "
                f"rolling_force input connected to a rolling-capable structure (built with this "
                f"contact's node and radius)")
        g = self._kinematics(context)
        contact = min(g.penetration, g.penetration + self._damping_time * g.rdot) > 0.0
        mode = self._contact_mode(context, g) if contact else FREE
        held = ()
        if isinstance(mode, tuple):
            mode, held = mode
        state.get_mutable_abstract_state(self._mode_index).set_value(mode)
        state.get_mutable_abstract_state(self._held_index).set_value(held)

    def _on_impact(self, context, event, state):
        self._switch(context, state, self._contact_mode(context, self._kinematics(context)))

    def _on_separation(self, context, event, state):
        self._switch(context, state, FREE)

    def _on_slip_stops(self, context, event, state):
        g = self._kinematics(context)
        mode = self.mode(context)
        if self.params.axial_stick:
            speed = math.hypot(g.v_rel, g.xdot)
            if speed - self._hold_speed <= SLIDE_SIGN[mode] * g.v_rel:
                # the 2-D slip fell to slip_hold_speed: hold its direction down to the stop
                if speed > 0.0:
                    self._switch(context, state, self._held_slide((g.v_rel / speed, g.xdot / speed)))
                else:
                    holds, needed = self._friction_holds_rolling_2d(context, g)
                    self._switch(context, state, (ROLLING, ()) if holds else self._slide_against(needed))
                return
            # V_rel crossed zero while the axial slip goes on: the 2-D slip turns, no stop
            self._switch(context, state, (SLIDING_NEGATIVE if mode == SLIDING_POSITIVE else SLIDING_POSITIVE, ()))
            return
        if self.params.slip_stop_speed > 0.0 and self.params.allow_rolling and SLIDE_SIGN[mode] * g.v_rel > 0.0:
            # the 2-D slip fell to slip_stop_speed before V_rel crossed zero: roll if the
            # friction can hold it, else slide against lambda (the slip goes against the force)
            holds, needed = self._friction_holds_rolling(context, g)
            self._switch(context, state, ROLLING if holds else self._slide_along(needed))
            return
        self._switch(context, state, self._roll_or_slide(context, g, sliding_before=mode))

    def _on_held_slip_stops(self, context, event, state):
        # the slip reached zero along the held direction: stick if mu_s F_N holds it, else
        # slide on against lambda. What is left (the slip across the held direction, and
        # along it the slip the event isolation window lets through, |sdot| x window) the
        # structure removes (TimoshenkoBHA: a projection at the next step's start)
        holds, needed = self._friction_holds_rolling_2d(context, self._kinematics(context))
        self._switch(context, state, (ROLLING, ()) if holds else self._slide_against(needed))

    def _on_slip_grows(self, context, event, state):
        # the slip grew to the release speed: friction against its own direction again
        g = self._kinematics(context)
        mode = self.mode(context) if g.v_rel == 0.0 else (SLIDING_NEGATIVE if g.v_rel < 0.0 else SLIDING_POSITIVE)
        self._switch(context, state, (mode, ()))

    def _see_load_jump(self, context, discrete_state):
        """Per-step discrete update (rolling_margin_per_step): at a step start, after this instant's
        unrestricted updates (another system's switch included), a rolling stick whose |lambda|
        is past mu_s F_N breaks now: the record (1, mode, d_t, d_x) of sliding against lambda, a 2-D
        stick with that direction held (1-D: d = (0, 0), none). No write otherwise (no cache
        invalidation: results unchanged)."""
        if (context.get_abstract_state(self._mode_index).get_value() != ROLLING
                or context.get_discrete_state(self._jump_index).GetAtIndex(0) > 0.5
                or not self._lambda_port.HasValue(context)):
            return EventStatus.DidNothing()
        if self._rolling_margin_value(context, self._kinematics(context), ROLLING) >= 0.0:
            return EventStatus.DidNothing()
        mode, held = self._broken_stick(context)
        held = held or (0.0, 0.0)
        discrete_state.get_mutable_vector(self._jump_index).SetFromVector([1.0, float(mode), held[0], held[1]])
        return EventStatus.Succeeded()

    def _broken_stick(self, context) -> tuple[int, tuple]:
        """(mode, held direction) of a stick that breaks now: friction saturates along lambda, so
        the slip goes against it (a 2-D stick with that direction held; 1-D: none held)."""
        if self.params.axial_stick:
            return self._slide_against(self._rolling_force_2d(context))
        return self._slide_along(self._rolling_force(context)), ()

    def _on_rolling_breaks(self, context, event, state):
        self._switch(context, state, self._broken_stick(context))


# guard_values: per mode, the active guards' (name, value function), built once (not per call)
_GUARDS_BY_MODE = {
    FREE: (("ImpactGuard", BoreholeContact._impact_value),),
    SLIDING_POSITIVE: (("SeparationGuard", BoreholeContact._separation_value),
                       ("SlipStopsGuard", BoreholeContact._slip_value)),
    SLIDING_NEGATIVE: (("SeparationGuard", BoreholeContact._separation_value),
                       ("SlipStopsGuard", BoreholeContact._slip_value)),
    ROLLING: (("SeparationGuard", BoreholeContact._separation_value),
              ("RollingBreaksGuard", BoreholeContact._rolling_margin_value)),
    REGULARIZED_CONTACT: (("SeparationGuard", BoreholeContact._separation_value),),
}
# a 2-D stick contact sliding with its slip direction held
_GUARDS_HELD = (("SeparationGuard", BoreholeContact._separation_value),
                ("SlipStopsGuard", BoreholeContact._held_slip_value),
                ("SlipGrowsGuard", BoreholeContact._slip_grows_value))
