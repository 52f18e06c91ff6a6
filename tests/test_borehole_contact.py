"""BoreholeContact: the contact law, its modes' forces, witnesses, validation, chatter handling.

Most tests evaluate the system's outputs at fixed inputs (no integration), so
the expected values are the formulas of the module docstring, to round-off.
"""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from downhole_dynamics.diagrams.rotor_stator import CONTACT, load_scenario, run_rotor_stator
from downhole_dynamics.diagrams.simulate import SimulationError
from downhole_dynamics.friction import FrictionLaw
from downhole_dynamics.guards import NonFiniteError
from downhole_dynamics.validation import ParameterError
from downhole_dynamics.systems.borehole_contact import DIAGNOSTIC_FIELDS, BoreholeContact, BoreholeContactParams

C, R, K = 0.0025, 0.05, 4e5
D = dict(zip(DIAGNOSTIC_FIELDS, range(len(DIAGNOSTIC_FIELDS))))


def make(mode="sliding_positive", kin=(0.0026, 0.0, 0.0, -0.4, 0.0, 12.0, 0.0, 0.0), rolling_force=0.0,
         **params):
    defaults = dict(clearance=C, contact_radius=R, wall_stiffness=K, contact_damping=0.0,
                    friction=FrictionLaw(mu_static=0.2, mu_kinetic=0.15, stribeck_decay=1e3))
    defaults.update(params)
    contact = BoreholeContact(BoreholeContactParams(**defaults), name="pad")
    context = contact.CreateDefaultContext()
    contact.GetInputPort("node_kinematics").FixValue(context, np.asarray(kin, dtype=float))
    contact.GetInputPort("rolling_force").FixValue(context, np.atleast_1d(np.asarray(rolling_force, dtype=float)))
    contact.set_mode(context, mode)
    return contact, context


def outputs(contact, context):
    wrench = contact.GetOutputPort("contact_wrench").Eval(context)
    diagnostics = contact.GetOutputPort("diagnostics").Eval(context)
    return wrench, diagnostics


def geometry(kin):
    y, z, ydot, zdot, phi, phidot, x, xdot = kin
    r = math.hypot(y, z)
    e_r, e_t = np.array([y, z]) / r, np.array([-z, y]) / r
    v_rel = phidot * R + (y * zdot - z * ydot) / r
    rdot = (y * ydot + z * zdot) / r
    return r, e_r, e_t, v_rel, rdot


def test_sliding_force_opposes_slip_and_torque_is_plus_R_Ft():
    kin = (0.0026, 0.0004, 0.01, -0.4, 0.0, 12.0, 0.0, 0.0)
    contact, context = make("sliding_positive", kin)
    wrench, diag = outputs(contact, context)
    r, e_r, e_t, v_rel, rdot = geometry(kin)
    assert v_rel > 0
    normal = K * (r - C)
    mu = 0.15 + 0.05 / (1 + 1e3 * v_rel)        # Stribeck decay of eq. 17 at |V_rel|
    tangential = -mu * normal
    lateral = -normal * e_r + tangential * e_t
    # formulas to round-off
    np.testing.assert_allclose(wrench[1:3], lateral, rtol=1e-12)
    assert wrench[3] == pytest.approx(R * tangential, rel=1e-12)   # physical sign: +F_t R
    assert wrench[0] == 0 and wrench[4] == 0 and wrench[5] == 0
    assert diag[D["normal_force"]] == pytest.approx(normal, rel=1e-12)
    assert diag[D["v_rel"]] == pytest.approx(v_rel, rel=1e-12)
    assert diag[D["friction_power"]] == pytest.approx(tangential * v_rel, rel=1e-12)
    assert diag[D["friction_power"]] < 0


@settings(max_examples=60, deadline=None)
@given(angle=st.floats(0, 2 * np.pi), penetration=st.floats(1e-7, 2e-4),
       velocity=st.tuples(st.floats(-1, 1), st.floats(-1, 1)), spin=st.floats(-30, 30),
       axial=st.sampled_from([0.0, 1e-3, -0.05]), damping=st.sampled_from([0.0, 200.0]))
