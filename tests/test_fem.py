"""Timoshenko finite elements against closed forms and an independent reference.

References: Timoshenko cantilever deflection PL^3/3EI + PL/kGA; Euler-Bernoulli
beta_n L tables; the exact Timoshenko frequency equation (tests/reference,
transfer matrix of the continuous equations); the pinned-pinned beam-column
frequency omega^2 = [(n pi/L)^4 EI + (n pi/L)^2 P] / rho A; Euler's buckling load
pi^2 EI / L^2; the overhung-disk gyroscopic frequency equation; and the
nodal values FEM_BHA.m computes (digest section 3.5).
"""

import math

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq

from downhole_dynamics.analysis.modal import classify_modes, damped_modes, undamped_frequencies
from downhole_dynamics.bha import BHA, Bit, Borehole, PointMass, Section, thesis_bha
from downhole_dynamics.conventions import AXIAL, LAT_Y, LAT_Z, SPIN, TILT_Y, TILT_Z
from downhole_dynamics.fem import assemble, cowper_shear_coefficient, element_matrices
from tests.reference.timoshenko_beam import natural_frequencies

E, NU, RHO = 210e9, 0.3, 7850.0
G = E / (2 * (1 + NU))
EB_CANTILEVER = np.array([1.87510407, 4.69409113, 7.85475744, 10.99554073])
EB_FREE_FREE = np.array([4.73004074, 7.85320462, 10.99560784, 14.13716549])


def beam(length, od, id_=0.0, elements=10, point_masses=(), density=RHO):
    return BHA(sections=(Section(length=length, od=od, id=id_, youngs_modulus=E, density=density,
                                 elements=elements, poisson_ratio=NU),),
               bit=Bit(od=od), borehole=Borehole(diameter=10 * od), point_masses=point_masses)


def plane_model(model, *, clamp=(), pin=()):
    """Keep the x-y bending DOFs (v, theta_z), removing those fixed at physical nodes."""
    removed = set()
    for node in clamp:
        removed |= {model.phys_dof(node, LAT_Y), model.phys_dof(node, TILT_Z)}
    for node in pin:
        removed.add(model.phys_dof(node, LAT_Y))
    keep = [i for i in range(model.n_phys) if i % 6 in (LAT_Y, TILT_Z) and i not in removed]
    return model.restrict(keep)


def section_props(od, id_=0.0):
    A = math.pi / 4 * (od**2 - id_**2)
    I = math.pi / 64 * (od**4 - id_**4)
    kappa = float(cowper_shear_coefficient(NU, od, id_))
    return A, I, kappa


# --- element -----------------------------------------------------------------


def test_stiffness_equals_fem_bha_closed_form():
    # FEM_BHA.m's Phi form, ID 4.5 in thesis collar, with its solid-section ksh
    L, od, id_ = 200 / 6, 6.75 * 0.0254, 4.5 * 0.0254
    A, I, _ = section_props(od, id_)
    ksh = 6 * (1 + NU) / (7 + 6 * NU)
    K = element_matrices(np.array([L]), E, G, A, I, RHO, ksh).stiffness[0]
    phi = 12 * E * I / (ksh * A * G * L**2)
    ref = {(1, 1): 12 * E * I / (L**3 * (1 + phi)), (5, 1): 6 * E * I / (L**2 * (1 + phi)),
           (5, 5): (4 + phi) * E * I / (L * (1 + phi)), (11, 5): (2 - phi) * E * I / (L * (1 + phi)),
           (4, 2): -6 * E * I / (L**2 * (1 + phi)), (0, 0): E * A / L, (3, 3): G * 2 * I / L,
           (7, 1): -12 * E * I / (L**3 * (1 + phi)), (10, 2): -6 * E * I / (L**2 * (1 + phi))}
    for (i, j), value in ref.items():
        assert K[i, j] == pytest.approx(value, rel=1e-12)
        assert K[j, i] == pytest.approx(value, rel=1e-12)
    # digest's verified numbers: EA/L = 8.0804e7 N/m, GJ/L = 1.64947e5 N m/rad, 12EI/L^3(1+Phi) = 2315.7 N/m
    assert K[0, 0] == pytest.approx(8.0804e7, rel=1e-4)
    assert K[3, 3] == pytest.approx(1.64947e5, rel=1e-5)
    assert K[1, 1] == pytest.approx(2315.7, rel=1e-4)


