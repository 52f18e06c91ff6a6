"""Wireline conveyance: scenario files, the diagram, one run, and its results.

::

    scenario = load_scenario("thesis_wireline.toml", overrides={"centralizer": {"standoff_in": 0.75}})
    result = run_wireline(scenario)            # WirelineResult
    result.write(out_dir)                      # tension.csv (t_s, depth_ft, tension_lbf, speed_in_s) + PNG
    result.depth_reached_ft, result.mean_tension_lbf, result.stuck_seconds

The diagram is three systems: the tool string (state, stick-slip modes),
the wall contact of all its contact bodies (one system, numpy over all
entries) and the cable with its constant-speed drive::

    cable.tension -> tool_string.cable_tension
    wall_contact.contact -> tool_string.contact
    tool_string.kinematics -> wall_contact.kinematics, cable.kinematics

Scenario files (TOML, units in keys or values; unknown keys are errors)
have sections ``[wellbore] [tool_string] [centralizer] [nose] [contact]
[cable] [run]``; ``diagrams/scenarios/thesis_wireline.toml`` is the thesis
base case with comments naming its sources.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import math
from pathlib import Path

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from downhole_dynamics.diagrams.simulate import SimulationResults, simulate
from downhole_dynamics import units
from downhole_dynamics.scenario import Table, read_toml
from downhole_dynamics.validation import ParameterError, check_choice, check_positive, check_range, fmt
from downhole_dynamics.wellbore import (AxisTable, Centreline, RugoseHoleSpec, Survey, TabulatedHole, Wellbore,
                                        generate_rugose_hole, read_caliper_csv, read_survey_csv)
from downhole_dynamics.wireline import (Centralizer, Nose, StringSection, ToolSection, ToolStringSpec,
                                        discretize, soft_string_tension)
from downhole_dynamics.systems.wireline_cable import CableParams, WirelineCable, stiffness_from_elongation
from downhole_dynamics.systems.wireline_tool_string import SLIDING_DOWN, SLIDING_UP, STUCK, WirelineToolString
from downhole_dynamics.systems.wireline_wall_contact import CONTACT_BLOCKS, ContactLaw, WirelineWallContact

__all__ = ["WirelineScenario", "RunSettings", "load_scenario", "parse_scenario", "scenario_path",
           "build_wireline", "run_wireline", "WirelineResult", "WirelineHandles", "steady_state",
           "merge_overrides", "simulate_handles", "animate"]

SCENARIOS = Path(__file__).resolve().parent / "scenarios"


# --------------------------------------------------------------------------------------
# Scenario
# --------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class RunSettings:
    """How to run: duration, start position, integrator settings (SI)."""

    t_final: float = 145.0
    start_nose_md: float = units.ft_to_m(140.0)
    start: str = "steady"              # steady: sliding at drive speed; rest: at rest, cable at start_tension
    start_tension: float | None = None
    log_period: float = 0.01
    accuracy: float = 1e-4             # converged on the thesis hole (see bench/bench_wireline.py)
    max_step: float = 0.01
    integrator: str = "runge_kutta3"

    def __post_init__(self):
        check_positive("run.t_final", self.t_final, "s")
        check_choice("run.start", self.start, ("steady", "rest"))
        check_positive("run.log_period", self.log_period, "s")
        check_positive("run.accuracy", self.accuracy)
        check_positive("run.max_step", self.max_step, "s")


@dataclasses.dataclass(frozen=True)
class WirelineScenario:
    name: str
    wellbore: Wellbore
    tool_string: ToolStringSpec
    contact: ContactLaw
    cable: CableParams
    run: RunSettings
    cable_weight_per_length: float = 0.0
    cable_friction: float = 0.0
    cable_depth: float | None = None
    cable_damping_ratio: float | None = None

    def with_run(self, **changes) -> "WirelineScenario":
        return dataclasses.replace(self, run=dataclasses.replace(self.run, **changes))


def scenario_path(name: str) -> Path:
    """``name`` as given if it exists, else from diagrams/scenarios (with or without .toml)."""
    path = Path(name)
    if path.exists():
        return path
    candidate = SCENARIOS / (name if name.endswith(".toml") else f"{name}.toml")
    if candidate.exists():
        return candidate
    raise FileNotFoundError(2, "No such scenario", str(name))


def merge_overrides(table: dict, overrides: dict | None) -> dict:
    """Deep-merge ``overrides`` into a copy of ``table``.

    A quantity given with a different unit spelling replaces the old spelling
    (``standoff_in`` replaces ``standoff``); a value of None removes the
    quantity in every spelling (``{"cable": {"stiffness": None}}``).
    """
    merged = copy.deepcopy(table)
    for key, value in (overrides or {}).items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = merge_overrides(merged[key], value)
            continue
        for old in [k for k in merged if k != key and _same_quantity(k, key)]:
            del merged[old]
        if value is None:
            merged.pop(key, None)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def _same_quantity(a: str, b: str) -> bool:
    """``standoff_in`` and ``standoff`` name one quantity; ``max_damping`` and ``max_diameter`` do not."""
    def stem(k):
        # the longest unit spelling that ends the key (N_mm, not mm, in stiffness_N_mm)
        suffixes = [u for dim in units.DIMENSIONS.values() for u in dim if u and k.endswith("_" + u)]
        return k[: -len(max(suffixes, key=len)) - 1] if suffixes else k
    return stem(a) == stem(b)


def load_scenario(name: str = "thesis_wireline", overrides: dict | None = None) -> WirelineScenario:
    path = scenario_path(name)
    table = read_toml(path)
    return parse_scenario(merge_overrides(table, overrides), name=path.stem, base_dir=path.parent)


def parse_scenario(table: dict, name: str = "scenario", base_dir: Path | None = None) -> WirelineScenario:
    """Build a scenario from a parsed TOML table (unknown keys are errors)."""
    top = Table(copy.deepcopy(table), "")
    title = top.string("name", name)
    top.raw("description")
    wellbore = _parse_wellbore(top.table("wellbore", {}), base_dir)
    centralizer = top.table("centralizer", None)
    tool_string = _parse_tool_string(top.table("tool_string", {}), centralizer, top.table("nose", {}))
    contact = _parse_contact(top.table("contact", {}))
    run = _parse_run(top.table("run", {}))
    cable, cable_w, cable_mu, cable_depth, ratio = _parse_cable(top.table("cable", {}))
    top.done()
    return WirelineScenario(title, wellbore, tool_string, contact, cable, run, cable_w, cable_mu, cable_depth, ratio)


def _optional(t: Table, spec, out: dict) -> dict:
    """The quantities of ``spec`` ((key, dimension), ...) that ``t`` gives, in SI, into ``out``."""
    for key, dim in spec:
        value = t.quantity(key, dim, default=None)
        if value is not None:
            out[key] = value
    return out


def _file(t: Table, key: str, base_dir) -> Path | None:
    text = t.string(key, None)
    if text is None:
        return None
    path = Path(text)
    if base_dir is not None and not path.is_absolute() and not path.exists():
        path = base_dir / path
    return path


def _parse_wellbore(t: Table, base_dir) -> Wellbore:
    kind = t.string("kind", "thesis", choices=("thesis", "gauge", "caliper"))
    inclination = t.quantity("inclination", "angle", default=math.radians(60.0))
    if kind == "thesis":
        fields = _optional(t, (("gauge_diameter", "length"), ("max_diameter", "length"), ("gauge_length", "length"),
                               ("rugose_length", "length"), ("tail_length", "length"),
                               ("mean_cell_length", "length"), ("hard_enlargement", "length"),
                               ("roughness", "length"), ("roughness_length", "length"),
                               ("resolution", "length")), {})
        for key in ("breakout_angle_deg", "washout_fraction", "washout_skew", "breakout_enlargement"):
            if key in t:
                fields[key] = t.number(key)
        for key in ("ledge_angle_deg", "opening_angle_deg"):
            if key in t:
                fields[key] = t.numbers(key)
        fields["seed"] = t.integer("seed", 1)
        hole = generate_rugose_hole(RugoseHoleSpec(**fields))
    elif kind == "gauge":
        diameter = t.quantity("diameter", "length")
        length = t.quantity("length", "length")
        check_positive("wellbore.diameter", diameter, "m")
        check_positive("wellbore.length", length, "m")
        hole = TabulatedHole(np.array([0.0, length]), np.full(2, 0.5 * diameter), source="gauge hole")
    else:
        path = _file(t, "caliper_csv", base_dir)
        if path is None:
            raise ParameterError("wellbore.caliper_csv: missing (kind = 'caliper' reads the hole from a CSV file)")
        hole = read_caliper_csv(path)
    survey_csv = _file(t, "survey_csv", base_dir)
    t.done()
    if survey_csv is None:
        survey = Survey.straight(hole.md_bottom - hole.md_top, inclination, md_top=hole.md_top)
    else:      # a survey from a file (the dynamic model refuses a hole that turns out of its vertical plane)
        survey = read_survey_csv(survey_csv)
    return Wellbore(survey, hole)


def _parse_tool_string(t: Table, c: Table | None, n: Table) -> ToolStringSpec:
    od = t.quantity("od", "length")
    sections = (ToolSection("tool_string", t.quantity("length", "length"), od, t.quantity("weight", "mass")),
                ToolSection("nose_tool", t.quantity("nose_tool_length", "length"), od,
                            t.quantity("nose_tool_weight", "mass")))
    total = t.quantity("total_weight", "mass", default=None)
    if total is not None:      # thesis text "about 2700 lbs" (digest 5.A.1): scale the parts to it
        check_positive("tool_string.total_weight", total, "kg")
        scale = total / (sections[0].mass + sections[1].mass)
        sections = tuple(dataclasses.replace(s, mass=s.mass * scale) for s in sections)
    kwargs = _optional(t, (("segment_length", "length"), ("limberness_sag", "length"),
                           ("limberness_length", "length"), ("body_contact_spacing", "length"),
                           ("knuckle_free_angle", "angle"), ("joint_stiffness", "torsional_stiffness"),
                           ("joint_damping_time", "time")), {})
    coated = t.boolean("coated", False)
    t.done()
    centralizer, count = None, 0
    if c is not None and c.data:
        count = c.integer("count", 0, low=0)
        if count:
            ckw = {"standoff": c.quantity("standoff", "length"), "profile": c.string("profile", "fluted"),
                   "material": c.string("material", "teflon")}
            optional = _optional(c, (("length", "length"), ("lead_angle", "angle"), ("mass", "mass"),
                                     ("blade_width", "length")), {})
            if "lead_angle" in optional:
                optional["lead_angle_deg"] = math.degrees(optional.pop("lead_angle"))
            ckw.update(optional)
            if "blade_count" in c:
                ckw["blade_count"] = c.integer("blade_count", low=1)
            centralizer = Centralizer(**ckw)
            positions = c.numbers("positions_ft", None)          # explicit placement (ft below the cable head)
            if positions is not None:
                if len(positions) != count:
                    raise ParameterError(f"centralizer.positions_ft has {len(positions)} values, count = {count}")
                kwargs["centralizer_positions"] = tuple(units.ft_to_m(p) for p in positions)
        else:
            c.data.clear()
        c.done()
    nose = Nose(kind=n.string("kind", "hemisphere"), diameter=n.quantity("diameter", "length", default=None),
                material=n.string("material", None),
                rolling_resistance=n.number("rolling_resistance", Nose().rolling_resistance))
    n.done()
    return ToolStringSpec(sections=sections, centralizer=centralizer, centralizer_count=count, nose=nose,
                          coated=coated, **kwargs)


def _parse_contact(t: Table) -> ContactLaw:
    exponent = t.number("exponent", ContactLaw().exponent)
    force = t.quantity("force_at_reference", "force", default=None)
    penetration = t.quantity("reference_penetration", "length", default=1e-3)
    kw = _optional(t, (("max_damping", "damping"), ("damping_ramp", "length")), {})
    t.done()
    if force is None:
        return ContactLaw(exponent=exponent, **kw)
    return ContactLaw.from_reference(force, penetration, exponent, **kw)


def _parse_cable(t: Table):
    stiffness = t.quantity("stiffness", "stiffness", default=None)
    depth = t.quantity("depth", "length", default=None)
    el = t.quantity("elongation_coefficient", "length_per_force_length", default=None)
    if stiffness is None:
        if depth is None or el is None:
            raise ParameterError("cable: give stiffness (e.g. stiffness_N_mm = 4.8) or depth and "
                                 "elongation_coefficient (e.g. depth_ft = 5000, elongation_coefficient_mm_kN_km = 136.7)")
        stiffness = stiffness_from_elongation(el, depth)
    elif el is not None:
        raise ParameterError("cable: give stiffness or elongation_coefficient (with depth), not both")
    speed = t.quantity("drive_speed", "speed")
    direction = t.string("direction", "run_in", choices=("run_in", "pull_out"))
    damping = t.quantity("damping", "damping", default=0.0)
    ratio = t.number("damping_ratio", None) if "damping_ratio" in t else None
    if ratio is not None:
        if damping:
            raise ParameterError("cable: give damping or damping_ratio, not both")
        damping = None
        ratio = check_range("cable.damping_ratio", ratio, 0.0, 2.0)
    slack = t.boolean("slack", True)
    weight = t.quantity("weight_per_length", "mass_per_length", default=0.0)
    friction = t.number("friction", 0.0)
    t.done()
    speed = abs(speed) if direction == "run_in" else -abs(speed)
    return (CableParams(stiffness=stiffness, drive_speed=speed, damping=damping or 0.0, slack=slack),
            weight * units.G0, friction, depth, ratio)


def _parse_run(t: Table) -> RunSettings:
    kw = _optional(t, (("t_final", "time"), ("start_nose_md", "length"), ("log_period", "time"),
                       ("max_step", "time"), ("start_tension", "force")), {})
    for key in ("start", "integrator"):
        if key in t:
            kw[key] = t.string(key)
    if "accuracy" in t:
        kw["accuracy"] = t.number("accuracy")
    t.done()
    return RunSettings(**kw)


# --------------------------------------------------------------------------------------
# Diagram
# --------------------------------------------------------------------------------------

@dataclasses.dataclass
class WirelineHandles:
    diagram: object
    tool_string: WirelineToolString
    contact: WirelineWallContact
    cable: WirelineCable
    axis: AxisTable
    scenario: WirelineScenario
    initial_state: np.ndarray
    initial_mode: int
    contacts: list = dataclasses.field(default_factory=list)


def _md_window(scenario: WirelineScenario):
    """MD range the string can reach during the run (with margins), checked against the hole."""
    spec, run, wellbore = scenario.tool_string, scenario.run, scenario.wellbore
    length = spec.length
    travel = abs(scenario.cable.drive_speed) * run.t_final
    head0 = run.start_nose_md - length
    margin = units.ft_to_m(2.0)
    if length >= wellbore.md_bottom - wellbore.md_top:
        raise ParameterError(f"tool string length {fmt(units.m_to_ft(length))} ft: must be shorter than the hole "
                             f"({fmt(units.m_to_ft(wellbore.md_bottom - wellbore.md_top))} ft)")
    if head0 < wellbore.md_top:
        raise ParameterError(f"run.start_nose_md = {fmt(units.m_to_ft(run.start_nose_md))} ft: the string "
                             f"({fmt(units.m_to_ft(length))} ft) would start above the top of the hole at "
                             f"{fmt(units.m_to_ft(wellbore.md_top))} ft; start at >= "
                             f"{fmt(units.m_to_ft(wellbore.md_top + length))} ft")
    if scenario.cable.drive_speed > 0:
        lo, hi = head0, run.start_nose_md + travel + margin
    else:
        lo, hi = head0 - travel - margin, run.start_nose_md
    if hi > wellbore.md_bottom or lo < wellbore.md_top:
        raise ParameterError(f"run.t_final = {fmt(run.t_final)} s: at {fmt(units.m_to_ft(abs(scenario.cable.drive_speed)) * 3600)} ft/h "
                             f"the string could reach MD {fmt(units.m_to_ft(hi if hi > wellbore.md_bottom else lo))} ft, "
                             f"outside the hole [{fmt(units.m_to_ft(wellbore.md_top))}, "
                             f"{fmt(units.m_to_ft(wellbore.md_bottom))}] ft; shorten the run or lengthen the hole")
    return max(lo - margin, wellbore.md_top), min(hi + margin, wellbore.md_bottom)


def build_wireline(scenario: WirelineScenario, initial_tension: float | None = None,
                   contact_per_body: bool = False) -> WirelineHandles:
    """The three-system diagram of ``scenario``; the cable's initial tension from :func:`steady_state`.

    ``contact_per_body=True`` builds one wall-contact system per contact body
    instead of one for all (same physics; the benchmark's baseline).
    """
    wellbore = scenario.wellbore
    md_from, md_to = _md_window(scenario)
    hole = wellbore.hole
    spacing = float(np.min(np.diff(hole.md))) if isinstance(hole, TabulatedHole) else units.in_to_m(0.25)
    spacing = min(spacing, units.in_to_m(0.25))
    string = discretize(scenario.tool_string, spacing)
    axis = AxisTable(wellbore, md_from - string.length, md_to + string.length)
    axis.check_planar()
    contact = WirelineWallContact(wellbore, string, scenario.contact, md_from - units.ft_to_m(1.0),
                                  md_to + string.length, spacing)
    mode = SLIDING_DOWN if scenario.cable.drive_speed >= 0 else SLIDING_UP
    cable_mass = scenario.cable_weight_per_length * (scenario.cable_depth or 0.0) / units.G0
    cable_params = dataclasses.replace(scenario.cable, mass=cable_mass)
    if scenario.cable_damping_ratio is not None:     # c = 2 zeta sqrt(K m) of the cable-string axial mode
        mass = string.axial_mass + cable_params.rayleigh_mass
        cable_params = dataclasses.replace(cable_params, damping=2.0 * scenario.cable_damping_ratio
                                           * math.sqrt(cable_params.stiffness * mass))
    contacts = [contact]
    if contact_per_body:
        contacts = [WirelineWallContact(wellbore, string, scenario.contact, md_from - units.ft_to_m(1.0),
                                        md_to + string.length, spacing, contacts=[k], tables=contact.tables,
                                        name=f"wall_contact_{k}") for k in range(string.n_contacts)]
    entries = np.concatenate([c.entry_contact for c in contacts])
    tool = WirelineToolString(string, axis, entries, extra_axial_mass=cable_params.rayleigh_mass,
                              initial_mode=mode if scenario.run.start == "steady" else STUCK,
                              entry_groups=[c.n_entries for c in contacts])
    # the initial state uses an all-bodies evaluator in the tool's entry order
    evaluator = contact if not contact_per_body else _EntryOrder(contacts)
    x0, tension0, mode0 = steady_state(tool, evaluator, scenario)
    if initial_tension is not None:
        tension0 = initial_tension
    cable_params = dataclasses.replace(cable_params, initial_tension=tension0,
                                       surface_offset=_cable_surface_offset(scenario, tension0))
    cable = WirelineCable(cable_params, x0[0], 2 + 2 * string.n_nodes, speed_index=1 + string.n_nodes)
    builder = DiagramBuilder()
    for system in [tool, cable] + contacts:
        builder.AddSystem(system)
    builder.Connect(cable.get_output_port(0), tool.tension_port)
    for c, port in zip(contacts, tool.contact_ports):
        builder.Connect(c.get_output_port(0), port)
        builder.Connect(tool.get_output_port(0), c.kinematics_port)
    builder.Connect(tool.get_output_port(0), cable.kinematics_port)
    diagram = builder.Build()
    diagram.set_name("wireline")
    return WirelineHandles(diagram, tool, contacts[0] if not contact_per_body else None, cable, axis, scenario,
                           x0, mode0, contacts)


class _EntryOrder:
    """Several contact systems evaluated together, their packed blocks in the tool string's entry order."""

    def __init__(self, contacts):
        self.contacts = contacts

    def evaluate(self, kinematics):
        blocks = [c.evaluate(kinematics)["packed"].reshape(len(CONTACT_BLOCKS), -1) for c in self.contacts]
        return {"packed": np.hstack(blocks).ravel()}


def _cable_surface_offset(scenario: WirelineScenario, head_tension: float) -> float:
    """Steady weight-and-drag tension of the cable above the head (soft string along the survey)."""
    w = scenario.cable_weight_per_length
    if w <= 0:
        return 0.0
    depth = scenario.cable_depth
    if depth is None:
        raise ParameterError("cable.weight_per_length needs cable.depth (the cable length in the hole)")
    head = scenario.run.start_nose_md - scenario.tool_string.length
    # the hole above the modelled section continues along the survey's top direction
    survey = scenario.wellbore.survey
    extended = Survey(np.concatenate([[head - depth], survey.md]),
                      np.concatenate([[survey.inclination[0]], survey.inclination]),
                      np.concatenate([[survey.azimuth[0]], survey.azimuth]))
    motion = "run_in" if scenario.cable.drive_speed >= 0 else "pull_out"
    md, tension, _ = soft_string_tension(Centreline(extended),
                                         [StringSection(head - depth, head, w, scenario.cable_friction)],
                                         motion, head_tension)
    return float(tension[0] - head_tension)


def steady_state(tool: WirelineToolString, contact: WirelineWallContact, scenario: WirelineScenario):
    """Initial state: lateral equilibrium on the wall and the cable tension that holds it.

    ``start = "steady"``: sliding at the drive speed, tension = weight - drag
    (the string keeps its speed). ``start = "rest"``: at rest (stuck), cable
    at ``run.start_tension`` or, if not given, the tension with no friction.
    """
    from scipy.optimize import least_squares

    run = scenario.run
    string = tool.string
    n = string.n_nodes
    head = run.start_nose_md - string.length
    speed = scenario.cable.drive_speed if run.start == "steady" else 0.0
    mode = (SLIDING_DOWN if speed >= 0 else SLIDING_UP) if run.start == "steady" else STUCK
    direction = np.full(tool.n_entries, float(mode or 1))
    # start each node just touching the low wall under the largest body near it
    r_hole = scenario.wellbore.radius(head + string.node_x)
    y_guess = -(r_hole - string.spec.outer_radius) - 5e-4     # slightly into the wall: contact stiffness guides the solver

    def lateral(y):
        x = tool.state_vector(head, y, speed, np.zeros(n))
        packed = contact.evaluate(tool.kinematics_of(x))["packed"]
        accel = tool.dynamics(x, 0.0, packed, mode, direction, full=False)["accel"][1:]
        return string.lateral_mass @ accel / (units.G0 * string.mass / n)

    solution = least_squares(lateral, y_guess, xtol=1e-14, ftol=1e-14, gtol=1e-14, method="lm")
    y = solution.x
    x = tool.state_vector(head, y, speed, np.zeros(n))
    b = tool.dynamics(x, 0.0, contact.evaluate(tool.kinematics_of(x))["packed"], mode, direction)
    if run.start == "steady":
        tension = b["free"] + b["friction_s"]          # free at zero tension plus friction: zero acceleration
        if tension <= 0 and speed > 0:
            raise ParameterError(f"run.start = 'steady': at nose MD {fmt(units.m_to_ft(run.start_nose_md))} ft "
                                 f"the drag exceeds the string's weight component ({fmt(units.n_to_lbf(tension))} "
                                 f"lbf tension needed): it cannot run in on its own; start = 'rest'")
    else:
        tension = run.start_tension if run.start_tension is not None else b["free"]
    return x, float(tension), mode


# --------------------------------------------------------------------------------------
# Run and results
# --------------------------------------------------------------------------------------

@dataclasses.dataclass
class WirelineResult:
    """Time series of one run in SI, with field-unit views and thesis-style outputs."""

    scenario: WirelineScenario
    t: np.ndarray
    head_md: np.ndarray
    speed: np.ndarray
    tension: np.ndarray
    surface_tension: np.ndarray
    mode: np.ndarray
    lateral: np.ndarray                 # (samples, nodes) node offsets towards the high side, m
    normal_force: np.ndarray            # (samples, contacts) N
    friction_force: np.ndarray          # (samples, contacts) axial friction, N
    energy: dict
    power: dict
    contact_labels: tuple
    node_x: np.ndarray
    sim: SimulationResults
    start_nose_md: float

    @property
    def nose_md(self) -> np.ndarray:
        return self.head_md + self.node_x[-1]

    @property
    def descent_ft(self) -> np.ndarray:
        """Nose travel from its start, ft (the thesis 'descent depth')."""
        return units.m_to_ft(self.nose_md - self.start_nose_md)

    @property
    def tension_lbf(self) -> np.ndarray:
        return units.n_to_lbf(self.tension)

    @property
    def speed_in_s(self) -> np.ndarray:
        return units.m_to_in(self.speed)

    def _time_mean(self, values):
        if self.t.size < 2:
            return float(values[0])
        return float(np.trapezoid(values, self.t) / (self.t[-1] - self.t[0]))

    @property
    def mean_tension_lbf(self) -> float:
        return self._time_mean(self.tension_lbf)

    @property
    def min_tension_lbf(self) -> float:
        return float(np.min(self.tension_lbf))

    @property
    def depth_reached_ft(self) -> float:
        """Deepest nose MD reached, ft."""
        return float(units.m_to_ft(np.max(self.nose_md)))

    def stuck_intervals(self) -> list[tuple[float, float]]:
        """(start, end) times of the stuck mode, from the exact event log."""
        intervals, start = [], None
        for event in self.sim.events:
            if event.contact != "string":
                continue
            if event.to_mode == "stuck":
                start = event.t
            elif event.from_mode == "stuck" and start is not None:
                intervals.append((start, event.t))
                start = None
        if start is not None:
            intervals.append((start, float(self.t[-1])))
        if self.mode.size and self.mode[0] == STUCK and (not intervals or intervals[0][0] > self.t[0]):
            first_release = next((e.t for e in self.sim.events if e.contact == "string"
                                  and e.from_mode == "stuck"), float(self.t[-1]))
            intervals.insert(0, (float(self.t[0]), first_release))
        return intervals

    @property
    def stuck_seconds(self) -> float:
        return float(sum(b - a for a, b in self.stuck_intervals()))

    def seconds_below(self, tension_lbf: float) -> float:
        """Time the cable-head tension spends below ``tension_lbf`` (s; linear between samples)."""
        below = self.tension_lbf < tension_lbf
        if self.t.size < 2:
            return 0.0
        return float(np.sum(np.diff(self.t) * 0.5 * (below[1:].astype(float) + below[:-1])))

    @property
    def tension_std_lbf(self) -> float:
        """Time-weighted standard deviation of the tension (lbf): the thesis's "fluctuation" (Figs. 17-19)."""
        deviation = self.tension_lbf - self.mean_tension_lbf
        return math.sqrt(max(self._time_mean(deviation * deviation), 0.0))

    def summary(self) -> dict:
        # 600 lbf: the thesis's threshold for a tension dip at depth (Fig. 19, digest 1.3)
        return {"mean_tension_lbf": self.mean_tension_lbf, "min_tension_lbf": self.min_tension_lbf,
                "stuck_seconds": self.stuck_seconds, "depth_reached_ft": self.depth_reached_ft,
                "seconds_below_600_lbf": self.seconds_below(600.0), "tension_std_lbf": self.tension_std_lbf}

    def write_csv(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["t_s", "depth_ft", "tension_lbf", "speed_in_s"])
            for row in zip(self.t, self.descent_ft, self.tension_lbf, self.speed_in_s):
                writer.writerow([f"{v:.6g}" for v in row])
        return path

    # a run whose string is stuck longer than this fraction of it "hangs up": against depth its tension
    # would be a vertical line, so the plots draw it against time
    HANG_UP_FRACTION = 0.1

    @property
    def hangs_up(self) -> bool:
        """True if the string spends more than ``HANG_UP_FRACTION`` of the run stuck."""
        duration = float(self.t[-1] - self.t[0]) if self.t.size > 1 else 0.0
        return duration > 0 and self.stuck_seconds > self.HANG_UP_FRACTION * duration

    def plot(self, path=None, title: str | None = None, against: str = "auto"):
        """Cable-head tension (black) with the nose contact force (blue, thesis Fig. 6) and string speed.

        ``against="depth"``: vs the nose's descent depth (the thesis's plots); ``"time"``: vs time, with
        the stuck intervals shaded and the descent depth in a third panel; ``"auto"`` (default) takes time
        when the run hangs up (:attr:`hangs_up`) and depth otherwise. Returns the Figure (closed once
        written if ``path`` is given).
        """
        import matplotlib.pyplot as plt
        check_choice("against", against, ("auto", "depth", "time"))
        by_time = against == "time" or (against == "auto" and self.hangs_up)
        if by_time:
            fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
            x, xlabel = self.t, "time (s)"
        else:
            fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
            x, xlabel = self.descent_ft, "descent depth of the nose (ft)"
        ax1.plot(x, self.tension_lbf, color="black", lw=0.8, label="cable-head tension")
        if self.normal_force is not None:
            nose = self.contact_labels.index("nose")
            ax1.plot(x, units.n_to_lbf(self.normal_force[:, nose]), color="tab:blue", lw=0.6,
                     label="nose contact force")
        ax1.set_ylabel("force (lbf)")
        ax2.plot(x, self.speed_in_s, color="tab:blue", lw=0.8, label="string speed")
        ax2.axhline(units.m_to_in(self.scenario.cable.drive_speed), color="gray", ls="--", lw=0.8,
                    label="cable drive speed")
        ax2.set_ylabel("string speed (in/s)")
        axes = (ax1, ax2)
        if by_time:
            ax3.plot(x, self.descent_ft, color="black", lw=0.8, label="nose descent depth")
            ax3.set_ylabel("descent depth (ft)")
            axes = (ax1, ax2, ax3)
            for k, (a, b) in enumerate(self.stuck_intervals()):
                for ax in axes:
                    ax.axvspan(a, b, color="tab:red", alpha=0.15, lw=0,
                               label="string stuck" if (k == 0 and ax is ax1) else None)
        for ax in axes:
            ax.grid(alpha=0.3)
            ax.legend(loc="best", fontsize=8)
        axes[-1].set_xlabel(xlabel)
        ax1.set_title((title or self.scenario.name)
                      + (f" (stuck {self.stuck_seconds:.1f} of {self.t[-1] - self.t[0]:.1f} s: against time)"
                         if by_time else ""))
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=110)
            plt.close(fig)
        return fig

    def plot_snapshot(self, t: float, path=None, margin_ft: float = 10.0):
        """The string in the hole at time ``t`` (side view of the vertical plane, thesis Fig. 26):
        the low and high wall, the string axis, every contact body, red where it touches."""
        import matplotlib.pyplot as plt
        k = int(np.clip(np.searchsorted(self.t, t), 0, self.t.size - 1))
        spec = self.scenario.tool_string
        string = discretize(spec, units.in_to_m(0.25))
        hole = self.scenario.wellbore.hole
        md = np.linspace(self.head_md[k] - units.ft_to_m(margin_ft),
                         min(self.nose_md[k] + units.ft_to_m(margin_ft), hole.md_bottom), 4000)
        fig, ax = plt.subplots(figsize=(14, 4))
        ax.plot(units.m_to_ft(md), -units.m_to_in(hole.radius(md, math.pi)), color="saddlebrown", lw=1)
        ax.plot(units.m_to_ft(md), units.m_to_in(hole.radius(md, 0.0)), color="saddlebrown", lw=1)
        ax.plot(units.m_to_ft(self.head_md[k] + string.node_x), units.m_to_in(self.lateral[k]), "b.-", lw=1)
        offsets = string.interpolation @ self.lateral[k]
        touching = self.normal_force[k] > 0 if self.normal_force is not None else np.zeros(string.n_contacts, bool)
        for x, y, b, hit in zip(string.contact_x, offsets, string.contact_body, touching):
            body = string.bodies[b]
            ax.plot([units.m_to_ft(self.head_md[k] + x)] * 2, units.m_to_in(np.array([y - body.radius, y + body.radius])),
                    color="red" if hit else "green", lw=2.5 if body.name != "body" else 0.8)
        ax.set_xlabel("measured depth (ft)")
        ax.set_ylabel("offset towards the high side (in)")
        ax.set_title(f"t = {self.t[k]:.2f} s: tension {self.tension_lbf[k]:.0f} lbf, speed {self.speed_in_s[k]:.1f} in/s"
                     f" (red: touching the wall)")
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=100)
            plt.close(fig)
        return fig

    def write(self, folder) -> dict:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        csv_path = self.write_csv(folder / "tension.csv")
        png_path = folder / "tension.png"
        self.plot(png_path)
        return {"csv": csv_path, "png": png_path}

    def positions_3d(self, every: int = 1) -> np.ndarray:
        """(samples, nodes, 3) node positions (north, east, TVD) in m."""
        axis_md = self.head_md[::every, None] + self.node_x[None, :]
        _, h, _, _, _, p = self.scenario.wellbore.centreline.frame(axis_md)
        return p + self.lateral[::every, :, None] * h