def test_friction_never_does_positive_work_in_sliding(angle, penetration, velocity, spin, axial, damping):
    r = C + penetration
    kin = (r * math.cos(angle), r * math.sin(angle), velocity[0], velocity[1], 0.0, spin, 0.0, axial)
    _, _, _, v_rel, rdot = geometry(kin)
    if v_rel == 0.0 or K * penetration + damping * rdot <= 0:
        return  # not a sliding state
    mode = "sliding_positive" if v_rel > 0 else "sliding_negative"
    contact, context = make(mode, kin, contact_damping=damping)
    wrench, diag = outputs(contact, context)
    # friction power <= 0 is exact in a consistent sliding mode (round-off only)
    assert diag[D["friction_power"]] <= 1e-15
    # the friction force magnitude is mu(|slip|) F_N, along the 2-D slip (V_rel, xdot)
    slip = math.hypot(v_rel, axial)
    expected = (0.15 + 0.05 / (1 + 1e3 * slip)) * diag[D["normal_force"]]
    assert math.hypot(diag[D["tangential_force"]], diag[D["axial_force"]]) == pytest.approx(expected, rel=1e-9)


def test_axial_friction_opposes_axial_slip_and_bends_the_node():
    kin = (0.0, 0.0026, 0.0, 0.0, 0.0, 0.4, 0.0, 0.02)  # V_rel = 0.4 R = 0.02 m/s, xdot = 0.02 m/s
    contact, context = make("sliding_positive", kin)
    wrench, diag = outputs(contact, context)
    fx, ft = diag[D["axial_force"]], diag[D["tangential_force"]]
    assert fx < 0 and ft < 0 and fx == pytest.approx(ft, rel=1e-12)   # 45 degree slip, force opposite
    # force at the contact point R e_r = (0, 0, R): moment R e_z F_x about y, 0 about z
    assert wrench[0] == pytest.approx(fx)
    assert wrench[4] == pytest.approx(R * fx, rel=1e-12)
    assert wrench[5] == pytest.approx(0.0, abs=1e-15)


def test_rolling_puts_no_tangential_force_in_the_wrench_and_reports_lambda():
    kin = (0.0027, 0.0, 0.0, -0.6, 0.0, 12.0, 0.0, 0.0)
    contact, context = make("rolling", kin, rolling_force=3.5)
    wrench, diag = outputs(contact, context)
    r, e_r, _, _, _ = geometry(kin)
    np.testing.assert_allclose(wrench[1:3], -K * (r - C) * e_r, rtol=1e-12)  # normal force only
    assert wrench[3] == 0.0
    assert diag[D["tangential_force"]] == 3.5 and diag[D["rolling_force"]] == 3.5
    assert contact.GetOutputPort("rolling_active").Eval(context)[0] == 1.0


def test_regularized_law_is_eq17():
    kin = (0.0026, 0.0, 0.0, -0.6, 0.0, 12.0, 0.0, 0.0)
    law = FrictionLaw(mu_static=0.2, mu_kinetic=0.15, stribeck_decay=1e3, regularization_steepness=1e4)
    contact, context = make("contact", kin, friction=law, friction_model="regularized")
    _, diag = outputs(contact, context)
    v_rel = diag[D["v_rel"]]
    expected = -(2 / np.pi) * np.arctan(1e4 * v_rel) * (0.05 / (1 + 1e3 * abs(v_rel)) + 0.15) * diag[D["normal_force"]]
    assert diag[D["tangential_force"]] == pytest.approx(expected, rel=1e-12)
    assert law.regularized_coefficient(v_rel) * diag[D["normal_force"]] == pytest.approx(expected, rel=1e-12)


