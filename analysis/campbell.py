"""Campbell diagram of a BHA: whirl-classified modes against rotary speed,
and the critical speeds where excitation lines (1X, blade pass) cross them.

    python analysis/campbell.py [BHA_FILE] --rpm 0:200:41 --modes 10 --excitation 1,8 --out out/campbell

writes ``campbell.csv`` (rpm, mode, frequency_hz, whirl, log_dec,
damping_ratio), ``critical_speeds.csv`` (excitation, mode, rpm, frequency_hz,
whirl) and ``campbell.png``. Without BHA_FILE it analyses the built-in thesis
BHA. The same analysis from Python::

    from downhole_dynamics.analysis.campbell import campbell
    result = campbell(thesis_bha(), rpm=np.linspace(0, 200, 41), n_modes=10)
    result.plot(); result.critical_speeds([1, 8])

Modes are tracked from speed to speed by the mass-weighted modal assurance
criterion (MAC) with an optimal assignment, so crossing curves keep their
identity. Boundary conditions (``supports``): the stabilizers and the bit
are lateral supports, pinned (default) or springs with the wall stiffness;
``"free"`` is FEM_BHA.m's free-free setting. The drill pipe connects the top
(its torsional spring to the rotary table, axial damping, lumped mass), and
the static axial load (weight, buoyancy, WOB) enters through K_G. The mesh
is refined until the requested modes are converged (``converged_mesh``); by
default every mode an excitation line can cross below the top speed is
tracked and converged, so every crossing below the top speed is found.
"""

from __future__ import annotations

import math
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq, linear_sum_assignment


from downhole_dynamics.analysis._cli import (ArgumentParser, CliError, add_fe_model_arguments, add_output_arguments,
                                             fe_model_options, parse_int_list, parse_range, prepare_output_dir, run)
from downhole_dynamics.analysis.modal import (WHIRL_LABELS, ModeSet, DampedModeSolver, physical_mass_weights, check_stability,
                            lowest_eigenpairs, mac_matrix, rigid_body_basis)
from downhole_dynamics.bha import BHA, load_bha, thesis_bha
from downhole_dynamics.blas import single_threaded_blas, with_single_threaded_blas
from downhole_dynamics.fem import SUPPORT_OPTIONS, StructuralModel, assemble
from downhole_dynamics.results import Results
from downhole_dynamics.units import RPM
from downhole_dynamics.validation import (check_speed_grid, ParameterError, check_choice, check_integer,
                                          check_range)

__all__ = ["campbell", "CampbellResults", "converged_mesh", "describe_supports", "MissedCrossingsWarning",
           "main"]

WHIRL_COLORS = {"forward": "tab:blue", "backward": "tab:red", "mixed": "tab:gray", "axial": "tab:green",
                "torsional": "tab:purple"}
CAMPBELL_COLUMNS = ("rpm", "mode", "frequency_hz", "whirl", "log_dec", "damping_ratio")
CRITICAL_COLUMNS = ("excitation", "mode", "rpm", "frequency_hz", "whirl")
# a crossing is taken from the spline of the tracked curve when it and the straight line of its
# bracket agree to this (relative); otherwise it is refined with eigensolves (brentq)
CROSSING_INTERPOLATION_TOL = 1e-8


# The default mode count is every mode an excitation line can cross below the top speed (the
# thesis BHA's 1X and 8X lines to 200 rpm: 105 modes, a few seconds). This is only a safety stop
# against absurd requests (the largest n_modes accepted); past it a warning gives the crossings
# left out. The mesh those modes need is bounded separately (MAX_CONVERGENCE_ELEMENTS).
MAX_AUTO_MODES = 500

# Refinement stops (with a message) past this many elements: the dense eigh of
# 1,500 elements (9,006 DOFs) takes about a minute and 4 GB; lumped mass, which
# converges like h^2, would otherwise refine until memory runs out.
MAX_CONVERGENCE_ELEMENTS = 1500


def _elastic_frequencies(model: StructuralModel, n_modes: int | None = None, below_hz: float | None = None,
                         n_rigid: int | None = None, count_hint: int | None = None):
    """Undamped non-spinning elastic frequencies (Hz), rigid-body modes left out: the lowest
    ``n_modes`` (+ the rigid ones), or all below ``below_hz`` (``count_hint``: about how many,
    so the sparse solver starts near the right size). ``n_rigid`` overrides the count of
    rigid-body modes found in ``model``."""
    if n_rigid is None:
        n_rigid = rigid_body_basis(model.K, model.M).shape[1]
    if below_hz is not None:
        w2 = lowest_eigenpairs(model.K, model.M, n_modes=count_hint, below=(2 * np.pi * below_hz) ** 2)
    else:
        w2 = lowest_eigenpairs(model.K, model.M, n_modes=min(n_modes + n_rigid, model.n))
    return np.sqrt(np.clip(w2[n_rigid:], 0, None)) / (2 * np.pi)


