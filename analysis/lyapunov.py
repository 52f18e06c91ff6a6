"""Lyapunov exponents of any diagram: exact tangent dynamics with saltation at events.

    from downhole_dynamics.analysis.lyapunov import lyapunov_spectrum
    result = lyapunov_spectrum(diagram, t_final=500.0, n_exponents=3, transient=10.0,
                               set_initial_conditions=setup, tolerance=0.005)
    result.exponents, result.standard_errors     # 1/s, largest first
    result.plot()["convergence"]                   # running estimates against time

Tangent method (default, ``method="tangent"``)
----------------------------------------------
A Drake Simulator integrates the diagram with error control and event
isolation; after every accepted step (the simulator's monitor) the
variational equation ``dPhi/dt = A(t) Phi``, ``A = df/dx``, is carried over
the same step by classical RK4 on ``n_exponents`` tangent vectors, with the
trajectory inside the step given by the cubic Hermite interpolant of the step's
end states and derivatives (so the tangent error is O(h^4) per unit time,
far below the finite-time spread at the steps error control takes). ``A`` is
taken from the system's own ``jacobian(context)`` when one leaf without inputs
owns every continuous state and gives it (the reference systems do), by AutoDiff
when the whole diagram converts (``diagram.ToAutoDiffXd()``) and by forward
differences of the diagram's time derivatives otherwise; the modes (abstract
state) are those of the step. The step is bounded so that h |eig A| <= 0.3 (and
by the systems' ``max_step_hint``). Every 8 steps and after every event the
vectors are re-orthonormalized (QR; Gram-Schmidt for up to 6 vectors) and
``log R_ii`` accumulated; up to 12 states the RK4 propagators of those steps are
built in one stacked numpy pass.

Cost (bench/bench_lyapunov.py): per accepted step the monitor costs about as much
as Drake's own RK5 step; for Lorenz with the analytic Jacobian ~65 us a step
against ~140 us with AutoDiff and per-step RK4/Householder, the same numbers. The
step count is set by the integrator's accuracy and the h |eig A| bound: accuracy
1e-4 is enough for the tangent (the trajectory is only a shadow; the trace sum
errs by 3e-3 of 13.67).

Hybrid events: saltation matrix
-------------------------------
A mode switch (``get_modes`` of any leaf, as ``diagrams.simulate`` reads
them) between two monitor calls happened at the earlier call's time t_e
(Drake applies the unrestricted update at the start of the next step).
There the tangent vectors are mapped by the saltation matrix. With the
guard g(t, x) = 0 reached from x^- with vector field f^-, the reset
x^+ = R(x^-) and the vector field f^+ after it: a perturbation dx of x^-
reaches the guard at dt = -(grad g . dx) / (grad g . f^- + dg/dt); it is
reset at the shifted time, R(x^- + dx + f^- dt) ~ x^+ + DR (dx + f^- dt),
and is then a dt shorter (or longer) on the flow after the event, -f^+ dt.
Collecting terms::

    S = DR + (f^+ - DR f^-) grad g^T / (grad g . f^- + dg/dt)

which maps the flow direction onto itself (S f^- = f^+). For a velocity
reversal v^+ = -r v^- at a stop g = gap - x, det S = r^2, so each impact
adds 2 ln r to the sum of the exponents (tests/test_lyapunov.py checks this
on a forced impact oscillator and a bouncing ball in closed form).

What the leaf system that switched must provide (the protocols of
:mod:`downhole_dynamics.systems.protocols`, checked with ``isinstance``):

``guard_values(context) -> {name: float}`` (``GuardValues``)
    The values of its active witness functions (the guards); the analysis
    takes their gradients by central differences in the diagram state and
    uses the one closest to zero at t_e. A system that switches modes
    without it is refused (``method="two_trajectory"`` still works).
``event_count(context) -> int`` (``EventCount``; only if a reset can leave the modes unchanged)
    The number of its resets so far (an impact with restitution keeps its
    mode): a change marks an event as a mode switch does.
``event_reset(context) -> (x_plus, jacobian)`` (``EventReset``; optional)
    Its own continuous state after the reset and the reset's Jacobian, both
    for its own states, at the pre-event context. Without it the reset is
    the identity (true of every reset in ``systems/``).

Convergence
-----------
The log-growth is summed in blocks of ``block_time`` (default t_final / 200);
the standard error of each exponent is the spread of 10 batch means (the
blocks so far in 10 equal groups) over sqrt(10). With ``tolerance`` the run
stops once every standard error is below it (after at least ``min_blocks``
blocks).

Two-trajectory method (``method="two_trajectory"``)
----------------------------------------------------
Benettin's method on ``n_exponents + 1`` copies of the diagram ``d0`` apart,
kept as an independent check. Integration error between reference and copies
reads as divergence unless the accuracy is far below ``d0``; measured on
Lorenz with RK3, accuracy 1e-7 and d0 = 1e-8: lambda_1 = 1.18 at T = 110
(+30 %). So it refuses ``accuracy > d0 / 100``.
"""

from __future__ import annotations

import dataclasses
import math
import time as _time

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import EventStatus

