"""Rotor-stator whirl study (thesis section 6.1, Figs. 39-43) from the command line.

One run::

    python analysis/rotor_stator.py --mu 0.15 --out out/rs_015
        [--mu-static MUS] [--omega W] [--friction exact|regularized]
        [--thesis-torque-sign] [--t-final T] [--scenario FILE.toml]

writes ``timeseries.csv`` (t_s, x_m, y_m, r_m, phi_rad, phi_dot_rad_s,
whirl_speed_rad_s, v_rel_m_s, normal_force_N, tangential_force_N,
rolling_force_N, friction_power_W, mode; x and y are the thesis's lateral
X, Y = y, z of conventions.py), ``events.csv`` (t_s, contact, from_mode,
to_mode), ``summary.json`` (time
fraction per mode, first contact and first rolling time, mean whirl speed
over the last 2 s, regime, derivative evaluations, wall time) and the nine
panels (a)-(i) of Figs. 39-41 as PNG (one file per panel and all nine in
``panels.png``).

Regime map (Figs. 42-43)::

    python analysis/rotor_stator.py --sweep --out out/rs_sweep
        [--mu-range 0:0.15:7] [--omega-range 12:16:5] [--t-final T]
        [--workers N | --scheduler tcp://host:8786] [--resume | --overwrite]

writes ``sweep.csv`` (one row per (mu, omega): regime, time fractions,
first contact and rolling times in s, mean whirl speed in rad/s, ... and the
runner's ``status``) and ``sweep_regimes.png``, ``fig42_friction.png``
(whirl-to-spin ratio vs mu), ``fig43_speed.png`` (first rolling time vs
omega). The cells run in parallel through the sweep runner
(:mod:`analysis.sweep`); Ctrl-C or SIGTERM keep the finished cells (exit 130 /
143) and ``--resume`` runs the rest.
"""

from __future__ import annotations

import functools
import os
import sys
import time
from pathlib import Path


import numpy as np

from downhole_dynamics.analysis import whirl
from downhole_dynamics.analysis._cli import (ArgumentParser, CliError, add_output_arguments, check_limit, parse_range,
                           prepare_output_dir, run)
from downhole_dynamics.analysis.sweep import SweepResults, run_sweep
from downhole_dynamics.diagrams.rotor_stator import (CONTACT, DEFAULT_ACCURACY, RotorStatorScenario, load_scenario,
                                                     run_rotor_stator, shared_rotor_stator)
from downhole_dynamics.results import Results
from downhole_dynamics.validation import check_positive

__all__ = ["main", "run_case", "RotorStatorRun", "write_outputs", "plot_panels", "sweep", "sweep_cell",
           "plot_sweep", "RotorStatorSweep", "thesis_rolling_force", "TIMESERIES_COLUMNS", "SWEEP_COLUMNS"]

# timeseries.csv: each signal of _timeseries() with its unit in the column name
SERIES_UNITS = {"t": "s", "x": "m", "y": "m", "r": "m", "phi": "rad", "phi_dot": "rad_s", "whirl_speed": "rad_s",
                "v_rel": "m_s", "normal_force": "N", "tangential_force": "N", "rolling_force": "N",
                "friction_power": "W", "mode": None}
TIMESERIES_COLUMNS = tuple(name if unit is None else f"{name}_{unit}" for name, unit in SERIES_UNITS.items())
PANELS = (("a", "orbit"), ("b", "radial_position"), ("c", "spin_speed"), ("d", "whirl_speed"),
          ("e", "slip_speed"), ("f", "normal_force"), ("g", "tangential_force"),
          ("h", "rolling_force"), ("i", "rolling_status"))
REGIME_COLORS = {"no_contact": "#bbbbbb", "synchronous_forward_whirl": "#1f77b4", "forward_whirl": "#6baed6",
                 "impacts": "#ff7f0e", "backward_whirl_sliding": "#d62728", "backward_whirl_rolling": "#7b2d8e",
                 "unknown": "#000000"}


