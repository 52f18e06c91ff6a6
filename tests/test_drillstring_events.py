"""Event times of the lumped drillstring against an independent scipy reference
(reference/lumped_drillstring_events.py: the thesis's equations written out again,
DOP853 at rtol 1e-12 with event functions).

Table 3 with two changes that bring the events early in a short run: a rougher formation
(S0 = 5 mm, 3 lobes per revolution) so that the bit, landing at 0.19 s, bounces soon after,
and a bit-gauge clearance of 3 mm so that the first lateral impact comes at ~0.24 s. Until
that impact the reference needs no contact law, so the first landing, the first bounce and
the first impact are all computed exactly by both.

The lift-off is a slow crossing (x - S falls to zero with a small rate), so its time is only
as good as the axial state: at the scenario's accuracy 1e-6 it was 3e-6 s off, at 1e-8 it
is 1e-9 s off (measured), so this test runs at 1e-8.
"""

import dataclasses

import numpy as np
import pytest

from downhole_dynamics.diagrams.drillstring import load_drillstring_scenario, run_drillstring
from reference.lumped_drillstring_events import simulate_reference


def _scenario():
    s = load_drillstring_scenario("thesis_table3")
    contacts = list(s.contacts)
    contacts[2] = dataclasses.replace(contacts[2], clearance=3e-3)
    return s.with_changes(contacts=tuple(contacts), bit=dataclasses.replace(s.bit, surface_amplitude=5e-3, lobes=3))


def _reference_parameters(s) -> dict:
    p = s.string
    f = s.bit.friction
    return dict(m1=p.masses[0], m2=p.masses[1], m3=p.masses[2], J1=p.polar_inertias[0], J2=p.polar_inertias[1],
                J3=p.polar_inertias[2], I1=p.transverse_inertias[0], I2=p.transverse_inertias[1],
                I3=p.transverse_inertias[2], Kz_dp=p.pipe_axial_stiffness, Cz_dp=p.pipe_axial_damping,
                Kxy_dp=p.pipe_lateral_stiffness, Cxy_dp=p.pipe_lateral_damping, Kt_dp=p.pipe_tilt_stiffness,
                Kz_B=p.bha_axial_stiffness, Cz_B=p.bha_axial_damping, Kxy_B=p.bha_lateral_stiffness,
                Cxy_B=p.bha_lateral_damping, Kt_B=p.bha_tilt_stiffness, Kphi_B=p.bha_torsional_stiffness,
                k_T=s.top_drive.pipe_stiffness, omega=s.speed, C_f=p.spin_damping, C_fz=p.tilt_damping,
                e=p.unbalance, W0=s.top_drive.hook_load, K_c=s.bit.formation_stiffness, S0=s.bit.surface_amplitude,
                lobes=s.bit.lobes, a=s.bit.radius, C1=s.bit.rop_gain, C2=s.bit.rop_offset, mu0=f.mu0,
                alpha=f.alpha, beta=f.beta, nu=f.nu, clearances=[c.clearance for c in s.contacts])


@pytest.mark.slow
def test_first_landing_bounce_and_impact_match_the_reference():
    s = _scenario()
    q0, v0 = np.zeros((3, 6)), np.zeros((3, 6))
    q0[:, 0], q0[:, 1], q0[:, 2], v0[:, 3] = s.axial_offset, s.lateral_offset, s.lateral_offset, s.speed
    reference = simulate_reference(_reference_parameters(s), 0.4, q0, v0)
    kinds = [what for _, what in reference]
    assert kinds[:2] == ["lands", "bounce"] and kinds[-1].startswith("impact"), reference
    t_end = reference[-1][0] + 2e-3
    res = run_drillstring(s, t_final=t_end, progress=False, log_period=1e-3, accuracy=1e-8)
    ours = {}
    for event in res.events:
        if event.contact == "bit":
            ours.setdefault("lands" if event.to_mode == "on_bottom" else "bounce", event.t)
        elif event.from_mode == "free":
            ours.setdefault(f"impact:{('upper_stabilizer', 'bha_collar', 'bit_gauge').index(event.contact)}", event.t)
    first = {}
    for t, what in reference:
        first.setdefault(what, t)
    print("reference:", first, "ours:", ours)
    for what in ("lands", "bounce", kinds[-1]):
        assert ours[what] == pytest.approx(first[what], abs=1e-6), what
