"""Parameter-sweep runner. Placeholder for the issue-14 runner (same API, serial loop); replaced at merge.

    results = run_sweep(cell_fn, [{"mu": 0.05}, {"mu": 0.1}])
    results.rows      # one dict per cell: its keys, the result's keys and status "done" | "failed"

``cell_fn(cell: dict) -> dict`` is a top-level (picklable) function returning
one flat row. This placeholder runs the cells one after the other and ignores
``out_dir``, ``workers``, ``scheduler``, ``resume`` and ``overwrite``.
"""

from __future__ import annotations

import dataclasses

__all__ = ["run_sweep", "SweepResults"]


@dataclasses.dataclass
class SweepResults:
    rows: list[dict]


def run_sweep(cell_fn, cells, out_dir=None, *, workers=1, scheduler=None, resume=False, overwrite=False,
              desc="") -> SweepResults:
    from tqdm.auto import tqdm
    rows = []
    for cell in tqdm(list(cells), desc=desc or None, unit="cell", disable=None, leave=False):
        try:
            rows.append({**cell, **cell_fn(dict(cell)), "status": "done"})
        except KeyboardInterrupt:
            raise
        except Exception as error:  # a failed cell is a row, not the end of the sweep
            rows.append({**cell, "status": "failed", "error": f"{type(error).__name__}: {error}"})
    return SweepResults(rows)