from downhole_dynamics.diagrams.simulate import leaf_systems
from downhole_dynamics.systems.protocols import EventCount, EventReset, GuardValues, HybridModes, StepHints
from downhole_dynamics.blas import with_single_threaded_blas
from downhole_dynamics.results import Results
from downhole_dynamics.validation import (ParameterError, check_choice, check_integer, check_nonnegative,
                                          check_positive)

__all__ = ["lyapunov_spectrum", "map_lyapunov_spectrum", "tangent_map", "LyapunovResults", "saltation_matrix",
           "HybridEventError", "VectorField", "state_indices"]

METHODS = ("tangent", "two_trajectory")
JACOBIANS = ("auto", "analytic", "autodiff", "finite_difference")


class HybridEventError(RuntimeError):
    """A mode switch the tangent method cannot linearize (no guard information)."""


def saltation_matrix(reset_jacobian, f_minus, f_plus, guard_gradient, guard_time_derivative: float = 0.0):
    """S = DR + (f+ - DR f-) grad_g^T / (grad_g . f- + dg/dt) (see the module docstring)."""
    DR = np.asarray(reset_jacobian, float)
    f_minus, f_plus, n = (np.asarray(v, float) for v in (f_minus, f_plus, guard_gradient))
    rate = float(n @ f_minus) + float(guard_time_derivative)
    if rate == 0.0:
        raise HybridEventError("the trajectory grazes the guard (grad g . f = 0): the saltation matrix is unbounded")
    return DR + np.outer(f_plus - DR @ f_minus, n) / rate


# --------------------------------------------------------------------------- statistics
class _Accumulator:
    """Sums of log-growth, block means and running estimates (shared by every method)."""

    def __init__(self, k, t_start, block_time, sample_every):
        self.k = k
        self.t_start = t_start
        self.sums = np.zeros(k)
        self.block_time = block_time
        self.block_start_t, self.block_start_sums = t_start, np.zeros(k)
        self.block_means: list[np.ndarray] = []
        self.sample_every = sample_every
        self.next_sample = t_start + sample_every
        self.times: list[float] = []
        self.running: list[np.ndarray] = []

    def add(self, t, log_growth):
        self.sums += log_growth
        if t >= self.next_sample - 1e-12:
            self.times.append(t)
            self.running.append(self.sums / (t - self.t_start))
            self.next_sample = t + self.sample_every
        # blocks end at the first renormalization on or after each multiple of block_time
        if t >= self.t_start + (len(self.block_means) + 1) * self.block_time - 1e-9 * self.block_time:
            self.block_means.append((self.sums - self.block_start_sums) / (t - self.block_start_t))
            self.block_start_t, self.block_start_sums = t, self.sums.copy()

    BATCHES = 10

    def standard_errors(self):
        """Batch-means standard error: the blocks so far regrouped into BATCHES equal batches.

        The log-growth over a window is a random walk plus a bounded term set by where the
        tangent vectors point at its ends; that term makes short-block means scatter like
        1/length and would inflate the error of long runs (a damped oscillator, whose exact
        error falls like 1/T, kept a constant 0.03 with 2 s blocks). Batches that lengthen with
        the run shrink it like 1/T^2."""
        if len(self.block_means) < self.BATCHES:
            return np.full(self.k, np.inf)
        means = np.array(self.block_means)
        batches = np.array([chunk.mean(axis=0) for chunk in np.array_split(means, self.BATCHES)])
        return np.std(batches, axis=0, ddof=1) / math.sqrt(self.BATCHES)

    def converged(self, tolerance, min_blocks):
        return (tolerance is not None and len(self.block_means) >= max(min_blocks, self.BATCHES)
                and bool(np.all(self.standard_errors() < tolerance)))

    def estimates(self, t):
        return self.sums / max(t - self.t_start, 1e-300)


def _qr_step(vectors):
    """Orthonormalize the columns; returns (Q, R, log |diag R|) with diag R >= 0."""
    k = vectors.shape[1]
    if k <= _GRAM_SCHMIDT_UP_TO:
        result = _gram_schmidt(vectors)
        if result is not None:
            return result
    Q, R = np.linalg.qr(vectors)
    signs = np.where(np.diag(R) < 0, -1.0, 1.0)
    Q, R = Q * signs, R * signs[:, None]
    with np.errstate(divide="ignore"):
        growth = np.log(np.diag(R))
    # a vector mapped to zero (a stick reset) has exponent -inf; keep the sums finite
    return Q, R, np.maximum(growth, -745.0)


# numpy's Householder QR costs ~100 us whatever the size (LAPACK workspace queries and
# dispatch); for the few vectors of a spectrum modified Gram-Schmidt, reorthogonalized
# once ("twice is enough", Giraud et al. 2005), costs a tenth and is as accurate
_GRAM_SCHMIDT_UP_TO = 6


def _gram_schmidt(vectors):
    """Modified Gram-Schmidt with one reorthogonalization; None if a column vanishes."""
    Q = np.array(vectors, dtype=float, order="F")
    k = Q.shape[1]
    R = np.zeros((k, k))
    for j in range(k):
        v = Q[:, j]
        for _ in range(2):
            for i in range(j):
                q = Q[:, i]
                c = q @ v
                R[i, j] += c
                v -= c * q
        norm = math.sqrt(v @ v)
        if not norm > 1e-300 or not math.isfinite(norm):
            return None
        R[j, j] = norm
        v /= norm
    return Q, R, np.log(np.diag(R))


