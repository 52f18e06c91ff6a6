"""The 2-DOF axial-torsional drilling diagram (thesis methodology step 2).

::

    TopDrive --drive_torque, hook_load--> AxialTorsionalString --bit_kinematics, spin_mode--> bit
       ^                                    ^   |                                         |
       +------------ string_top ------------+   +<------ bit_wrench, torque_capacity -----+

``bit`` is a :class:`systems.pdc_bit.PdcBit` or a :class:`systems.stribeck_bit.StribeckBit`.

Usage::

    from downhole_dynamics.diagrams.axial_torsional import load_scenario, run_axial_torsional
    scenario = load_scenario(bit="pdc").with_changes(rpm=60, wob=80e3)
    res = run_axial_torsional(scenario, t_final=20.0)
    res["bit_state.phidot"], res["bit.wob"], res.events

Logged signals (``label.column``): ``table.angle/speed``, ``drive.torque``,
``bit_state.x/phi/xdot/phidot``, ``bit_torque.torque`` (rock torque on the
bit, the reaction while stuck), ``spin_mode.direction``, ``bit.*`` (the bit's
``bit_loads``), ``energy.kinetic/dissipation_rate`` (string),
``pipe.spring/table_kinetic/dissipation_rate``, ``motor.torque/power``.
Modes: ``bit_spin`` (sliding_positive / stuck / sliding_negative) and ``bit``
(on_bottom / off_bottom).

``fused=True`` (PDC bit) builds the same model as one LeafSystem
(:mod:`downhole_dynamics.systems.fused_axial_torsional`): the same kernels, the
same signals, events and trajectory, about twice as fast per step; for long
runs and maps. The composed diagram stays the way models are built and extended.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from pydrake.systems.framework import DiagramBuilder

from downhole_dynamics.diagrams.shared import SharedDiagrams
from downhole_dynamics.diagrams.simulate import SimulationResults, simulate
from downhole_dynamics import units
from downhole_dynamics.bit_rock import PdcBitParams, StribeckBitParams, StribeckFriction
from downhole_dynamics.scenario import Table, read_fields, read_toml
from downhole_dynamics.validation import ParameterError, check_choice, check_positive, check_range
from downhole_dynamics.systems.lumped_string import AxialTorsionalString, AxialTorsionalStringParams
from downhole_dynamics.systems.pdc_bit import PdcBit
from downhole_dynamics.systems.stribeck_bit import StribeckBit
from downhole_dynamics.systems.top_drive import TopDrive, TopDriveParams

__all__ = ["AxialTorsionalScenario", "AxialTorsionalDiagram", "FusedAxialTorsionalDiagram", "load_scenario",
           "build_axial_torsional", "shared_axial_torsional", "add_axial_torsional", "add_drive_and_bit", "connect_state_output",
           "read_bit", "read_top_drive", "OperatingPoint", "run_axial_torsional", "DEFAULT_SCENARIO", "BITS"]

DEFAULT_SCENARIO = Path(__file__).resolve().parent / "scenarios" / "thesis_axial_torsional.toml"
BITS = ("pdc", "stribeck")
STARTS = ("steady", "rest")


class OperatingPoint:
    """Operating-point views and changes shared by the lumped scenarios (frozen
    dataclasses with ``top_drive`` and ``bit`` fields)."""

    @property
    def speed(self) -> float:
        return self.top_drive.speed

    @property
    def applied_load(self) -> float:
        return self.top_drive.hook_load

    def with_changes(self, *, rpm: float | None = None, wob: float | None = None, **changes):
        """A copy at rotary speed ``rpm`` (rev/min) and static load ``wob`` (N), the set-point
        weight on bit W0 (the Stribeck ROP law reads the same W0), with any other fields
        ``changes`` replaced (SI)."""
        top, bit = changes.pop("top_drive", self.top_drive), changes.pop("bit", self.bit)
        if rpm is not None:
            top = dataclasses.replace(top, speed=units.rpm_to_rad_s(check_positive("rpm", rpm, "rpm")))
        if wob is not None:
            top = dataclasses.replace(top, hook_load=check_positive("wob", wob, "N"))
            if isinstance(bit, StribeckBitParams):
                bit = dataclasses.replace(bit, applied_load=wob)
        return dataclasses.replace(self, top_drive=top, bit=bit, **changes)


@dataclasses.dataclass(frozen=True)
class AxialTorsionalScenario(OperatingPoint):
    """Everything a 2-DOF run needs, in SI. ``with_changes(rpm=, wob=)`` changes the operating point."""

    bit_kind: str
    bit: PdcBitParams | StribeckBitParams
    string: AxialTorsionalStringParams
    top_drive: TopDriveParams
    start: str = "steady"
    speed_ratio: float = 1.0
    max_step: float = 2e-3
    accuracy: float = 1e-9

    def __post_init__(self):
        check_choice("bit", self.bit_kind, BITS)
        expected = PdcBitParams if self.bit_kind == "pdc" else StribeckBitParams
        if not isinstance(self.bit, expected):
            raise ParameterError(f"bit parameters {type(self.bit).__name__} do not match bit = {self.bit_kind!r}")
        check_choice("initial.start", self.start, STARTS)
        check_range("initial.speed_ratio", self.speed_ratio, 0.0, 10.0)
        check_positive("simulation.max_step", self.max_step, "s")
        check_positive("simulation.accuracy", self.accuracy)


# ---------------------------------------------------------------------------- scenario files
_FRICTION = {name: "dimensionless" for name in ("mu0", "alpha", "beta", "gamma", "nu")}
_PDC = {"radius": "length", "cutting_inclination": "dimensionless", "wear_flat_factor": "dimensionless",
        "intrinsic_specific_energy": "pressure", "contact_stress": "pressure", "wear_flat_length": "length"}
_STRIBECK = {"formation_stiffness": "stiffness", "surface_amplitude": "length", "radius": "length",
             "rop_gain": "dimensionless", "rop_offset": "speed"}
_STRING = {"axial_mass": "mass", "spin_inertia": "moment_of_inertia", "axial_damping": "damping",
           "spin_damping": "torsional_damping"}
_TOP_DRIVE = {"speed": "angular_speed", "pipe_stiffness": "torsional_stiffness",
              "pipe_damping": "torsional_damping", "hook_load": "force"}
_TOP_DRIVE_OPTIONAL = {"table_inertia": "moment_of_inertia", "proportional_gain": "torsional_damping",
                       "integral_gain": "torsional_stiffness", "soft_torque_impedance": "torsional_damping",
                       "soft_torque_frequency": "angular_speed", "motor_torque_limit": "torque"}


def read_top_drive(table: Table) -> TopDriveParams:
    """The ``[top_drive]`` section of a lumped scenario (speed, pipe spring and damper, hook load;
    optionally the controller and its gains)."""
    return TopDriveParams(**read_fields(table, _TOP_DRIVE, _TOP_DRIVE_OPTIONAL,
                                            plain={"damping_reference": "string", "controller": "string"}))


def read_bit(kind: str, table: Table, applied_load: float) -> PdcBitParams | StribeckBitParams:
    """The ``[bit]`` section of a lumped scenario (and its ``[bit.friction]``) as the parameters of
    bit ``kind`` ("pdc" or "stribeck"); ``applied_load`` (N) is the Stribeck ROP law's W0."""
    friction = StribeckFriction(**read_fields(table.table("friction", {}), _FRICTION, plain={"regularization": "string"}))
    if kind == "pdc":
        values = read_fields(table, _PDC, {"tilt": "angle"}, plain={"blades": "integer", "profile_nodes": "integer"})
        return PdcBitParams(friction=friction, **values)
    values = read_fields(table, _STRIBECK, {"tilt": "angle"}, plain={"lobes": "integer"})
    return StribeckBitParams(friction=friction, applied_load=applied_load, **values)


