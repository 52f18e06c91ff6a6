"""Every Python snippet in README.md runs as printed, in a fresh namespace (so none can rot).

Each ```python block is one test, named after the README section it is in.
Where a section's snippet makes a physical claim, the check beside it holds
the result to what the physics says.
"""

import math
import re
from pathlib import Path

import numpy as np
import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def _snippets() -> list[tuple[str, str]]:
    """(section heading, code) of every ```python block, in order."""
    text = README.read_text()
    found, heading = [], "top"
    for match in re.finditer(r"^(#{2,3} [^\n]+)$|^```python\n(.*?)^```", text, re.S | re.M):
        if match.group(1):
            heading = match.group(1).lstrip("#").strip()
        else:
            found.append((heading, match.group(2)))
    return found


SNIPPETS = _snippets()


def _check_diagram(namespace):
    res = namespace["res"]
    # the imbalance of node 6 makes the stabilizer orbit on its wall springs: a few tens of micrometres
    # (F = 60.41 kg m * (12.57 rad/s)^2 = 9.5 kN on 2e8 N/m springs and the collar between)
    assert 1e-6 < res["st2.y"].max() < 1e-3
    assert res.status == "completed"


def _check_campbell(namespace):
    rows = namespace["result"].critical_speeds([1, 8])
    assert rows
    for row in rows:
        # a critical speed is where the excitation line f = k rpm / 60 meets the mode's frequency
        assert row["frequency_hz"] == pytest.approx(row["excitation"] * row["rpm"] / 60.0, rel=1e-6)


def _check_drilling(namespace):
    metrics, res = namespace["metrics"], namespace["res"]
    # the bit can only stop, never turn backwards for long: its mean speed is positive, and a stick
    # fraction above zero means the speed reached zero, so SSI = (max - min) / (2 mean) >= max / (2 mean)
    assert metrics.mean_speed > 0 and 0.0 <= metrics.stick_fraction <= 1.0
    late = res.t >= metrics.window[0]
    if metrics.stick_fraction > 0:
        assert metrics.ssi >= np.max(res["bit_state.phidot"][late]) / (2 * metrics.mean_speed) - 1e-9


def _check_whirl(namespace):
    res = namespace["res"]
    stats = namespace["whirl_statistics"](res, "stator", t_from=8.0)
    # mu = 0.15 ends in backward-whirl rolling: whirl / spin = -R / r with r the rolling radius
    # (clearance plus the wall's deflection); the physics tests hold this to 0.5 %
    late = res.t >= 8.0
    radius = namespace["load_scenario"]().contact.contact_radius
    expected = -radius / np.mean(res["stator.r"][late])
    assert stats["ratio"] == pytest.approx(expected, rel=0.005)
    assert res.events[0].from_mode == "free"


def _check_wireline(namespace):
    from downhole_dynamics import units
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


# the README section a snippet sits in -> the physical check of its result
CHECKS = {
    "A diagram in a dozen lines": _check_diagram,
    "BHA rotordynamics (Campbell, modes, reduction)": _check_campbell,
    "Bit-rock interaction, stick-slip and bit bounce": _check_drilling,
    "Borehole contact and whirl (exact free / sliding / rolling modes)": _check_whirl,
    "Wireline conveyance": _check_wireline,
}


def test_every_section_with_a_check_has_its_snippet():
    # a renamed section would silently drop its check
    assert set(CHECKS) <= {heading for heading, _ in SNIPPETS}


@pytest.mark.parametrize("heading, code", SNIPPETS, ids=[re.sub(r"\W+", "_", h)[:40] for h, _ in SNIPPETS])
def test_readme_snippet_runs_as_printed(heading, code, capsys):
    namespace = {"__name__": "__readme__"}
    exec(compile(code, f"README.md ({heading})", "exec"), namespace)
    assert capsys.readouterr().out.strip(), "every snippet prints its result"
    check = CHECKS.get(heading)
    if check is not None:
        check(namespace)
