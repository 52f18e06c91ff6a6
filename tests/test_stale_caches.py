"""Every diagram's derivatives survive a state restored the way Drake's error control restores it.

After a rejected error-controlled step, IntegratorBase::StepOnceErrorControlledAtMost puts the
time back with SetTime (noted) and the step-start state through the live reference it took
before the step (not noted). RK5 and BS3 evaluate their last stage at the rejected step's end,
so every cache that depends on the continuous state alone still holds that stage's values; a
port feeding the derivatives from such a cache (a C++ MatrixGain on a DeclareStateOutputPort,
or a Python port declared on xc only) then hands the retry's first stage the wrong forces
(issue 18: the composed rotor-stator's 136 events instead of the reference's 132; the same
hazard was in the top drive's rotary_table, the 2-DOF string's and the single rotor's ports).

The check: the derivatives at (t0, x0) after that restore sequence equal those of a fresh
clone of the Context at (t0, x0), bit for bit, for each builder, composed and fused."""

import numpy as np
import pytest

from downhole_dynamics.diagrams.axial_torsional import build_axial_torsional, load_scenario as load_axial_torsional
from downhole_dynamics.diagrams.bha_whirl import BHAWhirlScenario, build_bha_whirl
from downhole_dynamics.diagrams.drillstring import (build_fem_drillstring, build_lumped_drillstring,
                                                    load_drillstring_scenario)
from downhole_dynamics.diagrams.rotor_stator import build_rotor_stator, load_scenario as load_rotor_stator
from downhole_dynamics.diagrams.single_rotor import build_single_rotor, load_single_rotor
from downhole_dynamics.diagrams.wireline_builder import build_wireline
from downhole_dynamics.diagrams.wireline_scenario import load_scenario as load_wireline


def _with_initial_conditions(built):
    context = built.diagram.CreateDefaultContext()
    built.initial_conditions()(context)
    return context


def _rotor_stator(fused):
    built = build_rotor_stator(load_rotor_stator().with_changes(mu=0.15, mu_static=0.2), fused=fused)
    context = built.diagram.CreateDefaultContext()
    built.set_parameters(context)
    built.set_initial_conditions(context)
    return built.diagram, context


def _wireline(fused):
    scenario = load_wireline("thesis_wireline", {"run": {"t_final_s": 10.0, "start_nose_md_ft": 200.0}})
    built = build_wireline(scenario, compiled=True if fused else False, fused=fused)
    context = built.diagram.CreateDefaultContext()
    built.tool_string.GetMyMutableContextFromRoot(context).SetContinuousState(built.initial_state)
    return built.diagram, context


def _bha_whirl(fused):
    built = build_bha_whirl(BHAWhirlScenario(), fused=fused)
    context = built.diagram.CreateDefaultContext()
    built.set_spinning(context)
    return built.diagram, context


def _generic(build):
    def make(fused):
        built = build(fused)
        return built.diagram, _with_initial_conditions(built)
    return make


BUILDERS = {
    "axial_torsional_pdc": _generic(lambda fused: build_axial_torsional(load_axial_torsional(bit="pdc"), fused=fused)),
    "axial_torsional_stribeck": _generic(lambda fused: build_axial_torsional(load_axial_torsional(bit="stribeck"))),
    "single_rotor": _generic(lambda fused: build_single_rotor(load_single_rotor())),
    "rotor_stator": _rotor_stator,
    "bha_whirl": _bha_whirl,
    "lumped_drillstring": _generic(lambda fused: build_lumped_drillstring(load_drillstring_scenario("thesis_table3"),
                                                                          fused=fused)),
    "fem_drillstring": _generic(lambda fused: build_fem_drillstring(load_drillstring_scenario("thesis_table6"),
                                                                    fused=fused)),
    "wireline": _wireline,
}
# builders without a fused variant run once
SINGLE = {"axial_torsional_stribeck", "single_rotor"}
CASES = [(name, fused) for name in BUILDERS for fused in ((False,) if name in SINGLE else (False, True))]


@pytest.mark.parametrize("name, fused", CASES, ids=[f"{n}-{'fused' if f else 'composed'}" for n, f in CASES])
def test_derivatives_after_a_rejected_step_restore_are_those_of_the_restored_state(name, fused):
    diagram, context = BUILDERS[name](fused)
    x_initial = context.get_continuous_state_vector().CopyToVector()
    rng = np.random.default_rng(7)
    scale = 1.0 + np.abs(x_initial)
    start = x_initial + 1e-4 * scale * rng.standard_normal(x_initial.size)
    stage = start + 1e-3 * scale * rng.standard_normal(x_initial.size)      # the rejected step's last stage
    t0 = context.get_time()
    reference = context.Clone()
    reference.SetContinuousState(start)
    expected = diagram.EvalTimeDerivatives(reference).CopyToVector()

    xc = context.get_mutable_continuous_state_vector()          # the integrator's live reference
    xc.SetFromVector(start)
    diagram.EvalTimeDerivatives(context)
    context.SetTimeAndContinuousState(t0 + 1e-4, stage)
    at_stage = diagram.EvalTimeDerivatives(context).CopyToVector()
    context.SetTime(t0)                                         # rejected: restored as Drake does
    xc.SetFromVector(start)
    restored = diagram.EvalTimeDerivatives(context).CopyToVector()

    # the stage's derivatives differ far beyond round-off, so a stale cache would show
    assert np.max(np.abs(at_stage - expected)) > 1e-9 * np.max(np.abs(expected))
    np.testing.assert_array_equal(restored, expected)
