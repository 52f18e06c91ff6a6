"""Rotor-stator physics: exact rolling (KKT = eq. 26), energy, no-slip, the thesis regimes.

Tolerances: identities hold to round-off; integrated quantities to the
integration accuracy (1e-8 default); regime statements are the issue's.
"""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from downhole_dynamics.analysis import whirl
from downhole_dynamics.diagrams.rotor_stator import CONTACT, DEFAULT_EVENT_ACCURACY, build_rotor_stator, load_scenario, run_rotor_stator
from downhole_dynamics.diagrams.simulate import SimulationResults
from reference.rotor_stator_hybrid import Model, rolling_force, simulate
from downhole_dynamics.systems.rotor_stator import STATE_FIELDS, RotorStator
from downhole_dynamics.validation import ParameterError

OMEGA, R = 12.6491, 0.05
TABLE2 = load_scenario()
P = TABLE2.rotor


def rotor_context(state, t, *, eccentricity=None, wrench=np.zeros(6)):
    params = P if eccentricity is None else dataclasses.replace(P, eccentricity=eccentricity)
    rotor = RotorStator(params, rolling_contacts=[(1, R)])
    context = rotor.CreateDefaultContext()
    context.SetTime(t)
    context.SetContinuousState(list(state))
    rotor.GetInputPort("wrench_node1").FixValue(context, np.asarray(wrench, float))
    rotor.GetInputPort("rolling_active").FixValue(context, [1.0])
    return rotor, context


def test_kkt_rolling_force_is_eq26_with_the_physical_sign():
    # a rolling state with rdot = 0 (velocity along e_t), V_rel = 0, no imbalance: the 1x1 KKT
    # solution must be eq. 26 with the torque sign flipped to the physical one
    r, angle, phidot, phi, t = 0.0027, 0.7, 11.0, 3.0, 0.4
    y, z = r * math.cos(angle), r * math.sin(angle)
    speed = -R * phidot                       # Omega r = -R phidot
    state = (y, z, phi, -speed * math.sin(angle), speed * math.cos(angle), phidot)
    rotor, context = rotor_context(state, t, eccentricity=0.0)
    lam = rotor.GetOutputPort("rolling_force").Eval(context)[0]
    m, J, C, K_phi, C_phi = P.mass, P.polar_inertia, P.lateral_damping, P.torsional_stiffness, P.torsional_damping
    whirl_speed = speed / r
    eq26_physical = (C * whirl_speed * r + (m * R / J) * (K_phi * (phi - OMEGA * t) + C_phi * phidot)) / (1 + m * R**2 / J)
    assert lam == pytest.approx(eq26_physical, rel=1e-12)
    # the printed eq. 26 (thesis sign) differs: the torque term enters with the opposite sign
    eq26_printed = (C * whirl_speed * r - (m * R / J) * (K_phi * (phi - OMEGA * t) + C_phi * phidot)) / (1 + m * R**2 / J)
    assert abs(lam - eq26_printed) > 1.0


@settings(max_examples=30, deadline=None)
@given(angle=st.floats(0, 2 * np.pi), r=st.floats(0.0025, 0.003), rdot=st.floats(-0.05, 0.05),
       phidot=st.floats(2, 20), phi=st.floats(-10, 10), t=st.floats(0, 10))
def test_rolling_force_and_no_slip_acceleration_in_general_states(angle, r, rdot, phidot, phi, t):
    # any rolling state (V_rel = 0) with imbalance: lambda equals the reference's closed form
    # (all terms: Omega rdot, imbalance) and the constrained motion keeps dV_rel/dt = 0
    speed = -R * phidot
    e_r, e_t = np.array([math.cos(angle), math.sin(angle)]), np.array([-math.sin(angle), math.cos(angle)])
    y, z = r * e_r
    ydot, zdot = rdot * e_r + speed * e_t
    state = (y, z, phi, ydot, zdot, phidot)
    rotor, context = rotor_context(state, t)
    lam = rotor.GetOutputPort("rolling_force").Eval(context)[0]
    reference = rolling_force(Model(), t, (y, z, phi, ydot, zdot, phidot))
    assert lam == pytest.approx(reference, rel=1e-9, abs=1e-9)
    xdot = rotor.EvalTimeDerivatives(context).CopyToVector()
    # dV_rel/dt = J qdd + Jdot v, Jdot v = -Omega rdot
    v_rel_rate = e_t @ xdot[3:5] + R * xdot[5] - (speed / r) * rdot
    assert abs(v_rel_rate) < 1e-9 * (1 + abs(xdot[3:]).max())


def test_thesis_sign_rotor_refuses_exact_rolling():
    with pytest.raises(ParameterError, match="thesis_torque_sign rotor cannot roll"):
        RotorStator(P, rolling_contacts=[(1, R)], thesis_torque_sign=True)
    with pytest.raises(ParameterError, match="node = 2"):
        RotorStator(P, rolling_contacts=[(2, R)])


