"""Rolling as a 2-D stick (BoreholeContact ``axial_stick``, TimoshenkoBHA rolling contacts with
the axial row): the contact point sticks tangentially (V_rel = 0) and axially (the node's
xdot = 0), lambda = (lambda_t, lambda_x), the stick breaks at |lambda| = mu_s F_N; the 2-D slip
stops through a held slip direction below ``slip_stop_speed`` (a guard that changes sign).

Facts checked: a closed-form case (an axial load ramp at the contact point of a BHA held
against the wall: the multiplier is the load, the stick breaks at mu_s F_N / Fdot); the
contact's mode logic for the 2-D slip; the fused FEM drillstring equals the composed one with
held directions; the node-6 stabilizer of Table 6 rolls with both slips at the accuracy.
"""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import AffineSystem, ConstantVectorSource, Integrator

from downhole_dynamics.bha import thesis_bha
from downhole_dynamics.conventions import AXIAL, DOFS_PER_NODE, LAT_Y, LAT_Z, SPIN, TILT_Z
from downhole_dynamics.diagrams.bha_whirl import TABLE6_FRICTION
from downhole_dynamics.diagrams.drillstring import build_fem_drillstring, load_drillstring_scenario, run_drillstring
from downhole_dynamics.diagrams.simulate import simulate
from downhole_dynamics.fem import assemble
from downhole_dynamics.systems.borehole_contact import (BoreholeContact, BoreholeContactParams, ROLLING,
                                                         SLIDING_NEGATIVE, SLIDING_POSITIVE)
from downhole_dynamics.systems.timoshenko_bha import TimoshenkoBHA
from downhole_dynamics.validation import ParameterError


def _axial_ramp_diagram(penetration, load_rate, slip_release_speed=0.0, slip_hold_speed=0.0,
                        tangential_load=0.0):
    """The thesis BHA (no springs, gravity or imbalance) translated rigidly by c + penetration
    along y, so the node-6 stabilizer presses the wall with F_N = k penetration; a lateral force
    F_N at node 6 balances the wall (everything at rest), and an axial force F = load_rate t acts
    at the contact point (Fx with Mz = -R Fx, as the contact's own axial friction), and a
    constant ``tangential_load`` F_t there too (Fz with the spin torque R F_t: e_t = e_z)."""
    bha_desc = thesis_bha().with_changes(springs=())
    model = assemble(bha_desc)
    R, c = bha_desc.contact_radius(6)
    k = bha_desc.wellbore.wall_stiffness
    builder = DiagramBuilder()
    contact = builder.AddSystem(BoreholeContact(
        BoreholeContactParams(clearance=c, contact_radius=R, wall_stiffness=k, friction=TABLE6_FRICTION,
                              slip_stop_speed=3e-7, axial_stick=True, slip_release_speed=slip_release_speed,
                              slip_hold_speed=slip_hold_speed),
        name="stabilizer_node6"))
    bha = builder.AddSystem(TimoshenkoBHA(model, attachment_nodes=[6], rolling_contacts=[(6, R, True)],
                                          include_imbalance=False))
    bha.set_name("bha")
    base = DOFS_PER_NODE * (model.node_of(6) - 1)
    push = np.zeros(model.n_phys)
    push[base + LAT_Y] = k * penetration
    push[base + LAT_Z] = tangential_load
    push[base + SPIN] = R * tangential_load
    at_contact_point = np.zeros((model.n_phys, 1))
    at_contact_point[base + AXIAL, 0] = 1.0
    at_contact_point[base + TILT_Z, 0] = -R        # Mz = -R e_y Fx with e_y = 1
    ramp = builder.AddSystem(Integrator(1))
    builder.Connect(builder.AddSystem(ConstantVectorSource([load_rate])).get_output_port(), ramp.get_input_port())
    loads = builder.AddSystem(AffineSystem(D=at_contact_point, y0=push))
    builder.Connect(ramp.get_output_port(), loads.get_input_port())
    builder.Connect(loads.get_output_port(), bha.GetInputPort("nodal_forces"))
    builder.Connect(bha.GetOutputPort("kinematics_node6"), contact.GetInputPort("node_kinematics"))
    builder.Connect(contact.GetOutputPort("contact_wrench"), bha.GetInputPort("wrench_node6"))
    builder.Connect(contact.GetOutputPort("rolling_active"), bha.GetInputPort("rolling_active"))
    builder.Connect(bha.GetOutputPort("rolling_force"), contact.GetInputPort("rolling_force"))
    diagram = builder.Build()

    def setup(root):
        u = np.zeros(model.n_phys)
        u[LAT_Y::DOFS_PER_NODE] = c + penetration       # a rigid translation: K u = 0
        bha.set_state(bha.GetMyContextFromRoot(root), u, np.zeros(model.n))
    return diagram, bha, contact, setup, k * penetration