def test_element_matrices_symmetry_and_rigid_modes():
    A, I, kappa = section_props(0.3, 0.1)
    el = element_matrices(np.array([0.7, 3.0]), E, G, A, I, RHO, kappa)
    for K, M, Gy in zip(el.stiffness, el.mass, el.gyroscopic):
        np.testing.assert_allclose(K, K.T, atol=1e-9 * np.abs(K).max())
        np.testing.assert_allclose(M, M.T, atol=1e-12 * np.abs(M).max())
        np.testing.assert_allclose(Gy, -Gy.T, atol=0)
        w = np.linalg.eigvalsh(K)
        # six rigid-body modes of a free element, the rest positive
        assert np.sum(np.abs(w) < 1e-8 * w.max()) == 6
        assert np.all(np.linalg.eigvalsh(M) > 0)


def test_euler_bernoulli_limit_of_consistent_mass():
    # Phi -> 0 and no rotary inertia: the classic 156/22L/54/-13L / 420 matrix
    L, A, I = 2.0, 1e-2, 1e-20
    el = element_matrices(np.array([L]), E, G * 1e12, A, I, RHO, 1.0)
    m = RHO * A * L / 420
    M = el.mass[0][np.ix_([1, 5, 7, 11], [1, 5, 7, 11])]
    ref = m * np.array([[156, 22 * L, 54, -13 * L], [22 * L, 4 * L**2, 13 * L, -3 * L**2],
                        [54, 13 * L, 156, -22 * L], [-13 * L, -3 * L**2, -22 * L, 4 * L**2]])
    np.testing.assert_allclose(M, ref, rtol=1e-9)


def test_cowper_hollow_limits():
    # solid: 6(1+nu)/(7+6nu); thin-walled tube (m -> 1): 2(1+nu)/(4+3nu) (Cowper 1966)
    assert cowper_shear_coefficient(NU, 1.0, 0.0) == pytest.approx(6 * (1 + NU) / (7 + 6 * NU), rel=1e-14)
    assert cowper_shear_coefficient(NU, 1.0, 1.0 - 1e-9) == pytest.approx(2 * (1 + NU) / (4 + 3 * NU), rel=1e-8)


