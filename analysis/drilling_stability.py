"""Linear stability of steady drilling: the 2-DOF axial-torsional string with the Stribeck or PDC bit.

    from downhole_dynamics.analysis.drilling_stability import linear_model, stability_map
    model = linear_model(load_scenario(bit="stribeck", study=True).with_changes(rpm=60, wob=80e3))
    model.eigenvalues(), model.margins()        # growth rate, gain margin of the bit loop
    pdc = linear_model(load_scenario(bit="pdc", study=True).with_changes(rpm=100, wob=100e3))
    pdc.eigenvalues(), pdc.unstable_root_count(), pdc.loop()   # delay model; L(jw) as a control FRD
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

PDC bit: the state-dependent delay (Richard, Germay and Detournay 2007)
-----------------------------------------------------------------------
With the PDC bit (thesis eqs. 37-46) there is no formation spring: the depth
of cut of all blades is d = n (x(t) - x(t - tau)) with phi(t) - phi(t - tau)
= 2 pi / n. Steady drilling: d0 from W0 - c_a V0 = a xi eps d0 + a l sigma,
V0 = d0 Omega / 2 pi, tau0 = 2 pi / (n Omega). With x = V0 t + u and
phi = Omega t + theta the delay itself moves, dtau = -(theta - theta_tau) /
Omega, so to first order::

    dd = n [(u - u_tau) - v (theta - theta_tau)],    v = V0 / Omega = d0 / 2 pi
    M u''     = -c_a u' - K_w dd                     K_w = a xi eps
    J theta'' = -K_p theta - (c + k_f) theta' - K_t dd,  K_t = a^2 eps / 2,
                k_f = a^2/2 gamma l sigma mu'(Omega) (< 0: velocity weakening)

In the frequency domain u_tau = e^{-s tau0} u, and with Delta(s) = n (1 -
e^{-s tau0}), X = M s^2 + c_a s, T0 = J s^2 + c s + K_p, T = T0 + k_f s the
characteristic quasi-polynomial is::

    chi(s) = X (T - K_t v Delta) + K_w Delta T

(s = 0 is a root: the neutral shift of bit and bottom together). Dividing by
X T0 (stable, its root at 0 cancelled by Delta) gives the loop
L = k_f s / T0 + Delta (K_w T - K_t v X) / (X T0): the velocity weakening and
the regenerative cutting around the string. Its frequency response is
exact (python-control FrequencyResponseData); the number of roots in the
right half plane is the Nyquist count Z = -Delta arg(1 + L(j w), w: 0 -> inf) / pi
(open loop stable, L -> 0). The roots themselves come from a Pade
approximant of e^{-s tau0}, refined by Newton on chi(s); a test checks the
two agree.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from downhole_dynamics import units
from downhole_dynamics.results import Results
from downhole_dynamics.validation import ParameterError

__all__ = ["DrillingLinearModel", "PdcLinearModel", "linear_model", "pdc_linear_model", "diagram_jacobian", "stability_map", "critical_wob",
           "StabilityMapResults"]


def _check_top_drive(scenario):
    top = scenario.top_drive
    if top.controller != "constant_speed" or top.damping_reference != "ground":
        raise ParameterError(f"top_drive.controller = {top.controller!r}, damping_reference = "
                             f"{top.damping_reference!r}: the linear model covers a constant-speed table "
                             f"with pipe damping to ground")


def _flat(scenario):
    """The scenario on a flat formation (S0 = 0) starting exactly at steady drilling."""
    if scenario.bit_kind != "stribeck":
        raise ParameterError(f"bit = {scenario.bit_kind!r}: this is the Stribeck bit's linear model "
                             f"(the PDC bit's is pdc_linear_model, through linear_model)")
    _check_top_drive(scenario)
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


@dataclasses.dataclass(frozen=True)
class PdcLinearModel:
    """Steady drilling with the PDC bit, linearized with its delay (see the module docstring)."""
    speed: float            # Omega, rad/s
    wob: float              # W0 (applied load), N
    axial_mass: float       # M, kg
    axial_damping: float    # c_a, N s/m
    spin_inertia: float     # J, kg m^2
    pipe_stiffness: float   # K_p, N m/rad
    damping: float          # c = spin + pipe damping, N m s/rad
    blades: int             # n
    cutting_force_per_depth: float   # K_w = a xi eps, N/m
    cutting_torque_per_depth: float  # K_t = a^2 eps / 2, N
    friction_speed_slope: float      # k_f = dT_f/dphidot, N m s/rad
    depth_of_cut: float     # d0, m (all blades)
    PADE_ORDER = 10

    @property
    def delay(self) -> float:
        """tau0 = 2 pi / (n Omega), s: the time one blade pitch takes."""
        return 2.0 * math.pi / (self.blades * self.speed)

    @property
    def feed_per_radian(self) -> float:
        """v = V0 / Omega = d0 / 2 pi, m/rad."""
        return self.depth_of_cut / (2.0 * math.pi)

    @property
    def effective_damping(self) -> float:
        """c + k_f (N m s/rad): the torsional damping with the wear flats' velocity weakening."""
        return self.damping + self.friction_speed_slope

    @property
    def bit_speed_slope(self) -> float:
        return self.friction_speed_slope

    def _parts(self, s):
        s = np.asarray(s, complex)
        delta = self.blades * (1.0 - np.exp(-s * self.delay))
        X = self.axial_mass * s * s + self.axial_damping * s
        T0 = self.spin_inertia * s * s + self.damping * s + self.pipe_stiffness
        return delta, X, T0, T0 + self.friction_speed_slope * s

    def characteristic(self, s):
        """chi(s) = X (T - K_t v Delta) + K_w Delta T."""
        delta, X, _, T = self._parts(s)
        return (X * (T - self.cutting_torque_per_depth * self.feed_per_radian * delta)
                + self.cutting_force_per_depth * delta * T)

    def _characteristic_derivative(self, s):
        s = np.asarray(s, complex)
        delta, X, _, T = self._parts(s)
        d_delta = self.blades * self.delay * np.exp(-s * self.delay)
        dX, dT = 2 * self.axial_mass * s + self.axial_damping, 2 * self.spin_inertia * s + self.effective_damping
        kv = self.cutting_torque_per_depth * self.feed_per_radian
        return (dX * (T - kv * delta) + X * (dT - kv * d_delta)
                + self.cutting_force_per_depth * (d_delta * T + delta * dT))

    def loop_response(self, omega):
        """L(j omega) (omega in rad/s > 0): the bit's feedback around the string."""
        s = 1j * np.asarray(omega, float)
        delta, X, T0, T = self._parts(s)
        return (self.friction_speed_slope * s / T0
                + delta * (self.cutting_force_per_depth * T - self.cutting_torque_per_depth
                           * self.feed_per_radian * X) / (X * T0))

    def _frequency_grid(self):
        """0+ to a frequency past which |L| < 1/2 (no more encirclements), dense enough that the
        delay's e^{-j w tau} turns by < 0.2 rad between points."""
        M, J, n = self.axial_mass, self.spin_inertia, self.blades
        bound = max(4 * abs(self.friction_speed_slope) / J,
                    math.sqrt(16 * n * self.cutting_force_per_depth / M * (1 + abs(self.friction_speed_slope) / J)),
                    math.sqrt(16 * n * self.cutting_torque_per_depth * self.feed_per_radian / J),
                    10 * math.sqrt(self.pipe_stiffness / J), 10 * self.axial_damping / M)
        count = int(min(max(bound * self.delay / 0.2, 2000), 100000))
        low = np.logspace(-6, 0, 200) * min(1.0, 1.0 / self.delay)
        return np.unique(np.concatenate([low, np.linspace(low[-1], bound, count)]))

    def unstable_root_count(self) -> int:
        """Roots of chi in the right half plane (the s = 0 root excluded), by the Nyquist count."""
        omega = self._frequency_grid()
        phase = np.unwrap(np.angle(1.0 + self.loop_response(omega)))
        # from w -> 0 (L(0) real, 1 + L(0) > 0) to w_max; past it |L| < 1/2, so arg(1 + L) runs from
        # its wrapped value at w_max back to 0 without a turn
        total = (phase[-1] - phase[0]) - np.angle(1.0 + self.loop_response(omega[-1:]))[0]
        return int(round(-total / math.pi))

    def eigenvalues(self) -> np.ndarray:
        """Rightmost roots of chi (1/s), largest real part first: the roots of the Pade(10)
        quasi-polynomial below 10 / tau0 in frequency, each refined by Newton on chi itself."""
        import control
        num, den = control.pade(self.delay, self.PADE_ORDER)
        p, q = np.poly1d(num), np.poly1d(den)
        M, J, n = self.axial_mass, self.spin_inertia, self.blades
        X = np.poly1d([M, self.axial_damping, 0.0])
        T = np.poly1d([J, self.effective_damping, self.pipe_stiffness])
        kv = self.cutting_torque_per_depth * self.feed_per_radian
        # q chi = X (T q - K_t v n (q - p)) + K_w n (q - p) T
        polynomial = X * (T * q - kv * n * (q - p)) + self.cutting_force_per_depth * n * (q - p) * T
        seeds = polynomial.roots
        seeds = seeds[np.abs(seeds.imag) <= self.PADE_ORDER / self.delay]
        # the roots near the imaginary axis above the Pade range: seeds every 1/(2 tau0) along it
        top = self._frequency_grid()[-1]
        seeds = np.concatenate([seeds, 1j * np.arange(0.0, top, 0.5 / self.delay)])
        scale = math.sqrt(self.pipe_stiffness / J) + 1.0 / self.delay
        s = seeds.astype(complex)
        with np.errstate(all="ignore"):
            for _ in range(60):                  # Newton on chi, all seeds at once
                s = s - self.characteristic(s) / self._characteristic_derivative(s)
            residual = np.abs(self.characteristic(s) / self._characteristic_derivative(s))
        good = np.isfinite(s) & (residual < 1e-9 * scale) & (np.abs(s) > 1e-8 * scale)   # 0: the neutral root
        found = np.concatenate([s[good], np.conj(s[good])])     # chi is real: roots come in pairs
        roots = []
        for root in found[np.argsort(-found.real)]:
            if not any(abs(root - r) < 1e-6 * scale for r in roots):
                roots.append(complex(root))
        return np.array(roots)

    @property
    def growth_rate(self) -> float:
        """Largest real part of the roots (1/s); > 0 is unstable steady drilling."""
        return float(self.eigenvalues()[0].real)

    def loop(self):
        """control.FrequencyResponseData of L(j w) on the Nyquist grid."""
        import control
        omega = self._frequency_grid()
        return control.frd(self.loop_response(omega), omega)

    def margins(self) -> dict:
        """Gain and phase margins of L on its exact frequency response: the factor by which the
        bit-rock interaction (eps and sigma together) may grow before steady drilling loses
        stability, and the delay tau0 with the torsional and axial frequencies. Read off the
        Nyquist grid by linear interpolation between points, as control.margin(self.loop())
        does (a test checks they agree; python-control's FRD interpolation costs ~0.2 s a call)."""
        omega = self._frequency_grid()
        L = self.loop_response(omega)
        gain_margin = crossover_phase = math.inf
        # phase crossovers: Im L changes sign where Re L < 0
        for i in np.flatnonzero((np.sign(L.imag[:-1]) != np.sign(L.imag[1:])) & (L.real[:-1] < 0)):
            f = L.imag[i] / (L.imag[i] - L.imag[i + 1])
            value = -(L.real[i] + f * (L.real[i + 1] - L.real[i]))
            # the crossing nearest -1 (|log gm| least), python-control's choice
            if value > 0 and (math.isinf(gain_margin) or abs(math.log(value)) < abs(math.log(gain_margin))):
                gain_margin, crossover_phase = 1.0 / value, omega[i] + f * (omega[i + 1] - omega[i])
        phase_margin = crossover_gain = math.inf
        magnitude = np.abs(L) - 1.0
        for i in np.flatnonzero(np.sign(magnitude[:-1]) != np.sign(magnitude[1:])):
            f = magnitude[i] / (magnitude[i] - magnitude[i + 1])
            value = L[i] + f * (L[i + 1] - L[i])
            margin = (math.degrees(np.angle(value)) % 360.0) - 180.0
            if abs(margin) < abs(phase_margin):
                phase_margin, crossover_gain = margin, omega[i] + f * (omega[i + 1] - omega[i])
        return {"gain_margin": float(gain_margin), "phase_margin_deg": float(phase_margin),
                "phase_crossover_rad_s": float(crossover_phase), "gain_crossover_rad_s": float(crossover_gain),
                "delay_s": self.delay, "unstable_roots": self.unstable_root_count(),
                "torsional_frequency_rad_s": math.sqrt(self.pipe_stiffness / self.spin_inertia),
                "axial_cutting_frequency_rad_s": math.sqrt(self.blades * self.cutting_force_per_depth
                                                           / self.axial_mass)}


