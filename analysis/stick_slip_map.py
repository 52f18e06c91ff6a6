"""Stick-slip and bit-bounce map of the 2-DOF drilling model over rotary speed and WOB.

    python analysis/stick_slip_map.py --rpm 40:200:5 --wob 40e3:120e3:5 --bit pdc --t-final 20 --out out/map

For every (rpm, W0) cell it runs the 2-DOF axial-torsional model
(:mod:`diagrams.axial_torsional`) from steady drilling, discards the first
``--transient`` fraction of the run and measures the drilling metrics of
:mod:`analysis.drilling_metrics`. ``wob_n`` is the set-point weight on bit
W0, the static load applied at the top. Cells run in parallel on local
processes (``--workers``, default: one per core) with a progress bar; Ctrl-C
stops cleanly. Writes ``DIR/map.csv``
(``rpm,wob_n,ssi,stick_fraction,bounce_fraction,rop_m_per_h,mse_pa``) and
``DIR/map.png``.

By default the scenario's ``[stick_slip_study]`` mud and axial damping are used: with
the thesis's 14e3 N m s/rad the 2-DOF string is overdamped and cannot
stick-slip at all (``--thesis-damping`` keeps it).
"""

from __future__ import annotations

import concurrent.futures
import csv
import math
import multiprocessing
import os
import sys
from pathlib import Path


import numpy as np

from downhole_dynamics.analysis._cli import ArgumentParser, CliError, parse_range, run
from downhole_dynamics.analysis.drilling_metrics import drilling_metrics
from downhole_dynamics.diagrams.axial_torsional import BITS, DEFAULT_SCENARIO, load_scenario, simulate_axial_torsional
from downhole_dynamics.diagrams.simulate import SimulationError

__all__ = ["map_cell", "stick_slip_map", "plot_map", "write_csv", "COLUMNS", "main"]

COLUMNS = ("rpm", "wob_n", "ssi", "stick_fraction", "bounce_fraction", "rop_m_per_h", "mse_pa")


def map_cell(bit: str, rpm: float, wob: float, t_final: float, transient: float = 0.5,
             scenario_path: str | None = None, study: bool = True) -> dict:
    """Run one cell and return its row (NaN metrics and a ``message`` if the run stopped)."""
    scenario = load_scenario(scenario_path, bit=bit, study=study).at(rpm=rpm, wob=wob)
    row = {"rpm": rpm, "wob_n": wob}
    try:
        res = simulate_axial_torsional(scenario, t_final, progress=False, log_period=1e-3)
    except SimulationError as error:
        row.update({name: math.nan for name in COLUMNS[2:]}, message=str(error))
        return row
    metrics = drilling_metrics(res, scenario.bit.radius, t_start=transient * t_final)
    row.update(ssi=metrics.ssi, stick_fraction=metrics.stick_fraction, bounce_fraction=metrics.bounce_fraction,
               rop_m_per_h=metrics.rop_m_per_h, mse_pa=metrics.mse)
    return row


def stick_slip_map(bit: str, rpms, wobs, t_final: float, *, transient: float = 0.5, workers: int | None = None,
                   scenario_path: str | None = None, study: bool = True, progress: bool | None = None) -> list:
    """All cells of the (rpm, wob) grid, run on ``workers`` local processes; rows sorted by (rpm, wob)."""
    cells = [(float(r), float(w)) for r in rpms for w in wobs]
    if not cells:
        raise CliError("the map grid has zero cells")
    # validate once in this process, before any worker starts
    load_scenario(scenario_path, bit=bit, study=study).at(rpm=cells[0][0], wob=cells[0][1])
    workers = max(1, min(workers or os.cpu_count() or 1, len(cells)))
    from tqdm.auto import tqdm
    rows = []
    bar = tqdm(total=len(cells), unit="cell", disable=None if progress is None else not progress)
    # spawn, not fork: pydrake runs threads, and forking a threaded process can deadlock
    pool = concurrent.futures.ProcessPoolExecutor(max_workers=workers,
                                                  mp_context=multiprocessing.get_context("spawn"))
    from downhole_dynamics.analysis.stick_slip_map import map_cell as cell   # importable by name in the workers
    try:
        futures = [pool.submit(cell, bit, rpm, wob, t_final, transient, scenario_path, study)
                   for rpm, wob in cells]
        for future in concurrent.futures.as_completed(futures):
            rows.append(future.result())
            bar.update(1)
    except KeyboardInterrupt:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        bar.close()
        pool.shutdown(wait=True, cancel_futures=True)
    return sorted(rows, key=lambda row: (row["rpm"], row["wob_n"]))


