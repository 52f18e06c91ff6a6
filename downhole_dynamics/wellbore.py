"""The wellbore: survey, centreline by minimum curvature, hole radius, caliper data.

A wellbore is a *survey* (measured depth MD, inclination, azimuth at
stations) turned into a 3-D centreline by the minimum-curvature method, plus a
*hole radius* model giving the radius of the hole wall as a function of MD and
of the angle around the hole axis (measured from the high side, positive
towards the right looking down-hole).

Coordinates are (north, east, TVD) in metres, TVD positive down. Angles are
radians inside; :meth:`Survey.from_field` takes ft and degrees.

Three hole models cover what users have:

* :class:`GaugeHole` - a gauge (bit-size) or cased hole;
* :class:`TabulatedHole` - radius sampled along MD, axisymmetric (one
  diameter per depth) or at several angles (multi-arm caliper); built by
  :func:`read_caliper_csv` or by the rugose-hole generator
  :func:`generate_rugose_hole` (the thesis hole: 150 ft gauge over 235 ft of
  washouts and breakout ledges, seeded so a run is reproducible).

For contact with bodies of revolution carried on a tool string (centralizers,
noses, the tool body) :func:`clearance_envelope` turns a wall profile into the
largest allowed offset of the body axis towards that wall, and
:class:`UniformCubicBSpline` evaluates such tables with continuous first and
second derivatives (the contact force uses the second one, so it must be
continuous).
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path
from typing import Sequence

import numpy as np

from downhole_dynamics import units
from downhole_dynamics.scenario import read_text
from downhole_dynamics.validation import (ParameterError, check_finite, check_nonnegative,
                                          check_positive, check_range, fmt)

__all__ = [
    "Survey", "Centreline", "minimum_curvature", "GaugeHole", "TabulatedHole", "RugoseHoleSpec",
    "generate_rugose_hole", "read_caliper_csv", "Wellbore", "thesis_wellbore",
    "clearance_envelope", "UniformCubicBSpline", "AxisTable", "read_survey_csv", "HIGH_SIDE", "LOW_SIDE",
]

HIGH_SIDE = 0.0          # angle around the axis of the high side, rad
LOW_SIDE = math.pi       # angle of the low side


# --------------------------------------------------------------------------------------
# Survey and minimum curvature
# --------------------------------------------------------------------------------------

def _require_increasing(md: np.ndarray, label: str, what: str) -> None:
    """Refuse the first depth (m) that is not above the one before it."""
    steps = np.diff(md)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise ParameterError(f"{label}[{i}] = {fmt(md[i])} m: {what} (previous {fmt(md[i - 1])} m)")


@dataclasses.dataclass(frozen=True)
class Survey:
    """Survey stations: MD (m), inclination from vertical (rad), azimuth from north (rad)."""

    md: np.ndarray
    inclination: np.ndarray
    azimuth: np.ndarray

    def __post_init__(self):
        md = np.asarray(self.md, dtype=float).ravel()
        inc = np.asarray(self.inclination, dtype=float).ravel()
        azi = np.asarray(self.azimuth, dtype=float).ravel()
        if md.size < 2:
            raise ParameterError(f"survey: {md.size} station(s); give at least 2 (MD, inclination, azimuth)")
        if not (md.size == inc.size == azi.size):
            raise ParameterError(f"survey: MD, inclination and azimuth have {md.size}, {inc.size} and "
                                 f"{azi.size} values; they must have one per station")
        for name, values, unit in (("md", md, "m"), ("inclination", inc, "rad"), ("azimuth", azi, "rad")):
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                raise ParameterError(f"survey.{name}[{bad[0]}] = {values[bad[0]]!r}: must be a finite number")
        _require_increasing(md, "survey.md", "measured depth must increase from station to station")
        bad = np.flatnonzero((inc < 0) | (inc > math.pi))
        if bad.size:
            i = int(bad[0])
            raise ParameterError(f"survey.inclination[{i}] = {fmt(math.degrees(inc[i]))} deg: valid range is "
                                 f"[0, 180] deg")
        object.__setattr__(self, "md", md)
        object.__setattr__(self, "inclination", inc)
        object.__setattr__(self, "azimuth", azi)

    @classmethod
    def from_field(cls, md_ft: Sequence[float], inclination_deg: Sequence[float],
                   azimuth_deg: Sequence[float]) -> "Survey":
        """Survey from ft and degrees (the usual survey listing)."""
        return cls(units.ft_to_m(np.asarray(md_ft, dtype=float)), np.radians(np.asarray(inclination_deg, dtype=float)),
                   np.radians(np.asarray(azimuth_deg, dtype=float)))

    @classmethod
    def straight(cls, length: float, inclination: float, azimuth: float = 0.0, md_top: float = 0.0) -> "Survey":
        """A straight hole of ``length`` m at constant inclination (rad)."""
        check_positive("survey.length", length, "m")
        return cls(np.array([md_top, md_top + length]), np.array([inclination, inclination]),
                   np.array([azimuth, azimuth]))

    @property
    def md_top(self) -> float:
        return float(self.md[0])

    @property
    def md_bottom(self) -> float:
        return float(self.md[-1])


def _unit_tangent(inc, azi):
    """Unit tangent (north, east, down) for inclination/azimuth arrays."""
    return np.stack([np.sin(inc) * np.cos(azi), np.sin(inc) * np.sin(azi), np.cos(inc)], axis=-1)


class Centreline:
    """The 3-D hole axis from minimum curvature; positions anywhere along MD.

    Between stations the axis is the circular arc the minimum-curvature
    method assumes, so :meth:`position` at a station MD returns exactly the
    station coordinates, and the tangent turns at a constant rate (the
    dogleg) within each interval.
    """

    def __init__(self, survey: Survey, origin=(0.0, 0.0, 0.0)):
        self.survey = survey
        md = survey.md
        t = _unit_tangent(survey.inclination, survey.azimuth)
        dot = np.clip(np.einsum("ij,ij->i", t[:-1], t[1:]), -1.0, 1.0)
        self.dogleg = np.arccos(dot)                     # rad per interval
        length = np.diff(md)
        beta = self.dogleg
        small = beta < 1e-9
        ratio = np.where(small, 1.0, 2.0 / np.where(small, 1.0, beta) * np.tan(0.5 * beta))
        steps = 0.5 * length[:, None] * (t[:-1] + t[1:]) * ratio[:, None]
        self.stations = np.vstack([np.asarray(origin, dtype=float), np.asarray(origin) + np.cumsum(steps, axis=0)])
        self.tangents = t
        self._length = length

    # -- interval lookup ------------------------------------------------------------
    def _locate(self, md):
        md = np.asarray(md, dtype=float)
        survey = self.survey
        i = np.clip(np.searchsorted(survey.md, md, side="right") - 1, 0, survey.md.size - 2)
        ell = md - survey.md[i]                 # distance into the interval (may extend beyond the ends)
        return i, ell

    def arc(self, md):
        """Tangent, position, and curvature vector at ``md`` (arrays with a last axis of 3)."""
        i, ell = self._locate(md)
        t1 = self.tangents[i]
        t2 = self.tangents[i + 1]
        beta = self.dogleg[i]
        length = self._length[i]
        straight = beta < 1e-9
        beyond = (ell < 0) | (ell > length)       # extrapolate straight beyond the survey ends
        safe_beta = np.where(straight, 1.0, beta)
        normal = (t2 - np.cos(beta)[..., None] * t1) / np.sin(safe_beta)[..., None]
        radius = length / safe_beta
        theta = np.where(straight, 0.0, ell / radius)
        # straight intervals: tangent t1, position along t1
        theta = np.where(beyond, 0.0, theta)
        tangent = np.where((straight | beyond)[..., None], np.where((ell > length)[..., None], t2, t1),
                           np.cos(theta)[..., None] * t1 + np.sin(theta)[..., None] * normal)
        arc_pos = (radius * np.sin(theta))[..., None] * t1 + (radius * (1 - np.cos(theta)))[..., None] * normal
        line_pos = np.where((ell > length)[..., None],
                            self.stations[i + 1] - self.stations[i] + (ell - length)[..., None] * t2,
                            ell[..., None] * t1)
        position = self.stations[i] + np.where((straight | beyond)[..., None], line_pos, arc_pos)
        curvature = np.where((straight | beyond)[..., None], 0.0,
                             (-np.sin(theta)[..., None] * t1 + np.cos(theta)[..., None] * normal)
                             / radius[..., None])
        return tangent, position, curvature

    def position(self, md) -> np.ndarray:
        """(north, east, TVD) in m at ``md``."""
        return self.arc(md)[1]

    def tangent(self, md) -> np.ndarray:
        return self.arc(md)[0]

    def inclination(self, md) -> np.ndarray:
        return np.arccos(np.clip(self.tangent(md)[..., 2], -1.0, 1.0))

    def frame(self, md):
        """Tangent t, high-side h and right-side r unit vectors, and the curvature
        components (kappa_high, kappa_right) in 1/m, at ``md``.

        h is the direction perpendicular to the axis pointing up (towards the
        high side); for a vertical axis (no high side) it points north.
        """
        t, p, k = self.arc(md)
        up = np.array([0.0, 0.0, -1.0])
        h = up - (t @ up)[..., None] * t
        norm = np.linalg.norm(h, axis=-1)
        north = np.array([1.0, 0.0, 0.0])
        h_vertical = north - (t @ north)[..., None] * t
        h = np.where((norm > 1e-9)[..., None], h / np.where(norm > 1e-9, norm, 1.0)[..., None],
                     h_vertical / np.linalg.norm(h_vertical, axis=-1, keepdims=True))
        r = np.cross(t, h)
        return t, h, r, np.einsum("...i,...i", k, h), np.einsum("...i,...i", k, r), p


def minimum_curvature(survey: Survey, origin=(0.0, 0.0, 0.0)) -> Centreline:
    """The minimum-curvature centreline of ``survey`` starting at ``origin`` (N, E, TVD)."""
    return Centreline(survey, origin)


# --------------------------------------------------------------------------------------
# Hole radius models
# --------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class GaugeHole:
    """A hole of constant diameter (gauge open hole or casing ID) from ``md_top`` to ``md_bottom``."""

    diameter: float
    md_top: float
    md_bottom: float

    def __post_init__(self):
        check_positive("hole.diameter", self.diameter, "m")
        check_finite("hole.md_top", self.md_top, "m")
        if not self.md_bottom > self.md_top:
            raise ParameterError(f"hole.md_bottom = {fmt(self.md_bottom)} m: must be > md_top = "
                                 f"{fmt(self.md_top)} m")

    def radius(self, md, angle=LOW_SIDE):
        return np.full(np.broadcast(np.asarray(md), np.asarray(angle)).shape, 0.5 * self.diameter)

    @property
    def min_radius(self) -> float:
        return 0.5 * self.diameter

    def min_radius_between(self, md_from: float, md_to: float) -> float:
        return 0.5 * self.diameter

    @property
    def max_radius(self) -> float:
        return 0.5 * self.diameter


@dataclasses.dataclass(frozen=True)
class TabulatedHole:
    """Hole radius sampled at MDs (m) and at angles around the axis (rad, from the high side).

    ``radii`` has shape (len(md), len(angles)); one angle means an
    axisymmetric hole (a diameter log). Radius is linear in MD between
    samples and periodic-linear in angle. ``features`` lists what a generator
    put in (ledges, washouts), for plots and reports.
    """

    md: np.ndarray
    radii: np.ndarray
    angles: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(1))
    features: tuple = ()
    source: str = ""

    def __post_init__(self):
        md = np.asarray(self.md, dtype=float).ravel()
        radii = np.asarray(self.radii, dtype=float)
        if radii.ndim == 1:
            radii = radii[:, None]
        angles = np.asarray(self.angles, dtype=float).ravel()
        where = f" ({self.source})" if self.source else ""
        if md.size < 2:
            raise ParameterError(f"hole{where}: {md.size} depth sample(s); give at least 2")
        if radii.shape != (md.size, angles.size):
            raise ParameterError(f"hole{where}: radii have shape {radii.shape}, expected "
                                 f"({md.size}, {angles.size}) = (depths, angles)")
        _require_increasing(md, f"hole{where}: md", "depths must increase")
        if not np.all(np.isfinite(radii)):
            i, j = np.argwhere(~np.isfinite(radii))[0]
            raise ParameterError(f"hole{where}: radius at md = {fmt(md[i])} m, arm {j + 1} is missing (NaN)")
        if np.any(radii <= 0):
            i, j = np.argwhere(radii <= 0)[0]
            raise ParameterError(f"hole{where}: radius at md = {fmt(md[i])} m, arm {j + 1} = "
                                 f"{fmt(radii[i, j])} m: must be > 0")
        object.__setattr__(self, "md", md)
        object.__setattr__(self, "radii", radii)
        object.__setattr__(self, "angles", angles)

    @property
    def md_top(self) -> float:
        return float(self.md[0])

    @property
    def md_bottom(self) -> float:
        return float(self.md[-1])

    @property
    def axisymmetric(self) -> bool:
        return self.angles.size == 1

    def radius(self, md, angle=LOW_SIDE):
        """Wall radius (m) at ``md`` (m) and ``angle`` (rad from the high side); broadcasts."""
        md, angle = np.broadcast_arrays(np.asarray(md, dtype=float), np.asarray(angle, dtype=float))
        if self.axisymmetric:
            return np.interp(md, self.md, self.radii[:, 0])
        # per-arm profiles at md, then periodic interpolation in angle
        n = self.angles.size
        order = np.argsort(np.mod(self.angles, 2 * math.pi))
        arms = np.mod(self.angles[order], 2 * math.pi)
        per_arm = np.stack([np.interp(md, self.md, self.radii[:, k]) for k in order], axis=-1)
        a = np.mod(angle, 2 * math.pi)
        ext_angles = np.concatenate([arms[-1:] - 2 * math.pi, arms, arms[:1] + 2 * math.pi])
        j = np.clip(np.searchsorted(ext_angles, a, side="right") - 1, 0, n)
        lo, hi = ext_angles[j], ext_angles[j + 1]
        w = (a - lo) / (hi - lo)
        ext = np.concatenate([per_arm[..., -1:], per_arm, per_arm[..., :1]], axis=-1)
        r_lo = np.take_along_axis(ext, j[..., None], axis=-1)[..., 0]
        r_hi = np.take_along_axis(ext, (j + 1)[..., None], axis=-1)[..., 0]
        return (1 - w) * r_lo + w * r_hi

    @property
    def min_radius(self) -> float:
        return float(self.radii.min())

    def min_radius_between(self, md_from: float, md_to: float) -> float:
        inside = (self.md >= md_from) & (self.md <= md_to)
        ends = self.radius(np.array([md_from, md_to])[:, None], self.angles[None, :]).min()
        return float(min(self.radii[inside].min(), ends)) if inside.any() else float(ends)

    @property
    def max_radius(self) -> float:
        return float(self.radii.max())


# --------------------------------------------------------------------------------------
# The rugose-hole generator (thesis hole)
# --------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class RugoseHoleSpec:
    """What the generator builds, SI inside (see :meth:`thesis`).

    Layout along MD from ``md_top``: a gauge section (``gauge_length``), the
    rugose section (``rugose_length``), and a gauge ``tail_length`` below it
    (so a string that passes the rugose section keeps running). The rugose
    section is a series of cells, each a hard layer near gauge followed by a
    washed-out soft layer; the transition from washout back to hard rock below
    it is a *breakout ledge*, a cone of steep wall angle (``ledge_angle_deg``,
    from the hole axis), the opening transition a gentler cone. Washout
    diameters are drawn between gauge and ``max_diameter`` (the largest is
    set to it exactly), skewed towards modest enlargements. ``roughness`` adds
    smooth random enlargement (0..roughness) over the rugose section.
    ``breakout_enlargement`` > 0 makes the washouts non-axisymmetric: the
    enlargement is scaled by ``1 - breakout_enlargement * sin^2(angle - breakout_angle)``.
    """

    gauge_diameter: float = units.in_to_m(8.5)
    max_diameter: float = units.in_to_m(24.0)
    gauge_length: float = units.ft_to_m(150.0)
    rugose_length: float = units.ft_to_m(235.0)
    tail_length: float = units.ft_to_m(150.0)
    mean_cell_length: float = units.ft_to_m(12.0)
    washout_fraction: float = 0.55
    ledge_angle_deg: tuple = (45.0, 80.0)
    opening_angle_deg: tuple = (15.0, 45.0)
    washout_skew: float = 2.5
    hard_enlargement: float = units.in_to_m(0.5)
    roughness: float = units.in_to_m(0.5)
    roughness_length: float = units.ft_to_m(1.5)
    breakout_enlargement: float = 0.0
    breakout_angle_deg: float = 90.0
    resolution: float = units.in_to_m(0.25)
    md_top: float = 0.0
    seed: int = 1

    def __post_init__(self):
        check_positive("hole.gauge_diameter", self.gauge_diameter, "m")
        if not self.max_diameter >= self.gauge_diameter:
            raise ParameterError(f"hole.max_diameter = {fmt(units.m_to_in(self.max_diameter))} in: must be >= "
                                 f"gauge_diameter = {fmt(units.m_to_in(self.gauge_diameter))} in")
        check_nonnegative("hole.gauge_length", self.gauge_length, "m")
        check_nonnegative("hole.rugose_length", self.rugose_length, "m")
        check_nonnegative("hole.tail_length", self.tail_length, "m")
        if self.gauge_length + self.rugose_length + self.tail_length <= 0:
            raise ParameterError("hole: gauge_length + rugose_length + tail_length must be > 0")
        check_positive("hole.mean_cell_length", self.mean_cell_length, "m")
        check_range("hole.washout_fraction", self.washout_fraction, 0.0, 0.9)
        for name in ("ledge_angle_deg", "opening_angle_deg"):
            low, high = getattr(self, name)
            check_range(f"hole.{name}[0]", low, 1.0, 89.0, "deg")
            check_range(f"hole.{name}[1]", high, low, 89.0, "deg")
        check_positive("hole.washout_skew", self.washout_skew)
        check_nonnegative("hole.hard_enlargement", self.hard_enlargement, "m")
        check_nonnegative("hole.roughness", self.roughness, "m")
        check_positive("hole.roughness_length", self.roughness_length, "m")
        check_range("hole.breakout_enlargement", self.breakout_enlargement, 0.0, 1.0)
        check_positive("hole.resolution", self.resolution, "m")
        if self.resolution > units.in_to_m(2.0):
            raise ParameterError(f"hole.resolution = {fmt(units.m_to_in(self.resolution))} in: valid range is "
                                 f"(0, 2] in (ledges need a fine sampling)")

    @classmethod
    def thesis(cls, seed: int = 1, **changes) -> "RugoseHoleSpec":
        """The thesis hole (digest section 1.2): 150 ft of 8.5 in gauge over 235 ft rugose, 24 in max."""
        return cls(seed=seed, **changes)

    @property
    def length(self) -> float:
        return self.gauge_length + self.rugose_length + self.tail_length


def generate_rugose_hole(spec: RugoseHoleSpec) -> TabulatedHole:
    """Build the hole of ``spec``; the same seed gives the same hole, sample for sample."""
    rng = np.random.default_rng(spec.seed)
    h = spec.resolution
    n = int(math.ceil(spec.length / h)) + 1
    md_rel = np.arange(n) * h
    r_gauge = 0.5 * spec.gauge_diameter
    r_max = 0.5 * spec.max_diameter
    radius = np.full(n, r_gauge)
    enlargement = np.zeros(n)            # washout part, the one a breakout shape may scale
    features = []

    start, stop = spec.gauge_length, spec.gauge_length + spec.rugose_length
    # cells: [hard layer][opening cone][washout][ledge cone]
    cells = []
    z = start
    while z < stop - 1e-9:
        length = min(spec.mean_cell_length * rng.uniform(0.5, 1.5), stop - z)
        cells.append((z, length))
        z += length
    if cells:
        washouts = r_gauge + (r_max - r_gauge) * rng.uniform(0.0, 1.0, len(cells)) ** spec.washout_skew
        washouts[int(np.argmax(washouts))] = r_max          # the thesis maximum is reached once
        hard = r_gauge + spec.hard_enlargement * rng.uniform(0.0, 1.0, len(cells) + 1)
        ledge_angles = np.radians(rng.uniform(*spec.ledge_angle_deg, len(cells)))
        open_angles = np.radians(rng.uniform(*spec.opening_angle_deg, len(cells)))
        for k, (z0, length) in enumerate(cells):
            r_hard, r_next = hard[k], hard[k + 1]
            r_wash = max(washouts[k], r_hard, r_next)             # a washout is never tighter than the rock around it
            rise, drop = max(r_wash - r_hard, 0.0), max(r_wash - r_next, 0.0)
            open_len, ledge_len = rise / math.tan(open_angles[k]), drop / math.tan(ledge_angles[k])
            wash_len = spec.washout_fraction * length
            # cones must fit the cell: shrink the washout first, then steepen the cones
            hard_len = length - wash_len - open_len - ledge_len
            if hard_len < 0.2 * length:
                scale = 0.8 * length / max(wash_len + open_len + ledge_len, 1e-12)
                wash_len, open_len, ledge_len = wash_len * scale, open_len * scale, ledge_len * scale
                hard_len = length - wash_len - open_len - ledge_len
            z_open = z0 + hard_len
            z_wash = z_open + open_len
            z_ledge = z_wash + wash_len
            z_end = z_ledge + ledge_len
            i = slice(int(round(z0 / h)), int(round(z_end / h)) + 1)
            zz = md_rel[i]
            base = np.full(zz.size, min(r_hard, r_next))      # hard rock; the rest is washout (may be shaped)
            shape = np.interp(zz, [z0, z_open, z_wash, z_ledge, z_end],
                              [r_hard, r_hard, r_wash, r_wash, r_next])
            radius[i] = base
            enlargement[i] = shape - base
            features.append({"kind": "washout", "md": spec.md_top + z_wash, "length": wash_len,
                             "diameter": 2 * r_wash})
            features.append({"kind": "ledge", "md": spec.md_top + z_ledge, "height": drop,
                             "angle_deg": math.degrees(ledge_angles[k]) if ledge_len > 0 else 90.0})
        if spec.roughness > 0:
            # smooth random enlargement: white noise filtered by a Gaussian of the given length
            m = int(round(3 * spec.roughness_length / h))
            kernel = np.exp(-0.5 * (np.arange(-m, m + 1) * h / spec.roughness_length) ** 2)
            noise = np.convolve(rng.standard_normal(n + 2 * m), kernel / kernel.sum(), mode="valid")[:n]
            noise = (noise - noise.min()) / max(np.ptp(noise), 1e-12)
            rugose = (md_rel >= start) & (md_rel <= stop)
            radius = radius + np.where(rugose, spec.roughness * noise, 0.0)
    if spec.breakout_enlargement > 0:
        angles = np.linspace(0.0, 2 * math.pi, 8, endpoint=False)
        factor = 1.0 - spec.breakout_enlargement * np.sin(angles - math.radians(spec.breakout_angle_deg)) ** 2
        radii = np.minimum(radius[:, None] + enlargement[:, None] * factor[None, :], r_max)
    else:
        angles = np.zeros(1)
        radii = np.minimum(radius + enlargement, r_max)[:, None]
    return TabulatedHole(spec.md_top + md_rel, radii, angles, tuple(features),
                         source=f"rugose generator, seed {spec.seed}")


# --------------------------------------------------------------------------------------
# Caliper files
# --------------------------------------------------------------------------------------

_LENGTH_UNITS = units.DIMENSIONS["length"]


def _csv_table(path, expected: str):
    """(path, header line number, stripped header, data rows as (line number, cells)); ``#`` lines skipped."""
    path = Path(path)
    # read_text: UTF-8 with or without a BOM; binary and non-UTF-8 files are refused in one line
    rows = [(n, row) for n, row in enumerate(csv.reader(read_text(path).splitlines()), start=1)
            if row and not row[0].lstrip().startswith("#")]
    if not rows:
        raise ParameterError(f"{path}: no data (expected a header {expected})")
    header_line, header = rows[0]
    return path, header_line, [h.strip() for h in header], rows[1:]


