"""TorsionalStick acceptance test: a 1-DOF torsional oscillator with Coulomb friction.

An inertia J on a spring k whose far end turns at constant speed Omega,
with static friction torque T_s and kinetic T_k < T_s, settles from the
first breakaway on in a periodic stick-slip cycle with closed form::

    Delta = (T_s - T_k) / k,  omega_n = sqrt(k / J),  A = hypot(Delta, Omega / omega_n)
    theta = atan2(Omega / omega_n, Delta)
    slip duration   = (pi + 2 theta) / omega_n
    stick duration  = 2 Delta / Omega
    slip angle      = Omega * slip duration + 2 Delta
    peak slip speed = Omega + A omega_n

The host below is a minimal LeafSystem using the reusable stick piece the
way the lumped string and the FE BHA do.
"""

import math

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from downhole_dynamics.diagrams.simulate import simulate
from downhole_dynamics.guards import require_finite
from downhole_dynamics.systems.torsional_stick import TorsionalStick


class CoulombOscillator(LeafSystem):
    output_fields = {"state": ("angle", "speed")}

    def __init__(self, inertia, stiffness, drive_speed, static_torque, kinetic_torque):
        super().__init__()
        self.inertia, self.stiffness, self.drive_speed = inertia, stiffness, drive_speed
        self.static_torque, self.kinetic_torque = static_torque, kinetic_torque
        self.DeclareContinuousState(1, 1, 0)
        self.stick = TorsionalStick(self, "disk", speed=lambda c: c.get_continuous_state_vector()[1],
                                    holding_torque=self.spring_torque,
                                    capacity=lambda c: (self.static_torque, self.static_torque),
                                    speed_index=1, initial="stuck")
        self.DeclareVectorOutputPort("state", 2, lambda c, o: o.SetFromVector(
            c.get_continuous_state_vector().CopyToVector()), prerequisites_of_calc={self.xc_ticket()})

    def spring_torque(self, context):
        angle = context.get_continuous_state_vector()[0]
        return self.stiffness * (self.drive_speed * context.get_time() - angle)

    def DoGetWitnessFunctions(self, context):
        return self.stick.witnesses(context)

    def get_modes(self, context):
        return self.stick.get_modes(context)

    def DoCalcTimeDerivatives(self, context, derivatives):
        angle, speed = context.get_continuous_state_vector().CopyToVector()
        direction = self.stick.direction(context)
        accel = 0.0 if direction == 0 else (self.spring_torque(context) - direction * self.kinetic_torque) / self.inertia
        xdot = np.array([speed, accel])
        require_finite(self, context, xdot)
        derivatives.get_mutable_vector().SetFromVector(xdot)


def closed_form(inertia, stiffness, drive_speed, static_torque, kinetic_torque):
    delta = (static_torque - kinetic_torque) / stiffness
    omega_n = math.sqrt(stiffness / inertia)
    theta = math.atan2(drive_speed / omega_n, delta)
    slip = (math.pi + 2 * theta) / omega_n
    return {"first_break": static_torque / (stiffness * drive_speed), "slip": slip,
            "stick": 2 * delta / drive_speed, "slip_angle": drive_speed * slip + 2 * delta,
            "peak_speed": drive_speed + math.hypot(delta, drive_speed / omega_n) * omega_n}


@pytest.mark.parametrize("kinetic_torque", [6.0, 9.0])
def test_coulomb_stick_slip_matches_closed_form(kinetic_torque):
    params = dict(inertia=1.0, stiffness=100.0, drive_speed=1.0, static_torque=10.0,
                  kinetic_torque=kinetic_torque)
    expected = closed_form(**params)
    builder = DiagramBuilder()
    disk = builder.AddSystem(CoulombOscillator(**params))
    diagram = builder.Build()

    def start_stuck(root):
        disk.stick.set_mode(disk.GetMyContextFromRoot(root), "stuck")

    res = simulate(diagram, 3.0, set_initial_conditions=start_stuck, accuracy=1e-10,
                   max_step_size=1e-3, log={"disk": disk.get_output_port(0)})
    events = res.events_for("disk")
    breaks = np.array([e.t for e in events if e.from_mode == "stuck"])
    sticks = np.array([e.t for e in events if e.to_mode == "stuck"])
    assert len(breaks) >= 3 and len(sticks) >= 3
    assert all(e.to_mode in ("stuck", "sliding_positive") for e in events)   # never turns backwards
    slips = sticks[:len(breaks)] - breaks[:len(sticks)]
    stuck = breaks[1:len(sticks) + 1] - sticks[:len(breaks) - 1]
    # event isolation is ~1e-12 s at accuracy 1e-10; 1e-4 relative is the bound
    np.testing.assert_allclose(breaks[0], expected["first_break"], rtol=1e-4)
    np.testing.assert_allclose(slips, expected["slip"], rtol=1e-4)
    np.testing.assert_allclose(stuck, expected["stick"], rtol=1e-4)

    angle, speed = res["disk.angle"], res["disk.speed"]
    modes = res.mode_of("disk")
    # the angle is exactly constant while stuck (phidot held at 0, not creeping)
    for t0, t1 in zip(sticks, breaks[1:]):
        during = (res.t > t0 + 1e-9) & (res.t < t1 - 1e-9)
        assert np.all(speed[during] == 0.0) and np.ptp(angle[during]) == 0.0
    stuck_angles = np.array([angle[(res.t > t0 + 1e-9) & (modes == "stuck")][0] for t0 in sticks])
    np.testing.assert_allclose(np.diff(stuck_angles), expected["slip_angle"], rtol=1e-4)
    # peak speed from samples every <= 1 ms: sampling error (omega_n h)^2 / 8 ~ 1e-5 relative
    first_slip = (res.t > breaks[0]) & (res.t < sticks[0])
    np.testing.assert_allclose(speed[first_slip].max(), expected["peak_speed"], rtol=1e-4)
