"""TopDrive: constant speed, PI and soft-torque control, against linear closed forms.

Without a bit the top drive and the 2-DOF string are linear (affine) systems,
so z(t) = expm(A t) z(0) of the augmented state (with t and 1 as extra
states) is the exact solution the simulation must reproduce.
"""

import math

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from scipy.linalg import expm

from downhole_dynamics.diagrams.simulate import simulate
from downhole_dynamics.validation import ParameterError
from downhole_dynamics.systems.lumped_string import AxialTorsionalString, AxialTorsionalStringParams
from downhole_dynamics.analysis.soft_torque import soft_torque_tuning, torsional_damping_ratio
from downhole_dynamics.systems.top_drive import TopDrive, TopDriveParams

STRING = AxialTorsionalStringParams(axial_mass=100.0, spin_inertia=10.0, axial_damping=50.0, spin_damping=5.0)


def build(top_params, string_params=STRING):
    builder = DiagramBuilder()
    top = builder.AddSystem(TopDrive(top_params))
    string = builder.AddSystem(AxialTorsionalString(string_params))
    no_bit = builder.AddSystem(ConstantVectorSource(np.zeros(6)))
    no_capacity = builder.AddSystem(ConstantVectorSource(np.zeros(2)))
    builder.Connect(string.GetOutputPort("string_top"), top.GetInputPort("string_top"))
    builder.Connect(top.GetOutputPort("drive_torque"), string.GetInputPort("drive_torque"))
    builder.Connect(top.GetOutputPort("hook_load"), string.GetInputPort("hook_load"))
    builder.Connect(no_bit.get_output_port(0), string.GetInputPort("bit_wrench"))
    builder.Connect(no_capacity.get_output_port(0), string.GetInputPort("torque_capacity"))
    return builder.Build(), top, string


def run(top_params, t_final, bit_speed, string_params=STRING, **options):
    diagram, top, string = build(top_params, string_params)

    def setup(root):
        string.GetMyContextFromRoot(root).SetContinuousState([0.0, 0.0, 0.0, bit_speed])

    log = {"table": top.GetOutputPort("rotary_table"), "motor": top.GetOutputPort("motor"),
           "bit": string.GetOutputPort("state")}
    return simulate(diagram, t_final, set_initial_conditions=setup, log=log, **options)


def test_constant_speed_drives_torsional_pendulum_and_hook_load_feeds_axially():
    p = TopDriveParams(speed=2.0, pipe_stiffness=500.0, pipe_damping=20.0, hook_load=1e3)
    res = run(p, 3.0, bit_speed=1.0, accuracy=1e-9, max_step_size=1e-2, log_period=1e-2)
    # J phi'' = k (omega t - phi) - (c_g + c_m) phi': z = (phi, phi', t, 1)
    J, c, k = STRING.spin_inertia, p.pipe_damping + STRING.spin_damping, p.pipe_stiffness
    A = np.array([[0, 1, 0, 0], [-k / J, -c / J, k * p.speed / J, 0], [0, 0, 0, 1], [0, 0, 0, 0]])
    expected = np.array([expm(A * t) @ [0.0, 1.0, 0.0, 1.0] for t in res.t])
    # RK3 at accuracy 1e-9 (local, absolute) over 3 s: global error below 1e-7
    np.testing.assert_allclose(res["bit.phi"], expected[:, 0], atol=1e-7)
    np.testing.assert_allclose(res["bit.phidot"], expected[:, 1], atol=1e-7)
    np.testing.assert_allclose(res["table.angle"], p.speed * res.t, atol=1e-10)
    # M x'' = W0 - c_a x'  =>  x' = W0 / c_a (1 - exp(-c_a t / M))
    rate = STRING.axial_damping / STRING.axial_mass
    np.testing.assert_allclose(res["bit.xdot"], p.hook_load / STRING.axial_damping * (1 - np.exp(-rate * res.t)),
                               atol=1e-7)
    assert not res.events            # the bit never stopped


def pi_closed_loop(p, J_t):
    """Affine closed loop of PI table + pendulum; state (phi_t, w_t, e, phi, phi', 1)."""
    J, k, c = STRING.spin_inertia, p.pipe_stiffness, p.pipe_damping + STRING.spin_damping
    kp, ki = p.gains
    return np.array([
        [0, 1, 0, 0, 0, 0],
        [-k / J_t, -kp / J_t, ki / J_t, k / J_t, 0, kp * p.speed / J_t],
        [0, -1, 0, 0, 0, p.speed],
        [0, 0, 0, 0, 1, 0],
        [k / J, 0, 0, -k / J, -c / J, 0],
        [0, 0, 0, 0, 0, 0]])


