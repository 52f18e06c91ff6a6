"""Modal analysis: damping outputs against Rayleigh closed forms, modal truncation
keeps rigid-body modes, and assembly invariants (hypothesis)."""

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from downhole_dynamics.analysis.modal import damped_modes, modal_truncation, undamped_frequencies
from downhole_dynamics.bha import BHA, Bit, GaugeWellbore, RayleighDamping, Section, thesis_bha
from downhole_dynamics.fem import assemble


def test_damping_ratio_and_log_dec_match_rayleigh_closed_form():
    # C = a M + b K: every undamped mode keeps its shape and gets zeta = a/(2w) + b w/2
    rayleigh = RayleighDamping.from_damping_ratios(0.02, 0.1, 0.05, 1.0)
    bha = thesis_bha().with_changes(rayleigh=rayleigh, mud_damping=type(thesis_bha().mud_damping)(),
                               drill_pipe=type(thesis_bha().drill_pipe)())
    model = assemble(bha, refine=4, supports="pinned", gyroscopic=False)
    model.C = rayleigh.mass_coefficient * model.M + rayleigh.stiffness_coefficient * model.K
    modes = damped_modes(model, 0.0, 8, method="dense")
    w_n = np.abs(modes.eigenvalues)           # undamped frequency of each damped pair
    zeta = rayleigh.mass_coefficient / (2 * w_n) + rayleigh.stiffness_coefficient * w_n / 2
    np.testing.assert_allclose(modes.damping_ratio, zeta, rtol=1e-8)
    np.testing.assert_allclose(modes.log_dec, 2 * np.pi * zeta / np.sqrt(1 - zeta**2), rtol=1e-8)
    # from_damping_ratios hits its two targets
    for z, f in ((0.02, 0.1), (0.05, 1.0)):
        w = 2 * np.pi * f
        assert rayleigh.mass_coefficient / (2 * w) + rayleigh.stiffness_coefficient * w / 2 == pytest.approx(z)


def test_modal_truncation_keeps_every_rigid_body_mode():
    bha = thesis_bha().with_changes(drill_pipe=type(thesis_bha().drill_pipe)(), springs=())
    model = assemble(bha, refine=2, axial_preload=False)     # free-free: 6 rigid-body modes
    reduced = modal_truncation(model, 2)                       # asks for fewer than there are
    assert reduced.info["n_rigid"] == 6 and reduced.n == 6
    reduced = modal_truncation(model, 16)
    f_full, f_red = undamped_frequencies(model, 16), undamped_frequencies(reduced, 16)
    # projection on exact eigenvectors reproduces the elastic frequencies exactly
    np.testing.assert_allclose(f_red[6:], f_full[6:], rtol=1e-9)
    assert np.all(f_red[:6] < 1e-4 * f_full[6])   # rigid: numerically zero (1e-8 Hz)


@settings(max_examples=25, deadline=None)
@given(lengths=st.lists(st.floats(1.0, 40.0), min_size=1, max_size=3),
       ods=st.lists(st.floats(0.08, 0.25), min_size=3, max_size=3),
       walls=st.lists(st.floats(0.1, 0.9), min_size=3, max_size=3),
       elements=st.integers(1, 5), mass=st.sampled_from(["consistent", "lumped"]))
@example(lengths=[1.0, 34.0, 13.0], ods=[0.25, 0.08203125, 0.25], walls=[0.5, 0.875, 0.5], elements=3,
         mass="consistent")                                   # fuzz seed 3234762330
def test_assembly_invariants(lengths, ods, walls, elements, mass):
    """Any free BHA: M symmetric positive definite, K symmetric positive semidefinite
    with exactly the six rigid-body modes, G skew."""
    sections = tuple(Section(length=L, od=od, id=od * w, youngs_modulus=2.1e11, density=7850,
                             elements=elements, poisson_ratio=0.3)
                     for L, od, w in zip(lengths, ods, walls))
    bha = BHA(sections=sections, bit=Bit(od=max(ods)), wellbore=GaugeWellbore(diameter=0.5))
    model = assemble(bha, axial_preload=False, mass=mass)
    np.testing.assert_allclose(model.M, model.M.T, atol=1e-9 * np.abs(model.M).max())
    np.testing.assert_allclose(model.K, model.K.T, atol=1e-9 * np.abs(model.K).max())
    assert np.linalg.eigvalsh(model.M).min() > 0
    w = np.linalg.eigvalsh(model.K)
    # rigid-body eigenvalues are zero up to eigvalsh's round-off, ~n eps max|K| (measured <= 1.3e-16
    # max); the softest elastic one in this domain is >= 5.5e-11 max (a 40 m thin section beside a
    # short thick one). A fixed 1e-9 max counted such elastic modes as rigid (fuzz seed 3234762330).
    zero = 100.0 * w.size * np.finfo(float).eps * w.max()
    assert np.sum(np.abs(w) < zero) == 6 and w.min() > -zero
    G = model.gyroscopic_matrix()
    np.testing.assert_allclose(G, -G.T, atol=1e-12 * max(np.abs(G).max(), 1.0))