def test_axial_load_is_held_by_the_2d_stick_until_mu_s_fn_then_it_slides():
    """Below mu_s F_N the contact point stays stuck axially and lambda_x is the load (the force
    enters at the contact point, the structure stays at rest); the stick breaks when the load
    reaches mu_s F_N, at t* = mu_s F_N / Fdot, and the node then slides along the load."""
    t_break = 0.01
    penetration = 1e-4
    mu_s = TABLE6_FRICTION.mu_static
    normal = 2e8 * penetration
    diagram, bha, contact, setup, normal = _axial_ramp_diagram(penetration, mu_s * normal / t_break)
    load_rate = mu_s * normal / t_break
    res = simulate(diagram, 1.5 * t_break, set_initial_conditions=setup, integrator="runge_kutta5",
                   accuracy=1e-8, event_accuracy=1e-10, max_step_size=1e-3,
                   log={"lam": bha.GetOutputPort("rolling_force"), "k": bha.GetOutputPort("kinematics_node6"),
                        "c": contact.GetOutputPort("diagnostics")}, log_period=0.0)
    first = res.events[0]
    assert (first.from_mode, first.contact) == ("rolling", "stabilizer_node6")
    assert first.to_mode in ("sliding_positive", "sliding_negative")
    assert first.t == pytest.approx(t_break, abs=1e-8)      # event isolation 1e-10 of 0.01 s: 1e-12 s
    stuck = res.t < first.t
    assert stuck.sum() > 5
    load = load_rate * res.t[stuck]
    lam_t, lam_x = res["lam"][stuck].T
    np.testing.assert_allclose(lam_x, -load, rtol=1e-9, atol=1e-9 * normal)
    assert np.max(np.abs(lam_t)) < 1e-9 * normal
    assert np.max(np.abs(res["k"][stuck][:, 7])) < 1e-12      # xdot: the node does not move
    np.testing.assert_allclose(res["c.normal_force"][stuck], normal, rtol=1e-9)
    after = res.t > first.t + 1e-3
    assert np.all(res["k"][after][:, 7] > 0)                   # it slides along the load


def _contact(mode, kin, lam=(0.0, 0.0), v_s=1e-6, held=(), v_r=0.0):
    contact = BoreholeContact(BoreholeContactParams(clearance=0.0025, contact_radius=0.1, wall_stiffness=1e7,
                                                    friction=TABLE6_FRICTION, slip_stop_speed=v_s,
                                                    axial_stick=True, slip_release_speed=v_r))
    context = contact.CreateDefaultContext()
    contact.GetInputPort("node_kinematics").FixValue(context, list(kin))
    contact.GetInputPort("rolling_force").FixValue(context, list(lam))
    contact.set_mode(context, mode)
    if held:
        contact.set_held_direction(context, held)
    return contact, context


def _kin(v_rel, xdot, r=0.0026):
    # (y, z, ydot, zdot, phi, phidot, x, xdot) with whirl 0: V_rel = R phidot
    return (r, 0.0, 0.0, 0.0, 0.0, v_rel / 0.1, 0.0, xdot)


def _fire(contact, context, name):
    """Run the update of the active witness ``name`` in place: the new (mode, held)."""
    assert name in contact.guard_values(context)          # an active guard of this mode
    handler = {"SlipStopsGuard": (contact._on_held_slip_stops if contact.held_direction(context)
                                  else contact._on_slip_stops),
               "SlipGrowsGuard": contact._on_slip_grows,
               "RollingBreaksGuard": contact._on_rolling_breaks}[name]
    handler(context, None, context.get_mutable_state())
    return contact.mode(context), contact.held_direction(context)


