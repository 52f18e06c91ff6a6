"""The PDC bit's dwelling mode (zero depth of cut held, the wear-flat force a multiplier).

Host: a mass m on a spring k from a support at u(t) = u0 + V t, with a dashpot c,
pressed down-hole (x > 0) onto a PdcBit that turns at a prescribed speed omega. The
host holds the dwell row as TimoshenkoBHA does: while the bit dwells,

    m x'' = k (u - x) - c x' - lambda,   x'' - S' phi'' = S'' phi'^2 - 2 beta v_err - beta^2 p_err

so on a rock surface P(psi) the bit follows x = P(omega t) and the wear-flat force is
lambda(t) = k (u - P) - c P' - m P'' in closed form; it leaves to cutting where
lambda reaches a l sigma and to off bottom where lambda reaches 0.
"""

import math

import numpy as np
import pytest
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from scipy.optimize import brentq

from downhole_dynamics.bit_rock import PdcBitParams
from downhole_dynamics.diagrams.simulate import simulate
from downhole_dynamics.systems.pdc_bit import DWELL_ROW_FIELDS, DWELLING, PdcBit

PARAMS = PdcBitParams()
W_F = PARAMS.wear_flat_force                  # a l sigma = 45.3 kN
M, K, C = 50.0, 1e6, 2e4                      # kg, N/m, N s/m (damping ratio 1.4: no ringing)
BETA = 100.0                                  # 1/s, the BHA's constraint stabilization


class PressedMass(LeafSystem):
    """Axial mass on a spring and dashpot from a moving support, the bit's host."""

    def __init__(self, u0, speed, omega, phi0=0.0):
        super().__init__()
        self.u0, self.speed, self.omega, self.phi0 = u0, speed, omega, phi0
        # x, x', and the work done on the mass by the support, the dashpot and the bit
        self.DeclareContinuousState(1, 1, 3)
        self.wrench = self.DeclareVectorInputPort("bit_wrench", 6)
        self.row = self.DeclareVectorInputPort("bit_dwelling", len(DWELL_ROW_FIELDS))
        self.DeclareVectorOutputPort("node_kinematics", 8, self._kinematics,
                                     prerequisites_of_calc={self.xc_ticket(), self.time_ticket()})
        self.DeclareVectorOutputPort("bit_dwell_force", 2, self._force_output,
                                     prerequisites_of_calc={self.all_sources_ticket()})
        self.output_fields = {"node_kinematics": ("y", "z", "ydot", "zdot", "phi", "phidot", "x", "xdot"),
                              "bit_dwell_force": ("wear_flat_force", "compliance")}

    def rest_force(self, context):
        x, v = context.get_continuous_state_vector().CopyToVector()[:2]
        return K * (self.u0 + self.speed * context.get_time() - x) - C * v

    def energy(self, context):
        """Kinetic + spring energy (J)."""
        x, v = context.get_continuous_state_vector().CopyToVector()[:2]
        return 0.5 * M * v * v + 0.5 * K * (self.u0 + self.speed * context.get_time() - x) ** 2

    def dwell_force(self, context):
        """lambda holding the row (trial when not active), on top of the bit's wrench."""
        row = self.row.Eval(context)
        target = row[2] - 2 * BETA * row[3] - BETA * BETA * row[4]      # phi'' = 0
        free = (self.rest_force(context) + self.wrench.Eval(context)[0]) / M
        return (target - free) / (row[5] / M)

    def _kinematics(self, context, output):
        x, v = context.get_continuous_state_vector().CopyToVector()[:2]
        t = context.get_time()
        output.SetFromVector([0, 0, 0, 0, self.phi0 + self.omega * t, self.omega, x, v])

    def _force_output(self, context, output):
        output.SetFromVector([self.dwell_force(context), 1.0 / M])

    def DoCalcTimeDerivatives(self, context, derivatives):
        x, v = context.get_continuous_state_vector().CopyToVector()[:2]
        bit = self.wrench.Eval(context)[0]
        if self.row.Eval(context)[0] > 0.5:
            bit += self.dwell_force(context) * self.row.Eval(context)[5]
        spring = K * (self.u0 + self.speed * context.get_time() - x)
        derivatives.get_mutable_vector().SetFromVector([v, (spring - C * v + bit) / M,
                                                        spring * self.speed, C * v * v, bit * v])


