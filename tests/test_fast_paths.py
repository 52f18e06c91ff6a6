"""Issue 18 fast paths: each cheaper evaluation path gives what the composed Python path gives,
and the shared contact geometry obeys its kinematic identities.

* contact_geometry: V_rel = J v, and dV_rel/dt = J a + Jdot v with Jdot v = -Omega rdot
  (checked against a finite difference of V_rel along a smooth motion, an independent method);
  float and AutoDiffXd give the same values and AutoDiff the same derivative as the finite difference.
* C++ MatrixGain gathers (BHA node kinematics, lumped-string kinematics and string top) equal the
  Python output ports they replace, to round-off, for full and reduced FE models.
* PdcBit's step hint predicts the time to the bit leaving the bottom to first order: the crossing
  a short simulation finds lies within the hint's linear-prediction error.
"""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from pydrake.autodiffutils import AutoDiffXd

from downhole_dynamics.analysis.modal import craig_bampton
from downhole_dynamics.diagrams.axial_torsional import build_axial_torsional, load_scenario
from downhole_dynamics.diagrams.bha_whirl import BHAWhirlScenario, build_bha_whirl
from downhole_dynamics.bha import thesis_bha
from downhole_dynamics.contact_geometry import CONSTRAINT_STABILIZATION, no_slip_row, wall_kinematics
from downhole_dynamics.fem import assemble
from downhole_dynamics.systems.timoshenko_bha import TimoshenkoBHA

# no subnormal positions (< 2.2e-308 m): there the whirl speed (tangential speed / r) overflows to inf
coordinate = st.floats(-0.02, 0.02, allow_nan=False, allow_subnormal=False)
speed = st.floats(-2.0, 2.0, allow_nan=False)


def motion(t):
    """A smooth lateral and spin motion (m, rad/s) with its rates, for the finite differences."""
    y = 0.01 * math.cos(3.0 * t) + 0.002 * t
    z = 0.012 * math.sin(2.0 * t) + 0.001
    ydot = -0.03 * math.sin(3.0 * t) + 0.002
    zdot = 0.024 * math.cos(2.0 * t)
    phidot = 4.0 + math.sin(t)
    yddot, zddot, phiddot = -0.09 * math.cos(3.0 * t), -0.048 * math.sin(2.0 * t), math.cos(t)
    return (y, z, ydot, zdot, phidot), (yddot, zddot, phiddot)


@given(coordinate, coordinate, speed, speed, speed)
@example(0.0, 4.146592814417177e-162, 0.0, 1.0, 0.0)      # fuzz seed 2598072043: r underflowed in y^2 + z^2
def test_slip_speed_is_the_no_slip_row_times_the_velocities(y, z, ydot, zdot, phidot):
    radius = 0.1
    row = no_slip_row(y, z, ydot, zdot, phidot, radius)
    r, rdot, whirl, v_rel = wall_kinematics(y, z, ydot, zdot, phidot, radius)
    if row is None:
        assert r == 0.0 and v_rel == radius * phidot
        return
    (jy, jz, jphi), _, v = row
    assert v == v_rel
    assert jy * ydot + jz * zdot + jphi * phidot == pytest.approx(v_rel, abs=1e-12)
    # radial and tangential speeds rebuild the lateral speed: rdot^2 + (Omega r)^2 = |(ydot, zdot)|^2
    assert rdot ** 2 + (whirl * r) ** 2 == pytest.approx(ydot ** 2 + zdot ** 2, rel=1e-9, abs=1e-15)


@pytest.mark.parametrize("t", [0.1, 0.7, 1.9])
def test_slip_acceleration_is_row_times_acceleration_plus_bias(t):
    """dV_rel/dt from a central difference of V_rel(t) equals J a + Jdot v, with the bias the
    row's right-hand side reports at zero stabilization (b = -Jdot v = Omega rdot)."""
    radius, h = 0.1, 1e-5
    (y, z, ydot, zdot, phidot), (yddot, zddot, phiddot) = motion(t)
    (jy, jz, jphi), bias, v_rel = no_slip_row(y, z, ydot, zdot, phidot, radius, 0.0)
    rate = (wall_kinematics(*motion(t + h)[0], radius)[3] - wall_kinematics(*motion(t - h)[0], radius)[3]) / (2 * h)
    assert jy * yddot + jz * zddot + jphi * phiddot - bias == pytest.approx(rate, rel=1e-7)
    # the stabilization adds -beta V_rel to the right-hand side, nothing else
    _, stabilized, _ = no_slip_row(y, z, ydot, zdot, phidot, radius, CONSTRAINT_STABILIZATION)
    assert stabilized == pytest.approx(bias - CONSTRAINT_STABILIZATION * v_rel, rel=1e-12)


def test_autodiff_geometry_matches_floats_and_finite_differences():
    radius, t, h = 0.1, 0.4, 1e-6
    values, _ = motion(t)
    ad = [AutoDiffXd(v, np.eye(5)[i]) for i, v in enumerate(values)]
    floats = wall_kinematics(*values, radius)
    duals = wall_kinematics(*ad, radius)
    for f, d in zip(floats, duals):
        assert d.value() == pytest.approx(f, rel=1e-14)
    # d V_rel / d y by a central difference
    plus, minus = list(values), list(values)
    plus[0] += h
    minus[0] -= h
    numeric = (wall_kinematics(*plus, radius)[3] - wall_kinematics(*minus, radius)[3]) / (2 * h)
    assert duals[3].derivatives()[0] == pytest.approx(numeric, rel=1e-6)


