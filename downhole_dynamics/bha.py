"""Bottom-hole assembly description: the Python API and its TOML file format.

A :class:`BHA` is a list of tubular sections from the top (node 1) down to
the bit, plus what is attached at nodes: point masses and disks, stabilizers,
springs and dampers to ground (also usable as bearings), an imbalance, the
drill-pipe lump at the top, the bit, the wellbore, mud damping and the static
loads that set the axial-force distribution. Everything is SI inside.

Nodes
-----
The *description mesh* puts ``elements`` equal elements in each section;
its nodes are numbered 1 (top) ... N (bit). Attachments refer to these node
numbers. Analyses refine the mesh (:meth:`BHA.mesh`) by splitting every
description element into equal sub-elements; the description nodes keep
their identity (``Mesh.node_of``).

TOML format (units in the key suffix or in a string value; see
``diagrams/scenarios/thesis_bha.toml`` for a complete file)::

    name = "my BHA"
    [[sections]]
    length_m = 9.1
    od_in = 6.75
    id_in = 2.8125
    youngs_modulus_GPa = 207
    poisson_ratio = 0.3          # or shear_modulus_GPa = 79.6
    density_kg_m3 = 7850
    elements = 4
    [[stabilizers]]
    node = 3
    blade_od_in = 8.375
    [bit]
    od_in = 8.5
    blades = 6
    [wellbore]
    diameter_in = 8.5
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from downhole_dynamics import units
from downhole_dynamics.conventions import DOF_NAMES
from downhole_dynamics.resources import scenario_file
from downhole_dynamics.scenario import Table, read_toml, rename_deprecated
from downhole_dynamics.fem import Mesh, mesh_bha  # Mesh lives with the FE code; re-exported here
from downhole_dynamics.validation import (ParameterError, check_choice, check_integer, check_less,
                                          check_finite, check_nonnegative, check_positive, check_range, fmt)

__all__ = [
    "Section", "PointMass", "Stabilizer", "GroundSpring", "Bearing", "Imbalance", "DrillPipe", "Bit",
    "GaugeWellbore", "MudDamping", "RayleighDamping", "StaticLoads", "BHA", "Mesh",
    "load_bha", "bha_from_dict", "thesis_bha", "SPRING_DOFS", "THESIS_BHA_FILE",
]

THESIS_BHA_FILE = scenario_file("thesis_bha.toml")

# DOF names a ground spring may act on; "lateral" means both y and z (isotropic).
SPRING_DOFS = DOF_NAMES + ("lateral",)


@dataclass(frozen=True)
class Section:
    """A uniform hollow tubular (drill collar, HWDP, motor housing, ...)."""

    length: float                 # m
    od: float                     # m
    id: float                     # m, 0 for solid
    youngs_modulus: float         # Pa
    density: float                # kg/m^3
    elements: int = 1             # elements in the description mesh
    poisson_ratio: float | None = None
    shear_modulus: float | None = None  # Pa; give this or poisson_ratio
    name: str = ""

    def __post_init__(self):
        where = f"section {self.name!r}" if self.name else "section"
        check_positive(f"{where}.length", self.length, "m")
        check_positive(f"{where}.od", self.od, "m")
        check_nonnegative(f"{where}.id", self.id, "m")
        check_less(f"{where}.id", self.id, self.od, "od", "m")
        check_positive(f"{where}.youngs_modulus", self.youngs_modulus, "Pa")
        check_positive(f"{where}.density", self.density, "kg/m^3")
        check_integer(f"{where}.elements", self.elements, low=1, high=100000)
        if (self.poisson_ratio is None) == (self.shear_modulus is None):
            raise ParameterError(f"{where}: give exactly one of poisson_ratio or shear_modulus")
        if self.poisson_ratio is not None:
            check_range(f"{where}.poisson_ratio", self.poisson_ratio, -1.0, 0.5, "",
                        low_inclusive=False, high_inclusive=False)
        else:
            check_positive(f"{where}.shear_modulus", self.shear_modulus, "Pa")

    @property
    def G(self) -> float:
        """Shear modulus, Pa."""
        if self.shear_modulus is not None:
            return self.shear_modulus
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def nu(self) -> float:
        """Poisson's ratio (derived from G when G was given)."""
        if self.poisson_ratio is not None:
            return self.poisson_ratio
        return self.youngs_modulus / (2.0 * self.shear_modulus) - 1.0

    @property
    def area(self) -> float:
        return math.pi / 4.0 * (self.od**2 - self.id**2)

    @property
    def second_moment(self) -> float:
        """Area moment of inertia about a diameter, m^4."""
        return math.pi / 64.0 * (self.od**4 - self.id**4)

    @property
    def polar_moment(self) -> float:
        """Polar area moment (= torsion constant of a circular tube), m^4."""
        return 2.0 * self.second_moment

    @property
    def mass(self) -> float:
        return self.density * self.area * self.length