def test_free_mode_has_no_force_and_the_wall_never_pulls():
    # penetrated but free (separated while moving in with damping): no force, wall energy kept
    kin = (0.00251, 0.0, -0.1, 0.0, 0.0, 12.0, 0.0, 0.0)
    contact, context = make("free", kin, contact_damping=500.0)
    wrench, diag = outputs(contact, context)
    assert np.all(wrench == 0) and diag[D["normal_force"]] == 0
    assert contact.GetOutputPort("wall_energy").Eval(context)[0] == pytest.approx(0.5 * K * 1e-10, rel=1e-9)
    # impact witness: min(r - c, r - c + (d/k) rdot) < 0 here (k (r-c) + d rdot = 4 - 50 < 0)
    assert contact._impact_witness(context) == pytest.approx(1e-5 - 500.0 / K * 0.1, rel=1e-9)


def test_bad_parameters_are_refused_with_field_value_and_range():
    base = dict(clearance=C, contact_radius=R, wall_stiffness=K)
    cases = [(dict(clearance=0.0), r"clearance = 0 m: must be > 0"),
             (dict(clearance=-1e-3), r"clearance = -0.001 m"),
             (dict(wall_stiffness=-1.0), r"wall_stiffness = -1 N/m: must be > 0"),
             (dict(contact_damping=-5.0), r"contact_damping = -5 N\*s/m: must be >= 0"),
             (dict(contact_radius=float("nan")), r"contact_radius = nan m: must be a finite number"),
             (dict(friction_model="smooth"), r"friction_model = 'smooth'")]
    for change, message in cases:
        with pytest.raises(ParameterError, match=message):
            BoreholeContactParams(**{**base, **change})
    with pytest.raises(ParameterError, match=r"mu_static = 0.1: must be >= mu_kinetic = 0.2"):
        FrictionLaw(mu_static=0.1, mu_kinetic=0.2)
    with pytest.raises(ParameterError, match=r"mu_kinetic = 2.5: valid range is \[0, 2\]"):
        FrictionLaw(mu_static=3.0, mu_kinetic=2.5)
    with pytest.raises(ParameterError, match=r"mu_kinetic = -0.1"):
        FrictionLaw.coulomb(-0.1)
    with pytest.raises(ParameterError, match=r"mu_static = nan"):
        FrictionLaw(mu_static=float("nan"), mu_kinetic=0.1)


@settings(max_examples=40, deadline=None)
@given(mu_k=st.floats(-1, 3), extra=st.floats(-0.5, 0.5))
def test_friction_validation_accepts_exactly_the_valid_range(mu_k, extra):
    mu_s = mu_k + extra
    valid = 0 <= mu_k <= 2 and 0 <= mu_s <= 2 and mu_s >= mu_k
    if valid:
        law = FrictionLaw(mu_static=mu_s, mu_kinetic=mu_k)
        assert law.sliding_coefficient(0.0) == pytest.approx(mu_s)  # mu(0) = mu_s: continuous at rolling break
    else:
        with pytest.raises(ParameterError):
            FrictionLaw(mu_static=mu_s, mu_kinetic=mu_k)


def test_nan_kinematics_are_reported_with_the_contact_name():
    contact, context = make("sliding_positive", (np.nan, 0.0, 0.0, 0.0, 0.0, 12.0, 0.0, 0.0))
    with pytest.raises(NonFiniteError, match=r"'pad': non-finite node_kinematics"):
        contact.GetOutputPort("contact_wrench").Eval(context)


def test_nan_initial_state_is_refused_before_the_run():
    scenario = load_scenario()
    with pytest.raises(ParameterError, match=r"initial_state.zdot = nan m/s"):
        dataclasses.replace(scenario, initial_state=(0.0, 0.0, 0.0, 0.0, float("nan"), 12.0))


# A pressed start with mu = 0.3 rolls, slides, then bounces: 3 switches within 10 ms
# between 25 and 36 ms (reference: reference/rotor_stator_hybrid.py).
BURST_START = (2.74e-3, 0.0, 0.0, 0.0, -0.5, 12.6491)


def burst_scenario(**contact_changes):
    scenario = load_scenario().with_changes(mu=0.3, t_final=0.05)
    return dataclasses.replace(scenario, initial_state=BURST_START,
                               contact=dataclasses.replace(scenario.contact, **contact_changes))


