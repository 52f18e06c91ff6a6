"""The thesis's two coupled drillstring models as Diagrams of the existing systems.

Lumped 3-mass model (thesis 6.2, Table 3, Fig. 46; ``build_lumped_drillstring``)::

    TopDrive --drive_torque, hook_load--> LumpedDrillstring --kinematics_bit, spin_mode--> StribeckBit
        ^                                   |  ^    ^                                     |
        +------------ string_top -----------+  |    +---- bit_wrench, torque_capacity ----+
                                               |
        kinematics_<lump> --> BoreholeContact (upper_stabilizer, bha_collar, bit_gauge) --> wrench_<lump>
        rolling_active / rolling_force between each contact and the string (exact rolling)

    (``fused=True``, the default: the string computes the contact wrenches from the contacts'
    mode codes and hosts the Stribeck bit and the top drive (its table states and laws:
    ``host_drive``, the default of a fused build); the contacts read their kinematics through a
    C++ MatrixGain on the string's full state, for their witnesses and logs)

FEM drillstring (thesis 6.3, Tables 4-6, Figs. 50-51; ``build_fem_drillstring``)::

    TopDrive --rotary_table--> TimoshenkoBHA (drill-pipe lump, spring k_T to the table, gravity,
                               K_G of the WOB distribution, gyroscopics at the actual spin,
                               imbalance at a node, optional flywheel)
        BoreholeContact at every node (stabilizers, collar, bit gauge): the BHA evaluates their
            wrenches inside its derivatives (fused_contacts, from each contact's mode_code);
            bha.state --(MatrixGain, C++)--> contact.node_kinematics for witnesses and outputs
        node_kinematics --(rows of the bit node)--> PdcBit (state-dependent delay)
        PdcBit.bit_wrench --(AffineSystem: + hook force W0 - buoyed weight on the top node)-->
            bha.nodal_forces: the bit carries W0
    (``fused=False``: each contact and the bit wired to ``wrench_node<N>`` instead)

``run_drillstring(scenario)`` runs either and returns
:class:`diagrams.simulate.SimulationResults`; ``load_drillstring_scenario(name_or_path)``
reads ``diagrams/scenarios/thesis_table{3,5,6}.toml``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (Adder, AffineSystem, ConstantVectorSource, Demultiplexer, MatrixGain,
                                         Multiplexer)

from downhole_dynamics.diagrams.axial_torsional import add_drive_and_bit, read_bit, read_top_drive
from downhole_dynamics.diagrams.bha_whirl import connect_node_kinematics, contact_name
from downhole_dynamics.diagrams.simulate import SimulationError, SimulationResults, simulate
from downhole_dynamics import units
from downhole_dynamics.bha import BHA, Imbalance, PointMass, load_bha
from downhole_dynamics.bit_rock import PdcBitParams, StribeckBitParams
from downhole_dynamics.conventions import AXIAL, DOFS_PER_NODE, LAT_Y, LAT_Z, SPIN
from downhole_dynamics.fem import StructuralModel, assemble
from downhole_dynamics.friction import FrictionLaw
from downhole_dynamics.scenario import Table, read_fields, read_toml, rename_deprecated
from downhole_dynamics.validation import (ParameterError, check_choice, check_integer, check_nonnegative,
                                          check_positive)
from downhole_dynamics.systems.borehole_contact import BoreholeContact, BoreholeContactParams
from downhole_dynamics.systems.lumped_drillstring import LUMPS, LumpedDrillstring, LumpedDrillstringParams
from downhole_dynamics.systems.pdc_bit import PdcBit
from downhole_dynamics.systems.timoshenko_bha import TimoshenkoBHA
from downhole_dynamics.systems.top_drive import TopDrive, TopDriveParams

__all__ = ["LumpedDrillstringScenario", "LumpedDrillstringDiagram", "LUMPED_CONTACTS",
           "FemDrillstringScenario", "FemDrillstringDiagram", "fem_contact_name",
           "load_drillstring_scenario", "build_lumped_drillstring", "build_fem_drillstring",
           "build_drillstring", "run_drillstring", "simulation_options", "SCENARIO_DIR", "scenario_path"]

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
LUMPED_CONTACTS = ("upper_stabilizer", "bha_collar", "bit_gauge")   # one per lump: pipe, bha, bit
LUMPED_START_OPTIONS = ("code", "orbit")


def scenario_path(name_or_path) -> Path:
    """``thesis_table6`` -> diagrams/scenarios/thesis_table6.toml; a path is taken as is."""
    text = str(name_or_path)
    path = Path(text)
    if path.suffix == ".toml" or path.exists():
        if not path.exists():
            raise ParameterError(f"scenario {text!r}: no such file")
        return path
    candidate = SCENARIO_DIR / f"{text}.toml"
    if not candidate.exists():
        known = sorted(p.stem for p in SCENARIO_DIR.glob("thesis_table[0-9]*.toml")
                       if any(line.startswith("model = ") for line in p.read_text().splitlines()))
        raise ParameterError(f"scenario {text!r}: unknown; drillstring scenarios are {', '.join(known)} "
                             f"or a path to a .toml file")
    return candidate


def _toml(path: Path) -> dict:
    return read_toml(path)       # the shared reader: BOM, encoding and syntax errors as one ParameterError


# ============================================================================ lumped model
@dataclasses.dataclass(frozen=True)
class LumpedDrillstringScenario:
    """Everything a lumped 3-mass run needs, in SI (``thesis_table3.toml``)."""

    string: LumpedDrillstringParams
    top_drive: TopDriveParams
    bit: StribeckBitParams
    contacts: tuple                  # BoreholeContactParams of (pipe, bha, bit)
    thesis_torque_sign: bool = False
    lateral_offset: float = 1e-5     # m, initial y = z of every lump (start "code")
    axial_offset: float = -1e-3      # m, initial x of every lump (< 0: bit above the rock)
    start: str = "code"              # "code": lumps at rest laterally; "orbit": on the imbalance orbit
    t_final: float = 20.0
    max_step: float = 1e-3
    accuracy: float = 1e-6
    name: str = "lumped drillstring"

    model = "lumped"
    bit_kind = "stribeck"            # read by diagrams.axial_torsional.add_drive_and_bit

    def __post_init__(self):
        if len(self.contacts) != len(LUMPS):
            raise ParameterError(f"contacts: give {len(LUMPS)} contact parameter sets (pipe, bha, bit)")
        check_positive("simulation.t_final", self.t_final, "s")
        check_positive("simulation.max_step", self.max_step, "s")
        check_positive("simulation.accuracy", self.accuracy)
        check_choice("initial.start", self.start, LUMPED_START_OPTIONS)

    @property
    def speed(self) -> float:
        return self.top_drive.speed

    def with_changes(self, **changes) -> "LumpedDrillstringScenario":
        """A copy with ``changes`` (field = value, SI) replaced and validated again."""
        return dataclasses.replace(self, **changes)


_LUMP_MASS = {"mass": "mass", "polar_inertia": "moment_of_inertia", "transverse_inertia": "moment_of_inertia"}


def _load_lumped(data: dict, path: Path) -> LumpedDrillstringScenario:
    top = read_top_drive(Table(data.pop("top_drive"), "top_drive"))
    pipe = read_fields(Table(data.pop("pipe"), "pipe"), dict(_LUMP_MASS, axial_stiffness="stiffness",
                                                lateral_stiffness="stiffness",
                                                tilt_stiffness="torsional_stiffness",
                                                axial_damping="damping", lateral_damping="damping"))
    bha = read_fields(Table(data.pop("bha"), "bha"), dict(_LUMP_MASS, eccentricity="length", axial_stiffness="stiffness",
                                             lateral_stiffness="stiffness", tilt_stiffness="torsional_stiffness",
                                             torsional_stiffness="torsional_stiffness",
                                             axial_damping="damping", lateral_damping="damping"))
    bit_lump = read_fields(Table(data.pop("bit_lump"), "bit_lump"), _LUMP_MASS)
    mud = read_fields(Table(data.pop("mud"), "mud"), {"spin_damping": "torsional_damping", "tilt_damping": "torsional_damping"})
    hole = read_fields(Table(data.pop("wellbore"), "wellbore"), {"diameter": "length", "wall_stiffness": "stiffness",
                                                    "mu": "dimensionless"}, {"contact_damping": "damping"})
    radii = read_fields(Table(data.pop("contacts"), "contacts"), {f"{lump}_radius": "length" for lump in LUMPS})
    quirks = dict(data.pop("quirks", {}))
    thesis_sign = quirks.pop("thesis_torque_sign", False)
    if not isinstance(thesis_sign, bool):
        raise ParameterError(f"quirks.thesis_torque_sign = {thesis_sign!r}: must be true or false")
    Table(quirks, "quirks", consume=True).done()
    # J_e = M_BHA e^2 on the BHA spin (eq. 63)
    eccentric_inertia = bha["mass"] * bha["eccentricity"] ** 2
    string = LumpedDrillstringParams(
        masses=(pipe["mass"], bha["mass"], bit_lump["mass"]),
        polar_inertias=(pipe["polar_inertia"], bha["polar_inertia"] + eccentric_inertia, bit_lump["polar_inertia"]),
        transverse_inertias=(pipe["transverse_inertia"], bha["transverse_inertia"], bit_lump["transverse_inertia"]),
        pipe_axial_stiffness=pipe["axial_stiffness"], pipe_lateral_stiffness=pipe["lateral_stiffness"],
        pipe_tilt_stiffness=pipe["tilt_stiffness"], pipe_axial_damping=pipe["axial_damping"],
        pipe_lateral_damping=pipe["lateral_damping"], bha_axial_stiffness=bha["axial_stiffness"],
        bha_lateral_stiffness=bha["lateral_stiffness"], bha_tilt_stiffness=bha["tilt_stiffness"],
        bha_torsional_stiffness=bha["torsional_stiffness"], bha_axial_damping=bha["axial_damping"],
        bha_lateral_damping=bha["lateral_damping"], spin_damping=mud["spin_damping"],
        tilt_damping=mud["tilt_damping"], eccentricity=bha["eccentricity"],
        contact_torque_sign=-1.0 if thesis_sign else 1.0)
    friction = FrictionLaw.coulomb(hole["mu"])
    contacts = []
    for lump in LUMPS:
        radius = radii[f"{lump}_radius"]
        clearance = hole["diameter"] / 2 - radius
        if not clearance > 0:
            raise ParameterError(f"contacts.{lump}_radius = {radius:.6g} m: must be < the hole radius "
                                 f"{hole['diameter'] / 2:.6g} m (clearance = {clearance:.6g} m)")
        contacts.append(BoreholeContactParams(clearance=clearance, contact_radius=radius,
                                              wall_stiffness=hole["wall_stiffness"],
                                              contact_damping=hole.get("contact_damping", 0.0),
                                              friction=friction, allow_rolling=not thesis_sign))
    bit = read_bit("stribeck", Table(data.pop("bit"), "bit"), top.hook_load)
    initial = dict(data.pop("initial", {}))
    simulation = dict(data.pop("simulation", {}))
    scenario = LumpedDrillstringScenario(
        string=string, top_drive=top, bit=bit, contacts=tuple(contacts), thesis_torque_sign=thesis_sign,
        lateral_offset=units.to_si(initial, "lateral_offset", "length", required=False, default=1e-5,
                                   where="initial"),
        axial_offset=units.to_si(initial, "axial_offset", "length", required=False, default=-1e-3,
                                 where="initial"),
        start=initial.pop("start", "code"),
        **_read_simulation(simulation, t_final=20.0, max_step=1e-3, accuracy=1e-6),
        name=str(data.pop("name", path.stem)))
    _no_leftovers(initial, simulation, data, path)
    return scenario


# the [simulation] keys and their kinds of unit
_SIMULATION_KEYS = {"t_final": "time", "max_step": "time", "accuracy": "dimensionless",
                    "event_accuracy": "dimensionless"}


def _read_simulation(simulation: dict, **defaults) -> dict:
    """The [simulation] settings a scenario has (the keys of ``defaults``), in SI."""
    return {key: units.to_si(simulation, key, _SIMULATION_KEYS[key], required=False, default=default,
                             where="simulation") for key, default in defaults.items()}


def _no_leftovers(initial: dict, simulation: dict, data: dict, path: Path) -> None:
    """Unknown keys left in [initial], [simulation] or the file's top level are errors."""
    Table(initial, "initial", consume=True).done()
    Table(simulation, "simulation", consume=True).done()
    Table(data, str(path.name), consume=True).done()


