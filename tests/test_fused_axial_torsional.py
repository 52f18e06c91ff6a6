"""The fused 2-DOF PDC system (issue 18) is the composed diagram in one callback.

* Derivatives, witness values, capacities and logged outputs equal the composed diagram's
  (TopDrive + AxialTorsionalString + PdcBit) at states in every mode combination (slipping /
  stuck, on / off bottom), for the kinematic table and a PI-controlled one. Both evaluate the
  same kernels (PdcLaws, pipe_torques, table_rates) in the same order, so the tolerance is
  round-off (1e-12 relative).
* A 3 s stick-slip run (40 rpm, 100 kN, 8 bounces and 2 sticks) gives the same event sequence
  with the same times and the same bit speed. Both runs use the same RK3 at accuracy 1e-6 and
  the same step hints; with equal derivatives the step sequences coincide, so the only
  difference is round-off amplified along the run. The bounds: event times within 1e-7 s
  (ten of Drake's isolation windows, 1e-2 x accuracy = 1e-8 s) and the bit speed within
  1e-6 rad/s (the accuracy asked of the state per step).
* The bottom-hole profile's node-by-node write (Python floats, the path a step crossing a few
  nodes takes) gives the numpy path's profile bit for bit.
"""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from downhole_dynamics.diagrams.axial_torsional import build_axial_torsional, load_scenario, run_axial_torsional
from downhole_dynamics.systems._bit_base import OFF_BOTTOM, ON_BOTTOM
from downhole_dynamics.systems.torsional_stick import SLIDING_NEGATIVE, SLIDING_POSITIVE, STUCK
from downhole_dynamics.validation import ParameterError


def stick_slip_scenario(**top_drive):
    s = load_scenario(bit="pdc", study=True).with_changes(rpm=40, wob=100e3)
    return s.with_changes(top_drive=dataclasses.replace(s.top_drive, **top_drive)) if top_drive else s


def _context(model, state, spin, contact):
    """Both models at one state: (x, phi, xdot, phidot, table angle, table speed, integral)."""
    simulator = Simulator(model.diagram)
    root = simulator.get_mutable_context()
    model.initial_conditions()(root)
    simulator.Initialize()                   # the profile's record and the initial modes
    x, phi, xdot, phidot, angle, speed, integral = state
    if model.string is model.bit:            # fused
        context = model.string.GetMyContextFromRoot(root)
        context.SetContinuousState(state)
        context.get_mutable_abstract_state(model.string.stick.mode_index).set_value(spin)
        context.get_mutable_abstract_state(model.string.contact_index).set_value(contact)
    else:
        string = model.string.GetMyContextFromRoot(root)
        string.SetContinuousState([x, phi, xdot, phidot])
        string.get_mutable_abstract_state(model.string.stick.mode_index).set_value(spin)
        model.top_drive.GetMyContextFromRoot(root).SetContinuousState([angle, speed, integral])
        model.bit.GetMyContextFromRoot(root).get_mutable_abstract_state(model.bit.contact_index).set_value(contact)
    return root


STATES = [  # near steady drilling (the profile is the steady helix through x = phi = 0)
    (1e-4, 0.02, 4e-3, 3.9, 1.3, 4.19, 0.0),
    (-2e-4, 0.05, -1e-2, 0.0, 2.0, 4.0, 0.1),
    (5e-4, -0.01, 2e-2, -0.7, 0.9, 4.3, -0.2),
]


