"""The dynamic wireline model: limberness, exact stick-slip events, steady tension, energy, bad input.

Reference results: the closed-form stick-slip of a rigid string on a cable
spring (a straight gauge hole decouples the lateral motion), the hand
calculation W (cos a -+ mu sin a) of the thesis (digest 1.1), the soft-string
planner, and the energy balance of the model itself.
"""

import copy
import math
import tomllib

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from downhole_dynamics.analysis.soft_string import WirelinePlan, tension_profile
from downhole_dynamics.diagrams.wireline import build_wireline, load_scenario, parse_scenario, run_wireline, scenario_path
from downhole_dynamics import units
from downhole_dynamics.validation import ParameterError
from downhole_dynamics.wellbore import Centreline, Survey
from downhole_dynamics.wireline import (Centralizer, cantilever_sag, discretize, joint_stiffness_from_limberness,
                                        thesis_tool_string)
from downhole_dynamics.systems import wireline_kernels
from downhole_dynamics.systems.wireline_tool_string import SLIDING_NEGATIVE, SLIDING_POSITIVE, STUCK, WirelineToolString
from downhole_dynamics.systems.wireline_wall_contact import CONTACT_BLOCKS, ENERGY_TERMS


def base_table():
    with scenario_path("thesis_wireline").open("rb") as handle:
        return tomllib.load(handle)


def gauge_table(length_ft=600.0, **run):
    table = copy.deepcopy(base_table())
    table["wellbore"] = {"kind": "gauge", "diameter_in": 8.5, "length_ft": length_ft, "inclination_deg": 60.0}
    table["run"].update(run)
    return table


# -- limberness ------------------------------------------------------------------------------

@pytest.mark.parametrize("segment_ft", [10.0, 20.0])
def test_limberness_100_ft_sags_one_foot_held_at_one_end(segment_ft):
    """The model's own gravity and joint forces, 100 ft of string horizontal, first segment clamped."""
    spec = thesis_tool_string(segment_length=units.ft_to_m(segment_ft))
    sample = dataclass_replace_sections(spec, units.ft_to_m(100.0))
    string = discretize(sample, units.in_to_m(0.25))
    from downhole_dynamics.wellbore import AxisTable, Wellbore, GaugeHole
    wellbore = Wellbore(Survey.straight(200.0, math.pi / 2), GaugeHole(1.0, 0.0, 200.0))
    axis = AxisTable(wellbore, 0.0, 200.0)
    tool = WirelineToolString(string, axis, np.zeros(0, dtype=int))
    n = string.n_nodes

    def lateral(free_y):                 # generalized lateral forces on the free nodes (no wall)
        y = np.concatenate([[0.0, 0.0], free_y])
        x = tool.state_vector(50.0, y, 0.0, np.zeros(n))
        _, gravity_y, _, joint_y, *_ = tool.conservative_forces(x)
        return (gravity_y + joint_y)[2:]

    # the forces are linear in y: the stiffness from unit offsets, then one solve
    f0 = lateral(np.zeros(n - 2))
    stiffness = np.column_stack([lateral(e) - f0 for e in np.eye(n - 2)])
    y = np.linalg.solve(stiffness, -f0)
    np.testing.assert_allclose(lateral(y), 0.0, atol=1e-9 * np.abs(f0).max())
    sag = -y[-1]
    # the calibration target: 1 ft (thesis Fig. 3)
    assert sag == pytest.approx(units.ft_to_m(1.0), rel=1e-9)
    # an Euler-Bernoulli cantilever of EI = k * segment length sags w L^4 / (8 EI): the same order
    weight = units.G0 * string.mass / string.length
    ei = string.joint_stiffness[0] * units.ft_to_m(segment_ft)
    assert 0.5 < sag / (weight * units.ft_to_m(100.0) ** 4 / (8 * ei)) < 1.5


def dataclass_replace_sections(spec, length):
    import dataclasses
    section = dataclasses.replace(spec.sections[0], length=length, mass=spec.sections[0].mass * length / spec.sections[0].length)
    return dataclasses.replace(spec, sections=(section,), knuckle_above=None)


