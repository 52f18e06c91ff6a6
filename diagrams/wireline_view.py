"""Meshcat animation of a wireline run (:func:`animate`): the hole wall, the string,
its centralizers and nose, following the nose down the hole.

The public entry is :mod:`downhole_dynamics.diagrams.wireline`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from downhole_dynamics import units
from downhole_dynamics.validation import check_positive
from downhole_dynamics.wireline import discretize
from downhole_dynamics.diagrams.wireline_results import WirelineResult

__all__ = ["animate"]


def _to_meshcat(p):
    """(north, east, TVD) -> meshcat (east, north, up): right-handed, z up."""
    p = np.asarray(p)
    return np.stack([p[..., 1], p[..., 0], -p[..., 2]], axis=-1)


def animate(result: WirelineResult, meshcat=None, *, fps: float = 10.0, html_path=None, angles: int = 24,
            hole_step: float = units.in_to_m(3.0), view_ft: float = 30.0):
    """Animate a run in Meshcat: the hole wall (translucent), the string, centralizers and nose.

    Returns the Meshcat instance (a new local server if none is given; Drake
    serves its page offline). ``html_path`` also writes a standalone HTML file
    of the recording (``Meshcat.StaticHtml``).

    The view follows the nose: the scene moves so that the point a quarter of
    ``view_ft`` above the nose stays at the origin, and the camera looks at it
    from the side of the hole (square to the hole axis, from slightly above),
    ``view_ft`` of hole across the window. A whole string framed at once would be a thin line (130 ft of
    string in an 8.5 in hole); the viewer can still orbit and zoom out. The
    grid and axes are hidden: they sit at the origin, inside the hole.
    """
    from pydrake.geometry import Cylinder, Meshcat, Rgba, Sphere
    from pydrake.math import RigidTransform, RotationMatrix

    check_positive("fps", fps, "1/s")
    check_positive("view_ft", view_ft, "ft")
    if meshcat is None:
        meshcat = Meshcat()
    scenario = result.scenario
    wellbore, spec = scenario.wellbore, scenario.tool_string
    string = discretize(spec, units.in_to_m(0.25))
    centre = wellbore.centreline
    # the hole over the MD the run covers
    lo = float(np.min(result.head_md)) - units.ft_to_m(5.0)
    hi = min(float(np.max(result.nose_md)) + units.ft_to_m(5.0), wellbore.md_bottom)
    md = np.arange(max(lo, wellbore.md_top), hi, hole_step)
    phi = np.linspace(0.0, 2 * math.pi, angles, endpoint=False)
    t_axis, h_axis, r_axis, _, _, p_axis = centre.frame(md)
    radius = wellbore.radius(md[:, None], phi[None, :])
    ring = (p_axis[:, None, :] + radius[..., None] * (np.cos(phi)[None, :, None] * h_axis[:, None, :]
                                                       + np.sin(phi)[None, :, None] * r_axis[:, None, :]))
    vertices = _to_meshcat(ring.reshape(-1, 3)).T
    i, j = np.meshgrid(np.arange(md.size - 1), np.arange(angles), indexing="ij")
    a, b = i * angles + j, i * angles + (j + 1) % angles
    c, d = a + angles, b + angles
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([b, d, c], -1).reshape(-1, 3)]).T
    meshcat.Delete("/wireline")
    meshcat.SetTriangleMesh("/wireline/hole", vertices, faces.astype(np.int32), Rgba(0.55, 0.45, 0.35, 0.25))
    # the string: segments, centralizers, nose
    steel, teflon = Rgba(0.6, 0.6, 0.65, 1.0), Rgba(0.95, 0.95, 0.9, 1.0)
    r_body = spec.body_radius
    for k, length in enumerate(string.segment_length):
        meshcat.SetObject(f"/wireline/string/segment{k}", Cylinder(r_body, float(length)), steel)
    offsets = spec.centralizer_offsets
    if spec.centralizer is not None:
        c = spec.centralizer
        colour = teflon if c.material == "teflon" else steel
        for k in range(len(offsets)):
            meshcat.SetObject(f"/wireline/string/centralizer{k}", Cylinder(r_body + c.standoff, c.length), colour)
    nose_radius = r_body if spec.nose.kind == "hemisphere" else 0.5 * spec.nose.diameter
    meshcat.SetObject("/wireline/string/nose", Sphere(nose_radius),
                      steel if spec.nose.kind != "ball" else teflon)

    def frame(k):
        axis_md = result.head_md[k] + string.node_x
        _, h, _, _, _, p = centre.frame(axis_md)
        nodes = _to_meshcat(p + result.lateral[k][:, None] * h)
        return nodes

    def place(path, a, b, t):
        direction = b - a
        rotation = RotationMatrix.MakeFromOneVector(direction / np.linalg.norm(direction), 2)
        meshcat.SetTransform(path, RigidTransform(rotation, 0.5 * (a + b)), time_in_recording=t)

    def along(nodes, x):
        s = np.clip(np.searchsorted(string.node_x, x, side="right") - 1, 0, string.n_nodes - 2)
        f = (x - string.node_x[s]) / string.segment_length[s]
        return nodes[s] + f * (nodes[s + 1] - nodes[s]), nodes[s], nodes[s + 1]

    # the camera: square to the hole axis at the nose's start, from 20 deg above the horizontal side
    # view, far enough for view_ft of hole across a 75 deg (vertical) field of view at a 16:9 window
    start_nodes = frame(0)
    axis = start_nodes[-1] - start_nodes[-2]
    axis /= np.linalg.norm(axis)
    side = np.cross(axis, [0.0, 0.0, 1.0])
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-9 else np.array([1.0, 0.0, 0.0])
    half_width = 0.5 * units.ft_to_m(view_ft)
    distance = half_width / (math.tan(math.radians(37.5)) * 16.0 / 9.0)
    look = math.radians(20.0)
    lead = 0.5 * half_width * axis            # the view centre, up the string from the nose
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)
    meshcat.SetCameraPose(distance * (math.cos(look) * side + math.sin(look) * np.array([0.0, 0.0, 1.0])),
                          np.zeros(3))

    def draw(k, t):
        """The string at sample k; ``t`` None: now (what the page shows before it plays), else recorded."""
        nodes = frame(k)
        meshcat.SetTransform("/wireline", RigidTransform(-(nodes[-1] - lead)), time_in_recording=t)   # follow the nose
        for s in range(string.n_nodes - 1):
            place(f"/wireline/string/segment{s}", nodes[s], nodes[s + 1], t)
        for m, x in enumerate(offsets):
            point, a, b = along(nodes, x)
            place(f"/wireline/string/centralizer{m}", point - 0.5 * (b - a) / np.linalg.norm(b - a) * 1e-3,
                  point + 0.5 * (b - a) / np.linalg.norm(b - a) * 1e-3, t)
        meshcat.SetTransform("/wireline/string/nose", RigidTransform(nodes[-1]), time_in_recording=t)

    draw(0, None)
    meshcat.StartRecording(frames_per_second=fps, set_visualizations_while_recording=False)
    times = np.arange(result.t[0], result.t[-1], 1.0 / fps)
    samples = np.searchsorted(result.t, times).clip(0, result.t.size - 1)
    for t, k in zip(times, samples):
        draw(k, t)
    meshcat.StopRecording()
    meshcat.PublishRecording()
    if html_path is not None:
        path = Path(html_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(meshcat.StaticHtml())
    return meshcat
