"""PdcBit delay memory under a prescribed bit motion, against the analytic depth of cut.

The bit turns at 120 rpm, slows down (constant deceleration), stands still,
and restarts, while its axial position follows a known oscillation::

    x(t) = v phi(t) / omega + A sin(Omega t)

The rock at the blade's angle was last cut at the latest earlier time tau
the bit had the same angle modulo the blade pitch 2 pi / n (by the blade in
front, or by this blade after a reversal), so d(t) = n (x(t) - x(tau))
(eqs. 37-39: phi(t) - phi(t - t_n) = 2 pi / n). Before t = 0 the bit
drilled steadily (x = v t), the helical bottom PdcBit.set_steady_drilling
builds. With v t_n > 2 A the latest pass is also the deepest, which is
what the profile keeps.
"""

import math

import numpy as np
import pytest
from pydrake.systems.framework import (DiagramBuilder, LeafSystem, PublishEvent, WitnessFunctionDirection)
from scipy.optimize import brentq

from downhole_dynamics.diagrams.simulate import simulate
from downhole_dynamics.bit_rock import BottomHoleProfile, PdcBitParams
from downhole_dynamics.validation import ParameterError
from downhole_dynamics.systems.pdc_bit import PdcBit

OMEGA = 4 * math.pi                 # 120 rpm
AXIAL_FREQ = 2 * math.pi * 10.0     # 10 Hz axial oscillation
V, A = 5e-3, 1e-4                   # m/s, m; v t_n = 0.31 mm > 2 A


class SpeedProfile:
    """Bit speed piecewise linear in time through (times, speeds); angle = its integral
    (piecewise quadratic, phi(0) = 0, phi = omega t before t = 0)."""

    def __init__(self, times, speeds):
        self.times = np.asarray(times, float)
        self.speeds = np.asarray(speeds, float)
        steps = np.diff(self.times) * 0.5 * (self.speeds[1:] + self.speeds[:-1])
        self.angles = np.concatenate([[0.0], np.cumsum(steps)])

    def stop_times(self):
        """Corners of the speed profile and the times the speed passes through zero:
        the real bit's stick logic ends a step at every zero of phidot."""
        times = list(self.times[1:-1])
        for (t0, t1), (w0, w1) in zip(zip(self.times[:-1], self.times[1:]), zip(self.speeds[:-1], self.speeds[1:])):
            if w0 * w1 < 0:
                times.append(t0 + (t1 - t0) * w0 / (w0 - w1))
        return sorted(times)

    def speed(self, t):
        return float(np.interp(t, self.times, self.speeds))

    def angle(self, t):
        if t <= 0:
            return self.speeds[0] * t
        i = min(np.searchsorted(self.times, t, side="right") - 1, len(self.times) - 1)
        if i == len(self.times) - 1:
            return self.angles[-1] + self.speeds[-1] * (t - self.times[-1])
        dt, span = t - self.times[i], self.times[i + 1] - self.times[i]
        accel = (self.speeds[i + 1] - self.speeds[i]) / span
        return self.angles[i] + self.speeds[i] * dt + 0.5 * accel * dt * dt

    def latest_visit(self, t, pitch, orders=(1,)):
        """Latest tau < t with angle(tau) = angle(t) - k pitch for k in ``orders``."""
        best = -math.inf
        end = t - 1e-6      # the blade is at angle(t) itself at t: only earlier visits count
        grid = np.arange(-2 * pitch / abs(self.speeds[0]), end, 2e-4)
        if grid.size == 0 or grid[-1] < end:
            grid = np.append(grid, end)
        phis = np.array([self.angle(g) for g in grid])
        for k in orders:
            g = phis - (self.angle(t) - k * pitch)
            crossings = np.flatnonzero(np.sign(g[:-1]) * np.sign(g[1:]) < 0)
            if crossings.size:
                i = crossings[-1]
                tau = brentq(lambda s: self.angle(s) - (self.angle(t) - k * pitch), grid[i], grid[i + 1],
                             xtol=1e-14)
                best = max(best, tau)
        return best