def load_scenario(path: str | Path | None = None, bit: str | None = None, *,
                  study: bool = False) -> AxialTorsionalScenario:
    """Read a 2-DOF scenario file (default: the thesis values).

    ``bit`` overrides the file's ``bit``. ``study = True`` applies the file's
    ``[stick_slip_study]`` mud and axial damping (see the scenario file for why)."""
    path = Path(path) if path is not None else DEFAULT_SCENARIO
    data = Table(read_toml(path), "")
    written = data.string("bit", "pdc") if "bit" in data else "pdc"
    kind = bit if bit is not None else written
    check_choice("bit", kind, BITS)
    if kind not in data:
        raise ParameterError(f"{path}: no [{kind}] section for bit = {kind!r}")
    section = data.table(kind)
    for other in BITS:
        if other != kind and other in data:
            data.table(other)                  # the other bit's tables: checked to be tables, not read
    top_drive = read_top_drive(section.table("top_drive"))
    string = AxialTorsionalStringParams(**read_fields(section.table("string"), _STRING))
    params = read_bit(kind, section.table("bit"), top_drive.hook_load)
    section.done()
    study_table = data.table("stick_slip_study", {})
    spin = study_table.quantity(f"{kind}_spin_damping", "torsional_damping", default=None)
    axial = study_table.quantity(f"{kind}_axial_damping", "damping", default=None)
    for other in BITS:                         # the other bit's study values are read (checked) and unused
        if other != kind:
            study_table.quantity(f"{other}_spin_damping", "torsional_damping", default=None)
            study_table.quantity(f"{other}_axial_damping", "damping", default=None)
    study_table.done()
    if study:
        if spin is None:
            raise ParameterError(f"stick_slip_study.{kind}_spin_damping: missing (give it with a unit, "
                                 f"e.g. {kind}_spin_damping_N_m_s_rad)")
        string = dataclasses.replace(string, spin_damping=spin,
                                     axial_damping=string.axial_damping if axial is None else axial)
    initial = data.table("initial", {})
    simulation = data.table("simulation", {})
    scenario = AxialTorsionalScenario(
        bit_kind=kind, bit=params, string=string, top_drive=top_drive,
        start=initial.string("start", "steady"),
        speed_ratio=initial.quantity("speed_ratio", "dimensionless", default=1.0),
        max_step=simulation.quantity("max_step", "time", default=2e-3),
        accuracy=simulation.quantity("accuracy", "dimensionless", default=1e-9))
    initial.done()
    simulation.done()
    data.where = str(path)
    data.done()
    return scenario