def _converge_mesh(bha: BHA, n_modes: int | None, below_hz: float | None, tolerance: float, supports: str,
                   mass: str, axial_preload: bool, start_length: float | None, max_elements: int,
                   max_modes: int = 500):
    """(max_element_length, relative_change, model at that length); see :func:`converged_mesh`."""
    h = start_length or min(bha.length / 8.0, min(s.length / s.elements for s in bha.sections))
    # Rigid-body modes are exact on every mesh, so their count is taken once, on the coarsest:
    # a very soft restraint (FEM_BHA.m's 1 N/m axial spring) falls under the rigid threshold of a
    # fine mesh's stiffer K, and a count per mesh would shift the frequency lists by one.
    rigid = {}

    def solve(length):
        model = assemble(bha, max_element_length=length, supports=supports, mass=mass,
                         axial_preload=axial_preload)
        check_stability(model)      # a buckled mesh has no frequencies to converge
        if "n" not in rigid:
            rigid["n"] = rigid_body_basis(model.K, model.M).shape[1]
        if below_hz is None:
            f = _elastic_frequencies(model, n_modes + 4, n_rigid=rigid["n"])
            return model, f[:n_modes + 4], min(n_modes + 4, f.size)
        # what the crossings need: every mode below the top excitation frequency (the modes an
        # excitation line can cross below the top speed; 1 % above it for a mode about to drop
        # under it); the lists go to 1.5 times it so a coarse mesh's list is long enough
        f = _elastic_frequencies(model, below_hz=1.5 * below_hz, n_rigid=rigid["n"],
                                 count_hint=rigid.get("count"))
        rigid["count"] = f.size + rigid["n"] + 8
        n = min(int(np.sum(f < 1.01 * below_hz)), max_modes)
        return model, f, max(n, 1)

    def give_up(elements, change, why):
        hint = "lumped mass converges like h^2: use mass='consistent' (h^4), or " if mass == "lumped" else ""
        raise ParameterError(
            f"mesh refinement stopped at {bha.mesh(max_element_length=h).n_elements} elements: the lowest "
            f"{n_coarse} frequencies still change by {change:.3g} > tolerance {tolerance:g} per halving and "
            f"{why} {elements} elements (limit {max_elements}); {hint}give max_element_length (or fewer modes"
            f"{'' if below_hz is None else f': every mode below {below_hz:.4g} Hz, the top excitation frequency, was asked for; a lower top speed, fewer excitation orders or n_modes'})")

    _, coarse, n_coarse = solve(h)
    change = previous_change = np.inf
    for _ in range(16):
        elements = bha.mesh(max_element_length=h / 2).n_elements
        if elements > max_elements:
            give_up(elements, change, "the next halving needs")
        order = (math.log2(previous_change / change) if np.isfinite(previous_change) and previous_change > 0
                 and change > 0 else 0.0)
        if change < 0.05 and order > 0.5:
            # asymptotic regime, observed order p (change ~ h^p): elements to reach the tolerance
            needed = bha.mesh(max_element_length=h).n_elements * (change / tolerance) ** (1 / order)
            if needed > 2 * max_elements:
                give_up(int(needed), change, f"converging like h^{order:.2g} they would need about")
        model, fine, n_fine = solve(h / 2)
        # the modes that matter on the finer mesh, against the same modes of the coarser one
        k = min(n_fine, coarse.size)
        previous_change, change = change, float(np.max(np.abs(fine[:k] - coarse[:k]) / fine[:k]))
        h /= 2
        if change < tolerance:
            return h, change, model, (fine if below_hz is not None else None)
        coarse, n_coarse = fine, n_fine
    raise ParameterError(f"mesh refinement did not converge the lowest {n_coarse} frequencies to {tolerance:g}; "
                         f"give max_element_length")


