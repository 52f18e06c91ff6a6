"""The rotor-stator diagram: a RotorStator disk and one BoreholeContact (the stator).

::

    rotor.kinematics_node1  --> stator.node_kinematics
    stator.contact_wrench   --> rotor.wrench_node1
    stator.rolling_active   --> rotor.rolling_active
    rotor.rolling_force     --> stator.rolling_force

Fused (``build_rotor_stator(fused=True)``, what ``run_rotor_stator`` builds): the rotor computes
the contact's wrench itself, ``stator.mode_and_friction --> rotor.contact_mode_and_friction``
replaces the wrench and rolling_active wires, and a C++ MatrixGain on ``rotor.state`` feeds the
contact's kinematics (only its witnesses, step hints and outputs read them, once or twice per step).

Typical use::

    from downhole_dynamics.diagrams.rotor_stator import load_scenario, run_rotor_stator
    scenario = load_scenario().with_changes(mu=0.15)      # thesis Table 2
    res = run_rotor_stator(scenario)
    res["stator.whirl_speed"], res.events

Logged signals: ``rotor.<y|z|phi|ydot|zdot|phidot>``, ``stator.<diagnostic>``
(see ``systems.borehole_contact.DIAGNOSTIC_FIELDS``), ``energy.energy``
(rotor) and ``wall_energy.wall_energy``; the stator's mode per sample is
``res.mode_of("stator")``.

One diagram for a sweep: the friction coefficients (the contact's) and the
drive speed (the rotor's) are Context numeric parameters, so scenarios that
differ only in ``mu``, ``mu_static``, ``omega`` and the initial state run on
one built diagram, each in a fresh Context::

    built = build_rotor_stator(scenario, fused=True)     # what run_rotor_stator builds
    for mu in (0.05, 0.1):
        res = run_rotor_stator(scenario.with_changes(mu=mu), built=built)

``set_initial_conditions`` sets those parameters and the state from the
diagram's scenario; ``built.for_scenario(other)`` gives the handles for
another scenario on the same diagram (refused if it needs another structure).
``shared_rotor_stator(scenario)`` keeps one such diagram per structure in the
process (the sweeps' workers use it).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from downhole_dynamics.diagrams.shared import SharedDiagrams
from downhole_dynamics.diagrams.simulate import SimulationResults, simulate
from downhole_dynamics.friction import FrictionLaw
from downhole_dynamics.scenario import Table, read_toml
from downhole_dynamics.validation import ParameterError, check_finite, check_positive
from downhole_dynamics.systems.borehole_contact import BoreholeContact, BoreholeContactParams
from downhole_dynamics.systems.rotor_stator import STATE_FIELDS, RotorStator, RotorStatorParams, kinematics_from_state

__all__ = ["RotorStatorScenario", "RotorStatorDiagram", "load_scenario", "build_rotor_stator",
           "run_rotor_stator", "THESIS_TABLE2", "CONTACT", "DEFAULT_INTEGRATOR", "DEFAULT_ACCURACY",
           "DEFAULT_EVENT_ACCURACY", "DEFAULT_MAX_STEP", "shared_rotor_stator", "CONTEXT_PARAMETERS"]

THESIS_TABLE2 = Path(__file__).resolve().parent / "scenarios" / "thesis_table2.toml"
CONTACT = "stator"             # the contact's name: its label in results and event logs
# Integration defaults, measured against the scipy reference (reference/rotor_stator_hybrid.py,
# bench/bench_rotor_stator.py): runge_kutta5 keeps its per-step error at the requested accuracy
# (absolute for positions in m and for speeds below 1, relative above). On the fused diagram
# (run_rotor_stator's default), Table 2, mu = 0.15: 6e-8 gives the reference's 132 events, the
# rolling onset within 1e-5 s of its 7.3254 s after 130 chaotic impacts, the steady whirl within
# 2e-7 and a slip while rolling of 2.6e-9 m/s (the RK5 error's floor against the constraint
# stabilization: 5.2e-9 at 1e-7, 1.9e-9 at 5e-8); 1e-7 costs 9 % fewer evaluations. Events are
# isolated to 0.01 * event accuracy = 1e-9 s: first impact within 2e-10 s (up to 3e-9 s at a
# 1e-8 s window), 1 % more evaluations; the slip left at a slip-to-roll switch stays far below
# 1e-6 m/s.
DEFAULT_INTEGRATOR = "runge_kutta5"
DEFAULT_ACCURACY = 6e-8
DEFAULT_EVENT_ACCURACY = 1e-7
DEFAULT_MAX_STEP = 5e-3        # s
# Floor of the contact's step hints: 2 isolation windows (0.01 * event accuracy each; simulate's own
# default is 50), so the hints walk the step down to the crossing and Drake's bisection starts
# from a few windows. Measured, Table 2, mu = 0.15, 10 s: 100,898 evaluations instead of 114,401,
# 5-10 % less CPU, the same 132 events and accuracy figures (first impact within 2e-10 s).
HINT_FLOOR_WINDOWS = 2.0
# what a built diagram takes from the Context, not from its construction
CONTEXT_PARAMETERS = ("mu_kinetic", "mu_static", "omega", "initial_state")


@dataclasses.dataclass(frozen=True)
class RotorStatorScenario:
    """Everything one rotor-stator run needs (SI)."""

    rotor: RotorStatorParams
    contact: BoreholeContactParams
    initial_state: tuple          # (y, z, phi, ydot, zdot, phidot), see STATE_FIELDS
    t_final: float = 10.0
    thesis_torque_sign: bool = False

    def __post_init__(self):
        if len(self.initial_state) != len(STATE_FIELDS):
            raise ParameterError(f"initial_state = {self.initial_state!r}: give the {len(STATE_FIELDS)} values "
                                 f"{', '.join(STATE_FIELDS)}")
        state_units = ("m", "m", "rad", "m/s", "m/s", "rad/s")
        for name, value, unit in zip(STATE_FIELDS, self.initial_state, state_units):
            check_finite(f"initial_state.{name}", value, unit)
        check_positive("t_final", self.t_final, "s")
        if not isinstance(self.thesis_torque_sign, bool):       # "no" would read as true
            raise ParameterError(f"thesis_torque_sign = {self.thesis_torque_sign!r}: must be true or false")

    def with_changes(self, *, mu: float | None = None, mu_static: float | None = None,
                     omega: float | None = None, friction_model: str | None = None,
                     thesis_torque_sign: bool | None = None, t_final: float | None = None,
                     eccentricity: float | None = None) -> "RotorStatorScenario":
        """A copy with the usual study knobs changed.

        ``mu`` sets the kinetic coefficient and, unless ``mu_static`` is given,
        the static one too (the thesis runs use one constant mu). ``omega``
        sets the drive speed and the initial spin (the listing starts at
        phidot = omega).
        """
        rotor, contact, initial = self.rotor, self.contact, tuple(self.initial_state)
        if mu is not None or mu_static is not None:
            law = contact.friction
            kinetic = law.mu_kinetic if mu is None else mu
            static = mu_static if mu_static is not None else (kinetic if mu is not None else law.mu_static)
            contact = dataclasses.replace(contact, friction=dataclasses.replace(
                law, mu_kinetic=kinetic, mu_static=static))
        if friction_model is not None:
            contact = dataclasses.replace(contact, friction_model=friction_model)
        if omega is not None:
            rotor = dataclasses.replace(rotor, drive_speed=omega)
            initial = initial[:5] + (float(omega),)
        if eccentricity is not None:
            rotor = dataclasses.replace(rotor, eccentricity=eccentricity)
        return dataclasses.replace(
            self, rotor=rotor, contact=contact, initial_state=initial,
            t_final=self.t_final if t_final is None else t_final,
            thesis_torque_sign=self.thesis_torque_sign if thesis_torque_sign is None else thesis_torque_sign)


@dataclasses.dataclass
class RotorStatorDiagram:
    diagram: object
    rotor: RotorStator
    contact: BoreholeContact
    scenario: RotorStatorScenario

    def set_parameters(self, root_context):
        """The scenario's friction coefficients and drive speed into ``root_context``."""
        self.contact.set_friction(self.contact.GetMyContextFromRoot(root_context), self.scenario.contact.friction)
        self.rotor.set_drive_speed(self.rotor.GetMyContextFromRoot(root_context), self.scenario.rotor.drive_speed)

    def set_initial_conditions(self, root_context):
        """Parameters and initial state of the scenario (simulate() calls it on a fresh context)."""
        self.set_parameters(root_context)
        self.rotor.GetMyContextFromRoot(root_context).SetContinuousState(list(self.scenario.initial_state))

    def for_scenario(self, scenario: RotorStatorScenario) -> "RotorStatorDiagram":
        """The handles of this diagram for ``scenario``, which may differ only in CONTEXT_PARAMETERS."""
        if _structure(scenario) != _structure(self.scenario):
            raise ParameterError("scenario: differs from the built diagram's in more than "
                                 f"{', '.join(CONTEXT_PARAMETERS)}; build a diagram for it")
        return dataclasses.replace(self, scenario=scenario)

    def log_ports(self, energy: bool = True, contact: bool = True) -> dict:
        ports = {"rotor": self.rotor.GetOutputPort("state")}
        if contact:
            ports[CONTACT] = self.contact.GetOutputPort("diagnostics")
        if energy:
            ports["energy"] = self.rotor.GetOutputPort("energy")
            ports["wall_energy"] = self.contact.GetOutputPort("wall_energy")
        return ports