@dataclass(frozen=True)
class PointMass:
    """A rigid disk or lump at a node: mass, polar and transverse (diametral) inertia."""

    node: int
    mass: float = 0.0                # kg
    polar_inertia: float = 0.0       # kg m^2, about the string axis
    transverse_inertia: float = 0.0  # kg m^2, about a diameter
    name: str = ""

    def __post_init__(self):
        check_integer("point_mass.node", self.node, low=1)
        check_nonnegative("point_mass.mass", self.mass, "kg")
        check_nonnegative("point_mass.polar_inertia", self.polar_inertia, "kg m^2")
        check_nonnegative("point_mass.transverse_inertia", self.transverse_inertia, "kg m^2")


@dataclass(frozen=True)
class Stabilizer:
    """Rigid, massless (unless ``mass`` is given) stabilizer at a node."""

    node: int
    blade_od: float  # m
    mass: float = 0.0
    name: str = ""

    def __post_init__(self):
        check_integer("stabilizer.node", self.node, low=1)
        check_positive("stabilizer.blade_od", self.blade_od, "m")
        check_nonnegative("stabilizer.mass", self.mass, "kg")


@dataclass(frozen=True)
class GroundSpring:
    """Spring and damper from a node DOF to ground (a bearing if both lateral)."""

    node: int
    dof: str                 # one of SPRING_DOFS
    stiffness: float = 0.0   # N/m or N m/rad
    damping: float = 0.0     # N s/m or N m s/rad
    name: str = ""

    def __post_init__(self):
        check_integer("spring.node", self.node, low=1)
        check_choice("spring.dof", self.dof, SPRING_DOFS)
        rotational = self.dof in ("spin", "tilt_y", "tilt_z")
        check_nonnegative("spring.stiffness", self.stiffness, "N m/rad" if rotational else "N/m")
        check_nonnegative("spring.damping", self.damping, "N m s/rad" if rotational else "N s/m")


@dataclass(frozen=True)
class Bearing:
    """A bearing or support to ground at a node: lateral stiffness and damping.

    Rotordynamics convention: the bearing's x and y are the two lateral
    directions, the model's y and z (the rotor axis is our x). Cross terms
    (kxy, kyx, cxy, cyx) model fluid-film bearings; kxy != kyx makes the
    stiffness non-symmetric (destabilising circulatory forces).
    """

    node: int
    kxx: float = 0.0   # N/m
    kyy: float = 0.0   # N/m
    cxx: float = 0.0   # N s/m
    cyy: float = 0.0   # N s/m
    kxy: float = 0.0
    kyx: float = 0.0
    cxy: float = 0.0
    cyx: float = 0.0
    name: str = ""

    def __post_init__(self):
        check_integer("supports.node", self.node, low=1)
        for key in ("kxx", "kyy"):
            check_nonnegative(f"supports.{key}", getattr(self, key), "N/m")
        for key in ("cxx", "cyy"):
            check_nonnegative(f"supports.{key}", getattr(self, key), "N s/m")
        for key in ("kxy", "kyx", "cxy", "cyx"):
            check_finite(f"supports.{key}", getattr(self, key), "N/m" if key[0] == "k" else "N s/m")

    @property
    def stiffness_matrix(self) -> np.ndarray:
        """[[kxx, kxy], [kyx, kyy]] on the model's (y, z), N/m."""
        return np.array([[self.kxx, self.kxy], [self.kyx, self.kyy]])

    @property
    def damping_matrix(self) -> np.ndarray:
        return np.array([[self.cxx, self.cxy], [self.cyx, self.cyy]])