@dataclasses.dataclass
class LumpedDrillstringDiagram:
    """The built lumped diagram and handles to its systems."""

    scenario: LumpedDrillstringScenario
    diagram: object
    string: LumpedDrillstring
    top_drive: object
    bit: object
    contacts: dict                   # contact label -> BoreholeContact (upper_stabilizer, bha_collar, bit_gauge)

    def log_ports(self) -> dict:
        ports = {name: contact.GetOutputPort("diagnostics") for name, contact in self.contacts.items()}
        ports.update({f"{name}.wrench": contact.GetOutputPort("contact_wrench")
                      for name, contact in self.contacts.items()})
        for lump in LUMPS:
            ports[f"{lump}_lump"] = self.string.GetOutputPort(f"kinematics_{lump}")
        ports.update({
            "string_energy": self.string.GetOutputPort("energy"),
            "bit_torque": self.string.GetOutputPort("bit_torque"),
            "spin_mode": self.string.GetOutputPort("spin_mode"),
            "bit": self.bit.GetOutputPort("bit_loads"),
            "bit.wrench": self.bit.GetOutputPort("bit_wrench"),
            "drive": self.top_drive.GetOutputPort("drive_torque"),
            "table": self.top_drive.GetOutputPort("rotary_table"),
            # (the hosted drive's energy port is pipe_energy: the string's energy is its own)
            "pipe": self.top_drive.GetOutputPort("pipe_energy" if self.top_drive is self.string else "energy"),
            "motor": self.top_drive.GetOutputPort("motor"),
            "state": self.string.GetOutputPort("state"),
        })
        return ports

    # the string's logged ports by their log_ports labels (its ``logged`` port holds them all)
    LOGGED = {**{f"kinematics_{lump}": f"{lump}_lump" for lump in LUMPS}, "energy": "string_energy",
              "bit_torque": "bit_torque", "spin_mode": "spin_mode", "bit_loads": "bit", "bit_wrench": "bit.wrench",
              "drive_torque": "drive", "rotary_table": "table", "pipe_energy": "pipe", "motor": "motor",
              "state": "state"}

    def log_all_ports(self) -> dict | None:
        """log_ports with the string's thirteen in its one ``logged`` port (one callback per sample
        instead of thirteen; :meth:`split_logged` names them back), None where the string has none
        (a composed build, or a TopDrive system)."""
        if not self.string.logged_ports:
            return None
        ports = {label: port for label, port in self.log_ports().items()
                 if port.get_system() is not self.string}
        ports["logged"] = self.string.GetOutputPort("logged")
        return ports

    def split_logged(self, results: SimulationResults) -> SimulationResults:
        """Results logged with :meth:`log_all_ports` turned into log_ports' signals (same labels,
        columns and order)."""
        data = results.signals.pop("logged")
        blocks, column = {}, 0
        for port in self.string.logged_ports:
            width = self.string.GetOutputPort(port).size()
            blocks[self.LOGGED[port]] = (data[:, column:column + width], self.string.output_fields.get(port))
            column += width
        signals = {}
        for label, port in self.log_ports().items():
            if label in blocks:
                block, fields = blocks[label]
                signals[label] = block
                for j, field in enumerate(fields or ()):
                    signals[f"{label}.{field}"] = block[:, j]
            else:
                signals[label] = results.signals[label]
                fields = (getattr(port.get_system(), "output_fields", None) or {}).get(port.get_name(), ())
                signals.update({f"{label}.{field}": results.signals[f"{label}.{field}"] for field in fields
                                if f"{label}.{field}" in results.signals})
        results.signals = signals
        return results

    def initial_conditions(self):
        """``set_initial_conditions``: the code's start (digest 3.3; ``start = "code"``): every
        lump at y = z = ``lateral_offset``, x = ``axial_offset``, spinning at omega; springs
        relaxed. ``start = "orbit"``: the same, but every lump laterally on the steady orbit the
        imbalance drives at omega (LumpedDrillstringParams.imbalance_orbit): the code's start
        switches the 307 kN imbalance force on along y with the lumps at rest, which sets the
        lateral modes (3.3, 37, 96 Hz; damping ratios 4e-6 to 4e-5) ringing for the whole run."""
        s = self.scenario
        orbit = s.string.imbalance_orbit(s.speed) if s.start == "orbit" else None

        def setup(root):
            q, v = np.zeros(18), np.zeros(18)
            for k, lump in enumerate(LUMPS):
                y, z = LumpedDrillstring.dof(lump, 1), LumpedDrillstring.dof(lump, 2)
                if orbit is None:
                    q[y] = q[z] = s.lateral_offset
                else:
                    velocity = 1j * s.speed * orbit[k]
                    q[y], q[z], v[y], v[z] = orbit[k].real, orbit[k].imag, velocity.real, velocity.imag
                q[LumpedDrillstring.dof(lump, 0)] = s.axial_offset
                v[LumpedDrillstring.dof(lump, 3)] = s.speed
            self.string.set_state(self.string.GetMyContextFromRoot(root), q, v)
            self.top_drive.set_table(self.top_drive.GetMyContextFromRoot(root), angle=0.0)
        return setup


