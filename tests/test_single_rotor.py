"""The 4-DOF single-rotor model (lateral + axial + torsional, step 3) with the wall contact.

Three independent checks of the structure and its wiring:

* with the bit off bottom, no imbalance coupling and Table 2's values it *is*
  the thesis's 3-DOF rotor-stator: it must reproduce issue 3's RotorStator
  (a separately written system with its own rolling KKT) event by event;
* centred and balanced (e = 0) it *is* the 2-DOF axial-torsional model: same
  stick-slip, bounce and events as AxialTorsionalString;
* in steady drilling its imbalance response is the Jeffcott whirl radius
  r = e w^2 / sqrt((wn^2 - w^2)^2 + (2 zeta wn w)^2).
"""

import dataclasses
import math

import numpy as np
import pytest

from downhole_dynamics.diagrams.axial_torsional import load_scenario, run_axial_torsional
from downhole_dynamics.diagrams.rotor_stator import load_scenario as load_table2
from downhole_dynamics.diagrams.rotor_stator import run_rotor_stator
from downhole_dynamics.diagrams.simulate import simulate
from downhole_dynamics.diagrams.single_rotor import SingleRotorScenario, build_single_rotor, load_single_rotor, run_single_rotor
from downhole_dynamics.bit_rock import StribeckBitParams
from downhole_dynamics.validation import ParameterError
from downhole_dynamics.systems._bit_base import OFF_BOTTOM
from downhole_dynamics.systems.single_rotor import SingleRotorParams
from downhole_dynamics.systems.top_drive import TopDriveParams


@pytest.mark.slow
def test_bit_off_bottom_reproduces_thesis_rotor_stator():
    t_final = 1.0            # 8 wall events (impacts and separations) from 0.72 s on
    table2 = load_table2().with_changes(t_final=t_final)
    ref = run_rotor_stator(table2, integrator="runge_kutta3", accuracy=1e-9, max_step_size=1e-3)
    r = table2.rotor
    scenario = SingleRotorScenario(
        bit_kind="stribeck", bit=StribeckBitParams(applied_load=0.0),
        rotor=SingleRotorParams(lateral_mass=r.mass, axial_mass=1.0,
                                    polar_inertia=r.polar_inertia - r.mass * r.eccentricity ** 2,
                                    lateral_stiffness=r.lateral_stiffness, lateral_damping=r.lateral_damping,
                                    spin_damping=r.torsional_damping, eccentricity=r.eccentricity,
                                    imbalance_coupling=False),
        contact=table2.contact,
        top_drive=TopDriveParams(speed=r.drive_speed, pipe_stiffness=r.torsional_stiffness, pipe_damping=0.0,
                                     hook_load=0.0))
    model = build_single_rotor(scenario)
    y, z, phi, ydot, zdot, phidot = table2.initial_state

    def setup(root):   # the bit 1 m above the formation: it never touches
        model.rotor.GetMyContextFromRoot(root).SetContinuousState([-1.0, y, z, phi, 0.0, ydot, zdot, phidot])

    ours = simulate(model.diagram, t_final, set_initial_conditions=setup, log=model.log_ports(),
                    accuracy=1e-9, max_step_size=1e-3, log_period=1e-3)
    wall = [(e.t, e.from_mode, e.to_mode) for e in ours.events_for("wall")]
    stator = [(e.t, e.from_mode, e.to_mode) for e in ref.events_for("stator")]
    assert len(stator) >= 4 and not ours.events_for("bit")
    assert [m for _, *m in wall] == [m for _, *m in stator]
    # two integrations of the same equations at accuracy 1e-9: events agree to 1e-6 s
    np.testing.assert_allclose([t for t, *_ in wall], [t for t, *_ in stator], atol=1e-6)
    on_ref = np.interp(ours.t, ref.t, ref["rotor.y"])
    np.testing.assert_allclose(ours["rotor.y"], on_ref, atol=1e-3 * table2.contact.clearance)


@pytest.mark.slow
def test_centred_balanced_rotor_is_the_2dof_model():
    """The simple case of test_stick_bounce_events (breakaway, bounce, landing, forward slip
    stopping into backward slip, stick, breakaway within 2.1 s) on both structures."""
    two = load_scenario(bit="stribeck").with_changes(rpm=40, wob=2e3)
    two = two.with_changes(start="rest", accuracy=1e-9, bit=dataclasses.replace(two.bit, formation_stiffness=1e6),
                      top_drive=dataclasses.replace(two.top_drive, pipe_stiffness=2000.0),
                      string=dataclasses.replace(two.string, spin_damping=5.0))
    st = two.string
    four = SingleRotorScenario(
        bit_kind="stribeck", bit=two.bit, contact=None, top_drive=two.top_drive, start="rest", accuracy=1e-9,
        rotor=SingleRotorParams(lateral_mass=1e3, axial_mass=st.axial_mass, polar_inertia=st.spin_inertia,
                                    lateral_stiffness=1e4, axial_damping=st.axial_damping,
                                    spin_damping=st.spin_damping))
    t_final = 2.1
    a = run_axial_torsional(two, t_final, log_period=1e-2, max_step_size=1e-3)
    b = run_single_rotor(four, t_final, log_period=1e-2, max_step_size=1e-3)
    ev_a = [(e.t, e.contact, e.to_mode) for e in a.events]
    ev_b = [(e.t, e.contact, e.to_mode) for e in b.events]
    assert {("bit_spin", "stuck"), ("bit_spin", "sliding_negative"), ("bit", "off_bottom")} <= {
        (c, m) for _, c, m in ev_a}
    assert [(c, m) for _, c, m in ev_a] == [(c, m) for _, c, m in ev_b]
    # the same equations integrated twice (the KKT stick row vs the 2-DOF's direct rule)
    np.testing.assert_allclose([t for t, *_ in ev_a], [t for t, *_ in ev_b], atol=1e-6)
    assert np.max(np.abs(b["rotor.y"])) == 0.0 and np.max(np.abs(b["rotor.z"])) == 0.0