def run_case(scenario: RotorStatorScenario, *, accuracy: float = DEFAULT_ACCURACY, log_period: float = 5e-4,
             progress: bool | None = None) -> "RotorStatorRun":
    """One run with the CLI's logging: its time series, events, summary and the nine panels."""
    res = run_rotor_stator(scenario, accuracy=accuracy, log_period=log_period, progress=progress,
                           raise_on_failure=False, log_energy=False)
    return RotorStatorRun(res, scenario)


class RotorStatorRun(Results):
    """One rotor-stator run: ``timeseries`` and ``events`` tables, the whirl summary, panels (a)-(i).

    ``save(folder)`` writes ``timeseries.csv``, ``events.csv``, ``summary.json``,
    ``panel_<a..i>_<name>.png`` and ``panels.png`` (all nine). ``simulation`` is
    the :class:`~downhole_dynamics.diagrams.simulate.SimulationResults` of the run.
    """

    def __init__(self, simulation, scenario: RotorStatorScenario):
        self.simulation = simulation
        self.scenario = scenario
        self._summary = None

    @property
    def status(self) -> str:
        return self.simulation.status

    def tables(self) -> dict:
        series = _timeseries(self.simulation)
        res = self.simulation
        return {"timeseries": {column: series[name] for name, column in zip(SERIES_UNITS, TIMESERIES_COLUMNS)},
                "events": {"t_s": [e.t for e in res.events], "contact": [e.contact for e in res.events],
                           "from_mode": [e.from_mode for e in res.events],
                           "to_mode": [e.to_mode for e in res.events]}}

    def summary(self) -> dict:
        if self._summary is None:
            self._summary = {**whirl.summarize(self.simulation, CONTACT),
                             "scenario": _scenario_record(self.scenario)}
        return self._summary

    def figures(self) -> dict:
        return _panel_figures(self.simulation, self.scenario)


def _timeseries(res) -> dict[str, np.ndarray]:
    c = CONTACT
    return {"t": res.t, "x": res["rotor.y"], "y": res["rotor.z"], "r": res[f"{c}.r"], "phi": res["rotor.phi"],
            "phi_dot": res["rotor.phidot"], "whirl_speed": res[f"{c}.whirl_speed"], "v_rel": res[f"{c}.v_rel"],
            "normal_force": res[f"{c}.normal_force"], "tangential_force": res[f"{c}.tangential_force"],
            "rolling_force": res[f"{c}.rolling_force"], "friction_power": res[f"{c}.friction_power"],
            "mode": res.mode_of(c)}


def thesis_rolling_force(res, scenario: RotorStatorScenario) -> np.ndarray:
    """Eq. 26 as printed (thesis torque sign, no rdot or imbalance terms), per sample (N).

    F_tR = [C Omega r - (m R / J)(K_phi (phi - omega t) + C_phi phidot)] / (1 + m R^2 / J):
    the listing's post-processing value of panel (h), for runs with the
    thesis torque sign, whose rotor has no exact rolling force to log.
    """
    p, R = scenario.rotor, scenario.contact.contact_radius
    m, J = p.mass, p.polar_inertia
    whirl_r = res[f"{CONTACT}.whirl_speed"] * res[f"{CONTACT}.r"]
    windup = res["rotor.phi"] - p.drive_speed * res.t
    value = (p.lateral_damping * whirl_r - (m * R / J) * (p.torsional_stiffness * windup
                                                         + p.torsional_damping * res["rotor.phidot"]))
    return np.where(res[f"{CONTACT}.normal_force"] > 0, value / (1 + m * R**2 / J), 0.0)


def write_outputs(res, scenario: RotorStatorScenario, out: Path, *, plots: bool = True) -> dict:
    """timeseries.csv, events.csv, summary.json and (optionally) the panels; returns the summary."""
    run_results = RotorStatorRun(res, scenario)
    run_results.save(out, figures=plots)
    return run_results.summary()


def _scenario_record(scenario: RotorStatorScenario) -> dict:
    law = scenario.contact.friction
    return {"mu_kinetic": law.mu_kinetic, "mu_static": law.mu_static, "omega_rad_s": scenario.rotor.drive_speed,
            "friction_model": scenario.contact.friction_model, "thesis_torque_sign": scenario.thesis_torque_sign,
            "t_final_s": scenario.t_final, "clearance_m": scenario.contact.clearance,
            "contact_radius_m": scenario.contact.contact_radius}


