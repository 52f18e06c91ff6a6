"""Safe rotary-speed windows: bands of +-margin around the critical speeds that count,
the complement to use, and the union of bands (hypothesis)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from downhole_dynamics.analysis.campbell import MissedCrossingsWarning, campbell
from downhole_dynamics.analysis.speed_windows import merge_bands, speed_windows
from downhole_dynamics.bha import BHA, PointMass, Section
from downhole_dynamics.conventions import LAT_Y, LAT_Z, TILT_Y, TILT_Z
from downhole_dynamics.fem import assemble


def overhung_rotor():
    disk = PointMass(node=11, mass=20.0, polar_inertia=0.8, transverse_inertia=0.45)
    section = Section(length=0.6, od=0.03, id=0.0, youngs_modulus=210e9, density=7850, elements=10, poisson_ratio=0.3)
    model = assemble(BHA(sections=(section,), point_masses=(disk,)), axial_preload=False)
    keep = [i for i in range(model.n_phys) if i // 6 != 0 and i % 6 in (LAT_Y, LAT_Z, TILT_Y, TILT_Z)]
    return model.restrict(keep)


@pytest.fixture(scope="module")
def rotor_campbell():
    with pytest.warns(MissedCrossingsWarning):  # two modes are enough for these windows; it must say so
        return campbell(overhung_rotor(), np.linspace(0, 30000, 31), n_modes=2, excitations=(1, 2))


def test_1x_windows_skip_backward_whirl_and_bands_are_the_margin(rotor_campbell):
    crit = rotor_campbell.critical_speeds((1,))
    forward = [c["rpm"] for c in crit if c["whirl"] == "forward"]
    backward = [c["rpm"] for c in crit if c["whirl"] == "backward"]
    assert forward and backward
    windows = speed_windows(rotor_campbell, orders=(1,), margin=0.1)
    # an unbalance excites forward whirl only: one band per forward crossing, none for backward
    expected = merge_bands((n * 0.9, n * 1.1) for n in forward)
    np.testing.assert_allclose(windows.avoid, expected, rtol=1e-12)
    assert all(c["whirl"] == "forward" for c in windows.critical)
    # use = the complement of avoid in the analysed range
    edges = sorted([0.0, 30000.0] + [x for band in windows.avoid for x in band])
    assert [x for band in windows.use for x in band] == pytest.approx(edges)


def test_blade_pass_order_counts_backward_crossings_too(rotor_campbell):
    crit = rotor_campbell.critical_speeds((2,))
    windows = speed_windows(rotor_campbell, orders=(2,), margin=0.05)
    assert len(windows.critical) == len(crit)
    assert {c["whirl"] for c in windows.critical} >= {"backward"}


def test_well_damped_modes_need_no_margin():
    # API 684: AF < 2.5 (zeta > 0.2) is critically damped: such a crossing sets no band
    model = overhung_rotor()
    disk_y = model.phys_rows([model.phys_dof(11, LAT_Y), model.phys_dof(11, LAT_Z)])
    model.C = model.C + 900.0 * disk_y.T @ disk_y          # a damper at the disk: zeta ~ 0.3 on the first pair
    with pytest.warns(MissedCrossingsWarning):  # the first pair is the one damped; it must say so
        result = campbell(model, np.linspace(0, 30000, 31), n_modes=2, excitations=(1,))
    crossings = result.critical_speeds()
    zeta = [result.damping_ratio[int(np.argmin(np.abs(result.rpm - c["rpm"]))), c["mode"] - 1] for c in crossings]
    assert max(zeta) > 0.2
    strict = speed_windows(result, critically_damped_zeta=0.2)
    assert all(c not in strict.critical for c, z in zip(crossings, zeta) if z >= 0.2)
    lenient = speed_windows(result, critically_damped_zeta=1.0)
    assert len(lenient.critical) > len(strict.critical)


def test_windows_csv(tmp_path, rotor_campbell):
    path = speed_windows(rotor_campbell, margin=0.1).to_csv(tmp_path / "w.csv")
    lines = path.read_text().splitlines()
    assert lines[0] == "kind,start_rpm,end_rpm,critical_speeds_rpm,orders" and len(lines) > 2


@given(st.lists(st.tuples(st.floats(0, 100), st.floats(0, 10)), max_size=12))
def test_merge_bands_is_the_union(raw):
    bands = [(a, a + w) for a, w in raw]
    merged = merge_bands(bands)
    assert all(hi0 < lo1 for (_, hi0), (lo1, _) in zip(merged, merged[1:]))   # disjoint, sorted
    probes = np.linspace(-1, 111, 500)
    inside = lambda x, bs: any(lo <= x <= hi for lo, hi in bs)
    assert all(inside(x, bands) == inside(x, merged) for x in probes)