def test_limberness_formula_is_the_cantilever_sum():
    k = joint_stiffness_from_limberness(3.048, 250.0)
    assert cantilever_sag(k, 3.048, 250.0, units.ft_to_m(100.0)) == pytest.approx(units.ft_to_m(1.0), rel=1e-12)


# -- exact stick-slip -------------------------------------------------------------------------

@pytest.mark.slow
def test_stuck_and_released_events_match_the_closed_form():
    """Bare steel string at rest in a straight 60 deg gauge hole, drum lowering at 8,000 ft/h.

    The lateral motion stays in equilibrium (flat wall), so the axial motion is
    exactly m x'' = W_a - T - friction with a cable spring: the string breaks away
    when the cable has slackened by C = mu_s W_n, slides as a harmonic oscillator
    until its speed returns to zero after tau = (2/w)(pi - atan(D w / K v)),
    D = (mu_s - mu_k) W_n, sticks, and repeats.
    """
    table = gauge_table(start="rest", t_final_s=8.0, accuracy=1e-9)
    table["centralizer"] = {"count": 0}
    del table["cable"]["damping_ratio"]
    handles = build_wireline(parse_scenario(table))
    result = run_wireline(handles.scenario, built=handles, progress=False)
    events = [(e.t, e.to_mode) for e in result.sim.events if e.contact == "tool_string"]
    m, k = handles.tool_string.axial_mass, handles.cable.params.stiffness
    v = handles.cable.params.drive_speed
    capacity = result.sim["motion.static_capacity"][0]
    assert capacity == pytest.approx(0.4 * units.G0 * handles.tool_string.string.mass * math.sin(math.pi / 3),
                                     rel=1e-9)
    d = capacity * (0.40 - 0.35) / 0.40
    w = math.sqrt(k / m)
    expected, t, free = [], 0.0, 0.0
    while len(expected) < len(events):
        t_break = t + (capacity - free) / (k * v)
        tau = (2.0 / w) * (math.pi - math.atan(d * w / (k * v)))
        free = capacity - d * (1 - math.cos(w * tau)) + (k * v / w) * math.sin(w * tau)
        assert abs(free) < capacity                                   # it does stick at the stop
        expected += [(t_break, "sliding_positive"), (t_break + tau, "stuck")]
        t = t_break + tau
    assert len(events) >= 5
    assert [e[1] for e in events] == [e[1] for e in expected[:len(events)]]
    # event isolation and integration at accuracy 1e-9: the closed form to 1e-7 s
    np.testing.assert_allclose([e[0] for e in events], [e[0] for e in expected[:len(events)]], atol=1e-7, rtol=0)
    stuck = result.stuck_intervals()
    assert stuck[0][0] == 0.0 and stuck[0][1] == pytest.approx(expected[0][0], abs=1e-7)


# -- steady tension: hand calculation and planner ----------------------------------------------

STEADY_CASES = {
    # name: (overrides, motion, friction on the wall)
    "bare_steel_run_in": ({"centralizer": {"count": 0}}, "run_in", 0.35),
    "teflon_centralizers_run_in": ({}, "run_in", 0.05),
    "coated_run_in": ({"centralizer": {"count": 0}, "tool_string": {"coated": True}}, "run_in", 0.08),
    "bare_steel_pull_out": ({"centralizer": {"count": 0}}, "pull_out", 0.35),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(STEADY_CASES))
