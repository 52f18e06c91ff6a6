"""The thesis panels of the drillstring runs (Figs. 46, 50, 51) and the Meshcat recording.

Panel contents follow digest section 4 (code figure numbers there); units as the thesis
plots them (mm, rpm, kN, kN m). Library code: the caller chooses the matplotlib backend.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


RPM = 60.0 / (2.0 * math.pi)


def _orbit(ax, results, component, title):
    y, z = results.lateral(component)
    clearance = results.geometry[component][1]
    theta = np.linspace(0, 2 * np.pi, 200)
    ax.plot(1e3 * y, 1e3 * z, "k", lw=0.4, label="orbit")
    ax.plot(1e3 * clearance * np.cos(theta), 1e3 * clearance * np.sin(theta), "r:", lw=1.2, label="clearance")
    ax.set(xlabel="y (mm)", ylabel="z (mm)", title=title)
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="upper right", fontsize=7)


def _series(ax, results, components, field, scale, ylabel, title):
    for c in components:
        ax.plot(results.res.t, scale * results.res[f"{c}.{field}"], lw=0.6, label=c)
    ax.set(xlabel="time (s)", ylabel=ylabel, title=title)
    ax.legend(fontsize=7)


def _path3d(fig, results, title):
    ax = fig.add_subplot(projection="3d")
    y, z = results.lateral("bit_gauge")
    x, _ = results.bit_axial()
    clearance = results.geometry["bit_gauge"][1]
    theta = np.linspace(0, 2 * np.pi, 60)
    depth = np.linspace(1e3 * x.min(), 1e3 * x.max(), 2)
    T, D = np.meshgrid(theta, depth)
    ax.plot_surface(1e3 * clearance * np.cos(T), 1e3 * clearance * np.sin(T), D, alpha=0.2, color="tab:brown")
    ax.plot(1e3 * y, 1e3 * z, 1e3 * x, "k", lw=0.4)
    ax.set(xlabel="y (mm)", ylabel="z (mm)", zlabel="bit axial position (mm)", title=title)
    return ax


def _bit_series(ax, results, field, scale, ylabel, title, reference=None, reference_label=""):
    t = results.res.t
    value = scale * results.res[f"bit.{field}"]
    ax.plot(t, value, "k", lw=0.5, label=field.upper())
    off = results.res.mode_of("bit") == "off_bottom"
    if off.any():
        ax.plot(t[off], value[off], "r.", ms=2, label="bounce (off bottom)")
    if reference is not None:
        ax.plot(t, reference, "r--", lw=0.8, label=reference_label)
    ax.set(xlabel="time (s)", ylabel=ylabel, title=title)
    ax.legend(fontsize=7)


def _spins(ax, results, title):
    for c in results.components:
        ax.plot(results.res.t, RPM * results.res[f"{c}.phidot"], lw=0.6, label=c)
    ax.axhline(RPM * results.scenario.speed, color="r", ls="--", lw=0.8, label="rotary table")
    ax.set(xlabel="time (s)", ylabel="spin speed (rpm)", title=title)
    ax.legend(fontsize=7)


def _whirl(ax, results, title, theory_for=None):
    _series(ax, results, results.components, "whirl_speed", 1.0, "whirl speed (rad/s)", title)
    if theory_for is not None:
        res = results.res
        rolling = res.mode_of(theory_for) == "rolling"
        R, c = results.geometry[theory_for]
        theory = np.where(rolling, -(R / c) * res[f"{theory_for}.phidot"], np.nan)
        ax.plot(res.t, theory, "r--", lw=1.0, label=f"-(R/c) phidot, {theory_for} rolling")
        ax.legend(fontsize=7)


def _friction(ax, results, component, title):
    res = results.res
    t = res.t
    ax.plot(t, 1e-3 * np.abs(res[f"{component}.tangential_force"]), "k", lw=0.5, label="|friction force|")
    ax.plot(t, 1e-3 * np.abs(res[f"{component}.rolling_force"]), "r--", lw=0.6, label="|pure-rolling force|")
    limit = results.scenario.contacts[2].friction.static_limit if results.scenario.model == "lumped" \
        else results.scenario.friction.static_limit
    ax.plot(t, 1e-3 * limit * res[f"{component}.normal_force"], "b:", lw=0.6, label="mu_s F_N")
    ax.set(xlabel="time (s)", ylabel="force (kN)", title=title)
    ax.legend(fontsize=7)


def _rolling_status(ax, results, component, title):
    rolling = (results.res.mode_of(component) == "rolling").astype(float)
    ax.step(results.res.t, rolling, "k", lw=0.6, where="post")
    ax.set(xlabel="time (s)", ylabel="pure rolling (1) / not (0)", title=title, ylim=(-0.1, 1.1))


def _penetration(ax, results, title, velocity=False):
    x, xdot = results.bit_axial()
    t = results.res.t
    if velocity:
        ax.plot(t, 1e3 * xdot, "k", lw=0.5)
        ax.axhline(0.0, color="r", lw=0.6)
        ax.set(ylabel="bit axial velocity (mm/s)")
    else:
        ax.plot(t, 1e3 * x, "k", lw=0.5)
        ax.set(ylabel="bit axial position (mm, down-hole)")
    ax.set(xlabel="time (s)", title=title)


def _panel_specs(results):
    """[(figure name, drawing function(fig))] for the scenario's thesis figure."""
    import functools
    s = results.scenario
    names = results.components
    specs = []

    def axes(draw):
        def make(fig):
            draw(fig.add_subplot())
        return make

    if s.model == "lumped":
        fig = "fig46"
        specs = [
            ("a_upper_stabilizer_orbit", axes(lambda ax: _orbit(ax, results, "upper_stabilizer", "(a) upper stabilizer orbit"))),
            ("b_bha_orbit", axes(lambda ax: _orbit(ax, results, "bha_collar", "(b) BHA C.G. orbit"))),
            ("c_bit_path", lambda f: _path3d(f, results, "(c) 3-D path of the bit")),
            ("d_bit_orbit", axes(lambda ax: _orbit(ax, results, "bit_gauge", "(d) bit orbit"))),
            ("e_spin_speeds", axes(lambda ax: _spins(ax, results, "(e) spin speeds"))),
            ("f_relative_velocities", axes(lambda ax: _series(ax, results, names, "v_rel", 1.0, "V_rel (m/s)",
                                                               "(f) relative (slip) velocities"))),
            ("g_whirl_speeds", axes(lambda ax: _whirl(ax, results, "(g) whirl speeds"))),
            ("h_wob", axes(lambda ax: _bit_series(ax, results, "wob", 1e-3, "WOB (kN)", "(h) weight on bit",
                                                  1e-3 * s.top_drive.hook_load + 0 * results.res.t, "W0"))),
            ("i_tob", axes(lambda ax: _bit_series(ax, results, "tob", 1e-3, "TOB (kN m)", "(i) torque on bit",
                                                  1e-3 * results.res["drive.torque"], "top torque"))),
            ("j_normal_forces", axes(lambda ax: _series(ax, results, names, "normal_force", 1e-3, "F_N (kN)",
                                                        "(j) normal contact forces"))),
            ("k_friction_force", axes(lambda ax: _friction(ax, results, "bit_gauge",
                                                           "(k) bit friction vs pure-rolling force"))),
        ]
        return fig, specs
    bottom = next((n for n in names if n.startswith("stabilizer_node")), names[-1])
    top = "top_stabilizer" if "top_stabilizer" in names else names[0]
    centre_node = (s.bha.n_nodes + 1) // 2
    cg = next((n for n in names if n.endswith(f"node{centre_node}")), bottom)
    has_bit = results.has_bit() and "bit_gauge" in names
    w0 = 1e-3 * s.static_load + 0 * results.res.t
    table5 = "table 5" in s.name.lower()
    common = {
        "penetration": lambda ax, tag: _penetration(ax, results, f"({tag}) bit axial position"),
        "path": None,
        "top_orbit": lambda ax, tag: _orbit(ax, results, top, f"({tag}) upper stabilizer orbit"),
        "cg_orbit": lambda ax, tag: _orbit(ax, results, cg, f"({tag}) BHA C.G. (node {centre_node}) orbit"),
        "bottom_orbit": lambda ax, tag: _orbit(ax, results, bottom, f"({tag}) bottom stabilizer orbit"),
        "bit_orbit": lambda ax, tag: _orbit(ax, results, "bit_gauge" if "bit_gauge" in names else bottom,
                                            f"({tag}) drill-bit orbit"),
        "spin_speeds": lambda ax, tag: _spins(ax, results, f"({tag}) spin speeds"),
        "relative_velocities": lambda ax, tag: _series(ax, results, names, "v_rel", 1.0, "V_rel (m/s)",
                                                       f"({tag}) relative velocities"),
        "whirl_speeds": lambda ax, tag: _whirl(ax, results, f"({tag}) whirl speeds",
                                               theory_for=None if table5 else bottom),
        "wob": lambda ax, tag: _bit_series(ax, results, "wob", 1e-3, "WOB (kN)", f"({tag}) weight on bit", w0, "W0"),
        "tob": lambda ax, tag: _bit_series(ax, results, "tob", 1e-3, "TOB (kN m)", f"({tag}) torque on bit"),
        "normal_force": lambda ax, tag: _series(ax, results, [bottom], "normal_force", 1e-3, "F_N (kN)",
                                                f"({tag}) normal force, bottom stabilizer"),
        "friction": lambda ax, tag: _friction(ax, results, bottom, f"({tag}) friction vs pure-rolling force, "
                                                                   f"bottom stabilizer"),
        "rolling_status": lambda ax, tag: _rolling_status(ax, results, bottom, f"({tag}) pure rolling, bottom "
                                                                               f"stabilizer"),
        "penetration_velocity": lambda ax, tag: _penetration(ax, results, f"({tag}) bit axial velocity",
                                                             velocity=True),
    }
    order50 = ["penetration", "path", "top_orbit", "cg_orbit", "bottom_orbit", "bit_orbit", "spin_speeds",
               "relative_velocities", "whirl_speeds", "wob", "tob", "normal_force"]
    order51 = ["penetration", "path", "penetration_velocity", "top_orbit", "cg_orbit", "bottom_orbit", "bit_orbit",
               "spin_speeds", "relative_velocities", "whirl_speeds", "normal_force", "friction", "rolling_status",
               "wob", "tob"]
    fig, order = ("fig50", order50) if table5 else ("fig51", order51)
    for tag, key in zip("abcdefghijklmno", order):
        if key in ("penetration", "penetration_velocity", "path", "wob", "tob") and not has_bit:
            continue
        if key == "path":
            specs.append((f"{tag}_bit_path", functools.partial(_path3d, results=results,
                                                                title=f"({tag}) 3-D path of the bit")))
        else:
            draw = common[key]
            specs.append((f"{tag}_{key}", axes(functools.partial(lambda ax, d, t: d(ax, t), d=draw, t=tag))))
    return fig, specs