def build_lumped_drillstring(scenario: LumpedDrillstringScenario, *, fused: bool = True,
                             host_drive: bool | None = None) -> LumpedDrillstringDiagram:
    """Wire top drive, the 3-mass string, the Stribeck bit and a borehole contact per lump.

    ``fused``: the string computes the contacts' wrenches from their modes (LumpedDrillstring
    ``fused_contacts``) and hosts the bit (``bit``: the StribeckBit's laws, modes and witnesses
    inside the string): the same model in one Python derivative callback instead of seven.
    The contacts keep their modes, witnesses and outputs; they read their kinematics through a
    C++ MatrixGain on the string's state (for witnesses and logs only). ``bit`` is then the
    string (ports bit_loads, bit_wrench).
    ``host_drive`` (default: ``fused`` with a constant-speed table; fused builds only): the string
    hosts the top drive too (LumpedDrillstring ``drive``: the table's states and TopDrive's laws
    inside the string, no drive_torque port read per evaluation); ``top_drive`` is then the string
    (ports rotary_table, drive_torque, motor, pipe_energy). False: a TopDrive system, as the
    composed build (the default for a speed controller: the compiled derivative covers the
    kinematic table only, and with a TopDrive system it still runs).
    """
    if host_drive is None:
        host_drive = fused and scenario.top_drive.controller == "constant_speed"
    if host_drive and not fused:
        raise ParameterError("host_drive = True needs fused = True (the composed string reads the drive's ports)")
    builder = DiagramBuilder()
    rolling = not scenario.thesis_torque_sign
    radii = tuple(c.contact_radius if rolling else None for c in scenario.contacts)
    if not fused:
        string = builder.AddSystem(LumpedDrillstring(scenario.string, contact_radii=radii))
        string.set_name("string")
        top, bit = add_drive_and_bit(builder, scenario, string, "kinematics_bit")
    contacts = {}
    for lump, name, params in zip(LUMPS, LUMPED_CONTACTS, scenario.contacts):
        contacts[name] = builder.AddSystem(BoreholeContact(params, name=name))
    if fused:
        string = builder.AddSystem(LumpedDrillstring(scenario.string, contact_radii=radii,
                                                     fused_contacts=list(contacts.values()), bit=scenario.bit,
                                                     drive=scenario.top_drive if host_drive else None))
        string.set_name("string")
        bit = string
        if host_drive:
            top = string
        else:
            top = builder.AddSystem(TopDrive(scenario.top_drive))
            top.set_name("top_drive")
            builder.Connect(string.GetOutputPort("string_top"), top.GetInputPort("string_top"))
            builder.Connect(top.GetOutputPort("drive_torque"), string.GetInputPort("drive_torque"))
            builder.Connect(top.GetOutputPort("hook_load"), string.GetInputPort("hook_load"))
    for k, (lump, contact) in enumerate(zip(LUMPS, contacts.values())):
        if fused:
            gain = builder.AddSystem(MatrixGain(LumpedDrillstring.kinematics_matrix(lump, string.num_continuous_states())))
            gain.set_name(f"string_kinematics_{lump}")
            builder.Connect(string.GetOutputPort("full_state"), gain.get_input_port())
            builder.Connect(gain.get_output_port(), contact.GetInputPort("node_kinematics"))
            builder.Connect(contact.GetOutputPort("mode_code"), string.GetInputPort(f"contact_mode_{lump}"))
        else:
            builder.Connect(string.GetOutputPort(f"kinematics_{lump}"), contact.GetInputPort("node_kinematics"))
            builder.Connect(contact.GetOutputPort("contact_wrench"), string.GetInputPort(f"wrench_{lump}"))
    if fused:
        if rolling:     # the string knows who rolls from the modes; the contacts read lambda
            forces = builder.AddSystem(Demultiplexer(len(LUMPS), 1))
            for k, contact in enumerate(contacts.values()):
                builder.Connect(forces.get_output_port(k), contact.GetInputPort("rolling_force"))
            builder.Connect(string.GetOutputPort("rolling_force"), forces.get_input_port())
    elif rolling:
        _wire_rolling(builder, list(contacts.values()), string)
    diagram = builder.Build()
    diagram.set_name("lumped_drillstring")
    return LumpedDrillstringDiagram(scenario, diagram, string, top, bit, contacts)