def unforced(scenario):
    """Drive off (top end fixed) and no imbalance: a passive system."""
    return dataclasses.replace(scenario, rotor=dataclasses.replace(scenario.rotor, drive_speed=0.0,
                                                                   eccentricity=0.0))


def slip_rate(scenario, res, i):
    """dV_rel/dt of the logged state i in its logged mode, from the diagram's own derivatives."""
    built = build_rotor_stator(scenario)
    context = built.diagram.CreateDefaultContext()
    context.SetTime(res.t[i])
    state = np.array([res[f"rotor.{name}"][i] for name in STATE_FIELDS])
    built.rotor.GetMyMutableContextFromRoot(context).SetContinuousState(state)
    built.contact.set_mode(built.contact.GetMyMutableContextFromRoot(context), str(res.mode_of(CONTACT)[i]))
    y, z, _, ydot, zdot, _ = state
    yddot, zddot, phiddot = built.diagram.EvalTimeDerivatives(context).CopyToVector()[3:6]
    r = math.hypot(y, z)
    e_t = np.array([-z, y]) / r
    whirl_speed, rdot = (y * zdot - z * ydot) / r**2, (y * ydot + z * zdot) / r
    # V_rel = e_t . v + R phidot, de_t/dt = -whirl e_r
    return e_t @ (yddot, zddot) - whirl_speed * rdot + R * phiddot


# Draws that failed the earlier bound |F_t| (1/m + R^2/J) w, which leaves out the torsional
# damping, spring and Coriolis terms of dV_rel/dt, and applied the rolling force, not the
# sliding friction that decelerated the slip, to the first rolling sample (issue 17).
@pytest.mark.slow
@settings(max_examples=5, deadline=None)
@example(mu=0.4, slip=-0.21124434925352642, inward=0.18564220459207392, damping=0.0)
@example(mu=0.4, slip=-0.2892227786084663, inward=0.0585950134024172, damping=0.0)
@example(mu=0.4, slip=7.430860077423107e-05, inward=0.08979267631464288, damping=300.0)
@example(mu=0.05, slip=0.03690121624302767, inward=0.1926785576939652, damping=0.0)
@example(mu=0.4, slip=-0.27040640677227956, inward=0.16037519305692993, damping=0.0)
@given(mu=st.sampled_from([0.05, 0.15, 0.4]), slip=st.floats(-0.3, 0.3), inward=st.floats(0, 0.2),
       damping=st.sampled_from([0.0, 300.0]))
def test_energy_never_rises_and_friction_never_does_positive_work(mu, slip, inward, damping):
    # pressed against the wall, whirling backward at 0.6 m/s with a slip and an inward speed:
    # slides, rolls, separates, hits again depending on the draw
    spin = 12.0
    start = (0.0028, 0.0, 0.0, -inward, -(R * spin - slip), spin)
    scenario = unforced(dataclasses.replace(TABLE2.with_changes(mu=mu, t_final=0.12), initial_state=start))
    scenario = dataclasses.replace(scenario, contact=dataclasses.replace(scenario.contact, contact_damping=damping))
    res = run_rotor_stator(scenario, progress=False, log_period=0.0)
    energy = res["energy.energy"] + res["wall_energy.wall_energy"]
    # per-step increase bounded by the integration accuracy (1e-8 absolute on ~1 J states)
    assert np.max(np.diff(energy)) < 1e-8
    assert energy[-1] < energy[0]

    # Friction power F_t V_rel. Samples are logged at step ends; a mode switch is applied at the
    # start of the step after the isolated crossing, so the sample that ends a sliding interval is
    # the state at the switch: past V_rel = 0 by at most the isolation window w = 0.01 * event
    # accuracy (Drake) times |dV_rel/dt| there (curvature over 1e-8 s adds < 1 %). That sample may
    # show F_t V_rel > 0 of that size; every other sliding sample must show F_t V_rel <= 0 exactly.
    # Rolling then starts from that residual slip, and the stabilized constraint (V_rel' =
    # -beta V_rel) only shrinks it: |V_rel| <= max(1e-6 m/s no-slip bound, slip at the switch).
    window = 0.01 * DEFAULT_EVENT_ACCURACY
    modes = res.mode_of(CONTACT).astype(str)
    v_rel = res[f"{CONTACT}.v_rel"]
    power = res[f"{CONTACT}.friction_power"]
    force = np.abs(res[f"{CONTACT}.tangential_force"])
    sliding = np.char.startswith(modes, "sliding")
    switches_next = np.append(modes[1:] != modes[:-1], False)
    assert np.all(power[sliding & ~switches_next] <= 1e-12)
    for i in np.flatnonzero(sliding & switches_next & (power > 0)):
        assert abs(v_rel[i]) <= 1.01 * window * abs(slip_rate(scenario, res, i)), (res.t[i], v_rel[i])
    rolling = modes == "rolling"
    slip_at_entry = 0.0
    for i in np.flatnonzero(rolling):
        if i > 0 and not rolling[i - 1]:
            slip_at_entry = abs(v_rel[i - 1])
        bound = max(1e-6, slip_at_entry)
        assert abs(v_rel[i]) <= bound, (res.t[i], v_rel[i], bound)
        assert power[i] <= force[i] * bound + 1e-12
    assert np.median(power[sliding]) < 0 if sliding.any() else True


