"""Steady drilling of the 2-DOF PDC model and the energy balance of a stick-slip run.

Closed form at constant table speed omega and static load W0 (axial damping
c_a to ground): the bit advances d per revolution, v = d omega / (2 pi), and
the axial balance W0 - c_a v = a xi eps d + a l sigma gives

    d   = (W0 - a l sigma) / (a xi eps + c_a omega / (2 pi))
    WOB = W_c + W_f = W0 - c_a v,  TOB = a^2/2 eps d + a^2/2 gamma l sigma mu(omega)
    pipe windup = (TOB + c_m omega) / k
"""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from downhole_dynamics.diagrams.axial_torsional import (add_axial_torsional, build_axial_torsional, load_scenario,
                                     run_axial_torsional)
from downhole_dynamics.diagrams.simulate import simulate
from downhole_dynamics.bit_rock import PdcBitParams


def test_closed_form_reproduces_thesis_initial_penetration():
    # FEM_Drillstring.m: Wf = a l sgma = 45,323 N, v0 = (Wo - Wf) w / (2 pi a eta eps) = 1.0342 mm/s,
    # d0 = 2 pi v0 / w = 0.517 mm at 120 rpm, Wo = 50 kN (digest §3.6.3, no axial damping)
    state = PdcBitParams().steady_state(50e3, 4 * math.pi)
    assert state["wob_friction"] == pytest.approx(45323, rel=1e-4)
    assert state["rop"] == pytest.approx(1.0342e-3, rel=1e-4)
    assert state["depth_of_cut"] == pytest.approx(0.517e-3, rel=1e-3)
    assert state["wob"] == pytest.approx(50e3, rel=1e-12)


def stable_case():
    """Thesis PDC bit at 120 rpm and 60 kN on a stiffer, less damped pipe, with strong
    axial damping (1e6 N s/m): without it the regenerative axial mode of the delay
    law is unstable and the bit bounces (Richard et al. 2007)."""
    s = load_scenario(bit="pdc").with_changes(rpm=120, wob=60e3)
    return s.with_changes(speed_ratio=0.9, accuracy=1e-8,
                     top_drive=dataclasses.replace(s.top_drive, pipe_stiffness=2000.0, pipe_damping=0.0),
                     string=dataclasses.replace(s.string, spin_damping=500.0, axial_damping=1e6))


def test_pdc_settles_at_closed_form_steady_state():
    s = stable_case()
    model = build_axial_torsional(s)
    expected = model.steady_state()
    res = run_axial_torsional(s, 6.0, log_period=1e-2)
    assert res.status == "completed" and not res.events       # no stick, no bounce
    # it starts 10 % slow and must converge; slowest mode e^(-t c_m / 2J) ~ 1e-6 at 6 s
    assert abs(res["bit_state.phidot"][0] / s.speed - 0.9) < 1e-12
    final = -1
    # d = n (x - P): an absolute error ~1e-9 m (accuracy 1e-8) in x becomes n x 1e-9, about
    # 1e-5 of d = 1.3 mm; WOB, TOB and ROP inherit it. The speed converges to 1e-6.
    np.testing.assert_allclose(res["bit_state.phidot"][final], s.speed, rtol=1e-6)
    np.testing.assert_allclose(res["bit.depth_of_cut"][final], expected["depth_of_cut"], rtol=1e-5)
    np.testing.assert_allclose(res["bit_state.xdot"][final], expected["rop"], rtol=1e-5)
    np.testing.assert_allclose(res["bit.rop"][final], expected["rop"], rtol=1e-5)
    np.testing.assert_allclose(res["bit.wob"][final], s.applied_load - s.string.axial_damping * expected["rop"],
                               rtol=1e-5)
    np.testing.assert_allclose(res["bit.wob_cutting"][final] + res["bit.wob_friction"][final],
                               expected["wob"], rtol=1e-5)
    np.testing.assert_allclose(res["bit.tob"][final], expected["tob"], rtol=1e-5)
    windup = res["table.angle"][final] - res["bit_state.phi"][final]
    np.testing.assert_allclose(windup, expected["windup"], rtol=1e-5)


class WorkMeter(LeafSystem):
    """Integrates the net power into the 2-DOF system: motor + hook load - dampers - rock.
    Integrated by the simulator itself, so steps end at the events where loads jump. The
    state is in MJ: Drake's accuracy is absolute, and 1e-8 J on 1e5 J would stall it."""
    SCALE = 1e-6

    def __init__(self, hook_load):
        super().__init__()
        self.hook_load = hook_load
        self.motor = self.DeclareVectorInputPort("motor", 2)
        self.pipe = self.DeclareVectorInputPort("pipe", 3)
        self.string = self.DeclareVectorInputPort("string_energy", 2)
        self.state = self.DeclareVectorInputPort("bit_state", 4)
        self.bit = self.DeclareVectorInputPort("bit_loads", 9)
        self.DeclareContinuousState(1)
        self.DeclareVectorOutputPort("work", 1, lambda c, o: o.SetFromVector(
            c.get_continuous_state_vector().CopyToVector()), prerequisites_of_calc={self.xc_ticket()})

    def DoCalcTimeDerivatives(self, context, derivatives):
        power_in = self.motor.Eval(context)[1] + self.hook_load * self.state.Eval(context)[2]
        power_out = self.string.Eval(context)[1] + self.pipe.Eval(context)[2] + self.bit.Eval(context)[8]
        derivatives.get_mutable_vector().SetFromVector([self.SCALE * (power_in - power_out)])


@pytest.mark.slow
def test_energy_balance_closes_through_stick_slip_and_bounce():
    """Work in (motor, hook load) = change of stored energy (bit kinetic + pipe spring; the
    table is kinematic) + damper losses + work on the rock, through sticks and bounces."""
    s = load_scenario(bit="pdc", study=True).with_changes(rpm=30, wob=120e3)    # first stick at 2.32 s
    builder = DiagramBuilder()
    model = add_axial_torsional(builder, s)
    meter = builder.AddSystem(WorkMeter(s.applied_load))
    for name, port in (("motor", model.top_drive.GetOutputPort("motor")),
                       ("pipe", model.top_drive.GetOutputPort("energy")),
                       ("string_energy", model.string.GetOutputPort("energy")),
                       ("bit_state", model.string.GetOutputPort("state")),
                       ("bit_loads", model.bit.GetOutputPort("bit_loads"))):
        builder.Connect(port, meter.GetInputPort(name))
    diagram = builder.Build()
    setup = model.initial_conditions()
    res = simulate(diagram, 2.6, set_initial_conditions=setup, accuracy=1e-8,
                   max_step_size=2e-3, log={**model.log_ports(), "meter": meter.get_output_port(0)},
                   log_period=1e-3)
    modes = {(e.from_mode, e.to_mode) for e in res.events}
    assert {("sliding_positive", "stuck"), ("stuck", "sliding_positive"), ("on_bottom", "off_bottom")} <= modes
    stored = res["energy.kinetic"] + res["pipe.spring"]
    work = res["meter"][:, 0] / WorkMeter.SCALE
    gross = np.max(np.abs(work)) + np.max(stored)
    # integration error of both sides at accuracy 1e-8 with ~1e4 steps: 1e-6 relative
    np.testing.assert_allclose(stored - stored[0], work, atol=1e-6 * gross, rtol=0)
    # the rock only ever absorbs energy on average
    assert np.trapezoid(res["bit.power"], res.t) > 0
