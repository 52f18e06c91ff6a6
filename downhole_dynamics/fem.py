"""3-D Timoshenko beam finite elements for a BHA, and their assembly.

Element
-------
Two nodes, six DOFs each, in the order of :mod:`downhole_dynamics.conventions`
(u_x, u_y, u_z, theta_x, theta_y, theta_z), so an element vector is
``[node a DOFs, node b DOFs]`` (12). Bending uses the interdependent
interpolation of the Timoshenko beam (Friedman & Kosmatka 1993; Nelson 1980):
the cubic displacement and quadratic rotation fields that solve the static
shear-deformable beam exactly, with

    Phi = 12 E I / (kappa G A L^2)

the shear parameter. Stiffness, consistent mass (translational + rotary
inertia), the gyroscopic matrix and the geometric stiffness are integrated
from these fields by 4-point Gauss quadrature (exact for all the polynomial
degrees involved, including a linearly varying axial force). For Phi = 0 they
reduce to the Euler-Bernoulli matrices. The interpolation makes the shear
strain constant in each element: frequencies converge like h^4 where bending
dominates (slender elements, every BHA mesh) and like h^2 where shear does
(elements shorter than a few diameters), as the tests show; the stiffness equals the closed form
of FEM_BHA.m (12 E I / (L^3 (1 + Phi)), ...), which the tests check.

Shear coefficient: Cowper's for a hollow circular section,

    kappa = 6 (1 + nu)(1 + m^2)^2 / ((7 + 6 nu)(1 + m^2)^2 + (20 + 12 nu) m^2),  m = ID/OD

which reduces to the solid-section 6(1 + nu)/(7 + 6 nu) that FEM_BHA.m uses
for every section (``shear_coefficient="thesis_solid"`` reproduces it).

Equations of motion (physical DOFs u, spin speed Omega_e of each element)::

    M u'' + (C + sum_e Omega_e G_e) u' + (K + K_G) u = f

G_e is skew (gyroscopic forces do no work); K_G comes from the static
axial-force distribution (tension positive stiffens, compression softens).

Gyroscopic sign: a disk spinning at Omega about +x obeys
``It th_y'' + Ip Omega th_z' = M_y`` and ``It th_z'' - Ip Omega th_y' = M_z``,
so G[th_y, th_z] = +Ip and G[th_z, th_y] = -Ip (as FEM_BHA.m's ``Gyro``).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from downhole_dynamics.conventions import AXIAL, DOFS_PER_NODE, LAT_Y, LAT_Z, SPIN, TILT_Y, TILT_Z
from downhole_dynamics.validation import ParameterError, check_choice, check_integer, check_positive

if TYPE_CHECKING:  # bha.py imports Mesh from here
    from downhole_dynamics.bha import BHA

__all__ = [
    "cowper_shear_coefficient", "element_matrices", "ElementMatrices", "StructuralModel",
    "assemble", "axial_force_at_nodes", "SUPPORT_OPTIONS", "Mesh", "mesh_bha", "check_mesh_size",
    "check_dense_memory", "dense_assembly_bytes", "available_memory_bytes",
]

# Gauss-Legendre points on [0, 1]
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(4)
_GAUSS_XI = 0.5 * (_GAUSS_X + 1.0)
_GAUSS_WI = 0.5 * _GAUSS_W

# local DOFs of the two bending planes and of axial/torsion in a 12-vector
_XY = np.array([1, 5, 7, 11])      # v1, theta_z1, v2, theta_z2
_XZ = np.array([2, 4, 8, 10])      # w1, theta_y1, w2, theta_y2
_XZ_SIGN = np.array([1.0, -1.0, 1.0, -1.0])  # beta = -theta_y plays theta_z's role in x-z
_AX = np.array([0, 6])
_TOR = np.array([3, 9])

SUPPORT_OPTIONS = ("pinned", "wall_springs", "free")


def cowper_shear_coefficient(nu, od, id_, *, thesis_solid: bool = False):
    """Timoshenko shear coefficient of a circular tube (Cowper 1966)."""
    if thesis_solid:
        return 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu)
    m2 = (np.asarray(id_) / np.asarray(od)) ** 2
    return 6.0 * (1 + nu) * (1 + m2) ** 2 / ((7 + 6 * nu) * (1 + m2) ** 2 + (20 + 12 * nu) * m2)


def _bending_shape_functions(phi, length):
    """Displacement N_v, rotation N_t and their x-derivatives at the Gauss points.

    Returns arrays of shape (n_el, n_gauss, 4) for a plane's DOFs (v1, t1, v2, t2).
    """
    xi = _GAUSS_XI[None, :]
    p = phi[:, None]
    L = length[:, None]
    d = 1.0 / (1.0 + p)
    Nv = np.stack([
        d * (1 - 3 * xi**2 + 2 * xi**3 + p * (1 - xi)),
        d * L * (xi - 2 * xi**2 + xi**3 + p * (xi - xi**2) / 2),
        d * (3 * xi**2 - 2 * xi**3 + p * xi),
        d * L * (-xi**2 + xi**3 + p * (-xi + xi**2) / 2),
    ], axis=-1)
    dNv = np.stack([
        d * (-6 * xi + 6 * xi**2 - p) / L,
        d * (1 - 4 * xi + 3 * xi**2 + p * (1 - 2 * xi) / 2),
        d * (6 * xi - 6 * xi**2 + p) / L,
        d * (-2 * xi + 3 * xi**2 + p * (-1 + 2 * xi) / 2),
    ], axis=-1)
    Nt = np.stack([
        d * 6 * (-xi + xi**2) / L,
        d * (1 - 4 * xi + 3 * xi**2 + p * (1 - xi)),
        d * 6 * (xi - xi**2) / L,
        d * (-2 * xi + 3 * xi**2 + p * xi),
    ], axis=-1)
    dNt = np.stack([
        d * 6 * (-1 + 2 * xi) / L**2,
        d * (-4 + 6 * xi - p) / L,
        d * 6 * (1 - 2 * xi) / L**2,
        d * (-2 + 6 * xi + p) / L,
    ], axis=-1)
    return Nv, dNv, Nt, dNt


@dataclass(frozen=True)
class ElementMatrices:
    """Per-element 12x12 matrices, shape (n_el, 12, 12).

    ``geometric_unit`` is K_G for the given axial forces; ``gyroscopic`` is G_e
    per unit spin speed (rad/s); ``lateral_shape`` is int N_v^T N_v dx per
    plane (used for distributed lateral damping), ``line_shape`` is the linear
    shape-function integral (axial, torsional damping).
    """

    stiffness: np.ndarray
    mass: np.ndarray
    gyroscopic: np.ndarray
    geometric: np.ndarray
    lateral_shape: np.ndarray
    line_shape: np.ndarray


def element_matrices(length, E, G, area, second_moment, density, kappa,
                     axial_force_start=None, axial_force_end=None) -> ElementMatrices:
    """Timoshenko element matrices for arrays of element properties (SI)."""
    L = np.asarray(length, float)
    n_el = L.size
    E, G, A, I, rho, kappa = (np.broadcast_to(np.asarray(v, float), (n_el,)) for v in
                              (E, G, area, second_moment, density, kappa))
    Ip = 2.0 * I
    P0 = np.zeros(n_el) if axial_force_start is None else np.asarray(axial_force_start, float)
    P1 = P0 if axial_force_end is None else np.asarray(axial_force_end, float)
    phi = 12.0 * E * I / (kappa * G * A * L**2)
    Nv, dNv, Nt, dNt = _bending_shape_functions(phi, L)
    w = (_GAUSS_WI[None, :] * L[:, None])  # quadrature weights in x, (n_el, n_gauss)

    def integrate(a, b, coeff):
        # sum_g w_g coeff_g a_g^T b_g  ->  (n_el, 4, 4)
        return np.einsum("eg,egi,egj->eij", w * coeff, a, b)

    ones = np.ones_like(w)
    shear = dNv - Nt
    k_plane = integrate(dNt, dNt, (E * I)[:, None] * ones) + integrate(shear, shear, (kappa * G * A)[:, None] * ones)
    m_plane = integrate(Nv, Nv, (rho * A)[:, None] * ones) + integrate(Nt, Nt, (rho * I)[:, None] * ones)
    axial_force = P0[:, None] + (P1 - P0)[:, None] * _GAUSS_XI[None, :]
    kg_plane = integrate(dNv, dNv, axial_force)
    nn_plane = integrate(Nv, Nv, ones)
    tt_plane = integrate(Nt, Nt, (rho * Ip)[:, None] * ones)

    def embed_planes(plane):
        out = np.zeros((n_el, 12, 12))
        out[:, _XY[:, None], _XY[None, :]] = plane
        signed = plane * _XZ_SIGN[None, :, None] * _XZ_SIGN[None, None, :]
        out[:, _XZ[:, None], _XZ[None, :]] = signed
        return out

    line_k = np.array([[1.0, -1.0], [-1.0, 1.0]])
    line_m = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6.0

    K = embed_planes(k_plane)
    K[:, _AX[:, None], _AX[None, :]] = (E * A / L)[:, None, None] * line_k
    K[:, _TOR[:, None], _TOR[None, :]] = (G * Ip / L)[:, None, None] * line_k
    M = embed_planes(m_plane)
    M[:, _AX[:, None], _AX[None, :]] = (rho * A * L)[:, None, None] * line_m
    M[:, _TOR[:, None], _TOR[None, :]] = (rho * Ip * L)[:, None, None] * line_m
    KG = embed_planes(kg_plane)
    lateral_shape = embed_planes(nn_plane)
    line_shape = np.zeros((n_el, 12, 12))
    for dofs in (_AX, _TOR):
        line_shape[:, dofs[:, None], dofs[None, :]] = L[:, None, None] * line_m

    # Gyroscopic: theta_z = Nt . a_xy ; theta_y = -Nt . (sign * a_xz)
    # G = int rho Ip (N_thy^T N_thz - N_thz^T N_thy) dx; with R = int rho Ip Nt^T Nt dx
    # the (theta_y-plane, theta_z-plane) block is -diag(sign) R.
    Gy = np.zeros((n_el, 12, 12))
    block = -(_XZ_SIGN[None, :, None] * tt_plane)
    Gy[:, _XZ[:, None], _XY[None, :]] = block
    Gy[:, _XY[:, None], _XZ[None, :]] = -np.transpose(block, (0, 2, 1))
    return ElementMatrices(stiffness=K, mass=M, gyroscopic=Gy, geometric=KG,
                           lateral_shape=lateral_shape, line_shape=line_shape)


def _lumped_element_mass(length, area, density, od, id_):
    """FEM_BHA.m's lumped mass: M/2, Ip/2, It/2 of each element to each node."""
    L = np.asarray(length)
    mass = density * area * L
    ip = mass / 8.0 * (od**2 + id_**2)
    it = mass / 12.0 * (0.75 * (od**2 + id_**2) + L**2)
    n_el = L.size
    out = np.zeros((n_el, 12, 12))
    for node in (0, 6):
        for k in (AXIAL, LAT_Y, LAT_Z):
            out[:, node + k, node + k] = mass / 2
        out[:, node + SPIN, node + SPIN] = ip / 2
        out[:, node + TILT_Y, node + TILT_Y] = it / 2
        out[:, node + TILT_Z, node + TILT_Z] = it / 2
    return out, ip


