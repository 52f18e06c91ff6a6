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
                    (``run_lumped``: the fused diagram over the whole window, logged every 10 ms
                    and every 1 s (the logging's cost), and over a short window, interleaved, the
                    fused diagram (compiled derivative, the top drive hosted in the string) against
                    the same with a TopDrive system, with its Python derivative, with sparse
                    logging, the composed diagram and the composed one with the options it had
                    before crossing prediction and the 0.8 ms cap)

Figures per run: CPU and wall seconds, simulated time, derivative evaluations, steps, events.
The issue's targets are for 50 s of Table 6 (faster than real time, >= 10x the port) and 50 s
of the lumped model in under 10 s; this bench measures the windows it is given (default 0.5 s
FEM, 50 s lumped, and 2 s lumped side by side) and extrapolates nothing. ``table6_50s``
(``run_port_50s``): the port over Table 6's 50 s from the steady start (table angle ahead by
C omega / k_T) and from the thesis start, beside ours over 0.8-1.3 s of the steady start only
(resumed from a checkpoint at 0.8 s), as CPU s per simulated second. Every timed span
excludes building the model (ours and the port's).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from downhole_dynamics.diagrams.drillstring import (build_fem_drillstring, build_lumped_drillstring,  # noqa: E402
                                                    load_drillstring_scenario, run_drillstring)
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


def _port(t_final, start="thesis"):
    # built outside the timed span, as ours (_ours times run_drillstring, not build_fem_drillstring)
    port = FemDrillstringPort(thesis_parameters(rpm=120, mu0=0.2, kf=2e8, id_in=4.5), start=start)
    cpu = time.process_time()
    out = port.run(t_final)
    cpu = time.process_time() - cpu
    return {"start": start, "cpu_s": cpu, "wall_time_s": out["wall_time_s"], "simulated_s": out["t_end"],
            "cpu_per_simulated": cpu / t_final, "wall_per_simulated": out["wall_time_s"] / t_final,
            "derivative_evaluations": out["derivative_evaluations"], "steps": out["steps"], "events": 0}


def _ours_window(scenario, t_from: float, t_to: float) -> dict:
    """Ours over [t_from, t_to] of a run: 0 -> t_from untimed up to a checkpoint (simulate's
    checkpoint_every), then the window timed, resumed from that checkpoint; its counts are the
    window's (the checkpoint's counts subtracted). A window, not a 50 s figure."""
    built = build_fem_drillstring(scenario)
    saved = []
    run_drillstring(scenario, t_final=t_to, built=built, progress=False, log_period=0.01, raise_on_failure=False,
                    checkpoint_every=t_from, on_checkpoint=saved.append, stop_requested=lambda: bool(saved))
    start = saved[0]
    before = start.runner["previous_stats"]
    wall, cpu = time.perf_counter(), time.process_time()
    res = run_drillstring(scenario, t_final=t_to, built=built, progress=False, log_period=0.01, raise_on_failure=False,
                          checkpoint_every=t_from, resume_from=start)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    span = float(res.stats["t_end"]) - start.t
    return {"window_s": [start.t, float(res.stats["t_end"])], "cpu_s": cpu, "wall_time_s": wall,
            "cpu_per_simulated": cpu / span, "wall_per_simulated": wall / span,
            "derivative_evaluations": int(res.stats["derivative_evaluations"] - before["derivative_evaluations"]),
            "steps": int(res.stats["steps"] - before["steps"]),
            "events": len(res.events) - len(start.events), "status": res.status, "message": res.message}