@dataclass(frozen=True)
class Imbalance:
    """Mass imbalance at a node: unbalance m*e (kg m) at angle ``phase`` from +y at phi = 0."""

    node: int
    unbalance: float   # kg m
    phase: float = 0.0  # rad

    def __post_init__(self):
        check_integer("imbalance.node", self.node, low=1)
        check_nonnegative("imbalance.unbalance", self.unbalance, "kg m")
        check_range("imbalance.phase", self.phase, -2 * math.pi, 2 * math.pi, "rad")


@dataclass(frozen=True)
class DrillPipe:
    """The drill pipe above the BHA, lumped at the top node (FEM_Drillstring.m).

    ``torsional_stiffness`` connects the top node's spin to the rotary table;
    ``torsional_damping`` and ``axial_damping`` act to ground (mud on the pipe),
    ``axial_stiffness`` is the axial restraint of the top node to ground.
    """

    mass: float = 0.0                 # kg, on the top node's axial DOF
    polar_inertia: float = 0.0        # kg m^2, on the top node's spin DOF
    torsional_stiffness: float = 0.0  # N m/rad, to the rotary table
    torsional_damping: float = 0.0    # N m s/rad, to ground
    axial_damping: float = 0.0        # N s/m, to ground
    axial_stiffness: float = 0.0      # N/m, to ground

    def __post_init__(self):
        check_nonnegative("drill_pipe.mass", self.mass, "kg")
        check_nonnegative("drill_pipe.polar_inertia", self.polar_inertia, "kg m^2")
        check_nonnegative("drill_pipe.torsional_stiffness", self.torsional_stiffness, "N m/rad")
        check_nonnegative("drill_pipe.torsional_damping", self.torsional_damping, "N m s/rad")
        check_nonnegative("drill_pipe.axial_damping", self.axial_damping, "N s/m")
        check_nonnegative("drill_pipe.axial_stiffness", self.axial_stiffness, "N/m")


@dataclass(frozen=True)
class Bit:
    od: float        # m
    blades: int = 1  # PDC blade count (sets the blade-pass excitation order)

    def __post_init__(self):
        check_positive("bit.od", self.od, "m")
        check_integer("bit.blades", self.blades, low=1, high=64)


@dataclass(frozen=True)
class GaugeWellbore:
    diameter: float             # m
    wall_stiffness: float = 2e8  # N/m, radial contact stiffness (Tables 5/6: K_f)

    def __post_init__(self):
        check_positive("wellbore.diameter", self.diameter, "m")
        check_positive("wellbore.wall_stiffness", self.wall_stiffness, "N/m")


@dataclass(frozen=True)
class MudDamping:
    """Viscous mud damping per unit length of string.

    ``distribution = "distributed"`` integrates it over the elements (consistent
    with the mass option); ``"thesis_per_node"`` gives every description node
    the same share, total/(nodes), as FEM_Drillstring.m does (Cr = 10 N s/m and
    Ctf = 2000 N m s/rad at each of its 7 nodes).
    """

    lateral: float = 0.0    # N s/m per m of string
    torsional: float = 0.0  # N m s/rad per m
    axial: float = 0.0      # N s/m per m
    distribution: str = "distributed"

    def __post_init__(self):
        check_nonnegative("mud_damping.lateral", self.lateral, "N s/m^2")
        check_nonnegative("mud_damping.torsional", self.torsional, "N m s/(rad m)")
        check_nonnegative("mud_damping.axial", self.axial, "N s/m^2")
        check_choice("mud_damping.distribution", self.distribution, ("distributed", "thesis_per_node"))


