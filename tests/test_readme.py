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
