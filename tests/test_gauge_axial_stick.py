"""The bit gauge's 2-D stick alongside the dwelling bit (TimoshenkoBHA, "Dwelling PDC bit").

A 2-D stick contact at the dwelling bit's node leaves its axial row to the rock while the dwell
row is active (both would hold the node's axial velocity): the accelerations then hold the dwell
row and every other row, the gauge's axial multiplier is 0 (no axial wall friction while the
rock holds the node), and everything equals the BHA whose gauge rolls 1-D (no axial row) to
rounding. While the bit does not dwell the gauge's axial row holds x'' = -beta x' as at the other
2-D sticks. The compiled stick solve (bha_kernels.CompiledStick) gives the Python path's numbers
to the bit with the row left out. The FEM drillstring's default is this 2-D gauge. The gauge's
lambda_x jumps where the bit's wear-flat force does (lift-off): BoreholeContactParams
``rolling_margin_per_step`` breaks such a stick at the instant of the jump.
"""

import math

import numpy as np
import pytest

from downhole_dynamics.bha import thesis_bha
from downhole_dynamics.contact_geometry import no_slip_row
from downhole_dynamics.conventions import AXIAL, DOFS_PER_NODE, LAT_Y, LAT_Z, SPIN
from downhole_dynamics.fem import assemble
from downhole_dynamics.systems.timoshenko_bha import TimoshenkoBHA

NODES = (1, 6, 7)
BIT = 7
RPM120 = 4.0 * np.pi


def build(gauge_axial):
    desc = thesis_bha()
    model = assemble(desc)
    rolling = [(node, desc.contact_radius(node)[0], gauge_axial or node != BIT) for node in NODES]
    bha = TimoshenkoBHA(model, rolling_contacts=rolling, gravity=True, dwelling_bit=BIT)
    return bha, model, desc


def state(bha, model, desc, rng):
    """Spinning, whirling nodes; each contact node on the wall (r = its clearance)."""
    u = 1e-4 * rng.standard_normal(model.n_phys)
    u_dot = 1e-1 * rng.standard_normal(model.n_phys)
    u_dot[np.arange(model.n_nodes) * DOFS_PER_NODE + SPIN] += RPM120
    for node in NODES:
        base = DOFS_PER_NODE * (model.node_of(node) - 1)
        angle = rng.uniform(0.0, 2.0 * np.pi)
        r = desc.contact_radius(node)[1]
        u[base + LAT_Y], u[base + LAT_Z] = r * np.cos(angle), r * np.sin(angle)
    return u, u_dot


def context_for(bha, u, u_dot, row, forces):
    context = bha.CreateDefaultContext()
    bha.set_state(context, bha.generalized_from_physical(u), bha.generalized_from_physical(u_dot))
    bha.GetInputPort("rolling_active").FixValue(context, np.ones(len(NODES)))
    bha.GetInputPort("bit_dwelling").FixValue(context, row)
    bha.GetInputPort("bit_dwelling_active").FixValue(context, [row[0]])
    bha.GetInputPort("nodal_forces").FixValue(context, forces)
    return context


def evaluate(bha, model, context):
    """(physical accelerations, rolling_force, bit_dwell_force)."""
    n = model.n
    a = bha.EvalTimeDerivatives(context).CopyToVector()[n:]
    return (model.basis() @ a,
            bha.GetOutputPort("rolling_force").Eval(context),
            bha.GetOutputPort("bit_dwell_force").Eval(context))


def dwell_row(rng, active, slope):
    # active, slope, feedforward, velocity error, position error, the rock's unit wrench, a l sigma
    return np.array([1.0 if active else 0.0, slope, rng.normal(0.0, 1.0), rng.normal(0.0, 1e-6),
                     rng.normal(0.0, 1e-8), -1.0, 0.0, 0.0, 0.0, 0.0, rng.normal(0.0, 0.05), 45.3e3])


def random_case(rng, active, slope):
    bha, model, desc = build(True)
    u, u_dot = state(bha, model, desc, rng)
    forces = 1e3 * rng.standard_normal(model.n_phys)
    return bha, model, desc, u, u_dot, dwell_row(rng, active, slope), forces


def dof(model, node, which):
    return DOFS_PER_NODE * (model.node_of(node) - 1) + which


