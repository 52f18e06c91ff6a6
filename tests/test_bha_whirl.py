"""The thesis BHA with exact contact modes at the top stabilizer, node 6 stabilizer and bit gauge.

From the thesis's start (every node at 120 rpm, imbalance 60.41 kg m at
node 6, Table 6 friction mu_0 = 0.2, mu_s = 1.2 mu_0) the node-6 stabilizer
hits the wall from 0.16 s; the bit gauge stick-slips between rolling and
sliding from 0.55 s and the node-6 stabilizer rolls from 0.88 s (both at once from 1.08 s), in
backward whirl: the thesis's Table 6 "pure rolling of the bottom stabilizer".
"""

import numpy as np
import pytest

from downhole_dynamics.analysis import whirl
from downhole_dynamics.diagrams.bha_whirl import BHAWhirlScenario, build_bha_whirl, run_bha_whirl
from tests.fused_checks import assert_fused_matches_composed


def test_diagram_wires_three_contacts_to_the_bha():
    built = build_bha_whirl(BHAWhirlScenario())
    names = {node: c.get_name() for node, c in built.contacts.items()}
    assert names == {1: "top_stabilizer", 6: "stabilizer_node6", 7: "bit_gauge"}
    # 8.5 in blades and bit in a 9.5 in hole: R = 4.25 in, clearance 0.5 in
    for contact in built.contacts.values():
        assert contact.params.contact_radius == pytest.approx(0.10795)
        assert contact.params.clearance == pytest.approx(0.0127)
    # the drive starts wound up to the torque the spin damping takes at 120 rpm
    assert built.windup > 0


@pytest.mark.slow
def test_thesis_bha_reaches_rolling_at_the_bit_and_the_node6_stabilizer():
    scenario = BHAWhirlScenario(t_final=1.15)
    res = run_bha_whirl(scenario, progress=False, log_period=1e-3)
    mu_s = scenario.friction.mu_static
    rolled = {}
    for name in ("stabilizer_node6", "bit_gauge"):
        rolling = res.mode_of(name) == "rolling"
        rolled[name] = rolling
        assert rolling.any(), f"{name} never rolls"
        # no-slip (the 1e-6 m/s); rolling whirl -(R/r) phidot; lambda within the friction cone
        assert np.max(np.abs(res[f"{name}.v_rel"][rolling])) < 1e-6
        theory = whirl.theoretical_rolling_whirl(res[f"{name}.r"], res[f"{name}.phidot"], 0.10795)[rolling]
        np.testing.assert_allclose(res[f"{name}.whirl_speed"][rolling], theory, rtol=0.005)
        assert np.all(theory < 0)                                    # backward whirl
        assert np.all(np.abs(res[f"{name}.rolling_force"][rolling])
                      <= mu_s * res[f"{name}.normal_force"][rolling] * (1 + 1e-6) + 1e-6)
    # both roll at once somewhere: the BHA solves the two constraints together
    assert np.any(rolled["stabilizer_node6"] & rolled["bit_gauge"])
    # the bit's rolling breaks when lambda reaches mu_s F_N (stick-slip): several intervals
    assert sum(1 for i in whirl.intervals(res, "bit_gauge") if i.kind == "rolling") > 5
    assert "rolling" not in set(res.mode_of("top_stabilizer"))



def test_fused_bha_has_the_composed_diagram_dynamics():
    # the fused BHA calls each contact's wrench() (the contact_wrench port's calculation) inside
    # its derivatives: the same numbers as the ports, to round-off, in every mode combination
    scenario = BHAWhirlScenario()
    # bit and node-6 stabilizer pressed into the wall (clearance 12.7 mm), the top one too, axial slip
    lateral = {7: (0.0128, 0.0005, 0.0, 0.01), 6: (0.0001, 0.0128, -0.01, 0.0), 1: (0.0, -0.01279, 0.02, 0.0)}
    mode_sets = [{7: "sliding_negative", 6: "rolling", 1: "sliding_positive"},
                 {7: "rolling", 6: "rolling", 1: "free"},
                 {7: "sliding_positive", 6: "sliding_negative", 1: "rolling"},
                 {7: "free", 6: "free", 1: "free"}]
    def _set_state(built, context):
        built.set_spinning(context, lateral=lateral)

    assert_fused_matches_composed(build_bha_whirl(scenario), build_bha_whirl(scenario, fused=True), _set_state,
                                  mode_sets)


def test_fused_bha_refuses_a_node_wired_twice_and_autodiff():
    from downhole_dynamics.fem import assemble
    from downhole_dynamics.systems.timoshenko_bha import TimoshenkoBHA
    from downhole_dynamics.validation import ParameterError
    built = build_bha_whirl(BHAWhirlScenario(), fused=True)
    with pytest.raises(ParameterError, match="fused contact node 7: also in attachment_nodes"):
        TimoshenkoBHA(assemble(BHAWhirlScenario().bha), attachment_nodes=[7], fused_contacts=[(7, built.contacts[7])])
    with pytest.raises(Exception, match="fused_contacts: float only"):
        built.bha.ToAutoDiffXd()


def test_crossing_prediction_keeps_drakes_events_and_cuts_the_isolation_cost():
    # Until 0.5 s: the node-6 stabilizer's first impacts and the bit gauge's first contacts.
    # Steering the steps onto each predicted crossing changes only the step sequence; Drake
    # still isolates every crossing to its window (1e-9 s). The runs differ by integration
    # error (accuracy 1e-7), which moves later events (over 1 s by up to 1.6e-6 s, the same 252
    # events: bench/bench_bha_whirl.py).
    scenario = BHAWhirlScenario(t_final=0.5)
    plain = run_bha_whirl(scenario, progress=False, fused=False, crossing_prediction=False)
    steered = run_bha_whirl(scenario, progress=False, fused=True, crossing_prediction=True)
    assert [(e.contact, e.from_mode, e.to_mode) for e in steered.events] == \
           [(e.contact, e.from_mode, e.to_mode) for e in plain.events]
    assert len(plain.events) >= 6
    assert abs(steered.events[0].t - plain.events[0].t) < 1e-8
    assert max(abs(a.t - b.t) for a, b in zip(steered.events, plain.events)) < 1e-6
    # few events before 0.5 s: measured 4,424 against 5,551 evaluations (over 1 s, 35k against 126k)
    assert steered.stats["derivative_evaluations"] < 0.85 * plain.stats["derivative_evaluations"]
