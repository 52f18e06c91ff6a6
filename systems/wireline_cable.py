"""The logging cable: a spring K = EA/L between the drum (driven at constant speed) and the cable head.

::

    WirelineCable
      inputs:  kinematics (the tool-string state: s = cable-head MD at index 0, its speed at ``speed_index``)
      outputs: tension (head tension, N),
               cable (tension N, stretch m, drive_md m, drive_power W, damping_power W,
                      energy J, surface_tension N)

The thesis models the cable as one linear spring (digest 1.2, eqs. 2-3):
``K = EA / L`` with EA backed out of the cable's elongation coefficient
(``el``, strain per unit force), so ``K = 1 / (el * L)``: 4.8 N/mm at about
5,000 ft, 1.2 N/mm at 20,000 ft. The top of the spring moves at the drive
speed (8,000 ft/h down for running in; negative for pulling out).

A cable goes slack rather than pushing: tension = max(0, K e + c e_dot) with
stretch ``e = s - p(t) - L0``. ``slack = False`` keeps the thesis's linear
spring, which also pushes (its simulator's spring element). The optional
weight and drag of the cable in the hole above the tool (``weight_per_length``
and ``friction`` along the survey, steady soft-string, computed once by the
caller) change the tension seen at surface, not at the head:
``surface_tension = tension + surface_offset``; the cable's mass adds a third
of itself to the string's axial inertia (Rayleigh), which the tool-string
system takes from :attr:`CableParams.rayleigh_mass`.
"""

from __future__ import annotations

import dataclasses

from pydrake.systems.framework import LeafSystem

from downhole_dynamics.validation import ParameterError, check_finite, check_nonnegative, check_positive, fmt

__all__ = ["CableParams", "WirelineCable", "stiffness_from_elongation"]


def stiffness_from_elongation(elongation_coefficient: float, length: float) -> float:
    """K = 1 / (el * L) (N/m): eqs. (2)-(3) with EA = 1/el; ``el`` in 1/N (strain per newton)."""
    check_positive("cable.elongation_coefficient", elongation_coefficient, "1/N")
    check_positive("cable.length", length, "m")
    return 1.0 / (elongation_coefficient * length)


@dataclasses.dataclass(frozen=True)
class CableParams:
    """Cable spring and drive, SI.

    ``initial_tension`` sets the stretch at t = 0 (the drum position is
    placed so). ``surface_offset`` (N) is the steady weight-and-drag tension
    of the cable above the head; ``mass`` (kg) its mass.
    """

    stiffness: float
    drive_speed: float
    initial_tension: float = 0.0
    damping: float = 0.0
    slack: bool = True
    surface_offset: float = 0.0
    mass: float = 0.0

    def __post_init__(self):
        check_positive("cable.stiffness", self.stiffness, "N/m")
        check_finite("cable.drive_speed", self.drive_speed, "m/s")
        if abs(self.drive_speed) > 10.0:
            raise ParameterError(f"cable.drive_speed = {fmt(self.drive_speed)} m/s: valid range is [-10, 10] m/s")
        check_nonnegative("cable.initial_tension", self.initial_tension, "N")
        check_nonnegative("cable.damping", self.damping, "N s/m")
        check_finite("cable.surface_offset", self.surface_offset, "N")
        check_nonnegative("cable.mass", self.mass, "kg")

    @property
    def rayleigh_mass(self) -> float:
        """Mass the cable adds at its end for the axial motion (one third of it)."""
        return self.mass / 3.0


class WirelineCable(LeafSystem):
    """Linear cable spring with a constant-speed drive (see the module docstring)."""

    def __init__(self, params: CableParams, head_md0: float, kinematics_size: int, speed_index: int = 1):
        super().__init__()
        self.speed_index = speed_index
        self.set_name("cable")
        self.params = params
        self.head_md0 = float(head_md0)
        # drive position p(t) = p0 + v t, with p0 so that the stretch at t = 0 gives initial_tension
        self.p0 = self.head_md0 - params.initial_tension / params.stiffness
        self.kinematics_port = self.DeclareVectorInputPort("kinematics", kinematics_size)
        deps = {self.time_ticket(), self.kinematics_port.ticket()}
        self.DeclareVectorOutputPort("tension", 1, self._calc_tension, prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("cable", 7, self._calc_cable, prerequisites_of_calc=deps)
        self.output_fields = {"tension": ("tension",),
                              "cable": ("tension", "stretch", "drive_md", "drive_power", "damping_power",
                                        "energy", "surface_tension")}

    def drive_md(self, t: float) -> float:
        return self.p0 + self.params.drive_speed * t

    def evaluate(self, t: float, s: float, sdot: float) -> dict:
        p = self.params
        stretch = s - self.drive_md(t)
        rate = sdot - p.drive_speed
        elastic = p.stiffness * stretch
        if p.slack:
            tension = max(elastic + p.damping * rate, 0.0) if stretch > 0 else 0.0
            energy = 0.5 * p.stiffness * max(stretch, 0.0) ** 2
            spring = max(elastic, 0.0)
        else:
            tension = elastic + p.damping * rate
            energy = 0.5 * p.stiffness * stretch ** 2
            spring = elastic
        return {"tension": tension, "stretch": stretch, "drive_md": self.drive_md(t),
                # the drum holds the cable top against the tension and moves it at drive_speed
                "drive_power": -tension * p.drive_speed,
                "damping_power": -(tension - spring) * rate,
                "energy": energy, "surface_tension": tension + p.surface_offset}

    def _eval(self, context):
        u = self.kinematics_port.Eval(context)
        return self.evaluate(context.get_time(), u[0], u[self.speed_index])

    def tension(self, t: float, s: float, sdot: float) -> float:
        """The head tension alone (the hot path of :meth:`evaluate`)."""
        p = self.params
        stretch = s - self.p0 - p.drive_speed * t
        force = p.stiffness * stretch + p.damping * (sdot - p.drive_speed)
        if p.slack:
            return force if (stretch > 0.0 and force > 0.0) else 0.0
        return force

    def _calc_tension(self, context, output):
        u = self.kinematics_port.Eval(context)
        output[0] = self.tension(context.get_time(), u[0], u[self.speed_index])

    def _calc_cable(self, context, output):
        c = self._eval(context)
        output.SetFromVector([c[k] for k in self.output_fields["cable"]])