def test_gauge_section_tension_equals_hand_calculation_and_planner(case):
    """From rest, the string breaks away, oscillates on the cable and settles to the steady value."""
    overrides, motion, mu = STEADY_CASES[case]
    table = gauge_table(start="rest", t_final_s=20.0, start_nose_md_ft=300.0 if motion == "pull_out" else 140.0)
    from downhole_dynamics.diagrams.wireline import merge_overrides
    table = merge_overrides(table, overrides)
    table["cable"]["direction"] = motion
    table["cable"]["damping_ratio"] = 0.3          # settle within the run; the steady value does not depend on it
    scenario = parse_scenario(table)
    result = run_wireline(scenario, progress=False)
    late = result.t > 12.0
    mean = float(np.mean(result.tension[late]))
    weight = units.G0 * scenario.tool_string.mass
    sign = -1.0 if motion == "run_in" else 1.0
    hand = weight * (math.cos(math.pi / 3) + sign * mu * math.sin(math.pi / 3))
    assert mean == pytest.approx(hand, rel=0.01)                        # the Must-show: within 1 %
    assert np.ptp(result.tension[late]) < 0.01 * hand                    # and it has settled
    # the steady soft-string planner for the same string in the same straight hole
    plan = WirelinePlan(scenario.tool_string.length, weight / scenario.tool_string.length, mu)
    survey = Survey.straight(units.ft_to_m(600.0), math.pi / 3)
    profile = tension_profile(Centreline(survey), float(result.nose_md[-1]), plan, motion)
    assert mean == pytest.approx(profile.head_tension, rel=0.01)


# -- discretization of the body contact -----------------------------------------------------------

def _bare_rugose_summary(spacing_ft):
    scenario = load_scenario("thesis_wireline", {
        "centralizer": {"count": 0}, "cable": {"slack": False},
        "tool_string": {"body_contact_spacing_ft": spacing_ft},
        "run": {"t_final_s": 5.0, "start_nose_md_ft": 250.0}})
    return run_wireline(scenario, progress=False).summary()


@pytest.mark.slow
def test_default_body_contact_spacing_is_converged():
    # The bare steel string slides over the washouts and ledges of the rugose hole on its body spheres.
    # Halving the default spacing must not move the tension (min within 1 %, mean within 0.5 %), while
    # the old 2.5 ft spacing, whose spheres let ledge lips reach the body between them, reads the
    # minimum > 2 % low: so the measure does resolve the discretization.
    default_ft = units.m_to_ft(thesis_tool_string().body_contact_spacing)
    coarse, default, fine = (_bare_rugose_summary(s) for s in (2.5, default_ft, default_ft / 2))
    assert default["min_tension_lbf"] == pytest.approx(fine["min_tension_lbf"], rel=0.01)
    assert default["mean_tension_lbf"] == pytest.approx(fine["mean_tension_lbf"], rel=0.005)
    assert coarse["min_tension_lbf"] < 0.98 * fine["min_tension_lbf"]


# -- energy ------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def rugose_energy_run():
    """3 s onto the ledge where the thesis string hangs up (nose at 264.8 ft): it bounces back, slides
    both ways, sticks; every step logged."""
    scenario = load_scenario("thesis_wireline", {"run": {"t_final_s": 3.0, "start_nose_md_ft": 261.0,
                                                          "accuracy": 1e-5, "log_period_s": 1e-9}})
    return run_wireline(scenario, progress=False)


@pytest.mark.slow
def test_friction_and_contact_never_create_energy(rugose_energy_run):
    r = rugose_energy_run
    # friction power is -mu F_n |v_t| for slipping entries. It can be positive only for an entry inside the
    # +-SLIP_TOLERANCE band around a reversal (F_n <= 1e4 N: 1e4 * 1e-6 = 0.01 W) or from the constraint
    # force of a stuck entry times the drift of its v_t (Baumgarte-held near 1e-5 m/s: 1e4 N * 1e-5 = 0.1 W):
    # tenths of a watt at most, against kilowatts dissipated
    friction = r.power["friction_power"]
    assert np.max(friction) <= 1.0
    positive = float(np.sum(np.maximum(friction[1:], 0.0) * np.diff(r.t)))
    dissipated = float(-np.sum(np.minimum(friction[1:], 0.0) * np.diff(r.t)))
    assert positive < 1e-6 * dissipated
    assert np.max(r.power["contact_damping"]) <= 0.0
    assert np.max(r.power["joint_damping_power"]) <= 0.0
    assert np.max(r.power["cable_damping"]) <= 0.0
    assert np.min(r.power["friction_power"]) < -100.0          # and they do dissipate