# --------------------------------------------------------------------------
# mesh


@dataclass(frozen=True)
class Mesh:
    """A refined FE mesh of a BHA.

    ``node_x`` are node depths below the BHA top (m), ``element_section`` the
    section index of each element, ``description_node`` maps description node
    number (1-based, index 0 unused) to mesh node number (1-based).
    """

    node_x: np.ndarray
    element_section: np.ndarray
    description_node: np.ndarray

    @property
    def n_nodes(self) -> int:
        return int(self.node_x.size)

    @property
    def n_elements(self) -> int:
        return int(self.element_section.size)

    @property
    def element_length(self) -> np.ndarray:
        return np.diff(self.node_x)

    def node_of(self, description_node: int) -> int:
        """Mesh node number (1-based) of a description node number."""
        if not 1 <= description_node < self.description_node.size:
            raise ParameterError(f"node = {description_node}: valid range is 1..{self.description_node.size - 1}")
        return int(self.description_node[description_node])

    def dof(self, description_node: int, dof: int) -> int:
        """Physical DOF index of a description node's DOF."""
        return DOFS_PER_NODE * (self.node_of(description_node) - 1) + dof


def available_memory_bytes() -> float:
    """Physical memory available now (bytes); inf where the OS does not say."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def dense_assembly_bytes(n_elements: int) -> float:
    """Memory of the dense assembly (bytes): about six (n x n) float64 matrices
    (M, K, C, K_beam, the gyroscopic matrix and a work copy), n = 6 (elements + 1)."""
    n = DOFS_PER_NODE * (n_elements + 1)
    return 6 * 8.0 * n * n


def check_dense_memory(needed_bytes: float, what: str, advice: str) -> None:
    """Refuse, before allocating, work that needs more than half the available memory."""
    budget = 0.5 * available_memory_bytes()
    if needed_bytes > budget:
        raise ParameterError(f"{what} would need about {needed_bytes / 1e9:.3g} GB of memory "
                             f"(half the available memory is {budget / 1e9:.3g} GB); {advice}")


def check_mesh_size(n_elements: int) -> None:
    """Refuse a mesh whose dense matrices do not fit in memory, with the memory it would need."""
    check_dense_memory(dense_assembly_bytes(n_elements), f"a mesh of {n_elements} elements (dense matrices)",
                       "give a larger max_element_length (or a smaller refine)")


def mesh_bha(bha: "BHA", max_element_length: float | None = None, refine: int = 1) -> Mesh:
    """Split every description element of ``bha`` into equal sub-elements.

    ``refine`` sub-elements each, or as many as needed for none to exceed
    ``max_element_length`` (m), whichever gives more.
    """
    refine = check_integer("refine", refine, low=1, high=10000)
    if max_element_length is not None:
        check_positive("max_element_length", max_element_length, "m")
    pieces_per_section = []
    for s in bha.sections:
        pieces = refine
        if max_element_length is not None:
            pieces = max(pieces, math.ceil(s.length / s.elements / max_element_length - 1e-9))
        pieces_per_section.append(pieces)
    check_mesh_size(sum(p * s.elements for p, s in zip(pieces_per_section, bha.sections)))
    xs, sections, description = [0.0], [], [0, 1]
    for index, (s, pieces) in enumerate(zip(bha.sections, pieces_per_section)):
        element = s.length / s.elements
        for _ in range(s.elements):
            start = xs[-1]
            xs.extend(start + element * np.arange(1, pieces + 1) / pieces)
            sections.extend([index] * pieces)
            description.append(len(xs))
    return Mesh(np.array(xs), np.array(sections, dtype=int), np.array(description, dtype=int))


# --------------------------------------------------------------------------
# static loads


def _buoyancy_factor(bha: "BHA", density) -> np.ndarray:
    """1 - rho_mud / rho: the weight fraction left in mud (Archimedes)."""
    return 1.0 - bha.loads.mud_density / np.asarray(density, float)


def _buoyed_weights(bha: "BHA", mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Buoyed weight (N, full gravity, not yet projected) of each element and at each node.

    Point masses and stabilizers take the density of the section they sit on.
    """
    g = bha.loads.gravity
    rho = np.array([bha.sections[s].density for s in mesh.element_section])
    area = np.array([bha.sections[s].area for s in mesh.element_section])
    element_weight = rho * area * _buoyancy_factor(bha, rho) * g * mesh.element_length
    node_weight = np.zeros(mesh.n_nodes)
    for lump in tuple(bha.point_masses) + tuple(bha.stabilizers):
        density = bha.section_at_node(lump.node).density
        node_weight[mesh.node_of(lump.node) - 1] += lump.mass * g * _buoyancy_factor(bha, density)
    return element_weight, node_weight