def _column_unit(name: str, prefix: str, path, line: int) -> float:
    unit = name[len(prefix):].lstrip("_")
    if unit not in _LENGTH_UNITS:
        raise ParameterError(f"{path}:{line}: column {name!r}: unknown length unit {unit!r}; "
                             f"write e.g. {prefix}_ft, {prefix}_in or {prefix}_m")
    return _LENGTH_UNITS[unit]


def read_caliper_csv(path, *, max_gap: float = units.ft_to_m(5.0)) -> TabulatedHole:
    """Read a caliper log: ``md_<unit>,diameter_<unit>`` or ``md_<unit>,r1_<unit>,...,rN_<unit>``.

    Multi-arm radii are taken as equally spaced around the axis starting at
    the high side. Lines starting with ``#`` are comments. A missing value, a
    non-positive radius, a depth that does not increase or a jump in depth
    larger than ``max_gap`` (m) is refused with the line number.
    """
    path, header_line, header, rows = _csv_table(path, "md_<unit>,diameter_<unit> or md_<unit>,r1_<unit>,...")
    if not header[0].startswith("md"):
        raise ParameterError(f"{path}:{header_line}: first column {header[0]!r} must be the depth, e.g. md_ft")
    md_factor = _column_unit(header[0], "md", path, header_line)
    if len(header) == 2 and header[1].startswith("diameter"):
        factors = [0.5 * _column_unit(header[1], "diameter", path, header_line)]
    elif len(header) >= 2 and all(h.startswith("r") for h in header[1:]):
        factors = [_column_unit(h, h.split("_")[0], path, header_line) for h in header[1:]]
    else:
        raise ParameterError(f"{path}:{header_line}: columns {header}: expected md_<unit>,diameter_<unit> "
                             f"or md_<unit>,r1_<unit>,...,rN_<unit>")
    md, radii = [], []
    for line, row in rows:
        if len(row) != len(header):
            raise ParameterError(f"{path}:{line}: {len(row)} values, expected {len(header)} ({','.join(header)})")
        values = []
        for name, text in zip(header, row):
            try:
                value = float(text)
            except ValueError:
                raise ParameterError(f"{path}:{line}: {name} = {text.strip()!r}: missing or not a number") from None
            if not math.isfinite(value):
                raise ParameterError(f"{path}:{line}: {name} = {text.strip()}: missing value (gap in the log)")
            values.append(value)
        depth = values[0] * md_factor
        if md and depth <= md[-1]:
            raise ParameterError(f"{path}:{line}: {header[0]} = {values[0]:g}: depth must increase "
                                 f"(previous {md[-1] / md_factor:g})")
        if md and depth - md[-1] > max_gap:
            raise ParameterError(f"{path}:{line}: gap of {fmt(units.m_to_ft(depth - md[-1]))} ft in the log "
                                 f"after {header[0]} = {md[-1] / md_factor:g}; the largest allowed is "
                                 f"{fmt(units.m_to_ft(max_gap))} ft")
        r = [v * f for v, f in zip(values[1:], factors)]
        for name, value, radius_value in zip(header[1:], values[1:], r):
            if radius_value <= 0:
                raise ParameterError(f"{path}:{line}: {name} = {value:g}: must be > 0")
        md.append(depth)
        radii.append(r)
    n_arms = len(factors)
    angles = np.zeros(1) if n_arms == 1 else np.arange(n_arms) * 2 * math.pi / n_arms
    return TabulatedHole(np.array(md), np.array(radii), angles, source=str(path))