def test_imbalance_response_is_jeffcott_whirl():
    """Steady drilling (the stable case of test_drilling_steady) with an imbalance and no
    wall: the lateral motion settles on the forced whirl of a damped Jeffcott rotor."""
    s = load_single_rotor().with_changes(rpm=120, wob=60e3)
    rotor = dataclasses.replace(s.rotor, lateral_stiffness=2e5, lateral_damping=2e4, axial_damping=1e6,
                                spin_damping=500.0, eccentricity=3e-3)
    s = s.with_changes(rotor=rotor, contact=None, speed_ratio=1.0, lateral_offset=0.0, accuracy=1e-8,
                  top_drive=dataclasses.replace(s.top_drive, pipe_stiffness=2000.0, pipe_damping=0.0))
    res = run_single_rotor(s, 4.0, log_period=1e-3)
    assert not res.events
    m, k, c, e, w = rotor.lateral_mass, rotor.lateral_stiffness, rotor.lateral_damping, rotor.eccentricity, s.speed
    expected = m * e * w ** 2 / math.hypot(k - m * w ** 2, c * w)
    late = res.t > 3.0
    radius = np.hypot(res["rotor.y"], res["rotor.z"])[late]
    # lateral transient exp(-c t / 2 m) = exp(-3 t) is 1e-4 at 3 s; the spin (e^(-2.3 t)) has
    # settled to 1e-3, and the whirl radius goes with w^2: 1e-3 relative
    np.testing.assert_allclose(radius, expected, rtol=1e-3)
    whirl = np.unwrap(np.arctan2(res["rotor.z"], res["rotor.y"]))[late]
    rate = np.polyfit(res.t[late], whirl, 1)[0]
    assert rate == pytest.approx(w, rel=1e-3)      # synchronous forward whirl


def test_bad_rotor_input_is_refused():
    with pytest.raises(ParameterError, match=r"rotor.lateral_mass = 0 kg: must be > 0"):
        SingleRotorParams(lateral_mass=0.0, axial_mass=1.0, polar_inertia=1.0, lateral_stiffness=1.0)
    s = load_single_rotor()
    with pytest.raises(ParameterError, match="must be < the clearance"):
        s.with_changes(lateral_offset=0.02)


def test_rolling_force_matches_rotor_stator_kkt():
    """The force that keeps the wall contact rolling (the 4-DOF KKT row) equals issue 3's
    RotorStator value (its closed-form 1x1 KKT, eq. 26 with the terms the thesis drops)
    at random states in contact; the bit is off bottom, the imbalance force-only."""
    from downhole_dynamics.diagrams.rotor_stator import build_rotor_stator

    table2 = load_table2()
    r = table2.rotor
    scenario = SingleRotorScenario(
        bit_kind="stribeck", bit=StribeckBitParams(applied_load=0.0), contact=table2.contact,
        rotor=SingleRotorParams(lateral_mass=r.mass, axial_mass=1.0,
                                    polar_inertia=r.polar_inertia - r.mass * r.eccentricity ** 2,
                                    lateral_stiffness=r.lateral_stiffness, lateral_damping=r.lateral_damping,
                                    spin_damping=r.torsional_damping, eccentricity=r.eccentricity,
                                    imbalance_coupling=False),
        top_drive=TopDriveParams(speed=r.drive_speed, pipe_stiffness=r.torsional_stiffness, pipe_damping=0.0,
                                     hook_load=0.0))
    ours, theirs = build_single_rotor(scenario), build_rotor_stator(table2)
    ours_root, theirs_root = ours.diagram.CreateDefaultContext(), theirs.diagram.CreateDefaultContext()
    # what initialization would find: the bit 1 m above the formation is off bottom
    ours.bit.GetMyContextFromRoot(ours_root).get_mutable_abstract_state(ours.bit.contact_index).set_value(OFF_BOTTOM)
    rng = np.random.default_rng(4)
    c = table2.contact.clearance
    for _ in range(20):
        radius, angle = c * (1 + 0.02 * rng.random()), 2 * np.pi * rng.random()
        y, z = radius * np.cos(angle), radius * np.sin(angle)
        ydot, zdot, phidot = rng.normal(0, 0.05), rng.normal(0, 0.05), rng.normal(12.0, 3.0)
        phi, t = rng.normal(0, 3.0), rng.uniform(0, 5.0)
        ours_root.SetTime(t)
        theirs_root.SetTime(t)
        ours.rotor.GetMyContextFromRoot(ours_root).SetContinuousState([-1.0, y, z, phi, 0.0, ydot, zdot, phidot])
        ours.top_drive.set_table(ours.top_drive.GetMyContextFromRoot(ours_root), angle=r.drive_speed * t)
        theirs.rotor.GetMyContextFromRoot(theirs_root).SetContinuousState([y, z, phi, ydot, zdot, phidot])
        lam_ours = ours.rotor.GetOutputPort("rolling_force").Eval(ours.rotor.GetMyContextFromRoot(ours_root))[0]
        lam_theirs = theirs.rotor.GetOutputPort("rolling_force").Eval(
            theirs.rotor.GetMyContextFromRoot(theirs_root))[0]
        # the same force from a 2x2 (bit stick-free) numpy KKT solve and a scalar formula: round-off
        assert lam_ours == pytest.approx(lam_theirs, rel=1e-9, abs=1e-9)
