"""Wireline tool strings and their conveyance accessories, and how they are discretized.

A tool string is a chain of tool *sections* (the logging tools, the bottom
nose tool) hanging from the cable head, with accessories clamped on:
centralizers (stand-offs), a bottom nose, a body coating. This module holds
the descriptions (frozen, validated dataclasses, SI inside) and turns one into
the arrays the Drake systems use (:func:`discretize`):

* rigid **segments** joined by flexible **joints** (rotational springs)
  whose stiffness gives the thesis limberness: 100 ft of 3-3/8 in string sags
  about 1 ft when held at one end (:func:`joint_stiffness_from_limberness`);
  a **knuckle** joint (3 deg free play, then the ordinary joint stiffness)
  to the nose tool;
* **contact bodies**: spheres of the body radius along the tool body, the
  centralizer profiles and the nose, each with its friction pair.

Friction pairs (digest section 1.2): steel on formation 0.40 static / 0.35
kinetic; Teflon 0.08 / 0.05; low-friction coating 0.10 / 0.08. A
self-orienting front wheel rolls: its tangential resistance is a rolling
resistance coefficient (our assumption 0.02; the thesis gives none).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from downhole_dynamics import units
from downhole_dynamics.friction import FrictionLaw
from downhole_dynamics.validation import (ParameterError, check_choice, check_integer, check_nonnegative,
                                          check_positive, check_range, fmt)

__all__ = [
    "FRICTION", "ToolSection", "Centralizer", "Nose", "ToolStringSpec", "ContactBody",
    "DiscreteString", "discretize", "joint_stiffness_from_limberness", "cantilever_sag",
    "thesis_tool_string", "body_profile",
]


# Coulomb static/kinetic pairs (the systems use mu_static and mu_kinetic; no Stribeck decay here)
FRICTION = {
    "steel": FrictionLaw(0.40, 0.35),      # steel on formation, digest 1.2 (refs [16, 17])
    "teflon": FrictionLaw(0.08, 0.05),     # Teflon on formation, Section 3 values
    "coating": FrictionLaw(0.10, 0.08),    # low-friction coating, Section 3.1/3.3
}
ROLLING_RESISTANCE = 0.02               # front wheel: our assumption, the thesis gives no value


def _friction(name: str, material: str) -> FrictionLaw:
    check_choice(name, material, FRICTION)
    return FRICTION[material]


@dataclasses.dataclass(frozen=True)
class ToolSection:
    """One rigid-bodied tool section: length (m), outer diameter (m), mass (kg)."""

    name: str
    length: float
    od: float
    mass: float

    def __post_init__(self):
        check_positive(f"{self.name}.length", self.length, "m")
        check_positive(f"{self.name}.od", self.od, "m")
        check_positive(f"{self.name}.mass", self.mass, "kg")


@dataclasses.dataclass(frozen=True)
class Centralizer:
    """A stand-off clamped on the tool body.

    ``standoff`` lifts the body off the wall (centralizer radius = body radius
    + standoff). ``profile``: ``"fluted"`` (conventional straight blades with
    ``lead_angle`` (rad) tapers at both ends) or ``"elliptical"`` (smooth
    half-ellipse over the length). Blades (``blade_count`` of
    ``blade_width``) matter for the mud-cake contact area (differential
    sticking), not for the wall-contact dynamics here.
    """

    standoff: float
    profile: str = "fluted"
    material: str = "teflon"
    length: float = units.in_to_m(12.0)
    lead_angle: float = math.radians(30.0)   # rad, of the fluted tapers
    mass: float = 0.0
    blade_count: int = 4
    blade_width: float = units.in_to_m(0.75)

    def __post_init__(self):
        check_positive("centralizer.standoff", self.standoff, "m")
        check_choice("centralizer.profile", self.profile, ("fluted", "elliptical"))
        _friction("centralizer.material", self.material)
        check_positive("centralizer.length", self.length, "m")
        check_range("centralizer.lead_angle", self.lead_angle, math.radians(5.0), math.radians(89.0), "rad")
        check_nonnegative("centralizer.mass", self.mass, "kg")
        check_integer("centralizer.blade_count", self.blade_count, 1, 24)
        check_positive("centralizer.blade_width", self.blade_width, "m")
        taper = self.standoff / math.tan(self.lead_angle)
        if self.profile == "fluted" and 2 * taper >= self.length:
            raise ParameterError(f"centralizer.length = {fmt(units.m_to_in(self.length))} in: too short for two "
                                 f"{fmt(math.degrees(self.lead_angle))} deg tapers of a {fmt(units.m_to_in(self.standoff))} in "
                                 f"stand-off (needs > {fmt(units.m_to_in(2 * taper))} in)")

    @property
    def friction(self) -> FrictionLaw:
        return FRICTION[self.material]


@dataclasses.dataclass(frozen=True)
class Nose:
    """The bottom nose: ``hemisphere`` (the steel body end), ``ball`` (Teflon ball of
    ``diameter``) or ``wheel`` (self-orienting front wheel of ``diameter`` that rolls)."""

    kind: str = "hemisphere"
    diameter: float | None = None
    material: str | None = None
    rolling_resistance: float = ROLLING_RESISTANCE

    def __post_init__(self):
        check_choice("nose.kind", self.kind, ("hemisphere", "ball", "wheel"))
        if self.kind != "hemisphere":
            if self.diameter is None:
                raise ParameterError(f"nose.diameter: required for a {self.kind} nose (e.g. diameter_in = 6)")
            check_positive("nose.diameter", self.diameter, "m")
        if self.material is not None:
            _friction("nose.material", self.material)
        check_range("nose.rolling_resistance", self.rolling_resistance, 0.0, 1.0)

    def friction(self, body_friction: FrictionLaw) -> FrictionLaw:
        if self.kind == "wheel":
            return FrictionLaw.coulomb(self.rolling_resistance)
        if self.material is not None:
            return FRICTION[self.material]
        return FRICTION["teflon"] if self.kind == "ball" else body_friction


@dataclasses.dataclass(frozen=True)
class ToolStringSpec:
    """A tool string: sections top to bottom, joints, accessories.

    ``knuckle_above`` is the index of the section whose top joint is the
    knuckle (the thesis: the nose tool, section 1); ``knuckle_free_angle`` is
    its free play (3 deg). Sections are cut into rigid segments no longer than
    ``segment_length`` (20 ft: the limberness calibration keeps the string's
    flexibility at any length, and shorter segments raise the highest bending
    frequency as 1/length^2, which bounds the explicit step). Joint stiffness
    is ``joint_stiffness`` (N m/rad) or, if None, calibrated per joint from
    the limberness (``limberness_sag`` over ``limberness_length`` held at one
    end, with the first section's weight per length and the joint's segments). Centralizers: ``centralizer_count``
    equally spaced over the whole length (first at half a spacing from the
    top) unless ``centralizer_positions`` (m from the top) are given.
    """

    sections: tuple
    knuckle_above: int | None = 1
    knuckle_free_angle: float = math.radians(3.0)
    segment_length: float = units.ft_to_m(20.0)
    joint_stiffness: float | None = None
    limberness_sag: float = units.ft_to_m(1.0)
    limberness_length: float = units.ft_to_m(100.0)
    joint_damping_time: float = 2e-4
    centralizer: Centralizer | None = None
    centralizer_count: int = 0
    centralizer_positions: tuple | None = None
    nose: Nose = Nose()
    coated: bool = False
    # 0.5 ft: converged (bare steel in the rugose hole: min tension within 0.2 % of 0.25 ft; 2.5 ft
    # spheres let ledge lips reach the body between them and read 5 % low). See the scenario TOML.
    body_contact_spacing: float = units.ft_to_m(0.5)

    def __post_init__(self):
        sections = tuple(self.sections)
        if not sections:
            raise ParameterError("tool_string.sections: give at least one section")
        for s in sections:
            if not isinstance(s, ToolSection):
                raise ParameterError(f"tool_string.sections: {s!r} is not a ToolSection")
        object.__setattr__(self, "sections", sections)
        if self.knuckle_above is not None:
            if len(sections) < 2:
                raise ParameterError("tool_string.knuckle_above: a knuckle needs at least two sections")
            check_integer("tool_string.knuckle_above", self.knuckle_above, 1, len(sections) - 1)
        check_range("tool_string.knuckle_free_angle", self.knuckle_free_angle, 0.0, math.radians(30), "rad")
        check_positive("tool_string.segment_length", self.segment_length, "m")
        if self.joint_stiffness is not None:
            check_positive("tool_string.joint_stiffness", self.joint_stiffness, "N m/rad")
        check_positive("tool_string.limberness_sag", self.limberness_sag, "m")
        check_positive("tool_string.limberness_length", self.limberness_length, "m")
        check_nonnegative("tool_string.joint_damping_time", self.joint_damping_time, "s")
        check_integer("tool_string.centralizer_count", self.centralizer_count, 0, 200)
        if self.centralizer_count and self.centralizer is None and self.centralizer_positions is None:
            raise ParameterError("tool_string.centralizer_count > 0 needs a centralizer description")
        if self.centralizer_positions is not None:
            positions = tuple(float(p) for p in self.centralizer_positions)
            for k, p in enumerate(positions):
                check_range(f"tool_string.centralizer_positions[{k}]", p, 0.0, self.length, "m")
            object.__setattr__(self, "centralizer_positions", positions)
            if self.centralizer is None and positions:
                raise ParameterError("tool_string.centralizer_positions given without a centralizer description")
        check_positive("tool_string.body_contact_spacing", self.body_contact_spacing, "m")

    @property
    def length(self) -> float:
        return sum(s.length for s in self.sections)

    @property
    def mass(self) -> float:
        return sum(s.mass for s in self.sections) + self.centralizer_mass_total

    @property
    def body_radius(self) -> float:
        return 0.5 * max(s.od for s in self.sections)

    @property
    def body_friction(self) -> FrictionLaw:
        return FRICTION["coating" if self.coated else "steel"]

    @property
    def centralizer_offsets(self) -> tuple:
        if self.centralizer_positions is not None:
            return self.centralizer_positions
        n = self.centralizer_count
        spacing = self.length / n if n else 0.0
        return tuple((k + 0.5) * spacing for k in range(n))

    @property
    def centralizer_mass_total(self) -> float:
        return (self.centralizer.mass if self.centralizer else 0.0) * len(self.centralizer_offsets)

    @property
    def outer_radius(self) -> float:
        """Largest radius of anything on the string (body, centralizers, nose)."""
        r = self.body_radius
        if self.centralizer is not None and self.centralizer_offsets:
            r = max(r, self.body_radius + self.centralizer.standoff)
        if self.nose.kind != "hemisphere":
            r = max(r, 0.5 * self.nose.diameter)
        return r


def thesis_tool_string(*, centralizer: Centralizer | None = None, centralizer_count: int = 9,
                       nose: Nose = Nose(), coated: bool = False, total_weight_lb: float | None = None,
                       **changes) -> ToolStringSpec:
    """The thesis string (digest 1.2): 110 ft, 2020 lb, 3-3/8 in OD + 3 deg knuckle + 20 ft, 600 lb nose tool.

    ``total_weight_lb`` scales both section masses so the assembly weighs that
    much (the thesis text says "about 2700 lbs" although 2020 + 600 = 2620;
    digest 5.A.1); None keeps the part masses.
    """
    tool_mass, nose_mass = units.LBM * 2020.0, units.LBM * 600.0
    if total_weight_lb is not None:
        check_positive("total_weight_lb", total_weight_lb, "lb")
        scale = total_weight_lb * units.LBM / (tool_mass + nose_mass)
        tool_mass, nose_mass = tool_mass * scale, nose_mass * scale
    od = units.in_to_m(3.375)
    sections = (ToolSection("tool_string", units.ft_to_m(110.0), od, tool_mass),
                ToolSection("nose_tool", units.ft_to_m(20.0), od, nose_mass))
    if centralizer is None:
        centralizer_count = 0
    return ToolStringSpec(sections=sections, centralizer=centralizer, centralizer_count=centralizer_count,
                          nose=nose, coated=coated, **changes)


# --------------------------------------------------------------------------------------
# Limberness
# --------------------------------------------------------------------------------------

def cantilever_sag(joint_stiffness: float, segment_length: float, weight_per_length: float,
                   sample_length: float) -> float:
    """Tip sag (m) of a horizontal jointed string held rigidly by its first segment.

    Rigid segments of ``segment_length``, joints of ``joint_stiffness`` at the
    interior segment ends; the moment at a joint at distance ``a`` from the
    tip is ``w a^2 / 2`` and its rotation lowers the tip by ``rotation * a``
    (small angles).
    """
    n = max(int(round(sample_length / segment_length)), 1)
    arms = sample_length - segment_length * np.arange(1, n)       # joint distances from the tip
    return float(np.sum(0.5 * weight_per_length * arms ** 3) / joint_stiffness)


def joint_stiffness_from_limberness(segment_length: float, weight_per_length: float,
                                    sample_length: float = units.ft_to_m(100.0),
                                    sag: float = units.ft_to_m(1.0)) -> float:
    """Joint stiffness (N m/rad) giving ``sag`` for ``sample_length`` of string held at one end.

    The thesis limberness (digest 1.2): 100 ft of 3-3/8 in string drops about
    1 ft when fixed from one end. ``weight_per_length`` in N/m.
    """
    check_positive("segment_length", segment_length, "m")
    check_positive("weight_per_length", weight_per_length, "N/m")
    check_positive("sample_length", sample_length, "m")
    check_positive("sag", sag, "m")
    if sample_length < 2 * segment_length:
        raise ParameterError(f"limberness_length = {fmt(sample_length)} m: needs at least two segments of "
                             f"{fmt(segment_length)} m to have a joint")
    return cantilever_sag(1.0, segment_length, weight_per_length, sample_length) / sag


# --------------------------------------------------------------------------------------
# Contact bodies and their profiles
# --------------------------------------------------------------------------------------

def body_profile(kind: str, spacing: float, *, radius: float = 0.0, body_radius: float = 0.0,
                 standoff: float = 0.0, length: float = 0.0, lead_angle: float = math.radians(30.0)):
    """Axial offsets (multiples of ``spacing``) and radii of a body of revolution.

    ``sphere`` of ``radius``; ``fluted`` centralizer (flat crest, tapers at
    ``lead_angle``, rad) and ``elliptical`` centralizer (half-ellipse) of
    ``length`` rising ``standoff`` above ``body_radius``.
    """
    if kind == "sphere":
        m = int(math.floor(radius / spacing))
        xi = np.arange(-m, m + 1) * spacing
        return xi, np.sqrt(np.maximum(radius ** 2 - xi ** 2, 0.0))
    half = 0.5 * length
    m = int(math.floor(half / spacing))
    xi = np.arange(-m, m + 1) * spacing
    if kind == "fluted":
        taper = standoff / math.tan(lead_angle)
        rise = np.clip((half - np.abs(xi)) / taper, 0.0, 1.0)
        return xi, body_radius + standoff * rise
    if kind == "elliptical":
        return xi, body_radius + standoff * np.sqrt(np.maximum(1.0 - (xi / half) ** 2, 0.0))
    raise ValueError(f"unknown profile kind {kind!r}")


@dataclasses.dataclass(frozen=True)
class ContactBody:
    """One kind of contact body: its profile and its friction against the wall."""

    name: str
    kind: str                       # sphere | fluted | elliptical
    friction: FrictionLaw
    radius: float                   # largest radius (m)
    length: float                   # axial extent (m), for display
    profile_args: dict
    rolling: bool = False


@dataclasses.dataclass(frozen=True)
class DiscreteString:
    """The arrays of a discretized tool string (SI), consumed by the systems.

    Nodes are numbered from the top (cable head, node 0) down; ``node_x`` is
    each node's distance below the cable head. Lateral DOFs are the node
    offsets from the hole axis towards the high side.
    """

    spec: ToolStringSpec
    node_x: np.ndarray              # (n_nodes,) m below the cable head
    segment_length: np.ndarray      # (n_seg,)
    segment_mass: np.ndarray        # (n_seg,)
    node_mass: np.ndarray           # (n_nodes,) lumped mass for gravity (kg)
    lateral_mass: np.ndarray        # (n_nodes, n_nodes) consistent mass of the rigid segments
    axial_mass: float               # kg
    joint_nodes: np.ndarray         # interior nodes with a joint
    joint_stiffness: np.ndarray     # N m/rad per joint
    joint_damping: np.ndarray       # N m s/rad per joint
    knuckle_joint: int | None       # index into joint arrays, or None
    knuckle_free_angle: float
    contact_x: np.ndarray           # (n_contacts,) m below the cable head
    contact_body: np.ndarray        # (n_contacts,) index into bodies
    contact_label: tuple
    interpolation: np.ndarray       # (n_contacts, n_nodes) lateral offset of a contact from node offsets
    bodies: tuple                   # ContactBody per kind

    @property
    def n_nodes(self) -> int:
        return self.node_x.size

    @property
    def n_contacts(self) -> int:
        return self.contact_x.size

    @property
    def length(self) -> float:
        return float(self.node_x[-1])

    @property
    def mass(self) -> float:
        return float(self.node_mass.sum())

    def segment_slope_matrix(self) -> np.ndarray:
        """D with (D @ y)[i] = (y[i+1] - y[i]) / length[i]: the small-angle segment rotations."""
        n = self.n_nodes
        d = np.zeros((n - 1, n))
        rows = np.arange(n - 1)
        d[rows, rows] = -1.0 / self.segment_length
        d[rows, rows + 1] = 1.0 / self.segment_length
        return d

    def joint_angle_matrix(self) -> np.ndarray:
        """B with (B @ y)[j] = relative rotation at joint j (slope below minus slope above)."""
        d = self.segment_slope_matrix()
        return d[self.joint_nodes] - d[self.joint_nodes - 1]


def discretize(spec: ToolStringSpec, spacing: float) -> DiscreteString:
    """Segments, joints and contact bodies of ``spec``; ``spacing`` is the wall-table grid (m)."""
    node_x, seg_len, seg_mass, section_of_seg = [0.0], [], [], []
    knuckle_node = None
    for k, section in enumerate(spec.sections):
        n_seg = max(int(math.ceil(section.length / spec.segment_length - 1e-9)), 1)
        if spec.knuckle_above is not None and k == spec.knuckle_above:
            knuckle_node = len(node_x) - 1
        for _ in range(n_seg):
            seg_len.append(section.length / n_seg)
            seg_mass.append(section.mass / n_seg)
            section_of_seg.append(k)
            node_x.append(node_x[-1] + section.length / n_seg)
    node_x = np.array(node_x)
    seg_len, seg_mass = np.array(seg_len), np.array(seg_mass)
    n = node_x.size

    # point masses (centralizers) at fractions of their segment
    point_x = np.array(spec.centralizer_offsets, dtype=float)
    point_m = np.full(point_x.size, spec.centralizer.mass if spec.centralizer else 0.0)

    def locate(x):
        i = np.clip(np.searchsorted(node_x, x, side="right") - 1, 0, n - 2)
        return i, (x - node_x[i]) / seg_len[i]

    lateral_mass = np.zeros((n, n))
    node_mass = np.zeros(n)
    for i, (m, ell) in enumerate(zip(seg_mass, seg_len)):
        lateral_mass[i:i + 2, i:i + 2] += m * np.array([[1 / 3, 1 / 6], [1 / 6, 1 / 3]])
        node_mass[i:i + 2] += 0.5 * m
    for x, m in zip(point_x, point_m):
        i, f = locate(x)
        shape = np.array([1 - f, f])
        lateral_mass[i:i + 2, i:i + 2] += m * np.outer(shape, shape)
        node_mass[i:i + 2] += m * shape

    joints = np.arange(1, n - 1)
    if spec.joint_stiffness is not None:
        stiffness = np.full(joints.size, spec.joint_stiffness)
    else:
        # the limberness is a property of the tool string (the first section): its own weight per length
        # sags a sample of segments of the joint's local length by limberness_sag
        first = spec.sections[0]
        weight_per_length = units.G0 * first.mass / first.length
        local = 0.5 * (seg_len[joints - 1] + seg_len[joints])
        stiffness = np.array([joint_stiffness_from_limberness(float(ell), weight_per_length, spec.limberness_length,
                                                              spec.limberness_sag) for ell in local])
    knuckle = None
    if knuckle_node is not None:
        knuckle = int(np.flatnonzero(joints == knuckle_node)[0])
    damping = spec.joint_damping_time * stiffness

    # contact bodies
    r_body = spec.body_radius
    bodies = [ContactBody("body", "sphere", spec.body_friction, r_body, 2 * r_body, {"radius": r_body})]
    contact_x, contact_body, labels = [], [], []
    n_body = max(int(math.ceil(spec.length / spec.body_contact_spacing - 1e-9)), 1)
    for x in np.linspace(0.0, spec.length, n_body + 1):
        contact_x.append(x)
        contact_body.append(0)
        labels.append(f"body@{units.m_to_ft(x):.1f}ft")
    c = spec.centralizer
    if c is not None and spec.centralizer_offsets:
        bodies.append(ContactBody("centralizer", c.profile, c.friction, r_body + c.standoff, c.length,
                                  {"body_radius": r_body, "standoff": c.standoff, "length": c.length,
                                   "lead_angle": c.lead_angle}))
        for k, x in enumerate(spec.centralizer_offsets):
            contact_x.append(x)
            contact_body.append(len(bodies) - 1)
            labels.append(f"centralizer{k + 1}")
    nose = spec.nose
    if nose.kind != "hemisphere":
        r_nose = 0.5 * nose.diameter
        bodies.append(ContactBody(f"nose_{nose.kind}", "sphere", nose.friction(spec.body_friction), r_nose,
                                  2 * r_nose, {"radius": r_nose}, rolling=nose.kind == "wheel"))
        contact_x.append(spec.length)
        contact_body.append(len(bodies) - 1)
        labels.append("nose")
    else:
        labels[n_body] = "nose"            # the body sphere at the end is the hemisphere nose
    contact_x = np.array(contact_x)
    interpolation = np.zeros((contact_x.size, n))
    for k, x in enumerate(contact_x):
        i, f = locate(x)
        interpolation[k, i] += 1 - f
        interpolation[k, i + 1] += f

    axial_mass = float(node_mass.sum())
    return DiscreteString(spec=spec, node_x=node_x, segment_length=seg_len, segment_mass=seg_mass,
                          node_mass=node_mass, lateral_mass=lateral_mass, axial_mass=axial_mass,
                          joint_nodes=joints, joint_stiffness=stiffness, joint_damping=damping,
                          knuckle_joint=knuckle, knuckle_free_angle=spec.knuckle_free_angle,
                          contact_x=contact_x, contact_body=np.array(contact_body, dtype=int),
                          contact_label=tuple(labels), interpolation=interpolation, bodies=tuple(bodies))