def _structure(scenario: RotorStatorScenario) -> RotorStatorScenario:
    """The scenario with its Context parameters fixed: equal for scenarios one diagram serves."""
    law = dataclasses.replace(scenario.contact.friction, mu_static=0.0, mu_kinetic=0.0)
    return dataclasses.replace(scenario, rotor=dataclasses.replace(scenario.rotor, drive_speed=0.0),
                               contact=dataclasses.replace(scenario.contact, friction=law),
                               initial_state=(0.0,) * len(STATE_FIELDS), t_final=1.0)


# late-bound: the builder is looked up per build (a test counts builds by patching it)
_SHARED = SharedDiagrams(lambda scenario: build_rotor_stator(scenario, fused=True),
                         lambda scenario: _structure(scenario))


def shared_rotor_stator(scenario: RotorStatorScenario) -> RotorStatorDiagram:
    """A (fused) diagram for ``scenario``, built once per structure in this process and then reused.

    A sweep cell calls this instead of :func:`build_rotor_stator`: a worker
    builds the diagram for its first cell and runs every later cell of the
    same structure on it, in a fresh Context with the cell's parameters.
    """
    return _SHARED(scenario)


def _take(table: Table, spec: dict) -> dict:
    """The quantities of ``spec`` (field: (key, dimension)) in SI; other keys are refused."""
    out = {field: table.quantity(name, dimension) for field, (name, dimension) in spec.items()}
    table.done()
    return out