@pytest.mark.parametrize("reduced", [False, True])
def test_bha_kinematics_gain_equals_the_python_kinematics_ports(reduced):
    model = assemble(thesis_bha())
    if reduced:
        model = craig_bampton(model, boundary_nodes=(1, 6, 7), n_modes=6)
    system = TimoshenkoBHA(model)
    context = system.CreateDefaultContext()
    rng = np.random.default_rng(18)
    for _ in range(3):
        x = rng.normal(size=2 * model.n)
        context.SetContinuousState(x)
        state = system.GetOutputPort("state").Eval(context)
        assert np.array_equal(state, x)
        for node in (1, 6, 7):
            port = system.GetOutputPort(f"kinematics_node{node}").Eval(context)
            np.testing.assert_allclose(system.kinematics_matrix(node) @ state, port, rtol=1e-13, atol=1e-13)


def test_bha_whirl_diagram_feeds_each_contact_its_node_kinematics():
    built = build_bha_whirl(BHAWhirlScenario(t_final=0.01))
    root = built.diagram.CreateDefaultContext()
    built.set_spinning(root, lateral={7: (0.0128, 0.001, -0.02, 0.1), 6: (-0.0129, 0.0, 0.0, 0.1)})
    bha_context = built.bha.GetMyContextFromRoot(root)
    for node, contact in built.contacts.items():
        fed = contact.GetInputPort("node_kinematics").Eval(contact.GetMyContextFromRoot(root))
        np.testing.assert_array_equal(fed, built.bha.GetOutputPort(f"kinematics_node{node}").Eval(bha_context))


def test_lumped_string_gains_equal_the_python_ports():
    model = build_axial_torsional(load_scenario(bit="pdc"))
    root = model.diagram.CreateDefaultContext()
    string_context = model.string.GetMyContextFromRoot(root)
    string_context.SetContinuousState([0.3, 12.0, 0.004, 3.9])
    bit_in = model.bit.GetInputPort("node_kinematics").Eval(model.bit.GetMyContextFromRoot(root))
    top_in = model.top_drive.GetInputPort("string_top").Eval(model.top_drive.GetMyContextFromRoot(root))
    np.testing.assert_array_equal(bit_in, model.string.GetOutputPort("bit_kinematics").Eval(string_context))
    np.testing.assert_array_equal(top_in, model.string.GetOutputPort("string_top").Eval(string_context))


def test_pdc_step_hint_predicts_the_bit_leaving_the_bottom():
    """From a state where the bit lifts off (axial speed up-hole), the hint is 0.9 of the linear
    time to d = 0; the simulated crossing lies after the hint and, the depth's curvature being
    small over that time, within 25 % of the linear prediction."""
    from downhole_dynamics.diagrams.axial_torsional import run_axial_torsional
    s = load_scenario(bit="pdc", study=True).with_changes(rpm=40, wob=100e3)
    model = build_axial_torsional(s)
    root = model.diagram.CreateDefaultContext()
    model.initial_conditions()(root)
    string_context = model.string.GetMyContextFromRoot(root)
    x, phi, xdot, phidot = string_context.get_continuous_state_vector().CopyToVector()
    lift = -0.1                     # m/s up-hole: d falls by n * 0.1 m/s
    string_context.SetContinuousState([x, phi, lift, phidot])
    bit_context = model.bit.GetMyContextFromRoot(root)
    depth = model.bit.penetration(bit_context)
    hint = model.bit.max_step_hint(bit_context)
    assert depth > 0 and hint is not None
    linear = hint / 0.9

    def start(r):
        model.initial_conditions()(r)
        model.string.GetMyContextFromRoot(r).SetContinuousState([x, phi, lift, phidot])
    from downhole_dynamics.diagrams.simulate import simulate
    res = simulate(model.diagram, 5 * linear, set_initial_conditions=start, accuracy=1e-9,
                   max_step_size=linear / 20, progress=False)
    lifts = [e.t for e in res.events if e.contact == "bit" and e.to_mode == "off_bottom"]
    assert lifts, "the bit did not leave the bottom"
    assert hint < lifts[0] < 1.25 * linear


def test_single_rotor_gains_equal_the_python_ports():
    from downhole_dynamics.diagrams.single_rotor import build_single_rotor, load_single_rotor
    model = build_single_rotor(load_single_rotor())
    root = model.diagram.CreateDefaultContext()
    rotor_context = model.rotor.GetMyContextFromRoot(root)
    rotor_context.SetContinuousState([0.3, 0.011, -0.004, 12.0, 0.004, 0.2, -0.1, 3.9])
    expected = model.rotor.GetOutputPort("node_kinematics").Eval(rotor_context)
    for consumer in (model.bit, model.wall):
        fed = consumer.GetInputPort("node_kinematics").Eval(consumer.GetMyContextFromRoot(root))
        np.testing.assert_array_equal(fed, expected)
    top_in = model.top_drive.GetInputPort("string_top").Eval(model.top_drive.GetMyContextFromRoot(root))
    np.testing.assert_array_equal(top_in, model.rotor.GetOutputPort("string_top").Eval(rotor_context))