def write_csv(rows, path: Path) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({key: (f"{row[key]:.6g}" if isinstance(row[key], float) else row[key])
                             for key in COLUMNS})


def plot_map(rows, path: Path, title: str = "") -> None:
    """Heat maps of the metrics over (rpm, WOB)."""
    import matplotlib.pyplot as plt
    rpms = sorted({row["rpm"] for row in rows})
    wobs = sorted({row["wob_n"] for row in rows})
    grid = {(row["rpm"], row["wob_n"]): row for row in rows}
    panels = [("ssi", "stick-slip severity SSI (-)", 1.0), ("stick_fraction", "stick time fraction (-)", 1.0),
              ("bounce_fraction", "bounce time fraction (-)", 1.0), ("rop_m_per_h", "mean ROP (m/h)", 1.0),
              ("mse_pa", "MSE (MPa)", 1e-6)]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.8), constrained_layout=True)

    def edges(values):
        values = np.asarray(values, dtype=float)
        if values.size == 1:
            return np.array([values[0] * 0.95, values[0] * 1.05])
        mids = 0.5 * (values[1:] + values[:-1])
        return np.concatenate([[2 * values[0] - mids[0]], mids, [2 * values[-1] - mids[-1]]])

    for ax, (key, label, scale) in zip(axes, panels):
        data = np.array([[grid[(r, w)][key] * scale for r in rpms] for w in wobs], dtype=float)
        data[~np.isfinite(data)] = np.nan
        mesh = ax.pcolormesh(edges(rpms), edges(np.asarray(wobs) / 1e3), data, shading="flat", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=label)
        ax.set_xlabel("rotary speed (rpm)")
        ax.set_ylabel("weight on bit W0 (kN)")
        ax.set_title(label, fontsize=9)
    if title:
        fig.suptitle(title)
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
    parser.add_argument("--workers", type=int, default=None, help="processes (default: one per core)")
    parser.add_argument("--scenario", default=str(DEFAULT_SCENARIO), help="scenario TOML file")
    parser.add_argument("--thesis-damping", action="store_true",
                        help="keep the thesis mud damping (overdamped: no stick-slip)")
    parser.add_argument("--out", required=True, help="output folder")
    args = parser.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")                 # a CLI writes files: no display needed
    rpm = parse_range(args.rpm, "--rpm")
    wob = parse_range(args.wob, "--wob")
    if rpm[0] <= 0:
        raise CliError(f"--rpm {args.rpm!r}: speeds must be > 0 rpm")
    if wob[0] <= 0:
        raise CliError(f"--wob {args.wob!r}: weights on bit must be > 0 N")
    if not args.t_final > 0:
        raise CliError(f"--t-final {args.t_final:g}: must be > 0 s")
    if not 0 <= args.transient < 1:
        raise CliError(f"--transient {args.transient:g}: must be in [0, 1)")
    if args.workers is not None and args.workers < 1:
        raise CliError(f"--workers {args.workers}: must be >= 1")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = stick_slip_map(args.bit, np.linspace(*rpm), np.linspace(*wob), args.t_final,
                          transient=args.transient, workers=args.workers, scenario_path=args.scenario,
                          study=not args.thesis_damping)
    for row in rows:
        if "message" in row:
            print(f"warning: cell rpm = {row['rpm']:g}, wob = {row['wob_n']:g} N stopped: {row['message']}",
                  file=sys.stderr)
    write_csv(rows, out / "map.csv")
    damping = "thesis mud damping" if args.thesis_damping else "stick-slip study mud damping"
    plot_map(rows, out / "map.png", title=f"2-DOF {args.bit} bit, {args.t_final:g} s per cell, {damping}")
    print(f"wrote {out / 'map.csv'} and {out / 'map.png'} ({len(rows)} cells)")
    return 0


if __name__ == "__main__":
    sys.exit(run(main))
