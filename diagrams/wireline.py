"""Wireline conveyance: scenario files, the diagram, one run, and its results.

::

    scenario = load_scenario("thesis_wireline.toml", overrides={"centralizer": {"standoff_in": 0.75}})
    result = run_wireline(scenario)            # WirelineResult
    result.save(out_dir)                       # tension.csv (t_s, depth_ft, tension_lbf, speed_in_s, SI), summary.json, PNG
    result.depth_reached_ft, result.mean_tension_lbf, result.stuck_seconds

This module is the public entry; the parts live beside it, one job each:

* :mod:`~downhole_dynamics.diagrams.wireline_scenario`: ``WirelineScenario``, the TOML reader
  (``[wellbore] [tool_string] [centralizer] [nose] [contact] [cable] [run]``);
* :mod:`~downhole_dynamics.diagrams.wireline_builder`: the three-system diagram
  (tool string, wall contact, cable) and its initial state;
* :mod:`~downhole_dynamics.diagrams.wireline_results`: ``WirelineResult``;
* :mod:`~downhole_dynamics.diagrams.wireline_view`: the Meshcat animation.

Here: :func:`run_wireline` (build, simulate, collect the result) and the
re-exports, so ``from downhole_dynamics.diagrams.wireline import ...`` reaches all of them.
"""

from __future__ import annotations

import numpy as np

from downhole_dynamics.diagrams.simulate import simulate
from downhole_dynamics.validation import ParameterError
from downhole_dynamics.diagrams.wireline_builder import WirelineDiagram, build_wireline, steady_state
from downhole_dynamics.diagrams.wireline_results import WirelineResult
from downhole_dynamics.diagrams.wireline_scenario import (RunSettings, WirelineScenario, load_scenario, merge_overrides,
                                                          parse_scenario, scenario_path)
from downhole_dynamics.diagrams.wireline_view import animate

__all__ = ["WirelineScenario", "RunSettings", "load_scenario", "parse_scenario", "scenario_path",
           "build_wireline", "run_wireline", "WirelineResult", "WirelineDiagram", "steady_state",
           "merge_overrides", "animate"]


def run_wireline(scenario: WirelineScenario, *, t_final: float | None = None, progress: bool | None = None,
                 raise_on_failure: bool = True, built: WirelineDiagram | None = None,
                 set_initial_conditions=None) -> WirelineResult:
    """Build (unless ``built``, a diagram of this very scenario, is given) and simulate
    ``scenario``; returns its :class:`WirelineResult`. ``set_initial_conditions(root)`` runs
    after the built initial state is set."""
    if t_final is not None:
        scenario = scenario.with_changes(t_final=t_final)
    if built is None:
        built = build_wireline(scenario)
    elif built.scenario is not scenario:
        raise ParameterError("built: a diagram of another scenario (build it from this one, and change "
                             "t_final before building: the diagram's hole window depends on it)")
    handles = built
    run = scenario.run
    tool, contact, cable = handles.tool_string, handles.contact, handles.cable

    def setup(root):
        context = tool.GetMyMutableContextFromRoot(root)
        context.SetContinuousState(handles.initial_state)
        context.get_mutable_abstract_state(tool.mode_index).set_value(int(handles.initial_mode))
        direction = np.full(tool.n_entries, float(handles.initial_mode or 1))
        context.get_mutable_abstract_state(tool.entry_state_index).set_value(direction)
        if set_initial_conditions is not None:
            set_initial_conditions(root)

    log = {"motion": tool.GetOutputPort("motion"), "kin": tool.GetOutputPort("kinematics"),
           "friction": tool.GetOutputPort("friction_force"), "energy": tool.GetOutputPort("energy"),
           "power": tool.GetOutputPort("power"), "cable": cable.GetOutputPort("cable")}
    if contact is not None:
        log.update({"normal": contact.GetOutputPort("normal_force"), "contact_energy": contact.GetOutputPort("energy")})
    sim = simulate(handles.diagram, run.t_final, set_initial_conditions=setup, log=log, log_period=run.log_period,
                   integrator=run.integrator, accuracy=run.accuracy, max_step_size=run.max_step,
                   progress=progress, raise_on_failure=raise_on_failure, max_events_per_second=500.0)
    n = tool.n_nodes
    kin = sim["kin"]                                   # the tool-string state: s, y..., sdot, ydot...
    energy = {k: sim[f"energy.{k}"] for k in tool.output_fields["energy"]}
    no_contact_log = np.full(sim.t.size, np.nan)
    energy["contact_elastic"] = sim["contact_energy.elastic_energy"] if contact is not None else no_contact_log
    energy["cable"] = sim["cable.energy"]
    power = {k: sim[f"power.{k}"] for k in tool.output_fields["power"]}
    power["contact_damping"] = sim["contact_energy.damping_power"] if contact is not None else no_contact_log
    power["drive"] = sim["cable.drive_power"]
    power["cable_damping"] = sim["cable.damping_power"]
    return WirelineResult(scenario=scenario, t=sim.t, head_md=kin[:, 0], speed=kin[:, 1 + n],
                          tension=sim["cable.tension"], surface_tension=sim["cable.surface_tension"],
                          mode=sim["motion.mode"].astype(int), lateral=kin[:, 1:1 + n],
                          normal_force=sim["normal"] if contact is not None else None,
                          friction_force=sim["friction"], energy=energy,
                          power=power, contact_labels=tool.string.contact_label, node_x=tool.string.node_x,
                          sim=sim, start_nose_md=run.start_nose_md)
