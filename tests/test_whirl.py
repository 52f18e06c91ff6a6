"""downhole_dynamics.analysis.whirl on hand-made results: intervals, fractions, statistics, regimes, flags."""

import numpy as np
import pytest

from downhole_dynamics.analysis import whirl
from downhole_dynamics.diagrams.simulate import ModeEvent, SimulationResults


def results(t, modes, whirl_speed, spin, **extra):
    n = len(t)
    signals = {"c.whirl_speed": np.asarray(whirl_speed, float), "c.phidot": np.asarray(spin, float)}
    for name in ("normal_force", "v_rel", "rolling_force", "tangential_force"):
        signals[f"c.{name}"] = np.asarray(extra.get(name, np.zeros(n)), float)
    events = [ModeEvent(float(t[i]), "c", modes[i - 1], modes[i]) for i in range(1, n) if modes[i] != modes[i - 1]]
    return SimulationResults(t=np.asarray(t, float), signals=signals, events=events, stats={}, modes={"c": list(modes)})


def test_intervals_and_time_fractions():
    t = np.arange(11.0)                                      # 10 s, one sample per second
    modes = ["free"] * 3 + ["sliding_positive"] * 4 + ["rolling"] * 4
    w = [0, 0, 0, 5, 5, -5, -5, -20, -20, -20, -20]
    res = results(t, modes, w, np.full(11, 10.0))
    kinds = [(i.start, i.end, i.kind) for i in whirl.intervals(res, "c")]
    assert kinds == [(0, 3, "no_contact"), (3, 5, "forward_sliding"), (5, 7, "backward_sliding"), (7, 10, "rolling")]
    # each sample holds until the next: 3 s free, 2 s forward, 2 s backward, 3 s rolling
    assert whirl.time_fractions(res, "c") == pytest.approx(
        {"no_contact": 0.3, "forward_sliding": 0.2, "backward_sliding": 0.2, "rolling": 0.3})
    assert whirl.first_time(res, "c", "contact") == 3.0 and whirl.first_time(res, "c", "rolling") == 7.0
    assert whirl.first_time(res, "c", "backward_sliding") == 5.0


def test_whirl_statistics_are_time_weighted():
    t = np.array([0.0, 1.0, 3.0, 4.0])                      # unequal spacing
    res = results(t, ["sliding_positive"] * 4, [10.0, 20.0, 0.0, 0.0], [10.0] * 4)
    stats = whirl.whirl_statistics(res, "c")
    assert stats["mean"] == pytest.approx((10 * 1 + 20 * 2) / 4)
    assert stats["ratio"] == pytest.approx(stats["mean"] / 10.0)
    assert stats["min"] == 0.0 and stats["max"] == 20.0


def test_theoretical_rolling_whirl():
    assert whirl.theoretical_rolling_whirl(0.0025, 12.0, 0.05) == pytest.approx(-240.0)


def test_regimes():
    t = np.linspace(0, 10, 1001)
    spin = np.full(t.size, 12.6)
    assert whirl.classify_regime(results(t, ["free"] * t.size, 0 * t, spin), "c") == "no_contact"
    assert whirl.classify_regime(results(t, ["sliding_positive"] * t.size, spin * 1.01, spin), "c") == \
        "synchronous_forward_whirl"
    assert whirl.classify_regime(results(t, ["sliding_positive"] * t.size, spin * 0.5, spin), "c") == "forward_whirl"
    modes = ["free" if (i // 20) % 2 else "sliding_positive" for i in range(t.size)]
    assert whirl.classify_regime(results(t, modes, spin, spin), "c") == "impacts"
    modes = ["sliding_positive"] * 950 + ["rolling"] * 51           # rolling 25 % of the last 2 s
    assert whirl.classify_regime(results(t, modes, -spin * 20, spin), "c") == "backward_whirl_sliding"
    modes = ["sliding_positive"] * 500 + ["rolling"] * 501
    assert whirl.classify_regime(results(t, modes, -spin * 20, spin), "c") == "backward_whirl_rolling"


def test_backward_whirl_onset_ignores_spikes():
    t = np.linspace(0, 10, 10001)
    w = np.where(t > 7.5, -300.0, 10.0)
    w[(t > 2.0) & (t < 2.02)] = -500.0                       # a 20 ms spike: orbit through the centre
    res = results(t, ["sliding_positive"] * t.size, w, np.full(t.size, 12.6))
    assert whirl.backward_whirl_onset(res, "c") == pytest.approx(7.5, abs=2e-3)


def test_thesis_rolling_flag_is_the_listing_test():
    t = np.arange(4.0)
    res = results(t, ["sliding_positive"] * 4, np.zeros(4), np.ones(4), normal_force=[0, 10, 10, 10],
                  v_rel=[0, 5e-4, 5e-4, 2e-3], rolling_force=[0, 1.0, 3.0, 1.0], tangential_force=[0, -1.5, -1.5, -1.5])
    np.testing.assert_array_equal(whirl.thesis_rolling_flag(res, "c"), [False, True, False, False])
