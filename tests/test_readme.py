"""The README's Python example runs as printed (so it cannot rot)."""

import re
from pathlib import Path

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
    # mu = 0.15 ends in backward-whirl rolling: whirl = -(R/r) phidot, R/r = 0.05/0.0025 = 20 (r ~ clearance)
    assert stats["ratio"] < -15.0
    assert res.events[0].from_mode == "free"


def test_readme_wireline_example_runs(capsys):
    namespace = {}
    exec(compile(_block_after("## Wireline conveyance"), "README.md", "exec"), namespace)
    result = namespace["result"]
    # 20 s at 8000 ft/h = 44 ft: the string rides on its Teflon centralizers (mu_k 0.05), mostly in the
    # 60 deg gauge hole (the nose enters the rugose section after 10 ft), so the mean stays within 5 % of
    # the gauge hand calculation W (cos 60 - 0.05 sin 60) = 2620 lb * 0.457 = 1197 lbf
    assert abs(result.mean_tension_lbf - 1197.0) < 0.05 * 1197.0
    assert result.stuck_seconds == 0.0
