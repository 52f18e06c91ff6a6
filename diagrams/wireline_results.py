"""What one wireline run gives: :class:`WirelineResult`, time series in SI with
field-unit views, the thesis's summary figures, CSV and plots.

A :class:`downhole_dynamics.results.Results`: ``save(folder)`` writes
``tension.csv`` (the thesis figures' field-unit columns t_s, depth_ft,
tension_lbf, speed_in_s, then the same in SI: descent_m, tension_N,
surface_tension_N, speed_m_s, nose_md_m), ``summary.json`` and
``tension.png``. Statistics are computed in SI; the ``*_lbf`` / ``*_ft``
views convert at the edge through :mod:`downhole_dynamics.units`.

The public entry is :mod:`downhole_dynamics.diagrams.wireline`.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from downhole_dynamics import units
from downhole_dynamics.results import Results, write_table
from downhole_dynamics.validation import check_choice
from downhole_dynamics.wireline import discretize
from downhole_dynamics.diagrams.simulate import SimulationResults
from downhole_dynamics.diagrams.wireline_scenario import WirelineScenario
from downhole_dynamics.systems.wireline_tool_string import MODE_LABEL, STUCK

__all__ = ["WirelineResult"]


# the thesis's threshold for a tension dip at depth (Fig. 19, digest 1.3)
LOW_TENSION_LBF = 600.0


@dataclasses.dataclass
class WirelineResult(Results):
    """Time series of one run in SI, with field-unit views and thesis-style outputs."""

    scenario: WirelineScenario
    t: np.ndarray
    head_md: np.ndarray
    speed: np.ndarray
    tension: np.ndarray
    surface_tension: np.ndarray
    mode: np.ndarray
    lateral: np.ndarray                 # (samples, nodes) node offsets towards the high side, m
    normal_force: np.ndarray            # (samples, contacts) N
    friction_force: np.ndarray          # (samples, contacts) axial friction, N
    energy: dict
    power: dict
    contact_labels: tuple
    node_x: np.ndarray
    sim: SimulationResults
    start_nose_md: float

    @property
    def nose_md(self) -> np.ndarray:
        return self.head_md + self.node_x[-1]

    @property
    def descent_ft(self) -> np.ndarray:
        """Nose travel from its start, ft (the thesis 'descent depth')."""
        return units.m_to_ft(self.nose_md - self.start_nose_md)

    @property
    def tension_lbf(self) -> np.ndarray:
        return units.n_to_lbf(self.tension)

    @property
    def speed_in_s(self) -> np.ndarray:
        return units.m_to_in(self.speed)

    def _time_mean(self, values):
        if self.t.size < 2:
            return float(values[0])
        return float(np.trapezoid(values, self.t) / (self.t[-1] - self.t[0]))

    @property
    def mean_tension(self) -> float:
        """Time mean of the cable-head tension (N)."""
        return self._time_mean(self.tension)

    @property
    def mean_tension_lbf(self) -> float:
        return float(units.n_to_lbf(self.mean_tension))

    @property
    def min_tension_lbf(self) -> float:
        return float(units.n_to_lbf(np.min(self.tension)))

    @property
    def depth_reached(self) -> float:
        """Deepest nose MD reached (m)."""
        return float(np.max(self.nose_md))

    @property
    def depth_reached_ft(self) -> float:
        """Deepest nose MD reached, ft."""
        return float(units.m_to_ft(self.depth_reached))

    def stuck_intervals(self) -> list[tuple[float, float]]:
        """(start, end) times of the stuck mode, from the exact event log."""
        intervals, start = [], None
        for event in self.sim.events:
            if event.contact != MODE_LABEL:
                continue
            if event.to_mode == "stuck":
                start = event.t
            elif event.from_mode == "stuck" and start is not None:
                intervals.append((start, event.t))
                start = None
        if start is not None:
            intervals.append((start, float(self.t[-1])))
        if self.mode.size and self.mode[0] == STUCK and (not intervals or intervals[0][0] > self.t[0]):
            first_release = next((e.t for e in self.sim.events if e.contact == MODE_LABEL
                                  and e.from_mode == "stuck"), float(self.t[-1]))
            intervals.insert(0, (float(self.t[0]), first_release))
        return intervals

    @property
    def stuck_seconds(self) -> float:
        return float(sum(b - a for a, b in self.stuck_intervals()))

    def seconds_below(self, tension: float) -> float:
        """Time the cable-head tension spends below ``tension`` (N) (s; linear between samples)."""
        below = self.tension < tension
        if self.t.size < 2:
            return 0.0
        return float(np.sum(np.diff(self.t) * 0.5 * (below[1:].astype(float) + below[:-1])))

    @property
    def tension_std(self) -> float:
        """Time-weighted standard deviation of the tension (N): the thesis's "fluctuation" (Figs. 17-19)."""
        deviation = self.tension - self.mean_tension
        return math.sqrt(max(self._time_mean(deviation * deviation), 0.0))

    @property
    def tension_std_lbf(self) -> float:
        return float(units.n_to_lbf(self.tension_std))

    def summary(self) -> dict:
        """The thesis's figures of a run, in its field units (the keys say which)."""
        return {"mean_tension_lbf": self.mean_tension_lbf, "min_tension_lbf": self.min_tension_lbf,
                "stuck_seconds": self.stuck_seconds, "depth_reached_ft": self.depth_reached_ft,
                "seconds_below_600_lbf": self.seconds_below(units.lbf_to_n(LOW_TENSION_LBF)),
                "tension_std_lbf": self.tension_std_lbf}

    def tables(self) -> dict:
        descent = self.nose_md - self.start_nose_md
        return {"tension": {"t_s": self.t, "depth_ft": units.m_to_ft(descent), "tension_lbf": self.tension_lbf,
                            "speed_in_s": self.speed_in_s, "descent_m": descent, "tension_N": self.tension,
                            "surface_tension_N": self.surface_tension, "speed_m_s": self.speed,
                            "nose_md_m": self.nose_md}}

    def figures(self) -> dict:
        return {"tension": self.tension_figure()}

    def write_csv(self, path) -> Path:
        """``tension.csv`` alone (see the module docstring for its columns)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        return write_table(path, self.tables()["tension"])

    # a run whose string is stuck longer than this fraction of it "hangs up": against depth its tension
    # would be a vertical line, so the plots draw it against time
    HANG_UP_FRACTION = 0.1

    @property
    def hangs_up(self) -> bool:
        """True if the string spends more than ``HANG_UP_FRACTION`` of the run stuck."""
        duration = float(self.t[-1] - self.t[0]) if self.t.size > 1 else 0.0
        return duration > 0 and self.stuck_seconds > self.HANG_UP_FRACTION * duration

    def tension_figure(self, title: str | None = None, against: str = "auto"):
        """Cable-head tension (black) with the nose contact force (blue, thesis Fig. 6) and string speed.

        ``against="depth"``: vs the nose's descent depth (the thesis's plots); ``"time"``: vs time, with
        the stuck intervals shaded and the descent depth in a third panel; ``"auto"`` (default) takes time
        when the run hangs up (:attr:`hangs_up`) and depth otherwise. Returns the Figure
        (``plot()["tension"]``, ``tension.png`` of ``save``).
        """
        import matplotlib.pyplot as plt
        check_choice("against", against, ("auto", "depth", "time"))
        by_time = against == "time" or (against == "auto" and self.hangs_up)
        if by_time:
            fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
            x, xlabel = self.t, "time (s)"
        else:
            fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
            x, xlabel = self.descent_ft, "descent depth of the nose (ft)"
        ax1.plot(x, self.tension_lbf, color="black", lw=0.8, label="cable-head tension")
        if self.normal_force is not None:
            nose = self.contact_labels.index("nose")
            ax1.plot(x, units.n_to_lbf(self.normal_force[:, nose]), color="tab:blue", lw=0.6,
                     label="nose contact force")
        ax1.set_ylabel("force (lbf)")
        ax2.plot(x, self.speed_in_s, color="tab:blue", lw=0.8, label="string speed")
        ax2.axhline(units.m_to_in(self.scenario.cable.drive_speed), color="gray", ls="--", lw=0.8,
                    label="cable drive speed")
        ax2.set_ylabel("string speed (in/s)")
        axes = (ax1, ax2)
        if by_time:
            ax3.plot(x, self.descent_ft, color="black", lw=0.8, label="nose descent depth")
            ax3.set_ylabel("descent depth (ft)")
            axes = (ax1, ax2, ax3)
            for k, (a, b) in enumerate(self.stuck_intervals()):
                for ax in axes:
                    ax.axvspan(a, b, color="tab:red", alpha=0.15, lw=0,
                               label="string stuck" if (k == 0 and ax is ax1) else None)
        for ax in axes:
            ax.grid(alpha=0.3)
            ax.legend(loc="best", fontsize=8)
        axes[-1].set_xlabel(xlabel)
        ax1.set_title((title or self.scenario.name)
                      + (f" (stuck {self.stuck_seconds:.1f} of {self.t[-1] - self.t[0]:.1f} s: against time)"
                         if by_time else ""))
        fig.tight_layout()
        return fig

    def plot_snapshot(self, t: float, path=None, margin_ft: float = 10.0):
        """The string in the hole at time ``t`` (side view of the vertical plane, thesis Fig. 26):
        the low and high wall, the string axis, every contact body, red where it touches."""
        import matplotlib.pyplot as plt
        k = int(np.clip(np.searchsorted(self.t, t), 0, self.t.size - 1))
        spec = self.scenario.tool_string
        string = discretize(spec, units.in_to_m(0.25))
        hole = self.scenario.wellbore.hole
        md = np.linspace(self.head_md[k] - units.ft_to_m(margin_ft),
                         min(self.nose_md[k] + units.ft_to_m(margin_ft), hole.md_bottom), 4000)
        fig, ax = plt.subplots(figsize=(14, 4))
        ax.plot(units.m_to_ft(md), -units.m_to_in(hole.radius(md, math.pi)), color="saddlebrown", lw=1)
        ax.plot(units.m_to_ft(md), units.m_to_in(hole.radius(md, 0.0)), color="saddlebrown", lw=1)
        ax.plot(units.m_to_ft(self.head_md[k] + string.node_x), units.m_to_in(self.lateral[k]), "b.-", lw=1)
        offsets = string.interpolation @ self.lateral[k]
        touching = self.normal_force[k] > 0 if self.normal_force is not None else np.zeros(string.n_contacts, bool)
        for x, y, b, hit in zip(string.contact_x, offsets, string.contact_body, touching):
            body = string.bodies[b]
            ax.plot([units.m_to_ft(self.head_md[k] + x)] * 2, units.m_to_in(np.array([y - body.radius, y + body.radius])),
                    color="red" if hit else "green", lw=2.5 if body.name != "body" else 0.8)
        ax.set_xlabel("measured depth (ft)")
        ax.set_ylabel("offset towards the high side (in)")
        ax.set_title(f"t = {self.t[k]:.2f} s: tension {self.tension_lbf[k]:.0f} lbf, speed {self.speed_in_s[k]:.1f} in/s"
                     f" (red: touching the wall)")
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=100)
            plt.close(fig)
        return fig

    def positions_3d(self, every: int = 1) -> np.ndarray:
        """(samples, nodes, 3) node positions (north, east, TVD) in m."""
        axis_md = self.head_md[::every, None] + self.node_x[None, :]
        _, h, _, _, _, p = self.scenario.wellbore.centreline.frame(axis_md)
        return p + self.lateral[::every, :, None] * h