@pytest.mark.parametrize("thesis_sign", [False, True])
def test_only_the_thesis_torque_sign_feeds_energy_into_the_rotor(thesis_sign):
    # passive and without mud damping, pressed and sliding: friction is the only non-conservative
    # force. Physical sign: energy falls; thesis sign (torque -R F_t): it rises.
    start = (0.0028, 0.0, 0.0, 0.0, -0.5, 12.0)
    scenario = unforced(dataclasses.replace(TABLE2.with_changes(mu=0.15, t_final=0.02, thesis_torque_sign=thesis_sign),
                                            initial_state=start))
    scenario = dataclasses.replace(scenario, rotor=dataclasses.replace(scenario.rotor, lateral_damping=0.0,
                                                                       torsional_damping=0.0))
    res = run_rotor_stator(scenario, progress=False)
    energy = res["energy.energy"] + res["wall_energy.wall_energy"]
    change = energy[-1] - energy[0]
    assert (change > 1e-3) if thesis_sign else (change < -1e-3)


W = OMEGA
ROLLS = (0.0029, 0.0, -0.2 * W / 0.6, 0.0, -(R * W - 0.1), W)   # see test_rotor_stator_events.py


def test_no_slip_holds_and_rolling_whirl_is_minus_R_over_r_times_spin():
    scenario = dataclasses.replace(TABLE2.with_changes(mu=0.15, t_final=1.0), initial_state=ROLLS)
    res = run_rotor_stator(scenario, progress=False, log_period=0.0)
    rolling = res.mode_of(CONTACT) == "rolling"
    assert [e.to_mode for e in res.events] == ["rolling"] and rolling[-1]
    v_rel = res[f"{CONTACT}.v_rel"][rolling]
    assert np.max(np.abs(v_rel)) < 1e-6          # the bound
    steady = rolling & (res.t > 0.5)
    theory = whirl.theoretical_rolling_whirl(res[f"{CONTACT}.r"], res[f"{CONTACT}.phidot"], R)[steady]
    np.testing.assert_allclose(res[f"{CONTACT}.whirl_speed"][steady], theory, rtol=0.005)
    # and with the clearance instead of r (eq. 36) the penetration shows: r / R_c - 1 ~ 14 %
    ratio = np.mean(res[f"{CONTACT}.r"][steady]) / scenario.contact.clearance
    assert 1.05 < ratio < 1.3


def test_exact_and_regularized_agree_where_slip_is_large_and_differ_at_rolling():
    exact = dataclasses.replace(TABLE2.with_changes(mu=0.15, t_final=0.1), initial_state=ROLLS)
    smooth = exact.with_changes(friction_model="regularized")
    a = run_rotor_stator(exact, progress=False, log_period=1e-4)
    b = run_rotor_stator(smooth, progress=False, log_period=1e-4)
    assert set(b.mode_of(CONTACT)) == {"contact"}
    late = a.t > 0.05
    # both settle into the same backward whirl (creep of the regularized law is ~1e-5 m/s)
    np.testing.assert_allclose(np.mean(b[f"{CONTACT}.whirl_speed"][b.t > 0.05]),
                               np.mean(a[f"{CONTACT}.whirl_speed"][late]), rtol=1e-3)
    # exact: V_rel = 0; regularized: creeps at V = -tan(pi F_t / (2 mu F_N)) / eps (eq. 17 inverted)
    assert np.max(np.abs(a[f"{CONTACT}.v_rel"][late])) < 1e-6
    v, ft, fn = (b[f"{CONTACT}.{k}"][b.t > 0.05] for k in ("v_rel", "tangential_force", "normal_force"))
    creep = -np.tan(np.pi * ft / (2 * 0.15 * fn)) / 1e4
    np.testing.assert_allclose(v, creep, rtol=0.02, atol=1e-9)
    assert np.median(np.abs(v)) > 10 * np.max(np.abs(a[f"{CONTACT}.v_rel"][late]))