@pytest.mark.parametrize("slope", [0.0, 2e-4])
def test_while_the_bit_dwells_the_rock_holds_the_gauge_node_and_the_wall_takes_no_axial_force(slope):
    rng = np.random.default_rng(7)
    beta = None
    for _ in range(5):
        bha, model, desc, u, u_dot, row, forces = random_case(rng, True, slope)
        beta = bha.beta
        acc, lam, dwell = evaluate(bha, model, context_for(bha, u, u_dot, row, forces))
        # the dwell row: x'' - S' phi'' = feedforward - 2 beta v_err - beta^2 p_err
        target = row[2] - 2.0 * beta * row[3] - beta * beta * row[4]
        held = acc[dof(model, BIT, AXIAL)] - slope * acc[dof(model, BIT, SPIN)]
        assert held == pytest.approx(target, abs=1e-9 * max(1.0, abs(target)))
        # every contact's no-slip row, and the axial rows of the other 2-D sticks
        for node in NODES:
            R = desc.contact_radius(node)[0]
            (jy, jz, jphi), rhs, _ = no_slip_row(u[dof(model, node, LAT_Y)], u[dof(model, node, LAT_Z)],
                                                 u_dot[dof(model, node, LAT_Y)], u_dot[dof(model, node, LAT_Z)],
                                                 u_dot[dof(model, node, SPIN)], R, beta)
            lateral = (jy * acc[dof(model, node, LAT_Y)] + jz * acc[dof(model, node, LAT_Z)]
                       + jphi * acc[dof(model, node, SPIN)])
            assert lateral == pytest.approx(rhs, abs=1e-9 * max(1.0, abs(rhs)))
            if node != BIT:
                axial = acc[dof(model, node, AXIAL)]
                assert axial == pytest.approx(-beta * u_dot[dof(model, node, AXIAL)], abs=1e-9)
        # rolling_force (lambda_t, lambda_x) per contact: the gauge's lambda_x is 0
        assert lam[5] == 0.0
        assert abs(lam[4]) > 0.0 and dwell[0] != 0.0
        # the same as the gauge rolling 1-D (its axial row never there) to rounding
        ref, ref_model, _ = build(False)
        acc_1d, lam_1d, dwell_1d = evaluate(ref, ref_model, context_for(ref, u, u_dot, row, forces))
        scale = np.max(np.abs(acc_1d))
        np.testing.assert_allclose(acc, acc_1d, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(lam[:5], lam_1d, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(dwell, dwell_1d, rtol=1e-10)


def test_while_the_bit_does_not_dwell_the_gauge_holds_its_node_axially():
    """Cutting or off bottom: x7'' = -beta x7' with a nonzero axial multiplier, as at nodes 1 and 6;
    the dwell force port still reports the trial wear-flat force (finite: e1 != 0 without the row)."""
    rng = np.random.default_rng(8)
    for _ in range(3):
        bha, model, desc, u, u_dot, row, forces = random_case(rng, False, 0.0)
        acc, lam, dwell = evaluate(bha, model, context_for(bha, u, u_dot, row, forces))
        assert acc[dof(model, BIT, AXIAL)] == pytest.approx(-bha.beta * u_dot[dof(model, BIT, AXIAL)], abs=1e-9)
        assert lam[5] != 0.0
        assert np.all(np.isfinite(dwell)) and dwell[1] > 0.0


@pytest.mark.parametrize("active", [True, False])
def test_the_compiled_stick_solve_without_the_gauge_axial_row_equals_the_python_path(active):
    """The derivatives, rolling forces and dwell force through CompiledStick and through the Python
    float path, to the bit (trial forces included: contacts 1 and 7 not rolling in some cases)."""
    rng = np.random.default_rng(9)
    bha, model, desc = build(True)
    kernel = bha._kernel
    if kernel.compiled_stick is None:
        pytest.skip("DOWNHOLE_BHA_KERNEL=0: no compiled path")
    for case in range(6):
        u, u_dot = state(bha, model, desc, rng)
        row = dwell_row(rng, active, 2e-4 * (case % 2))
        forces = 1e3 * rng.standard_normal(model.n_phys)
        context = context_for(bha, u, u_dot, row, forces)
        if case >= 3:
            bha.GetInputPort("rolling_active").FixValue(context, [0.0, 1.0, 0.0])
        compiled = evaluate(bha, model, context)
        saved, kernel.compiled_stick = kernel.compiled_stick, None
        try:
            python = evaluate(bha, model, context_for(bha, u, u_dot, row, forces) if case < 3 else context)
        finally:
            kernel.compiled_stick = saved
        for a, b in zip(compiled, python):
            np.testing.assert_array_equal(a, b)


def test_the_fem_drillstring_gauge_is_2d_by_default_and_1d_on_request(tmp_path):
    from pathlib import Path

    from downhole_dynamics.diagrams import drillstring
    from downhole_dynamics.diagrams.drillstring import build_fem_drillstring, load_drillstring_scenario
    scenario = load_drillstring_scenario("thesis_table6")
    assert scenario.gauge_axial_stick is True
    # the scenario key: [contacts] bit_gauge_axial_stick = false (the smoothed gauge)
    source = Path(drillstring.__file__).parent / "scenarios"
    for name in ("thesis_table6.toml", "thesis_bha.toml"):
        text = (source / name).read_text()
        if name == "thesis_table6.toml":
            text = text.replace('nodes = "all"\n', 'nodes = "all"\nbit_gauge_axial_stick = false\n', 1)
        (tmp_path / name).write_text(text)
    assert load_drillstring_scenario(str(tmp_path / "thesis_table6.toml")).gauge_axial_stick is False
    bit = scenario.bha.bit_node
    nodes = list(scenario.contact_nodes)
    for option, expected in ((None, True), (False, False)):
        built = build_fem_drillstring(scenario, gauge_axial_stick=option)
        assert built.contacts[bit].params.axial_stick is expected
        axial_rows = [rows is not None for rows in built.bha._pre.rolling_axial]
        assert axial_rows == [expected or node != bit for node in nodes]


@pytest.mark.parametrize("lam, expected_mode, expected_held", [
    ((100.0, 200.0), "rolling", ()),                    # |lambda| = 224 N < mu_s F_N = 0.24 * 1000 N
    ((0.0, -3000.0), "sliding_positive", (0.0, 1.0)),   # jumped past it: slides against lambda
])
def test_a_stick_whose_lambda_jumped_past_mu_s_fn_slides_from_that_instant(lam, expected_mode, expected_held):
    """rolling_margin_per_step: the per-step discrete update (the state after the instant's
    unrestricted updates) breaks a rolling 2-D stick whose |lambda| is past mu_s F_N at once:
    from then on mode, held direction, rolling_active and the witnesses are sliding against
    lambda (as RollingBreaksGuard would have at a crossing), with no write within the cone; the
    contact's next switch writes its abstract mode and clears the record."""
    from pydrake.systems.framework import EventStatus
    from downhole_dynamics.friction import FrictionLaw
    from downhole_dynamics.systems.borehole_contact import MODE_NAMES, BoreholeContact, BoreholeContactParams
    from downhole_dynamics.validation import ParameterError
    params = BoreholeContactParams(clearance=0.0025, contact_radius=0.1, wall_stiffness=1e7,
                                   friction=FrictionLaw(0.24, 0.2, stribeck_decay=100.0), slip_stop_speed=1e-6,
                                   axial_stick=True, rolling_margin_per_step=True)
    contact = BoreholeContact(params)
    context = contact.CreateDefaultContext()
    context.SetTime(2.5)
    # r = 2.6 mm: F_N = 1e7 * 1e-4 = 1000 N; V_rel = xdot = 0
    contact.GetInputPort("node_kinematics").FixValue(context, [0.0026, 0, 0, 0, 0, 0, 0, 0])
    contact.GetInputPort("rolling_force").FixValue(context, list(lam))
    contact.set_mode(context, "rolling")
    assert contact.GetOutputPort("rolling_active").Eval(context)[0] == 1.0      # (cached before the jump)
    jumped = expected_mode != "rolling"
    update = context.get_discrete_state().Clone()
    status = contact._see_load_jump(context, update)
    assert (status.severity() != EventStatus.DidNothing().severity()) is jumped
    if not jumped:
        return
    context.SetDiscreteState(update.get_vector(0).CopyToVector())
    assert MODE_NAMES[contact.mode(context)] == expected_mode
    assert contact.held_direction(context) == pytest.approx(expected_held)
    assert contact.GetOutputPort("rolling_active").Eval(context)[0] == 0.0
    assert contact.GetOutputPort("mode_code").Eval(context)[0] == MODE_NAMES.index(expected_mode)
    assert list(contact.GetOutputPort("slip_direction").Eval(context)) == pytest.approx(expected_held)
    # the held slide's guards: separation, the stop along d, the release
    assert contact.DoGetWitnessFunctions(context) is contact._witnesses_held
    # the friction of the held slide: mu(|s| = 0) F_N = mu_s F_N = 240 N along -d (against the slip)
    wrench = contact.GetOutputPort("contact_wrench").Eval(context)
    assert wrench[0] == pytest.approx(-240.0)
    # no second record while it holds; the next switch (here separation) clears it
    assert contact._see_load_jump(context, context.get_discrete_state().Clone()).severity() == \
        EventStatus.DidNothing().severity()
    after = context.Clone()
    contact._on_separation(context, None, after.get_mutable_state())
    assert MODE_NAMES[contact.mode(after)] == "free" and contact.held_direction(after) == ()
    with pytest.raises(ParameterError, match="rolling_margin_per_step"):
        BoreholeContactParams(clearance=0.0025, contact_radius=0.1, wall_stiffness=1e7, allow_rolling=False,
                              rolling_margin_per_step=True)


def test_a_1d_stick_whose_lambda_jumped_past_mu_s_fn_slides_against_it_from_that_instant():
    """The same for a 1-D rolling contact (the default FE bit gauge: its lambda_t jumps with the
    bit's torque at lift-off): mode -sign(lambda), no held direction."""
    from pydrake.systems.framework import EventStatus
    from downhole_dynamics.friction import FrictionLaw
    from downhole_dynamics.systems.borehole_contact import MODE_NAMES, BoreholeContact, BoreholeContactParams
    params = BoreholeContactParams(clearance=0.0025, contact_radius=0.1, wall_stiffness=1e7,
                                   friction=FrictionLaw(0.24, 0.2, stribeck_decay=100.0), slip_stop_speed=1e-6,
                                   rolling_margin_per_step=True)
    contact = BoreholeContact(params)
    context = contact.CreateDefaultContext()
    contact.GetInputPort("node_kinematics").FixValue(context, [0.0026, 0, 0, 0, 0, 0, 0, 0])
    for lam, expected in ((200.0, "rolling"), (300.0, "sliding_negative"), (-300.0, "sliding_positive")):
        contact.GetInputPort("rolling_force").FixValue(context, [lam])     # mu_s F_N = 240 N
        contact.set_mode(context, "rolling")
        update = context.get_discrete_state().Clone()
        status = contact._see_load_jump(context, update)
        assert (status.severity() == EventStatus.DidNothing().severity()) is (expected == "rolling")
        context.SetDiscreteState(update.get_vector(0).CopyToVector())
        assert MODE_NAMES[contact.mode(context)] == expected and contact.held_direction(context) == ()
        assert contact.GetOutputPort("rolling_active").Eval(context)[0] == (1.0 if expected == "rolling" else 0.0)


def _table6_run(gauge_axial_stick):
    """Table 6, steady start, to 0.801 s: the first lift-offs (0.788 s on today's code with the
    exact gauge, the bit leaving the rock from cutting while the gauge rolls) and the first ends of
    dwelling with the gauge rolling. A step observer keeps, at every step end, the bit's mode, the
    gauge's mode, V_rel and xdot, and per rolling contact its cone margin (mu_s F_N - |lambda|) /
    (mu_s F_N)."""
    from downhole_dynamics.diagrams.drillstring import (build_fem_drillstring, load_drillstring_scenario,
                                                        run_drillstring)
    from downhole_dynamics.systems.borehole_contact import MODE_NAMES, ROLLING
    scenario = load_drillstring_scenario("thesis_table6")
    built = build_fem_drillstring(scenario, gauge_axial_stick=gauge_axial_stick)
    gauge = built.contacts[scenario.bha.bit_node]
    bit = built.bit
    steps = []

    def observe(root, integrator):
        context = gauge.GetMyContextFromRoot(root)
        g = gauge._kinematics(context)
        margins = {}
        for contact in built.contacts.values():
            c = contact.GetMyContextFromRoot(root)
            if contact.mode(c) == ROLLING:
                k = contact._kinematics(c)
                margins[contact.get_name()] = (contact._rolling_margin_value(c, k, ROLLING)
                                               / (contact.friction_coefficients(c)[0] * contact._normal_force(k, ROLLING)))
        steps.append((root.get_time(), bit.get_modes(bit.GetMyContextFromRoot(root))["bit"],
                      MODE_NAMES[gauge.mode(context)], g.v_rel, g.xdot, margins))
    res = run_drillstring(scenario, t_final=0.801, built=built, progress=False, step_observer=observe)
    return res, gauge.get_name(), steps, scenario.event_accuracy


@pytest.fixture(scope="module")
def table6_gauge_run():
    return _table6_run(True)


@pytest.mark.slow
@pytest.mark.parametrize("exact_gauge", [True, False])
def test_a_stick_whose_load_leaves_the_cone_at_another_systems_event_breaks_at_that_instant(exact_gauge,
                                                                                          table6_gauge_run):
    """At the bit's lift-off from cutting the wear-flat force a l sigma = 45 kN (and its torque)
    leaves the bit node: the rolling gauge's lambda (and through the mass matrix node 6's) jumps,
    past mu_s F_N (~12 kN at the gauge). With the exact gauge a gauge stick breaks at a lift-off's
    time (the same event time in the log, within the event accuracy); in both builds no step ends
    with a rolling contact whose load is outside its cone (beyond the witness isolation's
    overshoot, 1e-3 mu_s F_N; a jump left standing: up to 4 mu_s F_N at the gauge, 2 at node 6)."""
    res, name, steps, event_accuracy = table6_gauge_run if exact_gauge else _table6_run(False)
    if exact_gauge:
        lift_offs = [e.t for e in res.events_for("bit") if e.from_mode == "on_bottom" and e.to_mode == "off_bottom"]
        breaks = [e.t for e in res.events_for(name) if e.from_mode == "rolling"]
        together = [t for t in lift_offs if any(abs(t - b) <= event_accuracy for b in breaks)]
        assert together, (lift_offs, breaks)
    worst = min((margin, contact, t) for t, *_, margins in steps for contact, margin in margins.items())
    assert worst[0] >= -1e-3, worst


@pytest.mark.slow
def test_when_dwelling_ends_the_rolling_gauge_holds_its_2d_slip_from_the_next_step(table6_gauge_run):
    """The bit's dwelling ends (StartsCuttingGuard or LiftsOffGuard) with the gauge rolling: its
    axial row comes back while the node creeps at S' phi' ~ 5e-6 m/s; the BHA's DwellEndsGuard
    projects it away at that instant, so from the next step end on the rolling gauge's no-slip
    residual |(V_rel, xdot)| is within 1e-6 m/s (the stabilization alone, 100 /s, would take ~16 ms)."""
    res, name, steps, _ = table6_gauge_run
    ends = [e.t for e in res.events_for("bit") if e.from_mode == "dwelling"]
    after = [(t, math.hypot(v_rel, xdot)) for (t, bit, mode, v_rel, xdot, _), (_, before, *_)
             in zip(steps[1:], steps[:-1]) if mode == "rolling" and bit != "dwelling" and before == "dwelling"]
    assert ends and after, (ends, len(after))
    residual = max(math.hypot(v_rel, xdot) for _, bit, mode, v_rel, xdot, _ in steps
                   if mode == "rolling" and bit != "dwelling")
    assert residual <= 1e-6, (residual, after)


def test_when_dwelling_ends_the_bha_projects_the_creeping_gauge_onto_every_rolling_row_at_that_instant():
    """TimoshenkoBHA's per-step projection: the bit dwells (its wear-flat force inside [0, a l
    sigma]) and the gauge's axial row is out, the node creeping at 5e-6 m/s: nothing is written
    but the flag. Where the force is at or past an end of its range (the instant PdcBit's
    dwelling ends, by a guard or its per-step check), the velocities are projected onto the rows
    of every rolling contact with the gauge's axial row back: V_rel = 0 and xdot = 0 at every
    2-D stick (1e-12 m/s), the positions untouched."""
    from downhole_dynamics.contact_geometry import wall_kinematics
    rng = np.random.default_rng(11)
    bha, model, desc = build(True)
    u, u_dot = state(bha, model, desc, rng)
    row = dwell_row(rng, True, 0.0)
    row[3] = 0.0                  # no entry velocity to project (that projection is the bit's own)
    forces = 1e3 * rng.standard_normal(model.n_phys)
    context = context_for(bha, u, u_dot, row, forces)
    x = context.get_continuous_state_vector().CopyToVector()
    x = bha._project_new_sticks((True,) * len(NODES), x, dwelling=True)      # rolling, the bit dwelling
    assert model.T is None                      # the full model: generalized = physical DOFs
    x[model.n + dof(model, BIT, AXIAL)] = 5e-6   # the creep x' = S' phi' (Table 6)
    context.SetContinuousState(x)
    context.get_mutable_abstract_state(bha._stuck_index).set_value((True,) * len(NODES))   # (seen rolling)
    force = bha.GetOutputPort("bit_dwell_force").Eval(context)[0]

    def per_step(limit):
        bha.GetInputPort("bit_dwelling").FixValue(context, np.concatenate([row[:11], [limit]]))
        update = context.Clone()
        status = bha._per_step_projections(context, update.get_mutable_state())
        return status, update

    for limit in (abs(force) * 2.0 + 1.0, abs(force) * 0.5 if force > 0 else -1.0):
        inside = limit > abs(force)
        status, update = per_step(limit)
        q, v = np.split(update.get_continuous_state_vector().CopyToVector(), 2)
        np.testing.assert_array_equal(q, x[:model.n])
        if inside:
            np.testing.assert_array_equal(v, x[model.n:])          # the flag only
            assert update.get_abstract_state(bha._dwelt_index).get_value() is True
            context.get_mutable_abstract_state(bha._dwelt_index).set_value(True)
            continue
        assert update.get_abstract_state(bha._dwelt_index).get_value() is False
        u_dot = model.basis() @ v
        for node in NODES:
            R = desc.contact_radius(node)[0]
            y, z = u[dof(model, node, LAT_Y)], u[dof(model, node, LAT_Z)]
            v_rel = wall_kinematics(y, z, u_dot[dof(model, node, LAT_Y)], u_dot[dof(model, node, LAT_Z)],
                                    u_dot[dof(model, node, SPIN)], R)[3]
            assert abs(v_rel) <= 1e-12 and abs(u_dot[dof(model, node, AXIAL)]) <= 1e-12, (node, v_rel)


def test_a_2d_slip_holds_its_direction_from_the_hold_speed_down():
    """slip_hold_speed v_h (the exact FE gauge: 5 v_s): a sliding 2-D slip's SlipStopsGuard is
    |s| - v_h, so the direction is held where the slip falls to v_h (the stop is s . d = 0 then),
    not only at v_s; v_h must lie in [v_s, v_r / 2]."""
    from downhole_dynamics.friction import FrictionLaw
    from downhole_dynamics.systems.borehole_contact import (SLIDING_POSITIVE, BoreholeContact,
                                                            BoreholeContactParams)
    from downhole_dynamics.validation import ParameterError
    law = FrictionLaw(0.24, 0.2, stribeck_decay=100.0)
    params = BoreholeContactParams(clearance=0.0025, contact_radius=0.1, wall_stiffness=1e7, friction=law,
                                   slip_stop_speed=1e-6, slip_release_speed=1e-5, slip_hold_speed=5e-6,
                                   axial_stick=True)
    contact = BoreholeContact(params)
    context = contact.CreateDefaultContext()
    contact.GetInputPort("rolling_force").FixValue(context, [0.0, 0.0])
    contact.set_mode(context, "sliding_positive")
    for xdot, sign in ((4e-6, -1.0), (6e-6, 1.0)):        # V_rel = 3e-6: |s| = 5e-6 -/+
        contact.GetInputPort("node_kinematics").FixValue(context, [0.0026, 0, 0, 0, 0, 3e-5, 0, xdot])
        assert math.copysign(1.0, contact._slip_witness(context)) == sign
    contact.GetInputPort("node_kinematics").FixValue(context, [0.0026, 0, 0, 0, 0, 3e-5, 0, 4e-6])
    after = context.Clone()
    contact._on_slip_stops(context, None, after.get_mutable_state())
    assert contact.mode(after) == SLIDING_POSITIVE
    assert contact.held_direction(after) == pytest.approx((0.6, 0.8))
    for hold in (0.5e-6, 6e-6):
        with pytest.raises(ParameterError, match="slip_hold_speed"):
            BoreholeContactParams(clearance=0.0025, contact_radius=0.1, wall_stiffness=1e7, friction=law,
                                  slip_stop_speed=1e-6, slip_release_speed=1e-5, slip_hold_speed=hold,
                                  axial_stick=True)
