"""Drillstring whirl, bounce and stick-slip (thesis Figs. 46, 50, 51) from the command line.

::

    python analysis/drillstring.py --scenario thesis_table6 [--model fem|lumped] [--reduced N]
        [--refine R] [--t-final T] [--start steady|thesis] [--code-kf] [--smoothed-gauge] [--contact-nodes 1,6,7]
        [--eccentricity-node N] [--no-meshcat] [--no-plots] [--checkpoint-every S]
        --out DIR [--resume | --overwrite]

writes to DIR:

* ``timeseries.csv``: t, then per component (each borehole contact: stabilizers, collar
  nodes, bit gauge) y, z, r, phi_dot, whirl_speed, v_rel, normal_force, mode; then the bit's
  depth, rop, wob, tob (SI, unit suffixes in the header);
* ``events.csv``: t, contact, from_mode, to_mode;
* ``summary.json``: per component the time fractions free / sliding / rolling, the mean
  whirl-to-spin ratio, the max normal force and a regime name; for the bit the mean ROP, the
  bounce fraction, SSI and MSE; integrator statistics;
* the panels of Fig. 46 (a-k, lumped), Fig. 50 (a-l, Table 5) or Fig. 51 (a-o, Table 6 and
  other FEM scenarios) as ``fig<NN>_<panel>_<name>.png``;
* ``drillstring.html``: a Meshcat recording of the string whirling in the hole (lateral
  motion magnified, the factor is in the page's object names and summary.json).

Resumable: every ``--checkpoint-every`` simulated seconds (default 1 s FEM, 10 s lumped) and
on Ctrl-C / SIGTERM the run's whole state is written atomically to ``DIR/checkpoint.pkl``
and the log since the checkpoint before appended as one more segment file in
``DIR/checkpoint_log/`` (a checkpoint costs its new rows, not the whole log), with
``summary.json`` saying ``"status": "partial"`` (on a signal the outputs so far are
written too, marked partial, exit 130 / 143). ``--resume`` continues from it to the same
end; a resume whose scenario or options differ from the saved ones (``run.json``) is refused.
A resumed run gives the same events and state as the straight run with the same
checkpoints (see ``simulate``'s ``checkpoint_every``). When the run completes the checkpoint
and its log segments are deleted. The checkpoint is a pickle: resume only folders you wrote.

``--model`` picks the default scenario (lumped: thesis_table3, fem: thesis_table6) or checks
the one given. Bad input is one line on stderr and exit code 2.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import shutil
import sys
from pathlib import Path

import numpy as np

from downhole_dynamics.analysis import whirl
from downhole_dynamics.analysis._cli import ArgumentParser, CliError, add_output_arguments, parse_int_list, prepare_output_dir, run
from downhole_dynamics.analysis.drilling_metrics import mechanical_specific_energy, mode_fraction, stick_slip_severity, time_mean
from downhole_dynamics.diagrams.drillstring import (LUMPED_CONTACTS, build_drillstring, load_drillstring_scenario,
                                  run_drillstring)
from downhole_dynamics.bha import Imbalance
from downhole_dynamics.results import Results, write_json
from downhole_dynamics.validation import ParameterError, check_integer, check_positive

__all__ = ["main", "DrillstringResults", "simulate_drillstring", "COMPONENT_FIELDS"]

COMPONENT_FIELDS = (("y", "m"), ("z", "m"), ("r", "m"), ("phi_dot", "rad_s"), ("whirl_speed", "rad_s"),
                    ("v_rel", "m_s"), ("normal_force", "N"))
DEFAULT_SCENARIO = {"lumped": "thesis_table3", "fem": "thesis_table6"}
LUMPED_LUMP = dict(zip(LUMPED_CONTACTS, ("pipe", "bha", "bit")))
# simulated seconds between checkpoints (FEM Table 6: ~250 CPU s per simulated second)
CHECKPOINT_EVERY = {"fem": 1.0, "lumped": 10.0}
CHECKPOINT_FILE = "checkpoint.pkl"          # the state (time, every state, the runner's memory)
CHECKPOINT_LOG_DIR = "checkpoint_log"      # the log so far: one segment per checkpoint
RUN_FILE = "run.json"


def simulate_drillstring(scenario, *, t_final=None, reduction=None, progress=None, log_period=1e-3,
                         **simulate_options):
    """Build and run ``scenario``; returns :class:`DrillstringResults`. ``simulate_options``
    go to :func:`simulate` (e.g. ``checkpoint_every``, ``on_checkpoint``, ``resume_from``)."""
    built = build_drillstring(scenario, **({} if scenario.model == "lumped" else {"reduction": reduction}))
    res = run_drillstring(scenario, t_final=t_final, built=built, progress=progress, log_period=log_period,
                          raise_on_failure=False, **simulate_options)
    return DrillstringResults(res, scenario, built)


def _write_atomically(path: Path, data: bytes) -> None:
    """Write to a temporary file beside ``path``, sync, then rename over it: a reader (or a
    resume after a crash) sees the old file or the new one, never half of one."""
    temporary = path.with_name(path.name + ".tmp")
    with open(temporary, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temporary, path)
    # the rename itself on disk before whatever is written next (a log segment before its checkpoint)
    folder = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(folder)
    finally:
        os.close(folder)


def _segment_path(out: Path, index: int) -> Path:
    return out / CHECKPOINT_LOG_DIR / f"segment_{index:05d}.pkl"


def write_checkpoint(out: Path, checkpoint, segment: int) -> None:
    """Save ``checkpoint`` (a SimulationCheckpoint: the state and the log since the checkpoint
    before) in ``out``: its log as segment number ``segment`` of ``CHECKPOINT_LOG_DIR`` (rows
    stacked per port), then the state as ``CHECKPOINT_FILE``, which says how many segments and
    samples are valid. Both are written atomically, in this order: a crash between the two
    leaves a segment the saved checkpoint does not count, which a resume ignores (and the
    resumed run writes again). So a checkpoint costs its new rows, not the whole log."""
    (out / CHECKPOINT_LOG_DIR).mkdir(exist_ok=True)
    log = {"first_sample": checkpoint.first_sample, "first_event": checkpoint.first_event,
           "times": np.asarray(checkpoint.times, dtype=float),
           "samples": {name: np.vstack(rows) if rows else None for name, rows in checkpoint.samples.items()},
           "mode_samples": checkpoint.mode_samples, "events": checkpoint.events}
    _write_atomically(_segment_path(out, segment), pickle.dumps(log, protocol=pickle.HIGHEST_PROTOCOL))
    state = {"t": checkpoint.t, "t_final": checkpoint.t_final, "context": checkpoint.context,
             "runner": checkpoint.runner, "log_segments": segment + 1,
             "log_samples": checkpoint.first_sample + len(checkpoint.times),
             "log_events": checkpoint.first_event + len(checkpoint.events)}
    _write_atomically(out / CHECKPOINT_FILE, pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL))


def read_checkpoint(out: Path):
    """``(checkpoint, segments)``: the SimulationCheckpoint saved in ``out`` with its whole log
    (the segments it counts, joined) and how many segments that is. Segments past those (a run
    stopped between writing a segment and its checkpoint) are deleted."""
    from downhole_dynamics.diagrams.simulate import SimulationCheckpoint
    state = pickle.loads((out / CHECKPOINT_FILE).read_bytes())
    if "log_segments" not in state:
        # a checkpoint of an earlier version, the whole log inside: its log becomes segment 0
        state["samples"] = {name: [] if rows is None else list(rows) for name, rows in state["samples"].items()}
        checkpoint = SimulationCheckpoint(**state)
        write_checkpoint(out, checkpoint, 0)
        return checkpoint, 1
    count = state["log_segments"]
    pieces = []
    for index in range(count):
        try:
            log = pickle.loads(_segment_path(out, index).read_bytes())
        except (OSError, pickle.UnpicklingError, EOFError) as error:
            raise CliError(f"{out / CHECKPOINT_FILE}: its log segment {index} cannot be read ({error}); "
                           f"start again with --overwrite") from None
        pieces.append(SimulationCheckpoint(
            t=state["t"], t_final=state["t_final"], context=state["context"], runner=state["runner"],
            times=log["times"].tolist(),
            samples={name: [] if rows is None else list(rows) for name, rows in log["samples"].items()},
            mode_samples=log["mode_samples"], events=log["events"],
            first_sample=log["first_sample"], first_event=log["first_event"]))
    try:
        checkpoint = SimulationCheckpoint.join(pieces)
    except ParameterError as error:
        raise CliError(f"{out / CHECKPOINT_FILE}: its log segments do not follow each other ({error}); "
                       f"start again with --overwrite") from None
    if (len(checkpoint.times), len(checkpoint.events)) != (state["log_samples"], state["log_events"]):
        raise CliError(f"{out / CHECKPOINT_FILE}: its log segments hold {len(checkpoint.times)} samples and "
                       f"{len(checkpoint.events)} events, the checkpoint {state['log_samples']} and "
                       f"{state['log_events']}; start again with --overwrite")
    for path in (out / CHECKPOINT_LOG_DIR).glob("segment_*.pkl*"):      # (with .tmp: a write cut short)
        if path.name.endswith(".tmp") or int(path.name.split("_")[1].split(".")[0]) >= count:
            path.unlink()
    return checkpoint, count


def delete_checkpoint(out: Path) -> None:
    """The checkpoint, then its log segments (a crash between the two leaves segments that no
    checkpoint counts: the next run deletes them)."""
    (out / CHECKPOINT_FILE).unlink(missing_ok=True)
    shutil.rmtree(out / CHECKPOINT_LOG_DIR, ignore_errors=True)


def _saved_status(out: Path) -> str | None:
    try:
        return json.loads((out / "summary.json").read_text()).get("status")
    except (OSError, ValueError, AttributeError):
        return None


def run_settings(scenario, args, checkpoint_every: float) -> dict:
    """What a resume must share with the saved run: the scenario (its every value, by digest)
    and the options that change the simulation (not the output-only ones)."""
    return {"scenario": scenario.name, "model": scenario.model, "t_final_s": scenario.t_final,
            "scenario_digest": hashlib.sha256(repr(scenario).encode()).hexdigest()[:16],
            "reduced": args.reduced, "checkpoint_every_s": checkpoint_every}


class DrillstringResults(Results):
    """A drillstring run with its thesis panels (tables, summary, figures)."""

    csv_digits = 10        # timeseries.csv: every component at every sample; 10 digits keep it compact

    def __init__(self, res, scenario, built):
        self.res, self.scenario, self.built = res, scenario, built
        if scenario.model == "lumped":
            self.components = list(LUMPED_CONTACTS)
            self.geometry = {name: (c.contact_radius, c.clearance) for name, c in zip(LUMPED_CONTACTS, scenario.contacts)}
        else:
            self.components = [c.get_name() for c in built.contacts.values()]
            self.geometry = {c.get_name(): (c.params.contact_radius, c.params.clearance)
                             for c in built.contacts.values()}
            self.node_of = {c.get_name(): node for node, c in built.contacts.items()}

    # ------------------------------------------------------------------ signals
    def lateral(self, component: str):
        """(y, z) of the component's node (m)."""
        res = self.res
        if self.scenario.model == "lumped":
            lump = LUMPED_LUMP[component]
            return res[f"{lump}_lump.y"], res[f"{lump}_lump.z"]
        base = 8 * (self.built.full_model.node_of(self.node_of[component]) - 1)
        return res["nodes"][:, base], res["nodes"][:, base + 1]

    def bit_axial(self):
        """(x, xdot) of the bit (m, m/s, down-hole positive)."""
        res = self.res
        if self.scenario.model == "lumped":
            return res["bit_lump.x"], res["bit_lump.xdot"]
        base = 8 * (self.built.full_model.node_of(self.scenario.bha.bit_node) - 1)
        return res["nodes"][:, base + 6], res["nodes"][:, base + 7]

    def bit_speed(self):
        if self.scenario.model == "lumped":
            return self.res["bit_lump.phidot"]
        base = 8 * (self.built.full_model.node_of(self.scenario.bha.bit_node) - 1)
        return self.res["nodes"][:, base + 5]

    def has_bit(self) -> bool:
        return "bit.wob" in self.res

    # ------------------------------------------------------------------ Results API
    def tables(self):
        res = self.res
        columns = {"t_s": res.t}
        for c in self.components:
            y, z = self.lateral(c)
            values = {"y": y, "z": z, "r": res[f"{c}.r"], "phi_dot": res[f"{c}.phidot"],
                      "whirl_speed": res[f"{c}.whirl_speed"], "v_rel": res[f"{c}.v_rel"],
                      "normal_force": res[f"{c}.normal_force"]}
            for field, unit in COMPONENT_FIELDS:
                columns[f"{c}.{field}_{unit}"] = values[field]
            columns[f"{c}.mode"] = res.mode_of(c)
        if self.has_bit():
            x, _ = self.bit_axial()
            columns.update({"bit.depth_m": x, "bit.rop_m_s": res["bit.rop"], "bit.wob_N": res["bit.wob"],
                            "bit.tob_N_m": res["bit.tob"], "bit.mode": res.mode_of("bit")})
        events = {"t": [e.t for e in res.events], "contact": [e.contact for e in res.events],
                  "from_mode": [e.from_mode for e in res.events], "to_mode": [e.to_mode for e in res.events]}
        return {"timeseries": columns, "events": events}

    def summary(self):
        res = self.res
        t = res.t
        # an interrupted run is partial (resumable from its checkpoint), never complete
        status = "partial" if res.status == "interrupted" else res.status
        out = {"scenario": self.scenario.name, "model": self.scenario.model, "status": status,
               "message": res.message, "t_end_s": float(t[-1]) if t.size else 0.0,
               "t_final_s": float(self.scenario.t_final),
               "steps": int(res.stats["steps"]), "derivative_evaluations": int(res.stats["derivative_evaluations"]),
               "events": len(res.events), "wall_time_s": float(res.stats["wall_time_s"]),
               "fallbacks": list(res.fallbacks), "components": {}}
        last = min(2.0, 0.5 * float(t[-1])) if t.size > 1 else 0.0
        for c in self.components:
            kinds = whirl.time_fractions(res, c)
            stats = whirl.whirl_statistics(res, c)
            out["components"][c] = {
                "contact_radius_m": self.geometry[c][0], "clearance_m": self.geometry[c][1],
                "time_fraction": {"free": kinds["no_contact"],
                                  "sliding": kinds["forward_sliding"] + kinds["backward_sliding"],
                                  "rolling": kinds["rolling"],
                                  "backward_sliding": kinds["backward_sliding"]},
                "mean_whirl_to_spin_ratio": stats["ratio"],
                "min_whirl_speed_rad_s": stats["min"], "max_whirl_speed_rad_s": stats["max"],
                "max_normal_force_N": float(np.max(res[f"{c}.normal_force"])),
                "impacts": sum(1 for e in res.events_for(c) if e.from_mode == "free"),
                "rolling_intervals": sum(1 for i in whirl.intervals(res, c) if i.kind == "rolling"),
                "regime_last": whirl.classify_regime(res, c, last=last) if last > 0 else "unknown",
                "first_contact_s": whirl.first_time(res, c, "contact"),
                "first_rolling_s": whirl.first_time(res, c, "rolling"),
            }
        if self.has_bit() and t.size > 1:
            radius = self.scenario.bit.radius
            speed = self.bit_speed()
            rop = time_mean(t, res["bit.rop"])
            wob = time_mean(t, res["bit.wob"])
            power = time_mean(t, res["bit.tob"] * speed)
            out["bit"] = {"mean_rop_m_s": rop, "mean_rop_m_h": 3600 * rop, "mean_wob_N": wob,
                          "mean_tob_N_m": time_mean(t, res["bit.tob"]),
                          "bounce_fraction": mode_fraction(res, "bit", "off_bottom"),
                          "dwelling_fraction": mode_fraction(res, "bit", "dwelling"),
                          "ssi": stick_slip_severity(t, speed),
                          "mse_Pa": mechanical_specific_energy(wob, power, rop, radius),
                          "bounces": sum(1 for e in res.events_for("bit") if e.to_mode == "off_bottom"),
                          "first_bounce_s": next((e.t for e in res.events_for("bit") if e.to_mode == "off_bottom"),
                                                 None)}
            if "bit_spin" in res.modes:
                out["bit"]["stick_fraction"] = mode_fraction(res, "bit_spin", "stuck")
        return out

    def figures(self):
        from downhole_dynamics.analysis import _drillstring_panels as panels
        return panels.figures(self)


