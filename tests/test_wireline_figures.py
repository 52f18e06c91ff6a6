"""The wireline tension figure draws a hang-up against time, where it is visible (issue 16).

Against the nose's descent depth a string that stops is a vertical line: the
tension changes while the depth does not. ``WirelineResult.plot`` switches to
time when the string is stuck longer than ``HANG_UP_FRACTION`` of the run.
Checked on a synthetic run with a known stuck interval.
"""

import dataclasses
import types

import numpy as np
import pytest

from downhole_dynamics.diagrams.simulate import ModeEvent
from downhole_dynamics.diagrams.wireline import WirelineResult
from downhole_dynamics import units
from downhole_dynamics.systems.wireline_tool_string import SLIDING_POSITIVE

DRIVE = units.ft_to_m(8000.0) / 3600.0       # m/s, the thesis's 8,000 ft/h


def _run(stuck_from: float, stuck_to: float) -> WirelineResult:
    """10 s at the drive speed, stopped over [stuck_from, stuck_to] while the tension falls and recovers."""
    t = np.linspace(0.0, 10.0, 2001)
    moving = (t < stuck_from) | (t > stuck_to)
    speed = np.where(moving, DRIVE, 0.0)
    head = 40.0 + np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
    tension = units.lbf_to_n(np.where(moving, 1000.0, 400.0))
    events = [] if stuck_to <= stuck_from else [ModeEvent(stuck_from, "tool_string", "sliding_positive", "stuck"),
                                                ModeEvent(stuck_to, "tool_string", "stuck", "sliding_positive")]
    unused = {f.name: None for f in dataclasses.fields(WirelineResult)}
    scenario = types.SimpleNamespace(name="synthetic", cable=types.SimpleNamespace(drive_speed=DRIVE))
    return WirelineResult(**{**unused, "scenario": scenario, "t": t, "head_md": head, "speed": speed,
                             "tension": tension, "mode": np.full(t.size, SLIDING_POSITIVE), "node_x": np.array([0.0, 40.0]),
                             "sim": types.SimpleNamespace(events=events), "start_nose_md": 80.0})


def test_a_hang_up_is_drawn_against_time_with_the_stuck_interval_shaded():
    import matplotlib.pyplot as plt
    result = _run(3.0, 7.0)                              # stuck 4 of 10 s: a hang-up
    assert result.stuck_seconds == pytest.approx(4.0, abs=1e-12) and result.hangs_up
    fig = result.tension_figure()
    axes = fig.axes
    assert len(axes) == 3 and axes[-1].get_xlabel() == "time (s)"
    tension = axes[0].get_lines()[0]
    stuck = (tension.get_xdata() > 3.0) & (tension.get_xdata() < 7.0)
    # against time the stop spans its 4 s; against depth it would have no width at all
    assert np.ptp(tension.get_xdata()[stuck]) == pytest.approx(4.0, abs=0.02)
    assert np.ptp(result.descent_ft[stuck]) == pytest.approx(0.0, abs=1e-9)
    assert "string stuck" in [h.get_label() for h in axes[0].get_legend().legend_handles]
    plt.close(fig)


def test_a_run_that_keeps_moving_is_drawn_against_depth_as_in_the_thesis():
    import matplotlib.pyplot as plt
    result = _run(3.0, 3.5)                              # a 0.5 s stop (5 %): stick-slip, not a hang-up
    assert not result.hangs_up
    fig = result.tension_figure()
    assert len(fig.axes) == 2 and fig.axes[-1].get_xlabel() == "descent depth of the nose (ft)"
    # 10 s at 8,000 ft/h less the 0.5 s stop: the depth axis spans the distance travelled
    span = np.ptp(fig.axes[0].get_lines()[0].get_xdata())
    assert span == pytest.approx(units.m_to_ft(DRIVE * 9.5), rel=1e-3)
    plt.close(fig)
    with pytest.raises(Exception, match="against"):
        result.tension_figure(against="md")