def test_the_2d_slip_stop_holds_the_slip_direction_and_stops_on_a_sign_change():
    v_s = 1e-6
    # free-direction sliding: SlipStopsGuard = min(V_rel along the mode, |s| - v_s)
    contact, context = _contact("sliding_positive", _kin(3e-6, 4e-6), v_s=v_s)
    assert contact.guard_values(context)["SlipStopsGuard"] == pytest.approx(3e-6)
    contact, context = _contact("sliding_positive", _kin(3e-6, -4e-6), v_s=0.5 * v_s)
    assert contact.guard_values(context)["SlipStopsGuard"] == pytest.approx(3e-6)
    contact, context = _contact("sliding_positive", _kin(3e-6, -4e-6), v_s=3 * v_s)
    assert contact.guard_values(context)["SlipStopsGuard"] == pytest.approx(2e-6)
    # |s| at v_s: the slip direction is held, friction -mu F_N s/|s| goes on continuously
    contact, context = _contact("sliding_positive", _kin(0.6e-6, 0.8e-6), v_s=v_s)
    wrench_before = contact.GetOutputPort("contact_wrench").Eval(context)
    mode, held = _fire(contact, context, "SlipStopsGuard")
    assert mode == SLIDING_POSITIVE and held == pytest.approx((0.6, 0.8))
    np.testing.assert_allclose(contact.GetOutputPort("contact_wrench").Eval(context), wrench_before, rtol=1e-12)
    # held: the stop guard is the slip along the held direction (it changes sign at the stop),
    # SlipGrowsGuard 2 v_s - |s|
    assert contact.guard_values(context) == pytest.approx(
        {"SeparationGuard": 1e-4, "SlipStopsGuard": 1e-6, "SlipGrowsGuard": 1e-6})
    # V_rel crossing zero with the axial slip going on is no stop: the other sliding mode
    contact, context = _contact("sliding_positive", _kin(0.0, -1e-3), v_s=v_s)
    assert _fire(contact, context, "SlipStopsGuard") == (SLIDING_NEGATIVE, ())


@pytest.mark.parametrize("lam, expected_mode, expected_held", [
    ((30.0, 40.0), ROLLING, ()),                     # |lambda| = 50 N < mu_s F_N = 0.24 * 1000 N
    ((-180.0, 240.0), SLIDING_POSITIVE, (0.6, -0.8)),   # 300 N > 240 N: slip against lambda
])
def test_a_held_stop_sticks_if_mu_s_fn_holds_it_else_slides_against_lambda(lam, expected_mode, expected_held):
    # F_N = 1e7 * 1e-4 = 1000 N; the contact's own held friction adds to the structure's trial
    # force: give the structure's lambda net of it (lambda_total = extra + own friction)
    contact, context = _contact("sliding_positive", _kin(0.0, 0.0), held=(1.0, 0.0))
    own = contact._rolling_force_2d(context)
    contact.GetInputPort("rolling_force").FixValue(context, [lam[0] - own[0], lam[1] - own[1]])
    assert contact._rolling_force_2d(context) == pytest.approx(lam)
    mode, held = _fire(contact, context, "SlipStopsGuard")
    assert mode == expected_mode
    assert held == pytest.approx(expected_held)


def test_rolling_breaks_on_the_2d_multiplier():
    contact, context = _contact("rolling", _kin(0.0, 0.0), lam=(144.0, 192.0))    # |lambda| = 240 = mu_s F_N
    assert contact.guard_values(context)["RollingBreaksGuard"] == pytest.approx(0.0, abs=1e-9)
    contact.GetInputPort("rolling_force").FixValue(context, [100.0, 0.0])
    assert contact.guard_values(context)["RollingBreaksGuard"] == pytest.approx(140.0)
    contact.GetInputPort("rolling_force").FixValue(context, [0.0, -300.0])
    wrench = contact.GetOutputPort("contact_wrench").Eval(context)
    assert wrench[0] == 0.0 and wrench[3] == 0.0        # while rolling the structure holds both
    mode, held = _fire(contact, context, "RollingBreaksGuard")
    assert held == pytest.approx((0.0, 1.0))            # the slip starts against lambda
    # friction saturates along lambda: -mu_s F_N held = (0, -240 N) at zero slip
    wrench = contact.GetOutputPort("contact_wrench").Eval(context)
    assert wrench[0] == pytest.approx(-240.0) and wrench[3] == pytest.approx(0.0)


