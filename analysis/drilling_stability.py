"""Linear stability of steady drilling: the 2-DOF axial-torsional string with the Stribeck bit.

    from downhole_dynamics.analysis.drilling_stability import linear_model, stability_map
    model = linear_model(load_scenario(bit="stribeck", study=True).with_changes(rpm=60, wob=80e3))
    model.eigenvalues(), model.margins()        # growth rate, gain margin of the bit loop
    result = stability_map(rpms, wobs)          # growth rate and gain margin over rpm x WOB
    result.plot()["stability_map"]              # the predicted stick-slip boundary (over a simulated map)

Steady drilling on a flat formation (the bit model of
``systems.stribeck_bit`` with S0 = 0) is an equilibrium in the frame turning
with the table: x = W0 / K_c, phidot = Omega. With theta = phi - Omega t and
perturbations of (x, theta, xdot, phidot)::

    M  dx''     = -K_c dx - c_a dx'
    J  dphi''   = -K_p dtheta - (c + k_b) dphi' - k_w K_c dx

c = spin damping + pipe damping (to ground), k_b = dTOB/dphidot at (Omega, W0)
and k_w = dTOB/dWOB = a (mu(Omega) + sqrt(d_c / a)). Velocity weakening of
the Stribeck law (mu' < 0 above 1/sqrt(beta) rad/s) and the falling depth of
cut d_c = 2 pi ROP / Omega make k_b negative: negative damping. The axial
mode only forces the torsional one, so steady drilling is stable iff
c + k_b > 0; the stick-slip boundary is where that damping vanishes.

Frequency domain (python-control): the string's mobility G(s) = s / (J s^2 + c s
+ K_p) (bit speed per unit torque on the bit) closed by the bit's velocity
feedback k_b gives the loop L(s) = k_b G(s); its gain margin c / |k_b| (for
k_b < 0) is the factor by which the velocity weakening may grow before
stick-slip starts. :func:`diagram_jacobian` takes the Jacobian of the Drake
diagram itself (finite differences about the same steady state), an
independent check of these matrices.

Only the Stribeck bit with a constant-speed table and pipe damping to ground
(the scenario file's setting) is linearized here; the PDC bit's delay (its
depth of cut reads the bottom cut one blade pitch earlier) would add the
e^{-s tau} term of Richard, Germay and Detournay (2007) and is not done.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from downhole_dynamics import units
from downhole_dynamics.results import Results
from downhole_dynamics.validation import ParameterError

__all__ = ["DrillingLinearModel", "linear_model", "diagram_jacobian", "stability_map", "critical_wob",
           "StabilityMapResults"]


def _flat(scenario):
    """The scenario on a flat formation (S0 = 0) starting exactly at steady drilling."""
    if scenario.bit_kind != "stribeck":
        raise ParameterError(f"bit = {scenario.bit_kind!r}: the linear model covers the Stribeck bit only "
                             f"(the PDC bit's delay is not linearized)")
    top = scenario.top_drive
    if top.controller != "constant_speed" or top.damping_reference != "ground":
        raise ParameterError(f"top_drive.controller = {top.controller!r}, damping_reference = "
                             f"{top.damping_reference!r}: the linear model covers a constant-speed table "
                             f"with pipe damping to ground")
    return scenario.with_changes(bit=dataclasses.replace(scenario.bit, surface_amplitude=0.0), speed_ratio=1.0,
                            start="steady")


def _torque_on_bit(bit, speed: float, load: float) -> float:
    """Steady TOB (N m) at bit speed (rad/s) and WOB (N), W0 in the ROP law as in StribeckBit."""
    depth = float(bit.depth_of_cut(speed))
    return load * bit.radius * (float(bit.friction.coefficient(speed)) + math.sqrt(depth / bit.radius))


@dataclasses.dataclass(frozen=True)
class DrillingLinearModel:
    speed: float            # Omega, rad/s
    wob: float              # W0, N
    axial_mass: float       # M, kg
    axial_damping: float    # c_a, N s/m
    formation_stiffness: float  # K_c, N/m
    spin_inertia: float     # J, kg m^2
    pipe_stiffness: float   # K_p, N m/rad
    damping: float          # c = spin + pipe damping, N m s/rad
    bit_speed_slope: float  # k_b = dTOB/dphidot, N m s/rad
    bit_load_slope: float   # k_w = dTOB/dWOB, m

    @property
    def effective_damping(self) -> float:
        """c + k_b (N m s/rad): negative means steady drilling is unstable."""
        return self.damping + self.bit_speed_slope

    def A(self) -> np.ndarray:
        """State matrix on (dx, dtheta, dxdot, dphidot)."""
        M, J = self.axial_mass, self.spin_inertia
        return np.array([[0.0, 0.0, 1.0, 0.0],
                         [0.0, 0.0, 0.0, 1.0],
                         [-self.formation_stiffness / M, 0.0, -self.axial_damping / M, 0.0],
                         [-self.bit_load_slope * self.formation_stiffness / J, -self.pipe_stiffness / J, 0.0,
                          -self.effective_damping / J]])

    def eigenvalues(self) -> np.ndarray:
        values = np.linalg.eigvals(self.A())
        return values[np.argsort(-values.real)]

    @property
    def growth_rate(self) -> float:
        """Largest real part of the eigenvalues (1/s); > 0 is unstable steady drilling."""
        return float(np.max(np.linalg.eigvals(self.A()).real))

    @property
    def torsional_growth_rate(self) -> float:
        """Real part of the torsional pair, -(c + k_b) / 2J (1/s): the axial mode only forces it."""
        torsional = np.linalg.eigvals(self.A()[np.ix_([1, 3], [1, 3])])
        return float(np.max(torsional.real))

    def mobility(self):
        """control.TransferFunction G(s): bit speed (rad/s) per torque on the bit (N m)."""
        import control
        return control.tf([1.0, 0.0], [self.spin_inertia, self.damping, self.pipe_stiffness])

    def loop(self):
        """L(s) = k_b G(s): the bit's velocity feedback around the string (negative feedback)."""
        return self.bit_speed_slope * self.mobility()

    def margins(self) -> dict:
        """Gain and phase margins of the bit loop (python-control) and the torsional frequency."""
        import control
        gain_margin, phase_margin, crossover_phase, crossover_gain = control.margin(self.loop())
        return {"gain_margin": float(gain_margin), "phase_margin_deg": float(phase_margin),
                "phase_crossover_rad_s": float(crossover_phase), "gain_crossover_rad_s": float(crossover_gain),
                "torsional_frequency_rad_s": math.sqrt(self.pipe_stiffness / self.spin_inertia)}


