"""One entry point to run any diagram of ours: :func:`simulate`.

It configures the integrator and event isolation, logs named signals at every
step (or at a period), records every hybrid mode switch, shows progress, can
be interrupted with Ctrl-C, and stops a run that diverges, produces NaN or
chatters without end with a message that says when and where.

What a system may offer the runner (event log, step hints, named columns,
fallback reports) is declared beside the systems, as runtime-checkable
protocols in :mod:`downhole_dynamics.systems.protocols` (``NamedOutputs``,
``HybridModes``, ``StepHints``, ``FallbackReport``); :func:`simulate` checks
every leaf system against them with ``isinstance``.

Step hints: after every step the integrator's maximum step is set to the
smallest ``max_step_hint``, never above ``max_step_size`` and never below 50
isolation windows (0.5 * event_accuracy s). Drake isolates a witness crossing
by bisection restarted from the step start, and after an unsuccessful
bisection it resumes with the full step size, so the cost of one event grows
with log2(step / window)^2; approaching it with shrinking steps makes it grow
with log2 only (measured on the rotor-stator: several times fewer derivative
evaluations per impact).

Endless steps: a step whose error estimate is NaN (an event reset that writes NaN into a state,
derivatives NaN from the step start on) Drake retries without end and without calling the
monitor; a CPU-time timer (``_StepWatch``, SIGVTALRM, main thread) stops it after
MAX_REJECTIONS_OF_ONE_STEP rejections, naming the step's start and the system.

Event timing: Drake handles an unrestricted update (a mode switch triggered
by a witness function) at the *start* of the step that follows the isolated
crossing, so a change seen between two monitor calls happened at the time of
the earlier call. That is the time recorded in the event log.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import signal
import threading
import time as _time
from collections import deque
from typing import Callable, Mapping

import numpy as np
from pydrake.systems.analysis import InitializeParams, ResetIntegratorFromFlags, Simulator, SimulatorStatus
from pydrake.systems.framework import BasicVector, Diagram, EventStatus, PortDataType

from downhole_dynamics.blas import with_single_threaded_blas
from downhole_dynamics.guards import NonFiniteError
from downhole_dynamics.results import Results
from downhole_dynamics.validation import ParameterError, check_nonnegative, check_positive
from downhole_dynamics.systems.protocols import (FallbackReport, GuardValues, HybridModes, NamedOutputs,
                                                  StepHints, StepReport)

__all__ = ["simulate", "SimulationResults", "SimulationError", "ModeEvent", "SimulationCheckpoint", "leaf_systems"]

# Default divergence bound: this many times (1 + max|x0| + t_final max|xdot0|) per leaf system.
STATE_BOUND_FACTOR = 1e6
MAX_STALLED_CALLS = 2000        # monitor calls without the time advancing before a run is stopped
# A step Drake retries without end: when a step's error estimate is NaN or inf (an event reset wrote
# NaN into a state, or the derivatives are NaN at the step start), Drake's CalcAdjustedStepSize
# (systems/analysis/integrator_base.cc) shrinks it tenfold and returns before its minimum-step
# check, so the step shrinks to zero and is retried forever without a monitor call (a requested
# minimum step with set_throw_on_minimum_step_size_violation does not stop it: measured). A finite
# error shrinks a step by at least 0.9 per rejection and that check throws below 1e-14 s, so one
# step is rejected at most ln(max step / 1e-14 s) / ln(1 / 0.9) ~ 300-400 times: this many
# rejections of one step mean a non-finite error estimate. _StepWatch counts them.
MAX_REJECTIONS_OF_ONE_STEP = 2000
STEP_WATCH_PERIOD_S = 0.25      # CPU seconds between the step watch's looks (SIGVTALRM)
# Crossing prediction (simulate(crossing_prediction=True)): far steps end at this fraction of the
# secant-predicted time to a guard's zero; the step that crosses spans this many isolation windows.
# Measured on the BHA whirl, 0.7 s: 0.95 -> 16,002 evaluations, 0.98 -> 15,470 (inverse quadratic
# interpolation through three steps instead of the secant saved 1.5 % more: not kept).
CROSSING_APPROACH = 0.98
CROSSING_STEP_WINDOWS = 2.0
# A settled secant prediction (simulate(settled_crossings=True)): its error, estimated as its
# distance from inverse quadratic interpolation through the last three step ends, times
# CROSSING_MARGIN is below CROSSING_SETTLED_MARGIN of the time left. The step then ends that margin short of the
# crossing, but at least CROSSING_LAND windows (so the crossing step that follows has it 0.45
# windows in: Drake takes the switch at the end of the window that holds the crossing, and the
# slip left at a slip stop is |dV_rel/dt| times that overshoot), closer than CROSSING_APPROACH,
# and the systems' step hints (the contacts' 0.9 of a linear prediction of the same impact or
# separation) no longer cap it. Measured on the BHA whirl, 1 s: 33,740 -> 32,676 evaluations,
# 4,457 -> 4,304 steps, the same 252 events within 6.0e-8 s, slip while rolling 8.2e-8 m/s
# (8.5e-8 before); landing 0.25 / 0.1 windows short: 32,319 / 32,396 evaluations but slip
# 1.5e-7 / 1.2e-7 m/s; margins 1 / 1.5 / 4 errors: within 3 % of 2; settled below 10 % of the
# time left: 31,871, events 6.8e-7 s off; the previous prediction's change as the error
# estimate: 32,746.
CROSSING_MARGIN = 2.0
CROSSING_SETTLED_MARGIN = 1.0 - CROSSING_APPROACH
CROSSING_LAND = 0.45        # the least margin (isolation windows); the crossing step needs < 0.5
# a hint at least this fraction of the settled crossing's time left refers to that crossing
CROSSING_HINT_SAME = 0.8

_dot = np.dot      # (per step: 0.5 us less than x @ x on the few dozen states of a diagram)

INTEGRATORS = ("runge_kutta3", "radau3", "implicit_euler", "runge_kutta2", "runge_kutta5",
               "bogacki_shampine3", "explicit_euler", "semi_explicit_euler")


class StepRetriedWithoutEnd(BaseException):
    """Raised by the step watch inside a step Drake retries without end (see _StepWatch).

    A BaseException, as KeyboardInterrupt: it is raised inside the systems' callbacks, whose
    ``except Exception`` must not swallow it; :func:`simulate` turns it into a stopped run.
    """

    def __init__(self, rejections: int):
        super().__init__(rejections)
        self.rejections = rejections


class _StepWatch:
    """Stops a step that Drake retries without end (MAX_REJECTIONS_OF_ONE_STEP).

    Inside that step no code of the runner runs (the monitor runs after a step ends), only the
    systems' callbacks. So a CPU-time timer (ITIMER_VIRTUAL, every STEP_WATCH_PERIOD_S CPU seconds)
    looks whether the monitor has been called since its last look and, when it has not, how many
    times the integrator's error control has rejected the step since: past
    MAX_REJECTIONS_OF_ONE_STEP its handler raises :class:`StepRetriedWithoutEnd` (Python runs it in
    the main thread at the next line of Python, inside a system's callback, as Ctrl-C's
    KeyboardInterrupt). simulate reads ``fired``, not the exception's type, as a callback may turn
    it into another. Only in the main thread (signal handlers run there only), and only
    when nothing else uses that timer. No cost per step but the monitor's call count.
    """

    def __init__(self, monitor: "_Monitor"):
        self.monitor = monitor
        self.calls = -1             # the monitor's call count at the last look
        self.rejections = 0         # the integrator's error-control rejections at the look after a step ended
        self.previous_handler = None
        self.fired: int | None = None       # the rejections counted when it raised (None: it has not)

    def start(self) -> None:
        if (not hasattr(signal, "setitimer") or threading.current_thread() is not threading.main_thread()
                or signal.getitimer(signal.ITIMER_VIRTUAL) != (0.0, 0.0)
                or signal.getsignal(signal.SIGVTALRM) not in (signal.SIG_DFL, None)):
            return
        self.previous_handler = signal.signal(signal.SIGVTALRM, self._look)
        signal.setitimer(signal.ITIMER_VIRTUAL, STEP_WATCH_PERIOD_S, STEP_WATCH_PERIOD_S)

    def stop(self) -> None:
        if self.previous_handler is not None:
            signal.setitimer(signal.ITIMER_VIRTUAL, 0.0)       # (the timer first: SIG_DFL would end the process)
            signal.signal(signal.SIGVTALRM, self.previous_handler)
            self.previous_handler = None

    def _look(self, signum, frame) -> None:
        monitor = self.monitor
        rejections = monitor.integrator.get_num_step_shrinkages_from_error_control()
        if monitor.calls != self.calls or rejections < self.rejections:     # a step ended (or a restart)
            self.calls, self.rejections = monitor.calls, rejections
        elif rejections - self.rejections >= MAX_REJECTIONS_OF_ONE_STEP:
            # (again after as many more, should a callback swallow it: nanobind's argument
            # conversion turns an exception raised inside it into a failed overload, a TypeError)
            self.fired = (self.fired or 0) + rejections - self.rejections
            self.rejections = rejections
            raise StepRetriedWithoutEnd(self.fired)


class SimulationError(RuntimeError):
    """A run stopped because it diverged, produced NaN or chattered.

    ``results`` holds everything logged up to the stop.
    """

    def __init__(self, message: str, results: "SimulationResults | None" = None):
        super().__init__(message)
        self.results = results


@dataclasses.dataclass(frozen=True)
class ModeEvent:
    t: float
    contact: str
    from_mode: str
    to_mode: str


@dataclasses.dataclass
class SimulationCheckpoint:
    """Everything a run needs to continue exactly from a step end (see simulate's ``checkpoint_every``).

    ``context``: the diagram's time, continuous, discrete and abstract state and numeric
    parameters, after the events pending at ``t`` were handled. ``runner``: the monitor's
    memory that steers or logs the following steps (last modes, crossing-prediction secants,
    chatter windows, step limit, last step size, statistics so far).

    ``times`` / ``samples`` / ``mode_samples`` / ``events``: a piece of the log. A checkpoint
    handed to ``on_checkpoint`` holds what was logged since the checkpoint before it (or since
    the run began or was resumed): samples ``first_sample`` on and events ``first_event`` on
    of the run's log, so saving each one costs its new rows only. ``resume_from`` needs the
    whole log up to ``t`` (``first_sample == first_event == 0``): the first checkpoint of a
    run, or :meth:`join` of every checkpoint from the first.
    """

    t: float
    t_final: float
    context: dict
    runner: dict
    times: list
    samples: dict
    mode_samples: dict
    events: list
    first_sample: int = 0       # the index of times[0] in the run's log
    first_event: int = 0        # the index of events[0] in the run's event log

    @classmethod
    def join(cls, checkpoints) -> "SimulationCheckpoint":
        """The last of ``checkpoints`` (each the one after the other, from the run's first) with
        the log of them all: a checkpoint to resume from."""
        checkpoints = list(checkpoints)
        if not checkpoints:
            raise ParameterError("SimulationCheckpoint.join: no checkpoints")
        times, events = [], []
        samples = {name: [] for name in checkpoints[0].samples}
        mode_samples: dict[str, list[str]] = {}
        for checkpoint in checkpoints:
            if (checkpoint.first_sample, checkpoint.first_event) != (len(times), len(events)):
                raise ParameterError(f"SimulationCheckpoint.join: the checkpoint at t = {checkpoint.t:g} s logs from "
                                     f"sample {checkpoint.first_sample}, event {checkpoint.first_event}; the ones "
                                     f"before it end at sample {len(times)}, event {len(events)} (not the next one)")
            if set(checkpoint.samples) != set(samples):
                raise ParameterError(f"SimulationCheckpoint.join: the checkpoint at t = {checkpoint.t:g} s logs "
                                     f"{sorted(checkpoint.samples)}, the first {sorted(samples)}")
            times.extend(checkpoint.times)
            for name, rows in checkpoint.samples.items():
                samples[name].extend(rows)
            for label, modes in checkpoint.mode_samples.items():
                mode_samples.setdefault(label, []).extend(modes)
            events.extend(checkpoint.events)
        return dataclasses.replace(checkpoints[-1], times=times, samples=samples, mode_samples=mode_samples,
                                   events=events, first_sample=0, first_event=0)


@dataclasses.dataclass
class SimulationResults(Results):
    """Time series as named arrays, the event log and integrator statistics.

    As every result (:class:`downhole_dynamics.results.Results`): ``save(folder)``
    writes ``signals.csv`` (``t_s``, every named column ``<label>.<col>`` in SI
    as logged, an unnamed port as ``<label>[i]``, and ``mode.<contact>``),
    ``events.csv`` (t_s, contact, from_mode, to_mode), ``summary.json``
    (status, message, integrator statistics, fallbacks) and ``signals.png``
    (one panel per logged port against time).
    """

    t: np.ndarray
    signals: dict[str, np.ndarray]
    events: list[ModeEvent]
    stats: dict[str, float]
    status: str = "completed"          # completed | interrupted | stopped
    message: str = ""
    fallbacks: list[str] = dataclasses.field(default_factory=list)
    modes: dict[str, list[str]] = dataclasses.field(default_factory=dict)  # per-sample mode by contact

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            close = [k for k in self.signals if name in k][:8]
            hint = f"; similar: {', '.join(close)}" if close else ""
            raise KeyError(f"no signal {name!r} in these results{hint}") from None

    def __contains__(self, name: str) -> bool:
        return name in self.signals

    def names(self) -> list[str]:
        return list(self.signals)

    def events_for(self, contact: str) -> list[ModeEvent]:
        return [e for e in self.events if e.contact == contact]

    def mode_of(self, contact: str) -> np.ndarray:
        """The mode of ``contact`` at every logged sample (array of str)."""
        return np.asarray(self.modes[contact])

    def _ports(self) -> dict[str, list[str]]:
        """Logged port label -> its column names in ``signals``."""
        ports: dict[str, list[str]] = {}
        for name, data in self.signals.items():
            if np.ndim(data) == 2:
                named = [k for k in self.signals if k.startswith(name + ".") and np.ndim(self.signals[k]) == 1]
                ports[name] = named or [f"{name}[{j}]" for j in range(data.shape[1])]
        return ports

    def _column(self, name: str) -> np.ndarray:
        if name in self.signals:
            return self.signals[name]
        label, index = name[:-1].split("[")
        return self.signals[label][:, int(index)]

    def tables(self) -> dict:
        columns = {"t_s": self.t}
        for names in self._ports().values():
            for name in names:
                columns[name] = self._column(name)
        for contact, modes in self.modes.items():
            if len(modes) == len(self.t):
                columns[f"mode.{contact}"] = np.asarray(modes)
        events = self.events
        return {"signals": columns,
                "events": {"t_s": [e.t for e in events], "contact": [e.contact for e in events],
                           "from_mode": [e.from_mode for e in events], "to_mode": [e.to_mode for e in events]}}

    def summary(self) -> dict:
        return {"status": self.status, "message": self.message, "events": len(self.events),
                "fallbacks": list(self.fallbacks), **self.stats}

    def figures(self) -> dict:
        import matplotlib.pyplot as plt

        ports = self._ports()
        if not ports or self.t.size == 0:
            return {}
        fig, axes = plt.subplots(len(ports), 1, figsize=(8, 2.2 * len(ports)), sharex=True, squeeze=False,
                                 constrained_layout=True)
        for ax, (label, names) in zip(axes[:, 0], ports.items()):
            for name in names[:12]:               # a wide port (a whole mesh) shows its first columns
                ax.plot(self.t, self._column(name), lw=0.7, label=name[len(label) + 1:] or name)
            ax.set_ylabel(f"{label} (SI)")
            if len(names) > 1:
                ax.legend(fontsize=6, ncol=min(len(names), 6), loc="upper right")
            ax.grid(True, lw=0.3)
        axes[-1, 0].set_xlabel("time (s)")
        return {"signals": fig}


def leaf_systems(system) -> list:
    """All leaf systems of a (possibly nested) diagram."""
    if isinstance(system, Diagram):
        out = []
        for child in system.GetSystems():
            out.extend(leaf_systems(child))
        return out
    return [system]


def _context_values(root) -> dict:
    """A copy of the context's time, state (continuous, discrete, abstract) and numeric parameters."""
    abstract = root.get_abstract_state()
    return {"t": root.get_time(),
            "continuous": root.get_continuous_state_vector().CopyToVector(),
            "discrete": [root.get_discrete_state(i).CopyToVector() for i in range(root.num_discrete_state_groups())],
            "abstract": [copy.deepcopy(abstract.get_value(i).get_value()) for i in range(root.num_abstract_states())],
            "parameters": [root.get_numeric_parameter(i).CopyToVector()
                           for i in range(root.num_numeric_parameter_groups())]}


def _set_context_values(root, values: dict) -> None:
    """Set the context from :func:`_context_values` (of a diagram built the same way)."""
    sizes = (root.num_continuous_states(), [root.get_discrete_state(i).size() for i in range(root.num_discrete_state_groups())],
             root.num_abstract_states(), [root.get_numeric_parameter(i).size() for i in range(root.num_numeric_parameter_groups())])
    saved = (values["continuous"].size, [v.size for v in values["discrete"]], len(values["abstract"]),
             [v.size for v in values["parameters"]])
    if sizes != saved:
        raise ParameterError(f"the checkpoint is of another diagram: (continuous states, discrete groups, abstract "
                             f"states, parameters) {saved}, this diagram {sizes}")
    root.SetTime(values["t"])
    root.SetContinuousState(values["continuous"])
    for i, value in enumerate(values["discrete"]):
        root.SetDiscreteState(i, value)
    abstract = root.get_mutable_abstract_state()
    for i, value in enumerate(values["abstract"]):
        abstract.get_mutable_value(i).set_value(copy.deepcopy(value))
    for i, value in enumerate(values["parameters"]):
        root.get_mutable_numeric_parameter(i).SetFromVector(value)


def _port_columns(port) -> list[str] | None:
    system = port.get_system()
    fields = system.output_fields if isinstance(system, NamedOutputs) else {}
    names = (fields or {}).get(port.get_name())
    return list(names) if names is not None else None


def _port_sampler(port) -> Callable:
    """``context -> a copy of the port's value``: for a vector port its BasicVector's numpy view
    copied (a fifth less than ``port.Eval``, which builds the same array; measured on the lumped
    drillstring's 19 logged ports)."""
    if port.get_data_type() != PortDataType.kVectorValued:
        return port.Eval
    evaluate = port.EvalBasicVector
    return lambda context: evaluate(context).value().copy()


class _Monitor:
    """Called by the simulator after every step: logging, events, guards, progress."""

    def __init__(self, diagram, log, log_period, t_final, max_events_per_second,
                 chatter_window_s, max_state_abs, progress, integrator=None, max_step=None,
                 min_hinted_step=None, step_observer=None, crossing_window=None, settled_crossings=False,
                 t_start=0.0, stop_requested=None):
        self.diagram = diagram
        # checkpoints (simulate's checkpoint_every / stop_requested): the monitor ends AdvanceTo
        # (ReachedTermination) at the first step end at or after checkpoint_at, or after a stop
        # request; paused while simulate handles the pending events and restarts the integrator
        self.checkpoint_at = math.inf
        self.stop_requested = stop_requested
        self.stop_seen = False
        self.paused = False
        self.step_before = 0.0          # the last step's length (s): the restart's first step
        self.previous_stats: dict[str, float] = {}     # integrator statistics before the last restart
        self.settled_crossings = settled_crossings
        # crossing prediction (see simulate's ``crossing_prediction``): per system, the last
        # step's (time, modes, guard values)
        self.crossing_window = crossing_window
        self.guard_systems = ([s for s in leaf_systems(diagram) if isinstance(s, GuardValues)]
                              if crossing_window else [])
        # per guard system (by its index in guard_systems): the last step's (time, modes, values)
        self.last_guards: list[tuple | None] = [None] * len(self.guard_systems)
        self.step_observer = step_observer
        self.integrator = integrator
        self.max_step = max_step
        self.min_hinted_step = min_hinted_step
        self.hint_systems = [s for s in leaf_systems(diagram) if isinstance(s, StepHints)]
        self.steers_steps = bool(self.hint_systems or self.guard_systems) and integrator is not None
        self.contexts: dict[int, object] = {}
        self.current_max_step = max_step
        self.log = log
        self.log_period = log_period
        self.t_final = t_final
        self.max_events_per_second = max_events_per_second
        self.chatter_window_s = chatter_window_s
        self.max_state_abs = max_state_abs
        self.bounds: dict[int, float] = {}      # per leaf system: the state bound (see simulate)
        self.stalled_calls = 0                  # monitor calls in a row without time advancing
        self.calls = 0                          # monitor calls so far (the step watch's sign of progress)
        self.times: list[float] = []
        self.samples: dict[str, list[np.ndarray]] = {name: [] for name in log}
        self.mode_systems = [s for s in leaf_systems(diagram) if isinstance(s, HybridModes)]
        # The per-step reports: every system with modes, step hints or (with crossing prediction)
        # guard values, in leaf order, each asked once per step for (modes, guard values, step
        # hint) by its step_report (protocol StepReport), or member by member without one.
        # (lists by index, not dicts by id: the monitor runs every step; and a runtime-checkable
        # protocol's isinstance costs microseconds: once here, not per step)
        self.report_systems = [s for s in leaf_systems(diagram)
                               if s in self.mode_systems or s in self.hint_systems or s in self.guard_systems]
        # per guard system: its index in report_systems (None: every report system is one, in order)
        self.guard_report_index = [self.report_systems.index(s) for s in self.guard_systems]
        if self.guard_report_index == list(range(len(self.report_systems))):
            self.guard_report_index = None
        self.has_modes = any(s in self.mode_systems for s in self.report_systems)
        self.reports: list[tuple | None] = [None] * len(self.report_systems)    # this step's
        self.last_system_modes: list[dict | None] | None = None    # the last modes, per report system
        self.state_systems = [s for s in leaf_systems(diagram) if s.num_continuous_states() > 0]
        self.mode_samples: dict[str, list[str]] = {}
        self.last_modes: dict[str, str] | None = None
        self.last_time = None
        self.events: list[ModeEvent] = []
        # how much of the log (samples, events, modes per label) the checkpoints so far hold
        self.checkpointed_log: tuple[int, int, dict[str, int]] = (0, 0, {})
        self.recent: dict[str, deque] = {}
        self.failure: str | None = None
        self.next_log_time = -math.inf
        self.bar = None
        if progress is not False:
            from tqdm import tqdm
            # disable=None: shown on a terminal, silent in pipes and tests.
            # initial: a resumed run shows its progress so far (tqdm's rate counts from it)
            self.bar = tqdm(total=float(t_final), initial=float(t_start), unit="s sim",
                            disable=None if progress is None else False,
                            bar_format="{l_bar}{bar}| {n:.3g}/{total:.3g} s [{elapsed}<{remaining}]")
        self.bar_shown = float(t_start)
        # per-step work tables, built at the first call that needs them (the subsystem contexts
        # exist once the root does): systems with their contexts, logged ports with their lists
        self._report_table = None
        self._log_table = None
        self._state_table = None        # rebuilt by set_bounds (it holds the bounds)
        self._state_views = None        # the leaves' state vectors as numpy views (_state_is_sound)

    def context_of(self, system, root):
        # subsystem contexts live as long as the root context; look them up once
        key = id(system)
        if key not in self.contexts:
            self.contexts[key] = system.GetMyContextFromRoot(root)
        return self.contexts[key]

    def _report_function(self, system) -> tuple[Callable, bool]:
        """``(report, guards)``: ``report(context, guards) -> (modes, guard values, step hint)`` of
        one report system: its step_report, or its get_modes / guard_values / max_step_hint one by
        one (None for a member it lacks or the run does not need)."""
        guards = bool(self.guard_systems)
        if isinstance(system, StepReport):
            return system.step_report, guards      # called as it is: no wrapper per step
        get_modes = system.get_modes if system in self.mode_systems else None
        guard_values = system.guard_values if system in self.guard_systems else None
        hint = system.max_step_hint if system in self.hint_systems else None
        if get_modes is not None and guard_values is not None and hint is not None:
            return (lambda context, _: (get_modes(context), guard_values(context), hint(context))), guards
        return (lambda context, _: (get_modes(context) if get_modes is not None else None,
                                    guard_values(context) if guard_values is not None else None,
                                    hint(context) if hint is not None else None)), guards

    def report_all(self, root) -> list[tuple]:
        """This step's report of every report system (also kept in ``self.reports``)."""
        table = self._report_table
        if table is None:
            table = self._report_table = [(*self._report_function(s), self.context_of(s, root))
                                          for s in self.report_systems]
        self.reports = reports = [report(context, guards) for report, guards, context in table]
        return reports

    def _combined_modes(self, reports) -> dict[str, str]:
        modes = {}
        for report in reports:
            if report[0] is not None:
                modes.update(report[0])
        return modes

    def modes_now(self, root) -> dict[str, str]:
        """Every system's modes by label (and the per-system modes the next step compares with)."""
        reports = self.report_all(root)
        self.last_system_modes = [report[0] for report in reports]
        return self._combined_modes(reports)

    def record(self, root, force: bool = False):
        t = root.get_time()
        if not force and self.stalled_calls:
            return False            # steps that do not advance (a stall) add no samples
        if force or self.log_period <= 0 or t >= self.next_log_time - 1e-12:
            self.times.append(t)
            if self._log_table is None:
                self._log_table = [(self.samples[name].append, _port_sampler(port),
                                    self.context_of(port.get_system(), root)) for name, port in self.log.items()]
            for append, sample, context in self._log_table:
                append(sample(context))         # a fresh array (a copy of the port's value)
            if self.log_period > 0:
                self.next_log_time = t + self.log_period
            return True
        return False

    def set_bounds(self, root, t_final: float) -> None:
        """The divergence bound of every leaf's state. Given: ``max_state_abs`` for all. Derived:
        ``STATE_BOUND_FACTOR * (1 + max|x0| + t_final max|xdot0|)`` from the initial state and its rate, so
        an angle that grows with the drive speed stays inside and a run that blows up stops."""
        self._state_table = None
        if not self.state_systems:
            return
        for system in self.state_systems:     # the derivatives at the start: NaN there stops here too
            context = self.context_of(system, root)
            x0 = context.get_continuous_state_vector().CopyToVector()
            rate = system.EvalTimeDerivatives(context).CopyToVector()
            if not (np.isfinite(x0).all() and np.isfinite(rate).all()):
                entries = np.flatnonzero(~(np.isfinite(x0) & np.isfinite(rate)))[:6].tolist()
                raise NonFiniteError(f"{system.get_name()!r}: non-finite initial state or time derivatives "
                                     f"at t = {root.get_time():.9g} s (entries {entries})")
            if self.max_state_abs is not None:
                self.bounds[id(system)] = self.max_state_abs
            else:
                self.bounds[id(system)] = STATE_BOUND_FACTOR * (
                    1.0 + float(np.max(np.abs(x0), initial=0.0)) + t_final * float(np.max(np.abs(rate), initial=0.0)))

    def __call__(self, root):
        self.calls += 1
        if self.paused:
            return EventStatus.Succeeded()
        t = root.get_time()
        # NaN / divergence: find which subsystem's state went bad.
        if not self._state_is_sound(root):
            self.failure = self._describe_bad_state(root, t)
            return EventStatus.Failed(self.diagram, self.failure)
        # No progress: a system whose derivatives are NaN (and that does not check them) makes
        # Drake retry the same step forever; thousands of calls at one time are never legitimate.
        # (a "step" of a few ulps is no progress either)
        # (math.ulp is np.spacing for t >= 0, without a numpy call per step)
        stalled = self.last_time is not None and t - self.last_time <= 16 * math.ulp(abs(t))
        self.stalled_calls = self.stalled_calls + 1 if stalled else 0
        if self.stalled_calls >= MAX_STALLED_CALLS:
            self.failure = self._describe_stall(root, t)
            return EventStatus.Failed(self.diagram, self.failure)

        reports = self.report_all(root)
        system_modes = [report[0] for report in reports]
        last_system_modes = self.last_system_modes
        # (one list comparison per step, element by element, identity first: a contact hands back
        # the same dict while its mode holds; the labels are combined only on a change)
        changed = last_system_modes is not None and self.has_modes and system_modes != last_system_modes
        if last_system_modes is None:
            self.last_system_modes = system_modes
            self.last_modes = self._combined_modes(reports)
        if changed:
            modes = self._combined_modes(reports)
            for label, mode in modes.items():
                before = self.last_modes.get(label)
                if before is not None and before != mode:
                    # the switch was applied at the start of this step
                    event = ModeEvent(float(self.last_time), label, before, mode)
                    self.events.append(event)
                    self._check_chatter(event)
                    if self.failure:
                        return EventStatus.Failed(self.diagram, self.failure)
            self.last_modes = modes
            self.last_system_modes = system_modes
        # (record's test of a sample due, without its call on the steps between samples)
        if changed or (not stalled and (self.log_period <= 0 or t >= self.next_log_time - 1e-12)):
            if self.record(root, force=changed):
                for label, mode in self.last_modes.items():
                    self.mode_samples.setdefault(label, []).append(mode)
        last_time = self.last_time
        if not stalled and last_time is not None:
            self.step_before = t - last_time
        self.last_time = t
        if self.steers_steps:
            self.apply_step_hints(t, reports)
        if self.step_observer is not None:
            self.step_observer(root, self.integrator)
        if self.bar is not None and (t - self.bar_shown >= 0.002 * self.t_final or t >= self.t_final):
            self.bar.update(t - self.bar_shown)
            self.bar_shown = t
        if t >= self.checkpoint_at and t < self.t_final:
            return EventStatus.ReachedTermination(self.diagram, "checkpoint")
        if self.stop_requested is not None and self.stop_requested() and t < self.t_final:
            self.stop_seen = True
            return EventStatus.ReachedTermination(self.diagram, "stop requested")
        return EventStatus.Succeeded()

    # ------------------------------------------------------------------ checkpoints
    RUNNER_FIELDS = ("last_modes", "last_system_modes", "last_time", "last_guards", "next_log_time",
                     "current_max_step", "stalled_calls", "step_before", "previous_stats")

    def checkpoint(self, root, t_final) -> SimulationCheckpoint:
        """The run's state at this step end (the pending events handled, see simulate), with the
        log since the checkpoint before (the log itself stays here, for the results)."""
        runner = {name: copy.deepcopy(getattr(self, name)) for name in self.RUNNER_FIELDS}
        runner["recent"] = {label: list(window) for label, window in self.recent.items()}
        runner["bounds"] = [self.bounds.get(id(s), math.inf) for s in self.state_systems]
        first, first_event, first_mode = self.checkpointed_log
        checkpoint = SimulationCheckpoint(
            t=root.get_time(), t_final=t_final, context=_context_values(root), runner=runner,
            times=self.times[first:], samples={name: rows[first:] for name, rows in self.samples.items()},
            mode_samples={label: modes[first_mode.get(label, 0):] for label, modes in self.mode_samples.items()},
            events=self.events[first_event:], first_sample=first, first_event=first_event)
        self._mark_checkpointed()
        return checkpoint

    def _mark_checkpointed(self) -> None:
        """The log so far is in a checkpoint: the next one starts after it."""
        self.checkpointed_log = (len(self.times), len(self.events),
                                 {label: len(modes) for label, modes in self.mode_samples.items()})

    def restore(self, root, checkpoint: SimulationCheckpoint) -> None:
        """Continue from ``checkpoint``: the diagram's context and this monitor's memory."""
        if set(checkpoint.samples) != set(self.samples):
            raise ParameterError(f"the checkpoint logged {sorted(checkpoint.samples)}, this run logs "
                                 f"{sorted(self.samples)}")
        if checkpoint.first_sample or checkpoint.first_event:
            raise ParameterError(f"the checkpoint at t = {checkpoint.t:g} s holds the log from sample "
                                 f"{checkpoint.first_sample} (event {checkpoint.first_event}) on: resume from "
                                 f"SimulationCheckpoint.join of the checkpoints from the run's first")
        _set_context_values(root, checkpoint.context)
        runner = checkpoint.runner
        for name in self.RUNNER_FIELDS:
            setattr(self, name, copy.deepcopy(runner[name]))
        self.recent = {label: deque(window) for label, window in runner["recent"].items()}
        self.bounds = {id(s): bound for s, bound in zip(self.state_systems, runner["bounds"])}
        self._state_table = None
        self.times = list(checkpoint.times)
        for name, rows in checkpoint.samples.items():
            self.samples[name][:] = rows
        self.mode_samples = {label: list(modes) for label, modes in checkpoint.mode_samples.items()}
        self.events = list(checkpoint.events)
        self._mark_checkpointed()

    def use(self, root, integrator) -> None:
        """Continue with this root context and integrator (a new Simulator at a checkpoint): the
        per-step tables that hold subsystem contexts are built again."""
        self.integrator = integrator
        self.steers_steps = bool(self.hint_systems or self.guard_systems) and integrator is not None
        self.contexts.clear()
        self._report_table = self._log_table = self._state_table = None

    def integrator_stats(self) -> dict[str, float]:
        """The integrator's statistics since the run began (its counters restart with every
        Initialize: the ones before the last restart are kept in previous_stats)."""
        integ, before = self.integrator, self.previous_stats
        now = {"steps": integ.get_num_steps_taken(),
               "derivative_evaluations": integ.get_num_derivative_evaluations(),
               "step_shrinkages_error_control": integ.get_num_step_shrinkages_from_error_control()}
        stats = {name: before.get(name, 0) + value for name, value in now.items()}
        # (NaN before a first adapted step: min / max skip it)
        smallest = [v for v in (before.get("smallest_step_s"), integ.get_smallest_adapted_step_size_taken())
                    if v is not None and not math.isnan(v)]
        largest = [v for v in (before.get("largest_step_s"), integ.get_largest_step_size_taken())
                   if v is not None and not math.isnan(v)]
        stats["smallest_step_s"] = min(smallest) if smallest else math.nan
        stats["largest_step_s"] = max(largest) if largest else math.nan
        return stats

    def _state_is_sound(self, root) -> bool:
        """Every continuous state finite (and within max_state_abs). Runs every step, so first the
        diagram's whole state by one dot product per leaf (|x|_2 finite and within the smallest
        bound: every leaf is sound), on numpy views of the leaves' state vectors kept from the first
        call. Only when that fails, leaf by leaf: each leaf's state read as its numpy view and
        checked by |x|_2, then max|x| (NaN fails both comparisons); up to 16 states in Python
        floats instead (sum for NaN/inf, max for the bound)."""
        if self._state_table is None:
            self._state_table = []
            for system in self.state_systems:
                vector = self.context_of(system, root).get_continuous_state_vector()
                self._state_table.append((vector, isinstance(vector, BasicVector), vector.size(),
                                          self.bounds.get(id(system), math.inf)))
            # |x|_2 of the whole state >= every |x_i|, so |x|_2 finite and within the smallest bound
            # settles every system at once. Read through views of the leaves' BasicVectors, which
            # Drake writes in place (steps, events, SetContinuousState) for the context's life (a
            # new context: use() drops this table): no copy of the state per step (2-3 us of the
            # whole state's CopyToVector on the drillstrings); the whole state copied otherwise
            basic = all(entry[1] for entry in self._state_table)
            self._state_views = [entry[0].value() for entry in self._state_table if entry[2]] if basic else None
            self._whole_state = root.get_continuous_state_vector()
            self._smallest_bound = min((entry[3] for entry in self._state_table), default=math.inf)
        views = self._state_views
        if views is not None:
            squares = 0.0
            for x in views:
                squares += x.dot(x)
            norm = math.sqrt(squares)
        else:
            x = self._whole_state.CopyToVector()
            norm = math.sqrt(_dot(x, x))
        if norm <= self._smallest_bound and norm != math.inf:
            return True
        for vector, basic, size, bound in self._state_table:
            if not size:
                continue
            x = vector.value() if basic else vector.CopyToVector()
            if size <= 16:       # a few states: Python floats cost less than numpy's per-call overhead
                values = x.tolist()
                # (the sum: Python's max skips a NaN that is not first)
                if not math.isfinite(sum(values)) or max(map(abs, values)) > bound:
                    return False
                continue
            # |x|_2 >= max|x|: one dot product settles the usual case (finite, well inside the
            # bound; NaN and inf fail it); only a state near the bound is checked entry by entry
            norm = math.sqrt(x @ x)
            if norm <= bound:
                continue
            largest = float(np.abs(x).max())
            if not (largest <= bound and largest != math.inf):    # NaN fails the first, inf the second
                return False
        return True

    def _describe_stall(self, root, t) -> str:
        where = self._where_non_finite(root) or (
            ": a system's time derivatives are probably non-finite inside the step")
        return (f"the integrator made no progress at t = {t:.9g} s ({self.stalled_calls} steps){where}; "
                f"check them with downhole_dynamics.guards.require_finite")

    def describe_endless_step(self, root, rejections: int) -> str:
        """The message of a step Drake retried without end (StepRetriedWithoutEnd)."""
        t = self.last_time if self.last_time is not None else root.get_time()
        where = self._where_non_finite(root) or ": no non-finite state or time derivative found"
        return (f"the integrator rejected its step from t = {t:.9g} s {rejections} times without end (a "
                f"non-finite error estimate; Drake shrinks such a step to zero){where}")

    def _where_non_finite(self, root) -> str:
        """``": <system> has non-finite ..."`` for the first leaf whose state or time derivatives are
        non-finite at the context, or, when none is, whose derivatives turn non-finite just ahead of
        it (the state predicted by explicit Euler steps from max(4 ulps of t, 1e-15 s) to the maximum
        step, x 10 each: a run that stalls stops short of where they do); ``""`` when none is found. (Runs once, at a
        failure.)"""
        def non_finite(system, context, after=""):
            x = context.get_continuous_state_vector().CopyToVector()
            try:
                rate = system.EvalTimeDerivatives(context).CopyToVector()
            except NonFiniteError as error:       # a system that checks its derivatives names itself
                return f": {error}"
            except Exception as error:             # noqa: BLE001 - the description must not hide the failure
                return (f": evaluating the time derivatives of {system.get_name()!r} raised "
                        f"{type(error).__name__}: {error}")
            parts = [f"{what} (entries {bad[:6].tolist()}{'...' if bad.size > 6 else ''})"
                     for what, bad in (("state", np.flatnonzero(~np.isfinite(x))),
                                       ("time derivatives", np.flatnonzero(~np.isfinite(rate)))) if bad.size]
            return f": {system.get_name()!r} has non-finite {' and '.join(parts)}{after}" if parts else ""

        for system in self.state_systems:
            where = non_finite(system, self.context_of(system, root))
            if where:
                return where
        try:
            t = root.get_time()
            x = root.get_continuous_state_vector().CopyToVector()
            rate = self.diagram.EvalTimeDerivatives(root).CopyToVector()
            ahead = root.Clone()
            h = max(4 * math.ulp(abs(t)), 1e-15)
            while h <= self.current_max_step:
                ahead.SetTime(t + h)
                ahead.SetContinuousState(x + h * rate)
                for system in self.state_systems:
                    where = non_finite(system, system.GetMyContextFromRoot(ahead),
                                       f" at t = {t + h:.9g} s (the state {h:.3g} s ahead by an Euler step)")
                    if where:
                        return where
                h *= 10.0
        except Exception as error:           # noqa: BLE001 - the description must not hide the failure
            return f": looking ahead for non-finite derivatives raised {type(error).__name__}: {error}"
        return ""

    def apply_step_hints(self, t, reports):
        smallest = math.inf
        for report in reports:
            hint = report[2]
            if hint is not None and hint < smallest:
                smallest = hint
        limit = min(self.max_step, max(smallest, self.min_hinted_step))
        if self.guard_systems:
            step, left, settled = self.crossing_step(t, reports)
            if settled and smallest >= CROSSING_HINT_SAME * left:
                limit = min(self.max_step, step)     # the hints see the same crossing, less precisely
            else:
                limit = min(limit, step)
        if limit != self.current_max_step:
            self.integrator.set_maximum_step_size(limit)
            self.current_max_step = limit

    def crossing_step(self, t, reports) -> tuple[float, float, bool]:
        """(step, time left, settled) for the nearest predicted guard crossing (inf, inf, False: none).

        The crossing time comes from a secant through each guard's values at the last two
        step ends (same mode). Far from it the step ends CROSSING_APPROACH of the way there
        (the secant is then refined on a nearer pair); once the predicted crossing is within
        half an isolation window, one step of CROSSING_STEP_WINDOWS windows crosses it, so
        Drake's bisection (which only succeeds when the crossing lies within one window of the
        step start) isolates it at once instead of restarting step after step. A settled
        prediction (``settled_crossings``) ends the step CROSSING_MARGIN estimated errors short
        of the crossing instead, when that is nearer to it.
        """
        window = self.crossing_window
        crossing = CROSSING_STEP_WINDOWS * window      # the step that crosses
        nearest = nearest_step = math.inf      # the time left to the crossing that sets the step
        nearest_settled = False
        settled_crossings = self.settled_crossings
        last_guards = self.last_guards
        index = self.guard_report_index
        for i, (modes, values, _) in enumerate(reports if index is None else [reports[k] for k in index]):
            last = last_guards[i]
            # (time, modes, values, the step end before in the same mode: (time, values) or None)
            if last is None or last[1] != modes or not t > last[0]:
                last_guards[i] = (t, modes, values, None)
                continue
            t_prev, _, values_prev, older = last
            last_guards[i] = (t, modes, values, (t_prev, values_prev))
            dt = t - t_prev
            for name, w in values.items():
                w_prev = values_prev.get(name)
                if w_prev is None or w == 0.0 or (w > 0.0) != (w_prev > 0.0) or abs(w) >= abs(w_prev):
                    continue            # not approaching zero
                left = w * dt / (w_prev - w)
                settled = False
                if left <= 0.5 * window:
                    step = crossing
                else:
                    step = CROSSING_APPROACH * left
                    if crossing > step:        # (max(), as a comparison: the same float)
                        step = crossing
                    w_old = older[1].get(name) if settled_crossings and older is not None else None
                    if w_old is not None and (w_old > 0.0) == (w > 0.0) and abs(w_old) > abs(w_prev):
                        # the secant's error: its distance from inverse quadratic interpolation
                        # through the last three step ends (t as a quadratic in the guard value)
                        t_old = older[0]
                        quadratic = (t_old * w_prev * w / ((w_old - w_prev) * (w_old - w))
                                     + t_prev * w_old * w / ((w_prev - w_old) * (w_prev - w))
                                     + t * w_old * w_prev / ((w - w_old) * (w - w_prev)))
                        error = abs(quadratic - (t + left))
                        margin = max(CROSSING_MARGIN * error, CROSSING_LAND * window)
                        if margin < CROSSING_SETTLED_MARGIN * left:
                            settled = True
                            step = left - margin
                if step < nearest_step:
                    nearest, nearest_step, nearest_settled = left, step, settled
        return nearest_step, nearest, nearest_settled

    def _check_chatter(self, event: ModeEvent):
        if not self.max_events_per_second:
            return
        window = self.recent.setdefault(event.contact, deque())
        window.append(event)
        while window and window[0].t < event.t - self.chatter_window_s:
            window.popleft()
        limit = self.max_events_per_second * self.chatter_window_s
        if len(window) > limit:
            tail = " -> ".join([window[-4].from_mode] + [e.to_mode for e in list(window)[-4:]])
            self.failure = (f"contact {event.contact!r} chatters: {len(window)} mode switches in the "
                            f"{self.chatter_window_s:g} s before t = {event.t:.9g} s (limit "
                            f"{self.max_events_per_second:g} per s); last modes {tail}. Loosen the limit "
                            f"(max_events_per_second), or choose the contact's chatter fallback.")

    def _describe_bad_state(self, root, t) -> str:
        for system in leaf_systems(self.diagram):
            context = system.GetMyContextFromRoot(root)
            if context.num_continuous_states() == 0:
                continue
            x = context.get_continuous_state_vector().CopyToVector()
            bad = np.flatnonzero(~np.isfinite(x))
            if bad.size:
                return (f"state of {system.get_name()!r} became non-finite at t = {t:.9g} s "
                        f"(entries {bad[:6].tolist()}{'...' if bad.size > 6 else ''})")
            bound = self.bounds.get(id(system), math.inf)
            if x.size and np.max(np.abs(x)) > bound:
                i = int(np.argmax(np.abs(x)))
                source = "max_state_abs" if self.max_state_abs is not None else "the default bound"
                return (f"state of {system.get_name()!r} diverged at t = {t:.9g} s: entry {i} = "
                        f"{x[i]:.6g} exceeds {source} {bound:.6g} (pass max_state_abs to change it)")
        return f"state became non-finite or diverged at t = {t:.9g} s"

    def results(self, stats, status, message, fallbacks) -> SimulationResults:
        t = np.asarray(self.times, dtype=float)
        signals: dict[str, np.ndarray] = {}
        for name, rows in self.samples.items():
            width = self.log[name].size()
            data = np.vstack(rows) if rows else np.zeros((0, width))
            signals[name] = data
            columns = _port_columns(self.log[name])
            if columns is not None and len(columns) == width:
                for j, column in enumerate(columns):
                    signals[f"{name}.{column}"] = data[:, j]
        if self.bar is not None:
            self.bar.close()
        return SimulationResults(t=t, signals=signals, events=list(self.events), stats=stats,
                                 status=status, message=message, fallbacks=fallbacks,
                                 modes={k: list(v) for k, v in self.mode_samples.items()})


@with_single_threaded_blas
def simulate(diagram, t_final: float, *, context=None,
             set_initial_conditions: Callable | None = None,
             log: Mapping[str, object] | None = None, log_period: float = 0.0,
             integrator: str = "runge_kutta3", accuracy: float = 1e-8,
             max_step_size: float | None = None, event_accuracy: float | None = None,
             fixed_step: bool = False, max_events_per_second: float | None = 2000.0,
             chatter_window_s: float = 1.0, max_state_abs: float | None = None,
             progress: bool | None = None, raise_on_failure: bool = True,
             step_observer: Callable | None = None, min_hinted_step: float | None = None,
             crossing_prediction: bool = False, settled_crossings: bool = False,
             checkpoint_every: float | None = None, on_checkpoint: Callable | None = None,
             resume_from: SimulationCheckpoint | None = None,
             stop_requested: Callable[[], bool] | None = None) -> SimulationResults:
    """Run ``diagram`` from t = 0 (or the context's time) to ``t_final``.

    Parameters
    ----------
    log:
        ``{label: OutputPort}``. Each port is sampled after every accepted step
        (``log_period = 0``) or no more often than ``log_period`` seconds, and
        always at a mode switch. Ports whose system declares ``output_fields``
        also appear column by column as ``"<label>.<field>"``.
    integrator:
        A Drake scheme name. ``runge_kutta3`` (default) has error control and
        was verified here against references; ``runge_kutta5`` and
        ``bogacki_shampine3`` read stale cached outputs after rejected steps in
        some diagrams (see ARCHITECTURE.md), so test them before use.
    accuracy:
        Integrator target accuracy (absolute, unit weights: scale your states).
    max_step_size:
        Upper bound on a step. Bound it by the shortest interval between
        events you need to see: two zero crossings inside one step are missed.
    event_accuracy:
        Passed to ``context.SetAccuracy``; without it Drake does not isolate
        witness crossings in time. Defaults to ``accuracy``.
    max_events_per_second:
        Chatter guard: more mode switches of one contact within
        ``chatter_window_s`` than this rate allows stops the run.
    max_state_abs:
        Divergence bound on any continuous state entry. Default (None): per
        leaf system, ``1e6 * (1 + max|x0| + t_final * max|xdot0|)`` from the
        initial state and its time derivative, so growth stops the run before
        it overflows to NaN; ``math.inf`` for no bound. A run whose
        derivatives are NaN (a system that does not check them) is stopped
        too, instead of Drake retrying its step forever (the stall guard, and
        the step watch of a step that never ends: see MAX_REJECTIONS_OF_ONE_STEP).
    progress:
        ``None`` shows a tqdm bar on a terminal only; ``True`` always; ``False`` never.
    step_observer:
        Optional ``f(root_context, integrator)`` called after every accepted step
        (profiling: the bench's step breakdown reads the integrator's error estimate).
    min_hinted_step:
        Floor of the maximum step the systems' ``max_step_hint`` may set (s). Default
        50 isolation windows (0.5 x event_accuracy); a lower floor lets the hints walk
        the step down to the crossing itself, so Drake's isolation starts from a step of
        a few windows (the 2-DOF PDC runs use 2 windows: 21-29 % fewer steps at
        accuracy 1e-4 to 1e-3, the same event times).

    crossing_prediction:
        Steer the steps onto each witness crossing (systems with ``guard_values``): a
        secant through the guard's values at the last two steps predicts the crossing,
        the steps land just short of it and one step of two isolation windows crosses
        it, so Drake's bisection isolates it at once (to the same window) instead of
        restarting from each bisection point it reaches short of the crossing.
        Changes only step sizes: every event is still isolated by Drake.
    settled_crossings:
        With ``crossing_prediction``: once a guard's secant prediction has settled (its error,
        estimated from inverse quadratic interpolation through the last three steps, is small),
        end the step a margin short of the crossing instead of CROSSING_APPROACH of the way,
        ignoring the systems' step hints for that crossing (BHA whirl, 1 s: 3 % fewer
        evaluations, the same events within 6e-8 s). Only step sizes change.

    checkpoint_every, on_checkpoint:
        At the first step end at or after every multiple of ``checkpoint_every`` simulated
        seconds, the events pending there are handled (as Drake would at the next step's
        start), ``on_checkpoint(SimulationCheckpoint)`` is called and the integrator restarts
        at the last step's size. Each checkpoint carries the state and only the log since the
        checkpoint before (``first_sample`` / ``first_event`` say where in the run's log it
        starts: the first checkpoint of a run holds the log from t = 0, the first after a resume
        the rows since ``resume_from``), so a caller that saves them appends the new rows, and
        :meth:`SimulationCheckpoint.join` of them all is a checkpoint to resume from; the results
        still hold the whole log. Drake's step-size memory (its ideal next step) cannot be read
        from Python, so the run restarts at every checkpoint whether or not it is resumed: a run
        resumed from a checkpoint gives the same steps, events and state, to the bit, as the
        straight run with the same ``checkpoint_every`` (the straight run, too, goes on in a new
        Simulator and context set from the checkpoint: a ``context`` passed in holds the state
        of the first checkpoint afterwards, not the final one). Against a run without checkpoints the
        steps after each restart differ: Table 6 FEM with rolling, 12 ms, checkpoints every 4 ms:
        the same 4 events within 7.4e-10 s, the final state within 1.1e-7 (accuracy 1e-7); the
        lumped Table 3 (steps at the 0.8 ms cap) the same to the bit.
    resume_from:
        A :class:`SimulationCheckpoint` of this diagram (built the same way; the run's other
        options the same) holding the whole log up to its time (the first checkpoint of a run,
        or ``SimulationCheckpoint.join`` of its checkpoints up to the one to resume from): the run
        continues from it, its log and events included, to ``t_final``.
    stop_requested:
        ``() -> bool`` polled after every step (e.g. a flag a SIGTERM handler sets): when true
        the run ends at that step end with a checkpoint (``on_checkpoint``) and
        ``status = "interrupted"``; resuming it restarts the integrator there once more.

    Ctrl-C returns the results so far with ``status = "interrupted"``.
    """
    t_final = check_positive("t_final", t_final, "s")
    check_nonnegative("log_period", log_period, "s")
    check_positive("accuracy", accuracy)
    if integrator not in INTEGRATORS:
        raise ParameterError(f"integrator = {integrator!r}: must be one of {', '.join(INTEGRATORS)}")
    if max_step_size is not None:
        check_positive("max_step_size", max_step_size, "s")
    if max_events_per_second is not None:
        check_positive("max_events_per_second", max_events_per_second, "1/s")
    if event_accuracy is not None:       # Drake aborts the process on SetAccuracy(0) or NaN
        check_positive("event_accuracy", event_accuracy)
    if min_hinted_step is not None:
        check_positive("min_hinted_step", min_hinted_step, "s")
    if max_state_abs is not None and not max_state_abs > 0:
        raise ParameterError(f"max_state_abs = {max_state_abs!r}: must be > 0 (math.inf: no bound)")
    check_positive("chatter_window_s", chatter_window_s, "s")
    if checkpoint_every is not None:
        check_positive("checkpoint_every", checkpoint_every, "s")
    if resume_from is not None and not resume_from.t < t_final:
        raise ParameterError(f"t_final = {t_final:g} s: the checkpoint is at t = {resume_from.t:g} s, "
                             f"nothing is left to run")
    log = dict(log or {})

    step = max_step_size if max_step_size is not None else max(t_final / 100.0, 1e-6)
    event_accuracy = event_accuracy if event_accuracy is not None else accuracy

    def new_simulator(context=None):
        """A Simulator with its integrator configured (at the start, and at every checkpoint)."""
        simulator = Simulator(diagram, context) if context is not None else Simulator(diagram)
        ResetIntegratorFromFlags(simulator, integrator, step)
        integ = simulator.get_mutable_integrator()
        if fixed_step:
            integ.set_fixed_step_mode(True)
        else:
            integ.set_target_accuracy(accuracy)
        simulator.get_mutable_context().SetAccuracy(event_accuracy)
        return simulator, simulator.get_mutable_context(), integ

    simulator, root, integ = new_simulator(context)
    if set_initial_conditions is not None:
        set_initial_conditions(root)

    # Drake's isolation window is 0.01 * accuracy (s); hinted steps stay above 50 windows.
    monitor = _Monitor(diagram, log, log_period, t_final, max_events_per_second,
                       chatter_window_s, max_state_abs, progress, integrator=integ, max_step=step,
                       min_hinted_step=0.5 * event_accuracy if min_hinted_step is None else min_hinted_step,
                       step_observer=step_observer,
                       crossing_window=0.01 * event_accuracy if crossing_prediction else None,
                       settled_crossings=settled_crossings,
                       t_start=resume_from.t if resume_from is not None else 0.0, stop_requested=stop_requested)
    simulator.set_monitor(monitor)
    wall_start = _time.perf_counter()
    status, message = "completed", ""
    watch = _StepWatch(monitor)

    def restart():
        """The integrator again from the current step end, its first step the last one's size
        (the same whether the run goes on or was resumed from a checkpoint saved here)."""
        monitor.use(root, integ)
        integ.set_maximum_step_size(monitor.current_max_step)
        integ.request_initial_step_size_target(min(monitor.step_before or monitor.current_max_step,
                                                   monitor.current_max_step))
        monitor.paused = True
        try:
            simulator.Initialize(InitializeParams(suppress_initialization_events=True))
        finally:
            monitor.paused = False

    try:
        watch.start()
        if resume_from is None:
            simulator.Initialize()
            monitor.set_bounds(root, t_final)
            monitor.record(root, force=True)
            monitor.last_modes = monitor.modes_now(root)
            monitor.last_time = root.get_time()
            for label, mode in monitor.last_modes.items():
                monitor.mode_samples.setdefault(label, []).append(mode)
        else:
            monitor.restore(root, resume_from)
            restart()
        while True:
            if checkpoint_every is not None:
                monitor.checkpoint_at = checkpoint_every * (math.floor(root.get_time() / checkpoint_every) + 1)
            reached = simulator.AdvanceTo(t_final)
            if reached.reason() != SimulatorStatus.ReturnReason.kReachedTerminationCondition:
                break
            # a checkpoint at this step end: the events pending here handled now (as Drake does
            # at the next step's start; the monitor sees their mode switches after the next step,
            # timed here), then saved, then the integrator restarted
            monitor.paused = True
            try:
                simulator.AdvancePendingEvents()
            finally:
                monitor.paused = False
            before = monitor.previous_stats
            monitor.previous_stats = {**monitor.integrator_stats(),
                                      "wall_time_s": before.get("wall_time_s", 0.0) + _time.perf_counter() - wall_start,
                                      "checkpoints": before.get("checkpoints", 0) + 1}
            wall_start = _time.perf_counter()
            checkpoint = monitor.checkpoint(root, t_final)
            if on_checkpoint is not None:
                on_checkpoint(checkpoint)
            if monitor.stop_seen:
                status = "interrupted"
                message = f"interrupted at t = {root.get_time():.6g} s" + (", checkpoint saved" if on_checkpoint else "")
                break
            # the run goes on from the saved values exactly as a resumed one does: a new Simulator
            # and context set from them (the same Simulator restarted differed from a resumed run
            # in the last bits of the FEM drillstring's first step after the checkpoint, source
            # not found: the context's values and the systems' Python objects are not it)
            simulator, root, integ = new_simulator()
            simulator.set_monitor(monitor)
            _set_context_values(root, checkpoint.context)
            restart()
    except BaseException as error:
        watch.stop()
        if watch.fired is not None:       # StepRetriedWithoutEnd, or what a callback made of it
            status, message = "stopped", monitor.describe_endless_step(root, watch.fired)
        elif isinstance(error, KeyboardInterrupt):
            status, message = "interrupted", f"interrupted by the user at t = {root.get_time():.6g} s"
        elif isinstance(error, NonFiniteError):
            status, message = "stopped", str(error)
        elif isinstance(error, RuntimeError):
            status = "stopped"
            message = monitor.failure or f"simulation failed at t = {root.get_time():.9g} s: {error}"
        else:
            raise
    finally:
        watch.stop()
    wall = _time.perf_counter() - wall_start
    if status == "completed" and (not monitor.times or monitor.times[-1] < root.get_time()):
        monitor.record(root, force=True)
        for label, mode in monitor.modes_now(root).items():
            monitor.mode_samples.setdefault(label, []).append(mode)

    stats = {
        "wall_time_s": wall + monitor.previous_stats.get("wall_time_s", 0.0),
        **monitor.integrator_stats(),
        "t_end": root.get_time(),
        "events": len(monitor.events),
    }
    if checkpoint_every is not None or resume_from is not None:
        stats["checkpoints"] = monitor.previous_stats.get("checkpoints", 0)     # over every session
        stats["resumed_from_s"] = resume_from.t if resume_from is not None else None
    fallbacks = []
    for system in leaf_systems(diagram):
        if isinstance(system, FallbackReport):
            fallbacks.extend(system.get_fallback_report(system.GetMyContextFromRoot(root)))
    results = monitor.results(stats, status, message, fallbacks)
    if status == "stopped" and raise_on_failure:
        raise SimulationError(message, results)
    return results