# ---------------------------------------------------------------------------- diagram
@dataclasses.dataclass
class AxialTorsionalDiagram:
    """The built diagram and handles to its systems."""

    scenario: AxialTorsionalScenario
    diagram: object
    top_drive: TopDrive
    string: AxialTorsionalString
    bit: PdcBit | StribeckBit

    def log_ports(self) -> dict:
        return {
            "table": self.top_drive.GetOutputPort("rotary_table"),
            "drive": self.top_drive.GetOutputPort("drive_torque"),
            "pipe": self.top_drive.GetOutputPort("energy"),
            "motor": self.top_drive.GetOutputPort("motor"),
            "bit_state": self.string.GetOutputPort("state"),
            "bit_torque": self.string.GetOutputPort("bit_torque"),
            "spin_mode": self.string.GetOutputPort("spin_mode"),
            "energy": self.string.GetOutputPort("energy"),
            "bit": self.bit.GetOutputPort("bit_loads"),
        }

    def for_scenario(self, scenario: AxialTorsionalScenario) -> "AxialTorsionalDiagram":
        """The handles of this diagram for ``scenario``, which may differ from the built one only in
        the Context parameters (set speed, W0) and the initial conditions."""
        if _structure(scenario) != _structure(self.scenario):
            raise ParameterError("scenario: differs from the built diagram's in more than the rotary speed, "
                                 "the WOB and the initial conditions; build a diagram for it")
        return dataclasses.replace(self, scenario=scenario)

    def steady_state(self) -> dict:
        """Closed-form steady drilling at the scenario's speed and load (no stick-slip):
        depth of cut, ROP, WOB, TOB and the pipe windup that drives it."""
        s = self.scenario
        omega, load = s.speed, s.applied_load
        if s.bit_kind == "pdc":
            state = s.bit.steady_state(load, omega, s.string.axial_damping)
        else:
            b = s.bit
            depth = float(b.depth_of_cut(omega))
            tob = load * b.radius * (float(b.friction.coefficient(omega)) + math.sqrt(depth / b.radius))
            state = {"depth_of_cut": depth, "rop": float(b.rop(omega)), "wob": load, "tob": tob}
        drive = state["tob"] + s.string.spin_damping * omega
        ground = s.top_drive.pipe_damping if s.top_drive.damping_reference == "ground" else 0.0
        state["drive_torque"] = drive
        state["windup"] = (drive + ground * omega) / s.top_drive.pipe_stiffness
        return state

    def initial_conditions(self):
        """``set_initial_conditions`` for :func:`simulate`: steady drilling with the bit at
        ``speed_ratio`` times the table speed, or (``start = "rest"``) the bit at rest on
        bottom under W0 with the pipe relaxed and the table turning."""
        s = self.scenario
        steady = self.steady_state()

        def setup(root):
            top = self.top_drive.GetMyContextFromRoot(root)
            string = self.string.GetMyContextFromRoot(root)
            bit = self.bit.GetMyContextFromRoot(root)
            if s.start == "steady":
                windup, speed, rop = steady["windup"], s.speed_ratio * s.speed, steady["rop"]
                depth = steady["depth_of_cut"]
            else:
                windup, speed, rop = 0.0, 0.0, 0.0
                depth = None
            # the operating point lives in the Context (a reused diagram serves every cell of a map)
            self.top_drive.set_operating_point(top, s.top_drive.speed, s.top_drive.hook_load)
            if s.bit_kind == "stribeck":
                self.bit.set_applied_load(bit, s.bit.applied_load)
            self.top_drive.set_table(top, angle=windup)
            if s.bit_kind == "pdc":
                if depth is None:   # at rest the wear flats and the cutting face carry W0
                    depth = (s.applied_load - s.bit.wear_flat_force) / s.bit.cutting_force_per_depth
                x0, xdot0 = 0.0, rop
                self.bit.set_steady_drilling(bit, angle=0.0, position=0.0, depth_of_cut=depth)
            else:
                x0, xdot0 = s.applied_load / s.bit.formation_stiffness, 0.0
            string.SetContinuousState([x0, 0.0, xdot0, speed])
        return setup