# ---------------------------------------------------------------------------- CLI
def _prepare(args):
    model = args.model
    name = args.scenario or DEFAULT_SCENARIO[model or "fem"]
    scenario = load_drillstring_scenario(name)
    if model is not None and scenario.model != model:
        raise CliError(f"--model {model}: scenario {name!r} is a {scenario.model} model")
    changes = {}
    if args.t_final is not None:
        changes["t_final"] = check_positive("--t-final", args.t_final, "s")
    if scenario.model == "lumped":
        for flag in ("reduced", "refine", "contact_nodes", "eccentricity_node", "start"):
            if getattr(args, flag) is not None:
                raise CliError(f"--{flag.replace('_', '-')}: only for the FEM model")
        if args.code_kf:
            raise CliError("--code-kf: only for the FEM model (the lumped code's K_f is already in Table 3's file)")
        if getattr(args, "smoothed_gauge", False):
            raise CliError("--smoothed-gauge: only for the FEM model")
        return scenario.with_changes(**changes), None
    if args.code_kf:
        scenario = scenario.with_code_wall_stiffness()
    if getattr(args, "smoothed_gauge", False):      # (a Namespace built without it: off)
        changes["gauge_axial_stick"] = False
    if args.refine is not None:
        changes["refine"] = check_integer("--refine", args.refine, low=1, high=50)
    if args.start is not None:
        changes["start"] = args.start
    if args.contact_nodes is not None:
        changes["contact_nodes"] = tuple(parse_int_list(args.contact_nodes, "--contact-nodes"))
    if args.eccentricity_node is not None:
        node = args.eccentricity_node
        (old,) = scenario.bha.imbalances or (Imbalance(node=1, unbalance=0.0),)
        if not 1 <= node <= scenario.bha.n_nodes:
            raise ParameterError(f"--eccentricity-node = {node}: valid range is 1..{scenario.bha.n_nodes} "
                                 f"(the BHA mesh has {scenario.bha.n_nodes} nodes)")
        changes["bha"] = scenario.bha.with_changes(imbalances=(Imbalance(node=node, unbalance=old.unbalance),))
    scenario = scenario.with_changes(**changes)
    reduction = None
    if args.reduced is not None:
        modes = check_integer("--reduced", args.reduced, low=0, high=500)
        from downhole_dynamics.analysis.modal import craig_bampton
        boundary = sorted(set(scenario.contact_nodes) | {i.node for i in scenario.bha.imbalances}
                          | {1, scenario.bha.bit_node})
        reduction = lambda full: craig_bampton(full, boundary, modes)   # noqa: E731
    return scenario, reduction