class PrescribedBitMotion(LeafSystem):
    """Node kinematics from analytic functions of time; a clock state makes the
    integrator take steps, and witnesses end steps at the profile's corner times."""

    def __init__(self, angle, speed, position, velocity, switch_times):
        super().__init__()
        self.angle, self.speed, self.position, self.velocity = angle, speed, position, velocity
        self.DeclareContinuousState(1)
        self.DeclareVectorOutputPort("node_kinematics", 8, self._kinematics,
                                     prerequisites_of_calc={self.time_ticket()})
        self.DeclareVectorOutputPort("spin_mode", 1, self._mode, prerequisites_of_calc={self.time_ticket()})
        self._witnesses = [self.MakeWitnessFunction(f"corner at {ts}", WitnessFunctionDirection.kCrossesZero,
                                                    lambda c, ts=ts: c.get_time() - ts,
                                                    PublishEvent(lambda c, e: None))
                           for ts in switch_times]

    def DoGetWitnessFunctions(self, context):
        return self._witnesses

    def DoCalcTimeDerivatives(self, context, derivatives):
        derivatives.get_mutable_vector().SetFromVector([1.0])

    def _kinematics(self, context, output):
        t = context.get_time()
        output.SetFromVector([0, 0, 0, 0, self.angle(t), self.speed(t), self.position(t), self.velocity(t)])

    def _mode(self, context, output):
        speed = self.speed(context.get_time())
        output.SetFromVector([0.0 if speed == 0 else math.copysign(1.0, speed)])


def run_prescribed(params, t_final, max_step, profile, position, velocity):
    builder = DiagramBuilder()
    source = builder.AddSystem(PrescribedBitMotion(profile.angle, profile.speed, position, velocity,
                                                   profile.stop_times()))
    bit = builder.AddSystem(PdcBit(params))
    builder.Connect(source.get_output_port(0), bit.get_input_port(0))
    builder.Connect(source.get_output_port(1), bit.get_input_port(1))
    diagram = builder.Build()

    def steady_bottom(root):
        bit.set_steady_drilling(bit.GetMyContextFromRoot(root), angle=0.0, position=0.0,
                                depth_of_cut=params.blades * V * params.pitch / OMEGA)

    return simulate(diagram, t_final, set_initial_conditions=steady_bottom, accuracy=1e-10,
                    max_step_size=max_step, log={"bit": bit.get_output_port(2)})


def past_position(t, position):
    return V * t if t < 0 else position(t)


# stop from 0.195 to 0.225 s, stand still 0.1 s (one axial period), restart in 0.03 s;
# the axial speed is zero when the bit stops and restarts, so the rock left at the
# stop angle is smooth (a bit moving axially while it stands leaves a step there)
STOP = SpeedProfile([0.0, 0.195, 0.225, 0.325, 0.355, 1.0], [OMEGA, OMEGA, 0.0, 0.0, OMEGA, OMEGA])


def stop_position(t):
    return V * STOP.angle(t) / OMEGA + A * math.sin(AXIAL_FREQ * t)


def stop_velocity(t):
    return V * STOP.speed(t) / OMEGA + A * AXIAL_FREQ * math.cos(AXIAL_FREQ * t)


@pytest.mark.parametrize("max_step", [1e-3, 9e-3])
def test_depth_of_cut_matches_analytic_through_stop_and_restart(max_step):
    params = PdcBitParams()
    res = run_prescribed(params, 0.7, max_step, STOP, stop_position, stop_velocity)
    expected = np.array([params.blades * (stop_position(t) - past_position(STOP.latest_visit(t, params.pitch),
                                                                            stop_position))
                         for t in res.t])
    computed = res["bit.depth_of_cut"]
    # covers steady cutting, the slow-down, the stop (d oscillates with x while phi
    # stands still), the long delay after restart and normal cutting again
    assert res.t[-1] > 0.355 + 2 * params.pitch / OMEGA
    stopped = (res.t > 0.225) & (res.t < 0.325)
    assert np.ptp(computed[stopped]) > 1e-4
    # error sources: Hermite interpolation within a step (A Omega^4 h^4 / 384 ~ 3e-8 m at
    # h = 9 ms, times n) and the linear grid (512 nodes per pitch, ~1e-10 m)
    np.testing.assert_allclose(computed, expected, atol=1e-6, rtol=0)
    # while rotating forward on bottom, the bit's ROP output is d phidot / (2 pi)
    speeds = np.array([STOP.speed(t) for t in res.t])
    np.testing.assert_allclose(res["bit.rop"], computed * speeds / (2 * math.pi), rtol=1e-12, atol=1e-15)


