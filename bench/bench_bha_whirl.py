"""BHA whirl, thesis BHA, contacts at both stabilizers and the bit gauge, 1 s (issue 18).

Variants of the same model, run interleaved in one process (REPEATS rounds; the
figures of a variant are its median wall time and its counts, which repeat exactly):

``drake_isolation``  the composed diagram (BHA + three BoreholeContacts wired by ports),
                     Drake's own steps and witness isolation: the reference event sequence
``crossing``         the same diagram, simulate(crossing_prediction=True): steps steered onto
                     each predicted guard crossing so Drake's bisection isolates it at once
``fused``            build_bha_whirl(fused=True): the BHA computes the contact wrenches in its
                     own derivatives (one Python callback per evaluation), Drake's isolation
``fused_crossing``   both: what run_bha_whirl does by default

Per variant: wall time and CPU time, steps, derivative evaluations, error-control rejections, events,
the microseconds per evaluation (wall / evaluations), whether its event sequence (contact,
from-mode, to-mode, in order) equals the reference's, the largest event-time difference
from it, and the largest |V_rel| while rolling (the no-slip residual, <= 1e-6 m/s).

``baseline_issue`` records the figures the issue and the lead measured before this work
(commit 8a8e1f6: MatrixGain gathers, Drake isolation): they are not re-measured here;
``baseline_float_kernel`` the side-by-side runs before and after TimoshenkoBHA's float kernel;
``baseline_settled_approach`` those before and after the settled crossing approach (simulate).

``profile`` (one more ``fused_crossing`` run, not timed with the others): CPU seconds by
callback (the BHA's derivatives, its rolling_force output, the contacts' witness functions, the
simulate() monitor; the rest is Drake's C++ and the logging it calls), evaluations per step.

Run: ``python bench/run.py --only bha_whirl`` (``BENCH_BHA_WHIRL_T`` sets the window,
``BENCH_BHA_WHIRL_REPEATS`` the rounds).
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from downhole_dynamics.diagrams.bha_whirl import BHAWhirlScenario, run_bha_whirl  # noqa: E402

T_FINAL = float(os.environ.get("BENCH_BHA_WHIRL_T", 1.0))
REPEATS = int(os.environ.get("BENCH_BHA_WHIRL_REPEATS", 2))
VARIANTS = {
    "drake_isolation": dict(fused=False, crossing_prediction=False),
    "crossing": dict(fused=False, crossing_prediction=True),
    "fused": dict(fused=True, crossing_prediction=False),
    "fused_crossing": dict(fused=True, crossing_prediction=True),
}
BASELINE_ISSUE = {
    "note": "before issue 18 (MatrixGain node gathers, Drake isolation); issue text and the lead's run",
    "wall_s_quiet_machine": 41.9, "derivative_evaluations": 137984, "steps": 17953, "events": 254,
}


def _rolling_slip(res) -> float:
    worst = 0.0
    for name in ("bit_gauge", "stabilizer_node6", "top_stabilizer"):
        rolling = res.mode_of(name) == "rolling"
        if rolling.any():
            worst = max(worst, float(np.max(np.abs(res[f"{name}.v_rel"][rolling]))))
    return worst


BASELINE_FLOAT_KERNEL = {
    "note": "fused_crossing, 1 s, fresh processes alternating (3 pairs), load 5-7 on the 2 cores: commit bf3c782 "
            "(before) against issue-18-bha (TimoshenkoBHA float kernel, BoreholeContact no-op derivatives)",
    "before_cpu_s": [4.35, 4.32, 4.28], "after_cpu_s": [2.50, 2.45, 2.49],
    "before_wall_s": [9.36, 9.20, 9.10], "after_wall_s": [5.55, 5.43, 5.51],
    "evaluations_before_after": [34006, 33747], "steps_before_after": [4495, 4458],
}

BASELINE_SETTLED_APPROACH = {
    "note": "fused_crossing, 1 s, fresh processes alternating (7 pairs), load 3-5 on the 2 cores: main 1f1c492 "
            "(before) against issue-18-bha2 (settled secant approach, dot-product state check); CPU noisy under load, "
            "the counts repeat exactly; event sequence equal, times within 2.5e-8 s",
    "before_cpu_s": [2.60, 3.11, 4.09, 2.77, 2.75, 3.41, 2.93],
    "after_cpu_s": [2.55, 2.96, 2.54, 2.63, 2.68, 3.10, 2.76],
    "evaluations_before_after": [33740, 32746], "steps_before_after": [4457, 4314],
    "not_kept": "memo of the float kernel's free acceleration by (state, inputs): 4,893 of 33,740 derivative and "
                "2,447 of 2,533 rolling_force calls hit, CPU 2.45 s with it and 2.44 s without (3 interleaved rounds)",
}


def profile(t_final: float = T_FINAL) -> dict:
    """CPU seconds by callback in one fused_crossing run (wrapped methods; ~1 us per call added)."""
    import importlib
    from downhole_dynamics.systems import borehole_contact, timoshenko_bha
    simulate_module = importlib.import_module("downhole_dynamics.diagrams.simulate")
    targets = {
        "bha_derivatives": (timoshenko_bha.TimoshenkoBHA, "DoCalcTimeDerivatives"),
        "bha_rolling_force_output": (timoshenko_bha.TimoshenkoBHA, "_calc_rolling_force"),
        "monitor": (simulate_module._Monitor, "__call__"),
    }
    for name in ("_impact_witness", "_separation_witness", "_slip_witness", "_rolling_margin_witness"):
        targets["witness" + name[:-len("_witness")]] = (borehole_contact.BoreholeContact, name)
    totals = {name: [0, 0.0] for name in targets}
    originals = {}

    def wrapped(name, function):
        def call(*args, **kwargs):
            start = time.process_time()
            try:
                return function(*args, **kwargs)
            finally:
                totals[name][0] += 1
                totals[name][1] += time.process_time() - start
        return call

    for name, (cls, attribute) in targets.items():
        originals[name] = getattr(cls, attribute)
        setattr(cls, attribute, wrapped(name, originals[name]))
    try:
        start = time.process_time()
        res = run_bha_whirl(BHAWhirlScenario(t_final=t_final), progress=False, **VARIANTS["fused_crossing"])
        total = time.process_time() - start
    finally:
        for name, (cls, attribute) in targets.items():
            setattr(cls, attribute, originals[name])
    out = {"cpu_s": total, "steps": res.stats["steps"],
           "evaluations_per_step": res.stats["derivative_evaluations"] / res.stats["steps"]}
    for name, (calls, seconds) in totals.items():
        out[name] = {"calls": calls, "cpu_s": seconds, "us_per_call": 1e6 * seconds / max(calls, 1),
                     "share": seconds / total}
    # the witness calls include the rolling_force output they read (RollingBreaksGuard)
    return out


def run(t_final: float = T_FINAL, repeats: int = REPEATS, variants=None) -> dict:
    names = list(variants or VARIANTS)
    walls = {name: [] for name in names}
    cpus = {name: [] for name in names}
    last = {}
    for _ in range(repeats):
        for name in names:
            start, cpu_start = time.perf_counter(), time.process_time()
            res = run_bha_whirl(BHAWhirlScenario(t_final=t_final), progress=False, **VARIANTS[name])
            walls[name].append(time.perf_counter() - start)
            cpus[name].append(time.process_time() - cpu_start)
            last[name] = res
    reference = last[names[0]].events
    out = {"t_final_s": t_final, "repeats": repeats, "reference": names[0], "baseline_issue": BASELINE_ISSUE,
           "baseline_float_kernel": BASELINE_FLOAT_KERNEL, "baseline_settled_approach": BASELINE_SETTLED_APPROACH}
    for name in names:
        res = last[name]
        wall = statistics.median(walls[name])
        same = [(a.contact, a.from_mode, a.to_mode) for a in res.events] == \
               [(b.contact, b.from_mode, b.to_mode) for b in reference]
        out[name] = {
            "wall_s": wall, "walls_s": walls[name],
            # CPU seconds of this process: under load (other jobs on the 2 cores) the wall time
            # stretches, the CPU time much less
            "cpu_s": statistics.median(cpus[name]), "cpus_s": cpus[name],
            "steps": res.stats["steps"], "derivative_evaluations": res.stats["derivative_evaluations"],
            "rejections_error_control": res.stats["step_shrinkages_error_control"],
            "events": len(res.events), "us_per_evaluation": 1e6 * wall / res.stats["derivative_evaluations"],
            "same_event_sequence": same,
            "max_event_time_difference_s": (max(abs(a.t - b.t) for a, b in zip(res.events, reference))
                                            if same and reference else None),
            "max_rolling_slip_m_s": _rolling_slip(res),
            "speedup_vs_reference": statistics.median(walls[names[0]]) / wall,
        }
    if "fused_crossing" in names:
        out["profile"] = profile(t_final)
    return out


if __name__ == "__main__":
    import json
    print(json.dumps(run(), indent=1, default=float))
