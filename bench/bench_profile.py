"""Benchmark: where the time of each hybrid diagram goes (issue 18, "measure first").

For each diagram (rotor-stator, 2-DOF and 4-DOF axial-torsional, BHA whirl,
wireline) one short window is run twice:

* ``counts`` (plain run with a per-step observer): steps, derivative
  evaluations per step, witness-function evaluations per step (split into
  steps that ended at an isolated event and the others), per-step and
  event unrestricted updates, and what limited the steps: the fraction of
  steps that ran at the maximum step (``max_step_size`` or a system's step
  hint) against those cut by error control.
* ``profile`` (the same run under cProfile): wall time inside Drake's C++
  (``AdvanceTo``'s own time, which cProfile books to ``simulate``) against the Python callbacks, by kind
  (derivatives, output ports, witnesses, unrestricted updates, monitor).
  cProfile slows Python down, so the split is an upper bound on the Python share.

Counting works by wrapping the witness and update methods of the system
classes before the diagram is built (the bound methods Drake holds are the
wrapped ones); nothing in the systems changes.

Run: ``python bench/run.py --only profile`` (``BENCH_PROFILE_SCALE`` scales the windows).
"""

from __future__ import annotations

import collections
import cProfile
import functools
import math
import os
import pstats
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SCALE = float(os.environ.get("BENCH_PROFILE_SCALE", 1.0))

# (module, class, method names) counted as witness functions / unrestricted updates
_WITNESSES = [
    ("downhole_dynamics.systems.borehole_contact", "BoreholeContact",
     ("_impact_witness", "_separation_witness", "_slip_witness", "_rolling_margin_witness")),
    ("downhole_dynamics.systems._bit_base", "BitSystem", ("_leaves_bottom_witness", "_lands_witness")),
    ("downhole_dynamics.systems.torsional_stick", "TorsionalStick",
     ("_forward_slip_witness", "_backward_slip_witness", "_forward_margin", "_backward_margin")),
    ("downhole_dynamics.systems.wireline_tool_string", "WirelineToolString",
     ("_stops_value", "_reverses_value", "_slips_value", "_breaks_down_value", "_breaks_up_value")),
    ("downhole_dynamics.systems.fused_axial_torsional", "FusedAxialTorsional", ("penetration",)),
]
_PER_STEP_UPDATES = [
    ("downhole_dynamics.systems.pdc_bit", "PdcBit", ("_record_step",)),
    ("downhole_dynamics.systems.torsional_stick", "TorsionalStick", ("_check_mode",)),
    ("downhole_dynamics.systems.fused_axial_torsional", "FusedAxialTorsional", ("_record_step",)),
]
_EVENT_UPDATES = [
    ("downhole_dynamics.systems.borehole_contact", "BoreholeContact",
     ("_on_impact", "_on_separation", "_on_slip_stops", "_on_rolling_breaks")),
    ("downhole_dynamics.systems._bit_base", "BitSystem", ("_on_leaves_bottom", "_on_lands")),
    ("downhole_dynamics.systems.torsional_stick", "TorsionalStick", ("_on_slip_stops", "_on_breaks_forward", "_on_breaks_backward")),
    ("downhole_dynamics.systems.wireline_tool_string", "WirelineToolString", ("_switch_modes",)),
    ("downhole_dynamics.systems.fused_axial_torsional", "FusedAxialTorsional", ("_on_leaves_bottom", "_on_lands")),
]


class _Counters:
    def __init__(self):
        self.counts = collections.Counter()

    def wrap(self, table, kind):
        import importlib
        undo = []
        for module_name, class_name, methods in table:
            cls = getattr(importlib.import_module(module_name), class_name)
            for name in methods:
                original = cls.__dict__.get(name)
                if original is None:
                    continue
                counts = self.counts

                @functools.wraps(original)
                def counted(*args, _original=original, **kwargs):
                    counts[kind] += 1
                    return _original(*args, **kwargs)
                setattr(cls, name, counted)
                undo.append((cls, name, original))
        return undo