def _structure(scenario: AxialTorsionalScenario) -> AxialTorsionalScenario:
    """The scenario with its Context parameters and initial conditions fixed: equal for the
    scenarios one built (composed) diagram serves."""
    top = dataclasses.replace(scenario.top_drive, speed=0.0, hook_load=0.0)
    bit = dataclasses.replace(scenario.bit, applied_load=0.0) if scenario.bit_kind == "stribeck" else scenario.bit
    return dataclasses.replace(scenario, top_drive=top, bit=bit, start="steady", speed_ratio=1.0)


# late-bound: the builder is looked up per build
_SHARED = SharedDiagrams(lambda scenario: build_axial_torsional(scenario), lambda scenario: _structure(scenario))


def shared_axial_torsional(scenario: AxialTorsionalScenario) -> AxialTorsionalDiagram:
    """A composed diagram for ``scenario``, built once per structure in this process and then
    reused: a map's worker builds for its first cell and runs every later cell of the same
    structure on it, in a fresh Context with the cell's speed and WOB."""
    return _SHARED(scenario)


def connect_state_output(builder: DiagramBuilder, string, port_name: str, input_port) -> None:
    """Connect the state output ``port_name`` of ``string`` to ``input_port``. Directly, not
    through a C++ MatrixGain on the string's ``state`` port (one Python callback fewer per
    evaluation, as this did before): these kinematics become the bit's and the wall's forces,
    and an xc-only cache hands RK5's rejected last stage to the retry (CONTRIBUTING; the
    string's ports depend on time as well)."""
    builder.Connect(string.GetOutputPort(port_name), input_port)