def plot_panels(res, scenario: RotorStatorScenario, out: Path, *, prefix: str = "panel") -> list[Path]:
    """The nine panels (a)-(i) of Figs. 39-41: one PNG each and panels.png with all nine."""
    import matplotlib.pyplot as plt

    paths = []
    for name, fig in _panel_figures(res, scenario, prefix=prefix).items():
        paths.append(Path(out) / f"{name}.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths


def _panel_figures(res, scenario: RotorStatorScenario, *, prefix: str = "panel") -> dict:
    """``{prefix}_<key>_<name>``: the nine panels one per figure, and ``panels``: all nine."""
    import matplotlib.pyplot as plt

    s = _timeseries(res)
    if scenario.thesis_torque_sign:   # no exact rolling force: the listing's eq. 26
        s["rolling_force"] = thesis_rolling_force(res, scenario)
    c, R = scenario.contact.clearance, scenario.contact.contact_radius
    rolling = s["mode"] == "rolling"
    theory = np.where(rolling, whirl.theoretical_rolling_whirl(s["r"], s["phi_dot"], R), np.nan)
    law = scenario.contact.friction
    title = (f"mu = {law.mu_kinetic:g}, omega = {scenario.rotor.drive_speed:g} rad/s, "
             f"{scenario.contact.friction_model}{', thesis torque sign' if scenario.thesis_torque_sign else ''}")

    def draw(key, ax):
        t = s["t"]
        if key == "a":
            theta = np.linspace(0, 2 * np.pi, 200)
            ax.plot(1e3 * s["x"], 1e3 * s["y"], "k", lw=0.4)
            ax.plot(1e3 * c * np.cos(theta), 1e3 * c * np.sin(theta), "r:", lw=1.2, label="clearance")
            ax.set(xlabel="X (mm)", ylabel="Y (mm)", title="(a) rotor centre orbit")
            ax.set_aspect("equal", adjustable="datalim")
        elif key == "b":
            ax.plot(t, 1e3 * s["r"], "k", lw=0.6)
            ax.axhline(1e3 * c, color="r", ls="--", lw=1, label="clearance")
            ax.set(xlabel="time (s)", ylabel="r (mm)", title="(b) radial position")
        elif key == "c":
            ax.plot(t, s["phi_dot"], "k", lw=0.6)
            ax.set(xlabel="time (s)", ylabel="spin speed (rad/s)", title="(c) rotor spin speed")
        elif key == "d":
            ax.plot(t, s["whirl_speed"], "k", lw=0.6, label="whirl")
            ax.plot(t, theory, "r--", lw=1, label="-(R/r) spin, rolling")
            ax.set(xlabel="time (s)", ylabel="whirl speed (rad/s)", title="(d) whirl speed")
            ax.legend(loc="best", fontsize=7)
        elif key == "e":
            ax.plot(t, s["v_rel"], "k", lw=0.6)
            ax.set(xlabel="time (s)", ylabel="V_rel (m/s)", title="(e) slip speed at the contact")
        elif key == "f":
            ax.plot(t, s["normal_force"], "k", lw=0.6)
            ax.set(xlabel="time (s)", ylabel="F_N (N)", title="(f) normal contact force")
        elif key == "g":
            ax.plot(t, s["tangential_force"], "k", lw=0.6)
            ax.set(xlabel="time (s)", ylabel="F_t (N)", title="(g) tangential (friction) force")
        elif key == "h":
            contact = s["normal_force"] > 0
            ax.plot(t, np.where(contact, s["tangential_force"], np.nan), "k", lw=0.6, label="F_t applied")
            label = "F_tR, eq. 26 (thesis)" if scenario.thesis_torque_sign else "F_tR needed to roll"
            ax.plot(t, np.where(contact, s["rolling_force"], np.nan), "r:", lw=1, label=label)
            ax.set(xlabel="time (s)", ylabel="force (N)", title="(h) friction vs rolling force")
            ax.legend(loc="best", fontsize=7)
        elif key == "i":
            ax.plot(t, rolling.astype(float), "r.", ms=1.5, label="rolling mode (exact)")
            if scenario.thesis_torque_sign:
                flag = whirl.thesis_rolling_flag(res, CONTACT, needed=s["rolling_force"])
                ax.plot(t, 0.5 * flag, "b.", ms=1.5, label="thesis flag (|V_rel| <= 1e-3 m/s), shown at 0.5")
                ax.legend(loc="best", fontsize=7)
            ax.set(xlabel="time (s)", ylabel="status (1 = active)", title="(i) backward whirl, pure rolling",
                   ylim=(-0.1, 1.1))
        ax.grid(True, lw=0.3)

    figures = {}
    for key, name in PANELS:
        fig, ax = plt.subplots(figsize=(5, 3.6), constrained_layout=True)
        draw(key, ax)
        fig.suptitle(title, fontsize=8)
        figures[f"{prefix}_{key}_{name}"] = fig
    fig, axes = plt.subplots(3, 3, figsize=(14, 11), constrained_layout=True)
    for (key, _), ax in zip(PANELS, axes.ravel()):
        draw(key, ax)
    fig.suptitle(title)
    figures["panels"] = fig
    return figures


SWEEP_COLUMNS = ("mu", "omega_rad_s", "regime", "fraction_no_contact", "fraction_forward_sliding",
                 "fraction_backward_sliding", "fraction_rolling", "first_contact_time_s", "first_rolling_time_s",
                 "mean_whirl_last2_rad_s", "whirl_to_spin_ratio_last2", "events", "derivative_evaluations",
                 "wall_time_s", "run_status", "run_message", "status", "error")
# Plausibility limits of the CLI (typos, not physics: the thesis runs 10 s at 12-16 rad/s)
MAX_OMEGA_RAD_S = 1000.0     # ~9,500 rpm, above any drilling or test-rig rotor
MAX_T_FINAL_S = 1e4          # s simulated per run
MAX_ACCURACY = 1e-2          # integrator accuracy (m for positions): looser is meaningless at mm clearances


def sweep_cell(cell: dict, *, base: RotorStatorScenario, accuracy: float = DEFAULT_ACCURACY) -> dict:
    """One (mu, omega) cell of the regime map: the run's regime over its last 2 s and its statistics."""
    scenario = base.with_changes(mu=cell["mu"], omega=cell["omega_rad_s"])
    # one diagram per worker: mu and omega are Context parameters, set in a fresh Context per cell
    res = run_rotor_stator(scenario, accuracy=accuracy, log_period=2e-3, progress=False,
                           raise_on_failure=False, log_energy=False, built=shared_rotor_stator(scenario))
    if res.status == "interrupted":          # Ctrl-C inside the run: not a result
        raise KeyboardInterrupt
    summary = whirl.summarize(res, CONTACT)
    last = summary["time_fraction_last"]
    return {"regime": summary["regime"],
            "fraction_no_contact": last["no_contact"],
            "fraction_forward_sliding": last["forward_sliding"],
            "fraction_backward_sliding": last["backward_sliding"],
            "fraction_rolling": last["rolling"],
            "first_contact_time_s": summary["first_contact_time_s"],
            "first_rolling_time_s": summary["first_rolling_time_s"],
            "mean_whirl_last2_rad_s": summary["mean_whirl_speed_last_rad_s"],
            "whirl_to_spin_ratio_last2": summary["whirl_to_spin_ratio_last"],
            "events": summary["events"], "derivative_evaluations": summary["derivative_evaluations"],
            "wall_time_s": summary["wall_time_s"], "run_status": res.status, "run_message": res.message}


class RotorStatorSweep(SweepResults):
    """The regime map's rows (``sweep.csv``) and its three figures."""

    def figures(self) -> dict:
        return _sweep_figures(self.rows)


def sweep(base: RotorStatorScenario, mus, omegas, *, accuracy: float = DEFAULT_ACCURACY,
          progress: bool | None = None, workers: int | None = 1, out_dir=None, resume: bool = False,
          overwrite: bool = False, scheduler: str | None = None) -> RotorStatorSweep:
    """Regime of every (mu, omega) pair through :func:`analysis.sweep.run_sweep` (rows: omega outer, mu inner).

    Ctrl-C or SIGTERM return the cells finished so far (``status = "interrupted"``).
    """
    cells = [{"mu": float(mu), "omega_rad_s": float(omega)} for omega in omegas for mu in mus]
    if not cells:
        raise CliError("the sweep has no cells")
    for cell in cells:                   # every cell validated here, before a worker starts
        base.with_changes(mu=cell["mu"], omega=cell["omega_rad_s"])
    workers = max(1, min(workers or os.cpu_count() or 1, len(cells)))
    settings = {**_scenario_record(base), "accuracy": accuracy}
    settings.pop("mu_kinetic"), settings.pop("mu_static"), settings.pop("omega_rad_s")
    from downhole_dynamics.analysis.rotor_stator import sweep_cell as cell_fn        # importable by name in the workers
    return run_sweep(functools.partial(cell_fn, base=base, accuracy=accuracy), cells, out_dir, workers=workers,
                     scheduler=scheduler, resume=resume, overwrite=overwrite, desc="rotor-stator sweep",
                     settings=settings, table="sweep", progress=progress, results_type=RotorStatorSweep)


def plot_sweep(rows, out: Path) -> list[Path]:
    """Write the regime map and the Fig. 42 / Fig. 43 style curves as PNG."""
    import matplotlib.pyplot as plt
    paths = []
    for name, fig in _sweep_figures(rows).items():
        paths.append(out / f"{name}.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths


def _sweep_figures(rows) -> dict:
    """Regime map and the Fig. 42 / Fig. 43 style curves (cells that are done)."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    rows = [r for r in rows if r.get("status", "done") == "done"]
    if not rows:
        return {}
    mus = sorted({r["mu"] for r in rows})
    omegas = sorted({r["omega_rad_s"] for r in rows})
    figures = {}

    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    for row in rows:
        ax.scatter(row["mu"], row["omega_rad_s"], s=220, marker="s", color=REGIME_COLORS.get(row["regime"], "k"))
    present = [name for name in REGIME_COLORS if any(r["regime"] == name for r in rows)]
    ax.legend(handles=[Patch(color=REGIME_COLORS[n], label=n.replace("_", " ")) for n in present],
              loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=8)
    ax.set(xlabel="friction coefficient mu (-)", ylabel="drive speed omega (rad/s)",
           title="regime over the last 2 s (Figs. 42-43)")
    ax.grid(True, lw=0.3)
    figures["sweep_regimes"] = fig

    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    for omega in omegas:
        sel = sorted((r for r in rows if r["omega_rad_s"] == omega), key=lambda r: r["mu"])
        ax.plot([r["mu"] for r in sel], [r["whirl_to_spin_ratio_last2"] for r in sel], "o-",
                label=f"omega = {omega:g} rad/s")
    ax.axhline(1.0, color="grey", lw=0.8, ls=":")
    ax.set(xlabel="friction coefficient mu (-)", ylabel="mean whirl / mean spin, last 2 s (-)",
           title="Fig. 42: effect of friction on whirl")
    ax.legend(fontsize=7)
    ax.grid(True, lw=0.3)
    figures["fig42_friction"] = fig

    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    for mu in mus:
        sel = sorted((r for r in rows if r["mu"] == mu), key=lambda r: r["omega_rad_s"])
        times = [np.nan if r["first_rolling_time_s"] is None else r["first_rolling_time_s"] for r in sel]
        if np.all(np.isnan(times)):
            continue
        ax.plot([r["omega_rad_s"] for r in sel], times, "o-", label=f"mu = {mu:g}")
    ax.set(xlabel="drive speed omega (rad/s)", ylabel="first rolling (backward whirl) time (s)",
           title="Fig. 43: effect of spin speed on backward whirl onset")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    ax.grid(True, lw=0.3)
    figures["fig43_speed"] = fig
    return figures


def main(argv=None) -> int:
    parser = ArgumentParser(prog="rotor_stator.py", description=__doc__.splitlines()[0])
    parser.add_argument("--mu", type=float, help="kinetic (and, without --mu-static, static) friction coefficient")
    parser.add_argument("--mu-static", type=float, help="static friction coefficient (>= --mu)")
    parser.add_argument("--omega", type=float, help="drive speed (rad/s); the run starts spinning at it")
    parser.add_argument("--friction", choices=("exact", "regularized"), default="exact")
    parser.add_argument("--thesis-torque-sign", action="store_true",
                        help="contact torque -F_t R as in the thesis code (reproduces Figs. 39-41)")
    parser.add_argument("--t-final", type=float, help="simulated time (s), default from the scenario (10 s)")
    parser.add_argument("--scenario", help="scenario TOML (default: thesis Table 2)")
    parser.add_argument("--accuracy", type=float, default=DEFAULT_ACCURACY, help="integrator accuracy")
    parser.add_argument("--log-period", type=float, default=5e-4, help="sampling period of the outputs (s)")
    parser.add_argument("--sweep", action="store_true", help="map the regime over --mu-range x --omega-range")
    parser.add_argument("--mu-range", default="0:0.15:7", help="START:STOP:N for --sweep")
    parser.add_argument("--omega-range", default="12:16:5", help="START:STOP:N (rad/s) for --sweep")
    parser.add_argument("--workers", type=int, default=None, help="--sweep: local processes (default: one per core)")
    parser.add_argument("--scheduler", default=None, help="--sweep: run the cells on this Dask scheduler")
    parser.add_argument("--no-plots", action="store_true", help="write the data files only")
    add_output_arguments(parser)
    args = parser.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")                 # a CLI writes files: no display needed

    check_limit("--accuracy", args.accuracy, 0.0, MAX_ACCURACY)
    check_positive("--log-period", args.log_period, "s")
    if args.t_final is not None:
        check_limit("--t-final", args.t_final, 0.0, MAX_T_FINAL_S, "s")
    if args.omega is not None:
        check_limit("--omega", args.omega, 0.0, MAX_OMEGA_RAD_S, "rad/s")
    if args.workers is not None and args.workers < 1:
        raise CliError(f"--workers {args.workers}: must be >= 1")
    if not args.sweep and (args.resume or args.workers is not None or args.scheduler is not None):
        raise CliError("--resume, --workers and --scheduler apply to --sweep only")
    if args.sweep:
        mu_start, mu_stop, mu_count = parse_range(args.mu_range, "--mu-range")
        omega_start, omega_stop, omega_count = parse_range(args.omega_range, "--omega-range")
        if mu_start < 0 or omega_start <= 0:
            raise CliError("--mu-range must be >= 0 and --omega-range > 0")
        check_limit("--omega-range", omega_stop, 0.0, MAX_OMEGA_RAD_S, "rad/s")
    elif args.mu is None and args.scenario is None:
        raise CliError("give --mu (or a --scenario file), or --sweep")
    base = load_scenario(args.scenario)
    base = base.with_changes(mu=args.mu, mu_static=args.mu_static, omega=args.omega, friction_model=args.friction,
                             thesis_torque_sign=args.thesis_torque_sign, t_final=args.t_final)
    out = prepare_output_dir(args.out, resume=args.resume, overwrite=args.overwrite)
    if args.sweep:
        results = sweep(base, np.linspace(mu_start, mu_stop, mu_count),
                        np.linspace(omega_start, omega_stop, omega_count), accuracy=args.accuracy,
                        workers=args.workers, out_dir=out, resume=args.resume, scheduler=args.scheduler)
        results.save(out, figures=not args.no_plots)     # the same sweep.csv the runner wrote, and the figures
        for row in results.rows:
            if row["status"] == "failed":
                print(f"warning: mu = {row['mu']:g}, omega = {row['omega_rad_s']:g} rad/s failed: {row['error']}",
                      file=sys.stderr)
        print(f"wrote {out / 'sweep.csv'}: {results.message()}")
        return results.exit_code
    start = time.perf_counter()
    results = run_case(base, accuracy=args.accuracy, log_period=args.log_period)
    results.save(out, figures=not args.no_plots)
    summary = results.summary()
    print(f"{results.status}: {summary['regime']} over the last 2 s; {summary['events']} events; "
          f"{summary['derivative_evaluations']} derivative evaluations; {time.perf_counter() - start:.1f} s -> {out}")
    if results.status == "stopped":
        print(f"error: {results.simulation.message}", file=sys.stderr)
        return 1
    return 0 if results.status == "completed" else 130


if __name__ == "__main__":
    sys.exit(run(main))
