"""Rotor-stator, Table 2, mu = 0.15, 10 s: exact hybrid vs regularized, ours vs a plain scipy port.

Contenders, all in one run:

``exact``             ours: BoreholeContact with exact modes on RotorStator, run_rotor_stator's defaults
                      (fused diagram, RK5 at accuracy 6e-8, events to 1e-9 s),
                      logging the rotor's state (as the port's timed run keeps only its solution);
                      ``exact_tight``: the same at accuracy 1e-8; ``exact_composed``: the composed
                      diagram (contact wrench through its port) at the same settings
``regularized``       ours: the same diagram with friction_model="regularized" (eq. 17)
``baseline_scipy``    the thesis code ported to scipy as is, with the regularized law (eq. 17,
                      eps 1e4 s/m, delta 1e3 s/m), RK45 at the thesis tolerances (rtol 1e-5,
                      atol 1e-6, first and max step 0.01 s): reference/thesis_port.py

Accuracy is measured against ``reference``: the same exact hybrid model integrated
mode by mode with scipy DOP853 at rtol 1e-10 and event functions
(reference/rotor_stator_hybrid.py; its rolling onset converges to 1e-9 s
between rtol 1e-8 and 1e-12). Its cost is reported too.

Figures per contender: wall and CPU time (exact and baseline: the median of
three interleaved runs, since this shared machine's speed drifts), derivative evaluations, and the
errors of: the first impact time; the rolling (backward whirl) onset, taken
for every contender as the first time |V_rel| stays below the thesis's
V_min = 1e-3 m/s for 0.1 s; the mean whirl speed over 8-10 s; and the largest
|V_rel| after the onset (the no-slip residual; physically zero).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from downhole_dynamics.diagrams.rotor_stator import CONTACT, load_scenario, run_rotor_stator  # noqa: E402
from reference import rotor_stator_hybrid as reference_model  # noqa: E402
from reference.thesis_port import TABLE2, X0  # noqa: E402
from reference.thesis_port import run as run_port  # noqa: E402

MU, T_FINAL, V_MIN, HOLD = 0.15, 10.0, 1e-3, 0.1
R, CLEARANCE = TABLE2["R"], TABLE2["Rc"]


REPEATS = 3   # exact and baseline are timed 3 times, interleaved: this shared VM's speed drifts by 30 %


def _timed(function):
    wall, cpu = time.perf_counter(), time.process_time()
    out = function()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def _timed_interleaved(functions: dict, repeats: int) -> dict:
    """{name: (out, median wall, median cpu, all walls)}, the contenders alternating per round."""
    walls = {name: [] for name in functions}
    cpus = {name: [] for name in functions}
    outs = {}
    for _ in range(repeats):
        for name, function in functions.items():
            outs[name], wall, cpu = _timed(function)
            walls[name].append(wall)
            cpus[name].append(cpu)
    return {name: (outs[name], float(np.median(walls[name])), float(np.median(cpus[name])), walls[name],
                   cpus[name]) for name in functions}


def _onset(t, v_rel):
    """First time |V_rel| <= V_MIN holds for HOLD seconds."""
    small = np.abs(v_rel) <= V_MIN
    start = None
    for i in range(t.size):
        if small[i]:
            start = i if start is None else start
            if t[i] - t[start] >= HOLD:
                return float(t[start])
        else:
            start = None
    return None


def _figures(t, r, whirl_speed, v_rel, first_impact):
    onset = _onset(t, v_rel)
    late = t >= T_FINAL - 2.0
    weights = np.append(np.diff(t), 0.0) * late
    after = t > onset + HOLD if onset is not None else np.zeros(t.size, bool)
    return {"first_impact_s": first_impact, "rolling_onset_s": onset,
            "mean_whirl_8_10_rad_s": float(np.sum(weights * whirl_speed) / weights.sum()),
            "max_slip_after_onset_m_s": float(np.max(np.abs(v_rel[after]))) if after.any() else None}


def _first_crossing(t, r, dense):
    """First r = clearance, root of the solver's own interpolant (as ode45 output would give)."""
    from scipy.optimize import brentq
    i = int(np.argmax(r > CLEARANCE))
    return float(brentq(lambda s: np.hypot(*dense(s)[[0, 2]]) - CLEARANCE, t[i - 1], t[i], xtol=1e-14))


def run_reference():
    events, samples = reference_model.simulate(reference_model.Model(mu_s=MU, mu_k=MU), X0_OURS, T_FINAL,
                                               sample_dt=1e-4)
    y, z, _, ydot, zdot, phidot = samples["state"]
    r = np.hypot(y, z)
    whirl_speed = (y * zdot - z * ydot) / r**2
    return _figures(samples["t"], r, whirl_speed, R * phidot + whirl_speed * r, events[0][0]), len(events)