def test_axial_stick_needs_a_slip_stop_speed():
    with pytest.raises(ParameterError, match="slip_stop_speed"):
        BoreholeContactParams(clearance=0.01, contact_radius=0.1, wall_stiffness=1e7, axial_stick=True)


def test_fused_drillstring_with_held_slip_directions_has_the_composed_dynamics():
    """As tests/test_drillstring_fem.py's fused check, with the bit gauge and the node-6
    stabilizer sliding with held slip directions (the fused BHA reads them on
    contact_slip_directions), the top stabilizer rolling. Without the dwelling bit, so that the
    bit gauge is a 2-D stick contact too (with it, the gauge is a 1-D one: build_fem_drillstring)."""
    table6 = load_drillstring_scenario("thesis_table6")
    R6, c6 = table6.bha.contact_radius(6)
    lateral = {7: (c6 + 1e-4, 5e-4, 0.0, 0.01), 6: (1e-4, c6 + 1e-4, -0.01, 0.0), 1: (0.0, -(c6 + 1e-5), 0.02, 0.0)}
    out = []
    for fused in (False, True):
        built = build_fem_drillstring(table6, fused=fused, dwelling=False)
        context = built.diagram.CreateDefaultContext()
        built.initial_conditions(lateral)(context)
        for node, mode, held in ((7, "sliding_negative", (-0.6, 0.8)), (6, "sliding_positive", (0.8, -0.6)),
                                 (1, "rolling", ())):
            contact = built.contacts[node]
            sub = contact.GetMyContextFromRoot(context)
            contact.set_mode(sub, mode)
            if held:
                contact.set_held_direction(sub, held)
        out.append((built.diagram.EvalTimeDerivatives(context).CopyToVector(),
                    built.bha.GetOutputPort("rolling_force").Eval(built.bha.GetMyContextFromRoot(context))))
    (xdot_c, lam_c), (xdot_f, lam_f) = out
    np.testing.assert_allclose(xdot_f, xdot_c, rtol=1e-12, atol=1e-12 * np.max(np.abs(xdot_c)))
    np.testing.assert_allclose(lam_f, lam_c, rtol=1e-12, atol=1e-9)
    assert lam_c.size == 2 * len(table6.contact_nodes)          # (lambda_t, lambda_x) per contact
    assert np.max(np.abs(lam_c)) > 1e3


@pytest.mark.slow
def test_node6_stabilizer_rolls_with_both_slips_at_the_accuracy():
    """Table 6, the node-6 stabilizer started rolling against the wall (as
    test_drillstring_fem's rolling test): while it rolls, |V_rel| and the axial slip |xdot| stay
    below the integrator's velocity accuracy (1e-7 m/s; the stick is held by the KKT rows, no
    damper), and from the step after the stick starts (the BHA projects its velocities onto the
    rolling rows there) below a tenth of it: what is left is the drift of the 100/s
    constraint stabilization within the error-controlled steps."""
    table6 = load_drillstring_scenario("thesis_table6")
    R, c = table6.bha.contact_radius(6)
    lateral = {6: (c + 2.5e-3, 0.0, 0.0, -R * table6.speed)}
    res = run_drillstring(table6, t_final=0.008, progress=False, log_period=0.0, lateral=lateral)
    rolling = res.mode_of("stabilizer_node6") == "rolling"
    assert rolling.sum() > 20, res.events[:5]
    assert np.max(np.abs(res["stabilizer_node6.v_rel"][rolling])) <= table6.accuracy
    assert np.max(np.abs(res["nodes.n6.xdot"][rolling])) <= table6.accuracy
    after_first_step = rolling & np.concatenate([[False], rolling[:-1]])
    assert after_first_step.sum() > 10
    assert np.max(np.abs(res["stabilizer_node6.v_rel"][after_first_step])) <= 0.1 * table6.accuracy
    assert np.max(np.abs(res["nodes.n6.xdot"][after_first_step])) <= 0.1 * table6.accuracy


