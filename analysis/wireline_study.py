"""The thesis's conveyance-accessory studies (Part One, Section 3) as one command.

::

    python analysis/wireline_study.py --quick --out out/wireline      # a preview: see README "Run times"
    python analysis/wireline_study.py --out out/wireline              # the full matrix (145 s runs)
    python analysis/wireline_study.py --only bare_steel,bare_coated --out out/fig9

Runs the matrix of ``diagrams/scenarios/thesis_wireline_studies.toml``
(bare steel and coated; four Teflon centralizer designs at 5,000 / 10,000 /
20,000 ft; steel centralizers at two stand-offs; coated with steel or Teflon
centralizers; Teflon ball 5/6/7 in; hemisphere vs ball vs front wheel) and
writes, under ``--out``:

* ``<run>/tension.csv`` (t_s, depth_ft, tension_lbf, speed_in_s) and ``<run>/tension.png``;
* ``summary.csv`` (run, mean_tension_lbf, min_tension_lbf, stuck_seconds, depth_reached_ft,
  seconds_below_600_lbf: the time in dips below the thesis's 600 lbf threshold,
  tension_std_lbf: the time-weighted standard deviation, the thesis's "fluctuation");
* ``fig9.png``, ``fig17.png`` ... ``fig25.png``: the thesis comparison plots;
* ``fig27.png``: mean and min tension per configuration by section;
* ``table1.csv`` / ``table1.md``: the recommended accessories per hole condition,
  from short runs of candidate configurations in each condition.

Cells run through the sweep runner (:mod:`analysis.sweep`): local processes
(``--jobs``) or a Dask cluster (``--scheduler``). Every finished run is
written at once (its folder appears complete or not at all, and a line in
``cells.jsonl``); Ctrl-C or SIGTERM stop every worker, keep the finished runs
(exit 130 / 143) and ``--resume`` runs the rest; an existing non-empty
``--out`` is refused unless ``--resume`` or ``--overwrite``. ``--quick`` runs the runs marked quick over a
shorter window with the string in the rugose section, at a looser
integrator accuracy, and Table 1 with shorter runs; it previews the files,
not converged numbers. The orderings the thesis reports are checked in both
modes (``orderings.csv``), the five numbers it quotes set beside ours
(``thesis_comparison.csv``). ``--thesis-spring`` makes the cable the
thesis's linear spring, which pushes when the string hangs up.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np


from downhole_dynamics.analysis._cli import ArgumentParser, CliError, add_output_arguments, prepare_output_dir, run as run_cli
from downhole_dynamics.analysis.sweep import run_sweep
from downhole_dynamics import units
from downhole_dynamics.scenario import Table, read_toml
from downhole_dynamics.resources import scenario_file

__all__ = ["StudyRun", "load_study", "run_cell", "study_cell", "run_study", "orderings", "recommend", "main",
           "THESIS_NUMBERS"]

STUDY_FILE = scenario_file("thesis_wireline_studies.toml")
SECTION_COLOURS = {"bare": "gray", "blue": "tab:blue", "violet": "tab:purple", "green": "tab:green",
                   "cyan": "tab:cyan", "orange": "tab:orange", "depth": "black"}
# what the thesis reports (digest 1.3), for the side-by-side table
THESIS_NUMBERS = {
    "flat section, Teflon centralizers (upper limit)": 1250.0,
    "bare steel, mean": 550.0,
    "low-friction centralizers, mean": 1000.0,
    "1.5 in Teflon centralizers, mean": 1100.0,
    "0.75 in Teflon centralizers, mean": 900.0,
}
# summary.csv columns after "run", with their formats; the seed ensemble averages the same metrics
SUMMARY_METRICS = {"mean_tension_lbf": ".1f", "min_tension_lbf": ".1f", "stuck_seconds": ".3f",
                   "depth_reached_ft": ".2f", "seconds_below_600_lbf": ".2f", "tension_std_lbf": ".1f"}
TEFLON_DESIGNS = ("teflon_fluted_1.5", "teflon_fluted_0.75", "teflon_elliptical_1.5", "teflon_elliptical_0.75")
QUICK_START_NOSE_FT = 250.0         # --quick: the nose 100 ft into the rugose section, string mostly in it
QUICK_T_FINAL = 12.0
QUICK_TABLE_T_FINAL = 5.0
# --quick integrates at 1e-3 (the full runs at the scenario's 1e-4): about 1.5 times faster, the same
# tension wherever the string slides, but a marginal ledge can be passed at 1e-3 where the converged run hangs
QUICK_ACCURACY = 1e-3
TABLE_START_NOSE_FT = 250.0


@dataclasses.dataclass(frozen=True)
class StudyRun:
    name: str
    section: str
    figures: tuple
    label: str
    overrides: dict
    quick: bool = False


def _cable_overrides(overrides: dict, elongation: float) -> dict:
    """A run that names a logging depth gets its stiffness from the elongation coefficient."""
    cable = dict(overrides.get("cable", {}))
    if "depth_ft" in cable and not any(k.startswith("stiffness") for k in cable):
        cable = {"stiffness": None, "elongation_coefficient_mm_kN_km": elongation, **cable}
    return {**overrides, "cable": cable} if cable else dict(overrides)


def load_study(path: Path = STUDY_FILE) -> dict:
    data = read_toml(path)
    table = Table(data, Path(path).name)
    elongation = table.number("elongation_coefficient_mm_kN_km", 136.7)
    runs = []
    for run in table.tables("run"):
        name = run.string("name")
        runs.append(StudyRun(name, run.string("section"), tuple(str(f) for f in run.raw("figures", ())),
                             run.string("label", name),
                             _cable_overrides(run.table("overrides", {}).data, elongation),
                             run.boolean("quick", False)))
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise CliError(f"{path}: run names must be unique")
    return {"base": data.get("base", "thesis_wireline"), "runs": runs, "table1": data.get("table1", {}),
            "elongation": elongation}


def _merge(a: dict, b: dict) -> dict:
    from downhole_dynamics.diagrams.wireline import merge_overrides
    return merge_overrides(a, b)


def run_cell(base: str, name: str, overrides: dict, out_dir: str | None, t_final: float | None,
             start_nose_ft: float | None, label: str = "") -> dict:
    """One simulation (in a worker process): writes its CSV and PNG, returns the summary and the curves."""
    from downhole_dynamics.diagrams.simulate import SimulationError
    from downhole_dynamics.diagrams.wireline import load_scenario, run_wireline

    run_overrides = dict(overrides)
    run_table = dict(run_overrides.get("run", {}))
    if t_final is not None:                  # --quick: a short window and a looser integrator accuracy
        run_table.update({"t_final": None, "t_final_s": t_final, "accuracy": QUICK_ACCURACY})
    if start_nose_ft is not None:
        run_table.update({"start_nose_md": None, "start_nose_md_ft": start_nose_ft})
    if run_table:
        run_overrides["run"] = run_table
    scenario = load_scenario(base, run_overrides)
    started = time.perf_counter()
    message = ""
    try:
        result = run_wireline(scenario, progress=False)
    except SimulationError as error:       # keep what was simulated and say why it stopped
        message = str(error)
        result = run_wireline(scenario, progress=False, raise_on_failure=False)
    if result.sim.status == "interrupted":  # Ctrl-C inside the run: a cut-short run is not a result
        raise KeyboardInterrupt
    wall = time.perf_counter() - started
    if out_dir is not None:                # the folder appears complete or not at all
        folder = Path(out_dir) / name
        partial = folder.with_name(folder.name + PARTIAL)
        shutil.rmtree(partial, ignore_errors=True)
        result.write_csv(partial / "tension.csv")
        import matplotlib.pyplot as plt
        figure = result.tension_figure(title=f"{name}: {label}")
        figure.savefig(partial / "tension.png", dpi=110)
        plt.close(figure)
        shutil.rmtree(folder, ignore_errors=True)
        partial.rename(folder)
    summary = {"run": name, **result.summary(), "wall_s": wall, "sim_s": float(result.t[-1]),
               "steps": int(result.sim.stats["steps"]), "message": message or result.sim.message}
    return {"summary": summary, "curves": _decimate(result.t, result.descent_ft, result.tension_lbf,
                                                    result.speed_in_s)}


def _decimate(t, descent_ft, tension_lbf, speed_in_s) -> dict:
    every = max(1, len(t) // 3000)
    return {"t": t[::every], "descent_ft": descent_ft[::every], "tension_lbf": tension_lbf[::every],
            "speed_in_s": speed_in_s[::every]}


def _read_curves(folder: Path) -> dict:
    """The figure curves of a finished run from its tension.csv."""
    data = np.loadtxt(folder / "tension.csv", delimiter=",", skiprows=1, ndmin=2)
    return _decimate(data[:, 0], data[:, 1], data[:, 2], data[:, 3])


def _study_spec(study_file: str, thesis_spring: bool) -> dict:
    study = load_study(Path(study_file))
    if thesis_spring:
        study["runs"] = [dataclasses.replace(r, overrides=_merge(r.overrides, {"cable": {"slack": False}}))
                         for r in study["runs"]]
        spec = dict(study["table1"])
        spec["condition"] = [{**c, "overrides": _merge(c.get("overrides", {}), {"cable": {"slack": False}})}
                             for c in spec["condition"]]
        study["table1"] = spec
    return study


def study_cell(cell: dict, *, study_file: str, quick: bool, thesis_spring: bool, out: str) -> dict:
    """One cell of the study in a worker: ``{"run": name, "seed": k}`` (the matrix; seed 1 is the
    study's own hole) or ``{"condition": c, "candidate": d}`` (Table 1). Returns its summary row."""
    study = _study_spec(study_file, thesis_spring)
    start = QUICK_START_NOSE_FT if quick else None
    if "condition" in cell:
        spec = study["table1"]
        cond = next(c for c in spec["condition"] if c["name"] == cell["condition"])
        cand = next(c for c in spec["candidate"] if c["name"] == cell["candidate"])
        t_final = QUICK_TABLE_T_FINAL if quick else float(spec.get("t_final_s", 60.0))
        result = run_cell(study["base"], f"{cond['name']}__{cand['name']}",
                          _merge(cond.get("overrides", {}), cand.get("overrides", {})), None, t_final,
                          TABLE_START_NOSE_FT, "")
    else:
        r = next(r for r in study["runs"] if r.name == cell["run"])
        seed = int(cell.get("seed", 1))
        t_final = QUICK_T_FINAL if quick else None
        if seed == 1:
            result = run_cell(study["base"], r.name, r.overrides, out, t_final, start, r.label)
        else:
            result = run_cell(study["base"], f"{r.name}_seed{seed}", _merge(r.overrides, {"wellbore": {"seed": seed}}),
                              str(Path(out) / "seeds"), t_final, start, f"{r.label}, hole seed {seed}")
    summary = dict(result["summary"])
    summary.pop("run")
    return summary


PARTIAL = ".partial"       # a run folder being written; renamed when complete


def select_runs(study: dict, quick: bool, only: list[str] | None):
    """The runs of the matrix: those marked quick (``quick``), or the named ones (``only``)."""
    if only is not None:
        if not only:
            raise CliError("--only: give at least one run name")
        unknown = sorted(set(only) - {r.name for r in study["runs"]})
        if unknown:
            raise CliError(f"--only: unknown run(s) {', '.join(unknown)}; known: "
                           f"{', '.join(r.name for r in study['runs'])}")
        return [r for r in study["runs"] if r.name in only]
    return [r for r in study["runs"] if (r.quick or not quick)]


def run_study(out: Path, quick: bool = False, jobs: int = 2, only: list[str] | None = None,
              table1: bool = True, study_file: Path = STUDY_FILE, thesis_spring: bool = False,
              seeds: int = 1, *, resume: bool = False, overwrite: bool = False, scheduler: str | None = None,
              progress: bool | None = None) -> dict:
    """Run the matrix. ``thesis_spring``: the cable is the thesis's linear spring, which also pushes
    (its simulator's spring element) instead of a cable that goes slack (the default).

    ``seeds > 1`` also runs every configuration in the rugose holes of seeds
    2..N (files under ``seeds/``) and writes ``ensemble.csv`` (means over the
    seeds) with the orderings checked on those means too: whether a string
    passes a marginal ledge or hangs on it is sensitive, so one hole decides
    little.

    An interrupted study (Ctrl-C, SIGTERM) writes its files from the finished
    runs only and returns ``status = "interrupted"`` with the exit code.
    """
    study = _study_spec(str(study_file), thesis_spring)
    runs = select_runs(study, quick, only)
    out = prepare_output_dir(out, resume=resume, overwrite=overwrite)
    settings = {"quick": bool(quick), "thesis_spring": bool(thesis_spring),
                "study_file": str(Path(study_file).resolve())}
    from downhole_dynamics.analysis.wireline_study import study_cell as cell_fn       # importable by name in the workers
    fn = functools.partial(cell_fn, study_file=str(study_file), quick=quick, thesis_spring=thesis_spring,
                           out=str(out))
    cells = [{"run": r.name, "seed": seed} for seed in range(1, seeds + 1) for r in runs]
    sweep = run_sweep(fn, cells, out, workers=jobs, scheduler=scheduler, resume=resume, desc="runs",
                      settings=settings, table="cells", progress=progress)
    for partial in list(out.glob(f"*{PARTIAL}")) + list((out / "seeds").glob(f"*{PARTIAL}")):
        shutil.rmtree(partial, ignore_errors=True)           # runs cut short by the interruption
    results = {}
    for row in sweep.done:
        name, seed = row["run"], row["seed"]
        summary = {"run": name if seed == 1 else f"{name}_seed{seed}",
                   **{k: v for k, v in row.items() if k not in ("run", "seed", "status", "error")}}
        folder = out / name if seed == 1 else out / "seeds" / f"{name}_seed{seed}"
        results[name if seed == 1 else (name, seed)] = {"summary": summary, "curves": _read_curves(folder)}
    done_runs = [r for r in runs if r.name in results]
    summaries = [results[r.name]["summary"] for r in done_runs]
    with (out / "summary.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["run", *SUMMARY_METRICS])
        for s in summaries:
            writer.writerow([s["run"]] + [format(s[m], f) for m, f in SUMMARY_METRICS.items()])
    with (out / "runs.csv").open("w", newline="") as handle:          # timing and stop messages per run
        writer = csv.writer(handle)
        writer.writerow(["run", "section", "sim_s", "wall_s", "steps", "message"])
        for r, s in zip(done_runs, summaries):
            writer.writerow([r.name, r.section, f"{s['sim_s']:.2f}", f"{s['wall_s']:.2f}", s["steps"], s["message"]])
    _figures(out, done_runs, results, quick, study["runs"])
    by_name = {s["run"]: s for s in summaries}
    checks = orderings(by_name)
    with (out / "orderings.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["claim", "holds", "values"])
        for _, claim, holds, values in checks:
            writer.writerow([claim, holds, values])
    ensemble = None
    complete = [r for r in done_runs if all((r.name, k) in results for k in range(2, seeds + 1))]
    if seeds > 1 and complete:
        metrics = tuple(SUMMARY_METRICS)
        ensemble = {}
        for r in complete:
            members = [results[r.name]["summary"]] + [results[(r.name, k)]["summary"] for k in range(2, seeds + 1)]
            ensemble[r.name] = {m: float(np.mean([x[m] for x in members])) for m in metrics}
        with (out / "ensemble.csv").open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["run", "seeds"] + list(metrics))
            for name, e in ensemble.items():
                writer.writerow([name, seeds] + [f"{e[m]:.2f}" for m in metrics])
        ensemble_checks = {key: (holds, values) for key, _, holds, values in orderings(ensemble)}
        with (out / "orderings.csv").open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["claim", "holds", "values", f"holds_mean_of_{seeds}_holes", "values_mean"])
            for key, claim, holds, values in checks:
                writer.writerow([claim, holds, values, *ensemble_checks[key]])
    table, status, signum = None, sweep.status, sweep.signum
    if table1 and not only and status == "completed":
        table, table_sweep = _table1(out, study, quick, jobs, settings, fn, resume=resume, scheduler=scheduler,
                                     progress=progress)
        status, signum = table_sweep.status, table_sweep.signum
    flat = None
    reference = results.get("teflon_fluted_1.5_5k")
    if reference is not None and not quick:          # the first 10 ft, still in the flat gauge section
        c = reference["curves"]
        flat = float(np.mean(c["tension_lbf"][c["descent_ft"] < 10.0]))
    comparison = thesis_comparison(by_name, flat)
    with (out / "thesis_comparison.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["quantity", "thesis_lbf", "ours_lbf"])
        for quantity, thesis, ours in comparison:
            writer.writerow([quantity, f"{thesis:.0f}", "" if ours is None else f"{ours:.0f}"])
    exit_code = {"completed": sweep.exit_code}.get(status, 128 + (signum or 2))
    return {"summaries": by_name, "orderings": checks, "table1": table, "results": results,
            "comparison": comparison, "ensemble": ensemble, "status": status, "exit_code": exit_code,
            "sweep": sweep}


# --------------------------------------------------------------------------------------
# Orderings and the comparison with the thesis
# --------------------------------------------------------------------------------------

def orderings(s: dict) -> list[tuple[str, str, bool | None, str]]:
    """The thesis's qualitative findings checked on the summaries: (key, claim, holds, values); None: runs missing."""
    def mean(name):
        return s[name]["mean_tension_lbf"]

    def total(metric, depth):  # over the four Teflon designs at one cable depth
        return sum(s[f"{design}_{depth}"][metric] for design in TEFLON_DESIGNS)

    def check(key, claim, names, test, values):
        if any(n not in s for n in names):
            return key, claim, None, "runs missing"
        return key, claim, bool(test()), values()

    return [
        check("centralizers_beat_bare", "low-friction centralizers beat bare steel (mean tension)",
              ["teflon_fluted_1.5_5k", "teflon_fluted_0.75_5k", "bare_steel"],
              lambda: min(mean("teflon_fluted_1.5_5k"), mean("teflon_fluted_0.75_5k")) > mean("bare_steel"),
              lambda: f"Teflon {mean('teflon_fluted_1.5_5k'):.0f} / {mean('teflon_fluted_0.75_5k'):.0f} vs "
                      f"bare {mean('bare_steel'):.0f} lbf"),
        check("standoff", "1.5 in stand-off keeps a higher mean tension than 0.75 in (Teflon, fluted and smooth)",
              ["teflon_fluted_1.5_5k", "teflon_fluted_0.75_5k", "teflon_elliptical_1.5_5k",
               "teflon_elliptical_0.75_5k"],
              lambda: mean("teflon_fluted_1.5_5k") > mean("teflon_fluted_0.75_5k")
              and mean("teflon_elliptical_1.5_5k") > mean("teflon_elliptical_0.75_5k"),
              lambda: f"fluted {mean('teflon_fluted_1.5_5k'):.0f} vs {mean('teflon_fluted_0.75_5k'):.0f}, "
                      f"smooth {mean('teflon_elliptical_1.5_5k'):.0f} vs {mean('teflon_elliptical_0.75_5k'):.0f} lbf"),
        check("steel_worse", "steel centralizers are worse than Teflon (same stand-off)",
              ["steel_fluted_1.5_5k", "teflon_fluted_1.5_5k", "steel_fluted_0.75_5k", "teflon_fluted_0.75_5k"],
              lambda: mean("steel_fluted_1.5_5k") < mean("teflon_fluted_1.5_5k")
              and mean("steel_fluted_0.75_5k") < mean("teflon_fluted_0.75_5k"),
              lambda: f"1.5 in: steel {mean('steel_fluted_1.5_5k'):.0f} vs Teflon {mean('teflon_fluted_1.5_5k'):.0f}; "
                      f"0.75 in: {mean('steel_fluted_0.75_5k'):.0f} vs {mean('teflon_fluted_0.75_5k'):.0f} lbf"),
        check("coating", "coating raises the tension (bare string; with steel centralizers)",
              ["bare_coated", "bare_steel", "coated_steel_0.75_5k", "steel_fluted_0.75_5k"],
              lambda: mean("bare_coated") > mean("bare_steel")
              and mean("coated_steel_0.75_5k") > mean("steel_fluted_0.75_5k"),
              lambda: f"bare {mean('bare_coated'):.0f} vs {mean('bare_steel'):.0f}; steel 0.75 in "
                      f"{mean('coated_steel_0.75_5k'):.0f} vs {mean('steel_fluted_0.75_5k'):.0f} lbf"),
        # The thesis (Figs. 17 and 19, the four Teflon designs): at 20,000 ft the tension fluctuates more,
        # shows "more dips [with] values lower than 600 lbf" and the string stops more often. Checked on
        # the four designs together; the deepest dips are reported beside, not tested: a single impact's
        # dip scales with sqrt(K m), so the stiffer cable can dip deeper once.
        check("soft_cable", "a softer (deeper) cable fluctuates more, spends more time in dips below 600 lbf "
              "and stops more (four Teflon designs, 20,000 vs 5,000 ft)",
              [f"{d}_{k}" for d in TEFLON_DESIGNS for k in ("5k", "20k")],
              lambda: all(total(m, "20k") > total(m, "5k")
                          for m in ("tension_std_lbf", "seconds_below_600_lbf", "stuck_seconds")),
              lambda: f"tension std {total('tension_std_lbf', '20k') / 4:.0f} vs "
                      f"{total('tension_std_lbf', '5k') / 4:.0f} lbf (mean), below 600 lbf "
                      f"{total('seconds_below_600_lbf', '20k'):.1f} vs {total('seconds_below_600_lbf', '5k'):.1f} s, "
                      f"stuck {total('stuck_seconds', '20k'):.1f} vs {total('stuck_seconds', '5k'):.1f} s (sums); "
                      f"deepest dip {total('min_tension_lbf', '20k') / 4:.0f} vs "
                      f"{total('min_tension_lbf', '5k') / 4:.0f} lbf (mean), deeper in "
                      f"{sum(s[d + '_20k']['min_tension_lbf'] < s[d + '_5k']['min_tension_lbf'] for d in TEFLON_DESIGNS)}"
                      f" of 4 designs"),
    ]


def thesis_comparison(s: dict, flat_tension_lbf: float | None = None) -> list[tuple[str, float, float | None]]:
    """(quantity, thesis lbf, ours lbf) for the five numbers the thesis quotes."""
    def mean_of(names):
        values = [s[n]["mean_tension_lbf"] for n in names if n in s]
        return float(np.mean(values)) if values else None
    ours = [flat_tension_lbf,
            mean_of(["bare_steel"]),
            mean_of(["teflon_fluted_1.5_5k", "teflon_fluted_0.75_5k", "teflon_elliptical_1.5_5k",
                     "teflon_elliptical_0.75_5k"]),
            mean_of(["teflon_fluted_1.5_5k", "teflon_elliptical_1.5_5k"]),
            mean_of(["teflon_fluted_0.75_5k", "teflon_elliptical_0.75_5k"])]
    return [(k, v, o) for (k, v), o in zip(THESIS_NUMBERS.items(), ours)]


# --------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------

FIGURES = {
    "9": "bare string: coated vs not coated (K = 4.8 N/mm, ~5,000 ft)",
    "17": "Teflon centralizer designs at 5,000 ft",
    "18": "Teflon centralizer designs at 10,000 ft",
    "19": "Teflon centralizer designs at 20,000 ft",
    "20": "uncoated string with steel centralizers (green: Teflon 1.5 in reference)",
    "21": "1.5 in steel centralizers at 20,000 ft",
    "22": "coated string: 0.75 in steel vs Teflon centralizers",
    "24": "Teflon-ball nose 5 / 6 / 7 in (1.5 in Teflon centralizers)",
    "25": "nose designs: Teflon ball 6 in, front wheel 6 in, hemisphere",
}


def _hangs_up(summary: dict) -> bool:
    """The string stuck for more than WirelineResult.HANG_UP_FRACTION of its run (a hang-up, not stick-slip)."""
    from downhole_dynamics.diagrams.wireline import WirelineResult
    return summary["sim_s"] > 0 and summary["stuck_seconds"] > WirelineResult.HANG_UP_FRACTION * summary["sim_s"]


def _figures(out: Path, runs, results, quick: bool, study_runs=None):
    """Figs. 9, 17-25 (tension and speed of each figure's runs) and Fig. 27 (bars by section).

    Each figure draws the runs that were run; the title says when that is fewer than the figure's
    runs in the study (``--quick``, ``--only``). Against the nose's descent depth like the thesis,
    or against time when one of its runs hangs up (a hang-up against depth is a vertical line).
    """
    import matplotlib.pyplot as plt
    for fig_no, title in FIGURES.items():
        members = [r for r in runs if fig_no in r.figures]
        if not members:
            continue
        planned = [r for r in (study_runs or runs) if fig_no in r.figures]
        hung = [r.label for r in members if _hangs_up(results[r.name]["summary"])]
        x_key, x_label = ("t", "time (s)") if hung else ("descent_ft", "descent depth of the nose (ft)")
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
        for r in members:
            c = results[r.name]["curves"]
            colour = "tab:green" if (fig_no == "20" and r.section == "blue") else None
            ax1.plot(c[x_key], c["tension_lbf"], lw=0.9, label=r.label, color=colour)
            ax2.plot(c[x_key], c["speed_in_s"], lw=0.8, color=colour)      # colours as in the legend above
        ax1.set_ylabel("cable-head tension (lbf)")
        heading = f"Fig. {fig_no}: {title}"
        if len(members) < len(planned):
            heading += f"\n[{'quick: ' if quick else ''}{len(members)} of its {len(planned)} runs drawn]"
        elif quick:
            heading += " [quick]"
        if hung:
            heading += f"\nagainst time: {', '.join(hung)} hangs up"
        ax1.set_title(heading, fontsize=10)
        ax1.legend(fontsize=8)
        ax1.grid(alpha=0.3)
        ax2.axhline(units.m_to_in(units.ft_to_m(8000.0) / 3600.0), color="gray", ls="--", lw=0.8,
                    label="cable drive speed (8,000 ft/h)")
        ax2.set_ylabel("string speed (in/s)")
        ax2.set_xlabel(x_label)
        ax2.grid(alpha=0.3)
        ax2.legend(fontsize=7, loc="lower right")
        fig.tight_layout()
        fig.savefig(out / f"fig{fig_no}.png", dpi=110)
        plt.close(fig)
    # Fig. 27: mean and min tension per configuration at ~5,000 ft, by section
    order = ["bare", "blue", "violet", "green", "cyan", "orange"]
    bars = [r for section in order for r in runs if r.section == section]
    if not bars:
        return
    fig, ax = plt.subplots(figsize=(max(8, 0.7 * len(bars) + 2), 5))
    x = np.arange(len(bars))
    means = [results[r.name]["summary"]["mean_tension_lbf"] for r in bars]
    mins = [results[r.name]["summary"]["min_tension_lbf"] for r in bars]
    colours = [SECTION_COLOURS[r.section] for r in bars]
    ax.bar(x - 0.2, means, 0.4, color=colours, label="mean")
    ax.bar(x + 0.2, mins, 0.4, color=colours, alpha=0.45, hatch="//", label="min")
    ax.set_xticks(x, [r.label for r in bars], rotation=60, ha="right", fontsize=8)
    ax.set_ylabel("cable-head tension (lbf)")
    ax.set_title("Fig. 27: mean (solid) and min (hatched) cable-head tension, ~5,000 ft"
                 + (" [quick]" if quick else ""))
    ax.grid(axis="y", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "fig27.png", dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------------------
# Table 1
# --------------------------------------------------------------------------------------

def score(summary: dict, t_final: float) -> float:
    """Conveyance score: mean tension, discounted by the fraction of the run spent stuck."""
    return summary["mean_tension_lbf"] * (1.0 - summary["stuck_seconds"] / max(t_final, 1e-9))


def recommend(scores: dict, candidates: list[dict], tolerance: float) -> dict:
    """The cheapest candidate (listed cheapest first) within ``tolerance`` of the best score."""
    best = max(scores[c["name"]] for c in candidates)
    for c in candidates:
        if scores[c["name"]] >= (1.0 - tolerance) * best:
            return c
    return candidates[-1]


def _table1(out: Path, study: dict, quick: bool, jobs: int, settings: dict, fn, *, resume: bool = False,
            scheduler: str | None = None, progress: bool | None = None):
    spec = study["table1"]
    conditions, candidates = spec["condition"], spec["candidate"]
    tolerance = float(spec.get("tolerance", 0.05))
    t_final = QUICK_TABLE_T_FINAL if quick else float(spec.get("t_final_s", 60.0))
    cells = [{"condition": cond["name"], "candidate": cand["name"]} for cond in conditions for cand in candidates]
    sweep = run_sweep(fn, cells, out / "table1_runs", workers=jobs, scheduler=scheduler, resume=resume,
                      desc="table 1", settings=settings, table="table1_runs", progress=progress)
    if sweep.status != "completed" or sweep.count("done") < len(cells):
        return None, sweep
    results = {(row["condition"], row["candidate"]): {"summary": row} for row in sweep.rows}
    rows = []
    for cond in conditions:
        scores = {c["name"]: score(results[(cond["name"], c["name"])]["summary"], t_final) for c in candidates}
        choice = recommend(scores, candidates, tolerance)
        rows.append({"condition": cond["name"], "label": cond.get("label", cond["name"]),
                     "centralizers": choice["centralizers"], "nose": choice["nose"],
                     "coating": bool(choice["coating"]), "candidate": choice["name"], "scores": scores})
    with (out / "table1.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["condition", "centralizers", "nose", "coating", "candidate"] +
                        [f"score_{c['name']}" for c in candidates])
        for r in rows:
            writer.writerow([r["label"], r["centralizers"], r["nose"], "yes" if r["coating"] else "no",
                             r["candidate"]] + [f"{r['scores'][c['name']]:.1f}" for c in candidates])
    lines = ["| | " + " | ".join(r["label"] for r in rows) + " |",
             "|---|" + "---|" * len(rows)]
    for title, options in (("Centralizers", ("Small", "Big")), ("Bottom nose", ("Hemisphere", "Teflon-Ball", "Front-Wheel"))):
        for option in options:
            key = "centralizers" if title == "Centralizers" else "nose"
            lines.append(f"| {title}: {option} | " + " | ".join("X" if r[key] == option else "" for r in rows) + " |")
    lines.append("| Coating | " + " | ".join("X" if r["coating"] else "" for r in rows) + " |")
    note = (f"\nScore = mean cable-head tension x (1 - stuck fraction) over {t_final:g} s runs with the nose "
            f"starting {TABLE_START_NOSE_FT:g} ft down the hole; the cheapest candidate within {100 * tolerance:g} % of the best is recommended "
            f"(cost order: {', '.join(c['name'] for c in candidates)}).\n")
    (out / "table1.md").write_text("\n".join(lines) + "\n" + note)
    return rows, sweep


# --------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------

def main(argv=None) -> int:
    parser = ArgumentParser(prog="wireline_study.py", description="Thesis Part One wireline conveyance studies.")
    parser.add_argument("--quick", action="store_true", help=f"runs marked quick, {QUICK_T_FINAL:g} s each "
                        f"(a preview, not converged numbers)")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="parallel processes")
    parser.add_argument("--scheduler", default=None,
                        help="run the cells on this Dask scheduler (tcp://host:8786) instead of local processes")
    parser.add_argument("--only", default=None, help="comma-separated run names")
    parser.add_argument("--no-table1", action="store_true", help="skip the Table 1 condition runs")
    parser.add_argument("--study-file", default=str(STUDY_FILE), help="the study matrix (TOML)")
    parser.add_argument("--seeds", type=int, default=1, help="also run the matrix in the holes of seeds 2..N "
                        "and check the orderings on the means (ensemble.csv)")
    parser.add_argument("--thesis-spring", action="store_true",
                        help="compatibility: the cable is the thesis's linear spring, which also pushes when the "
                             "string hangs up (default: a cable that goes slack)")
    add_output_arguments(parser)
    args = parser.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")                 # a CLI writes files: no display needed
    if args.jobs < 1:
        raise CliError(f"--jobs {args.jobs}: must be >= 1")
    if args.seeds < 1:
        raise CliError(f"--seeds {args.seeds}: must be >= 1")
    only = None if args.only is None else [name.strip() for name in args.only.split(",") if name.strip()]
    started = time.perf_counter()
    study = run_study(args.out, quick=args.quick, jobs=args.jobs, only=only,
                      table1=not args.no_table1, thesis_spring=args.thesis_spring, seeds=args.seeds,
                      study_file=Path(args.study_file),
                      resume=args.resume, overwrite=args.overwrite, scheduler=args.scheduler)
    print(f"{len(study['summaries'])} runs in {time.perf_counter() - started:.0f} s; wrote {args.out}/summary.csv")
    if study["status"] != "completed":
        print(f"interrupted: {study['sweep'].message()}", file=sys.stderr)
    for _, claim, holds, values in study["orderings"]:
        verdict = "n/a" if holds is None else ("holds" if holds else "DOES NOT HOLD")
        print(f"  [{verdict}] {claim}: {values}")
    for quantity, thesis, ours in study["comparison"]:
        print(f"  {quantity}: thesis {thesis:.0f} lbf, ours {'-' if ours is None else f'{ours:.0f}'} lbf")
    if study["ensemble"]:
        for key, claim, holds, values in orderings(study["ensemble"]):
            verdict = "n/a" if holds is None else ("holds" if holds else "DOES NOT HOLD")
            print(f"  [{verdict} on the mean of {args.seeds} holes] {claim}: {values}")
    if study["table1"]:
        print("  Table 1: " + "; ".join(f"{r['label']}: {r['candidate']}" for r in study["table1"]))
    return study["exit_code"]


if __name__ == "__main__":
    sys.exit(run_cli(main))