def test_chatter_guard_stops_the_run_naming_contact_time_and_modes():
    with pytest.raises(SimulationError) as info:
        run_rotor_stator(burst_scenario(), progress=False, max_events_per_second=300, chatter_window_s=0.01)
    message = str(info.value)
    assert f"contact '{CONTACT}' chatters" in message and "t = " in message and "->" in message
    assert info.value.results.status == "stopped"


def test_chatter_fallback_switches_to_the_regularized_law_and_is_reported():
    scenario = burst_scenario(chatter_fallback="regularized", chatter_max_events=2, chatter_window=0.01)
    res = run_rotor_stator(scenario, progress=False)
    assert res.status == "completed"
    assert len(res.fallbacks) == 1 and f"contact '{CONTACT}'" in res.fallbacks[0]
    assert "regularized law" in res.fallbacks[0]
    switch = float(res.fallbacks[0].split("before t = ")[1].split(" s")[0])
    later = res.mode_of(CONTACT)[res.t > switch + 1e-6]  # samples after the switch was applied
    assert set(later) <= {"free", "contact"}      # no exact friction modes after the fallback
    assert "contact" in set(later)


def test_step_hints_keep_event_times_and_cut_the_isolation_cost(monkeypatch):
    # simulate() lets systems bound the next step (max_step_hint); the contact asks for
    # STEP_HINT_FRACTION of the predicted time to impact or separation. Same events to the isolation window, fewer evaluations.
    scenario = load_scenario().with_changes(mu=0.15, t_final=0.9)
    hinted = run_rotor_stator(scenario, progress=False)
    # no hint (None), not a deleted method: isinstance(StepHints) is cached per class; _step_hint
    # is what both max_step_hint and step_report (the one simulate() calls) return
    monkeypatch.setattr(BoreholeContact, "_step_hint", lambda self, g, mode: None)
    plain = run_rotor_stator(scenario, progress=False)
    assert [e.to_mode for e in hinted.events] == [e.to_mode for e in plain.events]
    # different steps, different integration error (accuracy 1e-7): the first impact agrees to
    # ~1e-8 s, the (grazing, ill-conditioned) separation to ~1e-6 s; later impacts amplify it
    assert abs(hinted.events[0].t - plain.events[0].t) < 1e-7
    assert abs(hinted.events[1].t - plain.events[1].t) < 1e-6
    assert hinted.stats["derivative_evaluations"] < plain.stats["derivative_evaluations"]


@pytest.mark.parametrize("mode", ["free", "sliding_positive", "sliding_negative", "rolling", "contact"])
def test_wrench_function_is_the_contact_wrench_port(mode):
    # wrench() is what a structure that evaluates its contacts itself (TimoshenkoBHA fused_contacts) calls
    kin = (0.0026, 0.0004, 0.01, -0.4, 0.0, 12.0, 0.0, 0.003)
    contact, context = make(mode, kin)
    port = contact.GetOutputPort("contact_wrench").Eval(context)
    y, z, ydot, zdot, _, phidot, _, xdot = kin
    values = contact.wrench(y, z, ydot, zdot, phidot, xdot, contact.mode(context))
    if mode == "free":
        assert values is None and not np.any(port)
    else:
        np.testing.assert_array_equal(np.array(values), port)
        assert np.any(port[1:3])
    assert contact.GetOutputPort("mode_code").Eval(context)[0] == contact.mode(context)