def linear_model(scenario) -> DrillingLinearModel:
    """Linearize steady drilling of a Stribeck-bit 2-DOF scenario (see the module docstring)."""
    scenario = _flat(scenario)
    bit, string, top = scenario.bit, scenario.string, scenario.top_drive
    omega, load = scenario.speed, scenario.applied_load
    if not omega > 0:
        raise ParameterError(f"rpm = {units.rad_s_to_rpm(omega):.4g}: steady drilling needs a positive speed")
    # below the ROP threshold speed (C2 / (C1 W0))^2 the bit turns without cutting (d_c = 0)
    # central differences of the smooth steady law, step 1e-5 of the speed
    h = 1e-5 * omega
    slope = (_torque_on_bit(bit, omega + h, load) - _torque_on_bit(bit, omega - h, load)) / (2 * h)
    depth = float(bit.depth_of_cut(omega))
    return DrillingLinearModel(
        speed=omega, wob=load, axial_mass=string.axial_mass, axial_damping=string.axial_damping,
        formation_stiffness=bit.formation_stiffness, spin_inertia=string.spin_inertia,
        pipe_stiffness=top.pipe_stiffness, damping=string.spin_damping + top.pipe_damping,
        bit_speed_slope=slope,
        bit_load_slope=bit.radius * (float(bit.friction.coefficient(omega)) + math.sqrt(depth / bit.radius)))


def diagram_jacobian(scenario) -> np.ndarray:
    """df/dx of the Drake diagram (top drive, string, bit) at the same steady state, by finite
    differences (the systems have no AutoDiff); its nonzero eigenvalues are the linear model's."""
    from pydrake.systems.analysis import Simulator

    from downhole_dynamics.analysis.lyapunov import VectorField
    from downhole_dynamics.diagrams.axial_torsional import build_axial_torsional
    scenario = _flat(scenario)
    model = build_axial_torsional(scenario)
    simulator = Simulator(model.diagram)
    context = simulator.get_mutable_context()
    model.initial_conditions()(context)
    simulator.Initialize()            # modes: on bottom, slipping forward
    x = context.get_continuous_state_vector().CopyToVector()
    field = VectorField(model.diagram, x.size, "finite_difference", np.maximum(np.abs(x), 1e-3))
    scratch = model.diagram.CreateDefaultContext()
    scratch.SetTimeStateAndParametersFrom(context)
    return field.jacobian(scratch, context.get_time(), x)


