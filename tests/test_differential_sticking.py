"""Differential sticking: the thesis coefficients (eqs. 10, 11) and the centralizer contact area."""

import math

import numpy as np
import pytest

from downhole_dynamics.analysis import differential_sticking as ds
from downhole_dynamics import units
from downhole_dynamics.validation import ParameterError
from downhole_dynamics.wireline import Centralizer, body_profile

BODY = 0.5 * units.in_to_m(3.375)


def test_thesis_coefficients_eqs_10_and_11():
    # F_S = mu pi 3.375 in (1/4) L_C DP: lbf per (in psi) is the coefficient in metres divided by one inch
    uncoated = ds.bare_tool_coefficient(0.4) / units.IN
    coated = ds.bare_tool_coefficient(0.1) / units.IN
    assert uncoated == pytest.approx(0.4 * math.pi * 3.375 / 4, rel=1e-12)
    assert round(uncoated, 2) == 1.06 and round(coated, 3) == 0.265      # as printed in the thesis
    # in SI the same force: 120 in of contact at 500 psi
    force = ds.sticking_force(0.4, units.psi_to_pa(500.0), math.pi * units.in_to_m(3.375) / 4 * units.in_to_m(120))
    assert units.n_to_lbf(force) == pytest.approx(uncoated * 120 * 500, rel=1e-12)


def test_geometric_arc_for_8_mm_cake():
    # 8 mm into a 3-3/8 in tool embeds acos(1 - t/r)/pi of the circumference: 0.198, not the thesis's 1/4
    fraction = ds.embedded_arc_fraction(BODY, 8e-3)
    assert fraction == pytest.approx(math.acos(1 - 8e-3 / BODY) / math.pi, rel=1e-12)
    assert 0.19 < fraction < 0.21
    assert ds.bare_tool_coefficient(0.4, arc_fraction=None) == pytest.approx(
        0.4 * math.pi * units.in_to_m(3.375) * fraction, rel=1e-12)


def _monte_carlo_area(c: Centralizer, cake: float, n=400_000, seed=0):
    """Independent estimate: the blades' surface of revolution sampled at random, projected on the wall plane."""
    rng = np.random.default_rng(seed)
    xi_samples, r_samples = body_profile(c.profile, c.length / 2000, body_radius=BODY, standoff=c.standoff,
                                         length=c.length, lead_angle=c.lead_angle)
    xi = rng.uniform(-c.length / 2, c.length / 2, n)
    phi = rng.uniform(-math.pi / 2, math.pi / 2, n)          # the half facing the wall
    r = np.interp(xi, xi_samples, r_samples)
    r_c = BODY + c.standoff
    embedded = r * np.cos(phi) > r_c - cake
    # projected area element on the wall plane: r cos(phi) dphi dxi; blade fraction of the circumference
    integrand = np.where(embedded, r * np.cos(phi), 0.0)
    area = integrand.mean() * c.length * math.pi
    blade = min(1.0, c.blade_count * c.blade_width / (2 * math.pi * r_c))
    return blade * area


@pytest.mark.parametrize("profile", ["fluted", "elliptical"])
def test_centralizer_contact_area_matches_an_independent_integration(profile):
    c = Centralizer(units.in_to_m(0.75), profile=profile)
    area = ds.centralizer_contact_area(c, BODY, 8e-3)
    reference = _monte_carlo_area(c, 8e-3)
    # Monte-Carlo with 4e5 samples: standard error well under 1 %
    assert area == pytest.approx(reference, rel=0.02)


def test_centralizer_sticking_is_hundreds_not_tens_of_thousands():
    # thesis: "between tens and a maximum of several hundred" lbf with centralizers, "tens to hundreds of
    # thousands" for a bare tool (0.75 in centralizers, 8 mm cake)
    dp = units.psi_to_pa(200.0)
    steel = Centralizer(units.in_to_m(0.75), material="steel")
    teflon = Centralizer(units.in_to_m(0.75), material="teflon")
    one_steel = units.n_to_lbf(ds.centralizer_sticking_force(steel, BODY, dp, 1))
    nine_steel = units.n_to_lbf(ds.centralizer_sticking_force(steel, BODY, dp, 9))
    nine_teflon = units.n_to_lbf(ds.centralizer_sticking_force(teflon, BODY, dp, 9))
    bare = ds.bare_tool_coefficient(0.4) / units.IN * 130 * 12 * 200.0    # the 130 ft string in the cake
    assert 10 < one_steel < 1000                           # per centralizer in the cake: hundreds of lbf
    assert nine_steel == pytest.approx(9 * one_steel, rel=1e-12)
    assert nine_teflon == pytest.approx(nine_steel * 0.08 / 0.4, rel=1e-12)  # same area, mu_s ratio
    assert bare > 50 * nine_steel and bare > 1e5           # the bare string: hundreds of thousands


def test_cake_thicker_than_standoff_is_refused():
    with pytest.raises(ParameterError, match="thicker than the stand-off"):
        ds.centralizer_contact_area(Centralizer(units.in_to_m(0.25)), BODY, 8e-3)


def test_cli_draws_figs_11_to_15(tmp_path, capsys):
    assert ds.main(["--out", str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.glob("fig*.png"))
    assert [n[:5] for n in names] == ["fig11", "fig12", "fig13", "fig14", "fig15"]
    assert "1.0603 L_C DP" in capsys.readouterr().out
    assert ds.run(ds.main, ["--out", str(tmp_path), "--cake-mm", "-1"]) == 2


def test_cli_writes_each_figure_s_data_beside_it(tmp_path, capsys):
    import csv
    assert ds.main(["--out", str(tmp_path)]) == 0
    for png in tmp_path.glob("fig*.png"):
        assert png.with_suffix(".csv").exists(), png.name

    def rows(name):
        with (tmp_path / name).open() as handle:
            return list(csv.DictReader(handle))
    # Fig. 11's grid is eq. 10 itself: F_S = 1.06 L_C[in] DP[psi] lbf (mu 0.4, a quarter of 3-3/8 in embedded)
    grid = rows("fig11_sticking_uncoated.csv")
    coefficient = ds.bare_tool_coefficient(0.4) / units.IN
    for row in grid[::997]:
        expected = coefficient * 12 * float(row["contact_length_ft"]) * float(row["differential_pressure_psi"])
        assert float(row["sticking_force_lbf"]) == pytest.approx(expected, rel=1e-12, abs=1e-9)
    # Fig. 14: n centralizers in the cake hold n times one (the areas add), at every pressure
    chart = rows("fig14_sticking_steel_centralizer.csv")
    for row in chart:
        for profile in ("fluted", "elliptical"):
            one = float(row[f"{profile}_1_in_contact_lbf"])
            assert float(row[f"{profile}_9_in_contact_lbf"]) == pytest.approx(9 * one, rel=1e-12, abs=1e-12)
    without_unit = [name for name in chart[0] if not name.endswith(("_lbf", "_psi"))]
    assert not without_unit
