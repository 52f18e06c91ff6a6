"""The wireline diagram of a :class:`~downhole_dynamics.diagrams.wireline_scenario.WirelineScenario`
and its initial state (lateral equilibrium on the wall, the cable tension that holds it).

The diagram is three systems: the tool string (state, stick-slip modes),
the wall contact of all its contact bodies (one system, numpy over all
entries) and the cable with its constant-speed drive::

    cable.tension -> tool_string.cable_tension
    wall_contact.contact -> tool_string.contact
    tool_string.kinematics -> wall_contact.kinematics, cable.kinematics

The public entry is :mod:`downhole_dynamics.diagrams.wireline`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from downhole_dynamics import units
from downhole_dynamics.soft_string import StringSection, soft_string_tension
from downhole_dynamics.validation import ParameterError, fmt
from downhole_dynamics.wellbore import AxisTable, Centreline, Survey, TabulatedHole
from downhole_dynamics.wireline import discretize
from downhole_dynamics.diagrams.wireline_scenario import WirelineScenario
from downhole_dynamics.systems.wireline_cable import WirelineCable
from downhole_dynamics.systems.wireline_tool_string import SLIDING_POSITIVE, SLIDING_NEGATIVE, STUCK, WirelineToolString
from downhole_dynamics.systems.wireline_wall_contact import CONTACT_BLOCKS, WirelineWallContact

__all__ = ["WirelineDiagram", "build_wireline", "steady_state"]


@dataclasses.dataclass
class WirelineDiagram:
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
                   contact_per_body: bool = False, compiled: bool | None = None,
                   fused: bool | None = None) -> WirelineDiagram:
    """The three-system diagram of ``scenario``; the cable's initial tension from :func:`steady_state`.

    ``contact_per_body=True`` builds one wall-contact system per contact body
    instead of one for all (same physics; the benchmark's baseline).
    ``compiled``: the wall contact's and the tool string's derivative kernels
    from numba (:mod:`~downhole_dynamics.systems.wireline_kernels`); default
    (None): when numba is installed; False: the numpy path. ``fused``: the tool
    string computes the contact and the cable tension in its own derivatives
    (:meth:`WirelineToolString.fuse`; the same numbers, one callback per
    evaluation instead of three); default: whenever the kernels are compiled.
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
                                  md_to + string.length, spacing, compiled=compiled)
    mode = SLIDING_POSITIVE if scenario.cable.drive_speed >= 0 else SLIDING_NEGATIVE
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
                                        name=f"wall_contact_{k}", compiled=compiled) for k in range(string.n_contacts)]
    entries = np.concatenate([c.entry_contact for c in contacts])
    tool = WirelineToolString(string, axis, entries, extra_axial_mass=cable_params.rayleigh_mass,
                              initial_mode=mode if scenario.run.start == "steady" else STUCK,
                              entry_groups=[c.n_entries for c in contacts],
                              compiled=None if compiled is None else (compiled and axis.straight))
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
    for c, port, tangent in zip(contacts, tool.contact_ports, tool.tangent_ports):
        builder.Connect(c.get_output_port(0), port)
        builder.Connect(c.GetOutputPort("tangent"), tangent)
        builder.Connect(tool.get_output_port(0), c.kinematics_port)
    builder.Connect(tool.get_output_port(0), cable.kinematics_port)
    diagram = builder.Build()
    diagram.set_name("wireline")
    if fused is None:
        fused = tool.compiled and contact.compiled and not contact_per_body
    if fused:
        tool.fuse(contact, cable)
    return WirelineDiagram(diagram, tool, contacts[0] if not contact_per_body else None, cable, axis, scenario,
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
    mode = (SLIDING_POSITIVE if speed >= 0 else SLIDING_NEGATIVE) if run.start == "steady" else STUCK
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