def load_scenario(path: str | Path | None = None) -> RotorStatorScenario:
    """Read a rotor-stator scenario TOML (default: thesis Table 2)."""
    path = Path(path) if path is not None else THESIS_TABLE2
    data = Table(read_toml(path), "")
    known = ("rotor", "drive", "contact", "initial", "run")
    unknown = set(data.data) - set(known)
    if unknown:
        raise ParameterError(f"{path.name}: unknown section(s) {', '.join(sorted(unknown))}")
    missing = [name for name in known if name not in data]
    if missing:
        raise ParameterError(f"{path.name}: missing section(s) {', '.join(sorted(missing))}")
    rotor = _take(data.table("rotor"), {
        "mass": ("mass", "mass"), "polar_inertia": ("polar_inertia", "moment_of_inertia"),
        "eccentricity": ("eccentricity", "length"),
        "lateral_stiffness": ("lateral_stiffness", "stiffness"),
        "torsional_stiffness": ("torsional_stiffness", "torsional_stiffness"),
        "lateral_damping": ("lateral_damping", "damping"),
        "torsional_damping": ("torsional_damping", "torsional_damping")})
    drive = _take(data.table("drive"), {"speed": ("speed", "angular_speed")})
    contact = _take(data.table("contact"), {
        "clearance": ("clearance", "length"), "contact_radius": ("contact_radius", "length"),
        "wall_stiffness": ("wall_stiffness", "stiffness"), "contact_damping": ("contact_damping", "damping"),
        "mu_kinetic": ("mu_kinetic", "dimensionless"), "mu_static": ("mu_static", "dimensionless"),
        "stribeck_speed": ("stribeck_speed", "speed"),
        "regularization_speed": ("regularization_speed", "speed")})
    initial = _take(data.table("initial"), {
        "y": ("y", "length"), "z": ("z", "length"), "ydot": ("ydot", "speed"), "zdot": ("zdot", "speed"),
        "phi": ("phi", "angle"), "phidot": ("phidot", "angular_speed")})
    run_table = data.table("run")
    thesis_torque_sign = run_table.boolean("thesis_torque_sign", False)
    run = _take(run_table, {"t_final": ("t_final", "time")})
    check_positive("contact.stribeck_speed", contact["stribeck_speed"], "m/s")
    check_positive("contact.regularization_speed", contact["regularization_speed"], "m/s")
    law = FrictionLaw(mu_static=contact["mu_static"], mu_kinetic=contact["mu_kinetic"],
                      stribeck_decay=1.0 / contact["stribeck_speed"],
                      regularization_steepness=1.0 / contact["regularization_speed"])
    return RotorStatorScenario(
        rotor=RotorStatorParams(drive_speed=drive["speed"], **rotor),
        contact=BoreholeContactParams(clearance=contact["clearance"], contact_radius=contact["contact_radius"],
                                      wall_stiffness=contact["wall_stiffness"],
                                      contact_damping=contact["contact_damping"], friction=law),
        initial_state=tuple(initial[name] for name in STATE_FIELDS),
        t_final=run["t_final"], thesis_torque_sign=thesis_torque_sign)