def test_a_held_slip_direction_is_released_at_the_release_speed():
    """``slip_release_speed`` v_r: held, SlipGrowsGuard is v_r - |s| (default 2 v_s); it releases
    there (friction against the slip's own direction again, the mode by the sign of V_rel);
    v_r below 2 v_s would leave no hysteresis between the hold (at v_s) and its release."""
    v_s, v_r = 1e-6, 1e-5
    contact, context = _contact("sliding_positive", _kin(3e-6, 4e-6), v_s=v_s, v_r=v_r, held=(0.6, 0.8))
    assert contact.guard_values(context)["SlipGrowsGuard"] == pytest.approx(v_r - 5e-6)
    contact, context = _contact("sliding_positive", _kin(-6e-6, 8e-6), v_s=v_s, v_r=v_r, held=(0.6, 0.8))
    assert contact.guard_values(context)["SlipGrowsGuard"] == pytest.approx(0.0, abs=1e-18)
    assert _fire(contact, context, "SlipGrowsGuard") == (SLIDING_NEGATIVE, ())
    contact, context = _contact("sliding_positive", _kin(3e-6, 4e-6), v_s=v_s, held=(0.6, 0.8))
    assert contact.guard_values(context)["SlipGrowsGuard"] == pytest.approx(2 * v_s - 5e-6)
    with pytest.raises(ParameterError, match="slip_release_speed"):
        BoreholeContactParams(clearance=0.01, contact_radius=0.1, wall_stiffness=1e7, axial_stick=True,
                              slip_stop_speed=v_s, slip_release_speed=1.5 * v_s)


def test_a_later_release_leaves_a_slip_along_a_fixed_load_direction_unchanged():
    """The axial ramp past mu_s F_N: the stick breaks and the node slides along the load, the
    slip direction fixed by it (axial, V_rel = 0). The direction held from the break is then the
    slip's own, so holding it up to v_r = 10 v_s (the FEM drillstring's) or 100 v_s instead of
    2 v_s changes nothing the integrator resolves: the break at the same time (to the event
    window, 1e-12 s), and 2 ms later the axial slip and position agree at the run's accuracy
    (1e-8 m/s; 1e-8 m/s x 2 ms)."""
    t_break, penetration = 0.01, 1e-4
    normal = 2e8 * penetration
    load_rate = TABLE6_FRICTION.mu_static * normal / t_break
    ends = []
    for release in (0.0, 10 * 3e-7, 100 * 3e-7):
        diagram, bha, contact, setup, _ = _axial_ramp_diagram(penetration, load_rate, slip_release_speed=release)
        res = simulate(diagram, 1.2 * t_break, set_initial_conditions=setup, integrator="runge_kutta5",
                       accuracy=1e-8, event_accuracy=1e-10, max_step_size=1e-3,
                       log={"k": bha.GetOutputPort("kinematics_node6")}, log_period=0.0)
        assert res.events[0].from_mode == "rolling" and res.events[0].to_mode == "sliding_positive"
        ends.append((res.events[0].t, res["k"][-1, 7], res["k"][-1, 6]))
    (t0, xdot0, x0), *later = ends
    assert xdot0 > 1e-4                                       # it slides along the load
    for t1, xdot1, x1 in later:
        assert t1 == pytest.approx(t0, abs=1e-12)
        assert xdot1 == pytest.approx(xdot0, abs=1e-8)
        assert x1 == pytest.approx(x0, abs=1e-8 * 0.2 * t_break)


