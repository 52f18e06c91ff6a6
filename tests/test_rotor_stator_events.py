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
