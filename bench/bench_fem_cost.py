"""FEM drillstring (Table 6): CPU per derivative evaluation and per step, in two regimes.

Windows (``run_drillstring`` on the default fused build, ``log_period`` 0.01 s):

``thesis``   the thesis's start (every node at omega, the pipe spring relaxed), 0 -> 0.5 s: the
             bench_drillstring window (no contact rolls; impacts, slides, bit dwelling)
``steady``   the scenario's steady start, 0 -> 0.72 s; the figures of its window from 0.6 s on
             (step observer), where the node-6 stabilizer rolls (from 0.574 s) as a 2-D stick and
             the bit gauge impacts, slides and rolls every few ms

Contenders, interleaved round by round in one process (CPU seconds, ``time.process_time``; the
machine is shared): ``compiled`` (the default: bha_kernels' compiled fill and 2-D stick solves)
and ``python_stick`` (the same build with ``_FloatKernel.compiled_stick = None``: the 2-D stick's
rows and KKT solves in Python floats, as before). Both must take the same steps and evaluations
and give the same events at the same times (bit for bit): the compiled solves are the Python
path's numbers. Before/after figures against another source tree are not taken here (run this
file in both trees).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from downhole_dynamics.diagrams.drillstring import (build_fem_drillstring, load_drillstring_scenario,  # noqa: E402
                                                    run_drillstring)

WINDOWS = {"thesis": ("thesis", 0.5, None), "steady": ("steady", 0.72, 0.6)}


def _run(start, t_final, t_window, compiled_stick=True) -> dict:
    scenario = load_drillstring_scenario("thesis_table6").with_changes(start=start)
    built = build_fem_drillstring(scenario)
    if not compiled_stick:
        built.bha._kernel.compiled_stick = None
    mark = {}

    def observe(root, integrator):
        if t_window is not None and not mark and root.get_time() >= t_window:
            mark.update(t=root.get_time(), cpu=time.process_time(),
                        evaluations=integrator.get_num_derivative_evaluations(),
                        steps=integrator.get_num_steps_taken())
    cpu = time.process_time()
    res = run_drillstring(scenario, t_final=t_final, progress=False, log_period=0.01, raise_on_failure=False,
                          built=built, step_observer=observe)
    end = time.process_time()
    out = _figures(end - cpu, t_final, int(res.stats["derivative_evaluations"]), int(res.stats["steps"]))
    out.update(events=len(res.events), status=res.status,
               event_list=[(e.t, e.contact, e.from_mode, e.to_mode) for e in res.events])
    if mark:
        out["window"] = dict(t_start=mark["t"], **_figures(end - mark["cpu"], t_final - mark["t"],
                                                           out["derivative_evaluations"] - mark["evaluations"],
                                                           out["steps"] - mark["steps"]))
    return out


def _figures(cpu, simulated, evaluations, steps) -> dict:
    return {"cpu_s": cpu, "simulated_s": simulated, "cpu_per_simulated_s": cpu / simulated,
            "derivative_evaluations": evaluations, "steps": steps,
            "cpu_us_per_evaluation": 1e6 * cpu / evaluations, "cpu_us_per_step": 1e6 * cpu / steps}


def run(rounds: int = 2) -> dict:
    _run("thesis", 0.01, None)            # numba's load and the cached kernels, outside the figures
    results = {}
    for name, (start, t_final, t_window) in WINDOWS.items():
        runs = {"compiled": [], "python_stick": []}
        for _ in range(rounds):
            runs["compiled"].append(_run(start, t_final, t_window, compiled_stick=True))
            runs["python_stick"].append(_run(start, t_final, t_window, compiled_stick=False))
        reference = runs["compiled"][0]["event_list"]
        same = all(r["event_list"] == reference and r["steps"] == runs["compiled"][0]["steps"]
                   and r["derivative_evaluations"] == runs["compiled"][0]["derivative_evaluations"]
                   for rs in runs.values() for r in rs)
        for rs in runs.values():
            for r in rs:
                del r["event_list"]
        best = {key: min(rs, key=lambda r: r["cpu_s"]) for key, rs in runs.items()}
        figure = "window" if t_window is not None else None
        ratio = ((best["python_stick"][figure]["cpu_s"] / best["compiled"][figure]["cpu_s"]) if figure
                 else best["python_stick"]["cpu_s"] / best["compiled"]["cpu_s"])
        results[name] = {"start": start, "t_final_s": t_final, "window_from_s": t_window, "best": best,
                         "runs": runs, "same_steps_evaluations_events": same,
                         "cpu_ratio_python_stick_to_compiled": ratio}
    return results


if __name__ == "__main__":
    import json
    print(json.dumps(run(int(sys.argv[1]) if len(sys.argv) > 1 else 2), indent=2, default=str))
