"""simulate(): event times, event log, NaN stop, chatter guard, named logging.

A bouncing ball is the reference hybrid system: its impact times are known in
closed form, t_k = t_1 (1 + 2 e + 2 e^2 + ... + 2 e^(k-1)), t_1 = sqrt(2 h / g).
"""

import _thread
import contextlib
import math
import re
import signal
import threading

import numpy as np
import pytest
from pydrake.common.value import Value
from pydrake.systems.framework import (DiagramBuilder, LeafSystem, UnrestrictedUpdateEvent,
                                       WitnessFunctionDirection)

from downhole_dynamics.diagrams.simulate import SimulationError, simulate
from downhole_dynamics.guards import require_finite

G = 9.81


class Ball(LeafSystem):
    output_fields = {"state": ("height", "velocity")}
    MODES = ("falling", "rising")

    def __init__(self, restitution=0.8, gravity=G):
        super().__init__()
        self.restitution = restitution
        self.gravity = gravity
        self.DeclareContinuousState(1, 1, 0)
        self.mode_index = self.DeclareAbstractState(Value(0))
        self.DeclareVectorOutputPort("state", 2, self._calc_state,
                                     prerequisites_of_calc={self.xc_ticket()})
        self._impact = self.MakeWitnessFunction(
            "impact", WitnessFunctionDirection.kPositiveThenNonPositive,
            lambda c: c.get_continuous_state_vector()[0], UnrestrictedUpdateEvent(self._bounce))
        self._apex = self.MakeWitnessFunction(
            "apex", WitnessFunctionDirection.kPositiveThenNonPositive,
            lambda c: c.get_continuous_state_vector()[1], UnrestrictedUpdateEvent(self._fall))

    def DoGetWitnessFunctions(self, context):
        return [self._impact, self._apex]

    def _bounce(self, context, event, state):
        height, velocity = context.get_continuous_state_vector().CopyToVector()
        state.get_mutable_continuous_state().get_mutable_vector().SetFromVector(
            [0.0, -self.restitution * velocity])
        state.get_mutable_abstract_state(self.mode_index).set_value(1)

    def _fall(self, context, event, state):
        state.get_mutable_abstract_state(self.mode_index).set_value(0)

    def get_modes(self, context):
        return {"ball": self.MODES[context.get_abstract_state(self.mode_index).get_value()]}

    def DoCalcTimeDerivatives(self, context, derivatives):
        _, velocity = context.get_continuous_state_vector().CopyToVector()
        xdot = np.array([velocity, -self.gravity])
        require_finite(self, context, xdot)
        derivatives.get_mutable_vector().SetFromVector(xdot)

    def _calc_state(self, context, output):
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector())


def build(restitution=0.8, gravity=G):
    builder = DiagramBuilder()
    ball = builder.AddSystem(Ball(restitution, gravity))
    ball.set_name("ball")
    return builder.Build(), ball


def set_height(ball, height):
    def setup(root):
        ball.GetMyContextFromRoot(root).SetContinuousState([height, 0.0])
    return setup


def impact_times(height, restitution, count):
    t1 = math.sqrt(2 * height / G)
    times, t, flight = [], t1, 2 * restitution * t1
    for _ in range(count):
        times.append(t)
        t += flight
        flight *= restitution
    return np.array(times)


def test_impact_times_match_closed_form():
    diagram, ball = build()
    res = simulate(diagram, 2.5, set_initial_conditions=set_height(ball, 1.0), accuracy=1e-10,
                   max_step_size=0.05, log={"ball": ball.get_output_port(0)})
    impacts = [e.t for e in res.events if e.to_mode == "rising"]
    expected = impact_times(1.0, 0.8, len(impacts))
    assert len(impacts) >= 4
    # event isolation window is ~0.01 * accuracy; integration error accumulates over
    # bounces, so 1e-8 s is a bound the closed form and the tolerances justify.
    np.testing.assert_allclose(impacts, expected, atol=1e-8, rtol=0)
    # apex events lie halfway between impacts
    apexes = [e.t for e in res.events if e.to_mode == "falling"]
    np.testing.assert_allclose(apexes[:3], 0.5 * (expected[:3] + expected[1:4]), atol=1e-8)