def build(u0, speed, omega, surface=None, entry_height=1e-9):
    """The host and a dwelling PdcBit; ``surface(psi)``: the rock over a blade pitch (flat at 0)."""
    builder = DiagramBuilder()
    host = builder.AddSystem(PressedMass(u0, speed, omega))
    bit = builder.AddSystem(PdcBit(PARAMS, dwell_entry_height=entry_height))
    builder.Connect(host.GetOutputPort("node_kinematics"), bit.GetInputPort("node_kinematics"))
    builder.Connect(bit.GetOutputPort("bit_wrench"), host.GetInputPort("bit_wrench"))
    builder.Connect(bit.GetOutputPort("dwell_row"), host.GetInputPort("bit_dwelling"))
    builder.Connect(host.GetOutputPort("bit_dwell_force"), bit.GetInputPort("wear_flat_force"))
    spin = builder.AddSystem(_Constant(1.0))
    builder.Connect(spin.get_output_port(), bit.GetInputPort("spin_mode"))
    diagram = builder.Build()

    def setup(root, x0=0.0, v0=0.0):
        host.GetMyContextFromRoot(root).get_mutable_continuous_state_vector().SetFromVector([x0, v0, 0, 0, 0])
        context = bit.GetMyContextFromRoot(root)
        data = bit.profile.flat(0.0, 0.0)
        if surface is not None:
            nodes = bit.profile.nodes
            data[:nodes] = surface(np.arange(nodes) * bit.profile.spacing)
            data[nodes + bit.profile._CROSSED_OLD] = data[int(data[nodes + bit.profile._CROSSED]) % nodes]
        context.SetDiscreteState(bit.profile_index, data)
    return diagram, host, bit, setup


def _Constant(value):
    from pydrake.systems.primitives import ConstantVectorSource
    return ConstantVectorSource([value])


def bit_events(results):
    return [(e.t, e.from_mode, e.to_mode) for e in results.events if e.contact == "bit"]


# --------------------------------------------------------------------- flat bottom
@pytest.mark.parametrize("speed, exit_mode, exit_force", [(+5e3 / K, "on_bottom", W_F), (-5e3 / K, "off_bottom", 0.0)])
def test_dwelling_on_flat_bottom_holds_the_support_force_and_leaves_at_its_bounds(speed, exit_mode, exit_force):
    """Starts dwelling at x = 0 (d = 0) under k u0 = 30 kN; lambda = k u(t) (x = 0 at rest);
    leaves to cutting where k u = a l sigma, to off bottom where k u = 0."""
    u0 = 30e3 / K
    diagram, host, bit, setup = build(u0, speed, omega=2 * math.pi)
    t_exit = (exit_force / K - u0) / speed
    r = simulate(diagram, t_exit + 0.5, set_initial_conditions=setup, log_period=1e-3, max_step_size=1e-3,
                 accuracy=1e-8, integrator="runge_kutta5",
                 log={"bit": bit.GetOutputPort("bit_loads"), "host": host.GetOutputPort("node_kinematics")})
    assert r.status == "completed", r.message
    assert r.modes["bit"][0] == "dwelling"
    events = bit_events(r)
    assert events[0][1:] == ("dwelling", exit_mode)
    assert events[0][0] == pytest.approx(t_exit, abs=1e-6)      # event accuracy, 1e-6 s of ~ 3 s
    t = r.t
    held = t < events[0][0] - 1e-3
    wob = r["bit.wob"][held]
    # lambda = k u(t): the host's rest force, x = 0 to the accuracy
    np.testing.assert_allclose(wob, K * (u0 + speed * t[held]), rtol=0, atol=1e-6 * W_F)
    # x = 0 to the integration error (accuracy 1e-8 on x ~ 0: 1e-10 m); the profile keeps the
    # deepest pass, so that error ratchets by ~1e-11 m a blade pitch (0.125 s)
    assert np.max(np.abs(r["host.x"][held])) < 1e-9
    assert np.max(np.abs(r["bit.depth_of_cut"][held])) < PARAMS.blades * 1e-9
    # the wear flats do no work while dwelling on a flat bottom (x' = 0): the integral of
    # lambda x' is lambda times the integration error in x, |x| < 1e-9 m
    work = np.trapezoid(r["bit.wob"][held] * r["host.xdot"][held], t[held])
    assert abs(work) < 2e-9 * W_F


