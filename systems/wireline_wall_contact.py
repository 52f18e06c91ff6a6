"""Wall contact of every contact body of a wireline tool string, in one system.

::

    WirelineWallContact
      inputs:  kinematics (s, y_0..y_N, sdot, ydot_0..ydot_N): the tool-string state
      outputs: contact (per entry: f_s, f_y, F_n, t_s, t_y, v_t, v_t_bias; 7 blocks of n_entries;
                        the tangent blocks at touching entries only, 0 elsewhere),
               tangent (t_s, t_y of every entry; read at mode switches),
               normal_force (one column per contact body: F_n summed over both walls, N),
               energy (elastic_energy J, damping_power W)

The string moves in the vertical plane of the hole (see
:mod:`systems.wireline_tool_string`): ``s`` is the MD of the cable head,
``y_i`` the offset of node i from the hole axis towards the high side. Each
contact body (a sphere along the body, a centralizer, the nose) meets the low
wall and the high wall: two *entries*. For entry e the wall is the clearance
envelope ``G_e(md)`` (:func:`downhole_dynamics.wellbore.clearance_envelope`):
the body touches when its axis is ``G_e`` from the hole axis towards that wall.
Penetration along the wall normal is

    delta = -(G(md) + side * y) / sqrt(1 + G'(md)^2),    side = +1 low wall, -1 high wall

and the force is the impact law of the thesis (eq. 7)

    F = K delta^n + D(delta) * delta_dot,   D ramped linearly from 0 to D_max over delta in [0, d_ramp],

clipped at zero (the wall never pulls), acting along ``-grad(delta)``. The
elastic part is therefore exactly the gradient of ``K delta^(n+1)/(n+1)``
(conservative, reported as ``elastic_energy``) and the damping part only
dissipates (``damping_power <= 0``). Because the normal follows the wall
slope, a ledge (a wall narrowing down-hole) pushes the string back up-hole.

Friction is not applied here: the tool-string system owns the stick/slip
modes, and reads each entry's normal force ``F_n``, unit tangent
``(t_s, t_y)`` (axial component >= 0), tangential slip speed ``v_t`` and
``v_t_bias``, the part of dv_t/dt that is not from the accelerations
(``dv_t/dt = t_s sddot + t_y yddot_e + v_t_bias``: the tangent turns as the
entry moves over a curved wall). A stuck entry's constraint needs it, or its
slip drifts at ``v_t_bias / CONSTRAINT_STABILIZATION`` (a millimetre per second on a
ledge lip, and friction would do positive work).
``evaluate`` takes all entries together with numpy (the reference path); the envelopes are C^2
B-splines so force and normal are continuous. The derivatives' ``contact``
port computes every entry's gap but the rest only where it is negative (a few
of the hundreds of entries touch at a time); the ``tangent`` port gives the
wall tangent of every entry to the mode switches, which set the slip direction
of the entries not touching as well.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from downhole_dynamics.validation import ParameterError, check_positive, check_range, fmt
from downhole_dynamics.wellbore import (HIGH_SIDE, LOW_SIDE, UniformCubicBSpline, Wellbore,
                                        clearance_envelope)
from downhole_dynamics.wireline import DiscreteString, body_profile
from downhole_dynamics.systems import wireline_kernels

__all__ = ["ContactLaw", "WallTables", "WirelineWallContact", "CONTACT_BLOCKS"]

# the blocks of the contact port, each n_entries long
CONTACT_BLOCKS = ("f_s", "f_y", "normal", "t_s", "t_y", "v_t", "v_t_bias")
# per entry, besides the blocks: what the energy outputs use
ENERGY_TERMS = ("delta", "pen", "elastic", "magnitude", "delta_dot")


@dataclasses.dataclass(frozen=True)
class ContactLaw:
    """Impact law F = K delta^n + D(delta) delta_dot (thesis eq. 7); SI, K in N/m^n.

    The thesis gives no values (digest 1.2). Defaults: 1 kN at 1 mm with
    n = 1.5 (a centralizer carrying a quarter ton settles about 1.5 mm into
    rock and mud cake), and D_max = 4 kN s/m reached at 0.1 mm, which gives a
    restitution of about 0.5 for a segment hitting the wall. Stiffer walls
    change little but the step size (the contact modes set it with the joints).
    """

    stiffness: float = 1.0e3 / 1e-3 ** 1.5
    exponent: float = 1.5
    max_damping: float = 4.0e3
    damping_ramp: float = 1.0e-4

    def __post_init__(self):
        check_positive("contact.stiffness", self.stiffness, "N/m^n")
        check_range("contact.exponent", self.exponent, 1.0, 3.0)
        check_range("contact.max_damping", self.max_damping, 0.0, 1e7, "N s/m")
        check_positive("contact.damping_ramp", self.damping_ramp, "m")

    @classmethod
    def from_reference(cls, force: float, penetration: float, exponent: float = 1.5, **changes) -> "ContactLaw":
        """K from the force at a reference penetration: K = force / penetration^n."""
        check_positive("contact.force_at_reference", force, "N")
        check_positive("contact.reference_penetration", penetration, "m")
        check_range("contact.exponent", exponent, 1.0, 3.0)
        return cls(stiffness=force / penetration ** exponent, exponent=exponent, **changes)


class WallTables:
    """Clearance envelopes of every body kind against the low and high wall, as B-splines.

    Row ``2 * b`` is body kind b against the low wall, ``2 * b + 1`` against
    the high wall. The grid is the hole's own sampling (or ``spacing``) over
    ``[md_from, md_to]``.
    """

    def __init__(self, wellbore: Wellbore, string: DiscreteString, md_from: float, md_to: float,
                 spacing: float | None = None):
        hole = wellbore.hole
        if spacing is None:
            spacing = float(np.min(np.diff(hole.md))) if hasattr(hole, "md") else 0.00635
        self.spacing = spacing
        n = int(math.ceil((md_to - md_from) / spacing)) + 1
        self.md = md_from + np.arange(n) * spacing
        low = wellbore.radius(self.md, LOW_SIDE)
        high = wellbore.radius(self.md, HIGH_SIDE)
        rows = []
        for body in string.bodies:
            xi, r = body_profile(body.kind, spacing, **body.profile_args)
            rows.append(clearance_envelope(low, spacing, xi, r))
            rows.append(clearance_envelope(high, spacing, xi, r))
        self.envelopes = np.array(rows)
        self.spline = UniformCubicBSpline(self.md[0], spacing, self.envelopes)


class WirelineWallContact(LeafSystem):
    """Normal contact of all contact bodies with both walls (see the module docstring)."""

    def __init__(self, wellbore: Wellbore, string: DiscreteString, law: ContactLaw, md_from: float,
                 md_to: float, spacing: float | None = None, contacts=None, tables: WallTables | None = None,
                 name: str = "wall_contact", compiled: bool | None = None):
        """``contacts`` (indices into the string's contact bodies; default all) lets several systems share
        the work, e.g. one per contact body (the benchmark's baseline); ``tables`` shares their envelopes.
        ``compiled``: the derivatives' contact port from the numba loop
        (:mod:`~downhole_dynamics.systems.wireline_kernels`); default: when numba is installed."""
        super().__init__()
        self.set_name(name)
        self.string = string
        self.law = law
        self.tables = tables if tables is not None else WallTables(wellbore, string, md_from, md_to, spacing)
        contacts = np.arange(string.n_contacts) if contacts is None else np.asarray(contacts, dtype=int)
        self.contacts = contacts
        n_c = contacts.size
        # entries: every contact body against the low wall, then against the high wall
        self.entry_contact = np.concatenate([contacts, contacts])
        self.entry_side = np.concatenate([np.ones(n_c), -np.ones(n_c)])
        body = string.contact_body[contacts]
        self.entry_row = np.concatenate([2 * body, 2 * body + 1])
        self.entry_offset = string.contact_x[self.entry_contact]
        self.entry_interp = string.interpolation[self.entry_contact]           # (n_e, n_nodes)
        self.n_entries = self.entry_contact.size
        self.n_nodes = string.n_nodes
        # Horner coefficients of value, first and second derivative per (row, interval)
        spline = self.tables.spline
        poly = spline.poly
        inv_h = 1.0 / spline.h
        self.table = np.column_stack([poly, poly[:, 1] * inv_h, 2 * poly[:, 2] * inv_h, 3 * poly[:, 3] * inv_h,
                                      2 * poly[:, 2] * inv_h ** 2, 6 * poly[:, 3] * inv_h ** 2])
        self.value_table = np.ascontiguousarray(self.table[:, :4])       # gap: a0..a3
        self.slope_table = np.ascontiguousarray(self.table[:, 4:])       # slope and curvature: b1 b2 b3 c0 c1
        self.inv_h = inv_h
        self.u_offset = (self.entry_offset - spline.x0) * inv_h
        self.row_base = self.entry_row * spline.intervals
        # cable-head MDs for which every entry stays inside the table (one interval of margin)
        self.s_min = spline.x0 - float(self.entry_offset.min())
        self.s_max = spline.x0 + (spline.intervals - 1) * spline.h - float(self.entry_offset.max())
        self._check_fits(wellbore, md_from, md_to)

        # kinematics = the tool-string state (s, y_0..y_N, sdot, ydot_0..ydot_N)
        n = self.n_nodes
        n_kin = 2 + 2 * n
        self.sdot_index = 1 + n
        self.side_interp = self.entry_side[:, None] * self.entry_interp     # side * y at every entry
        self.inv_ramp = 1.0 / law.damping_ramp
        if compiled and not wireline_kernels.AVAILABLE:
            raise ParameterError("wall_contact: compiled=True needs numba (pip install numba)")
        self.compiled = wireline_kernels.AVAILABLE if compiled is None else bool(compiled)
        self._kernel_args = (self.u_offset, self.inv_h, self.row_base, self.value_table, self.slope_table,
                             self.entry_side, np.ascontiguousarray(self.side_interp),
                             np.ascontiguousarray(self.entry_interp), float(law.stiffness), float(law.exponent),
                             float(law.max_damping), float(self.inv_ramp))
        self._scratch_terms = np.empty((len(ENERGY_TERMS), self.n_entries))      # the contact port's kernel
        self._scratch_touching = np.empty(self.n_entries, dtype=np.intp)
        self.kinematics_port = self.DeclareVectorInputPort("kinematics", n_kin)
        # The contact port (read at every derivative evaluation) is computed directly: one Python callback
        # instead of two. The logged outputs share a cache entry; they are read once per logged sample.
        self._cache = self.DeclareCacheEntry(
            "contact state", ValueProducer(allocate=lambda: AbstractValue.Make(object()), calc=self._calc_cache),
            {self.kinematics_port.ticket()})
        deps = {self.kinematics_port.ticket()}
        self.DeclareVectorOutputPort("contact", len(CONTACT_BLOCKS) * self.n_entries, self._calc_contact,
                                     prerequisites_of_calc=deps)
        # t_s, t_y of every entry (the contact port has them at touching entries only): read at mode
        # switches, which set the slip direction of entries not touching too
        self.DeclareVectorOutputPort("tangent", 2 * self.n_entries, self._calc_tangent, prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("normal_force", n_c, self._calc_normal, prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("energy", 2, self._calc_energy, prerequisites_of_calc=deps)
        self.output_fields = {"normal_force": tuple(string.contact_label[k] for k in contacts),
                              "energy": ("elastic_energy", "damping_power")}

    def _check_fits(self, wellbore, md_from, md_to):
        """A body larger than the narrowest hole it will pass cannot be run."""
        r_min = wellbore.hole.min_radius_between(md_from, md_to)
        for body in self.string.bodies:
            if body.radius >= r_min:
                raise ParameterError(f"{body.name} OD = {fmt(2 * body.radius / 0.0254)} in: must be < the "
                                     f"narrowest hole diameter {fmt(2 * r_min / 0.0254)} in over MD "
                                     f"{fmt(md_from / 0.3048)}..{fmt(md_to / 0.3048)} ft")

    # -- evaluation -----------------------------------------------------------------------
    def _gaps(self, kinematics):
        """Radial gap (> 0: clear) of every entry, with the B-spline rows and local coordinates it used."""
        s = kinematics[0]
        if not self.s_min <= s <= self.s_max:
            raise RuntimeError(f"wall_contact: the cable head is at MD {s / 0.3048:.2f} ft, outside the tabulated "
                               f"hole window [{self.s_min / 0.3048:.2f}, {self.s_max / 0.3048:.2f}] ft")
        u = self.u_offset + s * self.inv_h
        i = u.astype(np.intp)
        t = u - i
        rows = self.row_base + i
        a0, a1, a2, a3 = self.value_table.take(rows, axis=0).T
        gap = a0 + t * (a1 + t * (a2 + t * a3)) + self.side_interp @ kinematics[1:1 + self.n_nodes]
        return gap, rows, t

    def _wall_terms(self, gap, t, b1, b2, b3, c0, c1, side, sdot, ydot_e, maximum, minimum):
        """The CONTACT_BLOCKS and the energy terms of entries from their gap and B-spline coordinates.

        One formula for both paths: numpy arrays (every entry, ``maximum = np.maximum``) or Python
        floats (one touching entry, ``maximum = max``: a few entries touch at a time, and for a
        handful floats cost less than numpy's per-call overhead).
        """
        g1 = b1 + t * (b2 + t * b3)
        g2 = c0 + t * c1
        cc = 1.0 + g1 * g1
        gamma = cc ** -0.5
        delta = -gap * gamma                                # penetration along the normal
        # d delta / d md, with gamma' = -g1 g2 gamma / cc; d delta / d y = -side * gamma
        slope = g1 * (gap * g2 / cc - 1.0)                  # q = grad_s / gamma
        grad_s = gamma * slope
        grad_y = -side * gamma
        delta_dot = grad_s * sdot + grad_y * ydot_e
        law = self.law
        pen = maximum(delta, 0.0)
        elastic = law.stiffness * pen ** law.exponent
        # damping ramped in linearly with penetration: continuous force from first touch
        magnitude = maximum(elastic + (law.max_damping * minimum(pen * self.inv_ramp, 1.0)) * delta_dot, 0.0)
        inv_norm = (grad_s * grad_s + gamma * gamma) ** -0.5
        t_s = gamma * inv_norm                              # unit tangent, axial component >= 0
        t_y = side * grad_s * inv_norm
        # t = (1, side q) / sqrt(1 + q^2) turns at dq/dt = dq/dmd|gap sdot + dq/dgap (g1 sdot + side ydot_e),
        # so dv_t/dt at fixed velocities is dq/dt (side ydot_e - q sdot) / (1 + q^2)^1.5
        g3 = c1 * self.inv_h
        dq_dmd = g2 * (gap * g2 / cc - 1.0) + g1 * gap * (g3 - 2.0 * g1 * g2 * g2 / cc) / cc
        dq_dt = dq_dmd * sdot + (g1 * g2 / cc) * (g1 * sdot + side * ydot_e)
        v_t_bias = dq_dt * (side * ydot_e - slope * sdot) * (1.0 + slope * slope) ** -1.5
        pull = -magnitude
        blocks = (pull * grad_s, pull * grad_y, magnitude / inv_norm, t_s, t_y, t_s * sdot + t_y * ydot_e, v_t_bias)
        return blocks, (delta, pen, elastic, magnitude, delta_dot)

    def evaluate(self, kinematics: np.ndarray) -> dict:
        """All entry quantities for a kinematics vector (pure numpy; also used for equilibria).

        Returns ``packed`` (the ``contact`` port vector, every block at every
        entry) and the intermediate arrays the energy outputs use.
        """
        gap, rows, t = self._gaps(kinematics)
        ydot_e = self.entry_interp @ kinematics[self.sdot_index + 1:]
        blocks, terms = self._wall_terms(gap, t, *self.slope_table.take(rows, axis=0).T, self.entry_side,
                                         kinematics[self.sdot_index], ydot_e, np.maximum, np.minimum)
        return {"packed": np.concatenate(blocks), **dict(zip(ENERGY_TERMS, terms))}

    def evaluate_touching(self, kinematics: np.ndarray) -> dict:
        """:meth:`evaluate` for the touching entries only (the derivatives' hot path).

        An entry touches when its gap is negative (``delta > 0``); the others
        carry no force, so only their gap is computed, and the touching ones
        (a few of the hundreds at a time) are evaluated one by one as Python
        floats. ``packed`` is the ``contact`` port vector: every force exact,
        the tangent blocks (t_s, t_y, v_t, v_t_bias) zero at entries that do
        not touch. The energy terms are those of the touching entries (the
        energy sums are unchanged: the others add zero).
        """
        if self.compiled:
            return self._evaluate_touching_compiled(kinematics)
        gap, rows, t = self._gaps(kinematics)
        touching = (gap < 0.0).nonzero()[0]
        packed = np.zeros(len(CONTACT_BLOCKS) * self.n_entries)
        if not touching.size:
            none = np.zeros(0)
            return {"packed": packed, **{name: none for name in ENERGY_TERMS}}
        sdot = float(kinematics[self.sdot_index])
        ydot_e = (self.entry_interp[touching] @ kinematics[self.sdot_index + 1:]).tolist()
        coefficients = self.slope_table[rows[touching]].tolist()
        side = self.entry_side[touching].tolist()
        entries = [self._wall_terms(g, u, *coefficient, sd, sdot, yd, max, min)
                   for g, u, coefficient, sd, yd in zip(gap[touching].tolist(), t[touching].tolist(), coefficients,
                                                         side, ydot_e)]
        packed.reshape(len(CONTACT_BLOCKS), self.n_entries)[:, touching] = np.array([e[0] for e in entries]).T
        terms = np.array([e[1] for e in entries]).T
        return {"packed": packed, **dict(zip(ENERGY_TERMS, terms))}

    def _evaluate_touching_compiled(self, kinematics):
        s = float(kinematics[0])
        if not self.s_min <= s <= self.s_max:
            self._gaps(kinematics)                 # raises the out-of-window error
        m, n = self.n_entries, self.n_nodes
        packed = np.empty(len(CONTACT_BLOCKS) * m)
        terms = np.empty((len(ENERGY_TERMS), m))
        touching = np.empty(m, dtype=np.intp)
        x = np.ascontiguousarray(kinematics, dtype=float)
        count = wireline_kernels.touching_kernel(s, float(x[self.sdot_index]), x[1:1 + n],
                                                        x[self.sdot_index + 1:], *self._kernel_args, packed,
                                                        terms, touching)
        return {"packed": packed, **dict(zip(ENERGY_TERMS, terms[:, :count]))}

    def contact_energy(self, c: dict) -> tuple[float, float]:
        """Elastic energy K delta^(n+1)/(n+1) (J) and damping power (W, <= 0) of an :meth:`evaluate` result."""
        energy = float(c["elastic"] @ c["pen"]) / (self.law.exponent + 1.0)
        damping_power = -float((c["magnitude"] - c["elastic"]) @ c["delta_dot"])
        return energy, damping_power

    def unpacked(self, kinematics: np.ndarray) -> dict:
        """:meth:`evaluate` with the packed entry arrays split by name (for tests and analysis)."""
        c = self.evaluate(kinematics)
        m = self.n_entries
        out = c["packed"]
        c.update({name: out[k * m:(k + 1) * m] for k, name in enumerate(CONTACT_BLOCKS)})
        return c

    def _calc_cache(self, context, value):
        value.set_value(self.evaluate_touching(self.kinematics_port.Eval(context)))

    def _calc_contact(self, context, output):
        if not self.compiled:
            output.SetFromVector(self.evaluate_touching(self.kinematics_port.Eval(context))["packed"])
            return
        # the kernel writes the port's own storage (no temporaries: read at every evaluation)
        self.write_contact(self.kinematics_port.EvalBasicVector(context).value(), output.get_mutable_value())

    def write_contact(self, kinematics, out):
        """The ``contact`` port vector of ``kinematics`` written into ``out`` by the compiled kernel
        (the port's calculation; the fused tool string calls it in its own derivatives)."""
        s = float(kinematics[0])
        if not self.s_min <= s <= self.s_max:
            self._gaps(kinematics)                 # raises the out-of-window error
        n = self.n_nodes
        wireline_kernels.touching_kernel(s, float(kinematics[self.sdot_index]), kinematics[1:1 + n],
                                         kinematics[self.sdot_index + 1:], *self._kernel_args, out,
                                         self._scratch_terms, self._scratch_touching)

    def _calc_tangent(self, context, output):
        m = self.n_entries
        output.SetFromVector(self.evaluate(self.kinematics_port.Eval(context))["packed"][3 * m:5 * m])

    def _calc_normal(self, context, output):
        m, n_c = self.n_entries, self.contacts.size
        normal = self._cache.Eval(context)["packed"][2 * m:3 * m]
        output.SetFromVector(normal[:n_c] + normal[n_c:])

    def _calc_energy(self, context, output):
        output.SetFromVector(self.contact_energy(self._cache.Eval(context)))