@dataclasses.dataclass
class LyapunovResults(Results):
    exponents: np.ndarray          # 1/s (or per iteration for maps), largest first
    standard_errors: np.ndarray    # block standard error of each exponent, same unit
    times: np.ndarray              # times of the running estimates (s, or iterations)
    running: np.ndarray            # (n_times, n_exponents) running estimates
    method: str = "tangent"
    converged: bool = False
    averaging_time: float = 0.0    # s (or iterations) averaged over
    blocks: int = 0
    events: int = 0                # hybrid events crossed with a saltation matrix
    steps: int = 0                 # integrator steps (tangent) or renormalizations (two-trajectory)
    wall_time_s: float = 0.0
    time_unit: str = "s"

    @property
    def renormalizations(self) -> int:
        return self.steps

    def tables(self):
        unit = "per_s" if self.time_unit == "s" else "per_iteration"
        table = {f"time_{self.time_unit}": self.times}
        for k in range(self.running.shape[1]):
            table[f"lambda_{k + 1}_{unit}"] = self.running[:, k]
        return {"running_estimates": table}

    def summary(self):
        return {"method": self.method, "exponents": self.exponents, "standard_errors": self.standard_errors,
                "sum_of_exponents": float(np.sum(self.exponents)), "converged": self.converged,
                "averaging_time": self.averaging_time, "time_unit": self.time_unit, "blocks": self.blocks,
                "events": self.events, "steps": self.steps, "wall_time_s": self.wall_time_s}

    def figures(self):
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(7, 4))
        for k in range(self.running.shape[1]):
            line, = ax.plot(self.times, self.running[:, k], label=f"lambda_{k + 1} = {self.exponents[k]:.4g} "
                            f"+- {self.standard_errors[k]:.2g}")
            ax.axhspan(self.exponents[k] - 2 * self.standard_errors[k], self.exponents[k] + 2 * self.standard_errors[k],
                       color=line.get_color(), alpha=0.15)
        ax.axhline(0.0, color="k", lw=0.7)
        per = "1/s" if self.time_unit == "s" else "1/iteration"
        ax.set_xlabel("time (s)" if self.time_unit == "s" else "iteration")
        ax.set_ylabel(f"running Lyapunov exponent estimate ({per})")
        ax.set_title(f"{self.method}: band = 2 standard errors (10 batches of {self.blocks} blocks)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        return {"convergence": fig}


# --------------------------------------------------------------------------- the vector field
class VectorField:
    """f(t, x) and A = df/dx of a diagram at given modes, on scratch contexts."""

    def __init__(self, diagram, n, jacobian, scale):
        self.diagram = diagram
        self.n = n
        self.scale = scale
        self.derivatives = diagram.AllocateTimeDerivatives()
        self.analytic = None
        self._subcontexts = {}
        if jacobian in ("auto", "analytic"):
            self.analytic = _analytic_jacobian_system(diagram, n)
            if self.analytic is None and jacobian == "analytic":
                raise ParameterError("jacobian = 'analytic': the diagram's continuous state is not all owned by "
                                     "one leaf system without inputs that has a jacobian(context) method; use "
                                     "'autodiff' or 'finite_difference'")
        self.autodiff = None
        if self.analytic is None and jacobian in ("auto", "autodiff"):
            try:
                ad_diagram = diagram.ToAutoDiffXd()
            except (RuntimeError, TypeError) as error:
                if jacobian == "autodiff":
                    raise ParameterError(f"jacobian = 'autodiff': the diagram does not convert to AutoDiffXd "
                                         f"({str(error).splitlines()[0]}); use 'finite_difference'") from None
            else:
                self.autodiff = (ad_diagram, ad_diagram.CreateDefaultContext())
        self.evaluations = 0

    def _subcontext(self, context):
        """The analytic system's context inside ``context`` (looked up once per root context)."""
        entry = self._subcontexts.get(id(context))
        if entry is None or entry[0] is not context:
            entry = (context, self.analytic.GetMyContextFromRoot(context))
            self._subcontexts[id(context)] = entry
        return entry[1]

    def f(self, context):
        self.diagram.CalcTimeDerivatives(context, self.derivatives)
        self.evaluations += 1
        return self.derivatives.get_vector().CopyToVector()

    def at(self, context, t, x):
        context.SetTime(t)
        context.SetContinuousState(x)
        return self.f(context)

    def jacobian(self, context, t, x, f_x=None):
        """A at (t, x) with the modes of ``context`` (left at (t, x)); ``f_x`` = f(t, x) if known.

        Forward differences with steps sqrt(eps) * max(|x_j|, scale_j): relative
        error ~1e-8, n (+1) evaluations (central differences cost 2n and gain nothing
        the exponents can see)."""
        if self.analytic is not None:
            context.SetTime(t)
            context.SetContinuousState(x)
            return self.analytic.jacobian(self._subcontext(context))
        if self.autodiff is not None:
            from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
            ad_diagram, ad_context = self.autodiff
            # the modes of this step and the Context parameters (a swept friction or stiffness)
            if context.num_abstract_states() or context.num_numeric_parameter_groups():
                ad_context.SetTimeStateAndParametersFrom(context)
            ad_context.SetTime(t)
            ad_context.SetContinuousState(InitializeAutoDiff(x).ravel())
            derivatives = ad_diagram.EvalTimeDerivatives(ad_context).CopyToVector()
            self.evaluations += 1
            context.SetTime(t)
            context.SetContinuousState(x)
            return ExtractGradient(derivatives)
        A = np.empty((self.n, self.n))
        if f_x is None:
            f_x = self.at(context, t, x)
        else:
            context.SetTime(t)
            context.SetContinuousState(x)
        # perturbed in place (no vector built); every get_mutable_* call invalidates the caches
        # that depend on the state (a mutable reference kept across evaluations would not)
        for j in range(self.n):
            value = float(x[j])
            h = 1.5e-8 * max(abs(value), self.scale[j])
            context.get_mutable_continuous_state_vector().SetAtIndex(j, value + h)
            A[:, j] = (self.f(context) - f_x) / h
            context.get_mutable_continuous_state_vector().SetAtIndex(j, value)
        return A


def _analytic_jacobian_system(diagram, n):
    """The leaf system whose ``jacobian(context)`` is the whole diagram's df/dx, or None.

    That holds when one leaf owns every continuous state and has no input ports (its
    derivatives then depend on its own context only); in a one-system diagram its states
    are the diagram's in the same order."""
    stateful = [s for s in leaf_systems(diagram) if s.num_continuous_states()]
    if len(stateful) != 1:
        return None
    system = stateful[0]
    if not hasattr(system, "jacobian") or system.num_input_ports() or system.num_continuous_states() != n:
        return None
    return system


def state_indices(diagram, system) -> np.ndarray:
    """Indices of ``system``'s continuous states in the diagram's continuous state vector."""
    context = diagram.CreateDefaultContext()
    n_local = system.num_continuous_states()
    sub = system.GetMyContextFromRoot(context)
    context.SetContinuousState(np.zeros(context.num_continuous_states()))
    sub.SetContinuousState(np.arange(1, n_local + 1, dtype=float))
    full = context.get_continuous_state_vector().CopyToVector()
    indices = np.zeros(n_local, dtype=int)
    for local in range(n_local):
        indices[local] = int(np.flatnonzero(full == local + 1)[0])
    return indices


class _EventLinearizer:
    """Saltation matrix of a mode switch seen between two monitor calls."""

    def __init__(self, diagram, field: VectorField, scale):
        self.diagram = diagram
        self.field = field
        self.scale = scale
        self.mode_systems = [s for s in leaf_systems(diagram)
                             if isinstance(s, (HybridModes, EventCount))]
        self._indices: dict[int, np.ndarray] = {}

    def modes(self, root):
        modes = {}
        for system in self.mode_systems:
            context = system.GetMyContextFromRoot(root)
            if isinstance(system, HybridModes):
                for label, mode in system.get_modes(context).items():
                    modes[(id(system), label)] = mode
            if isinstance(system, EventCount):
                modes[(id(system), "event_count")] = system.event_count(context)
        return modes

    def switched_systems(self, before, after):
        ids = {key[0] for key in after if before.get(key) != after[key]}
        return [s for s in self.mode_systems if id(s) in ids]

    def indices(self, system):
        if id(system) not in self._indices:
            self._indices[id(system)] = state_indices(self.diagram, system)
        return self._indices[id(system)]

    def guard_gradient(self, system, context, t, x):
        """(value, grad_x g, dg/dt) of the active guard of ``system`` closest to zero (its own scale)."""
        sub = system.GetMyContextFromRoot(context)
        context.SetTime(t)
        context.SetContinuousState(x)
        values = system.guard_values(sub)
        if not values:
            raise HybridEventError(f"{system.get_name()!r} switched modes but reports no active guard")
        n = x.size
        gradients = {name: np.empty(n) for name in values}
        xp = np.array(x, float)
        for j in range(n):
            h = 1e-6 * max(abs(x[j]), self.scale[j])
            xp[j] = x[j] + h
            context.SetContinuousState(xp)
            plus = system.guard_values(sub)
            xp[j] = x[j] - h
            context.SetContinuousState(xp)
            minus = system.guard_values(sub)
            xp[j] = x[j]
            for name in values:
                gradients[name][j] = (plus[name] - minus[name]) / (2 * h)
        ht = 1e-6 * max(abs(t), 1.0)
        context.SetContinuousState(x)
        context.SetTime(t + ht)
        later = system.guard_values(sub)
        context.SetTime(t - ht)
        earlier = system.guard_values(sub)
        context.SetTime(t)

        def closeness(name):
            size = np.linalg.norm(gradients[name] * self.scale)
            return abs(values[name]) / size if size > 0 else math.inf

        name = min(values, key=closeness)
        return values[name], gradients[name], (later[name] - earlier[name]) / (2 * ht)

    def saltation(self, before, after, t, x_minus, systems):
        """(S, x_plus) for the switch of ``systems`` at t; ``before``/``after`` are contexts with
        the modes before and after (their time and continuous state are overwritten)."""
        n = x_minus.size
        DR, x_plus = np.eye(n), np.array(x_minus, float)
        for system in systems:
            if isinstance(system, EventReset):
                before.SetTime(t)
                before.SetContinuousState(x_minus)
                local_plus, local_jacobian = system.event_reset(system.GetMyContextFromRoot(before))
                idx = self.indices(system)
                x_plus[idx] = local_plus
                DR[np.ix_(idx, idx)] = local_jacobian
        S = np.eye(n)
        f_minus = self.field.at(before, t, x_minus)
        f_plus = self.field.at(after, t, x_plus)
        for system in systems:
            if not isinstance(system, GuardValues):
                raise HybridEventError(
                    f"{system.get_name()!r} switched modes at t = {t:.9g} s but has no guard_values(context): "
                    f"its saltation matrix is unknown (give it guard_values, or use method='two_trajectory')")
            _, gradient, rate_t = self.guard_gradient(system, before, t, x_minus)
            # several systems switching at once: compose in order (exact when their guards are independent)
            S = saltation_matrix(DR if system is systems[0] else np.eye(n), f_minus, f_plus, gradient, rate_t) @ S
        return S, x_plus


# --------------------------------------------------------------------------- the tangent method
class _TangentMonitor:
    QR_EVERY = 8
    TANGENT_STEP = 0.3
    # up to this many states the RK4 propagators of the steps between two QRs are built as
    # n x n matrices in one stacked numpy pass (a few numpy calls per QR instead of ~16 per
    # step); above it (n^3 per step) RK4 is applied to the k tangent vectors step by step
    BATCH_UP_TO = 12

    def __init__(self, diagram, field, linearizer, basis, accumulator, tolerance, min_blocks, bar):
        self.diagram = diagram
        self.field = field
        self.linearizer = linearizer
        self.Q = basis
        self.acc = accumulator
        self.tolerance = tolerance
        self.min_blocks = min_blocks
        self.bar = bar
        self.previous = diagram.CreateDefaultContext()   # modes of the last monitor call
        self.current = diagram.CreateDefaultContext()
        self.t = None
        self.x = self.fx = self.A = None
        self.modes = None
        self.events = 0
        self.events_since_qr = False
        self.unnormalized_steps = 0
        self.pending = []              # (h, A0, A_mid, A1) of the steps not yet applied to Q
        self.batch = diagram.CreateDefaultContext().num_continuous_states() <= self.BATCH_UP_TO
        self.R_total = None            # product of the R factors, kept by tangent_map()
        self.integrator = self.max_step = self.tangent_limit = None
        self.min_hinted_step = 0.0
        self.hint_systems = [s for s in leaf_systems(diagram) if isinstance(s, StepHints)]
        self.steps = 0
        self.stop = False
        self.error = None

    def _limit_step(self, root, A=None):
        """Keep h |eig(A)| <= TANGENT_STEP (RK4 on the tangent vectors then errs by ~1e-5 of
        their growth per step; A given every few steps) and honour the systems' max_step_hint
        (diagrams.simulate's protocol: approaching an event with shrinking steps makes its
        isolation cost grow with log2(step / window), not its square)."""
        if A is not None:
            rate = float(np.max(np.abs(np.linalg.eigvals(A)))) if np.all(np.isfinite(A)) else 0.0
            self.tangent_limit = self.max_step if rate == 0.0 else min(self.max_step, self.TANGENT_STEP / rate)
        limit = self.tangent_limit
        for system in self.hint_systems:
            hint = system.max_step_hint(system.GetMyContextFromRoot(root))
            if hint is not None:
                limit = min(limit, max(hint, self.min_hinted_step))
        self.integrator.set_maximum_step_size(max(limit, self.min_hinted_step))

    def apply_pending(self):
        """Q <- P_m ... P_1 Q with P_i the RK4 propagator of step i for dPhi/dt = A(t) Phi:
        k1 = A0 Q, k2 = Am (I + h/2 A0) Q = K2 Q, k3 = Am (I + h/2 K2) Q = K3 Q,
        k4 = A1 (I + h K3) Q = K4 Q, so P = I + h/6 (A0 + 2 K2 + 2 K3 + K4): the same
        numbers RK4 on Q gives, up to round-off."""
        if not self.pending:
            return
        h = np.array([step[0] for step in self.pending])[:, None, None]
        A0 = np.array([step[1] for step in self.pending])
        A_mid = np.array([step[2] for step in self.pending])
        A1 = np.array([step[3] for step in self.pending])
        identity = np.eye(A0.shape[1])
        K2 = A_mid @ (identity + 0.5 * h * A0)
        K3 = A_mid @ (identity + 0.5 * h * K2)
        K4 = A1 @ (identity + h * K3)
        propagators = identity + (h / 6.0) * (A0 + 2.0 * (K2 + K3) + K4)
        Q = self.Q
        for propagator in propagators:
            Q = propagator @ Q
        self.Q = Q
        self.pending.clear()

    def start(self, root):
        self.previous.SetTimeStateAndParametersFrom(root)
        self.t = root.get_time()
        self.x = root.get_continuous_state_vector().CopyToVector()
        self.fx = self.field.at(self.previous, self.t, self.x)
        self.A = self.field.jacobian(self.previous, self.t, self.x, self.fx)
        self.modes = self.linearizer.modes(root) if self.linearizer.mode_systems else {}

    def __call__(self, root):
        try:
            return self._step(root, EventStatus)
        except HybridEventError as error:
            self.error = error
            return EventStatus.ReachedTermination(self.diagram, str(error))

    def _step(self, root, EventStatus):
        t1 = root.get_time()
        if t1 <= self.t:
            return EventStatus.DidNothing()
        current = self.current
        current.SetTimeStateAndParametersFrom(root)
        x1 = root.get_continuous_state_vector().CopyToVector()
        t0, x0, f0, A0 = self.t, self.x, self.fx, self.A
        if self.linearizer.mode_systems:
            modes = self.linearizer.modes(root)
            switched = self.linearizer.switched_systems(self.modes, modes) if modes != self.modes else []
            self.modes = modes
            if switched:
                self.apply_pending()
                S, x0 = self.linearizer.saltation(self.previous, current, t0, x0, switched)
                self.Q = S @ self.Q
                self.events += 1
                self.events_since_qr = True
                f0 = self.field.at(current, t0, x0)
                A0 = self.field.jacobian(current, t0, x0, f0)
        h = t1 - t0
        f1 = self.field.at(current, t1, x1)
        # cubic Hermite midpoint of the step
        x_mid = 0.5 * (x0 + x1) + 0.125 * h * (f0 - f1)
        A_mid = self.field.jacobian(current, t0 + 0.5 * h, x_mid)
        A1 = self.field.jacobian(current, t1, x1, f1)
        if self.batch:
            self.pending.append((h, A0, A_mid, A1))
        else:
            Q = self.Q
            k1 = A0 @ Q
            k2 = A_mid @ (Q + 0.5 * h * k1)
            k3 = A_mid @ (Q + 0.5 * h * k2)
            k4 = A1 @ (Q + h * k3)
            self.Q = Q + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        self.unnormalized_steps += 1
        if self.hint_systems and self.unnormalized_steps < self.QR_EVERY and not self.events_since_qr:
            self._limit_step(root)
        # QR every few steps (it costs as much as the RK4 update); the vectors grow by
        # at most exp(|lambda| h) per step, far from overflow or loss of rank over 8 steps
        if self.unnormalized_steps >= self.QR_EVERY or self.events_since_qr:
            self._limit_step(root, A1)
            self.apply_pending()
            self.Q, R, growth = _qr_step(self.Q)
            self.acc.add(t1, growth)
            if self.R_total is not None:
                self.R_total = R @ self.R_total
            self.unnormalized_steps = 0
            self.events_since_qr = False
        self.t, self.x, self.fx, self.A = t1, x1, f1, A1
        self.previous, self.current = current, self.previous
        self.steps += 1
        if self.bar is not None:
            self.bar.update(t1 - t0)
        if self.acc.converged(self.tolerance, self.min_blocks):
            self.stop = True
            return EventStatus.ReachedTermination(self.diagram, "converged")
        return EventStatus.DidNothing()


def _check_common(t_final, transient, tolerance, block_time, min_blocks):
    t_final = check_positive("t_final", t_final, "s")
    transient = check_nonnegative("transient", transient, "s")
    if tolerance is not None:
        check_positive("tolerance", tolerance, "1/s")
    block_time = t_final / 200.0 if block_time is None else check_positive("block_time", block_time, "s")
    if block_time > t_final:
        raise ParameterError(f"block_time = {block_time:g} s: must be <= t_final = {t_final:g} s")
    min_blocks = check_integer("min_blocks", min_blocks, low=10)
    return t_final, transient, block_time, min_blocks


def _configure(simulator, integrator, accuracy, max_step_size, event_accuracy):
    ResetIntegratorFromFlags(simulator, integrator, max_step_size)
    simulator.get_mutable_integrator().set_target_accuracy(accuracy)
    simulator.get_mutable_context().SetAccuracy(event_accuracy if event_accuracy is not None else accuracy)


def _progress_bar(total, progress, desc):
    if progress is False:
        return None
    from tqdm import tqdm
    return tqdm(total=float(total), desc=desc, unit="s sim", disable=None if progress is None else False,
                leave=False, bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} [{elapsed}<{remaining}]")


@with_single_threaded_blas
def lyapunov_spectrum(diagram, t_final: float, *, n_exponents: int = 1, method: str = "tangent",
                      set_initial_conditions=None, transient: float = 0.0, tolerance: float | None = None,
                      block_time: float | None = None, min_blocks: int = 10, integrator: str = "runge_kutta5",
                      accuracy: float = 1e-9, event_accuracy: float | None = None,
                      max_step_size: float | None = None, state_scale=None, jacobian: str = "auto",
                      renormalize_every: float = 0.1, d0: float = 1e-6, progress: bool | None = None,
                      seed: int = 0) -> LyapunovResults:
    """The ``n_exponents`` largest Lyapunov exponents of ``diagram`` (see the module docstring).

    ``transient`` seconds are integrated first and not counted; ``t_final``
    is the longest averaging time after it (the run stops earlier once every
    block standard error is below ``tolerance``). ``max_step_size`` defaults
    to ``block_time``; bound it by the shortest interval between events
    (a step can cross two zero crossings of one witness unseen, a grazing
    impact among them). ``state_scale`` (one positive entry per state)
    sets the finite-difference steps (tangent) or the metric (two-trajectory)
    so metres, radians and rad/s weigh alike. ``renormalize_every`` and ``d0``
    are the two-trajectory method's.
    """
    check_choice("method", method, METHODS)
    check_choice("jacobian", jacobian, JACOBIANS)
    t_final, transient, block_time, min_blocks = _check_common(t_final, transient, tolerance, block_time, min_blocks)
    check_positive("accuracy", accuracy)
    max_step = block_time if max_step_size is None else check_positive("max_step_size", max_step_size, "s")
    if method == "two_trajectory":
        return _two_trajectory(diagram, t_final, n_exponents, set_initial_conditions, transient, tolerance,
                               block_time, min_blocks, integrator, accuracy, event_accuracy, max_step,
                               state_scale, renormalize_every, d0, progress, seed)
    monitor, accumulator, wall = _run_tangent(
        diagram, t_final, n_exponents, set_initial_conditions, transient, tolerance, block_time, min_blocks,
        integrator, accuracy, event_accuracy, max_step, state_scale, jacobian, progress, seed)
    return _results(accumulator, monitor.t, "tangent", tolerance, min_blocks, monitor.events, monitor.steps, wall)


def _run_tangent(diagram, t_final, n_exponents, set_initial_conditions, transient, tolerance, block_time,
                 min_blocks, integrator, accuracy, event_accuracy, max_step, state_scale, jacobian, progress, seed,
                 basis=None, keep_map=False):
    wall = _time.perf_counter()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    if set_initial_conditions is not None:
        set_initial_conditions(root)
    _configure(simulator, integrator, accuracy, max_step, event_accuracy)
    n = root.num_continuous_states()
    k = check_integer("n_exponents", n_exponents, low=1, high=n)
    scale = _scale_of(state_scale, n)
    simulator.Initialize()
    t0 = root.get_time()
    if transient > 0:
        simulator.AdvanceTo(t0 + transient)
    field = VectorField(diagram, n, jacobian, scale)
    linearizer = _EventLinearizer(diagram, field, scale)
    if basis is None:
        basis, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((n, k)))
    t_start = root.get_time()
    accumulator = _Accumulator(k, t_start, block_time, sample_every=min(block_time / 5.0, t_final / 200.0))
    bar = _progress_bar(t_final, progress, "Lyapunov (tangent)")
    monitor = _TangentMonitor(diagram, field, linearizer, basis, accumulator, tolerance, min_blocks, bar)
    if keep_map:
        monitor.R_total = np.eye(k)
    monitor.integrator, monitor.max_step = simulator.get_mutable_integrator(), max_step
    monitor.min_hinted_step = 0.5 * (event_accuracy if event_accuracy is not None else accuracy)
    monitor.start(root)
    monitor._limit_step(root, monitor.A)
    simulator.set_monitor(monitor)
    try:
        simulator.AdvanceTo(t_start + t_final)
    except RuntimeError:
        if monitor.error is not None:
            raise monitor.error from None
        if not monitor.stop:
            raise
    finally:
        if bar is not None:
            bar.close()
        simulator.clear_monitor()
    if monitor.error is not None:
        raise monitor.error
    if monitor.unnormalized_steps:   # count the growth of the last steps too
        monitor.apply_pending()
        monitor.Q, R, growth = _qr_step(monitor.Q)
        if keep_map:
            monitor.R_total = R @ monitor.R_total
        accumulator.add(monitor.t, growth)
    monitor.final_state = root.get_continuous_state_vector().CopyToVector()
    return monitor, accumulator, _time.perf_counter() - wall


