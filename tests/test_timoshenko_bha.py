"""TimoshenkoBHA LeafSystem: energy, dissipation, linearization, exact rolling
constraint, reduced models with the same ports, and the NaN guard."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Sine

from downhole_dynamics.analysis.modal import craig_bampton, damped_modes, frequency_errors
from downhole_dynamics.diagrams.simulate import SimulationError, simulate
from downhole_dynamics.bha import MudDamping, thesis_bha
from downhole_dynamics.conventions import DOFS_PER_NODE, LAT_Y, LAT_Z, SPIN
from downhole_dynamics.fem import assemble
from downhole_dynamics.systems.timoshenko_bha import TimoshenkoBHA
from downhole_dynamics.analysis.linear_models import linearize_matrices

RPM120 = 120 * np.pi / 30


def undamped_thesis_bha():
    bha = thesis_bha()
    dp = dataclasses.replace(bha.drill_pipe, torsional_damping=0.0, axial_damping=0.0)
    return bha.with_changes(drill_pipe=dp, mud_damping=MudDamping(), springs=())


def spinning_with_lateral_kick(bha, model, kicks):
    """Initial conditions: every node at 120 rpm, plus lateral velocities {(node, dof): m/s}."""
    def setup(root):
        context = bha.GetMyContextFromRoot(root)
        bha.set_spinning(context, RPM120)
        v = context.get_continuous_state_vector().CopyToVector()[model.n:]
        for (node, dof), value in kicks.items():
            v[model.phys_dof(model.node_of(node), dof)] = value
        bha.set_state(context, np.zeros(model.n), v)
    return setup


def build(model, **kwargs):
    builder = DiagramBuilder()
    bha = builder.AddSystem(TimoshenkoBHA(model, **kwargs))
    bha.set_name("bha")
    return builder, bha


def test_ports_and_fields():
    model = assemble(thesis_bha(), refine=2)
    system = TimoshenkoBHA(model, rolling_contacts=[(6, 0.108)])
    inputs = [system.get_input_port(i).get_name() for i in range(system.num_input_ports())]
    outputs = [system.get_output_port(i).get_name() for i in range(system.num_output_ports())]
    assert inputs == ["nodal_forces", "rotary_table", "wrench_node1", "wrench_node6", "wrench_node7",
                      "rolling_active"]
    assert outputs == ["state", "node_kinematics", "kinematics_node1", "kinematics_node6", "kinematics_node7",
                       "energy", "drive_torque", "rolling_force"]
    assert system.GetOutputPort("node_kinematics").size() == 8 * model.n_nodes
    assert system.num_continuous_states() == 2 * model.n


def test_energy_is_conserved_without_damping_while_spinning_and_whirling():
    # gyroscopic forces with each element's own spin speed do no work
    model = assemble(undamped_thesis_bha(), refine=2, axial_preload=False)
    builder, bha = build(model, include_imbalance=False)
    diagram = builder.Build()

    setup = spinning_with_lateral_kick(bha, model, {(6, LAT_Y): 0.05, (4, LAT_Z): -0.03})
    res = simulate(diagram, 1.0, set_initial_conditions=setup, accuracy=1e-9, max_step_size=0.01,
                   log={"bha": bha.GetOutputPort("energy")})
    total = res["bha.total"]
    assert res["bha.kinetic"][0] > 0
    # RK3 at accuracy 1e-9: relative drift well below 1e-6
    assert np.max(np.abs(total - total[0])) / total[0] < 1e-6


def test_damping_dissipates_exactly_v_c_v():
    model = assemble(thesis_bha(), refine=2, axial_preload=False)
    builder, bha = build(model, include_imbalance=False)
    diagram = builder.Build()

    setup = spinning_with_lateral_kick(bha, model, {(6, LAT_Y): 0.05})
    res = simulate(diagram, 0.5, set_initial_conditions=setup, accuracy=1e-9, max_step_size=0.002,
                   log={"energy": bha.GetOutputPort("energy"), "state": bha.GetOutputPort("state")})
    energy = res["energy.total"]
    assert np.all(np.diff(energy) <= 1e-9 * energy[0])
    v = res["state"][:, model.n:]
    power = np.einsum("ti,ij,tj->t", v, model.C, v)
    dissipated = np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(res.t))
    # trapezoid on the accepted steps (<= 2 ms): 1e-4 relative
    assert energy[0] - energy[-1] == pytest.approx(dissipated, rel=1e-4)


def test_linearization_matches_campbell_eigenvalues():
    model = assemble(thesis_bha(), refine=2, supports="pinned")
    system = TimoshenkoBHA(model, include_imbalance=False)
    context = system.CreateDefaultContext()
    system.set_spinning(context, RPM120)
    system.GetInputPort("nodal_forces").FixValue(context, np.zeros(model.n_phys))
    A, B, C, D = linearize_matrices(system, context, system.GetInputPort("nodal_forces"),
                                    system.GetOutputPort("state"))
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 1e-7 * np.abs(lam)]
    lam = lam[np.argsort(lam.imag)][:12]
    modes = damped_modes(model, RPM120, 12, method="dense")
    np.testing.assert_allclose(lam, modes.eigenvalues, rtol=1e-9)


def test_rolling_constraint_holds_no_slip_and_does_no_work():
    bha_desc = undamped_thesis_bha()
    model = assemble(bha_desc, refine=2, axial_preload=False)
    radius = bha_desc.contact_radius(6)[0]
    builder, bha = build(model, include_imbalance=False, rolling_contacts=[(6, radius)])
    active = builder.AddSystem(ConstantVectorSource([1.0]))
    builder.Connect(active.get_output_port(), bha.GetInputPort("rolling_active"))
    push = builder.AddSystem(ConstantVectorSource([0.0, 200.0, -50.0, 0.0, 0.0, 0.0]))
    builder.Connect(push.get_output_port(), bha.GetInputPort("wrench_node6"))
    diagram = builder.Build()
    node = model.node_of(6)
    spin = 1.0
    r0 = 0.0127

    def setup(root):
        context = bha.GetMyContextFromRoot(root)
        u, u_dot = np.zeros(model.n_phys), np.zeros(model.n_phys)
        base = np.arange(model.n_nodes) * DOFS_PER_NODE
        u_dot[base + SPIN] = spin
        u[model.phys_dof(node, LAT_Y)] = r0
        # no slip at t = 0: R phidot + Omega r = 0 with Omega r = zdot at (y, z) = (r0, 0)
        u_dot[model.phys_dof(node, LAT_Z)] = -radius * spin
        bha.set_state(context, u, u_dot)

    res = simulate(diagram, 0.3, set_initial_conditions=setup, accuracy=1e-10, max_step_size=0.005,
                   log={"k": bha.GetOutputPort("kinematics_node6"), "lam": bha.GetOutputPort("rolling_force"),
                        "energy": bha.GetOutputPort("energy")})
    y, z, yd, zd, phid = (res[f"k.{c}"] for c in ("y", "z", "ydot", "zdot", "phidot"))
    r = np.hypot(y, z)
    v_rel = radius * phid + (y * zd - z * yd) / r
    assert np.max(np.abs(v_rel)) < 1e-6          # the no-slip bound
    assert np.max(np.abs(res["lam"])) > 1.0      # the constraint is working
    # the wrench does work (power F.v at node 6); the constraint must not: E(t) - E0 = int F.v dt
    f_y, f_z = 200.0, -50.0
    x_disp_work = f_y * (y - y[0]) + f_z * (z - z[0])
    energy = res["energy.total"]
    assert np.max(np.abs(energy - energy[0] - x_disp_work)) < 1e-6 * np.max(np.abs(energy))


def test_trial_rolling_force_is_the_force_the_contact_would_carry_once_rolling():
    """For a contact that is not rolling, rolling_force reports the lambda it
    would need: switching it on at the same state must give that lambda."""
    bha_desc = undamped_thesis_bha()
    model = assemble(bha_desc, refine=2, axial_preload=False)
    nodes = (6, bha_desc.bit_node)
    contacts = [(n, bha_desc.contact_radius(n)[0]) for n in nodes]
    bha = TimoshenkoBHA(model, attachment_nodes=list(nodes), rolling_contacts=contacts)
    context = bha.CreateDefaultContext()
    rng = np.random.default_rng(3)
    u = 1e-3 * rng.standard_normal(model.n_phys)
    u_dot = 1e-2 * rng.standard_normal(model.n_phys)
    base = np.arange(model.n_nodes) * DOFS_PER_NODE
    u_dot[base + SPIN] += RPM120
    for n in nodes:
        u[model.phys_dof(model.node_of(n), LAT_Y)] = 0.02   # against the wall side
    bha.set_state(context, u, u_dot)
    bha.GetInputPort("wrench_node6").FixValue(context, [0, 300.0, -80.0, 5.0, 0, 0])
    bha.GetInputPort(f"wrench_node{nodes[1]}").FixValue(context, np.zeros(6))
    port = bha.GetOutputPort("rolling_force")
    for first_on in ([0.0, 0.0], [1.0, 0.0], [0.0, 1.0]):
        bha.GetInputPort("rolling_active").FixValue(context, first_on)
        trial = port.Eval(context).copy()
        for k in range(2):
            if first_on[k]:
                continue
            both = list(first_on)
            both[k] = 1.0
            bha.GetInputPort("rolling_active").FixValue(context, both)
            np.testing.assert_allclose(port.Eval(context)[k], trial[k], rtol=1e-10)
            bha.GetInputPort("rolling_active").FixValue(context, first_on)
        assert np.all(np.abs(trial) > 1e-3)   # non-trivial forces in this state


def test_craig_bampton_frequencies_and_static_exactness():
    full = assemble(thesis_bha(), max_element_length=6.25, supports="wall_springs")
    reduced = craig_bampton(full, boundary_nodes=[1, 6, 7], n_modes=20)
    errors = frequency_errors(full, reduced, 10)
    print(f"Craig-Bampton (20 modes) frequency errors: {np.array2string(errors['relative_error'], precision=2)}")
    assert errors["max_abs_relative_error"] < 1e-3     # the 0.1% for 10 modes
    # static loads at boundary nodes are reproduced exactly (constraint modes)
    f = np.zeros(full.n_phys)
    f[full.phys_dof(full.node_of(6), LAT_Y)] = 1e3
    u_full = np.linalg.solve(full.K, f)
    u_red = reduced.to_physical(np.linalg.solve(reduced.K, reduced.to_generalized(f)))
    np.testing.assert_allclose(u_red, u_full, rtol=1e-7, atol=1e-12 * np.abs(u_full).max())


def _response(model, duration=10.0, frequency_hz=0.2):
    """Lateral displacement of node 4 under a 1 kN harmonic force at node 6."""
    builder, bha = build(model, include_imbalance=False)
    sine = builder.AddSystem(Sine(np.array([0, 1e3, 0, 0, 0, 0.0]), np.full(6, 2 * np.pi * frequency_hz),
                                  np.zeros(6)))
    builder.Connect(sine.get_output_port(0), bha.GetInputPort("wrench_node6"))
    res = simulate(builder.Build(), duration, accuracy=1e-8, max_step_size=0.05, log_period=0.05,
                   log={"k": bha.GetOutputPort("node_kinematics")})
    t = np.arange(0, duration, 0.05)
    names = [bha.get_input_port(i).get_name() for i in range(bha.num_input_ports())]
    return np.interp(t, res.t, res[f"k.n{model.node_of(4)}.y"]), names


@pytest.mark.slow
def test_reduced_models_run_with_the_same_ports_and_converge_in_time():
    full = assemble(thesis_bha(), max_element_length=12.5, supports="wall_springs")
    reference, full_ports = _response(full)
    errors = []
    for n_modes in (10, 20, 40):
        response, ports = _response(craig_bampton(full, boundary_nodes=[1, 6, 7], n_modes=n_modes))
        assert ports == full_ports
        errors.append(np.sqrt(np.mean((response - reference) ** 2)) / np.sqrt(np.mean(reference**2)))
    print("Craig-Bampton time-response error at node 4 (relative RMS, 10 s, 0.2 Hz force at node 6): "
          + ", ".join(f"{n} modes {e:.2e}" for n, e in zip((10, 20, 40), errors)))
    # the error falls as interior modes are added; 40 modes are within 2% (measured 1.1%)
    assert errors[0] > errors[1] > errors[2] and errors[2] < 2e-2


def test_nan_input_stops_with_system_and_time():
    model = assemble(thesis_bha(), axial_preload=False)
    builder, bha = build(model)
    bad = builder.AddSystem(ConstantVectorSource(np.full(model.n_phys, np.nan)))
    builder.Connect(bad.get_output_port(), bha.GetInputPort("nodal_forces"))
    diagram = builder.Build()
    with pytest.raises(SimulationError, match=r"'bha': non-finite time derivatives at t = 0 s"):
        simulate(diagram, 1.0, max_step_size=0.01)


def test_linearize_works_on_a_diagram_containing_the_bha():
    """A spring at node 4 fed back through Drake's MatrixGain equals a ground spring in the model."""
    from pydrake.systems.primitives import MatrixGain
    from downhole_dynamics.bha import GroundSpring
    k = 5e3
    bha_desc = thesis_bha()
    plain = assemble(bha_desc, refine=2, supports="pinned")
    builder, bha = build(plain, include_imbalance=False, attachment_nodes=(1, 4, 6, 7))
    # wrench = -k (y, z) at node 4, from its kinematics (y, z, ...)
    gain = np.zeros((6, 8))
    gain[1, 0], gain[2, 1] = -k, -k
    feedback = builder.AddSystem(MatrixGain(gain))
    builder.Connect(bha.GetOutputPort("kinematics_node4"), feedback.get_input_port())
    builder.Connect(feedback.get_output_port(), bha.GetInputPort("wrench_node4"))
    builder.ExportInput(bha.GetInputPort("nodal_forces"), "forces")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    bha.set_spinning(bha.GetMyMutableContextFromRoot(context), RPM120)
    diagram.get_input_port(0).FixValue(context, np.zeros(plain.n_phys))
    A = linearize_matrices(diagram, context, diagram.get_input_port(0))[0]
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 1e-7 * np.abs(lam)]
    lam = lam[np.argsort(lam.imag)][:8]
    sprung = assemble(bha_desc.with_changes(springs=bha_desc.springs + (GroundSpring(node=4, dof="lateral", stiffness=k),)),
                      refine=2, supports="pinned")
    expected = damped_modes(sprung, RPM120, 8, method="dense").eigenvalues
    unsprung = damped_modes(plain, RPM120, 8, method="dense").eigenvalues
    assert np.max(np.abs(expected - unsprung) / np.abs(unsprung)) > 0.05   # the spring matters
    np.testing.assert_allclose(lam, expected, rtol=1e-9)


