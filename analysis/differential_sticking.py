"""Differential sticking of a wireline tool against mud cake: F_S = mu * DP * A_C (thesis eqs. 1, 10, 11).

A tool resting on a permeable zone with overbalance ``DP`` is held by the
pressure acting on the area ``A_C`` embedded in the mud cake, times the
tool/cake friction ``mu``. The thesis takes a quarter of the circumference of
a 3-3/8 in tool as embedded in an 8 mm cake, times the contact length L_C::

    F_S = mu * pi * 3.375 in * 1/4 * L_C * DP   ->  1.06 L_C DP (mu = 0.4), 0.265 L_C DP (mu = 0.1)

(eqs. 10, 11; lbf with L_C in in and DP in psi). ``arc_fraction=None``
uses the geometric embedded arc instead (acos(1 - t/r)/pi of the
circumference: 0.198 for 8 mm on 3-3/8 in), and :func:`centralizer_contact_area`
the blades of a centralizer that reach into the cake (digest 1.3, Figs. 13-15).
::

    python analysis/differential_sticking.py --out out/sticking    # Figs. 11-15

writes each figure as PNG with its data beside it as CSV of the same name
(units in the column names): ``fig11_sticking_uncoated`` and
``fig12_sticking_coated`` (contact_length_ft, differential_pressure_psi,
sticking_force_lbf over the chart's grid), ``fig13_centralizer_contact``
(profile, axial_position_in, radius_in, embedded) and
``fig14_sticking_steel_centralizer`` / ``fig15_sticking_teflon_centralizer``
(differential_pressure_psi and one sticking-force column per profile and
number of centralizers in contact).
"""

from __future__ import annotations

import math
import sys

import numpy as np


from downhole_dynamics.analysis._cli import ArgumentParser, add_output_arguments, prepare_output_dir, run
from downhole_dynamics import units
from downhole_dynamics.results import write_table
from downhole_dynamics.validation import ParameterError, check_nonnegative, check_positive, check_range, fmt
from downhole_dynamics.wireline import Centralizer, body_profile

__all__ = ["sticking_force", "bare_tool_coefficient", "embedded_arc_fraction", "embedded_chord",
           "centralizer_contact_area", "centralizer_sticking_force", "THESIS_CAKE", "main"]

THESIS_CAKE = 8e-3                  # m: the thesis's 8 mm mud cake
THESIS_OD = units.in_to_m(3.375)


def sticking_force(friction: float, differential_pressure: float, contact_area: float) -> float:
    """Eq. (1): F_S = mu DP A_C (SI: Pa, m^2 -> N; arrays broadcast)."""
    check_range("friction", friction, 0.0, 2.0)
    return friction * np.asarray(differential_pressure) * np.asarray(contact_area)


def embedded_arc_fraction(radius: float, cake_thickness: float) -> float:
    """Fraction of a circle's circumference inside a cake of ``cake_thickness`` it is pressed into."""
    check_positive("radius", radius, "m")
    check_nonnegative("cake_thickness", cake_thickness, "m")
    if cake_thickness >= 2 * radius:
        return 1.0
    return math.acos(1.0 - cake_thickness / radius) / math.pi


def embedded_chord(radius, depth):
    """Width of a circle of ``radius`` cut at ``depth`` below its top (0 if depth <= 0)."""
    depth = np.clip(np.asarray(depth, dtype=float), 0.0, 2.0 * np.asarray(radius, dtype=float))
    return 2.0 * np.sqrt(np.maximum(2.0 * radius * depth - depth * depth, 0.0))


def bare_tool_coefficient(friction: float, od: float = THESIS_OD, arc_fraction: float | None = 0.25,
                          cake_thickness: float = THESIS_CAKE) -> float:
    """F_S per unit (contact length x DP) of a bare tool: mu * pi * OD * arc_fraction (m; N per (m Pa)).

    ``arc_fraction=0.25`` is the thesis simplification (eqs. 10, 11); None
    takes the geometric arc embedded in ``cake_thickness``. In field units
    the coefficient in lbf/(in psi) is numerically the same as in m (lbf and
    psi = lbf/in^2 make in), so ``bare_tool_coefficient(0.4, 3.375 * IN) / IN``
    = 1.06 (eq. 10).
    """
    check_range("friction", friction, 0.0, 2.0)
    check_positive("od", od, "m")
    if arc_fraction is None:
        arc_fraction = embedded_arc_fraction(0.5 * od, cake_thickness)
    check_range("arc_fraction", arc_fraction, 0.0, 1.0)
    return friction * math.pi * od * arc_fraction


