"""Sweep parameters as Drake Context numeric parameters: one built diagram serves every cell
of a sweep with exactly the results of freshly built ones, and AutoDiff through a parameter
gives its finite-difference derivative."""

import dataclasses

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient

from downhole_dynamics.bha import thesis_bha
from downhole_dynamics.diagrams.rotor_stator import (build_rotor_stator, load_scenario, run_rotor_stator,
                                                     shared_rotor_stator)
from downhole_dynamics.fem import assemble
from downhole_dynamics.systems.timoshenko_bha import TimoshenkoBHA
from downhole_dynamics.validation import ParameterError

SIGNALS = ("rotor.y", "rotor.z", "rotor.phi", "rotor.phidot", "stator.normal_force", "stator.tangential_force",
           "stator.whirl_speed", "energy.energy")


def _run(scenario, built=None):
    return run_rotor_stator(scenario, log_period=1e-3, progress=False, built=built)


def test_a_reused_rotor_stator_diagram_gives_exactly_the_results_of_fresh_ones():
    # two sweep cells (mu, omega) with different impact sequences within 1 s; the diagram is
    # built for a third scenario and serves both, each in a fresh Context with its parameters
    base = load_scenario().with_changes(t_final=1.0)
    cells = [base.with_changes(mu=0.15), base.with_changes(mu=0.07, omega=13.0)]
    built = build_rotor_stator(base.with_changes(mu=0.3, omega=15.0), fused=True)   # as run_rotor_stator builds
    for scenario in cells + cells[::-1]:               # order does not matter: nothing leaks between runs
        fresh, reused = _run(scenario), _run(scenario, built=built)
        assert fresh.status == reused.status == "completed"
        assert len(fresh.events) >= 8                  # impacts and separations: the hybrid path is exercised
        # the same event sequence and the same samples, bit for bit (same arithmetic, same steps)
        assert [(e.t, e.contact, e.from_mode, e.to_mode) for e in reused.events] == \
               [(e.t, e.contact, e.from_mode, e.to_mode) for e in fresh.events]
        assert np.array_equal(reused.t, fresh.t)
        for name in SIGNALS:
            assert np.array_equal(reused[name], fresh[name]), name
        assert reused.stats["derivative_evaluations"] == fresh.stats["derivative_evaluations"]
    first, second = (_run(s) for s in cells)
    assert [e.t for e in first.events] != [e.t for e in second.events]   # the cells really differ


def test_one_diagram_per_structure_and_other_structures_refused():
    scenario = load_scenario().with_changes(mu=0.1, t_final=0.5)
    a, b = shared_rotor_stator(scenario), shared_rotor_stator(scenario.with_changes(mu=0.2, omega=14.0))
    assert a.diagram is b.diagram and b.scenario.contact.friction.mu_kinetic == 0.2
    regularized = shared_rotor_stator(scenario.with_changes(friction_model="regularized"))
    assert regularized.diagram is not a.diagram
    with pytest.raises(ParameterError, match="differs from the built diagram"):
        a.for_scenario(scenario.with_changes(eccentricity=1e-4))
    with pytest.raises(ParameterError, match="only mu_static and mu_kinetic are Context parameters"):
        law = scenario.contact.friction
        a.contact.set_friction(a.contact.CreateDefaultContext(),
                               type(law)(mu_static=0.2, mu_kinetic=0.2, stribeck_decay=1.0))


def _bha_with_drive():
    bha = thesis_bha()
    model = assemble(bha, refine=1)
    assert model.drive_dof is not None and model.drive_stiffness > 0
    return bha, model


def _derivatives(system, context):
    return system.EvalTimeDerivatives(context).CopyToVector()


def _state_and_table(system, seed=3):
    rng = np.random.default_rng(seed)
    n = system.num_continuous_states()
    return 1e-3 * rng.standard_normal(n), np.array([0.7, 12.0])     # table (angle rad, speed rad/s)


def test_drive_stiffness_parameter_equals_an_assembled_model_with_that_stiffness():
    import dataclasses
    bha, model = _bha_with_drive()
    kT = 1.7 * model.drive_stiffness
    stiffer = assemble(dataclasses.replace(bha, drill_pipe=dataclasses.replace(bha.drill_pipe,
                                                                               torsional_stiffness=kT)), refine=1)
    x, table = _state_and_table(TimoshenkoBHA(model))
    values = []
    for system, stiffness in ((TimoshenkoBHA(model), kT), (TimoshenkoBHA(stiffer), None)):
        context = system.CreateDefaultContext()
        if stiffness is not None:
            system.set_drive_stiffness(context, stiffness)
        context.SetContinuousState(x)
        system.GetInputPort("rotary_table").FixValue(context, table)
        values.append((_derivatives(system, context),
                       system.GetOutputPort("energy").Eval(context),
                       system.GetOutputPort("drive_torque").Eval(context)))
    (f_param, e_param, tau_param), (f_model, e_model, tau_model) = values
    # the same physics by two routes: differences are round-off of K's top entry (~1e-16 relative)
    scale = np.max(np.abs(f_model))
    assert np.max(np.abs(f_param - f_model)) <= 1e-12 * scale
    np.testing.assert_allclose(e_param, e_model, rtol=1e-12, atol=1e-12 * np.max(np.abs(e_model)))
    np.testing.assert_allclose(tau_param, tau_model, rtol=1e-12)


