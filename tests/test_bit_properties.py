"""Invariants of the bit-rock laws (hypothesis) and bad input for bits and scenarios."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from downhole_dynamics.diagrams.axial_torsional import load_scenario
from downhole_dynamics.bit_rock import BottomHoleProfile, PdcBitParams, StribeckBitParams, StribeckFriction
from downhole_dynamics.validation import ParameterError

steps = st.lists(st.tuples(st.floats(-0.3, 0.3), st.floats(-2e-3, 2e-3)), min_size=1, max_size=40)


@settings(max_examples=60, deadline=None)
@given(steps)
def test_rock_once_removed_stays_removed(moves):
    """Whatever the bit does (forward, backward, up, down), the stored surface only
    deepens: a later pass never puts rock back or re-cuts it higher."""
    profile = BottomHoleProfile(blades=8, nodes=64)
    data = profile.steady(0.1, 0.0, 1e-3)
    angle, position, t = 0.1, 0.0, 0.0
    for d_angle, d_position in moves:
        before = data[:profile.nodes].copy()
        angle, position, t = angle + d_angle, position + d_position, t + 1e-3
        data = profile.record(data, t, angle, position, d_angle / 1e-3, d_position / 1e-3)
        assert np.all(data[:profile.nodes] >= before)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.05, 0.8), st.floats(0.0, 5.0), st.floats(0.0, 1.0), st.floats(0.5, 2.0),
       st.floats(0.0, 0.1), st.sampled_from(["sign", "tanh", "atan"]), st.floats(0.0, 50.0))
def test_friction_opposes_slip_and_static_limit_bounds_it_at_rest(mu0, alpha, beta, gamma, nu, reg, speed):
    law = StribeckFriction(mu0=mu0, alpha=alpha, beta=beta, gamma=gamma, nu=nu, regularization=reg)
    mu = float(law.coefficient(speed))
    assert mu >= 0.0                      # friction dissipates for any speed magnitude
    assert law.static_coefficient == pytest.approx(float(law.coefficient(0.0)))


@settings(max_examples=60, deadline=None)
@given(st.floats(46e3, 400e3), st.floats(0.5, 40.0), st.floats(0.0, 1e6))
def test_pdc_steady_state_balances_load(load, speed, axial_damping):
    state = PdcBitParams().steady_state(load, speed, axial_damping)
    assert state["wob"] == pytest.approx(load - axial_damping * state["rop"], rel=1e-12)
    assert state["rop"] == pytest.approx(state["depth_of_cut"] * speed / (2 * math.pi), rel=1e-12)


def test_steady_drilling_needs_load_above_wear_flat_force():
    with pytest.raises(ParameterError, match="must exceed the wear-flat force"):
        PdcBitParams().steady_state(40e3, 4 * math.pi)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 100.0))
def test_stribeck_depth_of_cut_is_finite_and_vanishes_below_threshold(speed):
    bit = StribeckBitParams()
    depth = float(bit.depth_of_cut(speed))
    assert np.isfinite(depth) and depth >= 0
    if speed <= bit.threshold_speed:
        assert depth == 0.0 and float(bit.rop(speed)) == 0.0


@pytest.mark.parametrize("changes, match", [
    ({"rop_offset": 1e-4}, r"stribeck.rop_offset = 0.0001 m/s: must be < 0"),
    ({"radius": 0.0}, r"stribeck.radius = 0 m: must be > 0"),
    ({"formation_stiffness": -1.0}, r"stribeck.formation_stiffness = -1 N/m: must be > 0"),
    ({"surface_amplitude": -1e-3}, r"stribeck.surface_amplitude = -0.001 m: must be >= 0"),
    ({"tilt": 2.0}, r"stribeck.tilt = 2 rad: valid range is"),
])
def test_bad_stribeck_parameters_are_refused(changes, match):
    with pytest.raises(ParameterError, match=match):
        StribeckBitParams(**changes)


@pytest.mark.parametrize("changes, match", [
    ({"mu0": -0.1}, r"friction.mu0 = -0.1: must be >= 0"),
    ({"regularization": "smooth"}, r"friction.regularization = 'smooth': must be one of"),
])
def test_bad_friction_parameters_are_refused(changes, match):
    with pytest.raises(ParameterError, match=match):
        StribeckFriction(**changes)


def test_scenario_file_errors_name_the_key(tmp_path):
    text = (load_scenario.__globals__["DEFAULT_SCENARIO"]).read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("blades = 8", "blades = 8\nblade_count = 8"))
    with pytest.raises(ParameterError, match=r"pdc.bit: unknown key\(s\) blade_count"):
        load_scenario(bad)
    bad.write_text(text.replace("radius_in = 4.25", "radius_in = -4.25"))
    with pytest.raises(ParameterError, match=r"pdc.radius = -0.10795 m: must be > 0"):
        load_scenario(bad)
    bad.write_text(text.replace("blades = 8", "blades = 0"))
    with pytest.raises(ParameterError, match=r"pdc.blades = 0: must be >= 1"):
        load_scenario(bad)
    with pytest.raises(ParameterError, match=r"bit = 'roller_cone': must be one of"):
        load_scenario(bit="roller_cone")


@pytest.mark.parametrize("kind", ["stribeck", "pdc"])
def test_tilt_gives_lateral_wob_components(kind):
    """Eqs. 95-96: WOB tan(alpha) (cos phi, sin phi), against the bit like the axial WOB."""
    from downhole_dynamics.systems.pdc_bit import PdcBit
    from downhole_dynamics.systems.stribeck_bit import StribeckBit

    alpha, phi = 0.05, 0.7
    if kind == "stribeck":
        bit = StribeckBit(StribeckBitParams(tilt=alpha))
        x = 5e-3 + bit.params.surface(phi)       # pressed 5 mm into the formation
    else:
        bit = PdcBit(PdcBitParams(tilt=alpha))
        x = 0.0
    context = bit.CreateDefaultContext()
    if kind == "pdc":
        bit.set_steady_drilling(context, angle=phi, position=0.0, depth_of_cut=1e-3)
    bit.GetInputPort("node_kinematics").FixValue(context, [0, 0, 0, 0, phi, 10.0, x, 0.0])
    bit.GetInputPort("spin_mode").FixValue(context, [1.0])
    wrench = bit.GetOutputPort("bit_wrench").Eval(context)
    wob = bit.GetOutputPort("bit_loads").Eval(context)[0]
    assert wob > 0 and wrench[0] == pytest.approx(-wob)
    np.testing.assert_allclose(wrench[1:3], -wob * math.tan(alpha) * np.array([math.cos(phi), math.sin(phi)]),
                               rtol=1e-12)
    assert wrench[3] < 0            # the torque on bit opposes forward rotation