def test_pi_controller_matches_linear_closed_loop():
    p = TopDriveParams(speed=2.0, pipe_stiffness=500.0, pipe_damping=20.0, hook_load=0.0, controller="pi",
                           table_inertia=50.0, proportional_gain=300.0, integral_gain=200.0)
    res = run(p, 4.0, bit_speed=1.0, accuracy=1e-9, max_step_size=1e-2, log_period=1e-2)
    A = pi_closed_loop(p, p.table_inertia)
    expected = np.array([expm(A * t) @ [0.0, p.speed, 0.0, 0.0, 1.0, 1.0] for t in res.t])
    # accuracy 1e-9 local, 4 s: global error below 1e-7
    np.testing.assert_allclose(res["table.speed"], expected[:, 1], atol=1e-7)
    np.testing.assert_allclose(res["bit.phidot"], expected[:, 4], atol=1e-7)
    # integral action: the motor carries the steady damping load c_g w + c_m w at zero speed error
    eigenvalues = np.linalg.eigvals(A[:5, :5])
    assert np.all(eigenvalues.real < 0)


def test_soft_torque_damps_the_torsional_mode():
    """A soft-torque tuned drive (ki cancels the table inertia at the torsional frequency,
    kp a matched damping rate) absorbs the string's torsional oscillation that a stiff
    (constant-speed) table reflects: thesis-like string (k = 600 N m/rad, J = 100 kg m^2,
    930 kg m^2 table), light mud damping 5 N m s/rad."""
    string = AxialTorsionalStringParams(axial_mass=1e3, spin_inertia=100.0, axial_damping=1e3, spin_damping=5.0)
    base = dict(speed=2.0, pipe_stiffness=600.0, pipe_damping=0.0, hook_load=0.0, table_inertia=930.0)
    stiff = run(TopDriveParams(**base), 16.0, bit_speed=1.0, string_params=string, accuracy=1e-8,
                max_step_size=2e-2, log_period=1e-2)
    tuning = soft_torque_tuning(600.0, 100.0, 930.0, string_damping=5.0)
    soft_params = TopDriveParams(controller="soft_torque", **base, **tuning)
    soft = run(soft_params, 16.0, bit_speed=1.0, string_params=string, accuracy=1e-8, max_step_size=2e-2,
               log_period=1e-2)
    stiff_amplitude = np.max(np.abs(stiff["bit.phidot"][stiff.t > 12.0] - 2.0))
    soft_amplitude = np.max(np.abs(soft["bit.phidot"][soft.t > 12.0] - 2.0))
    # stiff table: the only damping is c_m / (2 J) = 0.025 1/s, the oscillation barely decays
    assert stiff_amplitude > 0.6
    # closed-loop damping ratio 0.16 (vs 0.010): decay exp(-0.34 t), about 2 % left after 12 s
    kp, ki = soft_params.gains
    zeta = torsional_damping_ratio(600.0, 100.0, 930.0, kp, ki, string_damping=5.0)
    assert zeta > 10 * 5.0 / (2 * math.sqrt(600.0 * 100.0))
    assert ki == pytest.approx(930.0 * 600.0 / 100.0)
    assert soft_amplitude < 0.05 * stiff_amplitude
    # the simulation is the linear closed loop: exact solution of the affine system
    A = np.zeros((6, 6))
    A[:5, :5] = pi_closed_loop_matrix(600.0, 100.0, 930.0, 5.0, kp, ki)
    A[1, 5], A[2, 5] = kp * 2.0 / 930.0, 2.0
    expected = np.array([expm(A * t) @ [0.0, 2.0, 0.0, 0.0, 1.0, 1.0] for t in soft.t])
    np.testing.assert_allclose(soft["bit.phidot"], expected[:, 4], atol=1e-6)


def pi_closed_loop_matrix(k, J, J_t, c_m, kp, ki):
    return np.array([[0, 1, 0, 0, 0], [-k / J_t, -kp / J_t, ki / J_t, k / J_t, 0], [0, -1, 0, 0, 0],
                     [0, 0, 0, 0, 1], [k / J, 0, 0, -k / J, -c_m / J]])