def build_rotor_stator(scenario: RotorStatorScenario, *, fused: bool = False) -> RotorStatorDiagram:
    """Wire the rotor and its stator contact; returns the diagram and both systems.

    ``fused``: the rotor computes the contact's wrench inside its own derivatives
    (RotorStator ``fused_contact``, from the contact's mode and friction and its
    ``wrench`` function) instead of reading its ``contact_wrench`` port: the same dynamics
    (tests/test_rotor_stator_events.py checks derivatives and events equal) in one Python
    callback per evaluation instead of two. The contact keeps its modes, witnesses and outputs.
    """
    builder = DiagramBuilder()
    contact_params = scenario.contact
    if scenario.thesis_torque_sign:  # no exact rolling with the thesis sign (see RotorStator)
        contact_params = dataclasses.replace(contact_params, allow_rolling=False)
    rolling = contact_params.friction_model == "exact" and contact_params.allow_rolling
    contact = BoreholeContact(contact_params, name=CONTACT)
    rotor = builder.AddSystem(RotorStator(
        scenario.rotor, rolling_contacts=[(1, contact_params.contact_radius)] if rolling else [],
        thesis_torque_sign=scenario.thesis_torque_sign, fused_contact=contact if fused else None))
    builder.AddSystem(contact)
    if fused:
        # only the contact's witnesses, step hints and outputs read the kinematics (per step,
        # never inside a derivative): a C++ MatrixGain on the state port gives them without a
        # Python callback
        kinematics = builder.AddSystem(MatrixGain(kinematics_from_state()))
        kinematics.set_name("rotor_kinematics")
        builder.Connect(rotor.GetOutputPort("state"), kinematics.get_input_port())
        builder.Connect(kinematics.get_output_port(), contact.GetInputPort("node_kinematics"))
    else:
        # the derivatives read the contact's wrench, computed from these kinematics: they come
        # from the rotor's time-aware kinematics_node1, not a MatrixGain on the xc-only state
        # port, which still holds the rejected step's last stage when Drake retries a step
        # (RotorStator.__init__; the drift of issue 18: 136 events instead of 132)
        builder.Connect(rotor.GetOutputPort("kinematics_node1"), contact.GetInputPort("node_kinematics"))
    if fused:
        builder.Connect(contact.GetOutputPort("mode_and_friction"), rotor.GetInputPort("contact_mode_and_friction"))
    else:
        builder.Connect(contact.GetOutputPort("contact_wrench"), rotor.GetInputPort("wrench_node1"))
        if rolling:
            builder.Connect(contact.GetOutputPort("rolling_active"), rotor.GetInputPort("rolling_active"))
    if rolling:
        builder.Connect(rotor.GetOutputPort("rolling_force"), contact.GetInputPort("rolling_force"))
    diagram = builder.Build()
    diagram.set_name("rotor_stator")
    return RotorStatorDiagram(diagram, rotor, contact, scenario)