def _wire_rolling(builder, contacts, structure):
    """rolling_active of every contact (mux) -> structure; structure.rolling_force (demux) -> contacts."""
    active = builder.AddSystem(Multiplexer([1] * len(contacts)))
    # one lambda per contact, two for a 2-D stick (lambda_t, lambda_x)
    forces = builder.AddSystem(Demultiplexer([c.GetInputPort("rolling_force").size() for c in contacts]))
    for k, contact in enumerate(contacts):
        builder.Connect(contact.GetOutputPort("rolling_active"), active.get_input_port(k))
        builder.Connect(forces.get_output_port(k), contact.GetInputPort("rolling_force"))
    builder.Connect(active.get_output_port(), structure.GetInputPort("rolling_active"))
    builder.Connect(structure.GetOutputPort("rolling_force"), forces.get_input_port())


# ============================================================================ FEM drillstring
START_OPTIONS = ("steady", "thesis", "rest")
IMBALANCE_MASS = ("bha", "node")


# The 2-D slip's direction hold (the FEM drillstring's 2-D stick contacts; BoreholeContact "Rolling as
# a 2-D stick"): the friction direction is held from where a decelerating slip |s| falls to the hold
# speed (BoreholeContactParams.slip_hold_speed, default slip_stop_speed) down to the stop, and a
# broken stick's slip keeps the direction against lambda until |s| grows to SLIP_RELEASE_FACTOR x
# that. Default the stop speed, 3x the integrator's velocity accuracy (3e-7 m/s; the exact bit gauge
# SLIP_HOLD_FACTOR x that): below it RK5 cannot follow the
# damper mu F_N/|s| and the slip hovers (Table 6, 0.535 s: 31,697 steps of ~5 ns at node 6). The
# release at 10x (2x before) ends a broken stick's creep at a few hold speeds, where the free law
# turns the direction at ~1e8 /s (README, Table 6 steps).
# [contacts] slip_hold_speed (opt-in, a modelling tolerance): between ~1e-5 and 1e-3 m/s the free law
# -mu F_N s/|s| still turns the slip's direction at the rate mu F_N w / |s| (node 6 of Table 6:
# mu F_N ~ 55 kN, axial compliance w = 5.5e-4 /kg: 3e5 /s at 1e-4 m/s), which explicit RK5 follows
# with steps below ~0.1 s/(m/s) x |s| (its stability limit); held from 1e-4 m/s Table 6 over 4-6 s
# costs 1.8x less CPU, but the friction's split between tangential and axial is frozen while held,
# and the regime shifts beyond what a change of the accuracy makes: WOB +4 %, the bit off bottom
# 35 % instead of 38 % (README, Table 6 steps)
SLIP_RELEASE_FACTOR = 10.0


@dataclasses.dataclass(frozen=True)
class FemDrillstringScenario:
    """Everything an FEM drillstring run needs, in SI (``thesis_table5.toml``, ``thesis_table6.toml``).

    ``bha`` is the BHA description with this scenario's collar ID, wall
    stiffness, imbalance, flywheel and WOB already in it. ``start``:
    ``"steady"`` (drilling at omega from t = 0, pipe spring wound up),
    ``"thesis"`` (FEM_Drillstring.m: every node at omega, the spring relaxed:
    the spin collapses within J/C ~ 7 ms and rises again with tau = C/k_T),
    ``"rest"`` (all at rest, spring relaxed; bit off only).
    """

    bha: BHA
    top_drive: TopDriveParams
    bit: PdcBitParams
    contact_nodes: tuple
    friction: FrictionLaw
    contact_damping: float = 1000.0
    bit_on: bool = True
    gravity: bool = True
    start: str = "steady"
    refine: int = 1
    code_wall_stiffness: float | None = None     # K_f of FEM_Drillstring.m (2e9), an option
    # [contacts] bit_gauge_axial_stick: the bit gauge's rolling is a 2-D stick also where the bit
    # dwells (its axial row left to the rock while dwelling: exact Coulomb friction, the default);
    # False, the former default: it rolls 1-D there, its axial friction smoothed below 1e-4 m/s
    # (a ~1e8 N s/m damper: a regularization that lets a held bit creep)
    gauge_axial_stick: bool = True
    # [contacts] slip_hold_speed (m/s, opt-in): every 2-D stick contact holds its slip direction from
    # this speed down to the stop, released at SLIP_RELEASE_FACTOR x it; None: see SLIP_RELEASE_FACTOR
    slip_hold_speed: float | None = None
    t_final: float = 50.0
    max_step: float = 2e-3
    accuracy: float = 1e-7
    event_accuracy: float = 1e-7
    name: str = "FEM drillstring"

    model = "fem"

    def __post_init__(self):
        n = self.bha.n_nodes
        for node in self.contact_nodes:
            if not isinstance(node, int) or not 1 <= node <= n:
                raise ParameterError(f"contacts.nodes: node = {node!r}: valid range is 1..{n} "
                                     f"(the BHA mesh has {n} nodes, 1 = top)")
        if len(set(self.contact_nodes)) != len(self.contact_nodes):
            raise ParameterError(f"contacts.nodes = {list(self.contact_nodes)}: a node is listed twice")
        check_choice("initial.start", self.start, START_OPTIONS)
        if self.start == "rest" and self.bit_on:
            raise ParameterError("initial.start = 'rest' with the bit on: the FE BHA has no stick mode at the "
                                 "bit; start 'steady' or 'thesis', or switch the bit off")
        if abs(self.top_drive.pipe_stiffness - self.bha.drill_pipe.torsional_stiffness) > 1e-9:
            raise ParameterError("top_drive.pipe_stiffness must equal drill_pipe.torsional_stiffness "
                                 "(the BHA model holds the pipe spring)")
        check_nonnegative("wellbore.contact_damping", self.contact_damping, "N*s/m")
        check_positive("simulation.t_final", self.t_final, "s")
        check_positive("simulation.max_step", self.max_step, "s")
        check_positive("simulation.accuracy", self.accuracy)
        check_positive("simulation.event_accuracy", self.event_accuracy)
        if self.slip_hold_speed is not None and self.slip_hold_speed < 3.0 * self.accuracy:
            raise ParameterError(f"contacts.slip_hold_speed = {self.slip_hold_speed!r} m/s: must be at least 3x "
                                 f"simulation.accuracy ({3.0 * self.accuracy!r} m/s), the slip stop's tolerance "
                                 f"above the integrator's velocity noise")

    @property
    def speed(self) -> float:
        return self.top_drive.speed

    @property
    def static_load(self) -> float:
        return self.top_drive.hook_load

    def with_changes(self, **changes) -> "FemDrillstringScenario":
        """A copy with ``changes`` (field = value, SI) replaced and validated again."""
        return dataclasses.replace(self, **changes)

    def with_code_wall_stiffness(self) -> "FemDrillstringScenario":
        """The same scenario with FEM_Drillstring.m's K_f (2e9 N/m instead of the tables' 2e8)."""
        if self.code_wall_stiffness is None:
            raise ParameterError(f"{self.name}: no code_wall_stiffness in this scenario")
        hole = dataclasses.replace(self.bha.wellbore, wall_stiffness=self.code_wall_stiffness)
        return self.with_changes(bha=self.bha.with_changes(wellbore=hole))