@dataclass(frozen=True)
class RayleighDamping:
    """Structural damping C = mass_coefficient * M + stiffness_coefficient * K."""

    mass_coefficient: float = 0.0       # 1/s
    stiffness_coefficient: float = 0.0  # s

    def __post_init__(self):
        check_nonnegative("rayleigh.mass_coefficient", self.mass_coefficient, "1/s")
        check_nonnegative("rayleigh.stiffness_coefficient", self.stiffness_coefficient, "s")

    @staticmethod
    def from_damping_ratios(zeta1: float, f1_hz: float, zeta2: float, f2_hz: float) -> "RayleighDamping":
        """Coefficients giving damping ratio zeta1 at f1 and zeta2 at f2."""
        w1, w2 = 2 * math.pi * check_positive("f1", f1_hz, "Hz"), 2 * math.pi * check_positive("f2", f2_hz, "Hz")
        if math.isclose(w1, w2):
            raise ParameterError("rayleigh: f1 and f2 must differ")
        # zeta(w) = a / (2 w) + b w / 2
        a, b = np.linalg.solve([[1 / (2 * w1), w1 / 2], [1 / (2 * w2), w2 / 2]], [zeta1, zeta2])
        return RayleighDamping(float(a), float(b))


@dataclass(frozen=True)
class StaticLoads:
    """Loads that set the static axial-force distribution used by K_G.

    The axial force at depth s below the BHA top is (tension positive)
    ``T(s) = w_b * cos(inclination) * (L - s) - wob + axial_force`` with the buoyed weight
    per length ``w_b = rho_steel * A * g * (1 - rho_mud / rho_steel)``, so the
    bit end is in compression by the WOB and the neutral point sits where the
    buoyed weight below it equals the WOB.
    """

    wob: float = 0.0                # N, weight on bit (compression at the bit)
    gravity: float = 0.0            # m/s^2; 0 disables weight (the thesis code has none)
    mud_density: float = 0.0        # kg/m^3, buoyancy
    inclination: float = 0.0        # rad from vertical
    hook_load_at_top: bool = True   # the top is hung from the drill pipe (tension there)
    axial_force: float = 0.0        # N, uniform axial force added everywhere (tension positive)

    def __post_init__(self):
        check_nonnegative("loads.wob", self.wob, "N")
        check_finite("loads.axial_force", self.axial_force, "N")
        check_nonnegative("loads.gravity", self.gravity, "m/s^2")
        check_nonnegative("loads.mud_density", self.mud_density, "kg/m^3")
        check_range("loads.inclination", self.inclination, 0.0, math.pi, "rad")


