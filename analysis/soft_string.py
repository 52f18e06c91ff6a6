"""Steady soft-string tension planner (Johancsik et al. 1984) for wireline runs.

The wireline engineer's daily check: along a survey, the tension in the
cable and tool string running in, pulling out and at rest, the capstan
effect in curved hole, and the depth where running in stops because drag
beats weight (lockup). ::

    python analysis/soft_string.py --survey survey.csv --depth-ft 9000 --out out/planner
    python analysis/soft_string.py --thesis --out out/planner        # the thesis 60 deg hole

The tool string hangs below the cable head; the cable runs from surface to
the head. Each has its own buoyed weight per length and friction factor.
Positive tension pulls. The model is the soft string: the string follows the
hole axis, bending stiffness ignored, normal force from weight and from
tension in curvature (``downhole_dynamics.soft_string.soft_string_tension``).
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np


from downhole_dynamics.analysis._cli import ArgumentParser, CliError, add_output_arguments, prepare_output_dir, run
from downhole_dynamics import units
from downhole_dynamics.results import Results
from downhole_dynamics.validation import ParameterError, check_nonnegative, check_positive, check_range, fmt
from downhole_dynamics.wellbore import Centreline, Survey, read_survey_csv
from downhole_dynamics.soft_string import MOTIONS, StringSection, soft_string_tension

__all__ = ["WirelinePlan", "Profile", "tension_profile", "plan", "tension_vs_depth", "lockup_depth", "planner",
           "PlannerResults", "main"]


@dataclasses.dataclass(frozen=True)
class WirelinePlan:
    """What hangs in the hole: tool string below the head, cable above it (SI; weights in N/m, buoyed)."""

    tool_length: float
    tool_weight_per_length: float
    tool_friction: float
    cable_weight_per_length: float = 0.0
    cable_friction: float = 0.0
    surface_md: float = 0.0

    def __post_init__(self):
        check_positive("tool_length", self.tool_length, "m")
        check_positive("tool_weight_per_length", self.tool_weight_per_length, "N/m")
        check_range("tool_friction", self.tool_friction, 0.0, 2.0)
        check_nonnegative("cable_weight_per_length", self.cable_weight_per_length, "N/m")
        check_range("cable_friction", self.cable_friction, 0.0, 2.0)

    @classmethod
    def from_field(cls, tool_length_ft: float, tool_weight_lb: float, tool_friction: float,
                   cable_weight_lb_ft: float = 0.0, cable_friction: float = 0.0, buoyancy_factor: float = 1.0,
                   surface_md_ft: float = 0.0) -> "WirelinePlan":
        check_range("buoyancy_factor", buoyancy_factor, 0.0, 1.0)
        check_positive("tool_length_ft", tool_length_ft, "ft")
        check_positive("tool_weight_lb", tool_weight_lb, "lb")
        length = units.ft_to_m(tool_length_ft)
        return cls(length, buoyancy_factor * tool_weight_lb * units.LBF / length, tool_friction,
                   buoyancy_factor * cable_weight_lb_ft * units.LBF / units.FT, cable_friction,
                   units.ft_to_m(surface_md_ft))

    def sections(self, tool_bottom_md: float) -> list[StringSection]:
        head = tool_bottom_md - self.tool_length
        if head < self.surface_md - 1e-9:
            raise ParameterError(f"tool bottom at {fmt(units.m_to_ft(tool_bottom_md))} ft: the "
                                 f"{fmt(units.m_to_ft(self.tool_length))} ft tool string would stick out above "
                                 f"surface (MD {fmt(units.m_to_ft(self.surface_md))} ft)")
        out = [StringSection(head, tool_bottom_md, self.tool_weight_per_length, self.tool_friction)]
        if head > self.surface_md + 1e-9:
            out.append(StringSection(self.surface_md, head, self.cable_weight_per_length, self.cable_friction))
        return out


@dataclasses.dataclass
class Profile:
    """Tension along the string for one motion: MD (m), tension (N), normal force per length (N/m)."""

    motion: str
    md: np.ndarray
    tension: np.ndarray
    normal: np.ndarray
    head_md: float

    @property
    def surface_tension(self) -> float:
        return float(self.tension[0])

    @property
    def head_tension(self) -> float:
        return float(np.interp(self.head_md, self.md, self.tension))

    @property
    def min_tension(self) -> float:
        return float(self.tension.min())

    @property
    def cable_min_tension(self) -> float:
        """Lowest tension in the cable, head included: a cable cannot push (the tool string can)."""
        return float(self.tension[self.md <= self.head_md + 1e-9].min())


def tension_profile(centreline: Centreline, tool_bottom_md: float, string: WirelinePlan, motion: str,
                    method: str = "johancsik", max_element: float = units.ft_to_m(10.0),
                    bottom_tension: float = 0.0) -> Profile:
    """Tension from the tool bottom to surface for ``motion`` (run_in, pull_out, static)."""
    if tool_bottom_md > centreline.survey.md_bottom + 1e-6:
        raise ParameterError(f"tool bottom MD {fmt(units.m_to_ft(tool_bottom_md))} ft: below the end of the survey "
                             f"({fmt(units.m_to_ft(centreline.survey.md_bottom))} ft)")
    md, tension, normal = soft_string_tension(centreline, string.sections(tool_bottom_md), motion, bottom_tension,
                                              method=method, max_element=max_element)
    return Profile(motion, md, tension, normal, tool_bottom_md - string.tool_length)


def plan(centreline: Centreline, tool_bottom_md: float, string: WirelinePlan, **kwargs) -> dict[str, Profile]:
    """Running in, pulling out and static profiles at one tool depth."""
    return {motion: tension_profile(centreline, tool_bottom_md, string, motion, **kwargs) for motion in MOTIONS}


def tension_vs_depth(centreline: Centreline, depths, string: WirelinePlan, motion: str = "run_in",
                     **kwargs) -> dict[str, np.ndarray]:
    """Head, surface and minimum tension (N) for each tool-bottom depth (m) in ``depths``."""
    depths = np.asarray(depths, dtype=float)
    head, surface, minimum = (np.empty(depths.size) for _ in range(3))
    for k, depth in enumerate(depths):
        profile = tension_profile(centreline, depth, string, motion, **kwargs)
        head[k], surface[k], minimum[k] = profile.head_tension, profile.surface_tension, profile.min_tension
    return {"depth": depths, "head_tension": head, "surface_tension": surface, "min_tension": minimum}


def lockup_depth(centreline: Centreline, string: WirelinePlan, md_from: float | None = None,
                 md_to: float | None = None, step: float = units.ft_to_m(50.0), tolerance: float = 0.01,
                 **kwargs) -> float | None:
    """Shallowest tool-bottom MD (m) where running in stops: the tension in the cable reaches zero.

    A wireline cannot push, so the tool keeps going down only while every
    point of the cable, head included, stays in tension (the rigid tool string
    itself may carry compression). Scanned every ``step``,
    then refined by bisection to ``tolerance`` m. None if it never locks up.
    """
    lo = string.surface_md + string.tool_length if md_from is None else md_from
    hi = centreline.survey.md_bottom if md_to is None else md_to
    check_positive("step", step, "m")

    def margin(depth):
        return tension_profile(centreline, depth, string, "run_in", **kwargs).cable_min_tension

    previous = lo
    if margin(lo) <= 0:
        return lo
    for depth in np.append(np.arange(lo + step, hi, step), hi):
        if margin(depth) <= 0:
            a, b = previous, depth
            while b - a > tolerance:
                mid = 0.5 * (a + b)
                a, b = (a, mid) if margin(mid) <= 0 else (mid, b)
            return b
        previous = depth
    return None


# --------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------

def _thesis_survey() -> Survey:
    # vertical to 1,000 ft, build 3 deg/100 ft to 60 deg, then tangent to 10,000 ft
    return Survey.from_field([0, 1000, 3000, 10000], [0, 0, 60, 60], [0, 0, 0, 0])


@dataclasses.dataclass
class PlannerResults(Results):
    """The planner's answer: profiles at one tool depth, tension against depth, the lockup depth.

    SI inside; ``save`` writes the field-unit tables of the thesis's planner plots:
    ``profile.csv`` (md_ft, run_in_lbf, pull_out_lbf, static_lbf), ``tension_vs_depth.csv``
    (depth_ft, run_in_surface_lbf, run_in_head_lbf, pull_out_surface_lbf, pull_out_head_lbf),
    ``summary.json`` and ``planner.png``.
    """

    depth: float                        # tool-bottom MD of the profiles (m)
    profiles: dict                      # motion -> Profile
    depths: np.ndarray                  # tool-bottom MDs of the depth sweep (m)
    run_in: dict                        # tension_vs_depth(..., "run_in")
    pull_out: dict                      # tension_vs_depth(..., "pull_out")
    lockup: float | None                # m, or None

    def tables(self) -> dict:
        profiles = self.profiles
        return {"profile": {"md_ft": units.m_to_ft(profiles["run_in"].md),
                            **{f"{m}_lbf": units.n_to_lbf(profiles[m].tension) for m in ("run_in", "pull_out", "static")}},
                "tension_vs_depth": {"depth_ft": units.m_to_ft(self.depths),
                                     "run_in_surface_lbf": units.n_to_lbf(self.run_in["surface_tension"]),
                                     "run_in_head_lbf": units.n_to_lbf(self.run_in["head_tension"]),
                                     "pull_out_surface_lbf": units.n_to_lbf(self.pull_out["surface_tension"]),
                                     "pull_out_head_lbf": units.n_to_lbf(self.pull_out["head_tension"])}}

    def summary(self) -> dict:
        return {"tool_depth_ft": units.m_to_ft(self.depth),
                **{f"surface_tension_{m}_lbf": units.n_to_lbf(self.profiles[m].surface_tension)
                   for m in ("run_in", "pull_out", "static")},
                "lockup_depth_ft": None if self.lockup is None else units.m_to_ft(self.lockup)}

    def figures(self) -> dict:
        import matplotlib.pyplot as plt
        profiles, depths, run_in, pull_out, lockup = self.profiles, self.depths, self.run_in, self.pull_out, self.lockup
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 5))
        for motion, style in (("pull_out", "tab:red"), ("static", "gray"), ("run_in", "tab:blue")):
            p = profiles[motion]
            ax1.plot(units.n_to_lbf(p.tension), units.m_to_ft(p.md), color=style, label=motion.replace("_", " "))
        ax1.invert_yaxis()
        ax1.set_xlabel("tension (lbf)")
        ax1.set_ylabel("measured depth (ft)")
        ax1.set_title(f"tension along the string, tool at {units.m_to_ft(self.depth):.0f} ft")
        ax1.legend()
        ax1.grid(alpha=0.3)
        ax2.plot(units.m_to_ft(depths), units.n_to_lbf(pull_out["surface_tension"]), color="tab:red", label="pull out")
        ax2.plot(units.m_to_ft(depths), units.n_to_lbf(run_in["surface_tension"]), color="tab:blue", label="run in")
        ax2.plot(units.m_to_ft(depths), units.n_to_lbf(run_in["head_tension"]), color="tab:blue", ls="--",
                 label="run in, cable head")
        if lockup is not None:
            ax2.axvline(units.m_to_ft(lockup), color="black", ls=":", label=f"lockup {units.m_to_ft(lockup):.0f} ft")
        ax2.set_xlabel("tool-bottom measured depth (ft)")
        ax2.set_ylabel("surface tension (lbf)")
        ax2.set_title("surface tension vs depth")
        ax2.legend()
        ax2.grid(alpha=0.3)
        fig.tight_layout()
        return {"planner": fig}


def planner(centreline: Centreline, tool_bottom_md: float, string: WirelinePlan, *, n_depths: int = 60,
            method: str = "johancsik") -> PlannerResults:
    """Profiles at ``tool_bottom_md``, tension at ``n_depths`` depths down the survey and the lockup depth."""
    survey = centreline.survey
    depths = np.linspace(survey.md_top + string.tool_length, survey.md_bottom, n_depths)
    return PlannerResults(depth=tool_bottom_md, profiles=plan(centreline, tool_bottom_md, string, method=method),
                          depths=depths, run_in=tension_vs_depth(centreline, depths, string, "run_in", method=method),
                          pull_out=tension_vs_depth(centreline, depths, string, "pull_out", method=method),
                          lockup=lockup_depth(centreline, string, method=method))


def main(argv=None) -> int:
    parser = ArgumentParser(description="Steady soft-string (Johancsik) wireline tension planner.")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--survey", help="survey CSV: md_ft,inclination_deg,azimuth_deg")
    source.add_argument("--thesis", action="store_true",
                        help="vertical to 1,000 ft, 3 deg/100 ft build to 60 deg, tangent to 10,000 ft")
    parser.add_argument("--depth-ft", type=float, help="tool-bottom MD for the profile (default: survey end)")
    parser.add_argument("--tool-length-ft", type=float, default=130.0)
    parser.add_argument("--tool-weight-lb", type=float, default=2620.0)
    parser.add_argument("--tool-friction", type=float, default=0.35)
    parser.add_argument("--cable-weight-lb-ft", type=float, default=0.3)
    parser.add_argument("--cable-friction", type=float, default=0.3)
    parser.add_argument("--buoyancy-factor", type=float, default=1.0)
    parser.add_argument("--method", choices=("johancsik", "ode"), default="johancsik")
    add_output_arguments(parser, resume=False)
    args = parser.parse_args(argv)

    survey = read_survey_csv(args.survey) if args.survey else _thesis_survey()
    centreline = Centreline(survey)
    string = WirelinePlan.from_field(args.tool_length_ft, args.tool_weight_lb, args.tool_friction,
                                     args.cable_weight_lb_ft, args.cable_friction, args.buoyancy_factor,
                                     units.m_to_ft(survey.md_top))
    depth = survey.md_bottom if args.depth_ft is None else units.ft_to_m(args.depth_ft)
    if not survey.md_top + string.tool_length <= depth <= survey.md_bottom + 1e-6:
        raise CliError(f"--depth-ft {units.m_to_ft(depth):g}: must lie between "
                       f"{units.m_to_ft(survey.md_top + string.tool_length):g} and {units.m_to_ft(survey.md_bottom):g} ft")
    out = prepare_output_dir(args.out, overwrite=args.overwrite)
    import matplotlib
    matplotlib.use("Agg")                 # a CLI writes files: no display needed
    results = planner(centreline, depth, string, method=args.method)
    results.save(out)
    profiles, lockup = results.profiles, results.lockup
    p = profiles["run_in"]
    print(f"tool at {units.m_to_ft(depth):.0f} ft: surface tension running in {units.n_to_lbf(p.surface_tension):.0f} lbf, "
          f"pulling out {units.n_to_lbf(profiles['pull_out'].surface_tension):.0f} lbf, "
          f"static {units.n_to_lbf(profiles['static'].surface_tension):.0f} lbf")
    print("lockup: none" if lockup is None else f"lockup at {units.m_to_ft(lockup):.0f} ft")
    print(f"wrote {out / 'profile.csv'}, {out / 'tension_vs_depth.csv'}, {out / 'planner.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(run(main))
