"""Wireline conveyance benchmark: one 145 s thesis run, against the one-system-per-contact baseline.

* ``thesis_run``: ``diagrams/scenarios/thesis_wireline.toml`` as shipped (9 Teflon
  centralizers, rugose hole, 145 s): wall and CPU time, steps, derivative
  evaluations, the real-time factor (simulated / wall seconds; the goal is > 1).
* ``per_body_baseline``: the same physics with one wall-contact system per
  contact body (62 systems) instead of one numpy system for all, on a 3 s
  window in the rugose section, and ours on the same window: the speedup.
* ``kernels``: the derivative kernels compiled (numba, the default when
  installed) against the numpy path (``build_wireline(compiled=False)``) on a
  15 s window that meets the ledge and hangs up (rugose, nose from 250 ft), in
  this process: steps, evaluations and events of both (the same events; the steps differ a little,
  summation order), the CPU ratio.
* ``accuracy``: the default integrator accuracy 1e-4 against 1e-3 and 3e-6
  on a 20 s rugose window that meets a marginal ledge: 1e-4 agrees with 3e-6
  (the string hangs up), 1e-3 lets it pass.
"""

from __future__ import annotations

import time

from downhole_dynamics.diagrams.wireline import build_wireline, load_scenario, run_wireline


def _timed(function):
    wall, cpu = time.perf_counter(), time.process_time()
    value = function()
    return value, time.perf_counter() - wall, time.process_time() - cpu


def _figures(result, wall, cpu):
    stats = result.sim.stats
    return {"sim_s": float(result.t[-1]), "wall_s": wall, "cpu_s": cpu, "steps": int(stats["steps"]),
            "derivative_evaluations": int(stats["derivative_evaluations"]),
            "real_time_factor": float(result.t[-1]) / wall, "mean_tension_lbf": result.mean_tension_lbf,
            "min_tension_lbf": result.min_tension_lbf, "stuck_s": result.stuck_seconds,
            "depth_reached_ft": result.depth_reached_ft}


def run() -> dict:
    scenario = load_scenario("thesis_wireline")
    result, wall, cpu = _timed(lambda: run_wireline(scenario, progress=False))
    out = {"thesis_run": _figures(result, wall, cpu)}

    window = load_scenario("thesis_wireline", {"run": {"t_final_s": 3.0, "start_nose_md_ft": 250.0}})
    ours, ours_wall, ours_cpu = _timed(lambda: run_wireline(window, built=build_wireline(window), progress=False))
    base, base_wall, base_cpu = _timed(lambda: run_wireline(window, built=build_wireline(window, contact_per_body=True),
                                                            progress=False))
    out["per_body_baseline"] = {
        "window_s": 3.0, "contact_systems": len(build_wireline(window, contact_per_body=True).contacts),
        "ours": _figures(ours, ours_wall, ours_cpu), "baseline": _figures(base, base_wall, base_cpu),
        "speedup_cpu": base_cpu / ours_cpu,
        "same_tension_lbf": abs(ours.mean_tension_lbf - base.mean_tension_lbf),
    }

    ledge = load_scenario("thesis_wireline", {"run": {"t_final_s": 15.0, "start_nose_md_ft": 250.0}})
    kernels = {}
    for name, compiled in (("numpy", False), ("compiled", True), ("numpy_again", False), ("compiled_again", True)):
        built = build_wireline(ledge, compiled=compiled)
        r, w, c = _timed(lambda: run_wireline(ledge, built=built, progress=False))
        kernels[name] = {**_figures(r, w, c), "events": len(r.sim.events)}
    kernels["speedup_cpu"] = ((kernels["numpy"]["cpu_s"] + kernels["numpy_again"]["cpu_s"])
                              / (kernels["compiled"]["cpu_s"] + kernels["compiled_again"]["cpu_s"]))
    out["kernels"] = kernels

    accuracy = {}
    for value in (1e-3, 1e-4, 3e-6):
        s = load_scenario("thesis_wireline", {"run": {"t_final_s": 20.0, "start_nose_md_ft": 250.0,
                                                      "accuracy": value}})
        r, w, c = _timed(lambda: run_wireline(s, progress=False))
        accuracy[f"{value:g}"] = _figures(r, w, c)
    out["accuracy"] = accuracy
    return out


if __name__ == "__main__":
    import json
    print(json.dumps(run(), indent=2))