def _load_fem(data: dict, path: Path) -> FemDrillstringScenario:
    bha_file = path.parent / str(data.pop("bha", "thesis_bha.toml"))
    base = load_bha(bha_file)
    operating = read_fields(Table(data.pop("operating"), "operating"), {"speed": "angular_speed", "static_load": "force"})
    collars = read_fields(Table(data.pop("collars", {}), "collars"), {}, {"id": "length"})
    hole = read_fields(Table(data.pop("wellbore"), "wellbore"), {"wall_stiffness": "stiffness"},
                 {"contact_damping": "damping", "code_wall_stiffness": "stiffness"})
    friction = read_fields(Table(data.pop("friction"), "friction"), {"mu0": "dimensionless"},
                     {"static_to_kinetic": "dimensionless", "stribeck_decay": "dimensionless"})
    contacts = dict(data.pop("contacts", {}))
    nodes = contacts.pop("nodes", "all")
    gauge_axial_stick = contacts.pop("bit_gauge_axial_stick", True)
    if not isinstance(gauge_axial_stick, bool):
        raise ParameterError(f"contacts.bit_gauge_axial_stick = {gauge_axial_stick!r}: must be true or false")
    hold = read_fields(Table(contacts, "contacts"), {}, {"slip_hold_speed": "speed"})
    if nodes == "all":
        nodes = list(range(1, base.n_nodes + 1))
    if not isinstance(nodes, list):
        raise ParameterError(f"contacts.nodes = {nodes!r}: a list of node numbers, [] or \"all\"")
    imbalance = dict(data.pop("imbalance", {}))
    flywheel = dict(data.pop("flywheel", {}))
    physics = dict(data.pop("physics", {}))
    initial = dict(data.pop("initial", {}))
    simulation = dict(data.pop("simulation", {}))

    sections = tuple(dataclasses.replace(s, id=collars["id"]) if "id" in collars else s for s in base.sections)
    bha = base.with_changes(sections=sections)
    imbalances = ()
    if imbalance:
        node = check_integer("imbalance.node", imbalance.pop("node"), low=1)
        e = units.to_si(imbalance, "eccentricity", "length", where="imbalance")
        check_nonnegative("imbalance.eccentricity", e, "m")
        basis = imbalance.pop("mass", "bha")
        check_choice("imbalance.mass", basis, IMBALANCE_MASS)
        Table(imbalance, "imbalance", consume=True).done()
        if not 1 <= node <= base.n_nodes:
            raise ParameterError(f"imbalance.node = {node}: valid range is 1..{base.n_nodes} "
                                 f"(the BHA mesh has {base.n_nodes} nodes)")
        # thesis: e times the whole BHA mass (digest D.14); "node": e times the node's share of it
        mass = bha.mass if basis == "bha" else bha.mass / (bha.n_nodes - 1) * (0.5 if node in (1, bha.n_nodes) else 1.0)
        imbalances = (Imbalance(node=node, unbalance=mass * e),)
    point_masses = tuple(bha.point_masses)
    if flywheel:
        enabled = flywheel.pop("enabled", True)
        fw = read_fields(Table(flywheel, "flywheel"), {"mass": "mass", "polar_inertia": "moment_of_inertia"}, plain={"node": "integer"})
        if enabled and fw["mass"] > 0:
            point_masses += (PointMass(node=check_integer("flywheel.node", fw["node"], low=1), mass=fw["mass"],
                                       polar_inertia=fw["polar_inertia"], name="flywheel"),)
    loads = dataclasses.replace(bha.loads, wob=operating["static_load"])
    bha = bha.with_changes(imbalances=imbalances, point_masses=point_masses, loads=loads,
                      wellbore=dataclasses.replace(bha.wellbore, wall_stiffness=hole["wall_stiffness"]))
    mu0 = friction["mu0"]
    law = FrictionLaw(mu_static=friction.get("static_to_kinetic", 1.2) * mu0, mu_kinetic=mu0,
                      stribeck_decay=friction.get("stribeck_decay", 1e2))
    dp = bha.drill_pipe
    top = TopDriveParams(speed=operating["speed"], pipe_stiffness=dp.torsional_stiffness, pipe_damping=0.0,
                             hook_load=operating["static_load"], controller="constant_speed")
    bit = read_bit("pdc", Table(data.pop("bit"), "bit"), operating["static_load"])
    bit_on = physics.pop("bit", True)
    gravity = physics.pop("gravity", True)
    refine = physics.pop("refine", 1)
    for key, value in (("physics.bit", bit_on), ("physics.gravity", gravity)):
        if not isinstance(value, bool):
            raise ParameterError(f"{key} = {value!r}: must be true or false")
    Table(physics, "physics", consume=True).done()
    scenario = FemDrillstringScenario(
        bha=bha, top_drive=top, bit=bit, contact_nodes=tuple(nodes), friction=law,
        contact_damping=hole.get("contact_damping", 1000.0), bit_on=bit_on, gravity=gravity,
        start=initial.pop("start", "steady"), refine=check_integer("physics.refine", refine, low=1, high=50),
        code_wall_stiffness=hole.get("code_wall_stiffness"), gauge_axial_stick=gauge_axial_stick,
        **hold, **_read_simulation(simulation, t_final=50.0, max_step=2e-3, accuracy=1e-7, event_accuracy=1e-7),
        name=str(data.pop("name", path.stem)))
    _no_leftovers(initial, simulation, data, path)
    return scenario


def fem_contact_name(bha: BHA, node: int) -> str:
    """Label of the contact at ``node``: top_stabilizer, stabilizer_node<N>, bit_gauge or collar_node<N>."""
    if node == 1 or node == bha.bit_node or any(s.node == node for s in bha.stabilizers):
        return contact_name(bha, node)
    return f"collar_node{node}"


