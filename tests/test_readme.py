"""The README's Python example runs as printed (so it cannot rot)."""

import re
from pathlib import Path

import numpy as np
import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_diagram_example_runs(capsys):
    text = README.read_text()
    block = re.search(r"## A diagram in a dozen lines\s+```python\n(.*?)```", text, re.S).group(1)
    namespace = {}
    exec(compile(block, "README.md", "exec"), namespace)
    res = namespace["res"]
    # the imbalance of node 6 makes the stabilizer orbit on its wall springs: a few tens of micrometres
    # (F = 60.41 kg m * (12.57 rad/s)^2 = 9.5 kN on 2e8 N/m springs and the collar between)
    assert 1e-6 < res["st2.y"].max() < 1e-3
    assert res.status == "completed"


def _block_after(heading: str) -> str:
    text = README.read_text()
    return re.search(re.escape(heading) + r".*?```python\n(.*?)```", text, re.S).group(1)


def test_readme_whirl_example_runs(capsys):
    namespace = {}
    exec(compile(_block_after("## Borehole contact and whirl"), "README.md", "exec"), namespace)
    res = namespace["res"]
    stats = namespace["whirl_statistics"](res, "stator", t_from=8.0)
    # mu = 0.15 ends in backward-whirl rolling: whirl / spin = -R / r with r the rolling radius
    # (clearance plus the wall's deflection); the physics tests hold this to 0.5 %
    late = res.t >= 8.0
    radius = namespace["load_scenario"]().contact.contact_radius
    expected = -radius / np.mean(res["stator.r"][late])
    assert stats["ratio"] == pytest.approx(expected, rel=0.005)
    assert res.events[0].from_mode == "free"


def test_readme_wireline_example_runs(capsys):
    import math

    from downhole_dynamics import units
    namespace = {}
    exec(compile(_block_after("## Wireline conveyance"), "README.md", "exec"), namespace)
    result, scenario = namespace["result"], namespace["scenario"]
    # the nose starts at 140 ft, 10 ft above the rugose section: for the first 2 s (4.4 ft at
    # 8000 ft/h) the whole string slides in the 60 deg gauge hole on Teflon centralizers (mu_k 0.05),
    # where the tension is the hand calculation W (cos 60 - 0.05 sin 60) within the 1 %
    weight = units.n_to_lbf(units.G0 * scenario.tool_string.mass)
    hand = weight * (math.cos(math.pi / 3) - 0.05 * math.sin(math.pi / 3))
    gauge = result.t < 2.0
    assert np.mean(result.tension_lbf[gauge]) == pytest.approx(hand, rel=0.01)
    # the flat-hole value is the upper limit (thesis Fig. 27): ledges and washouts only take tension away
    assert result.mean_tension_lbf < hand
    assert result.stuck_seconds == 0.0
