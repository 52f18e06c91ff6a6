"""Wellbore geometry: minimum curvature, frames, the rugose generator, caliper files, clearance envelopes."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from downhole_dynamics import units
from downhole_dynamics.validation import ParameterError
from downhole_dynamics.wellbore import (LOW_SIDE, Centreline, RugoseHoleSpec, Survey, TabulatedHole,
                                        UniformCubicBSpline, clearance_envelope, generate_rugose_hole,
                                        read_caliper_csv, read_survey_csv, thesis_wellbore)


# -- minimum curvature ---------------------------------------------------------------------

def test_straight_inclined_hole_coordinates():
    c = Centreline(Survey.straight(1000.0, math.radians(60.0), azimuth=math.radians(30.0)))
    p = c.position(np.array([1000.0]))[0]
    # exact: horizontal 1000 sin 60 split by azimuth, TVD 1000 cos 60
    np.testing.assert_allclose(p, [1000 * math.sin(math.radians(60)) * math.cos(math.radians(30)),
                                   1000 * math.sin(math.radians(60)) * math.sin(math.radians(30)), 500.0],
                               atol=1e-9)


def test_build_arc_is_a_circle():
    # 0 -> 90 deg over an arc of radius R: the minimum-curvature method is exact for a circular arc
    radius = 300.0
    survey = Survey(np.array([0.0, radius * math.pi / 2]), np.radians([0.0, 90.0]), np.zeros(2))
    c = Centreline(survey)
    md = np.linspace(0.0, radius * math.pi / 2, 7)
    theta = md / radius
    expected = np.stack([radius * (1 - np.cos(theta)), np.zeros_like(theta), radius * np.sin(theta)], axis=1)
    np.testing.assert_allclose(c.position(md), expected, atol=1e-9)
    t, h, r, k_high, k_right, _ = c.frame(md[1:-1])
    np.testing.assert_allclose(k_high, 1.0 / radius, rtol=1e-12)      # build rate, towards the high side
    np.testing.assert_allclose(k_right, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", t, h), 0.0, atol=1e-12)
    assert np.all(h[:, 2] < 0)                                           # high side points up (TVD down)


def test_three_d_survey_matches_integrated_tangent():
    # independent reference: integrate the interpolated unit tangent with adaptive quadrature
    survey = Survey.from_field([0, 500, 1200, 2000, 2600], [0, 12, 35, 61, 58], [0, 40, 75, 120, 140])
    c = Centreline(survey)
    end = survey.md[-1]
    reference = np.array([quad(lambda m, k=k: c.tangent(np.array([m]))[0, k], 0.0, end, limit=200,
                               points=list(survey.md[1:-1]), epsabs=1e-10)[0] for k in range(3)])
    # quadrature of the tangent reproduces the arc positions to its own tolerance
    np.testing.assert_allclose(c.position(np.array([end]))[0], reference, atol=1e-7)
    np.testing.assert_allclose(c.position(survey.md), c.stations, atol=1e-9)


@pytest.mark.parametrize("inc, message", [
    ([0, 10, 181], r"survey.inclination\[2\] = 181 deg: valid range is \[0, 180\] deg"),
    ([0, -5, 20], r"survey.inclination\[1\] = -5 deg: valid range is \[0, 180\] deg"),
])
def test_inclination_outside_0_180_is_refused(inc, message):
    with pytest.raises(ParameterError, match=message):
        Survey.from_field([0, 100, 200], inc, [0, 0, 0])
    with pytest.raises(ParameterError, match=message):
        Survey(np.array([0.0, 100.0, 200.0]), np.radians(inc), np.zeros(3))


def test_non_increasing_depth_is_refused():
    with pytest.raises(ParameterError, match=r"survey.md\[2\] = 100 m: measured depth must increase"):
        Survey(np.array([0.0, 100.0, 100.0]), np.zeros(3), np.zeros(3))


def test_survey_csv(tmp_path):
    path = tmp_path / "survey.csv"
    path.write_text("# test survey\nmd_ft,inclination_deg,azimuth_deg\n0,0,0\n1000,30,45\n2000,60,45\n")
    survey = read_survey_csv(path)
    np.testing.assert_allclose(survey.md, units.ft_to_m(np.array([0, 1000, 2000])))
    np.testing.assert_allclose(np.degrees(survey.inclination), [0, 30, 60])
    path.write_text("md_ft,inclination_deg,azimuth_deg\n0,0,0\n1000,200,45\n")
    with pytest.raises(ParameterError, match=r"survey.csv:3: inclination_deg = 200"):
        read_survey_csv(path)


# -- the rugose generator -------------------------------------------------------------------

def test_rugose_hole_is_reproducible_and_has_the_thesis_layout():
    spec = RugoseHoleSpec.thesis(seed=7)
    a, b = generate_rugose_hole(spec), generate_rugose_hole(spec)
    np.testing.assert_array_equal(a.radii, b.radii)
    assert not np.array_equal(generate_rugose_hole(RugoseHoleSpec.thesis(seed=8)).radii, a.radii)
    r_gauge = units.in_to_m(8.5) / 2
    gauge = a.md < units.ft_to_m(150.0)
    np.testing.assert_allclose(a.radii[gauge], r_gauge, rtol=0, atol=1e-15)      # 150 ft flat section
    rugose = (a.md > units.ft_to_m(150.0)) & (a.md < units.ft_to_m(385.0))
    assert a.radii[rugose].max() == pytest.approx(units.in_to_m(24.0) / 2, abs=1e-12)   # washouts up to 24 in
    assert a.radii.min() >= r_gauge - 1e-15                                          # never tighter than gauge
    tail = a.md > units.ft_to_m(386.0)
    np.testing.assert_allclose(a.radii[tail], r_gauge, atol=1e-15)
    ledges = [f for f in a.features if f["kind"] == "ledge" and f["height"] > units.in_to_m(0.5)]
    assert len(ledges) >= 5
    for ledge in ledges:       # each ledge is a narrowing step of its stated height, cone angle in range
        assert 45.0 <= ledge["angle_deg"] <= 89.0
        before = a.radius(np.array([ledge["md"] - 1e-3]), LOW_SIDE)[0]
        after = a.radius(np.array([ledge["md"] + ledge["height"] / math.tan(math.radians(ledge["angle_deg"]))
                                   + 2 * spec.resolution]), LOW_SIDE)[0]
        assert before - after > 0.5 * ledge["height"]


def test_breakout_makes_the_hole_non_axisymmetric():
    hole = generate_rugose_hole(RugoseHoleSpec.thesis(seed=3, breakout_enlargement=0.8, breakout_angle_deg=90.0))
    md = units.ft_to_m(np.linspace(160, 380, 400))
    sides = hole.radius(md, math.pi / 2)               # breakout direction: full enlargement
    low = hole.radius(md, LOW_SIDE)                    # 90 deg away: enlargement scaled by 0.2
    assert np.all(sides >= low - 1e-12) and np.max(sides - low) > units.in_to_m(1.0)


# -- caliper files --------------------------------------------------------------------------

def test_caliper_csv_diameter_and_multi_arm(tmp_path):
    path = tmp_path / "caliper.csv"
    path.write_text("md_ft,diameter_in\n100,8.5\n100.5,9.5\n101,12\n")
    hole = read_caliper_csv(path)
    np.testing.assert_allclose(hole.radius(units.ft_to_m(np.array([100.5, 100.75]))),
                               units.in_to_m(np.array([4.75, 0.5 * (4.75 + 6.0)])), rtol=1e-12)
    path.write_text("md_m,r1_in,r2_in,r3_in,r4_in\n10,4,5,6,5\n10.1,4,5,6,5\n")
    hole = read_caliper_csv(path)
    # arms equally spaced from the high side: 0, 90, 180, 270 deg; linear in between
    np.testing.assert_allclose(hole.radius(np.full(3, 10.05), np.radians([0, 180, 45])),
                               units.in_to_m(np.array([4, 6, 4.5])), rtol=1e-12)


@pytest.mark.parametrize("text, message", [
    ("md_ft,diameter_in\n100,8.5\n110,9\n", r"caliper.csv:3: gap of 10 ft in the log"),
    ("md_ft,diameter_in\n100,8.5\n100.5,\n", r"caliper.csv:3: diameter_in = '': missing or not a number"),
    ("md_ft,diameter_in\n100,8.5\n100.5,nan\n", r"caliper.csv:3: diameter_in = nan: missing value"),
    ("md_ft,r1_in,r2_in\n100,4,4\n100.5,-1,4\n", r"caliper.csv:3: r1_in = -1: must be > 0"),
    ("md_ft,diameter_in\n100,8.5\n99,9\n", r"caliper.csv:3: md_ft = 99: depth must increase"),
    ("depth,diameter_in\n100,8.5\n", r"first column 'depth' must be the depth"),
])
def test_bad_caliper_is_refused_with_the_line(tmp_path, text, message):
    path = tmp_path / "caliper.csv"
    path.write_text(text)
    with pytest.raises(ParameterError, match=message):
        read_caliper_csv(path)


# -- clearance envelopes and the B-spline ----------------------------------------------------

def test_sphere_envelope_against_a_step_is_the_exact_circle():
    # wall radius r1 above the corner, r2 < r1 below it (a square ledge); a sphere of radius r.
    # Exact in-plane answer: the centre keeps its distance r from the corner (0, r2).
    h, r, r1, r2 = 1e-3, 0.05, 0.2, 0.12
    n, corner = 601, 300
    s = (np.arange(n) - corner) * h
    wall = np.where(np.arange(n) < corner, r1, r2)
    xi = np.arange(-50, 51) * h
    envelope = clearance_envelope(wall, h, xi, np.sqrt(np.maximum(r * r - xi * xi, 0)))
    exact = np.where(s < -r, r1 - r, np.where(s >= 0, r2 - r,
                                              np.minimum(r1 - r, r2 - np.sqrt(np.maximum(r * r - s * s, 0)))))
    np.testing.assert_allclose(envelope, exact, atol=1e-12)


def test_bspline_is_c2_and_reproduces_lines():
    h = 0.01
    x = np.arange(0, 2, h)
    line = UniformCubicBSpline(0.0, h, 3.0 * x - 1.0)
    probe = np.linspace(0.05, 1.9, 37)
    value, d1, d2 = line.evaluate(np.zeros(probe.size, dtype=int), probe)
    np.testing.assert_allclose(value, 3.0 * probe - 1.0, atol=1e-12)
    np.testing.assert_allclose(d1, 3.0, atol=1e-9)
    np.testing.assert_allclose(d2, 0.0, atol=1e-6)
    rough = UniformCubicBSpline(0.0, h, np.random.default_rng(1).standard_normal(x.size))
    # at every interior knot the left interval's cubic at t = 1 equals the right one's at t = 0,
    # in value, slope and curvature (the B-spline is C^2 by construction; this checks the tables)
    a0, a1, a2, a3 = rough.poly.T
    left = (a0 + a1 + a2 + a3, a1 + 2 * a2 + 3 * a3, 2 * a2 + 6 * a3)
    right = (a0, a1, 2 * a2)
    for l, r in zip(left, right):
        np.testing.assert_allclose(l[:-1], r[1:], atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.floats(0.01, 0.2), st.floats(0.0, 0.05))
def test_envelope_in_a_gauge_hole_is_radius_minus_body(r_hole, margin):
    r_body = max(r_hole - margin - 1e-3, 1e-3)
    h = 1e-3
    xi = np.arange(-int(r_body / h), int(r_body / h) + 1) * h
    envelope = clearance_envelope(np.full(200, r_hole), h, xi, np.sqrt(np.maximum(r_body ** 2 - xi ** 2, 0)))
    np.testing.assert_allclose(envelope, r_hole - r_body, atol=1e-12)


def test_thesis_wellbore_is_straight_at_60_degrees():
    w = thesis_wellbore(seed=1)
    assert w.md_bottom == pytest.approx(units.ft_to_m(535.0))
    np.testing.assert_allclose(w.centreline.inclination(np.array([1.0, 100.0])), math.radians(60.0), atol=1e-12)
    assert isinstance(w.hole, TabulatedHole)