def centralizer_contact_area(centralizer: Centralizer, body_radius: float,
                             cake_thickness: float = THESIS_CAKE, samples: int = 4001) -> float:
    """Area (m^2) of a centralizer's blades embedded in the cake, pressed in to the cake's full depth.

    The cake surface lies ``cake_thickness`` inside the centralizer's outer
    radius. At each axial station the profile radius ``r(xi)`` cuts the cake
    over the chord ``embedded_chord(r, r - (r_c - t))`` (the projected width
    the pressure acts on); blades cover ``blade_count * blade_width`` of the
    circumference, so that fraction of the chord carries pressure. Integrated
    along the profile (trapezoid over ``samples`` stations).
    """
    check_positive("cake_thickness", cake_thickness, "m")
    if cake_thickness > centralizer.standoff:
        raise ParameterError(f"cake_thickness = {fmt(cake_thickness * 1e3)} mm: the cake is thicker than the "
                             f"stand-off {fmt(centralizer.standoff * 1e3)} mm, the tool body touches it too; "
                             f"use the bare-tool area for the body")
    r_c = body_radius + centralizer.standoff
    spacing = centralizer.length / (samples - 1)
    xi, r = body_profile(centralizer.profile, spacing, body_radius=body_radius, standoff=centralizer.standoff,
                         length=centralizer.length, lead_angle=centralizer.lead_angle)
    width = embedded_chord(r, r - (r_c - cake_thickness))
    blade_fraction = min(1.0, centralizer.blade_count * centralizer.blade_width / (2 * math.pi * r_c))
    return float(blade_fraction * np.trapezoid(width, xi))


def centralizer_sticking_force(centralizer: Centralizer, body_radius: float, differential_pressure,
                               in_contact: int = 1, cake_thickness: float = THESIS_CAKE,
                               friction: float | None = None):
    """F_S (N) of ``in_contact`` centralizers in the cake; friction defaults to the material's static value."""
    mu = centralizer.friction.mu_static if friction is None else friction
    return in_contact * sticking_force(mu, differential_pressure,
                                       centralizer_contact_area(centralizer, body_radius, cake_thickness))


# --------------------------------------------------------------------------------------
# CLI: Figs. 11-15
# --------------------------------------------------------------------------------------

MAX_DP_PSI = 3e4      # differential pressure across the cake: drilling overbalance stays well below 30,000 psi


