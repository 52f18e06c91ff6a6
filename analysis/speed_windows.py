"""Safe rotary-speed windows from the critical speeds of a Campbell analysis.

Every critical speed ``n_c`` of a chosen excitation order gets a band
``[n_c (1 - margin), n_c (1 + margin)]`` to avoid; what is left of the speed
range is the set of windows to use. Which crossings count:

* order 1 (mass unbalance): only forward (and mixed) lateral whirl. A
  rotating unbalance is a forward-rotating force and does not excite the
  backward whirl of an isotropic rotor, nor axial or torsional modes.
* other orders (blade pass, user orders, set by the bit or the formation):
  every crossing, whatever the whirl.
* modes with damping ratio at or above ``critically_damped_zeta`` (default
  0.2, an amplification factor of 2.5 or less, API 684's "critically
  damped") need no margin.

From Python::

    from downhole_dynamics.analysis.campbell import campbell
    from downhole_dynamics.analysis.speed_windows import speed_windows
    result = campbell(thesis_bha(), rpm=np.linspace(0, 200, 41), excitations=(1,))
    windows = speed_windows(result, margin=0.10)
    windows.avoid, windows.use          # lists of (start_rpm, end_rpm)
    windows.to_csv("out/speed_windows.csv")

``analysis/campbell.py`` writes ``speed_windows.csv`` and shades the bands
to avoid on the Campbell diagram (``--margin`` in %).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from downhole_dynamics.results import Results
from downhole_dynamics.validation import ParameterError, check_range

__all__ = ["SpeedWindows", "speed_windows", "merge_bands", "WINDOW_COLUMNS"]

WINDOW_COLUMNS = ("kind", "start_rpm", "end_rpm", "critical_speeds_rpm", "orders")


def merge_bands(bands) -> list[tuple[float, float]]:
    """Union of closed intervals, sorted and merged where they overlap or touch."""
    merged: list[list[float]] = []
    for lo, hi in sorted(bands):
        if merged and lo <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi])
    return [(float(lo), float(hi)) for lo, hi in merged]


@dataclass
class SpeedWindows(Results):
    """Speed bands to avoid and windows to use over ``speed_range`` (rpm)."""

    speed_range: tuple[float, float]
    margin: float
    avoid: list[tuple[float, float]]
    use: list[tuple[float, float]]
    critical: list[dict] = field(default_factory=list)   # the critical speeds that set the bands

    def _rows(self):
        rows = []
        for kind, bands in (("avoid", self.avoid), ("use", self.use)):
            for lo, hi in bands:
                inside = [c for c in self.critical if lo <= c["rpm"] <= hi] if kind == "avoid" else []
                rows.append(dict(kind=kind, start_rpm=lo, end_rpm=hi,
                                 critical_speeds_rpm=" ".join(f"{c['rpm']:.6g}" for c in inside),
                                 orders=" ".join(sorted({f"{c['excitation']}X" for c in inside}))))
        return sorted(rows, key=lambda r: r["start_rpm"])

    def tables(self):
        rows = self._rows()
        return {"speed_windows": {name: [r[name] for r in rows] for name in WINDOW_COLUMNS}}

    def summary(self):
        return {"speed_range_rpm": list(self.speed_range), "margin": self.margin, "avoid_rpm": self.avoid,
                "use_rpm": self.use, "n_critical_speeds": len(self.critical)}

    def to_csv(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=WINDOW_COLUMNS)
            writer.writeheader()
            for row in self._rows():
                writer.writerow({**row, "start_rpm": f"{row['start_rpm']:.6g}", "end_rpm": f"{row['end_rpm']:.6g}"})
        return path

    def describe(self) -> str:
        """One line per kind, for the CLI."""
        def fmt(bands):
            return ", ".join(f"{lo:.4g}-{hi:.4g}" for lo, hi in bands) or "none"
        return (f"speed windows (margin ±{100 * self.margin:g} %): use {fmt(self.use)} rpm; "
                f"avoid {fmt(self.avoid)} rpm")


def speed_windows(campbell_result, orders=None, margin: float = 0.10, *, unbalance_orders=(1,),
                  critically_damped_zeta: float = 0.2, speed_range=None) -> SpeedWindows:
    """Bands to avoid around the critical speeds of ``orders`` (default: the
    result's excitations) and the windows left to use, within ``speed_range``
    (default: the analysed rpm range). See the module docstring for which
    crossings count."""
    check_range("margin", margin, 0.0, 1.0, "", low_inclusive=False, high_inclusive=False)
    check_range("critically_damped_zeta", critically_damped_zeta, 0.0, 1.0, "")
    rpm = campbell_result.rpm
    low, high = (float(rpm[0]), float(rpm[-1])) if speed_range is None else map(float, speed_range)
    if not high > low:
        raise ParameterError(f"speed_range = ({low:g}, {high:g}) rpm: the end must exceed the start")
    orders = tuple(orders or campbell_result.excitations)
    crossings = campbell_result.critical_speeds(orders)
    zeta = campbell_result.damping_ratio
    chosen = []
    for c in crossings:
        if c["excitation"] in unbalance_orders and c["whirl"] not in ("forward", "mixed"):
            continue
        # damping of the crossing mode at the nearest analysed speed
        i = int(np.argmin(np.abs(rpm - c["rpm"])))
        if zeta[i, c["mode"] - 1] >= critically_damped_zeta:
            continue
        chosen.append(c)
    bands = merge_bands((c["rpm"] * (1 - margin), c["rpm"] * (1 + margin)) for c in chosen)
    avoid = [(max(lo, low), min(hi, high)) for lo, hi in bands if hi > low and lo < high]
    use, start = [], low
    for lo, hi in avoid:
        if lo > start:
            use.append((start, lo))
        start = max(start, hi)
    if start < high:
        use.append((start, high))
    return SpeedWindows(speed_range=(low, high), margin=margin, avoid=avoid, use=use, critical=chosen)