class _StepObserver:
    """Per accepted step: evaluations and witness calls since the last step, the step
    size and whether error control cut it (the Python bindings do not expose the
    error estimate itself, so which state limits is found by the sensitivity runs)."""

    def __init__(self, counters, state_names, accuracy):
        self.counters = counters
        self.state_names = state_names
        self.accuracy = accuracy
        self.last_t = None
        self.last_evals = 0
        self.last_witness = 0
        self.last_shrinks = 0
        self.rows = []           # (dt, evals, witness calls, shrunk by error control, max-step bound)
        self.modes_before = None

    def __call__(self, root, integrator):
        t = root.get_time()
        evals = integrator.get_num_derivative_evaluations()
        witness = self.counters.counts["witness"]
        shrinks = integrator.get_num_step_shrinkages_from_error_control()
        if self.last_t is not None:
            dt = t - self.last_t
            bound = integrator.get_maximum_step_size()
            shrunk = shrinks > self.last_shrinks
            self.rows.append((dt, evals - self.last_evals, witness - self.last_witness, shrunk, bound))
        self.last_t, self.last_evals, self.last_witness, self.last_shrinks = t, evals, witness, shrinks


def _state_names(diagram) -> list[str]:
    from downhole_dynamics.diagrams.simulate import leaf_systems
    names = []
    for system in leaf_systems(diagram):
        n = system.num_continuous_states()
        if not n:
            continue
        fields = (getattr(system, "output_fields", None) or {}).get("state")
        if fields is not None and len(fields) == n:
            names += [f"{system.get_name()}.{f}" for f in fields]
        else:
            names += [f"{system.get_name()}.x{i}" for i in range(n)]
    return names


def _categorize(stats: pstats.Stats) -> dict:
    drake = 0.0
    kinds = collections.defaultdict(lambda: [0, 0.0])
    for (filename, _line, func), (cc, nc, tt, ct, _callers) in stats.stats.items():
        # pybind11 methods are not profiled as C calls: Simulator.AdvanceTo's own C++ time
        # (integrator, event isolation, caching) shows as simulate()'s own time
        if func == "simulate" and filename.endswith("simulate.py"):
            drake += tt
        if "/work/" not in filename and "downhole" not in filename:
            continue
        if func == "DoCalcTimeDerivatives":
            kind = "derivatives"
        elif "witness" in func or func in ("_forward_margin", "_backward_margin") or (
                func == "penetration" and "fused_axial_torsional" in filename) or (
                func.endswith("_value") and "wireline_tool_string" in filename):
            kind = "witnesses"
        elif func.startswith("_on_") or func in ("_record_step", "_check_mode", "_switch_modes"):
            kind = "unrestricted_updates"
        elif func.startswith("_calc_") or (func == "<lambda>" and "_bit_base" in filename):
            kind = "output_ports"
        elif func == "evaluate" and "pdc_bit" in filename:
            kind = "output_ports(bit cache)"
        elif func == "__call__" and filename.endswith("simulate.py"):
            kind = "monitor"
        elif func in ("max_step_hint", "step_report"):   # step_report: the hint with the modes and guards
            kind = "step_hints"
        else:
            continue
        kinds[kind][0] += nc
        kinds[kind][1] += ct
    return drake, {k: {"calls": v[0], "cumulative_s": v[1]} for k, v in kinds.items()}


