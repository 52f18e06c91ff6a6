"""Drilling performance metrics from a simulation: stick-slip severity, stick and
bounce time fractions, mean ROP, mechanical specific energy.

All averages are time averages over a window ``[t_start, t_end]`` with the
trapezoid rule on the logged samples (the steps are not uniform); mode
fractions are exact, from the event log (:class:`diagrams.simulate.ModeEvent`).

* SSI = (max - min) / (2 mean) of the bit speed (the usual stick-slip index:
  0 for steady rotation, 1 when the bit stops and reaches twice the mean).
* stick fraction: time in mode ``stuck`` of the bit's spin / window.
* bounce fraction: time ``off_bottom`` / window.
* ROP: mean rate at which the bit deepens the hole (m/s; m/h in the map).
* MSE (Teale 1965): ``E_s = WOB / A + T omega / (A ROP)`` with A = pi a^2,
  from the window means of WOB, bit torque times bit speed (power into the
  rock) and ROP, in Pa; infinite when the bit does not advance.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from downhole_dynamics.validation import ParameterError

__all__ = ["DrillingMetrics", "time_mean", "stick_slip_severity", "mode_fraction",
           "mechanical_specific_energy", "drilling_metrics"]


@dataclasses.dataclass(frozen=True)
class DrillingMetrics:
    ssi: float
    stick_fraction: float
    bounce_fraction: float
    rop: float              # m/s
    mse: float              # Pa
    mean_speed: float       # rad/s, bit
    mean_wob: float         # N
    mean_torque: float      # N m, rock torque on the bit
    window: tuple           # (t_start, t_end), s

    @property
    def rop_m_per_h(self) -> float:
        return self.rop * 3600.0


def _window(t, t_start, t_end):
    t = np.asarray(t, dtype=float)
    t_end = t[-1] if t_end is None else t_end
    t_start = t[0] if t_start is None else t_start
    if not t[0] <= t_start < t_end <= t[-1] + 1e-12:
        raise ParameterError(f"metrics window [{t_start:g}, {t_end:g}] s: must lie inside the run "
                             f"[{t[0]:g}, {t[-1]:g}] s and be non-empty")
    return t_start, t_end


def time_mean(t, values, t_start=None, t_end=None) -> float:
    """Time average of samples ``values(t)`` over the window (trapezoid, window ends interpolated)."""
    t = np.asarray(t, dtype=float)
    values = np.asarray(values, dtype=float)
    t_start, t_end = _window(t, t_start, t_end)
    inside = (t > t_start) & (t < t_end)
    grid = np.concatenate([[t_start], t[inside], [t_end]])
    samples = np.concatenate([[np.interp(t_start, t, values)], values[inside], [np.interp(t_end, t, values)]])
    return float(np.trapezoid(samples, grid) / (t_end - t_start))


def stick_slip_severity(t, speed, t_start=None, t_end=None) -> float:
    """(max - min) / (2 mean) of the bit speed over the window."""
    t = np.asarray(t, dtype=float)
    t_start, t_end = _window(t, t_start, t_end)
    inside = (t >= t_start) & (t <= t_end)
    mean = time_mean(t, speed, t_start, t_end)
    if mean <= 0:
        return math.inf
    speed = np.asarray(speed, dtype=float)[inside]
    return float((speed.max() - speed.min()) / (2.0 * mean))


def mode_fraction(results, contact: str, mode: str, t_start=None, t_end=None) -> float:
    """Fraction of the window that ``contact`` spent in ``mode``, from the event log."""
    t_start, t_end = _window(results.t, t_start, t_end)
    modes = results.modes.get(contact)
    if not modes:
        raise ParameterError(f"no modes of {contact!r} in these results; known: {', '.join(results.modes)}")
    current, since = modes[0], results.t[0]
    total = 0.0
    for event in results.events_for(contact):
        if current == mode:
            total += max(0.0, min(event.t, t_end) - max(since, t_start))
        current, since = event.to_mode, event.t
    if current == mode:
        total += max(0.0, t_end - max(since, t_start))
    return total / (t_end - t_start)


def mechanical_specific_energy(mean_wob: float, mean_rock_power: float, rop: float, radius: float) -> float:
    """Teale's MSE (Pa): WOB / A + (torque x speed) / (A ROP), A = pi radius^2."""
    area = math.pi * radius ** 2
    if rop <= 0:
        return math.inf
    return mean_wob / area + mean_rock_power / (area * rop)


def drilling_metrics(results, bit_radius: float, t_start=None, t_end=None, *,
                     speed="bit_state.phidot", wob="bit.wob", torque="bit_torque.torque",
                     rop="bit.rop", spin_contact="bit_spin", bit_contact="bit") -> DrillingMetrics:
    """Metrics of a run of :mod:`diagrams.axial_torsional` (signal names are its defaults)."""
    t = results.t
    t_start, t_end = _window(t, t_start, t_end)
    omega = results[speed]
    mean_speed = time_mean(t, omega, t_start, t_end)
    mean_wob = time_mean(t, results[wob], t_start, t_end)
    mean_rop = time_mean(t, results[rop], t_start, t_end)
    rock_power = time_mean(t, results[torque] * omega, t_start, t_end)
    return DrillingMetrics(
        ssi=stick_slip_severity(t, omega, t_start, t_end),
        stick_fraction=mode_fraction(results, spin_contact, "stuck", t_start, t_end),
        bounce_fraction=mode_fraction(results, bit_contact, "off_bottom", t_start, t_end),
        rop=mean_rop,
        mse=mechanical_specific_energy(mean_wob, rock_power, mean_rop, bit_radius),
        mean_speed=mean_speed, mean_wob=mean_wob, mean_torque=time_mean(t, results[torque], t_start, t_end),
        window=(t_start, t_end))
