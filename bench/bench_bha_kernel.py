"""The FE BHA's compiled free acceleration (systems/bha_kernels.py, issue 18): on against off.

* ``bha_whirl``: diagrams.bha_whirl (thesis BHA, fused contacts at both stabilizers and the bit
  gauge, 120 rpm, RK5, crossing prediction: run_bha_whirl's defaults), 1 s, kernel on and off
  (``DOWNHOLE_BHA_KERNEL``, read when the diagram is built) in interleaved rounds in this process:
  CPU and wall per run, derivative evaluations, CPU per evaluation, events and the largest
  event-time difference from the kernel-off run.
* ``free_acceleration``: microseconds per ``_FloatKernel.free_acceleration`` call, on and off, at
  states of the whirl run (every contact pressing in a sliding or rolling mode).
* ``fem_drillstring``: diagrams.drillstring Table 6 (build_fem_drillstring, seven fused 2-D stick
  contacts), 0.3 s, on and off, the same figures.
* ``fresh_process``: what a new process that has built the whirl diagram pays on top, cache
  warm: importing numba, and the kernel's first call (numba loads its registries, which import
  scipy.linalg for its BLAS check, and the cached code); in new processes (median of 3).

* ``fresh_run``: the whirl 1 s run alone in a new process (numba's load included when on), on,
  and off alternating.

The machine is shared (2 cores, several jobs): compare the on/off figures of the same round.
Run: ``python bench/run.py --only bha_kernel`` (``BENCH_BHA_KERNEL_REPEATS`` rounds, default 3).
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from downhole_dynamics.diagrams.bha_whirl import BHAWhirlScenario, build_bha_whirl, run_bha_whirl  # noqa: E402
from downhole_dynamics.diagrams.drillstring import load_drillstring_scenario, run_drillstring  # noqa: E402

REPEATS = int(os.environ.get("BENCH_BHA_KERNEL_REPEATS", 3))
T_WHIRL = 1.0
T_FEM = 0.3


def _with_kernel(on: bool, function):
    previous = os.environ.get("DOWNHOLE_BHA_KERNEL")
    os.environ["DOWNHOLE_BHA_KERNEL"] = "1" if on else "0"
    try:
        return function()
    finally:
        if previous is None:
            del os.environ["DOWNHOLE_BHA_KERNEL"]
        else:
            os.environ["DOWNHOLE_BHA_KERNEL"] = previous


def _timed(function):
    wall, cpu = time.perf_counter(), time.process_time()
    res = function()
    return res, time.process_time() - cpu, time.perf_counter() - wall


def _compare(runs: dict) -> dict:
    """Figures per variant (median CPU and wall over the rounds) and the events against 'off'."""
    reference = runs["off"]["last"].events
    out = {}
    for name, record in runs.items():
        res = record["last"]
        events = res.events
        same = [(e.contact, e.from_mode, e.to_mode) for e in events] == \
               [(e.contact, e.from_mode, e.to_mode) for e in reference]
        evaluations = int(res.stats["derivative_evaluations"])
        cpu = statistics.median(record["cpu"])
        out[name] = {"cpu_s": cpu, "cpus_s": record["cpu"], "wall_s": statistics.median(record["wall"]),
                     "walls_s": record["wall"], "steps": int(res.stats["steps"]),
                     "derivative_evaluations": evaluations, "cpu_us_per_evaluation": 1e6 * cpu / evaluations,
                     "events": len(events), "same_event_sequence_as_off": same,
                     "max_event_time_difference_s": (max((abs(a.t - b.t) for a, b in zip(events, reference)),
                                                         default=0.0) if same else None)}
    out["cpu_ratio_off_over_on"] = out["off"]["cpu_s"] / out["on"]["cpu_s"]
    out["cpu_ratios_per_round"] = [off / on for off, on in zip(runs["off"]["cpu"], runs["on"]["cpu"])]
    return out


def _warm_up() -> None:
    """numba imported and the cached kernel loaded (fresh_process measures that cost) before the rounds."""
    kernel = build_bha_whirl(BHAWhirlScenario(), fused=True).bha._kernel
    kernel.compiled(np.zeros(2 * kernel.n), [0.0] * 3, 0.0, None, None)


def _rounds(run_once, repeats: int) -> dict:
    _warm_up()
    runs = {name: {"cpu": [], "wall": [], "last": None} for name in ("on", "off")}
    for round_ in range(repeats):
        for name in (("on", "off") if round_ % 2 == 0 else ("off", "on")):
            res, cpu, wall = _with_kernel(name == "on", lambda: _timed(run_once))
            runs[name]["cpu"].append(cpu)
            runs[name]["wall"].append(wall)
            runs[name]["last"] = res
    return _compare(runs)


def bha_whirl(repeats: int = REPEATS) -> dict:
    return _rounds(lambda: run_bha_whirl(BHAWhirlScenario(t_final=T_WHIRL), progress=False), repeats)


def fem_drillstring(repeats: int = 4) -> dict:
    table6 = load_drillstring_scenario("thesis_table6")
    return _rounds(lambda: run_drillstring(table6, t_final=T_FEM, progress=False, log_period=0.01,
                                           raise_on_failure=False), repeats)


def free_acceleration(calls: int = 20000) -> dict:
    """us per free_acceleration call at the last state of a short whirl run, every contact pressing
    on the wall in each mode ported (sliding_positive, sliding_negative, rolling)."""
    built = build_bha_whirl(BHAWhirlScenario(t_final=0.05), fused=True)
    kernel = built.bha._kernel
    context = built.diagram.CreateDefaultContext()
    built.set_spinning(context)
    bha_context = built.bha.GetMyContextFromRoot(context)
    x = bha_context.get_continuous_state_vector().CopyToVector()
    n = kernel.n
    for base, _ in kernel.pre.fused:          # press every contact node 0.1 mm into the wall
        x[base + 1], x[base + 2] = 0.0128, 0.0
    compiled = kernel.compiled
    out = {}
    for label, modes in (("sliding_positive", [1.0] * 3), ("sliding_negative", [2.0] * 3), ("rolling", [3.0] * 3)):
        for name, path in (("on", compiled), ("off", None)):
            kernel.compiled = path
            best = np.inf
            for _ in range(3):
                start = time.process_time()
                for _ in range(calls):
                    kernel.free_acceleration(x, modes, 1.0, 1.0, None, None)
                best = min(best, time.process_time() - start)
            out[f"{label}_{name}_us"] = 1e6 * best / calls
    kernel.compiled = compiled
    out["n_generalized"] = n
    return out


_FRESH = r"""
import time
from downhole_dynamics.diagrams.bha_whirl import BHAWhirlScenario, build_bha_whirl
import numpy as np
built = build_bha_whirl(BHAWhirlScenario(), fused=True)      # the project's own imports, not counted
kernel = built.bha._kernel
x = np.zeros(2 * kernel.n)
start = time.process_time()
import numba
imported = time.process_time()
kernel.compiled(x, [0.0] * 3, 0.0, None, None)
loaded = time.process_time()
print(imported - start, loaded - imported)
"""


def fresh_process(samples: int = 3) -> dict:
    """CPU seconds a new process spends importing numba and at the kernel's first call (cache
    warm: the bench's earlier runs wrote it)."""
    imports, loads = [], []
    for _ in range(samples):
        done = subprocess.run([sys.executable, "-c", _FRESH], capture_output=True, text=True, check=True)
        numba_import, first_call = map(float, done.stdout.split())
        imports.append(numba_import)
        loads.append(first_call)
    return {"numba_import_cpu_s": statistics.median(imports), "first_call_cpu_s": statistics.median(loads),
            "samples_numba_import": imports, "samples_first_call": loads}