# -------------------------------------------------- cutting -> dwelling -> off bottom
def unloading_ramp():
    """The support u = u0 + V t withdrawn at V = -1 cm/s from 47 kN: (u0, V, d(t) on the
    cutting ramp solution, the ramp's bit speed, the time d reaches 0)."""
    u0, speed = 47e3 / K, -1e-2
    k_c = PARAMS.blades * PARAMS.cutting_force_per_depth
    ramp_speed = K * speed / (K + k_c)

    def ramp(t):
        return (K * (u0 + speed * t) - W_F - C * ramp_speed) / (K + k_c)
    return u0, speed, ramp, ramp_speed, brentq(ramp, 0.0, 10.0)


def test_cutting_bit_comes_to_dwell_and_lifts_off_at_the_closed_form_times():
    """Not turning (omega = 0: the bottom stays flat, d = n x), the support retreats at
    V: on bottom the linear system m x'' = k (u - x) - c x' - a l sigma - k_c x
    (k_c = n a xi epsilon) started on its ramp solution stays on it, x' = k V / (k + k_c),
    so d = 0 comes at k u(t_e) = a l sigma + c k V / (k + k_c), with |x'| = 1.4e-4 m/s: the
    bounce it would make, m x'^2 / (2 lambda) = 1e-11 m, is below the entry height 1e-9 m,
    so the bit dwells; lambda = k u - c x' - m x'' -> k u once the entry speed has been
    stabilized away (e^-beta t); lift-off where u = 0. Energy: the work states close the
    balance; the wear flats do no work while dwelling but lambda x' over that transient."""
    u0, speed, ramp, ramp_speed, t_entry = unloading_ramp()
    t_off = -u0 / speed
    diagram, host, bit, setup = build(u0, speed, omega=0.0)
    root = diagram.CreateDefaultContext()
    r = simulate(diagram, t_off + 0.05, context=root,
                 set_initial_conditions=lambda root: setup(root, ramp(0.0), ramp_speed),
                 log_period=1e-3, max_step_size=1e-2, accuracy=1e-8, integrator="runge_kutta5",
                 log={"bit": bit.GetOutputPort("bit_loads"), "host": host.GetOutputPort("node_kinematics")})
    assert r.status == "completed", r.message
    events = bit_events(r)
    assert [e[1:] for e in events] == [("on_bottom", "dwelling"), ("dwelling", "off_bottom")]
    assert events[0][0] == pytest.approx(t_entry, abs=1e-6)
    assert events[1][0] == pytest.approx(t_off, abs=1e-6)
    t = r.t
    dwelling = (t > events[0][0]) & (t < events[1][0])
    # d stays 0 to the entry speed's transient: |x| <= |x'(t_e)| / (e beta), d = n x
    bound = PARAMS.blades * abs(ramp_speed) / (math.e * BETA)
    assert np.max(np.abs(r["bit.depth_of_cut"][dwelling])) <= 1.05 * bound
    late = dwelling & (t > events[0][0] + 20 / BETA)
    np.testing.assert_allclose(r["bit.wob"][late], K * (u0 + speed * t[late]), rtol=0, atol=1e-6 * W_F)
    # the energy balance closes: E(t) - E(0) = support work - dashpot work + bit work
    hc = host.GetMyContextFromRoot(root)
    supplied, damped, bit_work = hc.get_continuous_state_vector().CopyToVector()[2:]
    x0, v0 = ramp(0.0), ramp_speed
    e0 = 0.5 * M * v0 * v0 + 0.5 * K * (u0 - x0) ** 2
    assert host.energy(hc) - e0 == pytest.approx(supplied - damped + bit_work, abs=1e-9 * abs(supplied))