def pdc_linear_model(scenario) -> PdcLinearModel:
    """Linearize steady drilling of a PDC-bit 2-DOF scenario, delay included (module docstring)."""
    if scenario.bit_kind != "pdc":
        raise ParameterError(f"bit = {scenario.bit_kind!r}: pdc_linear_model needs the PDC bit")
    _check_top_drive(scenario)
    bit, string, top = scenario.bit, scenario.string, scenario.top_drive
    omega, load = scenario.speed, scenario.applied_load
    if not omega > 0:
        raise ParameterError(f"rpm = {units.rad_s_to_rpm(omega):.4g}: steady drilling needs a positive speed")
    steady = bit.steady_state(load, omega, string.axial_damping)     # refuses W0 <= W_f
    h = 1e-5 * omega
    mu_slope = (float(bit.friction.coefficient(omega + h)) - float(bit.friction.coefficient(omega - h))) / (2 * h)
    return PdcLinearModel(
        speed=omega, wob=load, axial_mass=string.axial_mass, axial_damping=string.axial_damping,
        spin_inertia=string.spin_inertia, pipe_stiffness=top.pipe_stiffness,
        damping=string.spin_damping + top.pipe_damping, blades=bit.blades,
        cutting_force_per_depth=bit.cutting_force_per_depth, cutting_torque_per_depth=bit.cutting_torque_per_depth,
        friction_speed_slope=bit.wear_flat_torque_per_mu * mu_slope, depth_of_cut=steady["depth_of_cut"])