@dataclasses.dataclass
class FemDrillstringDiagram:
    """The built FEM diagram and handles to its systems."""

    scenario: FemDrillstringScenario
    diagram: object
    bha: TimoshenkoBHA
    model: StructuralModel           # the structure simulated (full or reduced)
    full_model: StructuralModel      # the full FE model (statics, energy checks)
    contacts: dict                   # node -> BoreholeContact
    top_drive: object
    bit: object | None
    hook_force: float                # N, constant axial force on the top node (down-hole positive)
    steady: dict                     # steady drilling values (depth_of_cut, rop, wob, tob) or {}

    def contact_names(self) -> dict:
        return {node: contact.get_name() for node, contact in self.contacts.items()}

    def log_ports(self) -> dict:
        ports = {c.get_name(): c.GetOutputPort("diagnostics") for c in self.contacts.values()}
        ports.update({f"{c.get_name()}.wrench": c.GetOutputPort("contact_wrench") for c in self.contacts.values()})
        ports.update({
            "energy": self.bha.GetOutputPort("energy"),
            "drive": self.bha.GetOutputPort("drive_torque"),
            "table": self.top_drive.GetOutputPort("rotary_table"),
            "state": self.bha.GetOutputPort("state"),
            "nodes": self.bha.GetOutputPort("node_kinematics"),
        })
        if self.bit is not None:
            ports["bit"] = self.bit.GetOutputPort("bit_loads")
            ports["bit.wrench"] = self.bit.GetOutputPort("bit_wrench")
        return ports

    def static_state(self, spin_speed: float, axial_speed: float, tob: float, wob: float):
        """(u physical displacement, table angle): the axial and torsional deflection of steady
        motion at ``spin_speed`` / ``axial_speed`` under gravity, the hook force, the mud and pipe
        damping and the bit loads, with the bit at x = 0, phi = 0. Lateral DOFs stay 0."""
        model = self.full_model
        n_nodes = model.n_nodes
        dofs = np.sort(np.concatenate([np.arange(n_nodes) * 6 + AXIAL, np.arange(n_nodes) * 6 + SPIN]))
        v = np.zeros(model.n_phys)
        v[AXIAL::6], v[SPIN::6] = axial_speed, spin_speed
        f = -model.C @ v
        if self.scenario.gravity:
            f = f + model.f_gravity
        f[AXIAL] += self.hook_force
        bit = model.node_of(self.scenario.bha.bit_node)
        f[model.phys_dof(bit, AXIAL)] -= wob
        f[model.phys_dof(bit, SPIN)] -= tob
        m = dofs.size
        A = np.zeros((m + 2, m + 2))
        b = np.zeros(m + 2)
        A[:m, :m] = model.K[np.ix_(dofs, dofs)]
        b[:m] = f[dofs]
        where = {int(d): i for i, d in enumerate(dofs)}
        top_spin, bit_axial, bit_spin = where[SPIN], where[model.phys_dof(bit, AXIAL)], where[model.phys_dof(bit, SPIN)]
        A[top_spin, m] = -model.drive_stiffness          # kT theta_table pulls the top spin
        A[bit_axial, m + 1] = -1.0                        # axial reaction at the bit (absorbs residuals)
        A[m, bit_spin] = 1.0                              # phi_bit = 0
        A[m + 1, bit_axial] = 1.0                         # x_bit = 0
        solution = np.linalg.solve(A, b)
        u = np.zeros(model.n_phys)
        u[dofs] = solution[:m]
        return u, float(solution[m])

    def initial_conditions(self, lateral: dict | None = None):
        """``set_initial_conditions`` for the scenario's start; ``lateral`` = {node: (y, z, ydot, zdot)}."""
        s = self.scenario
        omega = s.speed
        if s.start == "rest":
            u, table = np.zeros(self.full_model.n_phys), 0.0
            spin, axial = 0.0, 0.0
        else:
            axial = self.steady.get("rop", 0.0)
            u, table = self.static_state(omega, axial, self.steady.get("tob", 0.0), self.steady.get("wob", 0.0))
            spin = omega
            if s.start == "thesis":      # FEM_Drillstring.m: zero displacement, spring relaxed
                u, table = np.zeros_like(u), 0.0
        u_dot = np.zeros_like(u)
        u_dot[AXIAL::6], u_dot[SPIN::6] = axial, spin
        for node, (y, z, ydot, zdot) in (lateral or {}).items():
            physical = self.full_model.node_of(node)
            u[self.full_model.phys_dof(physical, LAT_Y)], u[self.full_model.phys_dof(physical, LAT_Z)] = y, z
            u_dot[self.full_model.phys_dof(physical, LAT_Y)] = ydot
            u_dot[self.full_model.phys_dof(physical, LAT_Z)] = zdot

        def setup(root):
            context = self.bha.GetMyContextFromRoot(root)
            self.bha.set_state(context, self.bha.generalized_from_physical(u),
                               self.bha.generalized_from_physical(u_dot))
            self.top_drive.set_table(self.top_drive.GetMyContextFromRoot(root), angle=table)
            if self.bit is not None:
                bit_node = self.full_model.node_of(s.bha.bit_node)
                depth = self.steady["depth_of_cut"]
                self.bit.set_steady_drilling(self.bit.GetMyContextFromRoot(root), angle=u[self.full_model.phys_dof(bit_node, SPIN)],
                                             position=u[self.full_model.phys_dof(bit_node, AXIAL)], depth_of_cut=depth)
        return setup


# the exact bit gauge (gauge_axial_stick) holds its 2-D slip direction from SLIP_HOLD_FACTOR x
# slip_stop_speed down to the stop, not only from slip_stop_speed: its slip decays toward the stop
# and creeps between 3e-7 and 3e-6 m/s, where the free 2-D law turns its direction faster than RK5
# can follow (Table 6, 1.6-3 s: 123k steps of median 29 ns at |s| ~ 6e-7 m/s). Over 0.8-3 s:
# 1,177,533 -> 391,342 evaluations, 165 -> 55 CPU s (README, Table 6)
SLIP_HOLD_FACTOR = 5.0


# the bit dwells at d = 0 when the bounce it would make instead is at most this high (m): the
# Table 6 chatter's bounces are ~1e-12 m; Table 5's bounces (mm) are not touched
DWELL_ENTRY_HEIGHT = 1e-9