def run_wireline(scenario: WirelineScenario, *, t_final: float | None = None, progress: bool | None = None,
                 raise_on_failure: bool = True) -> WirelineResult:
    """Simulate ``scenario`` and return its :class:`WirelineResult`."""
    if t_final is not None:
        scenario = scenario.with_run(t_final=t_final)
    handles = build_wireline(scenario)
    return simulate_handles(handles, progress=progress, raise_on_failure=raise_on_failure)


def simulate_handles(handles: WirelineHandles, *, progress=None, raise_on_failure=True,
                     set_initial_conditions=None) -> WirelineResult:
    scenario = handles.scenario
    run = scenario.run
    tool, contact, cable = handles.tool_string, handles.contact, handles.cable

    def setup(root):
        context = tool.GetMyMutableContextFromRoot(root)
        context.SetContinuousState(handles.initial_state)
        context.get_mutable_abstract_state(tool.mode_index).set_value(int(handles.initial_mode))
        direction = np.full(tool.n_entries, float(handles.initial_mode or 1))
        context.get_mutable_abstract_state(tool.entry_state_index).set_value(direction)
        if set_initial_conditions is not None:
            set_initial_conditions(root)

    log = {"motion": tool.GetOutputPort("motion"), "kin": tool.GetOutputPort("kinematics"),
           "friction": tool.GetOutputPort("friction_force"), "energy": tool.GetOutputPort("energy"),
           "power": tool.GetOutputPort("power"), "cable": cable.GetOutputPort("cable")}
    if contact is not None:
        log.update({"normal": contact.GetOutputPort("normal_force"), "contact_energy": contact.GetOutputPort("energy")})
    sim = simulate(handles.diagram, run.t_final, set_initial_conditions=setup, log=log, log_period=run.log_period,
                   integrator=run.integrator, accuracy=run.accuracy, max_step_size=run.max_step,
                   progress=progress, raise_on_failure=raise_on_failure, max_events_per_second=500.0)
    n = tool.n_nodes
    kin = sim["kin"]                                   # the tool-string state: s, y..., sdot, ydot...
    energy = {k: sim[f"energy.{k}"] for k in tool.output_fields["energy"]}
    no_contact_log = np.full(sim.t.size, np.nan)
    energy["contact_elastic"] = sim["contact_energy.elastic_energy"] if contact is not None else no_contact_log
    energy["cable"] = sim["cable.energy"]
    power = {k: sim[f"power.{k}"] for k in tool.output_fields["power"]}
    power["contact_damping"] = sim["contact_energy.damping_power"] if contact is not None else no_contact_log
    power["drive"] = sim["cable.drive_power"]
    power["cable_damping"] = sim["cable.damping_power"]
    return WirelineResult(scenario=scenario, t=sim.t, head_md=kin[:, 0], speed=kin[:, 1 + n],
                          tension=sim["cable.tension"], surface_tension=sim["cable.surface_tension"],
                          mode=sim["motion.mode"].astype(int), lateral=kin[:, 1:1 + n],
                          normal_force=sim["normal"] if contact is not None else None,
                          friction_force=sim["friction"], energy=energy,
                          power=power, contact_labels=tool.string.contact_label, node_x=tool.string.node_x,
                          sim=sim, start_nose_md=run.start_nose_md)