# --------------------------------------------------------------------------------------
# Wellbore = survey + hole
# --------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Wellbore:
    """A survey and a hole radius model over the same MD range."""

    survey: Survey
    hole: GaugeHole | TabulatedHole

    def __post_init__(self):
        if self.hole.md_bottom > self.survey.md_bottom + 1e-6 or self.hole.md_top < self.survey.md_top - 1e-6:
            raise ParameterError(f"hole MD range [{fmt(self.hole.md_top)}, {fmt(self.hole.md_bottom)}] m must lie "
                                 f"inside the survey [{fmt(self.survey.md_top)}, {fmt(self.survey.md_bottom)}] m")
        object.__setattr__(self, "_centreline", Centreline(self.survey))

    @property
    def centreline(self) -> Centreline:
        return self._centreline

    @property
    def md_top(self) -> float:
        return self.hole.md_top

    @property
    def md_bottom(self) -> float:
        return self.hole.md_bottom

    def radius(self, md, angle=LOW_SIDE):
        return self.hole.radius(md, angle)


def thesis_wellbore(seed: int = 1, inclination_deg: float = 60.0, **hole_changes) -> Wellbore:
    """The thesis wellbore: a straight 60 deg hole, 150 ft gauge over 235 ft rugose (+ a gauge tail)."""
    spec = RugoseHoleSpec.thesis(seed=seed, **hole_changes)
    check_range("inclination", inclination_deg, 0.0, 180.0, "deg")
    hole = generate_rugose_hole(spec)
    survey = Survey.straight(hole.md_bottom - hole.md_top, math.radians(inclination_deg), md_top=hole.md_top)
    return Wellbore(survey, hole)


