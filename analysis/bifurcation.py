"""Bifurcation diagrams and Lyapunov maps over model parameters, run through the sweep runner.

    from downhole_dynamics.analysis.bifurcation import bifurcation_diagram, lyapunov_map, impact_oscillator_cell
    diagram = bifurcation_diagram(impact_oscillator_cell, "omega", np.linspace(2.0, 3.2, 25),
                                  base={"gap": 0.0, "n_periods": 60})
    diagram.plot()["bifurcation"]          # section samples (and lambda_max) against omega
    lmap = lyapunov_map(rotor_stator_cell, "mu", [0.01, 0.1, 0.2], "omega", [12, 14, 16])
    lmap.plot()["lyapunov_map"]

A cell function takes one dict (the swept values over ``base``) and returns
one flat row: the stroboscopic section of its observed quantity as a string
of numbers (``section_<quantity>``, read back with :func:`decode_samples`;
flat rows keep the sweep runner's files one line per cell), the largest
Lyapunov exponent with its block standard error, and a few diagnostics. The
cells here are top-level functions, so a process-pool runner can pickle them:

``impact_oscillator_cell``
    the reference impact oscillator (nondimensional): omega, gap, zeta,
    amplitude, restitution; section of x once per forcing period.
``rotor_stator_cell``
    the thesis rotor-stator (Table 2): mu, omega (rad/s), eccentricity (m);
    section of the radial position r (mm) once per drive revolution.
``drilling_cell``
    the 2-DOF axial-torsional string with the Stribeck bit: rpm, wob (N);
    section of the bit speed (rpm) once per table revolution.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from downhole_dynamics.analysis.sweep import run_sweep
from downhole_dynamics.results import Results
from downhole_dynamics.validation import ParameterError

__all__ = ["bifurcation_diagram", "lyapunov_map", "BifurcationResults", "LyapunovMapResults",
           "impact_oscillator_cell", "rotor_stator_cell", "drilling_cell", "encode_samples", "decode_samples"]


def encode_samples(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.ravel(values))


def decode_samples(text) -> np.ndarray:
    if text is None or (isinstance(text, float) and math.isnan(text)) or text == "":
        return np.array([])
    return np.array([float(v) for v in str(text).split()])


def _section_key(rows) -> str:
    keys = sorted({k for row in rows for k in row if k.startswith("section_")})
    if len(keys) != 1:
        raise ParameterError(f"cell rows must hold exactly one section_<quantity> column, found {keys}")
    return keys[0]


@dataclasses.dataclass
class BifurcationResults(Results):
    parameter: str
    rows: list

    @property
    def quantity(self) -> str:
        return _section_key([r for r in self.rows if r.get("status") == "done"])[len("section_"):]

    def points(self) -> tuple[np.ndarray, np.ndarray]:
        """(parameter value, section sample) for every sample of every finished cell."""
        key = "section_" + self.quantity
        xs, ys = [], []
        for row in self.rows:
            if row.get("status") != "done":
                continue
            samples = decode_samples(row[key])
            xs.append(np.full(samples.size, float(row[self.parameter])))
            ys.append(samples)
        return (np.concatenate(xs), np.concatenate(ys)) if xs else (np.array([]), np.array([]))

    def tables(self):
        x, y = self.points()
        cells = {name: [row.get(name, math.nan) for row in self.rows]
                 for name in self.rows[0] if not name.startswith("section_")} if self.rows else {}
        return {"points": {self.parameter: x, self.quantity: y}, "cells": cells}

    def summary(self):
        return {"parameter": self.parameter, "cells": len(self.rows),
                "failed": sum(row.get("status") != "done" for row in self.rows)}

    def figures(self):
        import matplotlib.pyplot as plt
        done = [r for r in self.rows if r.get("status") == "done"]
        with_lambda = [r for r in done if "lambda_max_per_s" in r]
        fig, axes = plt.subplots(2 if with_lambda else 1, 1, figsize=(7, 6 if with_lambda else 4), sharex=True,
                                 squeeze=False)
        x, y = self.points()
        axes[0, 0].plot(x, y, ",k" if x.size > 5000 else ".k", ms=2)
        axes[0, 0].set_ylabel(self.quantity.replace("_", " "))
        axes[0, 0].set_title("bifurcation diagram (stroboscopic section)")
        if with_lambda:
            order = sorted(with_lambda, key=lambda r: r[self.parameter])
            axes[1, 0].errorbar([r[self.parameter] for r in order], [r["lambda_max_per_s"] for r in order],
                                yerr=[2 * r.get("lambda_standard_error_per_s", 0.0) for r in order], fmt="o-",
                                ms=3)
            axes[1, 0].axhline(0.0, color="k", lw=0.7)
            axes[1, 0].set_ylabel("lambda_max (1/s)")
        axes[-1, 0].set_xlabel(self.parameter)
        for ax in axes[:, 0]:
            ax.grid(alpha=0.3)
        return {"bifurcation": fig}


@dataclasses.dataclass
class LyapunovMapResults(Results):
    x_parameter: str
    y_parameter: str
    rows: list

    def grid(self, column: str = "lambda_max_per_s"):
        """(x values, y values, column[y, x]) with NaN where a cell failed."""
        xs = np.array(sorted({float(r[self.x_parameter]) for r in self.rows}))
        ys = np.array(sorted({float(r[self.y_parameter]) for r in self.rows}))
        values = np.full((ys.size, xs.size), np.nan)
        for row in self.rows:
            if row.get("status") == "done" and column in row:
                values[np.searchsorted(ys, float(row[self.y_parameter])),
                       np.searchsorted(xs, float(row[self.x_parameter]))] = row[column]
        return xs, ys, values

    def tables(self):
        names = [n for n in self.rows[0] if not n.startswith("section_")] if self.rows else []
        return {"map": {name: [row.get(name, math.nan) for row in self.rows] for name in names}}

    def summary(self):
        _, _, values = self.grid()
        return {"cells": len(self.rows), "chaotic_cells": int(np.nansum(values > 0)),
                "largest_lambda_per_s": float(np.nanmax(values)) if np.isfinite(values).any() else math.nan}

    def figures(self):
        import matplotlib.pyplot as plt
        xs, ys, values = self.grid()
        fig, ax = plt.subplots(figsize=(6.5, 4.5))
        bound = np.nanmax(np.abs(values)) if np.isfinite(values).any() else 1.0
        mesh = ax.pcolormesh(_edges(xs), _edges(ys), values, cmap="coolwarm", vmin=-bound, vmax=bound)
        fig.colorbar(mesh, ax=ax, label="lambda_max (1/s)")
        if xs.size > 1 and ys.size > 1 and np.isfinite(values).all():
            ax.contour(xs, ys, values, levels=[0.0], colors="k", linewidths=1.0)
        ax.set_xlabel(self.x_parameter)
        ax.set_ylabel(self.y_parameter)
        ax.set_title("largest Lyapunov exponent (red: chaotic)")
        return {"lyapunov_map": fig}


def _edges(values):
    values = np.asarray(values, float)
    if values.size == 1:
        return np.array([values[0] - 0.5, values[0] + 0.5])
    middle = 0.5 * (values[1:] + values[:-1])
    return np.concatenate([[2 * values[0] - middle[0]], middle, [2 * values[-1] - middle[-1]]])


def bifurcation_diagram(cell_fn, parameter: str, values, *, base: dict | None = None, out_dir=None,
                        workers: int = 1, resume: bool = False, desc: str = "bifurcation") -> BifurcationResults:
    """Run ``cell_fn`` at every ``parameter`` value (over ``base``) through :func:`analysis.sweep.run_sweep`."""
    cells = [{**(base or {}), parameter: float(value)} for value in values]
    if not cells:
        raise ParameterError(f"{parameter}: give at least one value")
    sweep = run_sweep(cell_fn, cells, out_dir, workers=workers, resume=resume, desc=desc)
    return BifurcationResults(parameter=parameter, rows=sweep.rows)


def lyapunov_map(cell_fn, x_parameter: str, x_values, y_parameter: str, y_values, *, base: dict | None = None,
                 out_dir=None, workers: int = 1, resume: bool = False, desc: str = "Lyapunov map") -> LyapunovMapResults:
    """lambda_max of ``cell_fn`` over the grid ``x_values`` x ``y_values`` (through the sweep runner)."""
    cells = [{**(base or {}), x_parameter: float(x), y_parameter: float(y)} for y in y_values for x in x_values]
    if not cells:
        raise ParameterError("the map grid has zero cells")
    sweep = run_sweep(cell_fn, cells, out_dir, workers=workers, resume=resume, desc=desc)
    return LyapunovMapResults(x_parameter=x_parameter, y_parameter=y_parameter, rows=sweep.rows)


# --------------------------------------------------------------------------- cells
def _lyapunov_row(result) -> dict:
    return {"lambda_max_per_s": float(result.exponents[0]),
            "lambda_standard_error_per_s": float(result.standard_errors[0]),
            "events": int(result.events), "lyapunov_wall_time_s": float(result.wall_time_s)}


def impact_oscillator_cell(cell: dict) -> dict:
    """Section of x and lambda_max of the forced impact oscillator (analysis.reference_systems)."""
    from pydrake.systems.framework import DiagramBuilder

    from downhole_dynamics.analysis.lyapunov import lyapunov_spectrum
    from downhole_dynamics.analysis.poincare import stroboscopic_section
    from downhole_dynamics.analysis.reference_systems import ImpactOscillator
    known = {"omega", "gap", "zeta", "amplitude", "restitution", "n_periods", "transient_periods", "lyapunov"}
    unknown = set(cell) - known
    if unknown:
        raise ParameterError(f"impact_oscillator_cell: unknown key(s) {', '.join(sorted(unknown))}")

    def build():
        builder = DiagramBuilder()
        builder.AddSystem(ImpactOscillator(zeta=cell.get("zeta", 0.05), amplitude=cell.get("amplitude", 1.0),
                                           omega=cell["omega"], gap=cell.get("gap", 0.0),
                                           restitution=cell.get("restitution", 0.8)))
        return builder.Build()

    period = 2 * math.pi / cell["omega"]
    n_periods, transient = int(cell.get("n_periods", 60)), int(cell.get("transient_periods", 20))
    start = lambda c: c.SetContinuousState([0.0, 0.0])  # noqa: E731
    section = stroboscopic_section(build(), period, n_periods, transient_periods=transient,
                                   set_initial_conditions=start, names=("x", "v"), progress=False)
    row = {"section_x": encode_samples(section.column("x"))}
    if cell.get("lyapunov", True):
        result = lyapunov_spectrum(build(), n_periods * period, transient=transient * period, accuracy=1e-8,
                                   max_step_size=period / 20, set_initial_conditions=start, progress=False)
        row.update(_lyapunov_row(result))
    return row


def rotor_stator_cell(cell: dict) -> dict:
    """Section of r (mm) once per drive revolution and lambda_max of the thesis rotor-stator."""
    from downhole_dynamics.analysis.lyapunov import lyapunov_spectrum
    from downhole_dynamics.analysis.poincare import stroboscopic_section
    from downhole_dynamics.diagrams.rotor_stator import (DEFAULT_EVENT_ACCURACY, DEFAULT_MAX_STEP, load_scenario,
                                                         shared_rotor_stator)
    known = {"mu", "omega", "eccentricity", "t_final", "transient", "lyapunov", "accuracy"}
    unknown = set(cell) - known
    if unknown:
        raise ParameterError(f"rotor_stator_cell: unknown key(s) {', '.join(sorted(unknown))}")
    scenario = load_scenario().with_changes(mu=cell.get("mu"), omega=cell.get("omega"),
                                            eccentricity=cell.get("eccentricity"))
    omega = scenario.rotor.drive_speed
    period = 2 * math.pi / omega
    t_final, transient = float(cell.get("t_final", 6.0)), float(cell.get("transient", 2.0))
    accuracy = float(cell.get("accuracy", 1e-7))
    # one diagram per worker and structure: mu and omega are Context parameters, set by
    # set_initial_conditions in the fresh Context of each run
    built = shared_rotor_stator(scenario)
    n_periods = max(1, int((t_final - transient) / period))
    section = stroboscopic_section(built.diagram, period, n_periods, transient_periods=int(transient / period),
                                   set_initial_conditions=built.set_initial_conditions, accuracy=accuracy,
                                   event_accuracy=DEFAULT_EVENT_ACCURACY, max_step_size=DEFAULT_MAX_STEP,
                                   names=("y", "z", "phi", "ydot", "zdot", "phidot"), progress=False)
    r_mm = 1e3 * np.hypot(section.column("y"), section.column("z"))
    row = {"section_r_mm": encode_samples(r_mm)}
    if cell.get("lyapunov", True):
        c = scenario.contact.clearance
        result = lyapunov_spectrum(built.diagram, t_final - transient, transient=transient, accuracy=accuracy,
                                   event_accuracy=DEFAULT_EVENT_ACCURACY, max_step_size=DEFAULT_MAX_STEP,
                                   block_time=(t_final - transient) / 100,
                                   state_scale=[c, c, 1.0, c * omega, c * omega, omega],
                                   set_initial_conditions=built.set_initial_conditions, progress=False)
        row.update(_lyapunov_row(result))
    return row


def drilling_cell(cell: dict) -> dict:
    """Section of the bit speed (rpm) once per table revolution and lambda_max of the 2-DOF
    axial-torsional string with the Stribeck bit (the scenario's stick-slip study damping)."""
    from downhole_dynamics.analysis.lyapunov import lyapunov_spectrum
    from downhole_dynamics.analysis.poincare import stroboscopic_section
    from downhole_dynamics.diagrams.axial_torsional import build_axial_torsional, load_scenario, max_step_for
    from downhole_dynamics import units
    known = {"rpm", "wob", "t_final", "transient", "lyapunov", "bit"}
    unknown = set(cell) - known
    if unknown:
        raise ParameterError(f"drilling_cell: unknown key(s) {', '.join(sorted(unknown))}")
    bit = cell.get("bit", "stribeck")
    if bit != "stribeck":
        # the PDC bit's delay memory is state the tangent method does not perturb
        raise ParameterError(f"bit = {bit!r}: drilling_cell supports 'stribeck' (the PDC bit's delay "
                             f"is infinite-dimensional state; use lyapunov_spectrum(method='two_trajectory'))")
    scenario = load_scenario(bit=bit, study=True).with_changes(rpm=cell.get("rpm"), wob=cell.get("wob"))
    period = 2 * math.pi / scenario.speed
    t_final, transient = float(cell.get("t_final", 20.0)), float(cell.get("transient", 10.0))
    model = build_axial_torsional(scenario)
    string_indices = _state_indices_of(model.diagram, model.string)
    n_periods = max(1, int((t_final - transient) / period))
    section = stroboscopic_section(model.diagram, period, n_periods, transient_periods=int(transient / period),
                                   set_initial_conditions=model.initial_conditions(), accuracy=scenario.accuracy,
                                   max_step_size=max_step_for(scenario), progress=False)
    bit_speed_rpm = units.rad_s_to_rpm(section.points[:, string_indices[3]])
    row = {"section_bit_speed_rpm": encode_samples(bit_speed_rpm)}
    if cell.get("lyapunov", True):
        model = build_axial_torsional(scenario)
        result = lyapunov_spectrum(model.diagram, t_final - transient, transient=transient,
                                   accuracy=scenario.accuracy, max_step_size=max_step_for(scenario),
                                   block_time=(t_final - transient) / 100,
                                   set_initial_conditions=model.initial_conditions(), progress=False)
        row.update(_lyapunov_row(result))
    return row


def _state_indices_of(diagram, system):
    from downhole_dynamics.analysis.lyapunov import state_indices
    return state_indices(diagram, system)