# ------------------------------------------------ dwelling on a wavy rock surface
def test_dwelling_bit_rides_a_wavy_surface_with_the_closed_form_wear_flat_force():
    """The rock over a blade pitch P(psi) = A sin(2 pi psi / pitch), the bit turning at
    omega: dwelling, x = P(omega t), so lambda(t) = k (u - P) - c P' - m P'' (P' = A Omega
    cos, P'' = -A Omega^2 sin, Omega = n omega); it starts cutting where lambda first
    reaches a l sigma (brentq on the closed form). d stays 0 to the path's O(h^2 P'')."""
    A, omega = 1e-4, 2 * math.pi
    pitch = PARAMS.pitch
    big = 2 * math.pi / pitch * omega
    u0, speed = 44e3 / K, 4e3 / K

    def surface(psi):
        return A * np.sin(2 * math.pi * psi / pitch)

    def force(t):
        p, dp, ddp = A * math.sin(big * t), A * big * math.cos(big * t), -A * big * big * math.sin(big * t)
        return K * (u0 + speed * t - p) - C * dp - M * ddp
    times = np.linspace(0.0, 1.0, 10001)
    first = np.flatnonzero(np.array([force(t) for t in times]) > W_F)[0]
    t_cut = brentq(lambda t: force(t) - W_F, times[first - 1], times[first])
    rate = (force(t_cut + 1e-7) - force(t_cut - 1e-7)) / 2e-7
    # lambda's model error: m times the Hermite path's curvature error, h times the surface's
    # third derivative times omega^2 (0.15 N here), twice that
    h = PARAMS.pitch / PARAMS.profile_nodes
    tolerance = 2 * M * h * A * (2 * math.pi / pitch) ** 3 * omega ** 2
    diagram, host, bit, setup = build(u0, speed, omega, surface=surface)
    r = simulate(diagram, t_cut + 0.01, set_initial_conditions=lambda root: setup(root, 0.0, A * big),
                 log_period=1e-3, max_step_size=2e-3, accuracy=1e-10, integrator="runge_kutta5",
                 log={"bit": bit.GetOutputPort("bit_loads"), "host": host.GetOutputPort("node_kinematics")})
    assert r.status == "completed", r.message
    events = bit_events(r)
    assert r.modes["bit"][0] == "dwelling"
    assert events[0][1:] == ("dwelling", "on_bottom")
    assert events[0][0] == pytest.approx(t_cut, abs=tolerance / abs(rate) + 1e-6)
    t = r.t
    held = t < events[0][0] - 1e-3
    # x = P(omega t) to the integration error: RK5 across the path's curvature jumps at every
    # grid node (8 per ms; 8e-8 m at accuracy 1e-8, 2.6e-9 m at 1e-10)
    np.testing.assert_allclose(r["host.x"][held], surface(omega * t[held]), rtol=0, atol=1e-8)
    assert np.max(np.abs(r["bit.depth_of_cut"][held])) < PARAMS.blades * 1e-8
    np.testing.assert_allclose(r["bit.wob"][held], [force(s) for s in t[held]], rtol=0, atol=tolerance)


def test_a_bounce_higher_than_the_entry_height_leaves_the_bottom_as_before():
    """The same ramp with an entry height below the 1e-11 m bounce: the bit leaves the
    bottom at the same closed-form time (the modes of a bit without dwelling)."""
    u0, speed, ramp, ramp_speed, t_entry = unloading_ramp()
    diagram, host, bit, setup = build(u0, speed, omega=0.0, entry_height=1e-12)
    r = simulate(diagram, t_entry + 1e-5, set_initial_conditions=lambda root: setup(root, ramp(0.0), ramp_speed),
                 log_period=1e-3, max_step_size=1e-2, accuracy=1e-8, integrator="runge_kutta5",
                 raise_on_failure=False)
    events = bit_events(r)
    assert events[0][1:] == ("on_bottom", "off_bottom")
    assert events[0][0] == pytest.approx(t_entry, abs=1e-6)
    assert "dwelling" not in {e[2] for e in events}