def critical_wob(scenario, rpm: float, wob_range=(1e3, 1e6)) -> float:
    """WOB (N) at which c + k_b = 0 at ``rpm`` (NaN if the sign does not change in ``wob_range``)."""
    from scipy.optimize import brentq

    def damping(wob):
        return linear_model(scenario.with_changes(rpm=rpm, wob=wob)).effective_damping

    low, high = wob_range
    if damping(low) * damping(high) > 0:
        return math.nan
    return float(brentq(damping, low, high, xtol=1.0))


@dataclasses.dataclass
class StabilityMapResults(Results):
    rpm: np.ndarray             # rev/min
    wob: np.ndarray             # N
    growth_rate: np.ndarray     # (n_wob, n_rpm) 1/s
    gain_margin: np.ndarray     # (n_wob, n_rpm)
    effective_damping: np.ndarray   # (n_wob, n_rpm) N m s/rad
    boundary_wob: np.ndarray    # N, critical WOB per rpm (NaN where none in range)
    simulated: list | None = None   # rows of analysis.stick_slip_map (rpm, wob_N, ssi, ...): SweepResults.rows

    def tables(self):
        rpm, wob = np.meshgrid(self.rpm, self.wob)
        return {"stability": {"rpm": rpm.ravel(), "wob_N": wob.ravel(),
                              "growth_rate_per_s": self.growth_rate.ravel(), "gain_margin": self.gain_margin.ravel(),
                              "effective_damping_N_m_s_rad": self.effective_damping.ravel()},
                "boundary": {"rpm": self.rpm, "critical_wob_N": self.boundary_wob}}

    def summary(self):
        return {"unstable_cells": int(np.sum(self.growth_rate > 0)), "cells": int(self.growth_rate.size)}

    def figures(self):
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(7, 4.8))
        bound = np.nanmax(np.abs(self.growth_rate))
        mesh = ax.pcolormesh(self.rpm, self.wob / 1e3, self.growth_rate, cmap="coolwarm", vmin=-bound,
                             vmax=bound, shading="auto")
        fig.colorbar(mesh, ax=ax, label="growth rate of steady drilling (1/s)")
        ax.plot(self.rpm, self.boundary_wob / 1e3, "k-", lw=2, label="predicted stick-slip boundary (c + k_b = 0)")
        if self.simulated:
            rows = [r for r in self.simulated if np.isfinite(r.get("ssi", np.nan))]
            sticking = [r for r in rows if r.get("stick_fraction", 0) > 0]
            smooth = [r for r in rows if r.get("stick_fraction", 0) <= 0]
            ax.plot([r["rpm"] for r in sticking], [r["wob_N"] / 1e3 for r in sticking], "kx", ms=7,
                    label="simulated: bit sticks")
            ax.plot([r["rpm"] for r in smooth], [r["wob_N"] / 1e3 for r in smooth], "ko", mfc="none", ms=6,
                    label="simulated: no sticking")
        ax.set_xlabel("rotary speed (rpm)")
        ax.set_ylabel("weight on bit W0 (kN)")
        ax.set_ylim(self.wob[0] / 1e3, self.wob[-1] / 1e3)
        ax.set_title("linear stability of steady drilling (Stribeck bit, flat formation)")
        ax.legend(fontsize=7, loc="upper right")
        return {"stability_map": fig}


def stability_map(rpms, wobs, scenario=None, simulated=None) -> StabilityMapResults:
    """Growth rate, gain margin and effective damping over ``rpms`` x ``wobs`` (N), and the boundary."""
    from downhole_dynamics.diagrams.axial_torsional import load_scenario
    scenario = scenario if scenario is not None else load_scenario(bit="stribeck", study=True)
    rpms, wobs = np.asarray(rpms, float), np.asarray(wobs, float)
    if rpms.size == 0 or wobs.size == 0:
        raise ParameterError("stability_map: give at least one rpm and one WOB")
    growth = np.empty((wobs.size, rpms.size))
    margin = np.empty_like(growth)
    damping = np.empty_like(growth)
    for i, wob in enumerate(wobs):
        for j, rpm in enumerate(rpms):
            model = linear_model(scenario.with_changes(rpm=rpm, wob=wob))
            growth[i, j] = model.growth_rate
            damping[i, j] = model.effective_damping
            margin[i, j] = model.margins()["gain_margin"] if model.bit_speed_slope < 0 else math.inf
    boundary = np.array([critical_wob(scenario, rpm, (wobs[0] / 10, wobs[-1] * 10)) for rpm in rpms])
    return StabilityMapResults(rpm=rpms, wob=wobs, growth_rate=growth, gain_margin=margin,
                               effective_damping=damping, boundary_wob=boundary, simulated=simulated)