@pytest.mark.slow
def test_energy_balance_closes(rugose_energy_run):
    r = rugose_energy_run
    e = r.energy
    total = e["kinetic"] + e["gravity_potential"] + e["joint_energy"] + e["contact_elastic"] + e["cable"]
    p = r.power
    sources = p["drive"] + p["friction_power"] + p["contact_damping"] + p["joint_damping_power"] + p["cable_damping"]
    work = np.concatenate([[0.0], np.cumsum(0.5 * (sources[1:] + sources[:-1]) * np.diff(r.t))])
    imbalance = (total - total[0]) - work
    throughput = float(np.sum(np.abs(sources[1:]) * np.diff(r.t)))
    # trapezoid on the integrator's own steps (second order) against the energy flowing through
    assert np.max(np.abs(imbalance)) < 2e-3 * throughput
    # the window has the hybrid events the balance must survive: stops, reversals, a stuck entry
    modes = {ev.to_mode for ev in r.sim.events if ev.contact == "tool_string"}
    assert {"stuck", "sliding_negative", "sliding_positive"} <= modes
    assert r.sim["motion.slip_reversals"][-1] > 0 and r.sim["motion.stuck_entries"].max() >= 1


@settings(max_examples=25, deadline=None)
@given(st.floats(-0.03, 0.0), st.floats(-2e-3, 2e-3), st.floats(0.0, 30.0), st.floats(-0.5, 0.5),
       st.floats(-0.3, 0.3))
def test_contact_force_is_the_gradient_of_its_energy(y_shift, tilt, md_shift, sdot, ydot):
    """Elastic contact force = -dU/dq (finite differences), damping power <= 0, for random states."""
    contact, x, n = _moved_thesis_state(y_shift, tilt, md_shift, sdot, ydot)
    static = x.copy()
    static[1 + n:] = 0.0
    c = contact.unpacked(static)
    energy = lambda q: contact.contact_energy(contact.evaluate(q))[0]
    h = 1e-7
    for k in [0] + list(range(1, 1 + n)):
        plus, minus = static.copy(), static.copy()
        plus[k] += h
        minus[k] -= h
        dU = (energy(plus) - energy(minus)) / (2 * h)
        force = c["f_s"].sum() if k == 0 else (contact.entry_interp.T @ c["f_y"])[k - 1]
        assert force == pytest.approx(-dU, rel=1e-4, abs=1e-3)
    assert contact.contact_energy(contact.evaluate(x))[1] <= 0.0


@settings(max_examples=25, deadline=None)
@given(st.floats(-0.03, 0.0), st.floats(-2e-3, 2e-3), st.floats(0.0, 30.0), st.floats(-0.5, 0.5),
       st.floats(-0.3, 0.3))
def test_slip_speed_bias_is_its_rate_at_fixed_velocities(y_shift, tilt, md_shift, sdot, ydot):
    """v_t_bias = dv_t/dt moving at constant velocities (central differences along the motion)."""
    # the body entries lie on the knot grid of the envelopes: start between knots
    contact, x, n = _moved_thesis_state(y_shift, tilt, md_shift + 0.4 / _thesis_handles().contact.inv_h, sdot, ydot)
    velocity = np.concatenate([x[1 + n:], np.zeros(1 + n)])   # positions move, velocities stay
    h = 1e-6
    rate = (contact.unpacked(x + h * velocity)["v_t"] - contact.unpacked(x - h * velocity)["v_t"]) / (2 * h)
    bias = contact.unpacked(x)["v_t_bias"]
    # the envelopes are C^2 cubic B-splines: the bias holds their third derivative, which jumps at knots,
    # so entries within 1e-3 of a knot interval of one are left out (a central difference there averages)
    u = contact.u_offset + x[0] * contact.inv_h
    away = np.abs(u - np.round(u)) > 1e-3
    assert away.sum() > 0.5 * away.size
    np.testing.assert_allclose(bias[away], rate[away], rtol=1e-4, atol=1e-6 * (1.0 + np.max(np.abs(rate))))


@settings(max_examples=25, deadline=None)
@given(st.floats(-0.03, 0.0), st.floats(-2e-3, 2e-3), st.floats(0.0, 30.0), st.floats(-0.5, 0.5),
       st.floats(-0.3, 0.3))
