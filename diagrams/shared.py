"""Built diagrams reused across the cells of a sweep (one small cache per process).

A sweep worker builds a diagram for its first cell and runs every later cell
of the same structure on it, in a fresh Context with the cell's parameters
(the parameters a sweep varies are Drake Context parameters; see
CONTRIBUTING.md). ``structure(scenario)`` is the scenario with those
parameters fixed, so two scenarios one diagram serves map to the same key;
the built handles' ``for_scenario(scenario)`` checks that and returns them
for the cell.
"""

from __future__ import annotations

from typing import Callable

__all__ = ["SharedDiagrams"]


class SharedDiagrams:
    """``shared(scenario)``: the diagram built for ``scenario``'s structure in this process (built
    on first use), as handles for ``scenario``. Keeps the ``size`` most recently built."""

    def __init__(self, build: Callable, structure: Callable, size: int = 4):
        self._build, self._structure, self._size = build, structure, size
        self._built: dict = {}

    def __call__(self, scenario):
        key = self._structure(scenario)
        built = self._built.get(key)
        if built is None:
            if len(self._built) >= self._size:
                self._built.pop(next(iter(self._built)))
            built = self._built[key] = self._build(scenario)
        return built.for_scenario(scenario)