# --------------------------------------------------------------------------------------
# Clearance envelopes for bodies of revolution, and their smooth evaluation
# --------------------------------------------------------------------------------------

def clearance_envelope(wall_radius: np.ndarray, spacing: float, body_offset: np.ndarray,
                       body_radius: np.ndarray) -> np.ndarray:
    """Largest offset of a body axis towards one wall, at every wall sample.

    ``wall_radius[i]`` is the wall's distance from the hole axis at MD
    ``md0 + i * spacing`` on one side of the hole. The body is a surface of
    revolution about its own axis (kept parallel to the hole axis) with radius
    ``body_radius[k]`` at axial offset ``body_offset[k]`` (multiples of
    ``spacing``) from its reference point. Returns ``G`` with
    ``G[i] = min_k (wall_radius[i + k] - body_radius[k])``: the body whose
    reference point is at sample i touches the wall when its axis is ``G[i]``
    from the hole axis towards that wall. For a sphere this is the exact
    in-plane non-penetration condition; the wall is continued at its end
    values beyond the table.
    """
    wall = np.asarray(wall_radius, dtype=float)
    shifts = np.rint(np.asarray(body_offset, dtype=float) / spacing).astype(int)
    pad = int(np.max(np.abs(shifts)))
    padded = np.concatenate([np.full(pad, wall[0]), wall, np.full(pad, wall[-1])])
    n = wall.size
    envelope = np.full(n, np.inf)
    for shift, radius in zip(shifts, np.asarray(body_radius, dtype=float)):
        np.minimum(envelope, padded[pad + shift: pad + shift + n] - radius, out=envelope)
    return envelope