def build_fem_drillstring(scenario: FemDrillstringScenario, *, reduction=None, fused: bool = True,
                          dwelling: bool = True, gauge_axial_stick: bool | None = None) -> FemDrillstringDiagram:
    """Wire the FEM drillstring. ``reduction``: optional callable full model -> reduced model with
    the same physical boundary DOFs at the contact, imbalance and bit nodes (e.g.
    ``lambda m: analysis.modal.craig_bampton(m, nodes, 20)``).

    ``fused`` (default): the BHA computes its contacts' wrenches inside its own derivatives
    (TimoshenkoBHA ``fused_contacts``, as diagrams.bha_whirl), the contacts read their node
    kinematics through C++ MatrixGains on ``bha.state`` for their witnesses and outputs only,
    and the bit's wrench enters through ``nodal_forces`` (a C++ AffineSystem adds it to the hook
    force): the same dynamics (tests/test_drillstring_fem.py checks the derivatives equal) in
    one Python callback per evaluation for the structure and its contacts instead of fifteen.
    ``fused=False``: every contact and the bit wired to ``wrench_node<N>`` (linearizable).
    ``dwelling=False``: the PDC bit without its dwelling mode (as before it had one).
    ``gauge_axial_stick`` (None: the scenario's ``[contacts] bit_gauge_axial_stick``, default
    True): the bit gauge's rolling is a 2-D stick where the bit can dwell too, its axial row
    left to the rock while the bit dwells (TimoshenkoBHA, "Dwelling PDC bit"); False (the former
    default, a regularization): there it rolls 1-D, its axial friction smoothed below
    ``axial_stick_speed``."""
    if gauge_axial_stick is None:
        gauge_axial_stick = scenario.gauge_axial_stick
    bha_desc = scenario.bha
    full = assemble(bha_desc, refine=scenario.refine)
    model = full if reduction is None else reduction(full)
    nodes = tuple(scenario.contact_nodes)
    bit_node = bha_desc.bit_node
    builder = DiagramBuilder()
    contacts = {}
    dwelling = bit_node if scenario.bit_on and dwelling else None
    # the bit gauge's contact rolls as a 1-D stick where the bit can dwell (default): an axial
    # stick there and the rock's zero depth of cut hold the same DOF; with gauge_axial_stick the
    # BHA leaves the stick's axial row to the rock while the bit dwells
    axial_stick = {node: gauge_axial_stick or node != dwelling for node in nodes}
    for node in nodes:
        R, clearance = bha_desc.contact_radius(node)
        # the slip stops at 3x the integrator's velocity accuracy; a 2-D stick's (axial_stick)
        # direction is held from its hold speed down to the stop and, broken, up to the release
        # (SLIP_RELEASE_FACTOR, SLIP_HOLD_FACTOR; the scenario's slip_hold_speed for all of them)
        stop = 3.0 * scenario.accuracy
        if scenario.slip_hold_speed is not None:
            hold = scenario.slip_hold_speed
            release = SLIP_RELEASE_FACTOR * hold
        else:
            hold = SLIP_HOLD_FACTOR * stop if node == dwelling else 0.0
            release = SLIP_RELEASE_FACTOR * stop
        params = BoreholeContactParams(clearance=clearance, contact_radius=R,
                                       wall_stiffness=bha_desc.wellbore.wall_stiffness,
                                       contact_damping=scenario.contact_damping, friction=scenario.friction,
                                       slip_stop_speed=stop, axial_stick=axial_stick[node],
                                       slip_release_speed=release if axial_stick[node] else 0.0,
                                       slip_hold_speed=hold if axial_stick[node] else 0.0,
                                       # a stick's load jumps where another system's force or the
                                       # rows do: the bit's wear-flat force at lift-off / touch-down
                                       # (the gauge's lambda_x, and through the mass matrix node 6's),
                                       # a stick starting or breaking, the gauge's axial row coming
                                       # back when dwelling ends: a stick past its cone breaks at once
                                       # (1-D too: the default gauge's lambda_t, with the bit's torque)
                                       rolling_margin_per_step=True)
        contacts[node] = builder.AddSystem(BoreholeContact(params, name=fem_contact_name(bha_desc, node)))
    # rolling is a 2-D stick: the BHA holds V_rel = 0 and the node's xdot = 0 (README, Table 6);
    # the BHA holds the bit's zero depth of cut while it dwells (PdcBit dwelling mode)
    rolling = [(node, bha_desc.contact_radius(node)[0], axial_stick[node]) for node in nodes]
    if fused:
        attachments = []
        bha = builder.AddSystem(TimoshenkoBHA(model, attachment_nodes=attachments, rolling_contacts=rolling,
                                              gravity=scenario.gravity,
                                              fused_contacts=[(node, contacts[node]) for node in nodes],
                                              dwelling_bit=dwelling))
    else:
        attachments = sorted(set(nodes) | {i.node for i in bha_desc.imbalances} | {1, bit_node})
        bha = builder.AddSystem(TimoshenkoBHA(model, attachment_nodes=attachments, rolling_contacts=rolling,
                                              gravity=scenario.gravity, dwelling_bit=dwelling))
    bha.set_name("bha")
    # the hook carries the buoyed weight less W0, so the bit carries W0; without the bit it carries it all
    weight = float(np.sum(full.f_gravity[AXIAL::6])) if scenario.gravity else 0.0
    hook_force = (scenario.static_load if scenario.bit_on else 0.0) - weight
    top_force = np.zeros(model.n_phys)
    top_force[AXIAL] = hook_force
    top = builder.AddSystem(TopDrive(scenario.top_drive))
    top.set_name("top_drive")
    builder.Connect(top.GetOutputPort("rotary_table"), bha.GetInputPort("rotary_table"))
    # (phi, phidot) of the top node; the bit's 8 kinematics: rows of the BHA's node_kinematics
    # (a Python port whose cache also depends on time, so the first stage of a step Drake's RK5
    # retries after rejecting one reads the step-start state: see TimoshenkoBHA, fused contacts)
    kinematics = bha.GetOutputPort("node_kinematics")
    string_top = builder.AddSystem(MatrixGain(_rows_of(kinematics.size(), [8 * (model.node_of(1) - 1) + 4,
                                                                           8 * (model.node_of(1) - 1) + 5])))
    string_top.set_name("string_top")
    builder.Connect(kinematics, string_top.get_input_port())
    builder.Connect(string_top.get_output_port(), top.GetInputPort("string_top"))
    bit = None
    steady = {}
    if scenario.bit_on:
        # d = 0 and d' = 0 never come exactly together (d' is continuous): the bit dwells when
        # the bounce it would make is at most DWELL_ENTRY_HEIGHT, as the contacts' slip stop
        bit = builder.AddSystem(PdcBit(scenario.bit, dwell_entry_height=DWELL_ENTRY_HEIGHT if dwelling else None))
        bit.set_name("bit")
        if dwelling:
            builder.Connect(bit.GetOutputPort("dwell_row"), bha.GetInputPort("bit_dwelling"))
            builder.Connect(bit.GetOutputPort("dwelling"), bha.GetInputPort("bit_dwelling_active"))
            builder.Connect(bha.GetOutputPort("bit_dwell_force"), bit.GetInputPort("wear_flat_force"))
        if fused:
            base = 8 * (model.node_of(bit_node) - 1)
            gather = builder.AddSystem(MatrixGain(_rows_of(kinematics.size(), range(base, base + 8))))
            gather.set_name(f"bit_kinematics_node{bit_node}")
            builder.Connect(kinematics, gather.get_input_port())
            builder.Connect(gather.get_output_port(), bit.GetInputPort("node_kinematics"))
        else:
            builder.Connect(bha.GetOutputPort(f"kinematics_node{bit_node}"), bit.GetInputPort("node_kinematics"))
        # no stick mode at the FE bit: the slip direction is forward; the thesis's tanh law is odd in speed
        builder.Connect(builder.AddSystem(ConstantVectorSource([1.0])).get_output_port(),
                        bit.GetInputPort("spin_mode"))
        axial_damping = bha_desc.drill_pipe.axial_damping + bha_desc.mud_damping.axial * bha_desc.length
        steady = scenario.bit.steady_state(scenario.static_load, scenario.speed, axial_damping)
    if fused:
        if bit is not None:
            # nodal_forces = hook force + the bit's wrench scattered onto the bit node (C++, no state)
            scatter = np.zeros((model.n_phys, 6))
            first = DOFS_PER_NODE * (model.node_of(bit_node) - 1)
            scatter[first:first + 6, :] = np.eye(6)
            loads = builder.AddSystem(AffineSystem(D=scatter, y0=top_force))
            loads.set_name("hook_and_bit_forces")
            builder.Connect(bit.GetOutputPort("bit_wrench"), loads.get_input_port())
            builder.Connect(loads.get_output_port(), bha.GetInputPort("nodal_forces"))
        else:
            builder.Connect(builder.AddSystem(ConstantVectorSource(top_force)).get_output_port(),
                            bha.GetInputPort("nodal_forces"))
        for node in nodes:
            # kinematics for the contact's witnesses and outputs only (read once or twice per step)
            connect_node_kinematics(builder, bha, node, contacts[node].GetInputPort("node_kinematics"))
        if nodes:
            modes = builder.AddSystem(Multiplexer([1] * len(nodes)))
            for k, node in enumerate(nodes):
                builder.Connect(contacts[node].GetOutputPort("mode_code"), modes.get_input_port(k))
            builder.Connect(modes.get_output_port(), bha.GetInputPort("contact_modes"))
            held = [node for node in nodes if axial_stick[node]]     # the 2-D stick contacts' held directions
            if held:
                directions = builder.AddSystem(Multiplexer([2] * len(held)))
                for k, node in enumerate(held):
                    builder.Connect(contacts[node].GetOutputPort("slip_direction"), directions.get_input_port(k))
                builder.Connect(directions.get_output_port(), bha.GetInputPort("contact_slip_directions"))
    else:
        builder.Connect(builder.AddSystem(ConstantVectorSource(top_force)).get_output_port(),
                        bha.GetInputPort("nodal_forces"))
        for node in nodes:
            builder.Connect(bha.GetOutputPort(f"kinematics_node{node}"), contacts[node].GetInputPort("node_kinematics"))
        for node in attachments:
            sources = []
            if node in contacts:
                sources.append(contacts[node].GetOutputPort("contact_wrench"))
            if bit is not None and node == bit_node:
                sources.append(bit.GetOutputPort("bit_wrench"))
            if len(sources) == 1:
                builder.Connect(sources[0], bha.GetInputPort(f"wrench_node{node}"))
            elif sources:
                total = builder.AddSystem(Adder(len(sources), 6))
                for k, port in enumerate(sources):
                    builder.Connect(port, total.get_input_port(k))
                builder.Connect(total.get_output_port(), bha.GetInputPort(f"wrench_node{node}"))
    if nodes:
        _wire_rolling(builder, [contacts[node] for node in nodes], bha)
    diagram = builder.Build()
    diagram.set_name("fem_drillstring")
    return FemDrillstringDiagram(scenario, diagram, bha, model, full, contacts, top, bit, hook_force, steady)