@with_single_threaded_blas
def tangent_map(diagram, t_final: float, *, set_initial_conditions=None, integrator: str = "runge_kutta5",
                accuracy: float = 1e-9, event_accuracy: float | None = None, max_step_size: float | None = None,
                state_scale=None, jacobian: str = "auto"):
    """(x(t_final), Phi): the final state and the state-transition matrix dx(t_final)/dx(0) of the
    hybrid flow from the initial conditions, saltation matrices included.

    Over one period of a periodic orbit Phi is its monodromy matrix (Floquet multipliers = eigenvalues).
    """
    check_choice("jacobian", jacobian, JACOBIANS)
    t_final = check_positive("t_final", t_final, "s")
    max_step = t_final / 20.0 if max_step_size is None else check_positive("max_step_size", max_step_size, "s")
    n = diagram.CreateDefaultContext().num_continuous_states()
    monitor, _, _ = _run_tangent(diagram, t_final, n, set_initial_conditions, 0.0, None, t_final, 2,
                                 integrator, accuracy, event_accuracy, max_step, state_scale, jacobian, False, 0,
                                 basis=np.eye(n), keep_map=True)
    return monitor.final_state, monitor.Q @ monitor.R_total


def _scale_of(state_scale, n):
    scale = np.ones(n) if state_scale is None else np.asarray(state_scale, float)
    if scale.shape != (n,) or np.any(~np.isfinite(scale)) or np.any(scale <= 0):
        raise ParameterError(f"state_scale = {state_scale!r}: expected {n} positive entries")
    return scale