@dataclass(frozen=True)
class BHA:
    """Sections from the top down plus attachments; ``bit`` and ``wellbore``
    may be None for a machine rotor (then carried by ``supports``, bearings)."""

    sections: tuple[Section, ...]
    bit: Bit | None = None
    wellbore: GaugeWellbore | None = None
    stabilizers: tuple[Stabilizer, ...] = ()
    point_masses: tuple[PointMass, ...] = ()
    springs: tuple[GroundSpring, ...] = ()
    imbalances: tuple[Imbalance, ...] = ()
    drill_pipe: DrillPipe = field(default_factory=DrillPipe)
    mud_damping: MudDamping = field(default_factory=MudDamping)
    rayleigh: RayleighDamping = field(default_factory=RayleighDamping)
    loads: StaticLoads = field(default_factory=StaticLoads)
    name: str = "BHA"
    supports: tuple[Bearing, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "sections", tuple(self.sections))
        for attr in ("stabilizers", "point_masses", "springs", "imbalances", "supports"):
            object.__setattr__(self, attr, tuple(getattr(self, attr)))
        if not self.sections:
            raise ParameterError("sections: give at least one section")
        n = self.n_nodes
        for kind, items in (("stabilizers", self.stabilizers), ("point_masses", self.point_masses),
                            ("springs", self.springs), ("imbalances", self.imbalances),
                            ("supports", self.supports)):
            for i, item in enumerate(items):
                if not 1 <= item.node <= n:
                    raise ParameterError(f"{kind}[{i}].node = {item.node}: valid range is 1..{n} "
                                         f"(the description mesh has {n} nodes, 1 = top)")
        if self.wellbore is None:
            if self.stabilizers:
                raise ParameterError("stabilizers: need a [wellbore] (their blades are sized against it)")
            return
        hole = self.wellbore.diameter
        if self.bit is not None:
            check_less("bit.od", self.bit.od, hole, "wellbore.diameter", "m", strict=False)
        for i, stab in enumerate(self.stabilizers):
            check_less(f"stabilizers[{i}].blade_od", stab.blade_od, hole, "wellbore.diameter", "m")
            body = self.section_at_node(stab.node).od
            if stab.blade_od < body:
                raise ParameterError(f"stabilizers[{i}].blade_od = {fmt(stab.blade_od)} m: must be >= the "
                                     f"body OD {fmt(body)} m at node {stab.node}")
        for i, section in enumerate(self.sections):
            check_less(f"sections[{i}].od", section.od, hole, "wellbore.diameter", "m")

    # --- geometry -------------------------------------------------------
    @property
    def n_nodes(self) -> int:
        """Nodes of the description mesh."""
        return 1 + sum(s.elements for s in self.sections)

    @property
    def length(self) -> float:
        return float(sum(s.length for s in self.sections))

    @property
    def mass(self) -> float:
        """Steel mass of the sections plus point masses and stabilizers (not the drill pipe)."""
        return float(sum(s.mass for s in self.sections) + sum(p.mass for p in self.point_masses)
                     + sum(s.mass for s in self.stabilizers))

    def description_node_x(self) -> np.ndarray:
        """Depth below the BHA top of every description node, m."""
        x = [0.0]
        for s in self.sections:
            x.extend(x[-1] + s.length * np.arange(1, s.elements + 1) / s.elements)
        return np.array(x)

    def section_at_node(self, node: int) -> Section:
        """The section just above ``node`` (the first section for node 1)."""
        count = 1
        for s in self.sections:
            count += s.elements
            if node <= count:
                return s
        return self.sections[-1]

    @property
    def bit_node(self) -> int:
        return self.n_nodes

    def contact_radius(self, node: int) -> tuple[float, float]:
        """(contact radius R, radial clearance c) at a description node, m.

        A stabilizer's blades, else the bit at the bit node, else the body OD.
        """
        if self.wellbore is None:
            raise ParameterError("contact_radius: the BHA has no [wellbore]")
        hole_radius = self.wellbore.diameter / 2
        for stab in self.stabilizers:
            if stab.node == node:
                return stab.blade_od / 2, hole_radius - stab.blade_od / 2
        if node == self.bit_node and self.bit is not None:
            return self.bit.od / 2, hole_radius - self.bit.od / 2
        radius = self.section_at_node(node).od / 2
        return radius, hole_radius - radius

    def mesh(self, max_element_length: float | None = None, refine: int = 1) -> Mesh:
        """Split every description element into equal sub-elements.

        ``refine`` sub-elements each, or as many as needed for none to exceed
        ``max_element_length`` (m), whichever gives more.
        """
        return mesh_bha(self, max_element_length=max_element_length, refine=refine)

    def with_changes(self, **changes) -> "BHA":
        """A copy with ``changes`` (field = value, SI) replaced and validated again."""
        return dataclasses.replace(self, **changes)


# --------------------------------------------------------------------------
# TOML loading


def _take_node(table: dict, where: str) -> int:
    if "node" not in table:
        raise ParameterError(f"{where}.node: missing (1-based node number, 1 = top)")
    return check_integer(f"{where}.node", table.pop("node"), low=1)


def _refuse_unknown(table: dict, where: str, accepted):
    if table:
        keys = ", ".join(sorted(table))
        accepted = accepted if isinstance(accepted, str) else ", ".join(accepted)
        raise ParameterError(f"{where}: unknown key(s) {keys}; accepted: {accepted}")


def _quantities(table: dict, where: str, **spec) -> dict:
    """Read quantities in SI from ``table``: ``name=dimension`` (required) or
    ``name=(dimension, default)`` (optional). Keys read are removed."""
    reader = Table(table, where, consume=True)
    return {name: reader.quantity(name, *kind) if isinstance(kind, tuple) else reader.quantity(name, kind)
            for name, kind in spec.items()}