def axial_force_at_nodes(bha: "BHA", mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Static axial force (tension positive, N) at the start and end of each element.

    Buoyed weight of everything below the point, times cos(inclination), minus
    the WOB, plus the uniform ``loads.axial_force``. Point masses and
    stabilizer masses step the force at their nodes.
    """
    loads = bha.loads
    cos_inclination = math.cos(loads.inclination)
    element_weight, node_weight = _buoyed_weights(bha, mesh)
    weight_el, node_weight = element_weight * cos_inclination, node_weight * cos_inclination
    n_el = mesh.n_elements
    # weight strictly below each node, from the bit upwards
    below_node = np.zeros(mesh.n_nodes)
    for i in range(mesh.n_nodes - 2, -1, -1):
        below_node[i] = below_node[i + 1] + weight_el[i] + node_weight[i + 1]
    uniform = getattr(loads, "axial_force", 0.0) - loads.wob
    start = below_node[:n_el] + uniform              # just below the element's top node
    end = below_node[1:] + node_weight[1:] + uniform  # just above its bottom node
    return start, end


def _gravity_load(bha: "BHA", mesh: Mesh, dofs: np.ndarray) -> np.ndarray:
    """Consistent nodal load of the buoyed weight: axial component on +x, lateral on +y (low side)."""
    f_gravity = np.zeros(DOFS_PER_NODE * mesh.n_nodes)
    if bha.loads.gravity <= 0:
        return f_gravity
    cos_i, sin_i = math.cos(bha.loads.inclination), math.sin(bha.loads.inclination)
    element_weight, node_weight = _buoyed_weights(bha, mesh)
    L = mesh.element_length
    axial, lateral = element_weight * cos_i, element_weight * sin_i
    np.add.at(f_gravity, dofs[:, AXIAL], axial / 2)
    np.add.at(f_gravity, dofs[:, 6 + AXIAL], axial / 2)
    np.add.at(f_gravity, dofs[:, LAT_Y], lateral / 2)
    np.add.at(f_gravity, dofs[:, 6 + LAT_Y], lateral / 2)
    np.add.at(f_gravity, dofs[:, TILT_Z], lateral * L / 12)
    np.add.at(f_gravity, dofs[:, 6 + TILT_Z], -lateral * L / 12)
    base = np.arange(mesh.n_nodes) * DOFS_PER_NODE
    f_gravity[base + AXIAL] += node_weight * cos_i
    f_gravity[base + LAT_Y] += node_weight * sin_i
    return f_gravity


# --------------------------------------------------------------------------
# attachments: each adds its own terms to the assembled physical matrices


def _add_point_masses(M, node_ip, bha: "BHA", mesh: Mesh) -> None:
    """Rigid disks: mass on the three translations, polar and transverse inertia."""
    for pm in bha.point_masses:
        for k in (AXIAL, LAT_Y, LAT_Z):
            M[mesh.dof(pm.node, k), mesh.dof(pm.node, k)] += pm.mass
        M[mesh.dof(pm.node, SPIN), mesh.dof(pm.node, SPIN)] += pm.polar_inertia
        for k in (TILT_Y, TILT_Z):
            M[mesh.dof(pm.node, k), mesh.dof(pm.node, k)] += pm.transverse_inertia
        node_ip[mesh.node_of(pm.node) - 1] += pm.polar_inertia


def _add_stabilizer_masses(M, bha: "BHA", mesh: Mesh) -> None:
    for st in bha.stabilizers:
        for k in (AXIAL, LAT_Y, LAT_Z):
            M[mesh.dof(st.node, k), mesh.dof(st.node, k)] += st.mass


def _add_drill_pipe(M, C, K, bha: "BHA", mesh: Mesh) -> None:
    """The drill-pipe lump at the top node (FEM_Drillstring.m)."""
    dp = bha.drill_pipe
    top_axial, top_spin = mesh.dof(1, AXIAL), mesh.dof(1, SPIN)
    M[top_axial, top_axial] += dp.mass
    M[top_spin, top_spin] += dp.polar_inertia
    C[top_axial, top_axial] += dp.axial_damping
    C[top_spin, top_spin] += dp.torsional_damping
    K[top_axial, top_axial] += dp.axial_stiffness
    K[top_spin, top_spin] += dp.torsional_stiffness


_SPRING_TARGETS = {"axial": (AXIAL,), "y": (LAT_Y,), "z": (LAT_Z,), "spin": (SPIN,), "tilt_y": (TILT_Y,),
                   "tilt_z": (TILT_Z,), "lateral": (LAT_Y, LAT_Z)}


def _add_springs(K, C, bha: "BHA", mesh: Mesh) -> None:
    """Ground springs and dampers on single DOFs ("lateral": y and z alike)."""
    for spring in bha.springs:
        for k in _SPRING_TARGETS[spring.dof]:
            i = mesh.dof(spring.node, k)
            K[i, i] += spring.stiffness
            C[i, i] += spring.damping


def _add_bearings(K, C, bha: "BHA", mesh: Mesh) -> None:
    """Bearing/support elements: 2x2 lateral stiffness and damping to ground.

    The bearing's (x, y) are the model's lateral (y, z): the rotordynamics
    convention with the rotor axis along our x.
    """
    for bearing in getattr(bha, "supports", ()):
        lateral = [mesh.dof(bearing.node, LAT_Y), mesh.dof(bearing.node, LAT_Z)]
        K[np.ix_(lateral, lateral)] += bearing.stiffness_matrix
        C[np.ix_(lateral, lateral)] += bearing.damping_matrix


def _add_mud_damping(C, bha: "BHA", mesh: Mesh, el: ElementMatrices, mass: str, assemble_blocks) -> None:
    """Viscous mud damping per unit length, distributed like the mass (or per node as the thesis)."""
    mud = bha.mud_damping
    per_dof = ((LAT_Y, mud.lateral), (LAT_Z, mud.lateral), (SPIN, mud.torsional), (AXIAL, mud.axial))
    if mud.distribution == "thesis_per_node":
        share = bha.length / bha.n_nodes
        for node in range(1, bha.n_nodes + 1):
            for k, value in per_dof:
                i = mesh.dof(node, k)
                C[i, i] += value * share
    elif mass == "lumped":
        L, n_el = mesh.element_length, mesh.n_elements
        for k, value in per_dof:
            diag = np.zeros(mesh.n_nodes)
            np.add.at(diag, np.arange(n_el), value * L / 2)
            np.add.at(diag, np.arange(n_el) + 1, value * L / 2)
            idx = np.arange(mesh.n_nodes) * DOFS_PER_NODE + k
            C[idx, idx] += diag
    else:
        C += mud.lateral * assemble_blocks(el.lateral_shape)
        line = el.line_shape.copy()
        line[:, _AX[:, None], _AX[None, :]] *= mud.axial
        line[:, _TOR[:, None], _TOR[None, :]] *= mud.torsional
        C += assemble_blocks(line)


@dataclass
class StructuralModel:
    """Linear structural model ``M q'' + (C + gyro) q' + K q = T^T f``.

    Generalized coordinates ``q`` map to physical DOFs by ``u = T q``
    (``T = None``: q are the physical DOFs; an integer array: a selection of
    them, e.g. after pinning supports; a matrix: a reduced basis). Gyroscopic
    forces are kept per element in physical DOFs so they use each element's
    own spin speed: ``sum_e Omega_e G_e``.
    """

    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    node_x: np.ndarray                       # physical node depths, m
    element_dofs: np.ndarray                 # (n_el, 12) physical DOF indices
    element_gyroscopic: np.ndarray           # (n_el, 12, 12) per unit spin
    node_polar_inertia: np.ndarray           # (n_nodes,) lumped Ip coupling tilts (point masses, lumped option)
    f_gravity: np.ndarray                    # physical, N
    drive_dof: int | None = None             # physical top spin DOF driven by the rotary table spring
    drive_stiffness: float = 0.0             # N m/rad
    T: np.ndarray | None = None
    description_node: np.ndarray | None = None   # description node -> physical node (1-based)
    bha: BHA | None = None
    mesh: Mesh | None = None
    info: dict = dataclasses.field(default_factory=dict)

    # --- sizes and maps -------------------------------------------------
    @property
    def n(self) -> int:
        """Number of generalized coordinates."""
        return self.M.shape[0]

    @property
    def n_nodes(self) -> int:
        return int(self.node_x.size)

    @property
    def n_phys(self) -> int:
        return DOFS_PER_NODE * self.n_nodes

    def phys_dof(self, node: int, dof: int) -> int:
        """Physical DOF index of a *physical* node number (1-based)."""
        return DOFS_PER_NODE * (node - 1) + dof

    def node_of(self, description_node: int) -> int:
        """Physical node number of a description node number."""
        if self.description_node is None:
            return description_node
        if not 1 <= description_node < self.description_node.size:
            raise ParameterError(f"node = {description_node}: valid range is 1..{self.description_node.size - 1}")
        return int(self.description_node[description_node])

    def basis(self) -> np.ndarray:
        """T as a dense matrix (n_phys, n)."""
        if self.T is None:
            return np.eye(self.n_phys)
        if self.T.ndim == 1:
            out = np.zeros((self.n_phys, self.T.size))
            out[self.T, np.arange(self.T.size)] = 1.0
            return out
        return self.T

    def to_physical(self, q):
        """Physical DOF vector(s) from generalized coordinates (last axis)."""
        q = np.asarray(q)
        if self.T is None:
            return q
        if self.T.ndim == 1:
            out = np.zeros(q.shape[:-1] + (self.n_phys,), dtype=q.dtype)
            out[..., self.T] = q
            return out
        return q @ self.T.T

    def to_generalized(self, f):
        """Generalized forces T^T f from physical forces."""
        f = np.asarray(f)
        if self.T is None:
            return f
        if self.T.ndim == 1:
            return f[..., self.T]
        return f @ self.T

    def phys_rows(self, dofs) -> np.ndarray:
        """Rows of T for the given physical DOFs, shape (len(dofs), n)."""
        dofs = np.asarray(dofs)
        if self.T is None:
            out = np.zeros((dofs.size, self.n))
            out[np.arange(dofs.size), dofs] = 1.0
            return out
        if self.T.ndim == 1:
            position = {int(d): i for i, d in enumerate(self.T)}
            out = np.zeros((dofs.size, self.n))
            for row, d in enumerate(dofs):
                if int(d) in position:
                    out[row, position[int(d)]] = 1.0
            return out
        return self.T[dofs]

    # --- gyroscopics ----------------------------------------------------
    def element_spin_dofs(self) -> np.ndarray:
        return self.element_dofs[:, [SPIN, 6 + SPIN]]

    def gyroscopic_matrix(self) -> np.ndarray:
        """Generalized gyroscopic matrix for a uniform spin speed of 1 rad/s."""
        n_phys = self.n_phys
        G = np.zeros((n_phys, n_phys))
        np.add.at(G, (self.element_dofs[:, :, None], self.element_dofs[:, None, :]), self.element_gyroscopic)
        ty = np.arange(self.n_nodes) * DOFS_PER_NODE + TILT_Y
        G[ty, ty + 1] += self.node_polar_inertia
        G[ty + 1, ty] -= self.node_polar_inertia
        if self.T is None:
            return G
        if self.T.ndim == 1:   # a restriction: pick rows and columns (B.T G B with a dense B costs O(n^3))
            return G[np.ix_(self.T, self.T)]
        B = self.basis()
        return B.T @ G @ B

    def gyroscopic_forces(self, u_dot_phys):
        """Physical gyroscopic force vector sum_e Omega_e G_e u_dot_e, each element at its own spin.

        Works for float and AutoDiff (object) arrays.
        """
        v = u_dot_phys
        ve = v[self.element_dofs]                                   # (n_el, 12)
        spin = 0.5 * (ve[:, SPIN] + ve[:, 6 + SPIN])                # element spin speed
        we = np.einsum("eij,ej->ei", self.element_gyroscopic, ve) * spin[:, None]
        out = np.zeros(self.n_phys, dtype=ve.dtype)
        np.add.at(out, self.element_dofs, we)
        base = np.arange(self.n_nodes) * DOFS_PER_NODE
        node_spin = v[base + SPIN]
        out[base + TILT_Y] += self.node_polar_inertia * node_spin * v[base + TILT_Z]
        out[base + TILT_Z] -= self.node_polar_inertia * node_spin * v[base + TILT_Y]
        return out

    # --- derived models -------------------------------------------------
    def restrict(self, keep) -> "StructuralModel":
        """Keep only the generalized coordinates ``keep`` (pins the others at zero)."""
        keep = np.asarray(keep, dtype=int)
        if self.T is None:
            T = keep
        elif self.T.ndim == 1:
            T = self.T[keep]
        else:
            T = self.T[:, keep]
        sub = np.ix_(keep, keep)
        return dataclasses.replace(self, M=self.M[sub], K=self.K[sub], C=self.C[sub], T=T,
                                   info=dict(self.info, restricted=True))

    def project(self, basis: np.ndarray, **info) -> "StructuralModel":
        """Galerkin projection q = basis @ eta (basis in this model's generalized coords)."""
        V = np.asarray(basis, float)
        if self.T is None:
            T = V
        elif self.T.ndim == 1:
            T = np.zeros((self.n_phys, V.shape[1]))
            T[self.T] = V
        else:
            T = self.T @ V
        return dataclasses.replace(self, M=V.T @ self.M @ V, K=V.T @ self.K @ V, C=V.T @ self.C @ V,
                                   T=T, info=dict(self.info, **info))

    def lateral_dofs(self, plane: str = "both") -> np.ndarray:
        base = np.arange(self.n_nodes) * DOFS_PER_NODE
        if plane == "xy":
            parts = (LAT_Y, TILT_Z)
        elif plane == "xz":
            parts = (LAT_Z, TILT_Y)
        else:
            parts = (LAT_Y, LAT_Z, TILT_Y, TILT_Z)
        return np.sort(np.concatenate([base + k for k in parts]))

    def support_nodes(self) -> list[int]:
        """Physical nodes of the stabilizers and the bit (lateral supports); a machine rotor without a bit
        has only its stabilizers (if any)."""
        if self.bha is None:
            return []
        nodes = {self.node_of(s.node) for s in self.bha.stabilizers}
        if self.bha.bit is not None:
            nodes.add(self.node_of(self.bha.bit_node))
        return sorted(nodes)


def _section_properties(bha: "BHA", mesh: Mesh, shear_coefficient: str) -> dict:
    """Per-element arrays of the section properties (SI), and the shear coefficient."""
    secs = [bha.sections[s] for s in mesh.element_section]
    props = {name: np.array([getattr(s, attr) for s in secs]) for name, attr in (
        ("E", "youngs_modulus"), ("G", "G"), ("A", "area"), ("I", "second_moment"), ("rho", "density"),
        ("od", "od"), ("id", "id"), ("nu", "nu"))}
    props["kappa"] = cowper_shear_coefficient(props["nu"], props["od"], props["id"],
                                              thesis_solid=shear_coefficient == "thesis_solid")
    return props


def _apply_supports(model: StructuralModel, supports: str) -> StructuralModel:
    """Lateral supports at the stabilizers and the bit: wall springs, pins, or none ("free")."""
    if supports == "free":
        return model
    nodes = model.support_nodes()
    if supports == "wall_springs":
        if model.bha.wellbore is None:
            raise ParameterError("supports = 'wall_springs': the BHA has no [wellbore] (wall_stiffness)")
        for node in nodes:
            for k in (LAT_Y, LAT_Z):
                i = model.phys_dof(node, k)
                model.K[i, i] += model.bha.wellbore.wall_stiffness
        model.info["support_nodes"] = nodes
        return model
    pinned = {model.phys_dof(node, k) for node in nodes for k in (LAT_Y, LAT_Z)}
    keep = np.array([i for i in range(model.n_phys) if i not in pinned])
    restricted = model.restrict(keep)
    restricted.info["support_nodes"] = nodes
    return restricted


def assemble(bha: "BHA", *, max_element_length: float | None = None, refine: int = 1,
             mass: str = "consistent", shear_coefficient: str = "cowper",
             axial_preload: bool = True, gyroscopic: bool = True,
             supports: str = "free", mesh: Mesh | None = None,
             axial_force: tuple[np.ndarray, np.ndarray] | None = None) -> StructuralModel:
    """Assemble the BHA's structural model.

    Parameters
    ----------
    max_element_length, refine:
        Mesh refinement of the description mesh (see :meth:`BHA.mesh`).
        A mesh whose dense matrices would not fit in half the available
        memory is refused up front with the memory it would need.
    mass:
        ``"consistent"`` (default) or ``"lumped"`` (FEM_BHA.m's nodal values).
    shear_coefficient:
        ``"cowper"`` (hollow section, default) or ``"thesis_solid"``.
    axial_preload:
        Include K_G from the static axial-force distribution of ``bha.loads``.
    axial_force:
        Optional ``(start, end)`` axial force (N, tension positive) at the two
        ends of every mesh element, replacing the distribution from the loads
        (e.g. a measured one, or a uniform tension).
    supports:
        Lateral boundary condition at the stabilizer and bit nodes for the
        linear analyses: ``"pinned"`` (y = z = 0), ``"wall_springs"`` (the
        borehole wall stiffness on y and z) or ``"free"`` (FEM_BHA.m's
        free-free lateral setting; also what time-domain contact models use).
        Bearings (``bha.supports``) and springs act whatever this is.
    """
    check_choice("mass", mass, ("consistent", "lumped"))
    check_choice("shear_coefficient", shear_coefficient, ("cowper", "thesis_solid"))
    check_choice("supports", supports, SUPPORT_OPTIONS)
    mesh = mesh if mesh is not None else mesh_bha(bha, max_element_length=max_element_length, refine=refine)
    check_mesh_size(mesh.n_elements)
    n_nodes, n_el = mesh.n_nodes, mesh.n_elements
    n_phys = DOFS_PER_NODE * n_nodes
    L = mesh.element_length
    p = _section_properties(bha, mesh, shear_coefficient)
    if axial_force is not None:
        p_start, p_end = (np.broadcast_to(np.asarray(a, float), (n_el,)).copy() for a in axial_force)
        axial_preload = True
    elif axial_preload:
        p_start, p_end = axial_force_at_nodes(bha, mesh)
    else:
        p_start, p_end = np.zeros(n_el), np.zeros(n_el)
    el = element_matrices(L, p["E"], p["G"], p["A"], p["I"], p["rho"], p["kappa"], p_start, p_end)

    dofs = (np.arange(n_el)[:, None] * DOFS_PER_NODE + np.arange(12)[None, :])
    rows, cols = dofs[:, :, None], dofs[:, None, :]

    def assemble_blocks(blocks):
        out = np.zeros((n_phys, n_phys))
        np.add.at(out, (rows, cols), blocks)
        return out

    K_beam = assemble_blocks(el.stiffness)
    node_ip = np.zeros(n_nodes)
    if mass == "lumped":
        m_blocks, ip_el = _lumped_element_mass(L, p["A"], p["rho"], p["od"], p["id"])
        M = assemble_blocks(m_blocks)
        # lumped disks carry the polar inertia: their gyroscopic coupling is nodal
        np.add.at(node_ip, np.arange(n_el), ip_el / 2)
        np.add.at(node_ip, np.arange(n_el) + 1, ip_el / 2)
        element_gyro = np.zeros_like(el.gyroscopic)
    else:
        M = assemble_blocks(el.mass)
        element_gyro = el.gyroscopic
    K = (K_beam + assemble_blocks(el.geometric)) if axial_preload else K_beam.copy()
    C = np.zeros((n_phys, n_phys))

    _add_point_masses(M, node_ip, bha, mesh)
    _add_stabilizer_masses(M, bha, mesh)
    if not gyroscopic:
        element_gyro = np.zeros_like(el.gyroscopic)
        node_ip = np.zeros(n_nodes)
    _add_drill_pipe(M, C, K, bha, mesh)
    _add_springs(K, C, bha, mesh)
    _add_bearings(K, C, bha, mesh)
    _add_mud_damping(C, bha, mesh, el, mass, assemble_blocks)
    # Rayleigh damping on the whole mass (lumps included) and the beam stiffness
    C += bha.rayleigh.mass_coefficient * M + bha.rayleigh.stiffness_coefficient * K_beam

    dp = bha.drill_pipe
    top_spin = mesh.dof(1, SPIN)
    model = StructuralModel(
        M=M, K=K, C=C, node_x=mesh.node_x.copy(), element_dofs=dofs,
        element_gyroscopic=element_gyro, node_polar_inertia=node_ip, f_gravity=_gravity_load(bha, mesh, dofs),
        drive_dof=top_spin if dp.torsional_stiffness > 0 else None,
        drive_stiffness=dp.torsional_stiffness, T=None, description_node=mesh.description_node,
        bha=bha, mesh=mesh,
        info=dict(phys_mass_diag=np.diag(M).copy(), mass=mass, shear_coefficient=shear_coefficient,
                  axial_preload=axial_preload, supports=supports, n_elements=n_el, axial_force_start=p_start,
                  axial_force_end=p_end, shear_parameter=12.0 * p["E"] * p["I"] / (p["kappa"] * p["G"] * p["A"] * L**2),
                  shear_coefficient_values=p["kappa"]))
    return _apply_supports(model, supports)
