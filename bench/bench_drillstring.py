"""Drillstring models: the FEM drillstring (Table 6) against a faithful scipy port of
FEM_Drillstring.m, and the lumped 3-mass model (Table 3).

Contenders, in one run, interleaved round by round (this shared machine's speed drifts; each
run's CPU seconds, ``time.process_time``, are the figure to compare, wall times are given too):

``fem_fused``       ours: diagrams.drillstring, Table 6 (120 rpm, mu 0.2, ID 4.5 in, K_f 2e8), full
                    FE model (6 elements, 42 DOFs), a contact with exact modes at every node, PDC
                    bit with delay, gravity, K_G, gyroscopics; the thesis's start (every node at
                    omega, the pipe spring relaxed) so both contenders simulate the same motion;
                    what ``run_drillstring`` builds: the BHA evaluates its contacts' wrenches
                    itself (``build_fem_drillstring(fused=True)``)
``fem_composed``    the same model as a plain composed diagram (every contact and the bit wired
                    to the BHA's ``wrench_node<N>`` ports, ``fused=False``): the previous wiring
``baseline_scipy``  the thesis code ported to scipy (reference/fem_drillstring_port.py):
                    numpy RHS zdot = A0 z + B0 F, the code's atan Stribeck and tanh bit laws, ode45
                    = RK45 (rtol 1e-3, atol 1e-4) restarted every 0.0025 s as the code does; no
                    events (its contacts are ``if r >= c`` inside the right-hand side)
``lumped``          ours: Table 3, the lumped 3-mass model with exact contacts and bit stick

Figures per run: CPU and wall seconds, simulated time, derivative evaluations, steps, events.
The issue's targets are for 50 s of Table 6 (faster than real time, >= 10x the port) and 50 s
of the lumped model in under 10 s; this bench measures the windows it is given (default 0.5 s
FEM, 2 s lumped) and extrapolates nothing.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from downhole_dynamics.diagrams.drillstring import (build_fem_drillstring, load_drillstring_scenario,  # noqa: E402
                                                    run_drillstring)
from reference.fem_drillstring_port import FemDrillstringPort, thesis_parameters  # noqa: E402


def _ours(scenario, t_final, **build):
    built = build_fem_drillstring(scenario, **build) if scenario.model == "fem" else None
    wall, cpu = time.perf_counter(), time.process_time()
    res = run_drillstring(scenario, t_final=t_final, progress=False, log_period=0.01, raise_on_failure=False,
                          built=built)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    return {"cpu_s": cpu, "wall_time_s": wall, "simulated_s": float(res.stats["t_end"]),
            "cpu_per_simulated": cpu / t_final, "wall_per_simulated": wall / t_final,
            "derivative_evaluations": int(res.stats["derivative_evaluations"]), "steps": int(res.stats["steps"]),
            "events": len(res.events), "event_sequence": [(e.contact, e.to_mode) for e in res.events],
            "event_times": [e.t for e in res.events], "status": res.status, "message": res.message}


def _port(t_final):
    cpu = time.process_time()
    out = FemDrillstringPort(thesis_parameters(rpm=120, mu0=0.2, kf=2e8, id_in=4.5)).run(t_final)
    cpu = time.process_time() - cpu
    return {"cpu_s": cpu, "wall_time_s": out["wall_time_s"], "simulated_s": out["t_end"],
            "cpu_per_simulated": cpu / t_final, "wall_per_simulated": out["wall_time_s"] / t_final,
            "derivative_evaluations": out["derivative_evaluations"], "steps": out["steps"], "events": 0}


def _best(runs):
    return min(runs, key=lambda r: r["cpu_s"])


def run(t_fem: float = 0.5, t_lumped: float = 2.0, repeats: int = 2) -> dict:
    table6 = load_drillstring_scenario("thesis_table6").with_changes(start="thesis")
    table3 = load_drillstring_scenario("thesis_table3")
    fused, composed, port = [], [], []
    for _ in range(repeats):
        fused.append(_ours(table6, t_fem, fused=True))
        composed.append(_ours(table6, t_fem, fused=False))
        port.append(_port(t_fem))
    best, plain, base = _best(fused), _best(composed), _best(port)
    same = all(r["event_sequence"] == fused[0]["event_sequence"] for r in fused + composed)
    shift = max((abs(a - b) for r in composed for a, b in zip(r["event_times"], fused[0]["event_times"])),
                default=0.0)
    for r in fused + composed:
        del r["event_sequence"], r["event_times"]
    lumped = _ours(table3, t_lumped)
    del lumped["event_sequence"], lumped["event_times"]
    return {
        "window_fem_s": t_fem, "window_lumped_s": t_lumped, "start": "thesis",
        "fem_fused": best, "fem_fused_runs": fused,
        "fem_composed": plain, "fem_composed_runs": composed,
        "baseline_scipy": base, "baseline_scipy_runs": port,
        "fused_vs_composed_cpu": plain["cpu_s"] / best["cpu_s"],
        "same_events_fused_composed": same, "max_event_time_shift_s": shift,
        "speedup_vs_port_cpu": base["cpu_s"] / best["cpu_s"],
        "fem_faster_than_real_time_in_window": best["wall_time_s"] < t_fem,
        "lumped": lumped,
    }


if __name__ == "__main__":
    import json
    t_fem = float(sys.argv[1]) if len(sys.argv) > 1 else 0.5
    t_lumped = float(sys.argv[2]) if len(sys.argv) > 2 else 2.0
    print(json.dumps(run(t_fem, t_lumped, repeats=1), indent=2, default=str))