def profile_case(run_case, accuracy: float) -> dict:
    """``run_case(step_observer=..., on_built=...)`` runs the diagram once and returns
    SimulationResults; ``on_built(diagram)`` is called with the diagram before the run."""
    counters = _Counters()
    undo = (counters.wrap(_WITNESSES, "witness") + counters.wrap(_PER_STEP_UPDATES, "per_step_update")
            + counters.wrap(_EVENT_UPDATES, "event_update"))
    try:
        holder = {}

        def on_built(diagram):
            holder["observer"] = _StepObserver(counters, _state_names(diagram), accuracy)
            return holder["observer"]
        start = time.perf_counter()
        res = run_case(on_built)
        wall = time.perf_counter() - start
    finally:
        for cls, name, original in undo:
            setattr(cls, name, original)
    observer = holder["observer"]
    rows = np.array(observer.rows, dtype=float) if observer.rows else np.zeros((0, 5))
    stats = res.stats
    steps = max(int(stats["steps"]), 1)
    events = int(stats["events"])
    dt, evals, witness, shrunk, bound = rows.T if rows.size else (np.zeros(0),) * 5
    at_bound = dt >= 0.7 * bound if dt.size else np.zeros(0, bool)
    # a step that ended at an isolated event is followed by a mode switch: approximate those as
    # the steps whose witness calls exceed twice the median (isolation bisects)
    median_witness = float(np.median(witness)) if witness.size else 0.0
    isolating = witness > 2 * median_witness + 2 if witness.size else np.zeros(0, bool)
    out = {
        "sim_s": float(stats["t_end"]),
        "wall_s_counting": wall,
        "steps": int(stats["steps"]),
        "derivative_evaluations": int(stats["derivative_evaluations"]),
        "evaluations_per_step": stats["derivative_evaluations"] / steps,
        "events": events,
        "mean_step_s": float(stats["t_end"]) / steps,
        "median_step_s": float(np.median(dt)) if dt.size else math.nan,
        "smallest_step_s": stats["smallest_step_s"],
        "steps_at_max_step_or_hint": float(np.mean(at_bound)) if dt.size else math.nan,
        "steps_cut_by_error_control": float(np.mean(shrunk)) if dt.size else math.nan,
        "witness_evaluations": int(counters.counts["witness"]),
        "witness_evaluations_per_step": counters.counts["witness"] / steps,
        "witness_evaluations_per_ordinary_step": float(np.mean(witness[~isolating])) if witness.size else 0.0,
        "isolating_steps": int(np.sum(isolating)),
        "witness_evaluations_per_isolation": float(np.mean(witness[isolating])) if np.any(isolating) else 0.0,
        "evaluations_per_isolation": float(np.mean(evals[isolating])) if np.any(isolating) else 0.0,
        "per_step_updates_per_step": counters.counts["per_step_update"] / steps,
        "event_updates": int(counters.counts["event_update"]),
    }
    profiler = cProfile.Profile()
    start = time.perf_counter()
    profiler.enable()
    run_case(lambda diagram: None)
    profiler.disable()
    profiled_wall = time.perf_counter() - start
    drake, kinds = _categorize(pstats.Stats(profiler))
    out["profiled_wall_s"] = profiled_wall
    out["drake_cpp_s"] = drake
    out["python_share"] = 1.0 - drake / profiled_wall
    out["python_by_kind"] = kinds
    return out


# ------------------------------------------------------------------------------ cases
def case_rotor_stator(t_final):
    from downhole_dynamics.diagrams.rotor_stator import DEFAULT_ACCURACY, load_scenario
    import dataclasses
    scenario = load_scenario()
    scenario = dataclasses.replace(scenario, t_final=t_final)

    def run_case(on_built):
        from downhole_dynamics.diagrams import rotor_stator as module
        built = module.build_rotor_stator(scenario)
        observer = on_built(built.diagram)
        from downhole_dynamics.diagrams.simulate import simulate
        return simulate(built.diagram, scenario.t_final, set_initial_conditions=built.set_initial_conditions,
                        log=built.log_ports(energy=False), integrator=module.DEFAULT_INTEGRATOR,
                        accuracy=DEFAULT_ACCURACY, event_accuracy=module.DEFAULT_EVENT_ACCURACY,
                        max_step_size=module.DEFAULT_MAX_STEP, progress=False, step_observer=observer)
    return run_case, DEFAULT_ACCURACY


def case_axial_torsional(t_final):
    from bench_stick_slip import scenario as stick_slip_scenario
    from downhole_dynamics.diagrams.axial_torsional import build_axial_torsional, hint_floor, max_step_for
    from downhole_dynamics.diagrams.simulate import simulate
    s = stick_slip_scenario("tanh")

    def run_case(on_built):
        model = build_axial_torsional(s)
        observer = on_built(model.diagram)
        return simulate(model.diagram, t_final, set_initial_conditions=model.initial_conditions(),
                        log=model.log_ports(), log_period=2.5e-3, accuracy=s.accuracy,
                        max_step_size=max_step_for(s), progress=False, step_observer=observer,
                        min_hinted_step=hint_floor(s.accuracy))
    return run_case, s.accuracy


