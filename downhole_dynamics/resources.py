"""Where the shipped scenario files are, in a checkout and in an installed wheel alike.

The scenario TOMLs live in ``diagrams/scenarios/`` (installed as
``downhole_dynamics/diagrams/scenarios/``). The folder is found from the
package's import location without importing ``downhole_dynamics.diagrams``
(which loads pydrake), so core modules may name a shipped file.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

__all__ = ["scenario_dir", "scenario_file"]


def scenario_dir() -> Path:
    spec = importlib.util.find_spec("downhole_dynamics.diagrams")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError("downhole_dynamics.diagrams is not installed: run `pip install -e .` (or `make venv`)")
    return Path(next(iter(spec.submodule_search_locations))) / "scenarios"


def scenario_file(name: str) -> Path:
    """A shipped scenario by file name (``thesis_bha.toml``)."""
    return scenario_dir() / name