def test_autodiff_through_the_drive_stiffness_matches_central_differences():
    _, model = _bha_with_drive()
    system = TimoshenkoBHA(model)
    x, table = _state_and_table(system)
    kT = model.drive_stiffness

    def f(stiffness):
        context = system.CreateDefaultContext()
        system.set_drive_stiffness(context, stiffness)
        context.SetContinuousState(x)
        system.GetInputPort("rotary_table").FixValue(context, table)
        return _derivatives(system, context)

    ad_system = system.ToAutoDiffXd()
    ad_context = ad_system.CreateDefaultContext()
    ad_system.set_drive_stiffness(ad_context, AutoDiffXd(kT, np.array([1.0])))   # unit gradient: d/d kT
    ad_context.SetContinuousState([AutoDiffXd(v) for v in x])                      # state: no gradient
    ad_system.GetInputPort("rotary_table").FixValue(ad_context, [AutoDiffXd(v) for v in table])
    ad_derivatives = ad_system.EvalTimeDerivatives(ad_context).CopyToVector()
    gradient = ExtractGradient(ad_derivatives)[:, 0]
    # the same values as the float path (object arithmetic sums in another order: round-off only)
    np.testing.assert_allclose([v.value() for v in ad_derivatives], f(kT), rtol=1e-12,
                               atol=1e-12 * np.max(np.abs(f(kT))))

    h = 1e-3 * kT
    central = (f(kT + h) - f(kT - h)) / (2 * h)
    # xdot is affine in kT (the spring torque kT (table - top) through M^-1), so the central
    # difference has no truncation error; what is left is round-off, at most a few eps |xdot| / h
    roundoff = 8 * np.finfo(float).eps * np.max(np.abs(f(kT))) / h
    assert np.max(np.abs(gradient)) > 1e3 * roundoff        # the derivative is far above the noise
    assert np.max(np.abs(gradient - central)) <= roundoff
    # and it is the spring's torque per unit stiffness on the top spin DOF, through M^-1
    n = model.n
    top = model.phys_rows([model.drive_dof])[0]
    expected = np.linalg.inv(0.5 * (model.M + model.M.T)) @ top * (table[0] - top @ x[:n])
    np.testing.assert_allclose(gradient[n:], expected, rtol=1e-9, atol=1e-12 * np.max(np.abs(expected)))
    np.testing.assert_array_equal(gradient[:n], 0.0)         # qdot = v does not depend on kT


def test_the_regime_sweep_builds_one_diagram_for_all_its_cells(monkeypatch):
    from downhole_dynamics.analysis import rotor_stator as cli
    from downhole_dynamics.diagrams import rotor_stator as diagrams
    builds = []
    real_build = diagrams.build_rotor_stator

    def counting_build(scenario, **kwargs):
        builds.append(scenario)
        return real_build(scenario, **kwargs)

    monkeypatch.setattr(diagrams, "build_rotor_stator", counting_build)
    # an eccentricity no other test uses: a structure this process has not built yet (0.1 % off Table 2)
    table2 = load_scenario()
    base = table2.with_changes(t_final=1.0, eccentricity=1.001 * table2.rotor.eccentricity)   # past the first impact
    results = cli.sweep(base, [0.05, 0.1], [12.0, 13.0], workers=1, progress=False)
    assert [r["status"] for r in results.rows] == ["done"] * 4
    assert len(builds) == 1                               # four cells, one diagram
    # each cell ran with its own mu and omega: four different impact histories
    # (the evaluation count alone may coincide: two cells here take 2940 each)
    assert len({(r["events"], r["mean_whirl_last2_rad_s"]) for r in results.rows}) == 4


@pytest.mark.parametrize("bit", ["pdc", "stribeck"])
def test_a_reused_axial_torsional_diagram_gives_exactly_the_results_of_fresh_ones(bit):
    """The stick-slip map's cells (rpm x WOB) on one built 2-DOF diagram: the set speed and W0
    (and the Stribeck ROP law's W0) are Context parameters, so a diagram built for a third
    operating point reproduces freshly built runs bit for bit: events, samples, evaluations."""
    from downhole_dynamics.diagrams.axial_torsional import (build_axial_torsional, load_scenario as load_2dof,
                                                            run_axial_torsional)

    base = load_2dof(bit=bit, study=True)
    built = build_axial_torsional(base.with_changes(rpm=150.0, wob=30e3))
    columns = ("bit_state.phidot", "bit_state.x", "bit.wob", "bit.rop", "motor.torque", "table.speed")
    events = 0
    for rpm, wob in ((60.0, 80e3), (40.0, 150e3), (120.0, 50e3), (60.0, 80e3)):
        cell = base.with_changes(rpm=rpm, wob=wob)
        fresh = run_axial_torsional(cell, 1.5, progress=False, log_period=5e-3)
        reused = run_axial_torsional(cell, 1.5, progress=False, log_period=5e-3, built=built)
        assert [(e.t, e.contact, e.to_mode) for e in reused.events] == [(e.t, e.contact, e.to_mode) for e in fresh.events]
        for column in columns:
            np.testing.assert_array_equal(reused[column], fresh[column], err_msg=column)
        assert reused.stats["derivative_evaluations"] == fresh.stats["derivative_evaluations"]
        events += len(fresh.events)
    assert events, "the cells must exercise the events (stick or bounce) for the check to mean something"


def test_a_shared_2dof_diagram_refuses_another_structure():
    from downhole_dynamics.diagrams.axial_torsional import build_axial_torsional, load_scenario as load_2dof

    base = load_2dof(bit="pdc", study=True)
    built = build_axial_torsional(base)
    other = base.with_changes(string=dataclasses.replace(base.string, spin_damping=2 * base.string.spin_damping))
    with pytest.raises(ParameterError, match="build a diagram for it"):
        built.for_scenario(other)