def case_axial_torsional_fused(t_final, accuracy=None):
    """The same run on the fused system (build_axial_torsional(fused=True)); ``accuracy``
    overrides the scenario's."""
    from bench_stick_slip import scenario as stick_slip_scenario
    from downhole_dynamics.diagrams.axial_torsional import build_axial_torsional, hint_floor, max_step_for
    from downhole_dynamics.diagrams.simulate import simulate
    s = stick_slip_scenario("tanh")
    s = s if accuracy is None else s.with_changes(accuracy=accuracy)

    def run_case(on_built):
        model = build_axial_torsional(s, fused=True)
        observer = on_built(model.diagram)
        res = simulate(model.diagram, t_final, set_initial_conditions=model.initial_conditions(),
                       log={"logged": model.log_all_port()}, log_period=2.5e-3, accuracy=s.accuracy,
                       max_step_size=max_step_for(s), progress=False, step_observer=observer,
                       min_hinted_step=hint_floor(s.accuracy))
        return model.split_logged(res)
    return run_case, s.accuracy


def case_single_rotor(t_final):
    from downhole_dynamics.diagrams.single_rotor import build_single_rotor, load_single_rotor
    from downhole_dynamics.diagrams.simulate import simulate
    s = load_single_rotor()

    def run_case(on_built):
        model = build_single_rotor(s)
        observer = on_built(model.diagram)
        step = s.max_step
        if s.bit_kind == "pdc":
            step = min(step, s.bit.pitch / (4.0 * abs(s.speed)))
        return simulate(model.diagram, t_final, set_initial_conditions=model.initial_conditions(),
                        log=model.log_ports(), log_period=2.5e-3, accuracy=s.accuracy,
                        max_step_size=step, progress=False, step_observer=observer)
    return run_case, s.accuracy


def case_bha_whirl(t_final):
    from downhole_dynamics.diagrams.bha_whirl import BHAWhirlScenario, run_bha_whirl
    scenario = BHAWhirlScenario(t_final=t_final)

    def run_case(on_built):
        from downhole_dynamics.diagrams import bha_whirl as module
        original = module.simulate

        def simulate_observed(diagram, *args, **kwargs):
            return original(diagram, *args, step_observer=on_built(diagram), **kwargs)
        module.simulate = simulate_observed
        try:
            return run_bha_whirl(scenario, progress=False)
        finally:
            module.simulate = original
    return run_case, 1e-7


def case_wireline(t_final):
    from downhole_dynamics.diagrams import wireline as module
    scenario = module.load_scenario("thesis_wireline").with_changes(t_final=t_final)

    def run_case(on_built):
        original = module.simulate

        def simulate_observed(diagram, *args, **kwargs):
            return original(diagram, *args, step_observer=on_built(diagram), **kwargs)
        module.simulate = simulate_observed
        try:
            return module.run_wireline(scenario, progress=False).sim
        finally:
            module.simulate = original
    return run_case, scenario.run.accuracy


CASES = {
    "rotor_stator_mu0.15": (case_rotor_stator, 3.0),
    "axial_torsional_2dof_pdc": (case_axial_torsional, 5.0),
    "axial_torsional_2dof_pdc_fused": (case_axial_torsional_fused, 5.0),
    "axial_torsional_2dof_pdc_fused_1e-3": (lambda t: case_axial_torsional_fused(t, 1e-3), 5.0),
    "single_rotor_4dof": (case_single_rotor, 2.0),
    "bha_whirl": (case_bha_whirl, 0.6),
    "wireline": (case_wireline, 10.0),
}


def run(only=None) -> dict:
    out = {}
    for name, (make, t_final) in CASES.items():
        if only and name not in only:
            continue
        run_case, accuracy = make(t_final * SCALE)
        out[name] = profile_case(run_case, accuracy)
    return out


if __name__ == "__main__":
    import json
    print(json.dumps(run(sys.argv[1:] or None), indent=2, default=float))
