"""Wireline scenario files: what a run needs (:class:`WirelineScenario`, SI inside) and
how it is read from TOML.

Scenario files (TOML, units in keys or values; unknown keys are errors)
have sections ``[wellbore] [tool_string] [centralizer] [nose] [contact]
[cable] [run]``; ``diagrams/scenarios/thesis_wireline.toml`` is the thesis
base case with comments naming its sources. The public entry is
:mod:`downhole_dynamics.diagrams.wireline`.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path

import numpy as np

from downhole_dynamics import units
from downhole_dynamics.resources import scenario_file
from downhole_dynamics.scenario import Table, read_toml
from downhole_dynamics.validation import ParameterError, check_choice, check_positive, check_range
from downhole_dynamics.wellbore import (RugoseHoleSpec, Survey, TabulatedHole, Wellbore, generate_rugose_hole,
                                        read_caliper_csv, read_survey_csv)
from downhole_dynamics.wireline import Centralizer, Nose, ToolSection, ToolStringSpec
from downhole_dynamics.systems.wireline_cable import CableParams, stiffness_from_elongation
from downhole_dynamics.systems.wireline_wall_contact import ContactLaw

__all__ = ["WirelineScenario", "RunSettings", "load_scenario", "parse_scenario", "scenario_path", "merge_overrides"]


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

    def with_changes(self, **changes) -> "WirelineScenario":
        """A copy with fields changed: a scenario field (``cable=...``) or a field of its
        :class:`RunSettings` (``t_final=20.0``), all in SI."""
        run_fields = {f.name for f in dataclasses.fields(RunSettings)}
        run_changes = {k: v for k, v in changes.items() if k in run_fields}
        scenario_changes = {k: v for k, v in changes.items() if k not in run_fields}
        run = dataclasses.replace(scenario_changes.pop("run", self.run), **run_changes)
        return dataclasses.replace(self, run=run, **scenario_changes)


def scenario_path(name: str) -> Path:
    """``name`` as given if it exists, else from diagrams/scenarios (with or without .toml)."""
    path = Path(name)
    if path.exists():
        return path
    candidate = scenario_file(name if name.endswith(".toml") else f"{name}.toml")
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
