"""Whirl analysis of one contact from a results object.

Works on any :class:`diagrams.simulate.SimulationResults` in which a
``BoreholeContact``'s ``diagnostics`` port was logged under the contact's name
(its label in the event log), e.g. ``log={"stator": contact.GetOutputPort("diagnostics")}``:
the rotor-stator diagram and the BHA diagrams log theirs that way.

Vocabulary (per contact, per sample):

``no_contact``        mode free
``forward_sliding``   sliding, whirl in the direction of spin (Omega * phidot > 0)
``backward_sliding``  sliding, whirl against the spin ("mixed" backward whirl)
``rolling``           mode rolling: pure rolling, backward whirl at Omega = -(R/r) phidot

Time fractions weight each sample by the time to the next one (the mode is
held between samples; a mode switch is always logged).
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["KINDS", "Interval", "contact_kinds", "intervals", "time_fractions", "whirl_statistics",
           "theoretical_rolling_whirl", "thesis_rolling_flag", "first_time", "classify_regime",
           "summarize", "REGIMES"]

KINDS = ("no_contact", "forward_sliding", "backward_sliding", "rolling")
REGIMES = ("no_contact", "synchronous_forward_whirl", "forward_whirl", "impacts",
           "backward_whirl_sliding", "backward_whirl_rolling")


@dataclasses.dataclass(frozen=True)
class Interval:
    start: float
    end: float
    kind: str

    @property
    def duration(self) -> float:
        return self.end - self.start


def _signal(res, contact: str, field: str) -> np.ndarray:
    return np.asarray(res[f"{contact}.{field}"], dtype=float)


def contact_kinds(res, contact: str) -> np.ndarray:
    """The kind (see module docstring) of every logged sample of ``contact``."""
    modes = res.mode_of(contact)
    whirl = _signal(res, contact, "whirl_speed")
    spin = _signal(res, contact, "phidot")
    kinds = np.where(whirl * spin > 0.0, "forward_sliding", "backward_sliding").astype(object)
    kinds[modes == "free"] = "no_contact"
    kinds[modes == "rolling"] = "rolling"
    return kinds.astype(str)


def _weights(t: np.ndarray) -> np.ndarray:
    """Time each sample stands for: up to the next sample (the last one: nothing)."""
    return np.append(np.diff(t), 0.0)


def intervals(res, contact: str) -> list[Interval]:
    """Maximal intervals of one kind, in time order."""
    t = np.asarray(res.t, dtype=float)
    kinds = contact_kinds(res, contact)
    if t.size == 0:
        return []
    change = np.flatnonzero(kinds[1:] != kinds[:-1]) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [t.size - 1]])
    return [Interval(float(t[s]), float(t[e]), str(kinds[s])) for s, e in zip(starts, ends) if t[e] > t[s]]


def _window(res, t_from, t_to):
    t = np.asarray(res.t, dtype=float)
    lo = -np.inf if t_from is None else t_from
    hi = np.inf if t_to is None else t_to
    return t, (t >= lo) & (t <= hi)


def time_fractions(res, contact: str, *, t_from: float | None = None,
                   t_to: float | None = None) -> dict[str, float]:
    """Fraction of the time window spent in each kind."""
    t, inside = _window(res, t_from, t_to)
    weights = _weights(t) * inside
    total = weights.sum()
    kinds = contact_kinds(res, contact)
    return {kind: float(weights[kinds == kind].sum() / total) if total > 0 else 0.0 for kind in KINDS}


def whirl_statistics(res, contact: str, *, t_from: float | None = None,
                     t_to: float | None = None) -> dict[str, float]:
    """Time-weighted whirl speed statistics (rad/s) and the whirl-to-spin ratio."""
    t, inside = _window(res, t_from, t_to)
    weights = _weights(t) * inside
    total = weights.sum()
    whirl = _signal(res, contact, "whirl_speed")
    spin = _signal(res, contact, "phidot")
    if total <= 0:
        return dict(mean=np.nan, std=np.nan, min=np.nan, max=np.nan, mean_spin=np.nan, ratio=np.nan)
    mean = float(np.sum(weights * whirl) / total)
    mean_spin = float(np.sum(weights * spin) / total)
    std = float(np.sqrt(np.sum(weights * (whirl - mean) ** 2) / total))
    return dict(mean=mean, std=std, min=float(whirl[inside].min()), max=float(whirl[inside].max()),
                mean_spin=mean_spin, ratio=mean / mean_spin if mean_spin != 0 else np.nan)


def theoretical_rolling_whirl(r, phidot, contact_radius):
    """Whirl speed of pure rolling, Omega = -(R / r) phidot (eq. 36 with the actual radius r).

    The thesis's eq. 36 uses the clearance R_c for r; the two differ by the
    wall penetration r - R_c, which the elastic wall allows.
    """
    return -(contact_radius / np.asarray(r, dtype=float)) * np.asarray(phidot, dtype=float)


def thesis_rolling_flag(res, contact: str, *, v_min: float = 1e-3) -> np.ndarray:
    """The thesis listing's post-processing flag "RL" per sample (compatibility).

    Lumped_RotorStator.m marks a sample as pure rolling when there is contact,
    ``|V_rel| <= V_min`` (1e-3 m/s) and ``|F_tR| <= |F_t|`` with F_tR the
    force needed to roll (eq. 26) and F_t the sliding friction. Our runs have
    the rolling *mode*, exact; this flag is what the thesis's panel (i) shows.
    """
    normal = _signal(res, contact, "normal_force")
    v_rel = _signal(res, contact, "v_rel")
    needed = _signal(res, contact, "rolling_force")
    tangential = _signal(res, contact, "tangential_force")
    return (normal > 0) & (np.abs(v_rel) <= v_min) & (np.abs(needed) <= np.abs(tangential))


def first_time(res, contact: str, kind: str) -> float | None:
    """First time the contact is in ``kind`` (``"contact"`` = any kind but no_contact)."""
    t = np.asarray(res.t, dtype=float)
    kinds = contact_kinds(res, contact)
    hit = kinds != "no_contact" if kind == "contact" else kinds == kind
    index = np.flatnonzero(hit)
    return float(t[index[0]]) if index.size else None


def classify_regime(res, contact: str, *, last: float = 2.0) -> str:
    """Name the regime of the last ``last`` seconds (Figs. 39-43 vocabulary).

    ``backward_whirl_rolling`` rolling at least half the time;
    ``no_contact`` never touching; ``synchronous_forward_whirl`` continuous
    forward sliding with whirl within 5 % of spin; ``forward_whirl``
    continuous forward sliding otherwise; ``backward_whirl_sliding`` mostly
    backward sliding; ``impacts`` intermittent contact (discrete impacts).
    """
    t_end = float(res.t[-1])
    fractions = time_fractions(res, contact, t_from=t_end - last)
    if fractions["rolling"] >= 0.5:
        return "backward_whirl_rolling"
    if fractions["no_contact"] >= 0.999:
        return "no_contact"
    if fractions["no_contact"] <= 0.01 and fractions["forward_sliding"] >= 0.9:
        ratio = whirl_statistics(res, contact, t_from=t_end - last)["ratio"]
        return "synchronous_forward_whirl" if abs(ratio - 1.0) <= 0.05 else "forward_whirl"
    if fractions["backward_sliding"] + fractions["rolling"] > fractions["forward_sliding"] and \
            fractions["no_contact"] <= 0.5:
        return "backward_whirl_sliding"
    return "impacts"


def summarize(res, contact: str, *, last: float = 2.0) -> dict:
    """The figures a study reports per run (summary.json of the rotor-stator CLI)."""
    t_end = float(res.t[-1]) if res.t.size else 0.0
    stats = whirl_statistics(res, contact, t_from=t_end - last)
    events = res.events_for(contact)
    return {
        "t_end_s": t_end,
        "status": res.status,
        "message": res.message,
        "regime_last_s": last,
        "regime": classify_regime(res, contact, last=last) if res.t.size > 1 else "unknown",
        "time_fraction": time_fractions(res, contact),
        "time_fraction_last": time_fractions(res, contact, t_from=t_end - last),
        "first_contact_time_s": first_time(res, contact, "contact"),
        "first_rolling_time_s": first_time(res, contact, "rolling"),
        "mean_whirl_speed_last_rad_s": stats["mean"],
        "mean_spin_last_rad_s": stats["mean_spin"],
        "whirl_to_spin_ratio_last": stats["ratio"],
        "min_whirl_speed_rad_s": float(np.min(_signal(res, contact, "whirl_speed"))),
        "max_whirl_speed_rad_s": float(np.max(_signal(res, contact, "whirl_speed"))),
        "events": len(events),
        "rolling_intervals": sum(1 for i in intervals(res, contact) if i.kind == "rolling"),
        "derivative_evaluations": int(res.stats.get("derivative_evaluations", 0)),
        "steps": int(res.stats.get("steps", 0)),
        "wall_time_s": float(res.stats.get("wall_time_s", 0.0)),
        "fallbacks": list(res.fallbacks),
    }
