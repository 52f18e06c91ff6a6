"""Event times of the exact hybrid rotor-stator against an independent scipy reference.

The reference (reference/rotor_stator_hybrid.py) integrates the same
model mode by mode with DOP853 at rtol 1e-10 and locates every switch with
event functions; its Table 2 run converges to 1e-9 s in the rolling onset
time between rtol 1e-8 and 1e-12, so it is exact at the 1e-6 s scale.
"""

import dataclasses

import numpy as np
import pytest

from downhole_dynamics.diagrams.rotor_stator import CONTACT, load_scenario, run_rotor_stator
from reference.rotor_stator_hybrid import Model, simulate

OMEGA = 12.6491
TABLE2_START = (1e-6, 1e-5, 0.0, 0.0, 0.0, OMEGA)   # (y, z, phi, ydot, zdot, phidot), the listing's x0


def ours(mu, start, t_final, accuracy=1e-8):
    scenario = load_scenario().with_changes(mu=mu, t_final=t_final)
    scenario = dataclasses.replace(scenario, initial_state=tuple(start))
    # 1e-8 (the default) bounds the integration error; event isolation to 1e-8 s (default)
    return run_rotor_stator(scenario, accuracy=accuracy, max_step_size=1e-3, log_period=1e-4, progress=False)


def reference(mu, start, t_final):
    events, _ = simulate(Model(mu_s=mu, mu_k=mu), start, t_final)
    return events


def pairs(res):
    return [(e.t, e.from_mode, e.to_mode) for e in res.events_for(CONTACT)]


def test_first_impact_and_separation_of_table2_match_the_reference():
    res = ours(0.15, TABLE2_START, 0.73)
    mine, ref = pairs(res), reference(0.15, TABLE2_START, 0.73)
    assert [m[1:] for m in mine] == [r[1:] for r in ref] == [("free", "sliding_positive"),
                                                             ("sliding_positive", "free")]
    # the bound: 1e-6 s (measured: 3e-11 s and 2e-8 s)
    np.testing.assert_allclose([m[0] for m in mine], [r[0] for r in ref], atol=1e-6, rtol=0)


# Pressed against the wall near its rolling radius, windup balanced, slipping at 0.1 m/s:
# friction stops the slip within 1.5 ms and the rotor rolls from then on.
W, R = OMEGA, 0.05
ROLLS = (0.0029, 0.0, -0.2 * W / 0.6, 0.0, -(R * W - 0.1), W)
# Pressed with mu = 0.3 at 0.5 m/s backward whirl: slip stops, rolls, rolling breaks, bounces off.
ROLLS_AND_BREAKS = (2.74e-3, 0.0, 0.0, 0.0, -0.5, W)


def test_slide_to_roll_time_matches_the_reference():
    res = ours(0.15, ROLLS, 0.02)
    mine, ref = pairs(res), reference(0.15, ROLLS, 0.02)
    assert [m[1:] for m in mine] == [r[1:] for r in ref] == [("sliding_positive", "rolling")]
    assert abs(mine[0][0] - ref[0][0]) < 1e-6


def test_roll_break_and_separation_times_match_the_reference():
    res = ours(0.3, ROLLS_AND_BREAKS, 0.03)
    mine, ref = pairs(res), reference(0.3, ROLLS_AND_BREAKS, 0.03)
    expected = [("sliding_positive", "rolling"), ("rolling", "sliding_negative"),
                ("sliding_negative", "free"), ("free", "sliding_negative")]
    assert [m[1:] for m in mine[:4]] == [r[1:] for r in ref[:4]] == expected
    np.testing.assert_allclose([m[0] for m in mine[:4]], [r[0] for r in ref[:4]], atol=1e-6, rtol=0)


def impact_statistics(events, t_from, t_to):
    impacts = np.array([t for t, fr, _ in events if fr == "free" and t_from <= t < t_to])
    separations = np.array([t for t, _, to in events if to == "free"])
    durations = np.array([separations[separations > t][0] - t for t in impacts if np.any(separations > t)])
    return impacts.size / (t_to - t_from), durations.mean(), durations.sum() / (t_to - t_from)


@pytest.mark.slow
def test_chaotic_impacts_agree_in_statistics_not_pointwise():
    # mu = 0.07: discrete impacts. After the first impacts the event times separate
    # (each impact amplifies a timing error ~100x), but rate and duration agree.
    res = ours(0.07, TABLE2_START, 10.0)
    mine, ref = pairs(res), reference(0.07, TABLE2_START, 10.0)
    assert abs(mine[0][0] - ref[0][0]) < 1e-6
    rate, duration, fraction = impact_statistics(mine, 2.0, 10.0)
    rate_ref, duration_ref, fraction_ref = impact_statistics(ref, 2.0, 10.0)
    # 8 s of impacts, ~70 of them: a rate within 5 % is within 4 impacts
    assert rate == pytest.approx(rate_ref, rel=0.05)
    assert duration == pytest.approx(duration_ref, rel=0.01)   # ~5 ms = pi sqrt(m / k_b)
    assert fraction == pytest.approx(fraction_ref, rel=0.05)


# ---------------------------------------------------------------- the fused diagram
@pytest.mark.parametrize("friction_model, thesis_sign", [("exact", False), ("regularized", False),
                                                         ("exact", True)])
