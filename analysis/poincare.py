"""Stroboscopic and Poincare sections of any diagram.

    from downhole_dynamics.analysis.poincare import stroboscopic_section, poincare_section
    section = stroboscopic_section(diagram, period=2 * np.pi / omega, n_periods=200, transient_periods=50,
                                   set_initial_conditions=setup, names=("x", "v"))
    section.points            # (n_points, n_states), the continuous state at t0 + k T
    section.plot()["section"]

A stroboscopic section samples the state once per forcing period (the
simulator is advanced to each sampling time exactly, events included). A
Poincare section samples it where ``surface(context)`` (a scalar function of
the diagram's context, written like a witness function) crosses zero in the
chosen direction: a sign change between two accepted steps is located on the
cubic Hermite interpolant of the step (error O(h^4), below the integrator's
own) by bisection on the surface evaluated there. Bound ``max_step_size`` so a
step cannot cross the surface twice. A crossing in the step right after a
reset that moves the state (an impact) is interpolated from the pre-reset
state: put the surface away from the impacts.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

from downhole_dynamics.blas import with_single_threaded_blas
from downhole_dynamics.results import Results
from downhole_dynamics.validation import ParameterError, check_choice, check_integer, check_positive

__all__ = ["stroboscopic_section", "poincare_section", "SectionResults"]

DIRECTIONS = ("positive", "negative", "both")


@dataclasses.dataclass
class SectionResults(Results):
    times: np.ndarray              # s, one per section point
    points: np.ndarray             # (n_points, n_states)
    names: tuple                   # state names (column labels with units, e.g. "x_m")
    kind: str = "stroboscopic"
    period: float | None = None    # s, stroboscopic only

    def column(self, name: str) -> np.ndarray:
        if name not in self.names:
            raise KeyError(f"no state {name!r}; states are {', '.join(self.names)}")
        return self.points[:, self.names.index(name)]

    def tables(self):
        table = {"time_s": self.times}
        table.update({name: self.points[:, i] for i, name in enumerate(self.names)})
        return {"section": table}

    def summary(self):
        return {"kind": self.kind, "points": int(self.times.size), "period_s": self.period}

    def figures(self, x: str | None = None, y: str | None = None):
        import matplotlib.pyplot as plt
        x = x or self.names[0]
        y = y or self.names[1 if len(self.names) > 1 else 0]
        fig, ax = plt.subplots(figsize=(5.5, 4.5))
        ax.plot(self.column(x), self.column(y), ".", ms=2.5, color="k")
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.set_title(f"{self.kind} section, {self.times.size} points")
        ax.grid(alpha=0.3)
        return {"section": fig}


def _simulator(diagram, set_initial_conditions, integrator, accuracy, event_accuracy, max_step_size):
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    if set_initial_conditions is not None:
        set_initial_conditions(root)
    ResetIntegratorFromFlags(simulator, integrator, max_step_size)
    simulator.get_mutable_integrator().set_target_accuracy(check_positive("accuracy", accuracy))
    root.SetAccuracy(event_accuracy if event_accuracy is not None else accuracy)
    simulator.Initialize()
    return simulator, root


def _names(names, n):
    names = tuple(names) if names is not None else tuple(f"x{i}" for i in range(n))
    if len(names) != n:
        raise ParameterError(f"names = {names!r}: give one name per continuous state ({n})")
    return names


@with_single_threaded_blas
def stroboscopic_section(diagram, period: float, n_periods: int, *, set_initial_conditions=None,
                         transient_periods: int = 0, names=None, integrator: str = "runge_kutta5",
                         accuracy: float = 1e-8, event_accuracy: float | None = None,
                         max_step_size: float | None = None, progress: bool | None = None) -> SectionResults:
    """The continuous state at t0 + (transient_periods + k) * period, k = 0 .. n_periods - 1."""
    period = check_positive("period", period, "s")
    n_periods = check_integer("n_periods", n_periods, low=1)
    transient_periods = check_integer("transient_periods", transient_periods, low=0)
    max_step = period / 20.0 if max_step_size is None else check_positive("max_step_size", max_step_size, "s")
    simulator, root = _simulator(diagram, set_initial_conditions, integrator, accuracy, event_accuracy, max_step)
    names = _names(names, root.num_continuous_states())
    t0 = root.get_time()
    from tqdm import tqdm
    times, points = [], []
    for k in tqdm(range(transient_periods + n_periods), desc="section", unit="period", leave=False,
                  disable=None if progress is None else not progress):
        t = t0 + k * period
        if t > root.get_time():
            simulator.AdvanceTo(t)
        if k >= transient_periods:
            times.append(t)
            points.append(root.get_continuous_state_vector().CopyToVector())
    return SectionResults(times=np.array(times), points=np.array(points), names=names, kind="stroboscopic",
                          period=period)


class _CrossingMonitor:
    def __init__(self, diagram, surface, direction, t_sample_from):
        self.diagram = diagram
        self.surface = surface
        self.direction = direction
        self.t_sample_from = t_sample_from
        self.scratch = diagram.CreateDefaultContext()
        self.derivatives = diagram.AllocateTimeDerivatives()
        self.previous = None          # (t, x, f, g)
        self.times, self.points = [], []

    def _evaluate(self, t, x):
        self.scratch.SetTime(t)
        self.scratch.SetContinuousState(x)
        return self.surface(self.scratch)

    def _f(self, context):
        self.diagram.CalcTimeDerivatives(context, self.derivatives)
        return self.derivatives.get_vector().CopyToVector()

    def __call__(self, root):
        from pydrake.systems.framework import EventStatus
        t1 = root.get_time()
        x1 = root.get_continuous_state_vector().CopyToVector()
        self.scratch.SetTimeStateAndParametersFrom(root)
        g1 = self.surface(self.scratch)
        f1 = self._f(self.scratch)
        if self.previous is not None and t1 > self.previous[0]:
            t0, x0, f0, g0 = self.previous
            rising, falling = g0 < 0.0 <= g1, g0 > 0.0 >= g1
            wanted = {"positive": rising, "negative": falling, "both": rising or falling}[self.direction]
            if wanted and t1 >= self.t_sample_from:
                h = t1 - t0

                def state_at(s):
                    # cubic Hermite interpolant on [t0, t1], s in [0, 1]
                    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
                    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
                    return h00 * x0 + h10 * h * f0 + h01 * x1 + h11 * h * f1

                low, high, g_low = 0.0, 1.0, g0
                for _ in range(50):
                    mid = 0.5 * (low + high)
                    g_mid = self._evaluate(t0 + mid * h, state_at(mid))
                    if (g_mid < 0.0) == (g_low < 0.0):
                        low, g_low = mid, g_mid
                    else:
                        high = mid
                    if (high - low) * h < 1e-14 * max(1.0, abs(t1)):
                        break
                s = 0.5 * (low + high)
                self.times.append(t0 + s * h)
                self.points.append(state_at(s))
            self.scratch.SetTimeStateAndParametersFrom(root)
        self.previous = (t1, x1, f1, g1)
        return EventStatus.DidNothing()


@with_single_threaded_blas
def poincare_section(diagram, surface, t_final: float, *, direction: str = "positive", set_initial_conditions=None,
                     transient: float = 0.0, names=None, integrator: str = "runge_kutta5", accuracy: float = 1e-8,
                     event_accuracy: float | None = None, max_step_size: float | None = None) -> SectionResults:
    """States where ``surface(context)`` crosses zero (``direction``: positive = from below)."""
    t_final = check_positive("t_final", t_final, "s")
    check_choice("direction", direction, DIRECTIONS)
    if transient < 0:
        raise ParameterError(f"transient = {transient!r} s: must be >= 0")
    max_step = t_final / 1000.0 if max_step_size is None else check_positive("max_step_size", max_step_size, "s")
    simulator, root = _simulator(diagram, set_initial_conditions, integrator, accuracy, event_accuracy, max_step)
    names = _names(names, root.num_continuous_states())
    t0 = root.get_time()
    monitor = _CrossingMonitor(diagram, surface, direction, t0 + transient)
    simulator.set_monitor(monitor)
    monitor(root)
    simulator.AdvanceTo(t0 + t_final)
    simulator.clear_monitor()
    return SectionResults(times=np.array(monitor.times), points=np.array(monitor.points).reshape(-1, len(names)),
                          names=names, kind="poincare")