def _results(acc: _Accumulator, t_end, method, tolerance, min_blocks, events, steps, wall, time_unit="s"):
    estimates = acc.estimates(t_end)
    errors = acc.standard_errors()
    running = np.array(acc.running) if acc.running else estimates[None, :]
    times = np.array(acc.times) if acc.times else np.array([t_end])
    order = np.argsort(-estimates)
    return LyapunovResults(exponents=estimates[order], standard_errors=errors[order], times=times,
                           running=running[:, order], method=method,
                           converged=acc.converged(tolerance, min_blocks) if tolerance is not None else False,
                           averaging_time=t_end - acc.t_start, blocks=len(acc.block_means), events=events,
                           steps=steps, wall_time_s=wall, time_unit=time_unit)


# --------------------------------------------------------------------------- the two-trajectory check
def _two_trajectory(diagram, t_final, n_exponents, set_initial_conditions, transient, tolerance, block_time,
                    min_blocks, integrator, accuracy, event_accuracy, max_step, state_scale, renormalize_every,
                    d0, progress, seed):
    tau = check_positive("renormalize_every", renormalize_every, "s")
    check_positive("d0", d0)
    if accuracy > d0 / 100.0 * (1 + 1e-9):
        raise ParameterError(f"accuracy = {accuracy:g}: the two-trajectory method needs accuracy <= d0 / 100 "
                             f"= {d0 / 100:g} (integration error between the copies reads as divergence); "
                             f"lower accuracy or raise d0")
    wall = _time.perf_counter()

    def new_simulator():
        simulator = Simulator(diagram)
        if set_initial_conditions is not None:
            set_initial_conditions(simulator.get_mutable_context())
        _configure(simulator, integrator, accuracy, min(max_step, tau), event_accuracy)
        simulator.Initialize()
        return simulator

    reference = new_simulator()
    n = reference.get_context().num_continuous_states()
    k = check_integer("n_exponents", n_exponents, low=1, high=n)
    scale = _scale_of(state_scale, n)
    t = reference.get_context().get_time()
    if transient > 0:
        reference.AdvanceTo(t + transient)
    copies = [new_simulator() for _ in range(k)]

    def reset_copies(directions):
        ref_context = reference.get_context()
        x_ref = ref_context.get_continuous_state_vector().CopyToVector()
        for sim, direction in zip(copies, directions.T):
            context = sim.get_mutable_context()
            context.SetTimeStateAndParametersFrom(ref_context)
            context.SetContinuousState(x_ref + d0 * scale * direction)
            sim.Initialize()

    rng = np.random.default_rng(seed)
    basis, _ = np.linalg.qr(rng.standard_normal((n, k)))
    reset_copies(basis)
    t_start = reference.get_context().get_time()
    acc = _Accumulator(k, t_start, block_time, sample_every=min(block_time / 5.0, t_final / 200.0))
    bar = _progress_bar(t_final, progress, "Lyapunov (two trajectories)")
    steps, t = 0, t_start
    try:
        while t < t_start + t_final - 1e-12 and not acc.converged(tolerance, min_blocks):
            t_next = min(t + tau, t_start + t_final)
            reference.AdvanceTo(t_next)
            for sim in copies:
                sim.AdvanceTo(t_next)
            x_ref = reference.get_context().get_continuous_state_vector().CopyToVector()
            separation = np.column_stack([(sim.get_context().get_continuous_state_vector().CopyToVector() - x_ref)
                                          / scale for sim in copies]) / d0
            Q, _, growth = _qr_step(separation)
            acc.add(t_next, growth)
            if bar is not None:
                bar.update(t_next - t)
            t = t_next
            steps += 1
            reset_copies(Q)
    finally:
        if bar is not None:
            bar.close()
    return _results(acc, t, "two_trajectory", tolerance, min_blocks, 0, steps, _time.perf_counter() - wall)