def add_drive_and_bit(builder: DiagramBuilder, scenario, string, kinematics_port: str):
    """Add the top drive and the bit of ``scenario`` and wire them to ``string`` (a lumped
    string: ports string_top, drive_torque, hook_load, spin_mode, bit_wrench, torque_capacity
    and the bit node's kinematics ``kinematics_port``). Returns (top drive, bit)."""
    top = builder.AddSystem(TopDrive(scenario.top_drive))
    top.set_name("top_drive")
    bit = builder.AddSystem(PdcBit(scenario.bit) if scenario.bit_kind == "pdc" else StribeckBit(scenario.bit))
    bit.set_name("bit")
    connect_state_output(builder, string, "string_top", top.GetInputPort("string_top"))
    builder.Connect(top.GetOutputPort("drive_torque"), string.GetInputPort("drive_torque"))
    builder.Connect(top.GetOutputPort("hook_load"), string.GetInputPort("hook_load"))
    connect_state_output(builder, string, kinematics_port, bit.GetInputPort("node_kinematics"))
    builder.Connect(string.GetOutputPort("spin_mode"), bit.GetInputPort("spin_mode"))
    builder.Connect(bit.GetOutputPort("bit_wrench"), string.GetInputPort("bit_wrench"))
    builder.Connect(bit.GetOutputPort("torque_capacity"), string.GetInputPort("torque_capacity"))
    return top, bit


def add_axial_torsional(builder: DiagramBuilder, scenario: AxialTorsionalScenario) -> AxialTorsionalDiagram:
    """Add top drive, 2-DOF string and bit to ``builder`` and wire them (``diagram`` is None
    until the caller builds; use this to attach more systems to the same diagram)."""
    string = builder.AddSystem(AxialTorsionalString(scenario.string, label="bit_spin"))
    string.set_name("string")
    top, bit = add_drive_and_bit(builder, scenario, string, "bit_kinematics")
    return AxialTorsionalDiagram(scenario, None, top, string, bit)


@dataclasses.dataclass
class FusedAxialTorsionalDiagram(AxialTorsionalDiagram):
    """The same model as one LeafSystem (:class:`systems.fused_axial_torsional.FusedAxialTorsional`):
    ``top_drive``, ``string`` and ``bit`` are all that system. Same logged signals and modes."""

    def log_ports(self) -> dict:
        system = self.string
        return {label: system.GetOutputPort(port) for port, label in self.LOGGED.items()}

    def for_scenario(self, scenario: AxialTorsionalScenario) -> "FusedAxialTorsionalDiagram":
        """The fused system holds its parameters itself: only the initial conditions may differ."""
        if dataclasses.replace(scenario, start="steady", speed_ratio=1.0) != dataclasses.replace(
                self.scenario, start="steady", speed_ratio=1.0):
            raise ParameterError("scenario: a fused diagram serves only its own scenario (other initial "
                                 "conditions allowed); build one for it")
        return dataclasses.replace(self, scenario=scenario)

    # the log_ports() labels and the system's ports they read
    LOGGED = {"rotary_table": "table", "drive_torque": "drive", "pipe_energy": "pipe", "motor": "motor",
              "state": "bit_state", "bit_torque": "bit_torque", "spin_mode": "spin_mode",
              "string_energy": "energy", "bit_loads": "bit"}

    def log_all_port(self):
        """One port with every signal of :meth:`log_ports` (one callback per logged sample);
        :meth:`split_logged` turns its columns into the same named signals."""
        return self.string.GetOutputPort("logged")

    def split_logged(self, results: SimulationResults, name: str = "logged") -> SimulationResults:
        data = results.signals.pop(name)
        column = 0
        for port in self.string.logged_ports:
            label = self.LOGGED[port]
            fields = self.string.output_fields[port]
            block = data[:, column:column + len(fields)]
            results.signals[label] = block
            for j, field in enumerate(fields):
                results.signals.pop(f"{name}.{port}.{field}", None)
                results.signals[f"{label}.{field}"] = block[:, j]
            column += len(fields)
        return results

    def initial_conditions(self):
        """As :meth:`AxialTorsionalDiagram.initial_conditions`, on the one system."""
        s, system = self.scenario, self.string
        steady = self.steady_state()

        def setup(root):
            context = system.GetMyContextFromRoot(root)
            if s.start == "steady":
                windup, speed, rop = steady["windup"], s.speed_ratio * s.speed, steady["rop"]
                depth = steady["depth_of_cut"]
            else:   # at rest the wear flats and the cutting face carry W0
                windup, speed, rop = 0.0, 0.0, 0.0
                depth = (s.applied_load - s.bit.wear_flat_force) / s.bit.cutting_force_per_depth
            system.set_table(context, angle=windup)
            system.set_steady_drilling(context, angle=0.0, position=0.0, depth_of_cut=depth)
            system.set_string(context, 0.0, 0.0, rop, speed)
        return setup