# --------------------------------------------------------------------------------------
# Meshcat animation
# --------------------------------------------------------------------------------------

def _to_meshcat(p):
    """(north, east, TVD) -> meshcat (east, north, up): right-handed, z up."""
    p = np.asarray(p)
    return np.stack([p[..., 1], p[..., 0], -p[..., 2]], axis=-1)


def animate(result: WirelineResult, meshcat=None, *, fps: float = 10.0, html_path=None, angles: int = 24,
            hole_step: float = units.in_to_m(3.0), view_ft: float = 30.0):
    """Animate a run in Meshcat: the hole wall (translucent), the string, centralizers and nose.

    Returns the Meshcat instance (a new local server if none is given; Drake
    serves its page offline). ``html_path`` also writes a standalone HTML file
    of the recording (``Meshcat.StaticHtml``).

    The view follows the nose: the scene moves so that the point a quarter of
    ``view_ft`` above the nose stays at the origin, and the camera looks at it
    from the side of the hole (square to the hole axis, from slightly above),
    ``view_ft`` of hole across the window. A whole string framed at once would be a thin line (130 ft of
    string in an 8.5 in hole); the viewer can still orbit and zoom out. The
    grid and axes are hidden: they sit at the origin, inside the hole.
    """
    from pydrake.geometry import Cylinder, Meshcat, Rgba, Sphere
    from pydrake.math import RigidTransform, RotationMatrix

    check_positive("fps", fps, "1/s")
    check_positive("view_ft", view_ft, "ft")
    if meshcat is None:
        meshcat = Meshcat()
    scenario = result.scenario
    wellbore, spec = scenario.wellbore, scenario.tool_string
    string = discretize(spec, units.in_to_m(0.25))
    centre = wellbore.centreline
    # the hole over the MD the run covers
    lo = float(np.min(result.head_md)) - units.ft_to_m(5.0)
    hi = min(float(np.max(result.nose_md)) + units.ft_to_m(5.0), wellbore.md_bottom)
    md = np.arange(max(lo, wellbore.md_top), hi, hole_step)
    phi = np.linspace(0.0, 2 * math.pi, angles, endpoint=False)
    t_axis, h_axis, r_axis, _, _, p_axis = centre.frame(md)
    radius = wellbore.radius(md[:, None], phi[None, :])
    ring = (p_axis[:, None, :] + radius[..., None] * (np.cos(phi)[None, :, None] * h_axis[:, None, :]
                                                       + np.sin(phi)[None, :, None] * r_axis[:, None, :]))
    vertices = _to_meshcat(ring.reshape(-1, 3)).T
    i, j = np.meshgrid(np.arange(md.size - 1), np.arange(angles), indexing="ij")
    a, b = i * angles + j, i * angles + (j + 1) % angles
    c, d = a + angles, b + angles
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([b, d, c], -1).reshape(-1, 3)]).T
    meshcat.Delete("/wireline")
    meshcat.SetTriangleMesh("/wireline/hole", vertices, faces.astype(np.int32), Rgba(0.55, 0.45, 0.35, 0.25))
    # the string: segments, centralizers, nose
    steel, teflon = Rgba(0.6, 0.6, 0.65, 1.0), Rgba(0.95, 0.95, 0.9, 1.0)
    r_body = spec.body_radius
    for k, length in enumerate(string.segment_length):
        meshcat.SetObject(f"/wireline/string/segment{k}", Cylinder(r_body, float(length)), steel)
    offsets = spec.centralizer_offsets
    if spec.centralizer is not None:
        c = spec.centralizer
        colour = teflon if c.material == "teflon" else steel
        for k in range(len(offsets)):
            meshcat.SetObject(f"/wireline/string/centralizer{k}", Cylinder(r_body + c.standoff, c.length), colour)
    nose_radius = r_body if spec.nose.kind == "hemisphere" else 0.5 * spec.nose.diameter
    meshcat.SetObject("/wireline/string/nose", Sphere(nose_radius),
                      steel if spec.nose.kind != "ball" else teflon)

    def frame(k):
        axis_md = result.head_md[k] + string.node_x
        _, h, _, _, _, p = centre.frame(axis_md)
        nodes = _to_meshcat(p + result.lateral[k][:, None] * h)
        return nodes

    def place(path, a, b, t):
        direction = b - a
        rotation = RotationMatrix.MakeFromOneVector(direction / np.linalg.norm(direction), 2)
        meshcat.SetTransform(path, RigidTransform(rotation, 0.5 * (a + b)), time_in_recording=t)

    def along(nodes, x):
        s = np.clip(np.searchsorted(string.node_x, x, side="right") - 1, 0, string.n_nodes - 2)
        f = (x - string.node_x[s]) / string.segment_length[s]
        return nodes[s] + f * (nodes[s + 1] - nodes[s]), nodes[s], nodes[s + 1]

    # the camera: square to the hole axis at the nose's start, from 20 deg above the horizontal side
    # view, far enough for view_ft of hole across a 75 deg (vertical) field of view at a 16:9 window
    start_nodes = frame(0)
    axis = start_nodes[-1] - start_nodes[-2]
    axis /= np.linalg.norm(axis)
    side = np.cross(axis, [0.0, 0.0, 1.0])
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-9 else np.array([1.0, 0.0, 0.0])
    half_width = 0.5 * units.ft_to_m(view_ft)
    distance = half_width / (math.tan(math.radians(37.5)) * 16.0 / 9.0)
    look = math.radians(20.0)
    lead = 0.5 * half_width * axis            # the view centre, up the string from the nose
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)
    meshcat.SetCameraPose(distance * (math.cos(look) * side + math.sin(look) * np.array([0.0, 0.0, 1.0])),
                          np.zeros(3))

    def draw(k, t):
        """The string at sample k; ``t`` None: now (what the page shows before it plays), else recorded."""
        nodes = frame(k)
        meshcat.SetTransform("/wireline", RigidTransform(-(nodes[-1] - lead)), time_in_recording=t)   # follow the nose
        for s in range(string.n_nodes - 1):
            place(f"/wireline/string/segment{s}", nodes[s], nodes[s + 1], t)
        for m, x in enumerate(offsets):
            point, a, b = along(nodes, x)
            place(f"/wireline/string/centralizer{m}", point - 0.5 * (b - a) / np.linalg.norm(b - a) * 1e-3,
                  point + 0.5 * (b - a) / np.linalg.norm(b - a) * 1e-3, t)
        meshcat.SetTransform("/wireline/string/nose", RigidTransform(nodes[-1]), time_in_recording=t)

    draw(0, None)
    meshcat.StartRecording(frames_per_second=fps, set_visualizations_while_recording=False)
    times = np.arange(result.t[0], result.t[-1], 1.0 / fps)
    samples = np.searchsorted(result.t, times).clip(0, result.t.size - 1)
    for t, k in zip(times, samples):
        draw(k, t)
    meshcat.StopRecording()
    meshcat.PublishRecording()
    if html_path is not None:
        path = Path(html_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(meshcat.StaticHtml())
    return meshcat