def figures(results) -> dict:
    import matplotlib.pyplot as plt
    fig_name, specs = _panel_specs(results)
    out = {}
    for name, draw in specs:
        fig = plt.figure(figsize=(6.0, 4.5))
        draw(fig)
        out[f"{fig_name}_{name}"] = fig
    return out


def meshcat_html(results, path, *, fps: float = 20.0, magnify: float | None = None) -> Path:
    """A standalone Meshcat HTML recording of the string in the hole.

    The string is drawn through its contact nodes (the FE nodes or the three lumps at
    nominal depths); lateral motion is magnified so that the clearance is a tenth of the
    drawn hole's length scale (``magnify``, default chosen from the largest clearance).
    """
    from pydrake.geometry import Cylinder, Meshcat, Rgba, Sphere
    from pydrake.math import RigidTransform, RotationMatrix

    s = results.scenario
    res = results.res
    if s.model == "lumped":
        depths = np.array([0.0, 90.0, 180.0])
    else:
        model = results.built.full_model
        depths = np.array([model.node_x[model.node_of(results.node_of[c]) - 1] for c in results.components])
    length = float(depths.max() - depths.min()) or 1.0
    clearances = np.array([results.geometry[c][1] for c in results.components])
    radii = np.array([results.geometry[c][0] for c in results.components])
    hole_radius = float(np.max(radii + clearances))
    if magnify is None:
        magnify = 0.02 * length / float(np.max(clearances))
    meshcat = Meshcat()
    meshcat.Delete("/drillstring")
    hole = Cylinder(magnify * hole_radius, length)
    meshcat.SetObject("/drillstring/hole", hole, Rgba(0.55, 0.45, 0.35, 0.2))
    meshcat.SetTransform("/drillstring/hole", RigidTransform([0.0, 0.0, -0.5 * (depths.min() + depths.max())]))
    steel = Rgba(0.6, 0.6, 0.65, 1.0)
    for k, c in enumerate(results.components):
        meshcat.SetObject(f"/drillstring/{c}", Sphere(magnify * radii[k]), Rgba(0.8, 0.3, 0.2, 1.0))
    for k in range(len(results.components) - 1):
        span = max(float(depths[k + 1] - depths[k]), 1e-3)
        meshcat.SetObject(f"/drillstring/segment{k}", Cylinder(0.5 * magnify * radii[k], span), steel)
    lateral = [results.lateral(c) for c in results.components]
    meshcat.StartRecording(frames_per_second=fps, set_visualizations_while_recording=False)
    times = np.arange(res.t[0], res.t[-1], 1.0 / fps) if res.t[-1] > res.t[0] else res.t[:1]
    samples = np.searchsorted(res.t, times).clip(0, res.t.size - 1)
    for t, i in zip(times, samples):
        points = np.array([[magnify * y[i], magnify * z[i], -d] for (y, z), d in zip(lateral, depths)])
        for k, c in enumerate(results.components):
            meshcat.SetTransform(f"/drillstring/{c}", RigidTransform(points[k]), time_in_recording=float(t))
        for k in range(len(points) - 1):
            a, b = points[k], points[k + 1]
            rotation = RotationMatrix.MakeFromOneVector((b - a) / np.linalg.norm(b - a), 2)
            meshcat.SetTransform(f"/drillstring/segment{k}", RigidTransform(rotation, 0.5 * (a + b)),
                                 time_in_recording=float(t))
    meshcat.StopRecording()
    meshcat.PublishRecording()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(meshcat.StaticHtml())
    return path