def _table(value, where: str) -> dict:
    """A copy of a TOML table (``loads = 5`` is refused, naming the key)."""
    return Table(value, where).data


def _number(table: dict, key: str, where: str, default: float) -> float:
    """A plain number (strings such as "abc" and booleans are refused)."""
    return Table(table, where, consume=True).number(key, default)


def _table_list(data: dict, key: str, read) -> list:
    """Read every ``[[key]]`` table with ``read(table, where)``, refusing leftover keys."""
    items = []
    for reader in Table(data, "", consume=True).tables(key):
        table, where = reader.data, reader.where
        item, accepted = read(table, where)
        _refuse_unknown(table, where, accepted)
        items.append(item)
    return items


def _section(table: dict, where: str):
    name = str(table.pop("name", ""))
    values = _quantities(table, where, length="length", od="length", id="length", youngs_modulus="pressure",
                         density="density", poisson_ratio=("dimensionless", None),
                         shear_modulus=("pressure", None))
    values["elements"] = check_integer(f"{where}.elements", table.pop("elements", 1), low=1)
    return Section(name=name, **values), ("name", "length", "od", "id", "youngs_modulus", "poisson_ratio | "
                                          "shear_modulus", "density", "elements")


def _stabilizer(table, where):
    node = _take_node(table, where)
    values = _quantities(table, where, blade_od="length", mass=("mass", 0.0))
    return Stabilizer(node=node, name=str(table.pop("name", "")), **values), ("node", "blade_od", "mass", "name")


def _point_mass(table, where):
    node = _take_node(table, where)
    values = _quantities(table, where, mass=("mass", 0.0), polar_inertia=("moment_of_inertia", 0.0),
                         transverse_inertia=("moment_of_inertia", 0.0))
    return (PointMass(node=node, name=str(table.pop("name", "")), **values),
            ("node", "mass", "polar_inertia", "transverse_inertia", "name"))


def _spring(table, where):
    node = _take_node(table, where)
    dof = table.pop("dof", None)
    if dof is None:
        raise ParameterError(f"{where}.dof: missing; one of {', '.join(SPRING_DOFS)}")
    check_choice(f"{where}.dof", dof, SPRING_DOFS)
    rotational = dof in ("spin", "tilt_y", "tilt_z")
    values = _quantities(table, where, stiffness=("torsional_stiffness" if rotational else "stiffness", 0.0),
                         damping=("torsional_damping" if rotational else "damping", 0.0))
    return (GroundSpring(node=node, dof=dof, name=str(table.pop("name", "")), **values),
            ("node", "dof", "stiffness", "damping", "name"))


def _imbalance(table, where):
    node = _take_node(table, where)
    if "unbalance_kg_m" in table:
        unbalance = check_nonnegative(f"{where}.unbalance_kg_m", table.pop("unbalance_kg_m"), "kg m")
    else:
        values = _quantities(table, where, mass="mass", eccentricity="length")
        unbalance = values["mass"] * values["eccentricity"]
    phase = units.to_si(table, "phase", "angle", where=where, required=False, default=0.0)
    return Imbalance(node=node, unbalance=unbalance, phase=phase), "node, unbalance_kg_m | (mass, eccentricity), phase"


def _bearing(table, where):
    node = _take_node(table, where)
    values = _quantities(table, where, **{k: ("stiffness", 0.0) for k in ("kxx", "kyy", "kxy", "kyx")},
                         **{c: ("damping", 0.0) for c in ("cxx", "cyy", "cxy", "cyx")})
    return (Bearing(node=node, name=str(table.pop("name", "")), **values),
            ("node", "kxx", "kyy", "kxy", "kyx", "cxx", "cyy", "cxy", "cyx", "name"))


def _single_table(data: dict, key: str, spec: dict, build, extra=()):
    """Read the ``[key]`` table's quantities per ``spec`` (plus plain keys ``extra``) into ``build``."""
    table = data.pop(key, None)
    if table is None:
        return None
    table = _table(table, key)
    values = _quantities(table, key, **spec)
    for name, default in extra:
        values[name] = table.pop(name, default)
    _refuse_unknown(table, key, list(spec) + [name for name, _ in extra])
    return build(**values)