def run_rotor_stator(scenario: RotorStatorScenario, *, accuracy: float = DEFAULT_ACCURACY,
                     event_accuracy: float = DEFAULT_EVENT_ACCURACY,
                     max_step_size: float = DEFAULT_MAX_STEP, log_period: float = 0.0,
                     integrator: str = DEFAULT_INTEGRATOR, progress: bool | None = None,
                     max_events_per_second: float | None = 2000.0, log_energy: bool = True,
                     log_contact: bool = True, built: RotorStatorDiagram | None = None, fused: bool = True,
                     **kwargs) -> SimulationResults:
    """Build and run one scenario; ``kwargs`` go to :func:`diagrams.simulate.simulate`.

    ``built``: run on this diagram (a fresh Context with the scenario's
    parameters) instead of building one; it may differ from ``scenario`` only
    in CONTEXT_PARAMETERS. ``log_energy=False`` leaves out the ``energy`` and
    ``wall_energy`` signals (two Python port evaluations per sample, ~4 % of a
    run) when they are not used; ``log_contact=False`` the contact's ``diagnostics`` too
    (the rotor's state alone, ~8 % less).

    ``fused`` (build_rotor_stator) only changes how fast the same dynamics run (measured,
    Table 2, mu = 0.15, 10 s, side by side at these defaults: composed 100,968 evaluations and
    2.2-2.3 s CPU, fused 100,807 and 1.2-1.4 s (three interleaved rounds); both the reference's 132 events, within 5e-10 s
    of each other). ``built`` keeps the structure it was built with. ``crossing_prediction=True`` (simulate) does not pay here: 99,302 evaluations
    instead of 114,401, but its per-step guard evaluations cost as much (2.1-2.2 s CPU).
    """
    built = build_rotor_stator(scenario, fused=fused) if built is None else built.for_scenario(scenario)
    kwargs.setdefault("min_hinted_step", HINT_FLOOR_WINDOWS * 1e-2 * event_accuracy)
    return simulate(built.diagram, scenario.t_final, set_initial_conditions=built.set_initial_conditions,
                    log=built.log_ports(energy=log_energy, contact=log_contact), log_period=log_period,
                    integrator=integrator,
                    accuracy=accuracy, event_accuracy=event_accuracy, max_step_size=max_step_size,
                    progress=progress, max_events_per_second=max_events_per_second, **kwargs)