# --------------------------------------------------------------------------- maps
@with_single_threaded_blas
def map_lyapunov_spectrum(step, jacobian, x0, n_iterations: int, *, n_exponents: int | None = None,
                          transient: int = 0, tolerance: float | None = None, block_iterations: int | None = None,
                          min_blocks: int = 10, seed: int = 0) -> LyapunovResults:
    """Lyapunov exponents (per iteration) of the map ``x -> step(x)`` with Jacobian ``jacobian(x)``.

    For a stroboscopic or Poincare map of a flow, divide by the period.
    """
    n_iterations = check_integer("n_iterations", n_iterations, low=2)
    transient = check_integer("transient", transient, low=0)
    x = np.asarray(x0, float).copy()
    n = x.size
    k = check_integer("n_exponents", n if n_exponents is None else n_exponents, low=1, high=n)
    block = n_iterations // 200 if block_iterations is None else check_integer("block_iterations",
                                                                               block_iterations, low=1)
    block = max(block, 1)
    if tolerance is not None:
        check_positive("tolerance", tolerance)
    wall = _time.perf_counter()
    for _ in range(transient):
        x = step(x)
    Q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((n, k)))
    acc = _Accumulator(k, 0, block, sample_every=max(1, min(block // 5, n_iterations // 200)))
    i = 0
    while i < n_iterations and not acc.converged(tolerance, min_blocks):
        Q, _, growth = _qr_step(np.asarray(jacobian(x), float) @ Q)
        x = step(x)
        i += 1
        acc.add(i, growth)
    return _results(acc, i, "tangent (map)", tolerance, min_blocks, 0, i, _time.perf_counter() - wall,
                    time_unit="iteration")