class UniformCubicBSpline:
    """Rows of uniform cubic B-splines sharing one knot grid, evaluated with numpy.

    The control points are the samples themselves (no solve): the curve is
    C^2, stays within the range of the samples (no overshoot at ledges) and
    differs from them by O(h^2 * curvature), i.e. the samples are smoothed
    over about one grid spacing. ``evaluate(row, x)`` returns value, first and
    second derivative for arrays of row indices and abscissae; outside the
    grid the end values continue flat (zero derivatives).

    Each interval's cubic is stored as polynomial coefficients, so one gather
    and a Horner evaluation serve all rows at once.
    """

    def __init__(self, x0: float, spacing: float, samples: np.ndarray):
        samples = np.atleast_2d(np.asarray(samples, dtype=float))
        self.x0 = float(x0)
        self.h = float(spacing)
        self.n = samples.shape[1]
        # pad two samples each side so every interval has its four control points
        p = np.concatenate([samples[:, :1], samples[:, :1], samples, samples[:, -1:], samples[:, -1:]], axis=1)
        p0, p1, p2, p3 = p[:, 1:-4], p[:, 2:-3], p[:, 3:-2], p[:, 4:-1]      # interval i uses P[i-1..i+2]
        poly = np.stack([(p0 + 4 * p1 + p2) / 6, (p2 - p0) / 2, (p0 - 2 * p1 + p2) / 2,
                         (-p0 + 3 * p1 - 3 * p2 + p3) / 6], axis=-1)          # (rows, n - 1, 4)
        self.intervals = self.n - 1
        self.poly = poly.reshape(-1, 4)

    def evaluate(self, row, x):
        u_raw = (np.asarray(x, dtype=float) - self.x0) * (1.0 / self.h)
        u = np.clip(u_raw, 0.0, self.n - 1.0)
        i = np.minimum(u.astype(int), self.intervals - 1)
        t = u - i
        a = self.poly[np.asarray(row) * self.intervals + i]
        a0, a1, a2, a3 = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
        value = a0 + t * (a1 + t * (a2 + t * a3))
        inside = u == u_raw
        d1 = (a1 + t * (2.0 * a2 + 3.0 * a3 * t)) * (inside / self.h)
        d2 = (2.0 * a2 + 6.0 * a3 * t) * (inside / (self.h * self.h))
        return value, d1, d2