def test_motor_torque_limit_is_respected():
    p = TopDriveParams(speed=2.0, pipe_stiffness=500.0, pipe_damping=20.0, hook_load=0.0, controller="pi",
                           table_inertia=50.0, proportional_gain=3000.0, integral_gain=2000.0,
                           motor_torque_limit=80.0)
    res = run(p, 2.0, bit_speed=0.5, accuracy=1e-8, max_step_size=1e-2)
    assert np.max(np.abs(res["motor.torque"])) <= 80.0 + 1e-9
    assert np.any(np.abs(res["motor.torque"]) == 80.0)


def test_rotary_table_output_has_no_feedthrough():
    top = TopDrive(TopDriveParams())
    top_input = top.GetInputPort("string_top").get_index()
    # the FE BHA reads rotary_table (angle, speed) and applies the spring itself: no loop
    assert not top.HasDirectFeedthrough(top_input, top.GetOutputPort("rotary_table").get_index())
    assert top.HasDirectFeedthrough(top_input, top.GetOutputPort("drive_torque").get_index())


@pytest.mark.parametrize("changes, match", [
    ({"controller": "pi"}, "needs proportional_gain > 0 or integral_gain > 0"),
    ({"controller": "soft_torque"}, "needs soft_torque_impedance > 0"),
    ({"pipe_stiffness": -1.0}, r"top_drive.pipe_stiffness = -1 N m/rad: must be > 0"),
    ({"pipe_damping": -5.0}, r"top_drive.pipe_damping = -5 N m s/rad: must be >= 0"),
    ({"motor_torque_limit": 0.0}, "motor_torque_limit = 0 N m: must be > 0"),
    ({"controller": "pid"}, "top_drive.controller = 'pid': must be one of"),
    ({"hook_load": -1.0}, r"top_drive.hook_load = -1 N: must be >= 0"),
])
def test_bad_top_drive_parameters_are_refused(changes, match):
    with pytest.raises(ParameterError, match=match):
        TopDriveParams(**changes)


def test_rotary_table_drives_the_fe_bha():
    """TopDrive plugs into the FE BHA: the BHA reads rotary_table and applies the drill-pipe
    spring kT (theta_table - phi_top) itself; TopDrive's string_top takes (phi, phidot)
    of the BHA's top node (a 2 x 8 selector on kinematics_node1)."""
    from pydrake.systems.primitives import MatrixGain

    from downhole_dynamics import fem
    from downhole_dynamics.bha import thesis_bha
    from downhole_dynamics.conventions import NODE_KINEMATICS_FIELDS
    from downhole_dynamics.systems.timoshenko_bha import TimoshenkoBHA

    bha = thesis_bha()
    builder = DiagramBuilder()
    structure = builder.AddSystem(TimoshenkoBHA(fem.assemble(bha)))
    top = builder.AddSystem(TopDrive(TopDriveParams(speed=4 * math.pi,
                                                        pipe_stiffness=bha.drill_pipe.torsional_stiffness)))
    select = np.zeros((2, 8))
    select[0, NODE_KINEMATICS_FIELDS.index("phi")] = select[1, NODE_KINEMATICS_FIELDS.index("phidot")] = 1.0
    top_node = builder.AddSystem(MatrixGain(select))
    builder.Connect(top.GetOutputPort("rotary_table"), structure.GetInputPort("rotary_table"))
    builder.Connect(structure.GetOutputPort("kinematics_node1"), top_node.get_input_port(0))
    builder.Connect(top_node.get_output_port(0), top.GetInputPort("string_top"))
    diagram = builder.Build()
    res = simulate(diagram, 0.5, accuracy=1e-6, max_step_size=1e-2, log_period=1e-2,
                   log={"table": top.GetOutputPort("rotary_table"), "top": top_node.get_output_port(0),
                        "fe_drive": structure.GetOutputPort("drive_torque")})
    windup = res["table.angle"] - res["top"][:, 0]
    assert windup[-1] > 1.0          # the table turned 2 pi rad while the heavy BHA lagged
    # the FE BHA's own pipe torque is the spring on the table angle TopDrive supplies
    np.testing.assert_allclose(res["fe_drive.torque"], bha.drill_pipe.torsional_stiffness * windup, rtol=1e-9)