def test_named_columns_and_energy_decay_per_bounce():
    diagram, ball = build()
    res = simulate(diagram, 2.0, set_initial_conditions=set_height(ball, 1.0), accuracy=1e-10,
                   max_step_size=0.05, log={"ball": ball.get_output_port(0)})
    assert res["ball"].shape == (res.t.size, 2)
    np.testing.assert_array_equal(res["ball.height"], res["ball"][:, 0])
    # apex heights fall by e^2 per bounce
    energy = 0.5 * res["ball.velocity"] ** 2 + G * res["ball.height"]
    assert np.all(np.diff(energy) <= 1e-9)
    assert res.mode_of("ball").size == res.t.size


def test_results_save_signals_events_summary_and_a_figure(tmp_path):
    import csv
    import json
    diagram, ball = build()
    res = simulate(diagram, 1.0, set_initial_conditions=set_height(ball, 1.0), accuracy=1e-10,
                   max_step_size=0.05, log={"ball": ball.get_output_port(0)}, log_period=0.01)
    written = res.save(tmp_path)
    assert set(written) == {"signals.csv", "events.csv", "summary.json", "signals.png"}
    rows = list(csv.DictReader(open(written["signals.csv"])))
    assert list(rows[0]) == ["t_s", "ball.height", "ball.velocity", "mode.ball"] and len(rows) == res.t.size
    # the CSV holds the logged numbers exactly (repr precision) and the mode per sample
    np.testing.assert_array_equal([float(r["ball.height"]) for r in rows], res["ball.height"])
    assert [r["mode.ball"] for r in rows] == list(res.mode_of("ball"))
    events = list(csv.DictReader(open(written["events.csv"])))
    assert [float(e["t_s"]) for e in events] == [e.t for e in res.events]
    assert events[0]["to_mode"] == "rising"       # the first impact, at sqrt(2 h / g) = 0.4515 s
    summary = json.loads(written["summary.json"].read_text())
    assert summary["status"] == "completed" and summary["events"] == len(res.events)
    assert summary["derivative_evaluations"] == res.stats["derivative_evaluations"]


def test_nan_stops_with_time_and_system():
    diagram, ball = build(gravity=float("nan"))
    with pytest.raises(SimulationError, match=r"'ball': non-finite time derivatives at t = 0 s"):
        simulate(diagram, 1.0, set_initial_conditions=set_height(ball, 1.0), max_step_size=0.01)


def test_chatter_guard_names_contact_and_time():
    # restitution 0.5: impacts accumulate at t* = t1 (1 + 2 e / (1 - e)) = 3 t1; infinitely many
    diagram, ball = build(restitution=0.5)
    t_star = 3 * math.sqrt(2 / G)
    with pytest.raises(SimulationError, match=r"contact 'ball' chatters") as info:
        simulate(diagram, 2 * t_star, set_initial_conditions=set_height(ball, 1.0), accuracy=1e-12,
                 max_step_size=0.01, max_events_per_second=50)
    assert info.value.results.events[-1].t < t_star + 1e-6


def test_bad_arguments_are_refused_before_running():
    diagram, ball = build()
    from downhole_dynamics.validation import ParameterError
    with pytest.raises(ParameterError, match="t_final = -1 s"):
        simulate(diagram, -1.0)
    with pytest.raises(ParameterError, match="integrator = 'rk99'"):
        simulate(diagram, 1.0, integrator="rk99")


class Unchecked(LeafSystem):
    """A user-written system that does not call require_finite: xdot = rate * x, NaN from t_nan on."""

    def __init__(self, rate=0.0, t_nan=math.inf):
        super().__init__()
        self.rate, self.t_nan = rate, t_nan
        self.DeclareContinuousState(1)

    def DoCalcTimeDerivatives(self, context, derivatives):
        x = context.get_continuous_state_vector()[0]
        value = math.nan if context.get_time() >= self.t_nan else self.rate * x
        derivatives.get_mutable_vector().SetFromVector(np.array([value]))


def run_unchecked(t_final, **options):
    builder = DiagramBuilder()
    system = builder.AddSystem(Unchecked(**{k: options.pop(k) for k in ("rate", "t_nan") if k in options}))
    system.set_name("user_system")
    diagram = builder.Build()
    return simulate(diagram, t_final, raise_on_failure=False, max_step_size=0.01,
                    set_initial_conditions=lambda root: system.GetMyContextFromRoot(root).SetContinuousState([1.0]),
                    **options)