@with_single_threaded_blas
def converged_mesh(bha: BHA, n_modes: int | None = 10, tolerance: float = 1e-3, supports: str = "pinned",
                   mass: str = "consistent", axial_preload: bool = True, start_length: float | None = None,
                   below_hz: float | None = None, max_elements: int = MAX_CONVERGENCE_ELEMENTS):
    """Largest element length at which the lowest ``n_modes`` + 4 undamped
    elastic frequencies (or, with ``below_hz``, every one below 1.01 times
    it: the modes an excitation line reaching ``below_hz`` can cross, so the
    crossing speeds, f / k, converge alike) change by less than ``tolerance``
    (relative) when the elements are halved. Returns ``(max_element_length, relative_change)``; the change
    bounds the error of the returned mesh with a wide margin (frequencies of
    cubic elements converge as h^4, so its own error is about change / 15).
    Refinement past ``max_elements`` stops with a ParameterError that says
    how far it got.
    """
    if n_modes is None and below_hz is None:
        raise ParameterError("converged_mesh: give n_modes or below_hz")
    h, change, _, _ = _converge_mesh(bha, n_modes, below_hz, tolerance, supports, mass, axial_preload, start_length,
                                     max_elements)
    return h, change


@dataclass
class CampbellResults(Results):
    """Tracked modes over a speed sweep.

    Arrays are (n_speeds, n_modes); ``mode`` j (1-based) is the j-th lowest
    oscillatory mode at the first speed, followed across speeds.
    ``save(folder)`` writes ``campbell.csv``, ``critical_speeds.csv``,
    ``summary.json`` and ``campbell.png``. :meth:`plot` draws the diagram on
    one Axes and returns it (the options say what to draw); :meth:`figures`
    is that figure by name.
    """

    csv_digits = 10

    rpm: np.ndarray
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    log_dec: np.ndarray
    whirl: np.ndarray
    model: StructuralModel
    excitations: tuple[int, ...] = (1,)
    info: dict = field(default_factory=dict)
    _solver: object = None
    _shapes: list = field(default_factory=list)

    @property
    def n_modes(self) -> int:
        return self.frequency_hz.shape[1]

    def rows(self):
        for i, rpm in enumerate(self.rpm):
            for j in range(self.n_modes):
                yield dict(rpm=float(rpm), mode=j + 1, frequency_hz=float(self.frequency_hz[i, j]),
                           whirl=str(self.whirl[i, j]), log_dec=float(self.log_dec[i, j]),
                           damping_ratio=float(self.damping_ratio[i, j]))

    # -- critical speeds -----------------------------------------------------
    def critical_speeds(self, excitations=None) -> list[dict]:
        """Speeds where the line f = k * rpm / 60 crosses each mode, refined by root finding."""
        excitations = tuple(excitations or self.excitations)
        cache = self.info.setdefault("_critical_cache", {})
        if excitations not in cache:
            with single_threaded_blas():
                cache[excitations] = self._find_critical_speeds(excitations)
        return [dict(row) for row in cache[excitations]]

    def _find_critical_speeds(self, excitations) -> list[dict]:
        out = []
        for k in excitations:
            for j in range(self.n_modes):
                g = self.frequency_hz[:, j] - k * self.rpm / 60.0
                for i in range(len(self.rpm) - 1):
                    if g[i] == 0.0 and self.rpm[i] > 0:
                        out.append(self._critical_row(k, j, self.rpm[i], self.frequency_hz[i, j], self.whirl[i, j]))
                        continue
                    if g[i] * g[i + 1] < 0:
                        out.append(self._interpolated_crossing(k, j, i) or self._refine_crossing(k, j, i))
            out_sorted = sorted(out, key=lambda r: (r["excitation"], r["rpm"]))
            out = out_sorted
        return out

    def _critical_row(self, k, j, rpm, f, whirl):
        return dict(excitation=int(k), mode=j + 1, rpm=float(rpm), frequency_hz=float(f), whirl=str(whirl))

    def _interpolated_crossing(self, k, j, i):
        """The crossing from a cubic spline of the tracked curve, when it is flat enough to trust it.

        Accepted when the spline root and the straight-line root of the bracket
        agree to CROSSING_INTERPOLATION_TOL (relative): the curvature that
        separates them is then far too small to move the root. BHA modes
        barely change with speed, so most crossings need no extra eigensolve.
        """
        if len(self.rpm) < 4:
            return None
        lo, hi = float(self.rpm[i]), float(self.rpm[i + 1])
        g0 = self.frequency_hz[i, j] - k * lo / 60
        g1 = self.frequency_hz[i + 1, j] - k * hi / 60
        linear = lo + (hi - lo) * g0 / (g0 - g1)
        spline = CubicSpline(self.rpm, self.frequency_hz[:, j])
        try:
            root = brentq(lambda r: float(spline(r)) - k * r / 60.0, lo, hi, xtol=1e-12 * max(hi, 1.0))
        except ValueError:
            return None
        if abs(root - linear) > CROSSING_INTERPOLATION_TOL * root:
            return None
        whirl = self.whirl[i, j] if root - lo <= hi - root else self.whirl[i + 1, j]
        return self._critical_row(k, j, root, k * root / 60.0, whirl)

    def _refine_crossing(self, k, j, i):
        reference = self._shapes[i][:, j]
        weights = np.sqrt(physical_mass_weights(self.model))
        cache = {}

        def tracked(rpm):
            if rpm not in cache:
                modes = self._solver.solve(rpm * RPM, self.info["candidates"])
                mac = mac_matrix((weights * reference)[:, None], weights[:, None] * modes.shapes)[0]
                best = int(np.argmax(mac))
                cache[rpm] = (modes.frequency_hz[best], modes.whirl[best])
            return cache[rpm]

        def g(rpm):
            return tracked(rpm)[0] - k * rpm / 60.0

        lo, hi = float(self.rpm[i]), float(self.rpm[i + 1])
        try:
            rpm = brentq(g, lo, hi, xtol=1e-9 * max(hi, 1.0), rtol=1e-12)
        except ValueError:  # tracking jumped inside the bracket: fall back to linear interpolation
            g0 = self.frequency_hz[i, j] - k * lo / 60
            g1 = self.frequency_hz[i + 1, j] - k * hi / 60
            rpm = lo + (hi - lo) * g0 / (g0 - g1)
        f, whirl = tracked(rpm) if rpm in cache else (k * rpm / 60.0, self.whirl[i, j])
        return self._critical_row(k, j, rpm, f, whirl)

    # -- output ------------------------------------------------------------------
    def tables(self) -> dict:
        rows, critical = list(self.rows()), self.critical_speeds()
        return {"campbell": {key: [row[key] for row in rows] for key in CAMPBELL_COLUMNS},
                "critical_speeds": {key: [row[key] for row in critical] for key in CRITICAL_COLUMNS}}

    def summary(self) -> dict:
        keys = ("supports", "support_description", "n_elements", "n_coordinates", "method", "n_modes",
                "auto_modes", "top_excitation_hz", "missed_crossings", "n_rigid_eigenvalues")
        return {"excitations": list(self.excitations), "rpm_range": [float(self.rpm[0]), float(self.rpm[-1])],
                "n_critical_speeds": len(self.critical_speeds()),
                **{key: self.info[key] for key in keys if key in self.info}}

    def figures(self) -> dict:
        return {"campbell": self.plot().figure}

    def to_csv(self, out_dir) -> tuple[Path, Path]:
        """``campbell.csv`` and ``critical_speeds.csv`` (and ``summary.json``), without the figure."""
        written = self.save(out_dir, figures=False)
        return written["campbell.csv"], written["critical_speeds.csv"]

    def plot(self, ax=None, excitations=None, show_critical: bool = True, windows=None):
        """The Campbell diagram: modes coloured by whirl, excitation lines, critical
        speeds (forward filled, backward hollow) and, given ``windows`` (a
        :class:`analysis.speed_windows.SpeedWindows`), the speed ranges to avoid shaded."""
        import matplotlib.pyplot as plt
        from matplotlib.collections import LineCollection
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch
        if ax is None:
            _, ax = plt.subplots(figsize=(9, 6))
        excitations = tuple(excitations or self.excitations)
        # each speed interval of each curve in its whirl's colour, one collection per whirl (a
        # hundred modes are thousands of segments); backward curves wider and below, so a
        # forward/backward pair that the (often tiny) gyroscopic split keeps together stays visible
        segments = {kind: [] for kind in WHIRL_COLORS}
        for j in range(self.n_modes):
            f = self.frequency_hz[:, j]
            for i in range(len(self.rpm) - 1):
                segments[self.whirl[i, j]].append(((self.rpm[i], f[i]), (self.rpm[i + 1], f[i + 1])))
            if len(self.rpm) == 1:
                ax.plot(self.rpm, f, "o", color=WHIRL_COLORS[self.whirl[0, j]])
        for kind, lines in segments.items():
            if lines:
                ax.add_collection(LineCollection(lines, colors=WHIRL_COLORS[kind],
                                                 linewidths=3.2 if kind == "backward" else 1.4,
                                                 zorder=1 if kind == "backward" else 2))
        line_top = max(k * self.rpm[-1] / 60 for k in excitations)
        f_top = 1.08 * (min(np.nanmax(self.frequency_hz), line_top) if line_top > 0 else np.nanmax(self.frequency_hz))
        f_top = f_top or 1.0
        x_right = self.rpm[-1] if self.rpm[-1] > self.rpm[0] else self.rpm[0] + 1
        if windows is not None:
            for lo, hi in windows.avoid:
                ax.axvspan(lo, hi, color="tab:red", alpha=0.07, lw=0, zorder=0)
        # mode numbers at the right edge, grouped (as ranges) when the curves end together
        ends = sorted((self.frequency_hz[-1, j], j + 1) for j in range(self.n_modes) if self.frequency_hz[-1, j] < f_top)
        groups: list[list] = []
        for f_end, mode in ends:
            if groups and abs(f_end - groups[-1][0]) < 0.025 * f_top:
                groups[-1][1].append(mode)
            else:
                groups.append([f_end, [mode]])
        for f_end, modes in groups:
            ax.annotate(_compress(modes), (x_right, f_end), fontsize=6.5, xytext=(3, 0),
                        textcoords="offset points", va="center", annotation_clip=False)
        crit = self.critical_speeds(excitations) if show_critical else []
        # critical-speed markers in axes fractions, which the line labels keep clear of
        span = x_right - self.rpm[0]
        markers = np.array([[(c["rpm"] - self.rpm[0]) / span, c["frequency_hz"] / f_top] for c in crit]).reshape(-1, 2)
        for k in excitations:
            rpm_end = min(x_right, f_top * 60 / k)
            ax.plot([self.rpm[0], rpm_end], [k * self.rpm[0] / 60, k * rpm_end / 60], "k--", lw=0.9, zorder=3)
            # label on the line, inside the axes (between 50 and 90 % of its visible length), never
            # over the title, where its box (below right of the point) is farthest from any marker
            x_label = self.rpm[0] + 0.8 * (rpm_end - self.rpm[0])
            if markers.size:
                fractions = np.linspace(0.5, 0.9, 41)
                x_try = self.rpm[0] + fractions * (rpm_end - self.rpm[0])
                box = np.column_stack([(x_try - self.rpm[0]) / span + 0.02, k * x_try / 60 / f_top - 0.02])
                clearance = np.min(np.hypot(box[:, None, 0] - markers[None, :, 0],
                                            box[:, None, 1] - markers[None, :, 1]), axis=1)
                x_label = float(x_try[np.argmax(clearance)])
            ax.annotate(f"{k}X", (x_label, k * x_label / 60), fontsize=8, xytext=(5, -2), ha="left", va="top",
                        textcoords="offset points", zorder=5,
                        bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))
        handles = [Line2D([], [], color=WHIRL_COLORS[w], lw=2, label=f"{w} whirl" if w in ("forward", "backward",
                   "mixed") else w) for w in WHIRL_LABELS if np.any(self.whirl == w)]
        handles.append(Line2D([], [], color="k", ls="--", label="excitation kX"))
        if show_critical:
            forward = [c for c in crit if c["whirl"] != "backward"]
            backward = [c for c in crit if c["whirl"] == "backward"]
            # backward hollow and larger, drawn over the filled forward ones: both members
            # of a pair split by 1e-4 stay visible
            if forward:
                ax.plot([c["rpm"] for c in forward], [c["frequency_hz"] for c in forward], "o", color="k",
                        ms=4.5, zorder=6)
            if backward:
                ax.plot([c["rpm"] for c in backward], [c["frequency_hz"] for c in backward], "o", mfc="none",
                        mec="k", mew=1.1, ms=8, zorder=7)
            handles.append(Line2D([], [], marker="o", ls="", color="k", ms=4.5,
                                  label="critical speed, forward (excited by unbalance)"))
            handles.append(Line2D([], [], marker="o", ls="", mfc="none", mec="k", ms=8,
                                  label="critical speed, backward"))
        if windows is not None and windows.avoid:
            handles.append(Patch(color="tab:red", alpha=0.15, label=f"avoid (±{100 * windows.margin:g} %)"))
        # legend outside the axes, below them: it covers neither curves nor mode labels
        ax.legend(handles=handles, fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.11),
                  ncol=3, framealpha=0.9)
        ax.set_xlim(self.rpm[0], x_right)
        ax.set_ylim(0, f_top)
        ax.set_xlabel("rotary speed (rpm)")
        ax.set_ylabel("damped natural frequency (Hz)")
        name = self.model.bha.name if self.model.bha is not None else "model"
        supports = self.info.get("support_description") or f"{self.info.get('supports', '')} supports"
        ax.set_title(f"Campbell diagram: {name}\n{supports}", fontsize=9.5)
        ax.grid(alpha=0.3)
        return ax


