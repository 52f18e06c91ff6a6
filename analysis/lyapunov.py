"""Lyapunov exponents of any diagram (Benettin's method with Gram-Schmidt).

    from downhole_dynamics.analysis.lyapunov import lyapunov_spectrum
    result = lyapunov_spectrum(diagram, t_final=50.0, n_exponents=2, renormalize_every=0.1,
                               set_initial_conditions=setup, state_scale=scales)
    result.exponents          # 1/s, largest first
    result.plot()             # running estimates against time

The diagram is integrated ``n_exponents + 1`` times side by side: a
reference trajectory and perturbed copies ``d0`` away in scaled state space.
Every ``renormalize_every`` seconds the separations are orthonormalized (QR),
their log growth accumulated, and the copies reset onto the reference along
the orthonormal directions. Each copy also takes the reference's discrete
and abstract state (hybrid modes) at each reset, so the method works on our
hybrid diagrams as long as separations stay small between resets.

``state_scale`` divides each continuous state before distances are
measured, so metres, radians and rad/s weigh alike (Drake's accuracy is
absolute, see simulate()). This is a finite-time estimate: run long enough
for the running estimate to settle (``result.plot()`` shows it).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

from downhole_dynamics.blas import with_single_threaded_blas
from downhole_dynamics.validation import ParameterError, check_integer, check_positive

__all__ = ["lyapunov_spectrum", "LyapunovResults"]


@dataclasses.dataclass
class LyapunovResults:
    exponents: np.ndarray          # 1/s, largest first
    times: np.ndarray              # renormalization times, s
    running: np.ndarray            # (n_times, n_exponents) running estimates
    renormalizations: int

    def plot(self, ax=None):
        import matplotlib.pyplot as plt
        if ax is None:
            _, ax = plt.subplots(figsize=(7, 4))
        for k in range(self.running.shape[1]):
            ax.plot(self.times, self.running[:, k], label=f"lambda_{k + 1}")
        ax.axhline(0.0, color="k", lw=0.7)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("running Lyapunov exponent estimate (1/s)")
        ax.legend()
        ax.grid(alpha=0.3)
        return ax


@with_single_threaded_blas
def lyapunov_spectrum(diagram, t_final: float, *, n_exponents: int = 1, renormalize_every: float = 0.1,
                      d0: float = 1e-8, set_initial_conditions=None, state_scale=None,
                      integrator: str = "runge_kutta3", accuracy: float = 1e-10,
                      max_step_size: float | None = None, transient: float = 0.0,
                      progress: bool | None = None) -> LyapunovResults:
    """The ``n_exponents`` largest Lyapunov exponents of ``diagram`` (see module docstring).

    ``transient`` seconds are integrated first and not counted.
    """
    t_final = check_positive("t_final", t_final, "s")
    tau = check_positive("renormalize_every", renormalize_every, "s")
    check_positive("d0", d0)
    transient = float(transient)
    if transient < 0:
        raise ParameterError(f"transient = {transient:g} s: must be >= 0")

    def new_simulator():
        simulator = Simulator(diagram)
        context = simulator.get_mutable_context()
        if set_initial_conditions is not None:
            set_initial_conditions(context)
        ResetIntegratorFromFlags(simulator, integrator, max_step_size or tau)
        simulator.get_mutable_integrator().set_target_accuracy(accuracy)
        context.SetAccuracy(accuracy)
        simulator.Initialize()
        return simulator

    reference = new_simulator()
    x0 = reference.get_context().get_continuous_state_vector().CopyToVector()
    n = x0.size
    k = check_integer("n_exponents", n_exponents, low=1, high=n)
    scale = np.ones(n) if state_scale is None else np.asarray(state_scale, float)
    if scale.shape != (n,) or np.any(scale <= 0):
        raise ParameterError(f"state_scale: expected {n} positive entries")
    if transient > 0:
        reference.AdvanceTo(transient)
    copies = [new_simulator() for _ in range(k)]

    def reset_copies(directions):
        ref_context = reference.get_context()
        x_ref = ref_context.get_continuous_state_vector().CopyToVector()
        for sim, direction in zip(copies, directions.T):
            context = sim.get_mutable_context()
            context.SetTimeStateAndParametersFrom(ref_context)
            context.SetContinuousState(x_ref + d0 * scale * direction)
            sim.Initialize()

    rng = np.random.default_rng(0)
    basis, _ = np.linalg.qr(rng.standard_normal((n, k)))
    reset_copies(basis)
    sums = np.zeros(k)
    times, running = [], []
    t = reference.get_context().get_time()
    steps = int(np.ceil((t_final - t) / tau - 1e-9))
    from tqdm import tqdm
    for _ in tqdm(range(steps), desc="Lyapunov", unit="interval", disable=None if progress is None else not progress,
                  leave=False):
        t = min(t + tau, t_final)
        reference.AdvanceTo(t)
        for sim in copies:
            sim.AdvanceTo(t)
        x_ref = reference.get_context().get_continuous_state_vector().CopyToVector()
        separation = np.column_stack([(sim.get_context().get_continuous_state_vector().CopyToVector() - x_ref)
                                      / scale for sim in copies]) / d0
        Q, R = np.linalg.qr(separation)
        signs = np.sign(np.diag(R))
        signs[signs == 0] = 1.0
        Q, R = Q * signs, (R.T * signs).T
        sums += np.log(np.abs(np.diag(R)))
        elapsed = t - (transient if transient > 0 else 0.0)
        times.append(t)
        running.append(sums / max(elapsed, 1e-300))
        reset_copies(Q)
    running = np.array(running)
    order = np.argsort(-running[-1])
    return LyapunovResults(exponents=running[-1][order], times=np.array(times), running=running[:, order],
                           renormalizations=len(times))