@pytest.mark.parametrize("axial", [False, True])
@pytest.mark.parametrize("variant", ["full", "craig_bampton", "sparse_gyroscopic"])
def test_float_kernel_equals_the_generic_path(variant, axial, monkeypatch):
    """The float fast path (_FloatKernel: fused matrix products, closed-form KKT solves) gives
    the generic path's derivatives and rolling forces to round-off, with
    every force source on: gravity, imbalance, a drive at another kT, nodal forces, wrench
    ports, rolling contacts in every active set (trial forces included). ``axial``: the node-6
    contact is a 2-D stick (its axial row too, lambda = (lambda_t, lambda_x)), the bit's not."""
    from downhole_dynamics.systems import timoshenko_bha as module
    bha_desc = thesis_bha()
    model = assemble(bha_desc)
    if variant == "craig_bampton":
        model = craig_bampton(model, boundary_nodes=[1, 6, 7], n_modes=12)
    if variant == "sparse_gyroscopic":
        monkeypatch.setattr(module, "_DENSE_GYRO_MAX_ENTRIES", 0)
    nodes = (6, bha_desc.bit_node)
    contacts = [(n, bha_desc.contact_radius(n)[0], axial and n == 6) for n in nodes]
    bha = TimoshenkoBHA(model, attachment_nodes=[1, 6], rolling_contacts=contacts, gravity=True)
    assert bha.GetOutputPort("rolling_force").size() == (3 if axial else 2)
    assert bha._kernel.dense_gyro == (variant != "sparse_gyroscopic")
    context = bha.CreateDefaultContext()
    rng = np.random.default_rng(5)
    u = 1e-3 * rng.standard_normal(model.n_phys)
    u_dot = 1e-2 * rng.standard_normal(model.n_phys)
    u_dot[np.arange(model.n_nodes) * DOFS_PER_NODE + SPIN] += RPM120
    for n in nodes:
        u[model.phys_dof(model.node_of(n), LAT_Y)] = 0.0128
        u[model.phys_dof(model.node_of(n), LAT_Z)] = -0.002
    context.SetContinuousState(np.concatenate([bha.generalized_from_physical(u),
                                               bha.generalized_from_physical(u_dot)]))
    bha.GetInputPort("rotary_table").FixValue(context, [0.7, RPM120])
    bha.set_drive_stiffness(context, 1.3 * model.drive_stiffness)
    bha.GetInputPort("nodal_forces").FixValue(context, 50.0 * rng.standard_normal(model.n_phys))
    bha.GetInputPort("wrench_node1").FixValue(context, [10.0, -2e3, 1e3, 40.0, 5.0, -5.0])
    bha.GetInputPort("wrench_node6").FixValue(context, [0, 3e3, -800.0, 50.0, 0, 0])
    for active in ([0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]):
        bha.GetInputPort("rolling_active").FixValue(context, active)
        a_generic, lam_generic = bha._constrained(context, trial=True)
        xdot = bha.EvalTimeDerivatives(context).CopyToVector()
        scale = np.max(np.abs(a_generic))
        np.testing.assert_allclose(xdot[model.n:], a_generic, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(bha.GetOutputPort("rolling_force").Eval(context), lam_generic,
                                   rtol=1e-10, atol=1e-12 * np.max(np.abs(lam_generic)))
        assert np.all(np.abs(lam_generic) > 1.0)              # the contacts carry force
    # the kernel reads every input: other modes, other kT, other table angle give new results
    bha.GetInputPort("nodal_forces").FixValue(context, np.zeros(model.n_phys))
    bha.GetInputPort("wrench_node1").FixValue(context, np.zeros(6))
    bha.GetInputPort("wrench_node6").FixValue(context, np.zeros(6))
    for change in (lambda: bha.GetInputPort("rolling_active").FixValue(context, [0.0, 1.0]),
                   lambda: bha.set_drive_stiffness(context, model.drive_stiffness),
                   lambda: bha.GetInputPort("rotary_table").FixValue(context, [0.2, RPM120])):
        first = bha.EvalTimeDerivatives(context).CopyToVector()
        change()
        second = bha.EvalTimeDerivatives(context).CopyToVector()
        assert not np.array_equal(first, second)
        np.testing.assert_allclose(second[model.n:], bha._constrained(context)[0], rtol=0,
                                   atol=1e-12 * np.max(np.abs(second)))
