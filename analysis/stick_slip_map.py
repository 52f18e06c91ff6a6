"""Stick-slip and bit-bounce map of the 2-DOF drilling model over rotary speed and WOB.

    python analysis/stick_slip_map.py --rpm 40:200:5 --wob 40e3:120e3:5 --bit pdc --t-final 20 --out out/map
        [--workers N | --scheduler tcp://host:8786] [--resume | --overwrite]

For every (rpm, W0) cell it runs the 2-DOF axial-torsional model
(:mod:`diagrams.axial_torsional`) from steady drilling, discards the first
``--transient`` fraction of the run and measures the drilling metrics of
:mod:`analysis.drilling_metrics`. ``wob_N`` is the set-point weight on bit
W0, the static load applied at the top. Cells run through the sweep runner
(:mod:`analysis.sweep`): local processes (``--workers``, default one per
core) or a Dask cluster (``--scheduler``), every finished cell written at once
to ``DIR/cells.jsonl``; Ctrl-C or SIGTERM keep the finished cells (exit 130 /
143) and ``--resume`` runs the rest. Writes ``DIR/map.csv``
(``rpm, wob_N, ssi, stick_fraction, bounce_fraction, rop_m_per_h, mse_Pa,
message, status, error``) and ``DIR/map.png``.

By default the scenario's ``[stick_slip_study]`` mud and axial damping are used: with
the thesis's 14e3 N m s/rad the 2-DOF string is overdamped and cannot
stick-slip at all (``--thesis-damping`` keeps it).
"""

from __future__ import annotations

import functools
import math
import os
import sys
from pathlib import Path


import numpy as np

from downhole_dynamics.analysis._cli import (ArgumentParser, CliError, add_output_arguments, check_limit, parse_range,
                           prepare_output_dir, run)
from downhole_dynamics.analysis.drilling_metrics import drilling_metrics
from downhole_dynamics.analysis.sweep import SweepResults, grid, run_sweep
from downhole_dynamics.diagrams.axial_torsional import (BITS, DEFAULT_SCENARIO, load_scenario, run_axial_torsional,
                                                         shared_axial_torsional)
from downhole_dynamics.diagrams.simulate import SimulationError

__all__ = ["map_cell", "stick_slip_map", "plot_map", "StickSlipMap", "COLUMNS", "main"]

COLUMNS = ("rpm", "wob_N", "ssi", "stick_fraction", "bounce_fraction", "rop_m_per_h", "mse_Pa", "message",
           "status", "error")
METRICS = COLUMNS[2:7]
# Plausibility limits of the CLI (the model runs outside them, but such a value is a typo):
MAX_RPM = 1000.0          # rev/min: top drives turn below ~250, motor-driven bits below ~1000
MAX_WOB_N = 2e6           # N (~450 klbf)
MAX_T_FINAL_S = 1e4       # s of simulated time per cell (~3 h at the 20 s of the usual maps)


def map_cell(cell: dict, *, bit: str, t_final_s: float, transient: float = 0.5,
             scenario: str | None = None, study: bool = True) -> dict:
    """Run one cell ``{"rpm": ..., "wob_N": ...}``; NaN metrics and a ``message`` if the run stopped."""
    model = load_scenario(scenario, bit=bit, study=study).with_changes(rpm=cell["rpm"], wob=cell["wob_N"])
    try:
        res = run_axial_torsional(model, t_final_s, progress=False, log_period=1e-3,
                                  built=shared_axial_torsional(model))
    except SimulationError as error:
        return {**{name: math.nan for name in METRICS}, "message": str(error)}
    if res.status == "interrupted":          # Ctrl-C inside the run: not a result
        raise KeyboardInterrupt
    metrics = drilling_metrics(res, model.bit.radius, t_start=transient * t_final_s)
    return {"ssi": metrics.ssi, "stick_fraction": metrics.stick_fraction, "bounce_fraction": metrics.bounce_fraction,
            "rop_m_per_h": metrics.rop_m_per_h, "mse_Pa": metrics.mse, "message": ""}


class StickSlipMap(SweepResults):
    """The map's rows (``map.csv``) and its figure ``map``."""

    title = ""

    def figures(self) -> dict:
        return {"map": map_figure(self.rows, self.title)}


