"""One results base for every analysis: named tables, a summary, figures.

An analysis returns a subclass of :class:`Results`. The subclass says what it
holds by implementing three methods, and the base gives every result the same
two verbs, as ROSS's results objects do:

``tables() -> {name: {column: 1-D array}}``
    Data a reader can plot again. Column names carry their unit as a suffix
    (``speed_rpm``, ``frequency_hz``, ``normal_force_N``).
``summary() -> dict``
    Scalars and short lists (JSON types or numpy scalars/arrays).
``figures() -> {name: matplotlib Figure}``
    The figures of the analysis, drawn on the current backend (library code
    never switches the backend; only CLI entry points choose Agg).

``plot()`` returns the figures; ``save(folder)`` writes ``<table>.csv``,
``summary.json`` and ``<figure>.png`` and returns the paths it wrote.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np

__all__ = ["Results", "write_table", "write_json", "to_json_value"]


def to_json_value(value: Any) -> Any:
    """numpy scalars/arrays and paths as JSON types; non-finite floats as strings."""
    if isinstance(value, Mapping):
        return {str(k): to_json_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_json_value(v) for v in value]
    if isinstance(value, np.ndarray):
        return [to_json_value(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        return to_json_value(value.item())
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        # JSON has no inf/nan; a string keeps the file standard and the meaning.
        return repr(value)
    return value


def write_json(path, data: Mapping) -> Path:
    path = Path(path)
    path.write_text(json.dumps(to_json_value(data), indent=2) + "\n")
    return path


def write_table(path, columns: Mapping[str, Any], digits: int | None = None) -> Path:
    """Write equal-length columns as CSV with a header row (floats in repr precision, or to
    ``digits`` significant digits)."""
    path = Path(path)
    names = list(columns)
    arrays = [np.asarray(columns[n]) for n in names]
    lengths = {len(a) for a in arrays}
    if len(lengths) > 1:
        raise ValueError(f"table {path.name}: columns of unequal length {sorted(lengths)}")
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(names)
        for row in zip(*(a.tolist() for a in arrays)):
            if digits is not None:
                row = [f"{v:.{digits}g}" if isinstance(v, float) else v for v in row]
            writer.writerow(row)
    return path


class Results:
    """Base of every analysis result; see the module docstring."""

    # significant digits of the floats save() writes (None: repr, exact); long time series set fewer
    csv_digits: int | None = None

    def tables(self) -> dict[str, Mapping[str, Any]]:
        return {}

    def summary(self) -> dict:
        return {}

    def figures(self) -> dict:
        return {}

    def plot(self) -> dict:
        """The figures of this result, by name."""
        return self.figures()

    def save(self, folder, *, figures: bool = True) -> dict[str, Path]:
        """Write every table as CSV, the summary as JSON and the figures as PNG."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        written: dict[str, Path] = {}
        for name, columns in self.tables().items():
            written[f"{name}.csv"] = write_table(folder / f"{name}.csv", columns, self.csv_digits)
        summary = self.summary()
        if summary:
            written["summary.json"] = write_json(folder / "summary.json", summary)
        if figures:
            import matplotlib.pyplot as plt

            for name, fig in self.figures().items():
                path = folder / f"{name}.png"
                fig.savefig(path, dpi=120, bbox_inches="tight")
                plt.close(fig)
                written[path.name] = path
        return written