def linear_model(scenario) -> DrillingLinearModel | PdcLinearModel:
    """Linearize steady drilling of a 2-DOF scenario (see the module docstring)."""
    if scenario.bit_kind == "pdc":
        return pdc_linear_model(scenario)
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
        model = linear_model(scenario.with_changes(rpm=rpm, wob=wob))
        # the Stribeck model is unstable iff c + k_b < 0; the PDC one by its rightmost root
        return -model.growth_rate if isinstance(model, PdcLinearModel) else model.effective_damping

    low, high = wob_range
    if scenario.bit_kind == "pdc":          # below W_f = a l sigma the PDC bit does not cut
        low = max(low, 1.001 * scenario.bit.wear_flat_force)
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
    bit: str = "stribeck"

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
        if self.bit == "pdc":
            # the delay-driven axial mode sets the PDC boundary, mostly in rpm: the zero contour
            if np.nanmin(self.growth_rate) < 0 < np.nanmax(self.growth_rate) and min(self.growth_rate.shape) > 1:
                ax.contour(self.rpm, self.wob / 1e3, self.growth_rate, levels=[0.0], colors="k", linewidths=2)
            ax.plot([], [], "k-", lw=2, label="predicted boundary (rightmost root on the imaginary axis)")
        else:
            ax.plot(self.rpm, self.boundary_wob / 1e3, "k-", lw=2, label="predicted stick-slip boundary (c + k_b = 0)")
        if self.simulated:
            rows = [r for r in self.simulated if np.isfinite(r.get("ssi", np.nan))]
            # the PDC bit's instability is the delay-driven axial mode: it shows first as bit bounce
            def unsteady(r):
                return r.get("stick_fraction", 0) > 0 or (self.bit == "pdc" and r.get("bounce_fraction", 0) > 0)
            sticking = [r for r in rows if unsteady(r)]
            smooth = [r for r in rows if not unsteady(r)]
            what = "sticks or bounces" if self.bit == "pdc" else "sticks"
            ax.plot([r["rpm"] for r in sticking], [r["wob_N"] / 1e3 for r in sticking], "kx", ms=7,
                    label=f"simulated: bit {what}")
            ax.plot([r["rpm"] for r in smooth], [r["wob_N"] / 1e3 for r in smooth], "ko", mfc="none", ms=6,
                    label=f"simulated: bit never {what.replace('sticks', 'stick').replace('bounces', 'bounce')}")
        ax.set_xlabel("rotary speed (rpm)")
        ax.set_ylabel("weight on bit W0 (kN)")
        ax.set_ylim(self.wob[0] / 1e3, self.wob[-1] / 1e3)
        ax.set_title("linear stability of steady drilling (PDC bit with its delay)" if self.bit == "pdc"
                     else "linear stability of steady drilling (Stribeck bit, flat formation)")
        ax.legend(fontsize=7, loc="upper right")
        return {"stability_map": fig, "margins": self._margin_figure()}

    def _margin_figure(self):
        """Gain margin of the bit loop against rpm, one line per WOB (1 = the stability boundary
        for the Stribeck bit; for the PDC bit the crossing nearest -1 of a loop with several)."""
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(7, 4))
        rows = np.linspace(0, self.wob.size - 1, min(self.wob.size, 6)).round().astype(int)
        for i in np.unique(rows):
            ax.semilogy(self.rpm, self.gain_margin[i], marker=".", label=f"W0 = {self.wob[i] / 1e3:.0f} kN")
        ax.axhline(1.0, color="k", lw=1)
        ax.set_xlabel("rotary speed (rpm)")
        ax.set_ylabel("gain margin of the bit loop (-)")
        ax.set_title("Nyquist gain margin against rpm and WOB (inf: no phase crossover)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        return fig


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
            if isinstance(model, PdcLinearModel):
                margin[i, j] = model.margins()["gain_margin"]
            else:
                margin[i, j] = model.margins()["gain_margin"] if model.bit_speed_slope < 0 else math.inf
    boundary = np.array([critical_wob(scenario, rpm, (wobs[0] / 10, wobs[-1] * 10)) for rpm in rpms])
    return StabilityMapResults(rpm=rpms, wob=wobs, growth_rate=growth, gain_margin=margin,
                               effective_damping=damping, boundary_wob=boundary, simulated=simulated,
                               bit=scenario.bit_kind)