def test_slip_stop_speed_stops_the_2d_slip_and_leaves_the_1d_guard_alone():
    # node at (0, 0.0026); V_rel = phidot R + whirl r; a slip of (3e-7, 4e-7) m/s, |s| = 5e-7
    v_s = 1e-6
    kin = (0.0, 0.0026, 0.0, 0.0, 0.0, 3e-7 / R, 0.0, 4e-7)
    contact, context = make("sliding_positive", kin, slip_stop_speed=v_s)
    assert contact.guard_values(context)["SlipStopsGuard"] == pytest.approx(5e-7 - v_s, rel=1e-9)
    # sliding axially (xdot >> v_s) the guard is V_rel: the tangential slip reverses as today
    kin_axial = (0.0, 0.0026, 0.0, 0.0, 0.0, 3e-7 / R, 0.0, 1e-3)
    contact, context = make("sliding_positive", kin_axial, slip_stop_speed=v_s)
    assert contact.guard_values(context)["SlipStopsGuard"] == pytest.approx(3e-7, rel=1e-9)
    # a lateral-only structure (xdot = 0) and the default keep the 1-D guard sign V_rel
    kin_1d = (0.0, 0.0026, 0.0, 0.0, 0.0, 3e-7 / R, 0.0, 0.0)
    contact, context = make("sliding_positive", kin_1d, slip_stop_speed=v_s)
    assert contact.guard_values(context)["SlipStopsGuard"] == pytest.approx(3e-7, rel=1e-9)
    contact, context = make("sliding_positive", kin)
    assert contact.guard_values(context)["SlipStopsGuard"] == pytest.approx(3e-7, rel=1e-9)


@pytest.mark.parametrize("rolling_force, expected", [(10.0, "rolling"), (30.0, "sliding_negative"),
                                                     (-30.0, "sliding_positive")])
def test_slip_stop_speed_rolls_if_static_friction_holds_else_slides_against_lambda(rolling_force, expected):
    # F_N = K (r - C) = 40 N, mu_s F_N = 8 N; lambda is the structure's force on top of the
    # contact's own friction, so the total to roll is lambda + F_t (F_t ~ -mu F_N 3/5 here)
    kin = (0.0, 0.0026, 0.0, 0.0, 0.0, 3e-7 / R, 0.0, 4e-7)
    contact, context = make("sliding_positive", kin, rolling_force=rolling_force, slip_stop_speed=1e-6)
    total = contact._rolling_force(context)
    assert (abs(total) <= 0.2 * 40.0) == (expected == "rolling")
    contact._on_slip_stops(context, None, context.get_mutable_state())
    assert contact.get_modes(context)["pad"] == expected


@pytest.mark.parametrize("axial_stick", [False, True])
def test_step_report_is_get_modes_guard_values_and_max_step_hint_at_every_input(axial_stick):
    # simulate() calls step_report once per step instead of the three members: it must return
    # exactly what they return, in every mode, also after the kinematics input changes (the
    # contact keeps its last geometry by the values it came from; a changed input is new values)
    params = dict(slip_stop_speed=1e-6, axial_stick=True) if axial_stick else {}
    contact, context = make("free", rolling_force=(4.0, -1.0) if axial_stick else 4.0, contact_damping=300.0,
                            **params)
    inputs = [(0.0026, 0.0, 0.01, -0.4, 0.0, 12.0, 0.0, 0.0),      # pressed, moving inward
              (0.0024, 0.0007, -0.02, 0.3, 0.0, -8.0, 0.0, 2e-3),  # clear of the wall, closing
              (0.0, 0.00255, 0.0, 0.0, 0.0, 3e-7 / R, 0.0, 4e-7)]   # pressed, slip below v_s
    for kin in inputs:
        contact.GetInputPort("node_kinematics").FixValue(context, np.asarray(kin, dtype=float))
        for mode in ("free", "sliding_positive", "sliding_negative", "rolling", "contact"):
            contact.set_mode(context, mode)
            held_cases = [(), (0.6, 0.8)] if axial_stick and mode.startswith("sliding") else [()]
            for held in held_cases:
                contact.set_held_direction(context, held)
                modes, guards, hint = contact.step_report(context)
                assert modes == contact.get_modes(context) == {"pad": mode}
                assert guards == contact.guard_values(context)
                assert hint == contact.max_step_hint(context)
                assert contact.step_report(context, False) == (modes, None, hint)
        # the geometry follows the input: r and V_rel of the diagnostics are this input's
        r, _, _, v_rel, _ = geometry(kin)
        diagnostics = contact.GetOutputPort("diagnostics").Eval(context)
        assert diagnostics[D["r"]] == pytest.approx(r, rel=1e-12)
        assert diagnostics[D["v_rel"]] == pytest.approx(v_rel, rel=1e-9, abs=1e-15)