def bha_from_dict(data: dict, source: str = "BHA") -> BHA:
    """Build a :class:`BHA` from a parsed TOML document (units converted to SI)."""
    data = rename_deprecated(dict(data), "borehole", "wellbore", source)
    name = str(data.pop("name", source))
    sections = _table_list(data, "sections", _section)
    if not sections:
        raise ParameterError(f"{source}: sections: give at least one [[sections]] table")
    stabilizers = _table_list(data, "stabilizers", _stabilizer)
    point_masses = _table_list(data, "point_masses", _point_mass)
    springs = _table_list(data, "springs", _spring)
    imbalances = _table_list(data, "imbalances", _imbalance)

    bearings = _table_list(data, "supports", _bearing)
    # bit and wellbore are optional: a machine rotor is carried by its [[supports]]
    bit = _single_table(data, "bit", {"od": "length"}, Bit, extra=(("blades", 1),))
    wellbore = _single_table(data, "wellbore", {"diameter": "length", "wall_stiffness": ("stiffness", 2e8)}, GaugeWellbore)
    drill_pipe = _single_table(data, "drill_pipe", {
        "mass": ("mass", 0.0), "polar_inertia": ("moment_of_inertia", 0.0),
        "torsional_stiffness": ("torsional_stiffness", 0.0), "torsional_damping": ("torsional_damping", 0.0),
        "axial_damping": ("damping", 0.0), "axial_stiffness": ("stiffness", 0.0)}, DrillPipe) or DrillPipe()
    mud = _single_table(data, "mud_damping", {
        "lateral": ("damping_per_length", 0.0), "torsional": ("torsional_damping_per_length", 0.0),
        "axial": ("damping_per_length", 0.0)}, MudDamping, extra=(("distribution", "distributed"),)) or MudDamping()

    rayleigh = RayleighDamping()
    t = data.pop("rayleigh", None)
    if t is not None:
        t = _table(t, "rayleigh")
        a = _number(t, "mass_coefficient_1_s", "rayleigh", 0.0)
        b = _number(t, "stiffness_coefficient_s", "rayleigh", 0.0)
        _refuse_unknown(t, "rayleigh", "mass_coefficient_1_s, stiffness_coefficient_s")
        rayleigh = RayleighDamping(a, b)

    loads = StaticLoads()
    t = data.pop("loads", None)
    if t is not None:
        t = _table(t, "loads")
        gravity = t.pop("gravity", False)
        if not isinstance(gravity, bool):
            raise ParameterError(f"loads.gravity = {gravity!r}: must be true or false")
        values = _quantities(t, "loads", wob=("force", 0.0), mud_density=("density", 0.0),
                             inclination=("angle", 0.0), axial_force=("force", 0.0))
        _refuse_unknown(t, "loads", "wob, gravity, mud_density, inclination, axial_force")
        loads = StaticLoads(gravity=units.G0 if gravity else 0.0, **values)

    _refuse_unknown(data, source, "name, sections, stabilizers, point_masses, springs, supports, imbalances, "
                                  "bit, wellbore, drill_pipe, mud_damping, rayleigh, loads")
    return BHA(sections=tuple(sections), bit=bit, wellbore=wellbore, stabilizers=tuple(stabilizers),
               point_masses=tuple(point_masses), springs=tuple(springs), imbalances=tuple(imbalances),
               drill_pipe=drill_pipe, mud_damping=mud, rayleigh=rayleigh, loads=loads, name=name,
               supports=tuple(bearings))


def load_bha(path: str | Path) -> BHA:
    """Read a BHA TOML file; errors name the file, key, value and valid range."""
    path = Path(path)
    data = read_toml(path)
    try:
        return bha_from_dict(data, source=path.stem)
    except (ParameterError, units.UnitError) as error:
        raise ParameterError(f"{path.name}: {error}") from None


def thesis_bha() -> BHA:
    """The thesis BHA (Table 4 with FEM_BHA.m), the default everywhere."""
    return load_bha(THESIS_BHA_FILE)