def _rows_of(size: int, rows) -> np.ndarray:
    """The (len(rows), size) matrix that picks ``rows`` of a vector of ``size``."""
    rows = list(rows)
    select = np.zeros((len(rows), size))
    select[np.arange(len(rows)), rows] = 1.0
    return select


# ============================================================================ loading / running
def load_drillstring_scenario(name_or_path):
    """Read a drillstring scenario (``thesis_table3``, ``thesis_table5``, ``thesis_table6`` or a path)."""
    path = scenario_path(name_or_path)
    data = rename_deprecated(dict(_toml(path)), "borehole", "wellbore", path.name)
    model = data.pop("model", None)
    try:
        if model == "lumped":
            return _load_lumped(data, path)
        if model == "fem":
            return _load_fem(data, path)
    except KeyError as error:
        raise ParameterError(f"{path.name}: section or key {error.args[0]!r} missing") from None
    except (ParameterError, units.UnitError) as error:
        raise type(error)(f"{path.name}: {error}") from None
    raise ParameterError(f"{path.name}: model = {model!r}: must be 'lumped' or 'fem'")


def build_drillstring(scenario, **kwargs):
    """build_lumped_drillstring or build_fem_drillstring, by the scenario's model."""
    if scenario.model == "lumped":
        return build_lumped_drillstring(scenario)
    return build_fem_drillstring(scenario, **kwargs)


def simulation_options(scenario) -> dict:
    """Integrator settings of a scenario (see run_drillstring)."""
    if scenario.model == "lumped":
        # crossing prediction (simulate), as for the FEM model: Table 3, 2 s: the same 23 events
        # in the same order (times within 2e-6 s), 22,274 evaluations instead of 26,992
        return dict(integrator="runge_kutta5", accuracy=scenario.accuracy, event_accuracy=1e-7,
                    max_step_size=scenario.max_step, crossing_prediction=True)
    # as diagrams.bha_whirl: RK5 verified there against the reference; the PDC bit's rule:
    # no step turns the bit by more than a blade pitch (at 4x the table speed)
    step = min(scenario.max_step, scenario.bit.pitch / (4.0 * scenario.speed)) if scenario.bit_on else scenario.max_step
    # crossing prediction (simulate): steps steered onto the guards' crossings, as in the BHA whirl;
    # Table 6, 0.5 s: the same 70 events, 45,451 evaluations instead of 303,415 (16.6 s against 84.4 s)
    return dict(integrator="runge_kutta5", accuracy=scenario.accuracy, event_accuracy=scenario.event_accuracy,
                max_step_size=step, crossing_prediction=True)


def run_drillstring(scenario, *, t_final: float | None = None, log_period: float = 1e-3,
                    progress: bool | None = None, reduction=None, lateral=None, built=None,
                    **simulate_options) -> SimulationResults:
    """Build and run a drillstring scenario (lumped or FEM); returns SimulationResults.

    ``reduction`` (FEM): full model -> reduced model; ``lateral`` (FEM): initial
    {node: (y, z, ydot, zdot)}; ``built``: an already built diagram of this scenario.
    """
    t_final = scenario.t_final if t_final is None else t_final
    if built is None:
        built = build_lumped_drillstring(scenario) if scenario.model == "lumped" else \
            build_fem_drillstring(scenario, reduction=reduction)
    setup = built.initial_conditions() if scenario.model == "lumped" else built.initial_conditions(lateral)
    options = simulation_options(scenario)
    options.update(simulate_options)
    bundled = built.log_all_ports() if scenario.model == "lumped" else None
    if bundled is not None:     # the string's ports in one (split back into log_ports' signals)
        try:
            results = simulate(built.diagram, t_final, set_initial_conditions=setup, log=bundled,
                               log_period=log_period, progress=progress, **options)
        except SimulationError as error:     # what was logged up to the stop, named as always
            if error.results is not None:
                built.split_logged(error.results)
            raise
        return built.split_logged(results)
    return simulate(built.diagram, t_final, set_initial_conditions=setup, log=built.log_ports(),
                    log_period=log_period, progress=progress, **options)