@example(0.0, 0.0, 23.0, 0.0, 0.0)          # fuzz seed 1096606400: a wide hole, nothing touched before the press
def test_touching_entries_path_equals_the_all_entries_evaluation(y_shift, tilt, md_shift, sdot, ydot):
    """The derivatives' contact port (touching entries only, as floats) = the numpy evaluation of every entry:
    the forces at every entry, the tangent blocks at touching ones, and the energy sums."""
    contact, x, n = _moved_thesis_state(y_shift, tilt, md_shift, sdot, ydot)
    m = contact.n_entries
    every = contact.evaluate(x)
    touching = contact.evaluate_touching(x)
    full, fast = every["packed"].reshape(-1, m), touching["packed"].reshape(-1, m)
    touches = every["delta"] > 0.0
    assert touches.any() and not touches.all()
    scale = 1.0 + np.abs(full).max(axis=1, keepdims=True)
    np.testing.assert_allclose(fast[:3], full[:3], rtol=0, atol=1e-13 * scale[:3].max())
    np.testing.assert_allclose(fast[3:, touches], full[3:, touches], rtol=1e-12, atol=1e-15)
    assert not fast[3:, ~touches].any()
    np.testing.assert_allclose(contact.contact_energy(touching), contact.contact_energy(every), rtol=1e-12, atol=1e-12)


@pytest.mark.skipif(not wireline_kernels.AVAILABLE, reason="numba not installed")
@settings(max_examples=25, deadline=None)
@given(st.floats(-0.03, 0.0), st.floats(-2e-3, 2e-3), st.floats(0.0, 30.0), st.floats(-0.5, 0.5),
       st.floats(-0.3, 0.3), st.sampled_from([SLIDING_POSITIVE, STUCK, SLIDING_NEGATIVE]), st.integers(0, 2 ** 31))