@pytest.mark.parametrize("controller", ["constant_speed", "pi"])
@pytest.mark.parametrize("spin", [SLIDING_POSITIVE, STUCK, SLIDING_NEGATIVE])
@pytest.mark.parametrize("contact", [ON_BOTTOM, OFF_BOTTOM])
def test_fused_evaluations_equal_the_composed_diagram(controller, spin, contact):
    gains = {"controller": "pi", "proportional_gain": 800.0, "integral_gain": 300.0} if controller == "pi" else {}
    s = stick_slip_scenario(**gains)
    composed, fused = build_axial_torsional(s), build_axial_torsional(s, fused=True)
    for state in STATES:
        a, b = _context(composed, state, spin, contact), _context(fused, state, spin, contact)
        np.testing.assert_allclose(fused.diagram.EvalTimeDerivatives(b).CopyToVector(),
                                   composed.diagram.EvalTimeDerivatives(a).CopyToVector(), rtol=1e-12, atol=1e-15)
        bit_context = composed.bit.GetMyContextFromRoot(a)
        string_context = composed.string.GetMyContextFromRoot(a)
        f = fused.string.GetMyContextFromRoot(b)
        assert fused.string.penetration(f) == pytest.approx(composed.bit.penetration(bit_context), rel=1e-12)
        assert fused.string.capacity(f) == pytest.approx(composed.bit.capacity(bit_context), rel=1e-12)
        assert fused.string.holding_torque(f) == pytest.approx(composed.string.holding_torque(string_context),
                                                               rel=1e-12)
        assert fused.string.guard_values(f) == pytest.approx(
            {**composed.string.guard_values(string_context), **composed.bit.guard_values(bit_context)}, rel=1e-12)
        hints = [h for h in (composed.string.max_step_hint(string_context),
                             composed.bit.max_step_hint(bit_context)) if h is not None]
        hint = fused.string.max_step_hint(f)
        assert (hint is None) == (not hints) and (hint is None or hint == pytest.approx(min(hints), rel=1e-12))
        for label, port in fused.log_ports().items():
            ours = port.Eval(port.get_system().GetMyContextFromRoot(b))
            theirs = composed.log_ports()[label].Eval(composed.log_ports()[label].get_system().GetMyContextFromRoot(a))
            np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-12, err_msg=label)


def test_fused_run_has_the_composed_events_and_trajectory():
    s = stick_slip_scenario()
    composed = run_axial_torsional(s, 3.0, progress=False, log_period=1e-3)
    fused = run_axial_torsional(s, 3.0, progress=False, log_period=1e-3, fused=True)
    kinds = {(e.contact, e.to_mode) for e in composed.events}
    assert {("bit", "off_bottom"), ("bit", "on_bottom"), ("bit_spin", "stuck"), ("bit_spin", "sliding_positive")} <= kinds
    assert [(e.contact, e.to_mode) for e in fused.events] == [(e.contact, e.to_mode) for e in composed.events]
    np.testing.assert_allclose([e.t for e in fused.events], [e.t for e in composed.events], atol=1e-7)
    assert set(fused.names()) == set(composed.names())
    t = np.linspace(0.0, 3.0, 301)
    for name, tolerance in (("bit_state.phidot", 1e-6), ("bit_state.x", 1e-9), ("bit.wob", 1e-6 * 1e5)):
        np.testing.assert_allclose(np.interp(t, fused.t, fused[name]), np.interp(t, composed.t, composed[name]),
                                   atol=tolerance, err_msg=name)
    assert list(fused.modes["bit_spin"]) == list(composed.modes["bit_spin"])


def test_fused_needs_the_pdc_bit():
    with pytest.raises(ParameterError, match="fused = True: only the PDC bit"):
        build_axial_torsional(load_scenario(bit="stribeck"), fused=True)


def test_profile_write_node_by_node_equals_the_numpy_path():
    """BottomHoleProfile.record writes the few nodes a step crosses in Python floats
    (profile_kernel.cut_nodes) and many through numpy: the same operations in the same
    order, so the same profile bit for bit, forward and backward, Hermite and linear."""
    from downhole_dynamics import bit_rock
    profile = bit_rock.BottomHoleProfile(8, 512)
    rng = np.random.default_rng(18)
    threshold = bit_rock._SCALAR_NODES
    cut = 0
    try:
        for _ in range(400):
            data = profile.steady(rng.uniform(0.0, 3.0), 1e-3 * rng.uniform(), 1e-3)
            sweep = rng.uniform(-1.0, 1.0) * profile.spacing * rng.integers(1, 60)
            args = (data, 1e-3 * rng.uniform(0.1, 1.0) * rng.integers(0, 2), data[profile.nodes] + sweep,
                    data[profile.nodes + 1] + 1e-5 * rng.normal(), 4.0 * rng.normal(), 4e-3 * rng.normal())
            bit_rock._SCALAR_NODES = 1 << 30
            by_node = profile.record(*args)
            bit_rock._SCALAR_NODES = 0
            by_numpy = profile.record(*args)
            assert np.array_equal(by_node, by_numpy)
            cut += not np.array_equal(by_node[:profile.nodes], data[:profile.nodes])
    finally:
        bit_rock._SCALAR_NODES = threshold
    assert cut > 100          # most draws cut rock (the rest sweep no node or pass above it)