def run_port_50s(t_final: float = 50.0, window=(0.8, 1.3)) -> dict:
    """Table 6 for ``t_final`` on the port, from the steady start (the table angle ahead by
    C omega / k_T) and from the thesis start (the spring relaxed), beside ours measured over
    ``window`` of the steady start only (CPU s per simulated second; ours 50 s costs hours)."""
    steady = _port(t_final, "steady")
    thesis = _port(t_final, "thesis")
    ours = _ours_window(load_drillstring_scenario("thesis_table6"), *window)
    return {"port_steady_start": steady, "port_thesis_start": thesis,
            "ours_steady_start_window": {**ours, "label": (f"ours, Table 6 steady start, measured over "
                                                           f"{ours['window_s'][0]:.4g}-{ours['window_s'][1]:.4g} s "
                                                           f"only (CPU s per simulated second); not a 50 s run")},
            "cpu_per_simulated_ours_window_to_port_steady": ours["cpu_per_simulated"] / steady["cpu_per_simulated"]}


def _best(runs):
    return min(runs, key=lambda r: r["cpu_s"])


def run(t_fem: float = 0.5, t_lumped: float = 50.0, repeats: int = 2) -> dict:
    table6 = load_drillstring_scenario("thesis_table6").with_changes(start="thesis")
    fused, composed, port = [], [], []
    for _ in range(repeats):
        fused.append(_ours(table6, t_fem, fused=True))
        composed.append(_ours(table6, t_fem, fused=False))
        port.append(_port(t_fem))
    best, plain, base = _best(fused), _best(composed), _best(port)
    same = all(r["event_sequence"] == fused[0]["event_sequence"] for r in fused + composed)
    # (only meaningful when the sequences agree: zip would pair unrelated events otherwise)
    shift = max((abs(a - b) for r in composed for a, b in zip(r["event_times"], fused[0]["event_times"])),
                default=0.0) if same else None
    for r in fused + composed:
        del r["event_sequence"], r["event_times"]
    lumped = run_lumped(t_lumped)
    table6_50s = run_port_50s()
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
        "table6_50s": table6_50s,
    }


def _lumped(scenario, t_final, *, fused=True, compiled=None, host_drive=None, log_period=0.01, **options):
    built = build_lumped_drillstring(scenario, fused=fused, host_drive=host_drive)
    if compiled is not None:        # False: the fused string's Python derivative (no numba kernel)
        built.string.compiled = compiled
    cpu, start = time.process_time(), time.perf_counter()
    res = run_drillstring(scenario, t_final=t_final, built=built, progress=False, log_period=log_period,
                          raise_on_failure=False, **options)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return {"wall_time_s": wall, "cpu_time_s": cpu, "simulated_s": float(res.stats["t_end"]),
            "wall_per_simulated": wall / t_final, "cpu_per_simulated": cpu / t_final,
            "derivative_evaluations": int(res.stats["derivative_evaluations"]), "steps": int(res.stats["steps"]),
            "rejected_steps": int(res.stats["step_shrinkages_error_control"]), "events": len(res.events),
            "event_counts": _event_counts(res.events), "status": res.status, "message": res.message,
            "log_period_s": log_period, "samples": int(len(res.t)), "event_times": [e.t for e in res.events]}


def built_compiled(scenario) -> bool:
    """Whether the fused build runs the numba derivative (systems/lumped_kernels.py) here."""
    return bool(build_lumped_drillstring(scenario).string.compiled)


def _event_counts(events) -> dict:
    counts = {}
    for e in events:
        key = f"{e.contact}: {e.from_mode} -> {e.to_mode}"
        counts[key] = counts.get(key, 0) + 1
    return counts