def build_axial_torsional(scenario: AxialTorsionalScenario, *, fused: bool = False) -> AxialTorsionalDiagram:
    """Wire top drive, 2-DOF string and bit into a diagram. ``fused = True`` (PDC bit only)
    builds the same model as one LeafSystem evaluating everything in one callback
    (:class:`FusedAxialTorsionalDiagram`; several times cheaper per step, same events)."""
    if fused:
        if scenario.bit_kind != "pdc":
            raise ParameterError(f"fused = True: only the PDC bit has a fused system (bit = {scenario.bit_kind!r})")
        from downhole_dynamics.systems.fused_axial_torsional import FusedAxialTorsional
        builder = DiagramBuilder()
        system = builder.AddSystem(FusedAxialTorsional(scenario.string, scenario.top_drive, scenario.bit))
        system.set_name("drilling")
        return FusedAxialTorsionalDiagram(scenario, builder.Build(), system, system, system)
    builder = DiagramBuilder()
    model = add_axial_torsional(builder, scenario)
    model.diagram = builder.Build()
    return model


def max_step_for(scenario: AxialTorsionalScenario, speed_factor: float = 4.0) -> float:
    """Step bound: the scenario's, and for a PDC bit at most a blade pitch at
    ``speed_factor`` times the table speed (slip phases reach ~3x, thesis)."""
    step = scenario.max_step
    if scenario.bit_kind == "pdc":
        step = min(step, scenario.bit.pitch / (speed_factor * abs(scenario.speed)))
    return step


HINT_FLOOR_WINDOWS = 2.0


def hint_floor(event_accuracy: float) -> float:
    """The step hints' floor for the 2-DOF runs: HINT_FLOOR_WINDOWS of Drake's isolation
    window (1e-2 x event accuracy, s). Measured on the 40 rpm / 100 kN PDC run against
    simulate()'s default of 50 windows: 25 % fewer steps at accuracy 1e-3, 21 % at 1e-4,
    9 % at 1e-6, the same first lift-off time and bit speed to the digits reported."""
    return HINT_FLOOR_WINDOWS * 1e-2 * event_accuracy


def run_axial_torsional(scenario: AxialTorsionalScenario, t_final: float, *,
                             log_period: float = 0.0, progress: bool | None = None, fused: bool = False,
                             built: AxialTorsionalDiagram | None = None,
                             **simulate_options) -> SimulationResults:
    """Build and run a 2-DOF scenario; returns :class:`diagrams.simulate.SimulationResults`.
    ``fused``: see :func:`build_axial_torsional`. ``built``: a composed diagram to run on
    (:func:`shared_axial_torsional`; it serves every scenario of the same structure)."""
    if built is not None and fused:
        raise ParameterError("built and fused: a shared diagram is a composed one; give one of them")
    model = built.for_scenario(scenario) if built is not None else build_axial_torsional(scenario, fused=fused)
    options = {"accuracy": scenario.accuracy, "max_step_size": max_step_for(scenario)}
    options.update(simulate_options)
    if "min_hinted_step" not in options:
        options["min_hinted_step"] = hint_floor(options.get("event_accuracy") or options["accuracy"])
    if fused:
        results = simulate(model.diagram, t_final, set_initial_conditions=model.initial_conditions(),
                           log={"logged": model.log_all_port()}, log_period=log_period, progress=progress,
                           **options)
        return model.split_logged(results)
    return simulate(model.diagram, t_final, set_initial_conditions=model.initial_conditions(),
                    log=model.log_ports(), log_period=log_period, progress=progress, **options)