def _compress(numbers) -> str:
    """[1, 2, 3, 5, 7, 8] -> '1-3,5,7-8' (mode labels that stay short)."""
    numbers = sorted(numbers)
    runs, start = [], numbers[0]
    for previous, current in zip(numbers, numbers[1:] + [None]):
        if current != previous + 1:
            runs.append(str(start) if start == previous else f"{start}-{previous}")
            start = current
    return ",".join(runs)


def _model_for(bha: BHA, n_modes, below_hz, supports, mass, axial_preload, max_element_length, max_modes=500):
    info = {}
    if max_element_length is None:
        max_element_length, change, model, undamped = _converge_mesh(
            bha, n_modes, below_hz if n_modes is None else None, 1e-3, supports, mass, axial_preload, None,
            MAX_CONVERGENCE_ELEMENTS, max_modes)
        info["mesh_convergence_change"] = change
        # the refinement checked this mesh's stability and has its frequencies below 1.5 below_hz
        info["_checked"] = True
        if undamped is not None:
            info["_undamped_hz"] = undamped
    else:
        model = assemble(bha, max_element_length=max_element_length, supports=supports, mass=mass,
                         axial_preload=axial_preload)
    info["max_element_length_m"] = max_element_length
    return model, info


def _count_below(solver: DampedModeSolver, spin_speed: float, limit_hz, candidates: int):
    """Number of oscillatory modes below each frequency in ``limit_hz`` at one speed."""
    modes = solver.solve(spin_speed, candidates)
    return [int(np.sum(modes.frequency_hz < f)) for f in np.atleast_1d(limit_hz)], modes.eigenvalues.size