def test_holding_the_slip_direction_from_a_higher_hold_speed_changes_the_motion_by_less_than_its_release_speed():
    """The FEM drillstring's opt-in ``[contacts] slip_hold_speed`` (here 1e-4 m/s) holds a 2-D
    slip's direction below it and a broken stick's up to SLIP_RELEASE_FACTOR x that (1e-3 m/s). A
    load whose direction turns after the break (a constant tangential load 0.6 mu_s F_N at the
    contact point, the axial load ramping) makes the held direction differ from the slip's own:
    across it the slip is unopposed until the release. The bound that buys: the slip velocity
    differs from the run held only below 3e-7 m/s (the default, the free law within the velocity
    accuracy) by at most the release speed, and the position by at most that times the time since
    the break."""
    from downhole_dynamics.diagrams.drillstring import SLIP_RELEASE_FACTOR
    t_break, penetration = 0.01, 1e-4
    normal = 2e8 * penetration
    mu_s = TABLE6_FRICTION.mu_static
    tangential = 0.6 * mu_s * normal
    load_rate = np.sqrt((mu_s * normal) ** 2 - tangential ** 2) / t_break
    t_end = 2.0 * t_break
    R = thesis_bha().contact_radius(6)[0]
    hold = 1e-4
    release = SLIP_RELEASE_FACTOR * hold
    runs = []
    for held_from in (3e-7, hold):
        diagram, bha, contact, setup, _ = _axial_ramp_diagram(penetration, load_rate,
                                                              slip_release_speed=SLIP_RELEASE_FACTOR * held_from,
                                                              slip_hold_speed=held_from, tangential_load=tangential)
        res = simulate(diagram, t_end, set_initial_conditions=setup, integrator="runge_kutta5",
                       accuracy=1e-8, event_accuracy=1e-10, max_step_size=1e-4,
                       log={"k": bha.GetOutputPort("kinematics_node6")}, log_period=0.0)
        assert (res.events[0].from_mode, res.events[0].t) == ("rolling", pytest.approx(t_break, abs=1e-8))
        k = res["k"][-1]
        runs.append((np.array([k[3] + R * k[5], k[7]]), np.array([k[1] + R * k[4], k[6]])))
    (slip_free, at_free), (slip_held, at_held) = runs
    assert np.hypot(*slip_free) > 3 * release             # it slides past the release
    assert np.abs(slip_held - slip_free).max() <= release
    assert np.abs(at_held - at_free).max() <= release * (t_end - t_break)


def test_the_fem_slip_hold_speed_is_read_checked_and_given_to_the_2d_stick_contacts(tmp_path):
    """``[contacts] slip_hold_speed_m_s``: every 2-D stick contact holds its slip direction from there
    (BoreholeContactParams.slip_hold_speed) and releases it at SLIP_RELEASE_FACTOR x that, the stop
    staying at 3x the accuracy; by default the hold is the stop speed (the exact bit gauge:
    SLIP_HOLD_FACTOR x it). Below 3x the accuracy it is refused with the parameter, its value and
    the bound."""
    from downhole_dynamics.diagrams.drillstring import SLIP_HOLD_FACTOR, SLIP_RELEASE_FACTOR, scenario_path
    source = scenario_path("thesis_table6")
    text = source.read_text().replace('nodes = "all"\n', 'nodes = "all"\nslip_hold_speed_m_s = 1e-4\n', 1)
    (tmp_path / "thesis_bha.toml").write_text((source.parent / "thesis_bha.toml").read_text())
    path = tmp_path / "table6_hold.toml"
    path.write_text(text)
    scenario = load_drillstring_scenario(path)
    assert scenario.slip_hold_speed == pytest.approx(1e-4)
    built = build_fem_drillstring(scenario)
    contacts = [s for s in built.diagram.GetSystems() if isinstance(s, BoreholeContact)]
    assert len(contacts) == 7 and all(c.params.axial_stick for c in contacts)
    stop = 3 * scenario.accuracy
    for contact in contacts:
        p = contact.params
        assert (p.slip_stop_speed, p.slip_hold_speed, p.slip_release_speed) == (
            pytest.approx(stop), pytest.approx(1e-4), pytest.approx(SLIP_RELEASE_FACTOR * 1e-4))
    default = load_drillstring_scenario("thesis_table6")
    assert default.slip_hold_speed is None
    for contact in (s for s in build_fem_drillstring(default).diagram.GetSystems() if isinstance(s, BoreholeContact)):
        p = contact.params
        hold = SLIP_HOLD_FACTOR * stop if contact.get_name() == "bit_gauge" else 0.0
        assert (p.slip_stop_speed, p.slip_hold_speed, p.slip_release_speed) == (
            pytest.approx(stop), pytest.approx(hold), pytest.approx(SLIP_RELEASE_FACTOR * stop))
    with pytest.raises(ParameterError, match=r"contacts.slip_hold_speed = 1e-07 m/s.*3e-07"):
        default.with_changes(slip_hold_speed=1e-7)