def test_growth_stops_at_the_default_bound_before_it_overflows():
    # x = exp(20 t) from x0 = 1, xdot0 = 20: the default bound is 1e6 (1 + 1 + 2 s x 20) = 4.2e7, crossed
    # at t* = ln(4.2e7) / 20 = 0.8774 s; the monitor sees it at the end of that step (<= 10 ms later)
    res = run_unchecked(2.0, rate=20.0)
    assert res.status == "stopped" and "exceeds the default bound 4.2e+07" in res.message
    t_star = math.log(4.2e7) / 20.0
    assert t_star <= res.stats["t_end"] <= t_star + 0.01
    # the bound is overridable: 1e3 stops at ln(1e3) / 20 = 0.345 s; math.inf lets a short run finish
    res = run_unchecked(2.0, rate=20.0, max_state_abs=1e3)
    assert "exceeds max_state_abs 1000" in res.message
    assert math.log(1e3) / 20 <= res.stats["t_end"] <= math.log(1e3) / 20 + 0.01
    res = run_unchecked(0.5, rate=20.0, max_state_abs=math.inf)
    assert res.status == "completed" and res.stats["t_end"] == pytest.approx(0.5)


@pytest.mark.parametrize("t_nan, message", [
    (0.0, r"'user_system': non-finite initial state or time derivatives at t = 0 s"),
    (0.5, r"no progress at t = 0.5 s \(2000 steps\): 'user_system' has non-finite time derivatives "
          r"\(entries \[0\]\) at t = 0.5 s .*require_finite"),
])
def test_a_system_returning_nan_stops_instead_of_hanging(t_nan, message):
    # without the guard Drake retries the step forever (measured: millions of evaluations at one time)
    res = run_unchecked(1.0, rate=-1.0, t_nan=t_nan)
    assert res.status == "stopped"
    assert re.search(message, res.message), res.message
    assert res.stats["t_end"] == pytest.approx(t_nan, abs=1e-9)
    assert res.t.size < 1000                    # the 2000 stalled steps added no samples


class GuardedBall(Ball):
    """The ball with its witness values offered to simulate()'s crossing prediction."""

    def guard_values(self, context):
        height, velocity = context.get_continuous_state_vector().CopyToVector()
        return {"impact": height, "apex": velocity}


@pytest.mark.parametrize("settled", [False, True])
def test_crossing_prediction_keeps_the_closed_form_impact_times(settled):
    # Steering the steps onto the predicted crossings (and, settled, ending them a margin short of
    # a crossing whose secant prediction agrees with inverse quadratic interpolation) changes the
    # step sizes only: Drake still isolates each impact, so the closed-form times hold to the
    # same 1e-8 s as with Drake's own steps (test_impact_times_match_closed_form).
    builder = DiagramBuilder()
    ball = builder.AddSystem(GuardedBall())
    ball.set_name("ball")
    diagram = builder.Build()
    options = dict(set_initial_conditions=set_height(ball, 1.0), accuracy=1e-10, max_step_size=0.05,
                   crossing_prediction=True)
    res = simulate(diagram, 2.5, settled_crossings=settled, **options)
    impacts = [e.t for e in res.events if e.to_mode == "rising"]
    assert len(impacts) >= 4
    np.testing.assert_allclose(impacts, impact_times(1.0, 0.8, len(impacts)), atol=1e-8, rtol=0)
    if settled:
        # the parabola's secant settles as the impact nears: the approach takes no more steps
        plain = simulate(diagram, 2.5, settled_crossings=False, **options)
        assert res.stats["steps"] <= plain.stats["steps"]


class Jumper(LeafSystem):
    """xdot = 0 for ``size`` states, set to ``value`` by an unrestricted update at t = ``at``."""

    def __init__(self, size, at, value):
        super().__init__()
        self.value = value
        self.DeclareContinuousState(size)
        self.DeclarePeriodicUnrestrictedUpdateEvent(100.0, at, self._jump)

    def DoCalcTimeDerivatives(self, context, derivatives):
        derivatives.get_mutable_vector().SetFromVector(np.zeros(self.num_continuous_states()))

    def _jump(self, context, state):
        x = state.get_mutable_continuous_state().get_mutable_vector()
        x.SetFromVector(np.full(self.num_continuous_states(), self.value))


