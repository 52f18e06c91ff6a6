"""The 4-DOF single-rotor drilling diagram (thesis methodology step 3).

::

    TopDrive --drive_torque, hook_load--> SingleRotor --node_kinematics--> bit, wall (BoreholeContact)
       ^                                   ^  ^  ^  |--spin_mode------> bit
       +----------- string_top ------------+  |  |  +--rolling_force--> wall
               bit_wrench, torque_capacity ---+  +--- contact_wrench, rolling_active (wall)

The bit (PDC or Stribeck), the exact stick at the bit and the wall contact
with exact sliding / rolling modes (issue 3's BoreholeContact) act on one
rigid rotor with axial, lateral and spin motion.

Usage::

    from downhole_dynamics.diagrams.single_rotor import load_single_rotor, run_single_rotor
    scenario = load_single_rotor(study=True).with_changes(rpm=60, wob=80e3)
    res = run_single_rotor(scenario, t_final=10.0)
    res["rotor.y"], res["wall.whirl_speed"], res.events

Logged signals: ``table.*``, ``drive.torque``, ``rotor.<x|y|z|phi|xdot|ydot|zdot|phidot>``,
``bit_torque.torque``, ``bit.*`` (bit_loads), ``energy.*`` (rotor), ``wall.*``
(contact diagnostics), ``wall_energy.wall_energy``. Modes: ``bit_spin``,
``bit``, ``wall``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from pydrake.systems.framework import DiagramBuilder

from downhole_dynamics.diagrams.axial_torsional import (BITS, OperatingPoint, add_drive_and_bit, connect_state_output,
                                                      read_bit, read_top_drive)
from downhole_dynamics.diagrams.simulate import SimulationResults, simulate
from downhole_dynamics.scenario import Table, read_fields, read_toml
from downhole_dynamics.bit_rock import PdcBitParams, StribeckBitParams
from downhole_dynamics.friction import FrictionLaw
from downhole_dynamics.validation import ParameterError, check_choice, check_nonnegative, check_positive, check_range
from downhole_dynamics.systems.borehole_contact import BoreholeContact, BoreholeContactParams
from downhole_dynamics.systems.single_rotor import SingleRotor, SingleRotorParams
from downhole_dynamics.systems.pdc_bit import PdcBit
from downhole_dynamics.systems.stribeck_bit import StribeckBit
from downhole_dynamics.systems.top_drive import TopDrive, TopDriveParams

__all__ = ["SingleRotorScenario", "SingleRotorDiagram", "load_single_rotor", "build_single_rotor",
           "run_single_rotor", "SINGLE_ROTOR_SCENARIO", "WALL"]

SINGLE_ROTOR_SCENARIO = Path(__file__).resolve().parent / "scenarios" / "thesis_single_rotor.toml"
WALL = "wall"      # the contact's name: its label in results and event logs

_ROTOR = {"lateral_mass": "mass", "axial_mass": "mass", "polar_inertia": "moment_of_inertia",
          "lateral_stiffness": "stiffness", "lateral_damping": "damping", "axial_damping": "damping",
          "spin_damping": "torsional_damping", "eccentricity": "length"}
_CONTACT = {"clearance": "length", "contact_radius": "length", "wall_stiffness": "stiffness",
            "contact_damping": "damping", "mu_static": "dimensionless", "mu_kinetic": "dimensionless",
            "stribeck_decay": "dimensionless"}


@dataclasses.dataclass(frozen=True)
class SingleRotorScenario(OperatingPoint):
    """Everything a 4-DOF run needs, in SI. ``contact = None`` runs without a wall."""

    bit_kind: str
    bit: PdcBitParams | StribeckBitParams
    rotor: SingleRotorParams
    contact: BoreholeContactParams | None
    top_drive: TopDriveParams
    start: str = "steady"
    speed_ratio: float = 1.0
    lateral_offset: float = 0.0
    max_step: float = 2e-3
    accuracy: float = 1e-6

    def __post_init__(self):
        check_choice("bit", self.bit_kind, BITS)
        check_choice("initial.start", self.start, ("steady", "rest"))
        check_range("initial.speed_ratio", self.speed_ratio, 0.0, 10.0)
        check_nonnegative("initial.lateral_offset", self.lateral_offset, "m")
        if self.contact is not None and self.lateral_offset >= self.contact.clearance:
            raise ParameterError(f"initial.lateral_offset = {self.lateral_offset:g} m: must be < the clearance "
                                 f"{self.contact.clearance:g} m (start off the wall)")
        check_positive("simulation.max_step", self.max_step, "s")
        check_positive("simulation.accuracy", self.accuracy)


def load_single_rotor(path: str | Path | None = None, *, study: bool = False) -> SingleRotorScenario:
    """Read a 4-DOF scenario file (default: thesis values, see the file's header).
    ``study = True`` applies its ``[study]`` mud and axial damping."""
    path = Path(path) if path is not None else SINGLE_ROTOR_SCENARIO
    data = read_toml(path)
    top_drive = read_top_drive(Table(data.pop("top_drive"), "top_drive"))
    bit_table = dict(data.pop("bit"))
    kind = bit_table.pop("kind", "pdc")
    check_choice("bit.kind", kind, BITS)
    bit = read_bit(kind, Table(bit_table, "bit"), top_drive.hook_load)
    rotor_values = read_fields(Table(data.pop("rotor"), "rotor"), _ROTOR)
    study_values = read_fields(Table(data.pop("study", {}), "study"), {}, {"spin_damping": "torsional_damping",
                                                               "axial_damping": "damping"})
    if study:
        rotor_values.update(study_values)
    contact = None
    if "contact" in data:
        c = read_fields(Table(data.pop("contact"), "contact"), _CONTACT)
        contact = BoreholeContactParams(
            clearance=c["clearance"], contact_radius=c["contact_radius"], wall_stiffness=c["wall_stiffness"],
            contact_damping=c["contact_damping"],
            friction=FrictionLaw(mu_static=c["mu_static"], mu_kinetic=c["mu_kinetic"],
                                 stribeck_decay=c["stribeck_decay"]))
    initial = read_fields(Table(data.pop("initial", {}), "initial"), {}, {"speed_ratio": "dimensionless",
                                                             "lateral_offset": "length"}, plain={"start": "string"})
    simulation = read_fields(Table(data.pop("simulation", {}), "simulation"), {}, {"max_step": "time",
                                                                      "accuracy": "dimensionless"})
    Table(data, str(path), consume=True).done()
    return SingleRotorScenario(bit_kind=kind, bit=bit, rotor=SingleRotorParams(**rotor_values),
                               contact=contact, top_drive=top_drive, **initial, **simulation)


@dataclasses.dataclass
class SingleRotorDiagram:
    scenario: SingleRotorScenario
    diagram: object
    top_drive: TopDrive
    rotor: SingleRotor
    bit: PdcBit | StribeckBit
    wall: BoreholeContact | None

    def log_ports(self) -> dict:
        ports = {
            "table": self.top_drive.GetOutputPort("rotary_table"),
            "drive": self.top_drive.GetOutputPort("drive_torque"),
            "pipe": self.top_drive.GetOutputPort("energy"),
            "motor": self.top_drive.GetOutputPort("motor"),
            "rotor": self.rotor.GetOutputPort("state"),
            "bit_torque": self.rotor.GetOutputPort("bit_torque"),
            "energy": self.rotor.GetOutputPort("energy"),
            "bit": self.bit.GetOutputPort("bit_loads"),
        }
        if self.wall is not None:
            ports["wall"] = self.wall.GetOutputPort("diagnostics")
            ports["wall_energy"] = self.wall.GetOutputPort("wall_energy")
        return ports

    def initial_conditions(self):
        """Steady drilling of the axial-torsional part (as the 2-DOF model), the rotor
        ``lateral_offset`` off centre at rest laterally; or, ``start = "rest"``, the bit
        at rest on bottom."""
        s = self.scenario
        from downhole_dynamics.diagrams.axial_torsional import AxialTorsionalDiagram, AxialTorsionalScenario
        from downhole_dynamics.systems.lumped_string import AxialTorsionalStringParams
        r = s.rotor
        twin = AxialTorsionalScenario(bit_kind=s.bit_kind, bit=s.bit, top_drive=s.top_drive, start=s.start,
                                      speed_ratio=s.speed_ratio,
                                      string=AxialTorsionalStringParams(
                                          axial_mass=r.axial_mass, spin_inertia=r.polar_inertia,
                                          axial_damping=r.axial_damping, spin_damping=r.spin_damping))
        steady = AxialTorsionalDiagram(twin, None, None, None, None).steady_state()

        def setup(root):
            top = self.top_drive.GetMyContextFromRoot(root)
            rotor = self.rotor.GetMyContextFromRoot(root)
            bit = self.bit.GetMyContextFromRoot(root)
            if s.start == "steady":
                windup, speed, rop, depth = steady["windup"], s.speed_ratio * s.speed, steady["rop"], \
                    steady["depth_of_cut"]
            else:
                windup, speed, rop, depth = 0.0, 0.0, 0.0, None
            self.top_drive.set_table(top, angle=windup)
            x0 = 0.0
            if s.bit_kind == "pdc":
                if depth is None:
                    depth = (s.applied_load - s.bit.wear_flat_force) / s.bit.cutting_force_per_depth
                self.bit.set_steady_drilling(bit, angle=0.0, position=0.0, depth_of_cut=depth)
            else:
                x0, rop = s.applied_load / s.bit.formation_stiffness, 0.0
            rotor.SetContinuousState([x0, s.lateral_offset, 0.0, 0.0, rop, 0.0, 0.0, speed])
        return setup


def build_single_rotor(scenario: SingleRotorScenario) -> SingleRotorDiagram:
    builder = DiagramBuilder()
    radius = scenario.contact.contact_radius if scenario.contact is not None else None
    rotor = builder.AddSystem(SingleRotor(scenario.rotor, contact_radius=radius, label="bit_spin"))
    rotor.set_name("rotor")
    top, bit = add_drive_and_bit(builder, scenario, rotor, "node_kinematics")
    wall = None
    if scenario.contact is not None:
        wall = builder.AddSystem(BoreholeContact(scenario.contact, name=WALL))
        connect_state_output(builder, rotor, "node_kinematics", wall.GetInputPort("node_kinematics"))
        builder.Connect(wall.GetOutputPort("contact_wrench"), rotor.GetInputPort("contact_wrench"))
        builder.Connect(wall.GetOutputPort("rolling_active"), rotor.GetInputPort("rolling_active"))
        builder.Connect(rotor.GetOutputPort("rolling_force"), wall.GetInputPort("rolling_force"))
    return SingleRotorDiagram(scenario, builder.Build(), top, rotor, bit, wall)


def run_single_rotor(scenario: SingleRotorScenario, t_final: float, *, log_period: float = 0.0,
                          progress: bool | None = None, **simulate_options) -> SimulationResults:
    model = build_single_rotor(scenario)
    step = scenario.max_step
    if scenario.bit_kind == "pdc":
        step = min(step, scenario.bit.pitch / (4.0 * abs(scenario.speed)))
    options = {"accuracy": scenario.accuracy, "max_step_size": step}
    options.update(simulate_options)
    return simulate(model.diagram, t_final, set_initial_conditions=model.initial_conditions(),
                    log=model.log_ports(), log_period=log_period, progress=progress, **options)