def main(argv=None):
    parser = ArgumentParser(prog="drillstring", description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", help="thesis_table3 | thesis_table5 | thesis_table6 | path to a .toml")
    parser.add_argument("--model", choices=("fem", "lumped"))
    parser.add_argument("--reduced", type=int, help="Craig-Bampton reduction with N interior modes (FEM)")
    parser.add_argument("--refine", type=int, help="split each description element into R (FEM)")
    parser.add_argument("--t-final", type=float, help="simulated time, s (default: the scenario's)")
    parser.add_argument("--start", choices=("steady", "thesis"), help="FEM initial state")
    parser.add_argument("--code-kf", action="store_true", help="FEM_Drillstring.m's K_f = 2e9 N/m (tables: 2e8)")
    parser.add_argument("--smoothed-gauge", action="store_true",
                        help="the former default: the bit gauge rolls 1-D where the bit can dwell, its axial "
                             "friction smoothed below 1e-4 m/s (FEM; [contacts] bit_gauge_axial_stick = false)")
    parser.add_argument("--contact-nodes", help="comma-separated node numbers with a borehole contact (FEM)")
    parser.add_argument("--eccentricity-node", type=int, help="node of the imbalance (FEM)")
    parser.add_argument("--no-meshcat", action="store_true", help="skip the 3-D Meshcat HTML")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG panels")
    parser.add_argument("--checkpoint-every", type=float,
                        help="simulated seconds between checkpoints (default 1 FEM, 10 lumped)")
    add_output_arguments(parser, resume=True)
    args = parser.parse_args(argv)
    scenario, reduction = _prepare(args)
    every = (CHECKPOINT_EVERY[scenario.model] if args.checkpoint_every is None
             else check_positive("--checkpoint-every", args.checkpoint_every, "s"))
    out = prepare_output_dir(args.out, resume=args.resume, overwrite=args.overwrite)
    from downhole_dynamics.analysis.sweep import EXIT_CODES, _check_settings, _StopFlag
    _check_settings(out, run_settings(scenario, args, every), args.resume, file=RUN_FILE,
                    what="the saved run was")
    checkpoint_path = out / CHECKPOINT_FILE
    resume_from, segments = None, 0
    if args.resume and checkpoint_path.exists():
        resume_from, segments = read_checkpoint(out)
        print(f"{scenario.name}: resuming at t = {resume_from.t:.6g} s of {scenario.t_final:g} s", file=sys.stderr)
    elif args.resume and _saved_status(out) == "completed":
        print(f"{scenario.name}: already completed in {out}")
        return 0
    elif args.resume:
        print(f"{scenario.name}: no checkpoint in {out}, starting at t = 0", file=sys.stderr)
    if resume_from is None:
        delete_checkpoint(out)          # log segments of a run whose checkpoint was deleted
    import matplotlib
    matplotlib.use("Agg")

    def save_checkpoint(checkpoint):
        nonlocal segments
        write_checkpoint(out, checkpoint, segments)
        segments += 1
        # a run killed outright (no signal handler) still says partial
        write_json(out / "summary.json.tmp", {"scenario": scenario.name, "model": scenario.model, "status": "partial",
                                              "t_end_s": checkpoint.t, "t_final_s": scenario.t_final,
                                              "message": f"checkpoint at t = {checkpoint.t:.6g} s; continue with --resume"})
        os.replace(out / "summary.json.tmp", out / "summary.json")

    # SIGINT / SIGTERM set a flag (the sweep runner's): the run stops at the next step end, with a checkpoint
    stop = _StopFlag()
    with stop:
        results = simulate_drillstring(scenario, reduction=reduction, progress=True, checkpoint_every=every,
                                       on_checkpoint=save_checkpoint, resume_from=resume_from,
                                       stop_requested=lambda: stop.signum is not None)
    results.save(out, figures=not args.no_plots)
    if not args.no_meshcat:
        from downhole_dynamics.analysis._drillstring_panels import meshcat_html
        meshcat_html(results, out / "drillstring.html")
    summary = results.summary()
    print(f"{scenario.name}: {summary['status']} at t = {summary['t_end_s']:.6g} s, {summary['steps']} steps, "
          f"{summary['derivative_evaluations']} evaluations, {summary['events']} events, "
          f"{summary['wall_time_s']:.1f} s wall -> {out}")
    if results.res.status == "completed":
        delete_checkpoint(out)
        return 0
    print(f"{results.res.status}: {results.res.message}" + (" (continue with --resume)" if summary["status"] == "partial" else ""),
          file=sys.stderr)
    return EXIT_CODES.get(stop.signum, 1) if stop.signum else 1


if __name__ == "__main__":
    sys.exit(run(main))