_FRESH_RUN = r"""
import time
from downhole_dynamics.diagrams.bha_whirl import BHAWhirlScenario, run_bha_whirl
start = time.process_time()
res = run_bha_whirl(BHAWhirlScenario(t_final=1.0), progress=False)
print(time.process_time() - start, res.stats["steps"], len(res.events))
"""


def fresh_run(pairs: int = 3) -> dict:
    """The BHA whirl 1 s run alone in a new process (build, numba's load when on, run), on and off
    alternating: CPU seconds of each."""
    out = {"on_cpu_s": [], "off_cpu_s": [], "steps_events": []}
    for _ in range(pairs):
        for name, flag in (("on", "1"), ("off", "0")):
            done = subprocess.run([sys.executable, "-c", _FRESH_RUN], capture_output=True, text=True, check=True,
                                  env={**os.environ, "DOWNHOLE_BHA_KERNEL": flag})
            cpu, steps, events = done.stdout.split()
            out[f"{name}_cpu_s"].append(float(cpu))
            out["steps_events"].append((name, int(steps), int(events)))
    return out


def run() -> dict:
    return {"bha_whirl": bha_whirl(), "free_acceleration": free_acceleration(),
            "fem_drillstring": fem_drillstring(), "fresh_process": fresh_process(), "fresh_run": fresh_run(),
            "note": "interleaved rounds in one process, 2 shared cores under load: compare on/off per round"}


if __name__ == "__main__":
    import json
    which = sys.argv[1:] or ["bha_whirl", "free_acceleration", "fem_drillstring", "fresh_process", "fresh_run"]
    print(json.dumps({name: globals()[name]() for name in which}, indent=1, default=float))