class AxisTable:
    """Inclination, its rate and TVD along MD, sampled for fast lookup by the dynamic model.

    The tool-string model moves in the vertical plane of the hole; this table
    is its view of the axis. :meth:`check_planar` refuses a hole whose axis
    turns out of that plane (azimuth changes) over the run.
    """

    def __init__(self, wellbore: Wellbore, md_from: float, md_to: float, spacing: float = 0.05):
        self.md = np.arange(md_from, md_to + spacing, spacing)
        t, h, r, k_high, k_right, p = wellbore.centreline.frame(self.md)
        self.inclination = np.arccos(np.clip(t[:, 2], -1.0, 1.0))
        self.inclination_rate = k_high               # d(inclination)/d(md) in the vertical plane, 1/m
        self.out_of_plane_curvature = k_right
        self.tvd = p[:, 2]
        self.position = p
        self.high_side = h
        self.tangent = t
        self.straight = bool(np.ptp(self.inclination) < 1e-12 and np.max(np.abs(k_high)) < 1e-12)

    def check_planar(self, tolerance: float = math.radians(0.1) / units.ft_to_m(100.0)):
        worst = float(np.max(np.abs(self.out_of_plane_curvature)))
        if worst > tolerance:
            i = int(np.argmax(np.abs(self.out_of_plane_curvature)))
            per_100ft = math.degrees(worst) * units.ft_to_m(100.0)
            raise ParameterError(f"survey: the hole turns out of its vertical plane by {per_100ft:.3g} deg/100 ft "
                                 f"at MD {units.m_to_ft(self.md[i]):.1f} ft; the dynamic tool-string model is "
                                 f"planar and allows at most "
                                 f"{math.degrees(tolerance) * units.ft_to_m(100.0):.3g} deg/100 ft "
                                 f"(use the soft-string planner for 3-D surveys)")

    def lookup(self, md):
        """(inclination, inclination rate, TVD) at ``md``; linear interpolation."""
        return (np.interp(md, self.md, self.inclination), np.interp(md, self.md, self.inclination_rate),
                np.interp(md, self.md, self.tvd))