X0_OURS = (X0[0], X0[2], X0[4], X0[1], X0[3], X0[5])   # listing (X, X', Y, Y', phi, phi') -> ours


def run_ours(friction_model, **settings):
    scenario = load_scenario().with_changes(mu=MU, friction_model=friction_model, t_final=T_FINAL)
    # the CLI's sampling (5e-4 s); onset and slip figures are read from these samples of the
    # rotor's state (the contact's r, whirl speed and V_rel are these functions of it)
    res = run_rotor_stator(scenario, log_period=5e-4, progress=False, log_energy=False, log_contact=False,
                           **settings)
    first = next(e.t for e in res.events if e.from_mode == "free")
    y, z, ydot, zdot, phidot = (res[f"rotor.{name}"] for name in ("y", "z", "ydot", "zdot", "phidot"))
    r = np.hypot(y, z)
    whirl_speed = (y * zdot - z * ydot) / r**2
    return (_figures(res.t, r, whirl_speed, R * phidot + whirl_speed * r, first),
            res.stats["derivative_evaluations"], len(res.events))


def run_baseline():
    out = run_port(MU, friction="regularized", torque_sign=+1, t_final=T_FINAL)
    return out, out["derivative_evaluations"], None


def baseline_figures(out):
    """Accuracy figures of the baseline from a second, untimed run with dense output (same steps)."""
    dense = run_port(MU, friction="regularized", torque_sign=+1, t_final=T_FINAL, dense_output=True)
    X, Xd, Y, Yd, phi, phid = dense["x"]
    r = np.hypot(X, Y)
    whirl_speed = (X * Yd - Y * Xd) / r**2
    return _figures(dense["t"], r, whirl_speed, R * phid + whirl_speed * r,
                    _first_crossing(dense["t"], r, dense["dense"]))


def _errors(figures, ref):
    def diff(key):
        if figures[key] is None or ref[key] is None:
            return None
        return abs(figures[key] - ref[key])
    return {"first_impact_error_s": diff("first_impact_s"), "rolling_onset_error_s": diff("rolling_onset_s"),
            "mean_whirl_rel_error": diff("mean_whirl_8_10_rad_s") / abs(ref["mean_whirl_8_10_rad_s"]),
            "max_slip_after_onset_m_s": figures["max_slip_after_onset_m_s"]}


def run() -> dict:
    out = {"case": f"Table 2, mu = {MU}, physical torque sign, x0 of the listing, {T_FINAL:g} s"}
    (ref, ref_events), ref_wall, ref_cpu = _timed(run_reference)
    out["reference"] = {**ref, "wall_time_s": ref_wall, "cpu_time_s": ref_cpu, "events": ref_events,
                        "method": "scipy DOP853 rtol 1e-10, event functions, restart per mode"}
    contenders = {"exact": lambda: run_ours("exact"),
                  "exact_tight": lambda: run_ours("exact", accuracy=1e-8),
                  "exact_composed": lambda: run_ours("exact", fused=False),
                  "regularized": lambda: run_ours("regularized"),
                  "baseline_scipy": run_baseline}
    timings = _timed_interleaved({k: contenders[k] for k in ("exact", "baseline_scipy")}, REPEATS)
    for name in ("exact_tight", "exact_composed", "regularized"):
        out_, wall, cpu = _timed(contenders[name])
        timings[name] = (out_, wall, cpu, [wall], [cpu])
    for name in contenders:
        (figures, evaluations, events), wall, cpu, walls, _ = timings[name]
        if name == "baseline_scipy":
            figures = baseline_figures(figures)
        # evaluations per CPU second: the per-evaluation cost, comparable across changes of the RHS
        out[name] = {"wall_time_s": wall, "cpu_time_s": cpu, "wall_times_s": walls,
                     "derivative_evaluations": int(evaluations), "evaluations_per_cpu_s": evaluations / cpu,
                     **({"events": events} if events is not None else {}),
                     **figures, **_errors(figures, ref)}
    base, exact = out["baseline_scipy"], out["exact"]
    out["speedup_exact_vs_baseline_wall"] = base["wall_time_s"] / exact["wall_time_s"]
    out["speedup_exact_vs_baseline_cpu"] = base["cpu_time_s"] / exact["cpu_time_s"]
    out["evaluations_ratio_baseline_vs_exact"] = base["derivative_evaluations"] / exact["derivative_evaluations"]
    out["speedup_exact_vs_regularized_cpu"] = out["regularized"]["cpu_time_s"] / exact["cpu_time_s"]
    out["speedup_exact_vs_baseline_cpu_per_round"] = [
        b / e for b, e in zip(timings["baseline_scipy"][4], timings["exact"][4])]
    return out


if __name__ == "__main__":
    import json
    print(json.dumps(run(), indent=2, default=float))