def stick_slip_map(bit: str, rpms, wobs, t_final: float, *, transient: float = 0.5, workers: int | None = None,
                   scenario_path: str | None = None, study: bool = True, progress: bool | None = None,
                   out_dir=None, resume: bool = False, overwrite: bool = False,
                   scheduler: str | None = None) -> StickSlipMap:
    """All cells of the (rpm, wob) grid through :func:`analysis.sweep.run_sweep`; rows sorted by (rpm, wob)."""
    cells = grid(rpm=[float(r) for r in rpms], wob_N=[float(w) for w in wobs])
    if not cells:
        raise CliError("the map grid has zero cells")
    scenario = str(scenario_path) if scenario_path is not None else None
    # validate in this process, before any worker starts
    base = load_scenario(scenario, bit=bit, study=study)
    for cell in cells:
        base.with_changes(rpm=cell["rpm"], wob=cell["wob_N"])
    workers = max(1, min(workers or os.cpu_count() or 1, len(cells)))
    settings = {"bit": bit, "t_final_s": float(t_final), "transient": float(transient),
                "scenario": str(Path(scenario).resolve()) if scenario else "default", "study": bool(study)}
    from downhole_dynamics.analysis.stick_slip_map import map_cell as cell_fn       # importable by name in the workers
    fn = functools.partial(cell_fn, bit=bit, t_final_s=float(t_final), transient=float(transient),
                           scenario=scenario, study=study)
    results = run_sweep(fn, cells, out_dir, workers=workers, scheduler=scheduler, resume=resume,
                        overwrite=overwrite, desc="map", settings=settings, table="map", progress=progress,
                        results_type=StickSlipMap)
    results.title = f"2-DOF {bit} bit, {t_final:g} s per cell"
    return results


PANELS = (("ssi", "stick-slip severity SSI (-)", 1.0), ("stick_fraction", "stick time fraction (-)", 1.0),
          ("bounce_fraction", "bounce time fraction (-)", 1.0), ("rop_m_per_h", "mean ROP (m/h)", 1.0),
          ("mse_Pa", "mechanical specific energy MSE (MPa)", 1e-6))
FRACTIONS = ("stick_fraction", "bounce_fraction")


def _edges(values) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    if values.size == 1:
        half = 0.05 * abs(values[0]) or 0.5
        return np.array([values[0] - half, values[0] + half])
    mids = 0.5 * (values[1:] + values[:-1])
    edges = np.concatenate([[2 * values[0] - mids[0]], mids, [2 * values[-1] - mids[-1]]])
    if values[0] > 0:                # speeds and weights are positive: the first cell starts at 0 at most
        edges[0] = max(edges[0], 0.0)
    return edges


def _value(row, key) -> float:
    value = row.get(key) if row is not None else None
    return math.nan if value is None or row.get("status") != "done" else float(value)