@pytest.mark.parametrize("size", [3, 40])
def test_a_state_set_by_an_event_is_checked_at_the_next_step_end(size):
    # the state check reads each leaf's state through a view kept from the first step (Drake writes
    # the state in place): a state an event sets, not the integrator, is still the one checked; the
    # update applies at the start of the step after t = 0.5 s, seen at that step's end (max 10 ms)
    builder = DiagramBuilder()
    # (a NaN set by an event: test_a_nan_set_by_a_reset_stops_instead_of_hanging)
    builder.AddSystem(Jumper(size, 0.5, 1e9)).set_name("jumper")
    res = simulate(builder.Build(), 1.0, max_step_size=0.01, max_state_abs=1e3, raise_on_failure=False)
    assert res.status == "stopped"
    assert "'jumper' diverged" in res.message and "exceeds max_state_abs 1000" in res.message, res.message
    assert 0.5 <= res.stats["t_end"] <= 0.5 + 0.01 + 1e-12


@contextlib.contextmanager
def ctrl_c_after(seconds):
    """Ctrl-C (simulate returns status "interrupted") if the block runs longer than ``seconds``
    (wall clock): a run that would hang makes its test fail instead of hanging the suite."""
    timer = threading.Timer(seconds, _thread.interrupt_main)
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


class NaNBounce(Ball):
    """The ball whose impact reset writes NaN into its height: its derivatives (v, -g) stay finite,
    so require_finite does not see it; the step after the reset has a NaN error estimate."""

    def _bounce(self, context, event, state):
        height, velocity = context.get_continuous_state_vector().CopyToVector()
        state.get_mutable_continuous_state().get_mutable_vector().SetFromVector(
            [math.nan, -self.restitution * velocity])
        state.get_mutable_abstract_state(self.mode_index).set_value(1)


def test_a_nan_set_by_a_reset_stops_instead_of_hanging():
    # Drake retries the step after the reset without end (its error estimate is NaN: it shrinks the
    # step tenfold, without its minimum-step check, to zero) and never calls the monitor: the step
    # watch stops it after 2000 rejections, naming the step's start (the impact, sqrt(2 h / g))
    builder = DiagramBuilder()
    ball = builder.AddSystem(NaNBounce())
    ball.set_name("ball")
    with ctrl_c_after(60.0):
        with pytest.raises(SimulationError, match=r"rejected its step from t = .* times without end .*: "
                                                  r"'ball' has non-finite state \(entries \[0\]\)") as info:
            simulate(builder.Build(), 1.0, set_initial_conditions=set_height(ball, 1.0), accuracy=1e-10,
                     max_step_size=0.05)
    t_step = float(re.search(r"from t = (\S+) s", str(info.value)).group(1))
    assert t_step == pytest.approx(math.sqrt(2 / G), abs=1e-8)     # the isolated impact (1e-8 s as above)
    assert info.value.results.status == "stopped"
    # the watch's timer and handler are gone with the run
    assert signal.getitimer(signal.ITIMER_VIRTUAL) == (0.0, 0.0)
    assert signal.getsignal(signal.SIGVTALRM) == signal.SIG_DFL


class TurnsNaN(LeafSystem):
    """xdot = -x until an event at ``at`` turns a flag on; NaN after (no require_finite: a user's system)."""

    def __init__(self, at):
        super().__init__()
        self.DeclareContinuousState(1)
        self.flag = self.DeclareAbstractState(Value(False))
        self.DeclarePeriodicUnrestrictedUpdateEvent(100.0, at, self._turn)

    def _turn(self, context, state):
        state.get_mutable_abstract_state(self.flag).set_value(True)

    def DoCalcTimeDerivatives(self, context, derivatives):
        x = context.get_continuous_state_vector()[0]
        value = math.nan if context.get_abstract_state(self.flag).get_value() else -x
        derivatives.get_mutable_vector().SetFromVector(np.array([value]))


@pytest.mark.parametrize("integrator", ["runge_kutta3", "runge_kutta5"])     # simulate's default, the drillstrings'
def test_derivatives_an_event_makes_nan_stop_instead_of_hanging(integrator):
    # the state stays finite; the derivatives are NaN from the step start on (the event at 0.5 s):
    # the same endless retry, stopped by the step watch with the time and the system
    builder = DiagramBuilder()
    builder.AddSystem(TurnsNaN(0.5)).set_name("user_system")
    with ctrl_c_after(60.0):
        res = simulate(builder.Build(), 1.0, max_step_size=0.01, raise_on_failure=False, integrator=integrator,
                       set_initial_conditions=lambda root: root.SetContinuousState([1.0]))
    assert res.status == "stopped", res.message
    assert re.search(r"rejected its step from t = 0.5 s \d+ times without end .*: 'user_system' has "
                     r"non-finite .*time derivatives \(entries \[0\]\)", res.message), res.message