def test_blades_do_not_recut_rock_after_backward_rotation():
    """Forward, reverse, turn back a fraction of a pitch, forward again: a blade turning
    back faces the rock it cut itself, and turning forward again it re-enters that rock
    (the latest pass), never the older pass of the blade in front."""
    params = PdcBitParams()
    ramp = 0.01
    profile = SpeedProfile([0.0, 0.2, 0.2 + ramp, 0.23, 0.23 + ramp, 0.6],
                           [OMEGA, OMEGA, -OMEGA, -OMEGA, OMEGA, OMEGA])

    def position(t):
        return V * t                   # steady axial feed, also while turning back

    res = run_prescribed(params, 0.5, 1e-3, profile, position, lambda t: V)
    t, d = res.t, res["bit.depth_of_cut"]
    taus = np.array([profile.latest_visit(ti, params.pitch, orders=(0, 1)) for ti in t])
    expected = params.blades * V * (t - taus)
    # the rock near the two turning angles has a square-root cusp in angle (the bit
    # moves axially while it turns round), which a grid cell cannot resolve: leave
    # out samples within 3 cells of them; everywhere else 2e-6 m
    turns = [profile.angle(0.2 + ramp / 2), profile.angle(0.23 + ramp / 2)]
    phis = np.array([profile.angle(ti) for ti in t])
    cell = params.pitch / params.profile_nodes
    far = np.ones_like(t, dtype=bool)
    for turn in turns:
        offset = np.mod(phis - turn + params.pitch / 2, params.pitch) - params.pitch / 2
        far &= np.abs(offset) > 3 * cell
    assert far.sum() > 0.8 * t.size
    np.testing.assert_allclose(d[far], expected[far], atol=2e-6)
    # turning back and forward again inside the swept range, the blades meet their own
    # latest cut, shallower than the older pass of the blade in front would give by the
    # axial feed between the two passes
    swept = (t > 0.2 + ramp) & (t < 0.23 + 2 * ramp) & far
    assert swept.sum() > 20
    older_pass = np.array([profile.latest_visit(ti, params.pitch, orders=(1,)) for ti in t[swept]])
    recut = params.blades * V * (t[swept] - older_pass)
    assert np.all(d[swept] < recut - 1e-4)


def test_step_longer_than_blade_pitch_is_refused():
    params = PdcBitParams(blades=8)
    steady = SpeedProfile([0.0, 1.0], [OMEGA, OMEGA])
    with pytest.raises(Exception, match="more than the blade pitch"):
        # 0.1 s at 4 pi rad/s = 1.26 rad > pitch 0.785 rad
        run_prescribed(params, 0.5, 0.1, steady, lambda t: V * t, lambda t: V)


def test_profile_record_keeps_deepest_cut():
    """Max semantics: a pass above the rock (after a bounce) removes nothing."""
    profile = BottomHoleProfile(blades=4, nodes=16)
    cut = profile.record(profile.flat(0.0, 0.0), 1.0, 0.5, 1e-3, 0.5, 1e-3)   # cuts down to 1 mm
    back = profile.record(cut, 2.0, 0.0, 1e-3, -0.5, 0.0)                     # back at 1 mm
    above = profile.record(back, 3.0, 0.5, -1e-3, 0.5, 0.0)                   # forward 1 mm above
    nodes = np.arange(1, int(0.5 / profile.spacing) + 1) % profile.nodes
    assert np.all(cut[nodes] > 0) and np.all(back[nodes] >= cut[nodes])
    np.testing.assert_array_equal(above[:profile.nodes], back[:profile.nodes])


@pytest.mark.parametrize("field, value, match", [
    ("blades", 0, "pdc.blades = 0: must be >= 1"),
    ("radius", 0.0, r"pdc.radius = 0 m: must be > 0"),
    ("radius", -0.1, r"pdc.radius = -0.1 m: must be > 0"),
    ("cutting_inclination", 1.2, r"pdc.cutting_inclination = 1.2 \(xi\): valid range is \(0, 1\]"),
    ("cutting_inclination", 0.0, r"valid range is \(0, 1\]"),
    ("intrinsic_specific_energy", -1.0, r"pdc.intrinsic_specific_energy = -1 Pa: must be >= 0"),
    ("contact_stress", -5.0, r"pdc.contact_stress = -5 Pa: must be >= 0"),
    ("wear_flat_length", -1e-3, r"pdc.wear_flat_length = -0.001 m"),
])
def test_bad_pdc_parameters_are_refused(field, value, match):
    with pytest.raises(ParameterError, match=match):
        PdcBitParams(**{field: value})