def read_survey_csv(path) -> Survey:
    """Read ``md_<unit>,inclination_deg,azimuth_deg`` rows (``#`` comments allowed)."""
    path, header_line, header, rows = _csv_table(path, "md_ft,inclination_deg,azimuth_deg")
    if len(header) != 3 or not header[0].startswith("md") or header[1] != "inclination_deg" \
            or header[2] != "azimuth_deg":
        raise ParameterError(f"{path}:{header_line}: columns {header}: expected md_<unit>,inclination_deg,azimuth_deg")
    factor = _column_unit(header[0], "md", path, header_line)
    if len(rows) < 2:
        raise ParameterError(f"{path}: {len(rows)} survey station(s) below the header; give at least 2")
    values = []
    for line, row in rows:
        if len(row) != 3:
            raise ParameterError(f"{path}:{line}: {len(row)} values, expected 3 (md, inclination, azimuth)")
        try:
            values.append([float(v) for v in row])
        except ValueError:
            raise ParameterError(f"{path}:{line}: {row}: every value must be a number") from None
    data = np.array(values)
    for k, (line, _) in enumerate(rows):
        if not 0.0 <= data[k, 1] <= 180.0:
            raise ParameterError(f"{path}:{line}: inclination_deg = {data[k, 1]:g}: valid range is [0, 180] deg")
        if k and data[k, 0] <= data[k - 1, 0]:
            raise ParameterError(f"{path}:{line}: {header[0]} = {data[k, 0]:g}: measured depth must increase "
                                 f"(previous {data[k - 1, 0]:g})")
    return Survey(data[:, 0] * factor, np.radians(data[:, 1]), np.radians(data[:, 2]))
