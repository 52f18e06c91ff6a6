"""The steady soft-string planner against closed forms, and its CLI."""

import math

import numpy as np
import pytest

from downhole_dynamics.analysis import soft_string
from downhole_dynamics.analysis.soft_string import WirelinePlan, lockup_depth, plan, tension_profile
from downhole_dynamics import units
from downhole_dynamics.validation import ParameterError
from downhole_dynamics.wellbore import Centreline, Survey
from downhole_dynamics.soft_string import StringSection, soft_string_tension

SIGN = {"run_in": -1.0, "pull_out": 1.0, "static": 0.0}


@pytest.mark.parametrize("method", ["johancsik", "ode"])
@pytest.mark.parametrize("motion", ["run_in", "pull_out", "static"])
def test_straight_inclined_hole(method, motion):
    # T_top = T_bottom + w L (cos a +- mu sin a): exact for both methods (no curvature)
    a, w, length, mu, t_bottom = math.radians(60.0), 120.0, 800.0, 0.3, 2000.0
    c = Centreline(Survey.straight(length, a))
    # the ODE integrates each element adaptively: one element is enough, the recursion uses 10 ft ones
    md, tension, normal = soft_string_tension(c, [StringSection(0.0, length, w, mu)], motion, t_bottom,
                                              method=method, max_element=length if method == "ode" else 3.048)
    expected = t_bottom + w * length * (math.cos(a) + SIGN[motion] * mu * math.sin(a))
    assert tension[0] == pytest.approx(expected, rel=1e-10)
    np.testing.assert_allclose(normal, w * math.sin(a), rtol=1e-9)


def test_weightless_arc_gives_the_capstan_exponential():
    # a horizontal 90 deg turn (azimuth 0 -> 90 at 90 deg inclination), no weight: T_top = T_b exp(-+ mu beta)
    beta, mu, t_bottom = math.pi / 2, 0.3, 1000.0
    c = Centreline(Survey(np.array([0.0, 500.0]), np.radians([90.0, 90.0]), np.radians([0.0, 90.0])))
    errors = []
    for motion, sign in (("run_in", -1.0), ("pull_out", 1.0)):
        exact = t_bottom * math.exp(sign * mu * beta)
        md, ode, _ = soft_string_tension(c, [StringSection(0.0, 500.0, 0.0, mu)], motion, t_bottom, method="ode",
                                         max_element=500.0)
        assert ode[0] == pytest.approx(exact, rel=1e-9)          # ODE rtol 1e-10
        for element in (10.0, 5.0):
            md, jo, _ = soft_string_tension(c, [StringSection(0.0, 500.0, 0.0, mu)], motion, t_bottom,
                                            max_element=element)
            errors.append(abs(jo[0] - exact))
    # Johancsik's element recursion is first order: halving the elements halves the error
    for coarse, fine in zip(errors[0::2], errors[1::2]):
        assert fine == pytest.approx(coarse / 2, rel=0.05)


def _build_section_closed_form(alpha, a_top, a_bottom, radius, w, mu, sign, t_bottom):
    """dT/dalpha = -w R cos a + s (T - w R sin a), s = -sign mu, when tension holds the string on the high side.

    (dT/dmd = -w cos a - sign mu f_n with f_n = T / R - w sin a, and dmd = R dalpha.)
    """
    # particular solution A cos a + B sin a: B - s A = -w R ;  A + s B = s w R
    s = -sign * mu
    matrix = np.array([[-s, 1.0], [-1.0, -s]])
    A, B = np.linalg.solve(matrix, [-w * radius, -s * w * radius])
    particular = lambda a: A * math.cos(a) + B * math.sin(a)
    c = (t_bottom - particular(a_bottom)) * math.exp(-s * a_bottom)
    return particular(alpha) + c * math.exp(s * alpha)


@pytest.mark.parametrize("motion", ["run_in", "pull_out"])
def test_build_section_with_weight(motion):
    # 30 -> 70 deg build at 10 deg/100 ft with a heavy bottom load (tension-dominated contact)
    a_top, a_bottom = math.radians(30.0), math.radians(70.0)
    radius = units.ft_to_m(100.0) / math.radians(10.0)
    length = radius * (a_bottom - a_top)
    w, mu, t_bottom = 50.0, 0.25, 40000.0
    c = Centreline(Survey(np.array([0.0, length]), np.array([a_top, a_bottom]), np.zeros(2)))
    sign = SIGN[motion]
    exact = _build_section_closed_form(a_top, a_top, a_bottom, radius, w, mu, sign, t_bottom)
    assert t_bottom / radius > w                  # the closed form assumes T kappa > w sin a all along
    md, ode, normal = soft_string_tension(c, [StringSection(0.0, length, w, mu)], motion, t_bottom, method="ode",
                                          max_element=length)
    assert ode[0] == pytest.approx(exact, rel=1e-8)
    md, jo, _ = soft_string_tension(c, [StringSection(0.0, length, w, mu)], motion, t_bottom,
                                    max_element=units.ft_to_m(1.0))
    assert jo[0] == pytest.approx(exact, rel=2e-4)    # first-order recursion with 1 ft elements


def test_profiles_and_lockup_in_a_building_hole():
    # vertical, then 4 deg/100 ft build to 90 deg: a heavy tool on a light cable locks up where its
    # inclination passes atan(1 / mu) (tool head tension W (cos a - mu sin a) -> 0)
    survey = Survey.from_field([0, 2000, 4250, 8000], [0, 0, 90, 90], [0, 0, 0, 0])
    c = Centreline(survey)
    mu = 0.35
    string = WirelinePlan.from_field(130.0, 2620.0, mu, cable_weight_lb_ft=0.05, cable_friction=mu)
    profiles = plan(c, units.ft_to_m(3000.0), string)
    assert profiles["pull_out"].surface_tension > profiles["static"].surface_tension > \
        profiles["run_in"].surface_tension
    lockup = lockup_depth(c, string, step=units.ft_to_m(25.0))
    critical = math.degrees(math.atan(1 / mu))                       # 70.7 deg
    md_critical = units.ft_to_m(2000.0 + critical / 4.0 * 100.0)     # where the axis reaches it
    assert lockup is not None
    # the 130 ft tool spans ~5 deg of build: lockup lies between its top and bottom reaching the critical angle
    assert md_critical - units.ft_to_m(10.0) < lockup < md_critical + units.ft_to_m(140.0)
    at = tension_profile(c, lockup, string, "run_in")
    assert at.cable_min_tension == pytest.approx(0.0, abs=units.LBF * 2)


def test_tool_above_surface_is_refused():
    string = WirelinePlan.from_field(130.0, 2620.0, 0.35)
    c = Centreline(Survey.straight(1000.0, 0.5))
    with pytest.raises(ParameterError, match="would stick out above surface"):
        tension_profile(c, units.ft_to_m(100.0), string, "run_in")


def test_cli_writes_profiles(tmp_path, capsys):
    assert soft_string.main(["--thesis", "--depth-ft", "6000", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "profile.csv").read_text().splitlines()
    assert text[0] == "md_ft,run_in_lbf,pull_out_lbf,static_lbf"
    assert (tmp_path / "planner.png").stat().st_size > 0
    assert "lockup" in capsys.readouterr().out


def test_cli_bad_input_is_one_line(tmp_path, capsys):
    code = soft_string.run(soft_string.main, ["--thesis", "--depth-ft", "50", "--out", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--depth-ft 50" in err[0]