@pytest.mark.slow
def test_mu_0001_settles_into_synchronous_forward_whirl():
    # The rub orbit presses the wall by only ~1 micrometre (F_N ~ 0.5 N), so whether the grazing
    # micro-impacts of 1-6 s end in continuous contact by 10 s is sensitive: this run (default
    # accuracy) does at 6.4 s; the scipy reference at rtol 1e-10 keeps grazing in bursts through
    # 20 s. The synchronous forward whirl itself (whirl/spin within 2 %) holds in both.
    res = run_rotor_stator(TABLE2.with_changes(mu=0.001), progress=False, log_period=1e-3)
    last = whirl.time_fractions(res, CONTACT, t_from=8.0)
    assert last["forward_sliding"] > 0.99         # continuous forward rubbing over the last 2 s
    stats = whirl.whirl_statistics(res, CONTACT, t_from=8.0)
    assert stats["ratio"] == pytest.approx(1.0, abs=0.02)


@pytest.mark.slow
def test_mu_015_develops_backward_whirl_rolling_and_keeps_it():
    res = run_rotor_stator(TABLE2.with_changes(mu=0.15), progress=False, log_period=1e-3)
    starts = [e.t for e in res.events if e.to_mode == "rolling"]
    assert starts and starts[0] < 10.0
    assert not [e for e in res.events if e.from_mode == "rolling"]       # never leaves rolling
    assert whirl.classify_regime(res, CONTACT) == "backward_whirl_rolling"
    assert np.max(np.abs(res[f"{CONTACT}.v_rel"][res.mode_of(CONTACT) == "rolling"])) < 1e-6


@pytest.mark.slow
def test_thesis_sign_mu_015_backward_whirl_with_peaks_beyond_250():
    # The onset ends a chaotic impact transient of ~100 impacts: it moves with the integration
    # accuracy (8.49 s at 1e-7, 7.89 s at 1e-8, 7.834 s at 1e-9) and converges to the scipy
    # reference of the same model, 7.83 s. The thesis reports "about 7.3 s" from its own ode45
    # trajectory; the converged model puts it later, still within the 7-8 s of the thesis figure.
    res = run_rotor_stator(TABLE2.with_changes(mu=0.15, thesis_torque_sign=True), accuracy=1e-9,
                           progress=False, log_period=5e-4)
    onset = whirl.backward_whirl_onset(res, CONTACT)
    _, samples = simulate(Model(torque_sign=-1.0), TABLE2.initial_state, 10.0, sample_dt=5e-4)
    y, z, _, ydot, zdot, _ = samples["state"]
    reference = SimulationResults(t=samples["t"], signals={f"{CONTACT}.whirl_speed": (y * zdot - z * ydot) / (y**2 + z**2)},
                                  events=[], stats={})
    assert onset == pytest.approx(whirl.backward_whirl_onset(reference, CONTACT), abs=0.02)
    assert 7.0 <= onset <= 8.0
    after = res.t > onset
    assert np.min(res[f"{CONTACT}.whirl_speed"][after]) < -250
    assert np.max(res[f"{CONTACT}.phidot"][after]) > 1.7 * OMEGA   # spin swings to ~2x (thesis)
    assert "rolling" not in set(res.mode_of(CONTACT))


@pytest.mark.slow
def test_mu_007_keeps_impacting_with_forward_whirl():
    # Each ~5 ms impact gives a tangential impulse mu F_N dt ~ 0.07 * 10 N * 5 ms: it cannot stop
    # the 0.66 m/s slip before the rotor rebounds, so the whirl stays forward (imbalance-driven)
    res = run_rotor_stator(TABLE2.with_changes(mu=0.07), progress=False, log_period=1e-3)
    assert whirl.classify_regime(res, CONTACT) == "impacts"
    assert "rolling" not in set(res.mode_of(CONTACT))
    last = whirl.time_fractions(res, CONTACT, t_from=8.0)
    assert 0.0 < 1.0 - last["no_contact"] < 0.2       # intermittent contact, mostly in flight
    assert whirl.whirl_statistics(res, CONTACT, t_from=8.0)["ratio"] > 0.9


def test_kinematics_selection_matches_the_rotor_kinematics_port():
    # the fused diagram feeds the contact through a MatrixGain on the state; it must equal kinematics_node1
    from downhole_dynamics.systems.rotor_stator import kinematics_from_state
    rotor = RotorStator(TABLE2.rotor)
    context = rotor.CreateDefaultContext()
    state = np.array([1e-3, -2e-3, 0.7, 0.1, -0.2, 13.0])
    context.SetContinuousState(state)
    rotor.GetInputPort("wrench_node1").FixValue(context, np.zeros(6))
    np.testing.assert_array_equal(kinematics_from_state() @ state,
                                  rotor.GetOutputPort("kinematics_node1").Eval(context))
