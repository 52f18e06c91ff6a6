"""Steady soft-string tension along a well (Johancsik et al. 1984): the torque-and-drag
law the wireline cable model (the cable above the tool string's head) and the
soft-string planner (:mod:`downhole_dynamics.analysis.soft_string`) both use.

    from downhole_dynamics.soft_string import StringSection, soft_string_tension
    md, tension, normal = soft_string_tension(centreline, [StringSection(0.0, 3000.0, 60.0, 0.3)], "pull_out")

The string is soft: no bending stiffness, it lies on the low side of the hole
and its tension follows the centreline. ``MOTIONS`` gives the direction friction
acts in (``run_in``: up the hole, ``pull_out``: down, ``static``: none).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from downhole_dynamics import units
from downhole_dynamics.validation import ParameterError, check_choice, check_nonnegative, check_positive, check_range, fmt

__all__ = ["MOTIONS", "StringSection", "section_at", "soft_string_tension"]

MOTIONS = {"run_in": -1.0, "pull_out": 1.0, "static": 0.0}


@dataclasses.dataclass(frozen=True)
class StringSection:
    """A stretch of string between two MDs (m) with its (buoyed) weight per length (N/m) and friction."""

    md_top: float
    md_bottom: float
    weight_per_length: float
    friction: float

    def __post_init__(self):
        if not self.md_bottom > self.md_top:
            raise ParameterError(f"section md_bottom = {fmt(self.md_bottom)} m: must be > md_top = "
                                 f"{fmt(self.md_top)} m")
        check_nonnegative("section.weight_per_length", self.weight_per_length, "N/m")
        check_range("section.friction", self.friction, 0.0, 2.0)


def section_at(sections, md):
    """The section of ``sections`` that covers MD ``md`` (m)."""
    for section in sections:
        if section.md_top - 1e-9 <= md <= section.md_bottom + 1e-9:
            return section
    raise ParameterError(f"no string section covers MD {fmt(md)} m")


def soft_string_tension(centreline, sections, motion: str, bottom_tension: float = 0.0, *,
                        method: str = "johancsik", max_element: float = units.ft_to_m(10.0),
                        rtol: float = 1e-10):
    """Tension along a soft string from its bottom up; returns (md, tension N, normal force per length N/m).

    ``sections`` cover a contiguous MD range (any order). ``motion`` is
    ``run_in`` (friction acts up the hole), ``pull_out`` (down) or ``static``.
    ``method="johancsik"`` is the element recursion of Johancsik et al.
    (1984): for an element of weight W between inclinations/azimuths at its
    ends, ``F_n = sqrt((T dphi sin a)^2 + (T dalpha + W sin a)^2)`` and
    ``dT = W cos a +- mu F_n`` (dalpha, dphi taken top minus bottom), with
    elements no longer than ``max_element`` and breaks at every survey
    station. ``method="ode"`` integrates the continuous balance
    ``dT/dmd = -w cos a -+ mu |T dt/dmd + w g_perp|`` with scipy (``rtol``),
    interval by interval; it gives the capstan ``exp(mu beta)`` exactly in a
    weightless arc.
    """
    check_choice("motion", motion, MOTIONS)
    check_choice("method", method, ("johancsik", "ode"))
    check_positive("max_element", max_element, "m")
    sign = MOTIONS[motion]
    sections = sorted(sections, key=lambda s: s.md_top)
    for upper, lower in zip(sections[:-1], sections[1:]):
        if abs(upper.md_bottom - lower.md_top) > 1e-6:
            raise ParameterError(f"string sections must be contiguous: one ends at {fmt(upper.md_bottom)} m, "
                                 f"the next starts at {fmt(lower.md_top)} m")
    top, bottom = sections[0].md_top, sections[-1].md_bottom
    stations = centreline.survey.md
    breaks = {top, bottom} | {s.md_top for s in sections} | {float(m) for m in stations if top < m < bottom}
    breaks = np.array(sorted(breaks))
    grid = [breaks[0]]
    for a, b in zip(breaks[:-1], breaks[1:]):
        n = max(int(math.ceil((b - a) / max_element - 1e-9)), 1)
        grid.extend(np.linspace(a, b, n + 1)[1:])
    md = np.array(grid)
    tension = np.zeros(md.size)
    normal = np.zeros(md.size)
    tension[-1] = bottom_tension
    down = np.array([0.0, 0.0, 1.0])
    if method == "johancsik":
        t = centreline.tangent(md)
        inc = np.arccos(np.clip(t[:, 2], -1.0, 1.0))
        azi = np.arctan2(t[:, 1], t[:, 0])
        for k in range(md.size - 1, 0, -1):
            section = section_at(sections, 0.5 * (md[k] + md[k - 1]))
            weight = section.weight_per_length * (md[k] - md[k - 1])
            a_mean = 0.5 * (inc[k] + inc[k - 1])
            d_inc = inc[k - 1] - inc[k]
            d_azi = (azi[k - 1] - azi[k] + math.pi) % (2 * math.pi) - math.pi
            T = tension[k]
            f_n = math.hypot(T * d_azi * math.sin(a_mean), T * d_inc + weight * math.sin(a_mean))
            tension[k - 1] = T + weight * math.cos(a_mean) + sign * section.friction * f_n
            normal[k - 1] = f_n / (md[k] - md[k - 1])
        normal[-1] = normal[-2] if md.size > 1 else 0.0
        return md, tension, normal

    from scipy.integrate import solve_ivp

    def rhs(m, T, section):
        tangent, _, curvature = centreline.arc(np.array(m))
        g_perp = down - (down @ tangent) * tangent
        f = np.linalg.norm(T[0] * curvature + section.weight_per_length * g_perp)
        return [-section.weight_per_length * tangent[2] - sign * section.friction * f]

    def normal_at(m, T, section):
        tangent, _, curvature = centreline.arc(np.array(m))
        g_perp = down - (down @ tangent) * tangent
        return float(np.linalg.norm(T * curvature + section.weight_per_length * g_perp))

    # integrate each element upward; the element's section is fixed inside it
    for k in range(md.size - 1, 0, -1):
        section = section_at(sections, 0.5 * (md[k] + md[k - 1]))
        mid = 0.5 * (md[k] + md[k - 1])
        # nudge the curvature lookup inside the element (stations are interval ends)
        sol = solve_ivp(lambda m, T: rhs(min(max(m, md[k - 1] + 1e-12), md[k] - 1e-12), T, section),
                        (md[k], md[k - 1]), [tension[k]], rtol=rtol, atol=rtol * max(1.0, abs(tension[k])),
                        method="DOP853")
        tension[k - 1] = sol.y[0, -1]
        normal[k - 1] = normal_at(mid, tension[k - 1], section)
    normal[-1] = normal_at(md[-1] - 1e-9, tension[-1], section_at(sections, md[-1]))
    return md, tension, normal