@with_single_threaded_blas
def campbell(model: StructuralModel | BHA, rpm=None, n_modes: int | None = None, excitations=None, *,
             supports: str = "pinned", mass: str = "consistent", axial_preload: bool = True,
             max_element_length: float | None = None, method: str = "auto",
             progress: bool | None = None, max_auto_modes: int = MAX_AUTO_MODES) -> CampbellResults:
    """Campbell analysis of a BHA (or an assembled model) over ``rpm``.

    Given a :class:`BHA`, it is assembled with ``supports``, ``mass`` and
    ``axial_preload`` on a mesh refined until the modes converge (or with
    ``max_element_length``). ``excitations`` defaults to 1X and the bit's
    blade count. ``n_modes=None`` (default) tracks every mode that can cross
    an excitation line below the top speed (all modes below
    ``max(excitations) * rpm[-1] / 60`` Hz at the first and the last speed,
    plus a pair), on a mesh refined until those modes' frequencies change by
    less than 1e-3 per halving (``converged_mesh`` with ``below_hz``), so
    every crossing below the top speed is found; ``max_auto_modes`` is only
    a safety stop. A ``n_modes`` (or that stop) that misses crossings warns
    with the count missed (``info["missed_crossings"]``). Rigid-body
    (zero-frequency) modes are never tracked.
    """
    rpm = np.linspace(0.0, 200.0, 41) if rpm is None else np.asarray(rpm, float)
    if n_modes is not None:
        n_modes = check_integer("n_modes", n_modes, low=1, high=500)
    rpm = check_speed_grid("rpm", rpm)
    check_choice("supports", supports, SUPPORT_OPTIONS)
    bha = model if isinstance(model, BHA) else model.bha
    if excitations is None:
        blades = bha.bit.blades if bha is not None and bha.bit is not None else 1
        excitations = (1, blades) if blades > 1 else (1,)
    excitations = tuple(int(check_range("excitation", k, 1, 1000)) for k in excitations)
    line_top_hz = np.array(excitations, float) * rpm[-1] / 60.0   # each line's frequency at the top speed
    f_top = float(line_top_hz.max())
    if n_modes is None and f_top <= 0:
        n_modes = 10      # a single speed of 0 rpm: no line to cross, the ten lowest modes
    info = {"supports": supports, "auto_modes": n_modes is None, "top_excitation_hz": f_top}
    if isinstance(model, BHA):
        model, mesh_info = _model_for(bha, n_modes, f_top, supports, mass, axial_preload, max_element_length,
                                      max_auto_modes)
        info.update(mesh_info)
    else:
        info["supports"] = model.info.get("supports", supports)
    info["support_description"] = describe_supports(model, info["supports"])
    if not info.pop("_checked", False):
        check_stability(model)
    undamped = info.pop("_undamped_hz", None)

    solver = DampedModeSolver(model, method)
    if f_top > 0:
        # how many modes lie below the top excitation frequency at the first and last speed
        if undamped is None:
            undamped = _elastic_frequencies(model, below_hz=1.5 * f_top)
        guess = int(np.sum(undamped < 1.5 * f_top)) + 8
        guess = min(max(guess, (n_modes or 0) + 8), max(max_auto_modes, n_modes or 0) + 8)
        solver.calibrate(rpm[-1] * RPM, guess)
        (below_first,), available = _count_below(solver, rpm[0] * RPM, f_top, guess)
        below_last, _ = _count_below(solver, rpm[-1] * RPM, line_top_hz, guess)
        if n_modes is None:
            n_modes = max(min(max(below_first, max(below_last)) + 2, available, max_auto_modes), 1)
    candidates = n_modes + max(6, n_modes // 2)
    # the sweep's Ritz basis sized afresh for the modes it tracks (the counting basis is reused)
    solver.calibrate(rpm[-1] * RPM, candidates, fresh=True)
    weights = np.sqrt(physical_mass_weights(model))
    shape = (rpm.size, n_modes)
    freq, zeta, logdec = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    whirl = np.empty(shape, dtype=object)
    shapes_per_speed = []
    previous = None
    n_rigid = 0
    from tqdm import tqdm
    for i, speed in enumerate(tqdm(rpm, desc="Campbell", unit="speed", disable=None if progress is None else not progress,
                                   leave=False)):
        modes: ModeSet = solver.solve(speed * RPM, candidates)
        n_rigid = max(n_rigid, modes.n_rigid)
        if modes.eigenvalues.size < n_modes:
            raise ParameterError(f"only {modes.eigenvalues.size} oscillatory modes exist at {speed:g} rpm; "
                                 f"ask for n_modes <= {modes.eigenvalues.size}")
        if previous is None:
            pick = np.arange(n_modes)
        else:
            mac = mac_matrix(weights[:, None] * previous, weights[:, None] * modes.shapes)
            rows, cols = linear_sum_assignment(-mac)
            pick = cols[np.argsort(rows)]
        chosen = modes.take(pick)
        freq[i], zeta[i], logdec[i], whirl[i] = (chosen.frequency_hz, chosen.damping_ratio, chosen.log_dec,
                                                 chosen.whirl)
        previous = chosen.shapes
        shapes_per_speed.append(chosen.shapes)
    # a mode below line k at the top speed crosses it somewhere below the top speed (it starts above
    # the line at 0 rpm): untracked ones are crossings at least this many are missing
    missed = 0
    if f_top > 0:
        tracked_below = [int(np.sum(freq[-1] < f)) for f in line_top_hz]
        missed = int(sum(max(0, b - t) for b, t in zip(below_last, tracked_below)))
        # the counting solve stops at its candidates; the non-spinning frequencies estimate the rest
        estimate = int(sum(max(0, int(np.sum(undamped < f)) - t) for f, t in zip(line_top_hz, tracked_below)))
    info.update(method=solver.method, candidates=candidates, n_coordinates=model.n,
                basis_change=solver.basis_change, n_elements=model.info.get("n_elements"),
                n_rigid_eigenvalues=n_rigid, missed_crossings=missed, n_modes=n_modes,
                missed_crossings_estimate=max(missed, estimate) if missed else 0)
    if missed:
        cap = "the safety stop max_auto_modes" if info["auto_modes"] else "n_modes"
        about = f" (about {estimate} by the non-spinning frequencies)" if estimate > missed else ""
        warnings.warn(f"{cap} = {n_modes} stops short: at least {missed} crossing(s){about} of the excitation lines "
                      f"{', '.join(f'{k}X' for k in excitations)} below {rpm[-1]:g} rpm are missing; "
                      f"give a larger n_modes (CLI: --modes) to track every mode that crosses",
                      MissedCrossingsWarning, stacklevel=3)  # 3: past the BLAS decorator, to the caller
    return CampbellResults(rpm=rpm, frequency_hz=freq, damping_ratio=zeta, log_dec=logdec, whirl=whirl,
                           model=model, excitations=excitations, info=info, _solver=solver,
                           _shapes=shapes_per_speed)


class MissedCrossingsWarning(UserWarning):
    """A mode cap left crossings below the top speed untracked."""


def _node_list(nodes) -> str:
    nodes = [str(n) for n in nodes]
    return nodes[0] if len(nodes) == 1 else ", ".join(nodes[:-1]) + " and " + nodes[-1]


def describe_supports(model: StructuralModel, supports: str) -> str:
    """What actually carries the rotor laterally, in words (for titles and reports)."""
    bha = model.bha
    if bha is None:
        return f"{supports} supports"
    parts = []
    places = []
    if bha.stabilizers:
        places.append(f"stabilizers at node{'s' if len(bha.stabilizers) > 1 else ''} "
                      f"{_node_list(sorted(s.node for s in bha.stabilizers))}")
    if bha.bit is not None:
        places.append("bit")
    if supports == "pinned" and places:
        parts.append(" and ".join(places) + " pinned")
    elif supports == "wall_springs" and places:
        parts.append(" and ".join(places) + f" on wall springs ({bha.wellbore.wall_stiffness:.3g} N/m)")
    if bha.supports:
        parts.append(f"bearing{'s' if len(bha.supports) > 1 else ''} at node{'s' if len(bha.supports) > 1 else ''} "
                     f"{_node_list([b.node for b in bha.supports])}")
    lateral = sorted({s.node for s in bha.springs if s.dof in ("lateral", "y", "z") and s.stiffness > 0})
    if lateral:
        parts.append(f"lateral spring{'s' if len(lateral) > 1 else ''} at node{'s' if len(lateral) > 1 else ''} "
                     f"{_node_list(lateral)}")
    return "; ".join(parts) if parts else "free-free (no lateral support)"


def main(argv=None) -> int:
    parser = ArgumentParser(prog="campbell.py", description="Campbell diagram, critical speeds and safe "
                                                            "rotary-speed windows of a BHA.")
    parser.add_argument("bha_file", nargs="?", help="BHA TOML file (default: the built-in thesis BHA)")
    parser.add_argument("--rpm", default="0:200:41", help="START:STOP:N rotary speeds in rpm (default 0:200:41)")
    parser.add_argument("--modes", type=int, default=None,
                        help="number of modes to track (default: every mode an excitation line can cross "
                             "below the top speed; a smaller N warns with the crossings it misses)")
    parser.add_argument("--excitation", default=None,
                        help="comma-separated excitation orders (default: 1 and the bit's blade count)")
    add_fe_model_arguments(parser, supports_default="pinned",
                           supports_help="lateral support at stabilizers and bit (default pinned); bearings in the "
                                         "file act in every case",
                           mesh_help="mesh size in m (default: refined until the modes converge)")
    parser.add_argument("--margin", type=float, default=10.0,
                        help="separation margin around each critical speed for the speed windows, %% (default 10)")
    add_output_arguments(parser, resume=False, default="out/campbell")
    args = parser.parse_args(argv)

    start, stop, count = parse_range(args.rpm, "--rpm")
    if start < 0:
        raise CliError(f"--rpm {args.rpm!r}: START = {start:g} rpm must be >= 0")
    rpm = np.linspace(start, stop, count)
    if args.modes is not None and (args.modes < 1 or args.modes > 500):
        raise CliError(f"--modes {args.modes}: valid range is 1..500")
    excitations = None
    if args.excitation is not None:
        excitations = parse_int_list(args.excitation, "--excitation")
        if min(excitations) < 1:
            raise CliError(f"--excitation {args.excitation!r}: orders must be >= 1")
    model_options = fe_model_options(args)
    check_range("--margin", args.margin, 0.0, 100.0, "%", low_inclusive=False, high_inclusive=False)
    bha = load_bha(args.bha_file) if args.bha_file else thesis_bha()
    out = prepare_output_dir(args.out, overwrite=args.overwrite)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MissedCrossingsWarning)
        result = campbell(bha, rpm, args.modes, excitations, **model_options, progress=True)
    from downhole_dynamics.analysis.speed_windows import speed_windows
    windows = speed_windows(result, margin=args.margin / 100.0)
    campbell_csv, critical_csv = result.to_csv(out)
    windows_csv = windows.to_csv(out / "speed_windows.csv")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ax = result.plot(windows=windows)
    png = out / "campbell.png"
    ax.figure.savefig(png, dpi=130, bbox_inches="tight")
    plt.close(ax.figure)
    crit = result.critical_speeds()
    print(f"{bha.name}: {result.n_modes} modes over {rpm[0]:g}-{rpm[-1]:g} rpm "
          f"({result.info['n_elements']} elements, {result.info['method']} solver; "
          f"{result.info['support_description']})")
    for row in crit[:12]:
        print(f"  {row['excitation']}X crosses mode {row['mode']} ({row['whirl']}) at {row['rpm']:.4g} rpm, "
              f"{row['frequency_hz']:.4g} Hz")
    if len(crit) > 12:
        print(f"  ... {len(crit) - 12} more in {critical_csv}")
    print(windows.describe())
    for warning in caught:
        if issubclass(warning.category, MissedCrossingsWarning):
            print(f"warning: {warning.message}", file=sys.stderr)
    print(f"wrote {campbell_csv}, {critical_csv}, {windows_csv}, {png}")
    return 0


if __name__ == "__main__":
    sys.exit(run(main))