def main(argv=None) -> int:
    parser = ArgumentParser(description="Differential sticking force charts (thesis Figs. 11-15).")
    add_output_arguments(parser, resume=False)
    parser.add_argument("--max-dp-psi", type=float, default=1000.0)
    parser.add_argument("--max-contact-length-ft", type=float, default=130.0)
    parser.add_argument("--cake-mm", type=float, default=8.0)
    args = parser.parse_args(argv)
    check_range("--max-dp-psi", args.max_dp_psi, 0.0, MAX_DP_PSI, "psi", low_inclusive=False)
    check_positive("--max-contact-length-ft", args.max_contact_length_ft, "ft")
    check_positive("--cake-mm", args.cake_mm, "mm")
    out = prepare_output_dir(args.out, overwrite=args.overwrite)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dp_psi = np.linspace(0.0, args.max_dp_psi, 101)
    length_in = np.linspace(0.0, args.max_contact_length_ft * 12.0, 101)
    written = []
    for fig_no, label, mu in ((11, "uncoated steel, mu = 0.4 (eq. 10)", 0.4), (12, "coated, mu = 0.1 (eq. 11)", 0.1)):
        coefficient = bare_tool_coefficient(mu) / units.IN          # lbf per (in psi)
        force = coefficient * length_in[None, :] * dp_psi[:, None]
        fig, ax = plt.subplots(figsize=(7, 5))
        mesh = ax.contourf(length_in / 12.0, dp_psi, force / 1e3, levels=20, cmap="viridis")
        fig.colorbar(mesh, ax=ax, label="sticking force (1000 lbf)")
        ax.set_xlabel("contact length L_C (ft)")
        ax.set_ylabel("differential pressure DP (psi)")
        ax.set_title(f"Fig. {fig_no}: bare 3-3/8 in tool, {label}\nF_S = {coefficient:.3g} L_C[in] DP[psi] lbf")
        path = out / f"fig{fig_no}_sticking_{'uncoated' if mu == 0.4 else 'coated'}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        grid_length, grid_dp = np.meshgrid(length_in / 12.0, dp_psi)
        written += [path, write_table(path.with_suffix(".csv"), {
            "contact_length_ft": grid_length.ravel(), "differential_pressure_psi": grid_dp.ravel(),
            "sticking_force_lbf": force.ravel()})]

    cake = args.cake_mm * 1e-3
    body_radius = 0.5 * THESIS_OD
    # Fig. 13: the contact length of a centralizer in the cake (profile and cake surface)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    profile_rows = {"profile": [], "axial_position_in": [], "radius_in": [], "embedded": []}
    for profile, color in (("fluted", "tab:blue"), ("elliptical", "tab:orange")):
        c = Centralizer(units.in_to_m(0.75), profile=profile)
        xi, r = body_profile(profile, c.length / 400, body_radius=body_radius, standoff=c.standoff,
                             length=c.length, lead_angle=c.lead_angle)
        ax.plot(units.m_to_in(xi), units.m_to_in(r), color=color, label=f"{profile} 0.75 in stand-off")
        embedded = r > body_radius + c.standoff - cake
        ax.fill_between(units.m_to_in(xi), units.m_to_in(body_radius + c.standoff - cake), units.m_to_in(r),
                        where=embedded, color=color, alpha=0.3, label=f"{profile}: embedded in the cake")
        profile_rows["profile"] += [profile] * xi.size
        profile_rows["axial_position_in"] += list(units.m_to_in(xi))
        profile_rows["radius_in"] += list(units.m_to_in(r))
        profile_rows["embedded"] += [int(e) for e in embedded]
    ax.axhline(units.m_to_in(body_radius + units.in_to_m(0.75) - cake), color="saddlebrown", ls="--",
               label=f"mud-cake surface ({args.cake_mm:g} mm cake)")
    ax.axhline(units.m_to_in(body_radius), color="gray", lw=0.8, label="tool body")
    ax.set_xlabel("axial position along the centralizer (in)")
    ax.set_ylabel("radius (in)")
    ax.set_title("Fig. 13: centralizer contact length in the mud cake")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "fig13_centralizer_contact.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written += [path, write_table(path.with_suffix(".csv"), profile_rows)]

    for fig_no, material in ((14, "steel"), (15, "teflon")):
        fig, ax = plt.subplots(figsize=(7, 5))
        columns = {"differential_pressure_psi": dp_psi}
        # colour: how many centralizers touch the cake; line style: the blade profile
        for profile, style in (("fluted", "-"), ("elliptical", "--")):
            c = Centralizer(units.in_to_m(0.75), profile=profile, material=material)
            for count, colour in zip((1, 3, 5, 9), ("tab:blue", "tab:orange", "tab:green", "tab:red")):
                force = units.n_to_lbf(centralizer_sticking_force(c, body_radius, units.psi_to_pa(dp_psi), count,
                                                                  cake))
                ax.plot(dp_psi, force, ls=style, color=colour, label=f"{profile}, {count} in contact")
                columns[f"{profile}_{count}_in_contact_lbf"] = force
        ax.set_xlabel("differential pressure DP (psi)")
        ax.set_ylabel("sticking force (lbf)")
        mu = Centralizer(units.in_to_m(0.75), material=material).friction.mu_static
        ax.set_title(f"Fig. {fig_no}: {material} 0.75 in centralizers (mu = {mu:g}), {args.cake_mm:g} mm cake")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, ncol=2)
        fig.tight_layout()
        path = out / f"fig{fig_no}_sticking_{material}_centralizer.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written += [path, write_table(path.with_suffix(".csv"), columns)]
    c = Centralizer(units.in_to_m(0.75))
    print(f"bare tool: F_S = {bare_tool_coefficient(0.4) / units.IN:.4f} L_C DP (uncoated), "
          f"{bare_tool_coefficient(0.1) / units.IN:.4f} L_C DP (coated) lbf with L_C in in, DP in psi")
    print(f"one 0.75 in fluted centralizer: embedded blade area "
          f"{centralizer_contact_area(c, body_radius, cake) / units.IN ** 2:.3g} in^2 in a {args.cake_mm:g} mm cake")
    for path in written:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(run(main))