def test_fused_rotor_gives_the_composed_diagrams_derivatives_and_rolling_force(friction_model, thesis_sign):
    """build_rotor_stator(fused=True): the rotor computes the contact's wrench itself (its
    lateral-only kernel, written out); the derivatives and the rolling force must be those of
    the composed diagram in every mode, to round-off."""
    from downhole_dynamics.diagrams.rotor_stator import build_rotor_stator
    from downhole_dynamics.systems.borehole_contact import MODE_NAMES
    scenario = load_scenario().with_changes(mu=0.15, mu_static=0.2, friction_model=friction_model,
                                            thesis_torque_sign=thesis_sign)
    scenario = dataclasses.replace(scenario, contact=dataclasses.replace(scenario.contact, contact_damping=3.0))
    composed, fused = build_rotor_stator(scenario), build_rotor_stator(scenario, fused=True)
    modes = ["contact", "free"] if friction_model == "regularized" else [
        m for m in MODE_NAMES if m != "contact" and not (thesis_sign and m == "rolling")]
    rng = np.random.default_rng(3)
    for mode in modes:
        for _ in range(4):
            # inside and outside the wall, slipping both ways and (almost) rolling
            state = [2.6e-3 * rng.uniform(-1, 1), 2.6e-3 * rng.uniform(-1, 1), rng.uniform(0, 50),
                     rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-20, 20)]
            values = []
            for built in (composed, fused):
                context = built.diagram.CreateDefaultContext()
                built.set_parameters(context)
                context.SetTime(1.3)
                rotor_context = built.rotor.GetMyContextFromRoot(context)
                rotor_context.SetContinuousState(state)
                built.contact.set_mode(built.contact.GetMyContextFromRoot(context), mode)
                these = [built.diagram.EvalTimeDerivatives(context).CopyToVector()]
                if built.rotor.HasOutputPort("rolling_force"):
                    these.append(built.rotor.GetOutputPort("rolling_force").Eval(rotor_context))
                values.append(these)
            assert len(values[0]) == len(values[1])      # both have the rolling force, or neither
            for a, b in zip(*values):
                np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12 * np.max(np.abs(a)))


@pytest.mark.parametrize("integrator, accuracy", [("runge_kutta3", 1e-7), ("runge_kutta5", 6e-8)])
def test_fused_and_composed_diagrams_switch_at_the_same_times(integrator, accuracy):
    # The same dynamics: through the first impacts, slides and separations both must switch
    # at the same times to the isolation window (1e-9 s; measured 5e-10 s over Table 2's
    # 132 events with RK5). RK5 retries rejected steps from a restored state that Drake does not
    # note as changed; a composed contact reading xc-only caches drifted from the 2nd event on
    # (1.4e-7 s, then 8e-6 s at the 3rd: issue 18).
    scenario = load_scenario().with_changes(mu=0.15, t_final=1.5)
    runs = [run_rotor_stator(scenario, fused=fused, integrator=integrator,
                             accuracy=accuracy, progress=False, log_energy=False) for fused in (False, True)]
    composed, fused = (pairs(r) for r in runs)
    assert len(composed) >= 8
    assert [e[1:] for e in fused] == [e[1:] for e in composed]
    assert max(abs(a[0] - b[0]) for a, b in zip(fused, composed)) < 1e-8


@pytest.mark.parametrize("fused", [False, True])
def test_derivatives_after_a_state_restored_as_a_rejected_step_restores_it(fused):
    """The derivatives at a Context are those of its time and state, also after the state was
    written back the way Drake's error control restores it after a rejected step
    (IntegratorBase::StepOnceErrorControlledAtMost: SetTime(t0), then the step-start state through
    the live reference taken before the step, with no state-change notice). RK5's last stage
    leaves every cache computed at the rejected step's end; a wrench cached on xc alone then
    reached the retry's first stage (issue 18: the composed diagram's 136 events)."""
    from downhole_dynamics.diagrams.rotor_stator import build_rotor_stator
    from downhole_dynamics.systems.borehole_contact import MODE_NAMES
    scenario = load_scenario().with_changes(mu=0.15, mu_static=0.2)
    built = build_rotor_stator(scenario, fused=fused)
    start = [2.55e-3, 3e-4, 0.4, 0.05, 0.3, 12.0]       # 6e-5 m into the wall: ~25 N normal force
    stage = [2.60e-3, 2e-4, 0.5, -0.1, 0.4, 11.0]       # the rejected step's last stage
    for mode in (m for m in MODE_NAMES if m != "contact"):
        context = built.diagram.CreateDefaultContext()
        built.set_parameters(context)
        built.contact.set_mode(built.contact.GetMyContextFromRoot(context), mode)
        context.SetTime(1.3)
        xc = context.get_mutable_continuous_state_vector()     # the integrator's live reference
        xc.SetFromVector(start)
        expected = built.diagram.EvalTimeDerivatives(context).CopyToVector()
        context.SetTimeAndContinuousState(1.3 + 1e-4, stage)   # the step's stages, the last one
        at_stage = built.diagram.EvalTimeDerivatives(context).CopyToVector()
        context.SetTime(1.3)                                   # rejected: restore as Drake does
        xc.SetFromVector(start)
        restored = built.diagram.EvalTimeDerivatives(context).CopyToVector()
        assert np.max(np.abs(at_stage - expected)[3:]) > 1.0, mode   # the stage's forces differ: a real test
        np.testing.assert_array_equal(restored, expected, err_msg=mode)
