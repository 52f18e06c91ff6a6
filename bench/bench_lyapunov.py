"""Benchmark: Lyapunov spectra by exact tangent dynamics against the two-trajectory method.

* ``lorenz``: the full spectrum of Lorenz (10, 28, 8/3) from (1, 1, 20) after
  5 s. ``tangent``: RK5 at accuracy 1e-4 (the tangent steps stay bounded by
  h |eig A| <= 0.3; the trace sum errs by 3e-3 of 13.67), analytic Jacobians,
  run until every block standard error is below 1 % of the published lambda_1
  (0.009 1/s; at most ``BENCH_LYAPUNOV_LORENZ_T`` s, default 3000): the finite-
  time spread (0.03 at T = 100) needs T ~ 1000 s for that. Reported with the
  wall time at which the running lambda_1 entered, and stayed within, 1 % of the
  published 0.9056. ``two_trajectory``: the old method at settings it gets
  right (RK5, accuracy 1e-9, d0 1e-7, renormalized every 0.1 s) over
  ``BENCH_LYAPUNOV_LORENZ_COPIES_T`` s (default 200), its wall time per
  averaging second compared (both methods converge at the same statistical rate).
* ``impact_oscillator``: zeta 0.05, A 1, omega 2.8, stop at 0, r 0.8 over
  ``BENCH_LYAPUNOV_PERIODS`` forcing periods (default 1,500): tangent at
  accuracy 1e-8, two-trajectory at 1e-11 with d0 1e-7 over a tenth of the
  periods (its wall time scaled by 10 is reported beside). Both report the
  sum rule -2 zeta + 2 ln r x impact rate.

Run: ``python bench/run.py --only lyapunov``.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pydrake.systems.framework import DiagramBuilder  # noqa: E402

from downhole_dynamics.analysis.lyapunov import lyapunov_spectrum  # noqa: E402
from downhole_dynamics.analysis.reference_systems import LORENZ_SPECTRUM, ImpactOscillator, Lorenz  # noqa: E402

LORENZ_T = float(os.environ.get("BENCH_LYAPUNOV_LORENZ_T", 3000.0))
LORENZ_COPIES_T = float(os.environ.get("BENCH_LYAPUNOV_LORENZ_COPIES_T", 200.0))
PERIODS = int(os.environ.get("BENCH_LYAPUNOV_PERIODS", 1500))


def _diagram(system):
    builder = DiagramBuilder()
    builder.AddSystem(system)
    return builder.Build()


def _lorenz_start(context):
    context.SetContinuousState([1.0, 1.0, 20.0])


def _entered_and_stayed(result, target, rel):
    """Averaging time from which the running lambda_1 stays within rel of target (NaN if never)."""
    inside = np.abs(result.running[:, 0] - target) <= rel * abs(target)
    if not inside[-1]:
        return math.nan
    outside = np.flatnonzero(~inside)
    index = 0 if outside.size == 0 else outside[-1] + 1
    return float(result.times[index] - (result.times[-1] - result.averaging_time))


def _row(result, extra=None):
    row = {"exponents": [float(v) for v in result.exponents],
           "standard_errors": [float(v) for v in result.standard_errors],
           "wall_time_s": round(result.wall_time_s, 2), "averaging_time": result.averaging_time,
           "steps": result.steps}
    row.update(extra or {})
    return row


def lorenz() -> dict:
    tolerance = 0.01 * LORENZ_SPECTRUM[0]
    tangent = lyapunov_spectrum(_diagram(Lorenz()), LORENZ_T, n_exponents=3, transient=5.0, accuracy=1e-4,
                                block_time=5.0, tolerance=tolerance, set_initial_conditions=_lorenz_start,
                                progress=False)
    entered = _entered_and_stayed(tangent, LORENZ_SPECTRUM[0], 0.01)
    per_second = tangent.wall_time_s / tangent.averaging_time
    copies = lyapunov_spectrum(_diagram(Lorenz()), LORENZ_COPIES_T, n_exponents=3, method="two_trajectory",
                               transient=5.0, integrator="runge_kutta5", accuracy=1e-9, d0=1e-7,
                               renormalize_every=0.1,
                               set_initial_conditions=_lorenz_start, progress=False)
    copies_per_second = copies.wall_time_s / copies.averaging_time
    return {
        "tangent": _row(tangent, {"lambda_1_error_percent": 100 * (tangent.exponents[0] / LORENZ_SPECTRUM[0] - 1),
                                  "stopped_at_standard_error_below": tolerance, "converged": tangent.converged,
                                  "sum_of_exponents_error": float(tangent.exponents.sum() + 10 + 1 + 8 / 3),
                                  "wall_time_per_averaging_s": per_second,
                                  "within_1_percent_from_averaging_time_s": entered,
                                  "within_1_percent_wall_time_s": entered * per_second}),
        "two_trajectory_rk5_1e-9_d0_1e-7": _row(copies, {
            "lambda_1_error_percent": 100 * (copies.exponents[0] / LORENZ_SPECTRUM[0] - 1),
            "wall_time_per_averaging_s": copies_per_second,
            "wall_time_for_the_tangent_averaging_time_s": copies_per_second * tangent.averaging_time}),
        "wall_time_ratio_two_trajectory_over_tangent_per_averaging_s": copies_per_second / per_second,
    }


def impact_oscillator() -> dict:
    def run(method, periods, **options):
        oscillator = ImpactOscillator(zeta=0.05, amplitude=1.0, omega=2.8, gap=0.0, restitution=0.8)
        period = 2 * math.pi / oscillator.omega
        result = lyapunov_spectrum(_diagram(oscillator), periods * period, n_exponents=2, method=method,
                                   transient=20 * period, max_step_size=period / 20, progress=False,
                                   set_initial_conditions=lambda c: c.SetContinuousState([0.0, 0.0]), **options)
        return oscillator, result

    oscillator, tangent = run("tangent", PERIODS, accuracy=1e-8)
    rate = tangent.events / tangent.averaging_time
    sum_rule = -2 * oscillator.zeta + 2 * math.log(oscillator.restitution) * rate
    short = max(PERIODS // 10, 20)
    _, copies = run("two_trajectory", short, accuracy=1e-11, event_accuracy=1e-11, d0=1e-7, renormalize_every=0.5)
    return {
        "periods": PERIODS,
        "tangent": _row(tangent, {"impact_rate": rate, "sum_of_exponents": float(tangent.exponents.sum()),
                                  "sum_rule": sum_rule}),
        "two_trajectory_accuracy_1e-11_d0_1e-7": _row(copies, {"periods": short,
                                                               "wall_time_scaled_to_all_periods_s":
                                                               copies.wall_time_s * PERIODS / short}),
        "wall_time_ratio_two_trajectory_over_tangent_per_period":
            (copies.wall_time_s / short) / (tangent.wall_time_s / PERIODS),
    }


def run() -> dict:
    return {"lorenz": lorenz(), "impact_oscillator": impact_oscillator()}


if __name__ == "__main__":
    import json
    print(json.dumps(run(), indent=2, default=float))