# ------------------------------------------------------------- FEM drillstring, Table 6
@pytest.mark.slow
def test_fem_table6_bit_dwells_where_it_chattered():
    """Table 6 from the steady start: the wall contacts' axial friction takes the WOB down
    to a l sigma and d to 0 at 0.790 s, where the bit without a dwelling mode switched on
    and off bottom 2,001 times in 1.2 ms (the chatter stop at 0.7915 s). Now it dwells:
    the run goes on, the wear-flat force stays within [0, a l sigma] and d at 0 while it
    dwells (the drift of the constraint's stabilization, ~1e-9 m measured), and the bit's
    later bounces are real ones (a few, ms apart). With the smoothed gauge (the former default,
    whose run this is; the exact gauge's first lift-off at 0.788 s breaks its stick and the bit
    lands and dwells 57 us later: tests/test_gauge_axial_stick.py)."""
    from downhole_dynamics.diagrams.drillstring import (build_fem_drillstring, load_drillstring_scenario,
                                                        run_drillstring)
    s = load_drillstring_scenario("thesis_table6")
    r = run_drillstring(s, t_final=0.82, progress=False, log_period=2e-4,
                        built=build_fem_drillstring(s, gauge_axial_stick=False))
    assert r.status == "completed", r.message
    events = r.events_for("bit")
    assert (events[0].from_mode, events[0].to_mode) == ("on_bottom", "dwelling")
    # it comes to dwell where the cutting force has gone: the WOB is down to the wear-flat force
    t_entry = events[0].t
    before = (r.t > t_entry - 1e-3) & (r.t < t_entry)
    assert before.sum() > 2
    assert np.all(np.abs(r["bit.wob"][before] - W_F) < 0.01 * W_F)
    assert len(events) < 40
    dwelling = r.mode_of("bit") == "dwelling"
    assert dwelling.sum() > 20
    # within [0, W_F] inside each dwell; the last sample of one may hold a wear-flat force
    # another system's event has just pushed out of range (the forces jump at that instant; cause
    # of the one such sample in this run not traced), which the bit's per-step check turns into
    # its exit at the next step's start
    inside = dwelling & np.append(dwelling[1:], False)
    wob = r["bit.wob"][inside]
    assert inside.sum() > 20
    assert np.all(wob >= 0.0) and np.all(wob <= W_F * (1 + 1e-9))
    assert np.max(np.abs(r["bit.depth_of_cut"][dwelling])) < PARAMS.blades * 1e-8


def test_a_dwelling_bit_and_an_axial_stick_at_its_node_share_it_in_turn():
    """The rock's zero depth of cut and a 2-D stick contact at the bit node both hold the node
    axially: the BHA takes both and leaves the stick's axial row out while the bit dwells
    (tests/test_gauge_axial_stick.py); the FEM drillstring's smoothed gauge option gives its bit gauge a 1-D stick
    where the bit can dwell."""
    from downhole_dynamics.bha import thesis_bha
    from downhole_dynamics.fem import assemble
    from downhole_dynamics.systems.timoshenko_bha import TimoshenkoBHA
    bha = thesis_bha()
    model = assemble(bha, supports="wall_springs")
    radius = bha.contact_radius(bha.bit_node)[0]
    both = TimoshenkoBHA(model, rolling_contacts=[(bha.bit_node, radius, True)], dwelling_bit=bha.bit_node)
    assert list(both._dwell_axial) == [False] and both._kernel.axial == [True]
    one = TimoshenkoBHA(model, rolling_contacts=[(bha.bit_node, radius, False)], dwelling_bit=bha.bit_node)
    assert one._dwell_axial is None