@example(0.0, 0.0, 23.0, 0.0, 0.0, STUCK, 0)   # fuzz seed 1096606400 (see above)
@example(-0.025390625, -0.001693965155864377, 0.0, 0.0, 0.125, SLIDING_POSITIVE, 1)   # fuzz seed 2598072043
@example(-0.0234375, -0.001992075685332009, 11.5, 0.0, 0.25, SLIDING_POSITIVE, 1)      # fuzz seed 2409476725
@example(-0.025390625, -0.001953125, 1.0, 0.25, 0.25, SLIDING_POSITIVE, 33)            # fuzz seed 3434044238
def test_compiled_kernels_equal_the_numpy_path(y_shift, tilt, md_shift, sdot, ydot, mode, seed):
    """The numba contact port and tool-string derivatives = the numpy path (some entries stuck)."""
    contact, x, n = _moved_thesis_state(y_shift, tilt, md_shift, sdot, ydot)
    tool = _thesis_handles().tool_string
    assert contact.compiled and tool.compiled
    m = contact.n_entries
    packed = np.empty(len(CONTACT_BLOCKS) * m)
    terms, touching = np.empty((5, m)), np.empty(m, dtype=np.intp)
    count = wireline_kernels.touching_kernel(x[0], x[1 + n], x[1:1 + n], x[2 + n:], *contact._kernel_args, packed,
                                             terms, touching)
    contact.compiled = False                 # the numpy path of the same system
    try:
        reference = contact.evaluate_touching(x)
    finally:
        contact.compiled = True
    assert count == reference["pen"].size > 0
    np.testing.assert_allclose(packed, reference["packed"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(terms[:, :count], np.array([reference[k] for k in ENERGY_TERMS]), rtol=1e-12, atol=1e-15)
    entry_state = np.random.default_rng(seed).choice([-1.0, 0.0, 1.0], size=m)
    compiled = tool.derivatives(x, 1500.0, packed, mode, entry_state)
    numpy_path = np.concatenate([x[1 + n:], tool.dynamics(x, 1500.0, packed, mode, entry_state, full=False)["accel"]])
    # the two paths sum in different orders; how far that may move the result is this state's own
    # round-off sensitivity: the numpy path's spread under ~2-ulp noise on its contact input (1e-13 at
    # most states, up to ~1e-2 where the random stuck entries make the constraint solve ill-posed;
    # fuzz seed 2598072043 found such a state, where the paths differed by 4.8e-6)
    noise, spread = np.random.default_rng(0), np.zeros_like(numpy_path)
    for _ in range(8):
        noisy = packed * (1.0 + 4e-16 * noise.standard_normal(packed.size))
        moved = np.concatenate([x[1 + n:], tool.dynamics(x, 1500.0, noisy, mode, entry_state, full=False)["accel"]])
        spread = np.maximum(spread, np.abs(moved - numpy_path))
    # capped at 1e-4 of the scale, so an ill-posed state cannot excuse a wrong kernel (off by O(1) of an
    # entry). The cap must sit above what round-off alone does at the worst states: fuzz seed 3434044238
    # found one where the numpy path's own spread is 1.6e-5 of the scale (the first acceleration, -25,
    # moves by 2^-5 under 2-ulp noise: it is a difference of terms ~1e14 there) and the two paths
    # differ by 2^-6 = 8e-6 of the scale; the 1e-6 cap before failed it. Elsewhere 3e-9 of the scale
    # at most (seeds 2598072043, 2409476725)
    scale = 1.0 + np.abs(numpy_path).max()
    assert np.all(np.abs(compiled - numpy_path) <= np.minimum(10.0 * spread, 1e-4 * scale) + 1e-12 * scale)


@pytest.mark.skipif(not wireline_kernels.AVAILABLE, reason="numba not installed")
@pytest.mark.parametrize("mode", [SLIDING_POSITIVE, STUCK])
def test_fused_derivatives_equal_the_composed_diagram(mode):
    """The tool string computing contact and cable tension in its own derivatives (fuse) gives the composed
    diagram's time derivatives bit for bit, some entries stuck, at a moving, tilted state."""
    scenario = load_scenario("thesis_wireline", {"run": {"t_final_s": 10.0, "start_nose_md_ft": 200.0}})
    composed, fused = build_wireline(scenario, fused=False), build_wireline(scenario, fused=True)
    assert composed.tool_string._fused is None and fused.tool_string._fused is not None
    _, x, n = _moved_thesis_state(-0.004, 5e-4, 3.0, 0.4, 0.1)
    rates = []
    for built in (composed, fused):
        root = built.diagram.CreateDefaultContext()
        root.SetTime(2.5)
        tool = built.tool_string
        context = tool.GetMyMutableContextFromRoot(root)
        context.SetContinuousState(x)
        context.get_mutable_abstract_state(tool.mode_index).set_value(int(mode))
        state = np.ones(tool.n_entries)
        state[::3] = 0.0
        context.get_mutable_abstract_state(tool.entry_state_index).set_value(state)
        rates.append(tool.EvalTimeDerivatives(context).CopyToVector())
    assert np.any(rates[0][1 + n:] != 0.0)
    np.testing.assert_array_equal(rates[1], rates[0])


_HANDLES = {}


def _moved_thesis_state(y_shift, tilt, md_shift, sdot, ydot):
    """(wall contact, state, n_nodes): the thesis string moved, tilted and set moving."""
    handles = _thesis_handles()
    x = handles.initial_state.copy()
    n = handles.tool_string.n_nodes
    x[0] += md_shift
    x[1:1 + n] += y_shift + tilt * np.arange(n)
    x[1 + n] = sdot
    x[2 + n:] = ydot * np.linspace(-1, 1, n)
    # where the hole is wide (about 2 % of the draws) the moved string touches nowhere: press it
    # sideways until its nearest entry is 1 mm into the wall, so the touching path is what is tested
    delta = handles.contact.evaluate(x)["delta"]
    if not (delta > 0.0).any():
        for side in (-1.0, 1.0):
            pressed = x.copy()
            pressed[1:1 + n] += side * (1e-3 - delta.max())
            if (handles.contact.evaluate(pressed)["delta"] > 0.0).any():
                x = pressed
                break
    return handles.contact, x, n


def _thesis_handles():
    if "h" not in _HANDLES:
        scenario = load_scenario("thesis_wireline", {"run": {"t_final_s": 10.0, "start_nose_md_ft": 200.0}})
        _HANDLES["h"] = build_wireline(scenario)
    return _HANDLES["h"]


# -- bad input -----------------------------------------------------------------------------------

def test_centralizer_larger_than_the_gauge_hole_is_refused():
    with pytest.raises(ParameterError, match=r"centralizer OD = 9.375 in: must be < the narrowest hole "
                                             r"diameter 8.5 in"):
        build_wireline(load_scenario("thesis_wireline", {"centralizer": {"standoff_in": 3.0}}))


def test_tool_longer_than_the_hole_is_refused():
    table = gauge_table(length_ft=100.0)
    with pytest.raises(ParameterError, match=r"tool string length 130 ft: must be shorter than the hole \(100 ft\)"):
        build_wireline(parse_scenario(table))


def test_run_past_the_bottom_is_refused():
    with pytest.raises(ParameterError, match=r"run.t_final = 400 s: .* outside the hole"):
        build_wireline(load_scenario("thesis_wireline", {"run": {"t_final_s": 400.0}}))


def test_unknown_scenario_key_is_refused():
    # one error type for every scenario reader (issue 11): ParameterError naming the table and key
    with pytest.raises(ParameterError, match=r"centralizer: unknown key\(s\) colour"):
        load_scenario("thesis_wireline", {"centralizer": {"colour": "red"}})


def test_centralizer_with_impossible_taper_is_refused():
    with pytest.raises(ParameterError, match="too short for two"):
        Centralizer(units.in_to_m(1.5), length=units.in_to_m(4.0))


def test_cable_weight_and_drag_raise_the_surface_tension():
    """5,000 ft of 0.3 lb/ft cable above the head in the straight 60 deg hole, friction 0.2, running in:
    the surface reads the head tension plus w L (cos a - mu sin a) (the soft-string planner of the cable)."""
    table = copy.deepcopy(base_table())
    table["cable"].update({"weight_per_length_lb_ft": 0.3, "friction": 0.2, "depth_ft": 5000.0})
    table["run"].update({"t_final_s": 0.3, "start_nose_md_ft": 250.0})
    handles = build_wireline(parse_scenario(table))
    weight = 0.3 * units.LBF / units.FT * units.ft_to_m(5000.0)
    expected = weight * (math.cos(math.pi / 3) - 0.2 * math.sin(math.pi / 3))
    assert handles.cable.params.surface_offset == pytest.approx(expected, rel=1e-9)
    # a third of the cable's mass moves with the string axially (Rayleigh)
    assert handles.tool_string.axial_mass - handles.tool_string.string.axial_mass == \
        pytest.approx(weight / units.G0 / 3, rel=1e-12)
    result = run_wireline(handles.scenario, built=handles, progress=False)
    np.testing.assert_allclose(result.surface_tension - result.tension, expected, rtol=1e-12)


def test_tension_statistics_of_a_known_signal():
    """Mean, fluctuation (std) and time below a level, on T = 1000 + 300 sin(2 pi t) lbf over 10 periods.

    Exact values: mean 1000 lbf, std 300/sqrt(2) lbf, and T < 850 lbf when sin < -1/2, a third of each
    period: 10/3 s. Trapezoids on 5e-4 s samples are good to ~1e-6 relative for the moments; the time
    below is linear between samples, so each of the 20 crossings costs at most half a sample (5e-3 s).
    """
    import dataclasses
    from downhole_dynamics.diagrams.wireline import WirelineResult
    t = np.linspace(0.0, 10.0, 20001)
    unused = {f.name: None for f in dataclasses.fields(WirelineResult)}
    result = WirelineResult(**{**unused, "t": t, "tension": units.lbf_to_n(1000.0 + 300.0 * np.sin(2 * np.pi * t))})
    assert result.mean_tension_lbf == pytest.approx(1000.0, rel=1e-6)
    assert result.tension_std_lbf == pytest.approx(300.0 / math.sqrt(2.0), rel=1e-5)
    assert result.seconds_below(units.lbf_to_n(850.0)) == pytest.approx(10.0 / 3.0, abs=5e-3)