def run_lumped(t_final: float = 50.0, t_compare: float = 2.0, rounds: int = 2) -> dict:
    """Table 3 (thesis Fig. 46) on the lumped model: the fused diagram (the default build, with the
    compiled derivative when numba is installed) over ``t_final`` from the code's start and from
    the imbalance orbit (``start = "orbit"``), the first also logged every 1 s instead of every
    10 ms (``logging_share_of_cpu``: the same steps and events, the logging's share), and over
    ``t_compare`` in ``rounds`` interleaved rounds (CPU seconds side by side: this machine is
    shared) the fused diagram, the same with a TopDrive system instead of the hosted drive
    (``host_drive = False``), with sparse logging, with its Python derivative (``compiled =
    False``), the composed one, and the composed one with the previous options (no crossing
    prediction, 1 ms step cap)."""
    table3 = load_drillstring_scenario("thesis_table3")
    full = _lumped(table3, t_final)
    # the same run logged every second instead of every 10 ms: what the bench's logging costs
    sparse = _lumped(table3, t_final, log_period=1.0)
    same_run = sparse["event_times"] == full["event_times"] and sparse["steps"] == full["steps"]
    # the same window from the imbalance's steady orbit: no ringing start transient, so error
    # control takes ~2 ms steps where the code's start needs 0.8 ms (the scenario's cap, set for
    # that ringing, lifted to 5 ms here)
    orbit = _lumped(table3.with_changes(start="orbit", max_step=5e-3), t_final)
    contenders = {"fused": dict(fused=True), "fused_top_drive_system": dict(fused=True, host_drive=False),
                  "fused_log_every_1s": dict(fused=True, log_period=1.0),
                  "fused_python": dict(fused=True, compiled=False),
                  "composed": dict(fused=False),
                  "composed_previous_options": dict(fused=False, crossing_prediction=False, max_step_size=1e-3)}
    compare = {name: [] for name in contenders}
    for _ in range(rounds):
        for name, options in contenders.items():
            compare[name].append(_lumped(table3, t_compare, **options))
    best = {name: min(runs, key=lambda r: r["cpu_time_s"]) for name, runs in compare.items()}
    for r in [full, sparse, orbit] + [r for runs in compare.values() for r in runs]:
        del r["event_times"]
    return {
        "scenario": "thesis_table3", "accuracy": table3.accuracy, "max_step_s": table3.max_step,
        "fused": full,
        "fused_log_every_1s": sparse, "same_run_either_logging": same_run,
        "logging_share_of_cpu": 1.0 - sparse["cpu_time_s"] / full["cpu_time_s"],
        # measured, not scaled: only a 50 s window answers the "50 s in under 10 s"
        "under_10s_wall_per_50s": full["wall_time_s"] < 10.0 if t_final >= 50.0 else None,
        "fused_orbit_start": orbit,
        "window_s": t_compare, "window": best,
        "compiled_kernel": built_compiled(table3),
        "cpu_ratio_python_to_compiled": best["fused_python"]["cpu_time_s"] / best["fused"]["cpu_time_s"],
        "cpu_ratio_top_drive_system_to_hosted": best["fused_top_drive_system"]["cpu_time_s"] / best["fused"]["cpu_time_s"],
        "cpu_ratio_composed_to_fused": best["composed"]["cpu_time_s"] / best["fused"]["cpu_time_s"],
        "cpu_ratio_previous_to_fused": best["composed_previous_options"]["cpu_time_s"] / best["fused"]["cpu_time_s"],
    }


if __name__ == "__main__":
    import json
    if sys.argv[1:2] == ["port50"]:        # the port over 50 s and our window alone: bench_drillstring.py port50 [T]
        print(json.dumps(run_port_50s(float(sys.argv[2]) if len(sys.argv) > 2 else 50.0), indent=2, default=str))
        sys.exit(0)
    if sys.argv[1:2] == ["lumped"]:        # the lumped part alone: bench_drillstring.py lumped [T] [--write]
        args = [a for a in sys.argv[2:] if a != "--write"]
        lumped = run_lumped(float(args[0]) if args else 50.0)
        print(json.dumps(lumped, indent=2, default=str))
        if "--write" in sys.argv:         # into results.json's drillstring entry, the FEM figures kept
            path = ROOT / "bench" / "results.json"
            document = json.loads(path.read_text())
            document["benchmarks"].setdefault("drillstring", {})["lumped"] = lumped
            path.write_text(json.dumps(document, indent=2, default=float) + "\n")
        sys.exit(0)
    t_fem = float(sys.argv[1]) if len(sys.argv) > 1 else 0.5
    t_lumped = float(sys.argv[2]) if len(sys.argv) > 2 else 50.0
    print(json.dumps(run(t_fem, t_lumped, repeats=1), indent=2, default=str))
