"""First bounce and first stick of a simple 2-DOF case, against an independent reference.

Stribeck bit on a soft formation (K_c = 1e6 N/m), soft drill pipe (2000 N m/rad),
40 rpm, W0 = 2 kN, starting at rest on bottom with the pipe relaxed. Within
2.1 s the bit breaks away, bounces off the formation, lands, its forward slip
stops with the pipe unwound past zero so it slips backward, stops again and
sticks, and breaks away: every transition of both mode sets. The reference
(reference/bit_stribeck_2dof.py) writes the same equations out again in
plain scipy (DOP853, rtol 1e-12, terminal events).
"""

import dataclasses
import math
import pytest

from reference.bit_stribeck_2dof import simulate_reference

from downhole_dynamics.diagrams.axial_torsional import load_scenario, run_axial_torsional

T_FINAL = 2.1


def simple_case():
    s = load_scenario(bit="stribeck").with_changes(rpm=40, wob=2e3)
    return s.with_changes(start="rest", accuracy=1e-10,
                     bit=dataclasses.replace(s.bit, formation_stiffness=1e6),
                     top_drive=dataclasses.replace(s.top_drive, pipe_stiffness=2000.0),
                     string=dataclasses.replace(s.string, spin_damping=5.0))


def reference_events(s):
    b, f, st, td = s.bit, s.bit.friction, s.string, s.top_drive
    params = dict(M=st.axial_mass, J=st.spin_inertia, c_a=st.axial_damping, c_m=st.spin_damping,
                  c_g=td.pipe_damping, k=td.pipe_stiffness, omega=td.speed, windup0=0.0, W0=td.hook_load,
                  K_c=b.formation_stiffness, S0=b.surface_amplitude, lobes=b.lobes, a=b.radius,
                  C1=b.rop_gain, C2=b.rop_offset, mu0=f.mu0, alpha=f.alpha, beta=f.beta, gamma=f.gamma,
                  nu=f.nu)
    x0 = (td.hook_load / b.formation_stiffness, 0.0, 0.0, 0.0)   # at rest, on bottom under W0
    return simulate_reference(params, T_FINAL, x0)


@pytest.mark.slow
def test_first_bounce_and_first_stick_match_reference():
    s = simple_case()
    assert s.string.spin_damping == 5.0 and s.top_drive.damping_reference == "ground"
    res = run_axial_torsional(s, T_FINAL, max_step_size=1e-3, log_period=1e-2)
    ours = [(e.t, e.contact, e.to_mode) for e in res.events]
    ref = reference_events(s)
    # the case really contains the transitions we claim
    kinds = {(c, m) for _, c, m in ref}
    assert {("bit", "off_bottom"), ("bit", "on_bottom"), ("bit_spin", "stuck"),
            ("bit_spin", "sliding_negative"), ("bit_spin", "sliding_positive")} <= kinds
    assert [(c, m) for _, c, m in ours] == [(c, m) for _, c, m in ref]
    first = {}
    for t, contact, mode in ref:
        first.setdefault((contact, mode), t)
    ours_first = {}
    for t, contact, mode in ours:
        ours_first.setdefault((contact, mode), t)
    # Drake isolates witnesses to ~1e-2 x accuracy (1e-12 s); both integrations are
    # accurate to far better than 1e-6 s, the bound
    assert abs(ours_first[("bit", "off_bottom")] - first[("bit", "off_bottom")]) < 1e-6
    assert abs(ours_first[("bit_spin", "stuck")] - first[("bit_spin", "stuck")]) < 1e-6
    for (t_ours, *_), (t_ref, *_) in zip(ours, ref):
        assert math.isclose(t_ours, t_ref, abs_tol=1e-6)