@pytest.mark.parametrize("elements", [1, 4])
def test_cantilever_tip_deflection_with_shear(elements):
    # thick beam, shear adds ~38% to the bending deflection; the element is exact for a tip load
    L, od = 0.3, 0.25
    A, I, kappa = section_props(od)
    model = assemble(beam(L, od, elements=elements), axial_preload=False)
    tip = model.n_nodes
    free = [i for i in range(model.n_phys) if i // 6 != 0]  # clamp node 1 (all DOFs)
    K = model.K[np.ix_(free, free)]
    f = np.zeros(len(free))
    P = 1e4
    f[free.index(model.phys_dof(tip, LAT_Y))] = P
    u = np.linalg.solve(K, f)
    deflection = u[free.index(model.phys_dof(tip, LAT_Y))]
    bending, shear = P * L**3 / (3 * E * I), P * L / (kappa * G * A)
    assert shear / bending > 0.25
    assert deflection == pytest.approx(bending + shear, rel=1e-10)
    # and the x-z plane gives the same with theta_y = -dw/dx
    f2 = np.zeros(len(free))
    f2[free.index(model.phys_dof(tip, LAT_Z))] = P
    u2 = np.linalg.solve(K, f2)
    assert u2[free.index(model.phys_dof(tip, LAT_Z))] == pytest.approx(bending + shear, rel=1e-10)
    assert u2[free.index(model.phys_dof(tip, TILT_Y))] == pytest.approx(
        -u[free.index(model.phys_dof(tip, TILT_Z))], rel=1e-10)


# --- natural frequencies ------------------------------------------------------


def _fe_frequencies(model, n):
    return 2 * np.pi * undamped_frequencies(model, n + 3)


@pytest.mark.parametrize("case", ["cantilever", "free-free"])
def test_slender_beam_matches_euler_bernoulli(case):
    L, od = 10.0, 0.1  # L / r_gyration = 400: shear and rotary inertia below 0.2%
    A, I, _ = section_props(od)
    scale = np.sqrt(E * I / (RHO * A * L**4))
    model = assemble(beam(L, od, elements=40), axial_preload=False)
    if case == "cantilever":
        reduced, beta = plane_model(model, clamp=[1]), EB_CANTILEVER
        w = _fe_frequencies(reduced, 4)[:4]
    else:
        reduced, beta = plane_model(model), EB_FREE_FREE
        w = _fe_frequencies(reduced, 6)
        w = w[w > 1e-3 * w.max()][:4]     # drop the two rigid-body modes
    np.testing.assert_allclose(w, beta**2 * scale, rtol=5e-3)


@pytest.mark.parametrize("left,right", [("clamped", "free"), ("free", "free"), ("pinned", "pinned")])
def test_thick_beam_matches_exact_timoshenko(left, right):
    L, od = 1.0, 0.2  # L / r = 20: Timoshenko differs from Euler-Bernoulli by several percent
    A, I, kappa = section_props(od)
    exact = natural_frequencies(4, L, left, right, E=E, G=G, kappa=kappa, A=A, I=I, rho=RHO, samples=600)
    eb = {"clamped": EB_CANTILEVER, "free": EB_FREE_FREE}.get(left, np.arange(1, 5) * np.pi)
    assert exact[3] < 0.9 * eb[3] ** 2 * np.sqrt(E * I / (RHO * A * L**4))  # shear matters here
    model = assemble(beam(L, od, elements=40), axial_preload=False)
    n_nodes = model.n_nodes
    clamp = [1] if left == "clamped" else []
    pin = [1, n_nodes] if left == "pinned" else []
    w = _fe_frequencies(plane_model(model, clamp=clamp, pin=pin), 6)
    w = w[w > 1e-3 * w.max()][:4]
    np.testing.assert_allclose(w, exact, rtol=5e-3)


def test_frequency_error_converges_with_element_count():
    """Errors fall monotonically. Slender (bending-dominated) elements converge
    like h^4 (rates above 3 before shear starts to show); thick ones like h^2,
    because the interdependent interpolation has a constant shear strain per element."""
    for (L, od), meshes, check in (((10.0, 0.1), (2, 4, 8, 16), lambda r: np.all(r > 3.0)),
                                   ((1.0, 0.2), (4, 8, 16, 32), lambda r: np.allclose(r[1:], 2.0, atol=0.1))):
        A, I, kappa = section_props(od)
        exact = natural_frequencies(3, L, "clamped", "free", E=E, G=G, kappa=kappa, A=A, I=I, rho=RHO,
                                    samples=400)
        errors = []
        for n in meshes:
            model = plane_model(assemble(beam(L, od, elements=n), axial_preload=False), clamp=[1])
            errors.append(np.max(np.abs(_fe_frequencies(model, 3)[:3] - exact) / exact))
        errors = np.array(errors)
        assert np.all(np.diff(errors) < 0)
        rates = np.log2(errors[:-1] / errors[1:])
        assert check(rates), (L, od, rates)


# --- gyroscopic split --------------------------------------------------------


def test_overhung_disk_forward_backward_frequencies():
    # light shaft, heavy disk at the tip of a cantilever: the classic overhung rotor
    L, od = 0.6, 0.03
    A, I, _ = section_props(od)
    m, Ip, It = 20.0, 0.4, 0.25
    disk = PointMass(node=21, mass=m, polar_inertia=Ip, transverse_inertia=It)
    model = assemble(beam(L, od, elements=20, point_masses=(disk,), density=1e-3), axial_preload=False)
    keep = [i for i in range(model.n_phys) if i // 6 != 0 and i % 6 in (LAT_Y, LAT_Z, TILT_Y, TILT_Z)]
    lateral = model.restrict(keep)
    spin = 600.0
    modes = damped_modes(lateral, spin, n_modes=4, method="dense")

    # tip flexibility of a cantilever (Euler-Bernoulli + shear on the deflection)
    kappa = float(cowper_shear_coefficient(NU, od, 0.0))
    flex = np.array([[L**3 / (3 * E * I) + L / (kappa * G * A), L**2 / (2 * E * I)],
                     [L**2 / (2 * E * I), L / (E * I)]])
    K = np.linalg.inv(flex)

    def det(w, direction):
        # circular whirl at w: the gyroscopic moment adds +/- Ip spin w to the tilt stiffness
        return np.linalg.det(K - np.diag([m * w**2, It * w**2]) + np.diag([0.0, direction * Ip * spin * w]))

    def roots(direction):
        grid = np.linspace(1.0, 5000.0, 20000)
        values = np.array([det(w, direction) for w in grid])
        idx = np.flatnonzero(values[:-1] * values[1:] < 0)
        return np.array([brentq(det, grid[i], grid[i + 1], args=(direction,)) for i in idx])

    forward, backward = roots(+1.0), roots(-1.0)
    w_fe = modes.eigenvalues.imag
    labels = list(modes.whirl)
    fe_forward = np.sort(w_fe[[i for i, lab in enumerate(labels) if lab == "forward"]])
    fe_backward = np.sort(w_fe[[i for i, lab in enumerate(labels) if lab == "backward"]])
    # the split is large (gyroscopic stiffening of the disk): more than 10%
    assert fe_forward[0] > 1.1 * fe_backward[0]
    # the shaft's own (tiny) mass and rotary inertia are the only differences: 0.1%
    np.testing.assert_allclose(fe_forward[0], forward[0], rtol=1e-3)
    np.testing.assert_allclose(fe_backward[0], backward[0], rtol=1e-3)
    np.testing.assert_allclose(fe_backward[1], backward[1], rtol=1e-3)


def test_whirl_classifier_on_synthetic_orbits():
    model = assemble(beam(1.0, 0.1, elements=2), axial_preload=False)
    n = model.n_phys
    forward = np.zeros(n, complex)
    backward = np.zeros(n, complex)
    mixed = np.zeros(n, complex)
    axial = np.zeros(n, complex)
    for node in range(3):
        forward[6 * node + LAT_Y], forward[6 * node + LAT_Z] = 1.0, -1j        # y = cos, z = sin
        backward[6 * node + LAT_Y], backward[6 * node + LAT_Z] = 1.0, 1j
        mixed[6 * node + LAT_Y], mixed[6 * node + LAT_Z] = 1.0, (-1j if node else 1j)
        axial[6 * node + AXIAL] = 1.0
    labels = classify_modes(model, np.stack([forward, backward, mixed, axial], axis=1))
    assert list(labels) == ["forward", "backward", "mixed", "axial"]


# --- axial load ------------------------------------------------------------------


def _pinned_pinned_with_force(P, elements=30):
    L, od = 10.0, 0.1
    bha = beam(L, od, elements=elements)
    model = assemble(bha, axial_force=(np.full(elements, P), np.full(elements, P)))
    return plane_model(model, pin=[1, model.n_nodes]), L, od


@pytest.mark.parametrize("P", [-2000.0, 0.0, 5000.0])
def test_tension_raises_compression_lowers_frequencies(P):
    model, L, od = _pinned_pinned_with_force(P)
    A, I, _ = section_props(od)
    k = np.arange(1, 4) * np.pi / L
    exact = np.sqrt((k**4 * E * I + k**2 * P) / (RHO * A))  # beam-column, Euler-Bernoulli
    w = _fe_frequencies(model, 3)[:3]
    np.testing.assert_allclose(w, exact, rtol=5e-3)
    w0 = _fe_frequencies(_pinned_pinned_with_force(0.0)[0], 3)[:3]
    if P > 0:
        assert np.all(w > w0)
    if P < 0:
        assert np.all(w < w0)


def test_euler_buckling_load_of_pinned_column():
    L, od, n_el = 10.0, 0.1, 30
    A, I, _ = section_props(od)
    unit = assemble(beam(L, od, elements=n_el), axial_force=(np.ones(n_el), np.ones(n_el)))
    plain = assemble(beam(L, od, elements=n_el), axial_preload=False)
    keep = [i for i in range(unit.n_phys) if i % 6 in (LAT_Y, TILT_Z)
            and i not in (unit.phys_dof(1, LAT_Y), unit.phys_dof(unit.n_nodes, LAT_Y))]
    K0 = plain.K[np.ix_(keep, keep)]
    KG1 = unit.K[np.ix_(keep, keep)] - K0   # geometric stiffness per newton of tension
    # compression P = -P_cr: K0 phi = P_cr KG1 phi, so nu = 1/P_cr solves KG1 phi = nu K0 phi
    nu = sla.eigh(KG1, K0, eigvals_only=True)
    p_cr = 1.0 / nu.max()
    assert p_cr == pytest.approx(math.pi**2 * E * I / L**2, rel=1e-3)


def test_bha_is_in_compression_above_bit_and_tension_higher_up():
    bha = thesis_bha()
    model = assemble(bha, max_element_length=5.0)
    start, end = model.info["axial_force_start"], model.info["axial_force_end"]
    assert end[-1] == pytest.approx(-bha.loads.wob)
    buoyed_weight = bha.mass * 9.80665 * (1 - bha.loads.mud_density / 7850.0)
    assert start[0] == pytest.approx(buoyed_weight - bha.loads.wob, rel=1e-9)
    # neutral point where the buoyed weight below equals the WOB
    x = model.node_x
    neutral = np.interp(0.0, start[::-1], x[:-1][::-1])
    expected = bha.length - bha.loads.wob / (buoyed_weight / bha.length)
    assert neutral == pytest.approx(expected, abs=0.01)


# --- thesis lumped mass ---------------------------------------------------------


def test_lumped_mass_reproduces_fem_bha_nodal_values():
    model = assemble(thesis_bha(), mass="lumped", axial_preload=False)
    M = np.diag(model.M).reshape(7, 6)
    # digest 3.5, verified from FEM_BHA.m (ID 4.5 in): end / interior nodes
    ref_mass = [1678.07, 3356.15]
    ref_ip = [8.9063, 17.8126]
    ref_it = [155381.6, 310763.1]
    for node in range(7):
        k = 0 if node in (0, 6) else 1
        assert M[node, LAT_Y] == pytest.approx(ref_mass[k], rel=1e-5)
        assert M[node, LAT_Z] == pytest.approx(ref_mass[k], rel=1e-5)
        assert M[node, TILT_Y] == pytest.approx(ref_it[k], rel=1e-5)
        assert M[node, TILT_Z] == pytest.approx(ref_it[k], rel=1e-5)
        if node > 0:  # node 1 carries the drill-pipe lump on axial and spin
            assert M[node, AXIAL] == pytest.approx(ref_mass[k], rel=1e-5)
            assert M[node, SPIN] == pytest.approx(ref_ip[k], rel=1e-4)
    assert M[0, AXIAL] == pytest.approx(ref_mass[0] + 10877.0, rel=1e-4)
    # FEM_BHA.m: the gyroscopic matrix couples tilts with the nodal polar inertia
    np.testing.assert_allclose(model.node_polar_inertia, [8.9063] + [17.8126] * 5 + [8.9063], rtol=1e-4)


# --- file-level loads and bearings (issue 15) -------------------------------------------


def test_loads_axial_force_is_a_uniform_tension_added_to_the_distribution():
    from downhole_dynamics.bha import StaticLoads
    P, elements = 5000.0, 20
    direct, L, od = _pinned_pinned_with_force(P, elements)
    bha = beam(L, od, elements=elements).replace(loads=StaticLoads(axial_force=P))
    from_file = plane_model(assemble(bha), pin=[1, elements + 1])
    np.testing.assert_array_equal(from_file.K, direct.K)
    # with the WOB and weight: the uniform part shifts the whole distribution by P
    thesis = thesis_bha()
    shifted = thesis.replace(loads=StaticLoads(wob=thesis.loads.wob, gravity=thesis.loads.gravity,
                                               mud_density=thesis.loads.mud_density, axial_force=P))
    a, b = assemble(thesis, max_element_length=20.0), assemble(shifted, max_element_length=20.0)
    np.testing.assert_allclose(b.info["axial_force_start"] - a.info["axial_force_start"], P, rtol=1e-12)


def test_bearing_adds_its_2x2_stiffness_and_damping_on_y_and_z():
    from downhole_dynamics.bha import Bearing
    bearing = Bearing(node=3, kxx=2e7, kyy=1e7, kxy=3e5, kyx=-4e5, cxx=100.0, cyy=200.0, cxy=5.0, cyx=-6.0)
    plain = assemble(beam(1.0, 0.05, elements=4), axial_preload=False)
    model = assemble(beam(1.0, 0.05, elements=4).replace(supports=(bearing,)), axial_preload=False)
    y, z = model.phys_dof(3, LAT_Y), model.phys_dof(3, LAT_Z)
    dK, dC = model.K - plain.K, model.C - plain.C
    np.testing.assert_array_equal(dK[np.ix_([y, z], [y, z])], [[2e7, 3e5], [-4e5, 1e7]])
    np.testing.assert_array_equal(dC[np.ix_([y, z], [y, z])], [[100.0, 5.0], [-6.0, 200.0]])
    dK[np.ix_([y, z], [y, z])] = 0
    dC[np.ix_([y, z], [y, z])] = 0
    assert not dK.any() and not dC.any()


def test_mesh_is_importable_from_bha_and_fem():
    from downhole_dynamics import bha as bha_module, fem
    assert bha_module.Mesh is fem.Mesh
    mesh = thesis_bha().mesh(refine=3)
    assert isinstance(mesh, fem.Mesh) and mesh.n_elements == 18


@pytest.mark.parametrize("L, od", [(10.0, 0.05), (1.0, 0.2)])      # slender (L/r 800) and thick (L/r 20)
def test_exact_timoshenko_reference_matches_the_pinned_closed_form(L, od):
    """The transfer-matrix reference (tests/reference/timoshenko_beam.py) against the closed form of
    a pinned-pinned beam, w = sin(k pi x / L): rho^2 I/(kappa G) w^4 - (rho A + rho I a^2
    (1 + E/(kappa G))) w^2 + E I a^4 = 0. Its own error must sit far below the FE tolerances it
    checks (a 2x2 determinant in (w, psi, w', psi') scattered by 1e-5 on the slender tube)."""
    A, I, kappa = section_props(od)
    a = np.arange(1, 4) * np.pi / L
    c4, c2, c0 = RHO**2 * I / (kappa * G), -(RHO * A + RHO * I * a**2 * (1 + E / (kappa * G))), E * I * a**4
    closed = np.sqrt((-c2 - np.sqrt(c2**2 - 4 * c4 * c0)) / (2 * c4))
    exact = natural_frequencies(3, L, "pinned", "pinned", E=E, G=G, kappa=kappa, A=A, I=I, rho=RHO, samples=400)
    np.testing.assert_allclose(exact, closed, rtol=2e-8)       # 6.9e-9 measured