def map_figure(rows, title: str = ""):
    """The five metrics as a grid of heat maps with shared axes (rpm x WOB).

    Colour ranges: the time fractions always 0..1; the others from 0 (MSE: its
    minimum) to their largest value. A panel whose cells all have one value
    says so. Hatched: no drilling (ROP = 0, so MSE is infinite); x: no result
    (cell failed or interrupted, or its run stopped: see map.csv).
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch, Rectangle

    rows = list(rows)
    rpms = sorted({row["rpm"] for row in rows})
    wobs = sorted({row["wob_N"] for row in rows})
    by_cell = {(row["rpm"], row["wob_N"]): row for row in rows}
    x_edges, y_edges = _edges(rpms), _edges(np.asarray(wobs) / 1e3)
    label_cells = len(rpms) * len(wobs) <= 64
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.6), sharex=True, sharey=True, constrained_layout=True)
    flat = axes.ravel()
    no_drilling = np.array([[math.isinf(_value(by_cell.get((r, w)), "mse_Pa")) for r in rpms] for w in wobs])
    for ax, (key, label, scale) in zip(flat, PANELS):
        data = np.array([[_value(by_cell.get((r, w)), key) * scale for r in rpms] for w in wobs])
        missing = np.isnan(data)
        shown = np.where(np.isfinite(data), data, np.nan)
        finite = shown[np.isfinite(shown)]
        if key in FRACTIONS:
            low, high = 0.0, 1.0
        elif finite.size:
            low = float(finite.min()) if key == "mse_Pa" else min(0.0, float(finite.min()))
            high = float(finite.max())
            if not high > low:               # one value everywhere: a range around it, not -0.1..0.1
                pad = 0.05 * abs(high) or 1.0
                low, high = (low - pad, high + pad) if key == "mse_Pa" else (low, high + pad)
        else:
            low, high = 0.0, 1.0
        mesh = ax.pcolormesh(x_edges, y_edges, np.ma.masked_invalid(shown), shading="flat", cmap="viridis",
                             vmin=low, vmax=high)
        fig.colorbar(mesh, ax=ax, label=label, shrink=0.9)
        for j, w in enumerate(wobs):
            for i, r in enumerate(rpms):
                if key in ("mse_Pa", "rop_m_per_h") and no_drilling[j, i]:
                    ax.add_patch(Rectangle((x_edges[i], y_edges[j]), x_edges[i + 1] - x_edges[i],
                                           y_edges[j + 1] - y_edges[j], fill=False, hatch="///", edgecolor="0.4",
                                           lw=0))
                elif missing[j, i]:
                    ax.plot(r, w / 1e3, "x", color="crimson", ms=9, mew=2)
                elif label_cells:
                    value = data[j, i]
                    colour = "white" if (value - low) < 0.5 * (high - low) else "black"
                    ax.text(r, w / 1e3, f"{value:.2g}", ha="center", va="center", fontsize=7, color=colour)
        if finite.size and np.all(finite == finite[0]) and finite.size > 1:
            ax.set_title(f"{label}\n(all cells {finite[0]:.3g})", fontsize=9)
        else:
            ax.set_title(label, fontsize=9)
    for ax in (axes[1, 0], axes[1, 1], axes[0, 2]):     # the lowest panel of each column (the last is notes)
        ax.set_xlabel("rotary speed (rpm)")
        ax.xaxis.set_tick_params(labelbottom=True)
    for ax in axes[:, 0]:
        ax.set_ylabel("weight on bit W0 (kN)")
    notes = flat[-1]
    notes.axis("off")
    handles = [Patch(facecolor="none", edgecolor="0.4", hatch="///", label="no drilling:\nROP = 0, MSE infinite"),
               plt.Line2D([], [], ls="", marker="x", color="crimson", mew=2, label="no result: cell failed,\n"
                          "interrupted or its run\nstopped (see map.csv)")]
    done = sum(row.get("status") == "done" for row in rows)
    notes.legend(handles=handles, loc="upper left", fontsize=9, frameon=False)
    notes.text(0.0, 0.55, f"{done} of {len(rows)} cells done\n{len(rpms)} speeds x {len(wobs)} weights on bit\n"
                          f"numbers: the value of each cell", transform=notes.transAxes, fontsize=9, va="top")
    if title:
        fig.suptitle(title)
    return fig


def plot_map(rows, path: Path, title: str = "") -> None:
    """Write :func:`map_figure` as PNG."""
    import matplotlib.pyplot as plt
    fig = map_figure(rows, title)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    parser = ArgumentParser(prog="stick_slip_map.py", description=__doc__.splitlines()[0])
    parser.add_argument("--rpm", required=True, help="rotary speeds START:STOP:N (rev/min)")
    parser.add_argument("--wob", required=True, help="weights on bit W0 START:STOP:N (N)")
    parser.add_argument("--bit", choices=BITS, default="pdc")
    parser.add_argument("--t-final", type=float, default=20.0, help="simulated time per cell (s)")
    parser.add_argument("--transient", type=float, default=0.5,
                        help="fraction of each run discarded before measuring (default 0.5)")
    parser.add_argument("--workers", type=int, default=None, help="local processes (default: one per core)")
    parser.add_argument("--scheduler", default=None,
                        help="run the cells on this Dask scheduler (tcp://host:8786) instead of local processes")
    parser.add_argument("--scenario", default=str(DEFAULT_SCENARIO), help="scenario TOML file")
    parser.add_argument("--thesis-damping", action="store_true",
                        help="keep the thesis mud damping (overdamped: no stick-slip)")
    add_output_arguments(parser)
    args = parser.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")                 # a CLI writes files: no display needed
    rpm = parse_range(args.rpm, "--rpm")
    wob = parse_range(args.wob, "--wob")
    if rpm[0] <= 0:
        raise CliError(f"--rpm {args.rpm!r}: speeds must be > 0 rpm")
    if wob[0] <= 0:
        raise CliError(f"--wob {args.wob!r}: weights on bit must be > 0 N")
    check_limit("--rpm", rpm[1], 0.0, MAX_RPM, "rpm")
    check_limit("--wob", wob[1], 0.0, MAX_WOB_N, "N")
    if not args.t_final > 0:
        raise CliError(f"--t-final {args.t_final:g}: must be > 0 s")
    check_limit("--t-final", args.t_final, 0.0, MAX_T_FINAL_S, "s", "simulated time per cell")
    if not 0 <= args.transient < 1:
        raise CliError(f"--transient {args.transient:g}: must be in [0, 1)")
    if args.workers is not None and args.workers < 1:
        raise CliError(f"--workers {args.workers}: must be >= 1")
    load_scenario(args.scenario, bit=args.bit, study=not args.thesis_damping)     # bad files: before --out is made
    out = prepare_output_dir(args.out, resume=args.resume, overwrite=args.overwrite)
    results = stick_slip_map(args.bit, np.linspace(*rpm), np.linspace(*wob), args.t_final,
                             transient=args.transient, workers=args.workers, scenario_path=args.scenario,
                             study=not args.thesis_damping, out_dir=out, resume=args.resume,
                             scheduler=args.scheduler)
    for row in results.rows:
        if row.get("message"):
            print(f"warning: cell rpm = {row['rpm']:g}, wob = {row['wob_N']:g} N stopped: {row['message']}",
                  file=sys.stderr)
        if row["status"] == "failed":
            print(f"warning: cell rpm = {row['rpm']:g}, wob = {row['wob_N']:g} N failed: {row['error']}",
                  file=sys.stderr)
    damping = "thesis mud damping" if args.thesis_damping else "stick-slip study mud damping"
    results.title = f"{results.title}, {damping}"
    results.save(out)                 # the runner's map.csv and summary.json again, and map.png
    print(f"wrote {out / 'map.csv'} and {out / 'map.png'}: {results.message()}")
    return results.exit_code


if __name__ == "__main__":
    sys.exit(run(main))
