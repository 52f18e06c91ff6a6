"""python-control bridge: a linearized BHA as control.StateSpace.

Physics check: below the first internal torsional mode of the BHA (about
4 Hz), the torsional response to a torque at the top is that of one rigid
inertia J on the drill-pipe spring kT with the total torsional damping c:
bit speed / top torque = s / (J s^2 + c s + kT).
"""

import numpy as np
import pytest

from downhole_dynamics.analysis.linear_models import linearize_to_control
from downhole_dynamics.bha import thesis_bha
from downhole_dynamics.conventions import SPIN
from downhole_dynamics.fem import assemble
from downhole_dynamics.systems.timoshenko_bha import TimoshenkoBHA


def test_torque_to_bit_speed_matches_rigid_string_at_low_frequency():
    bha = thesis_bha()
    model = assemble(bha, refine=2, supports="pinned")
    system = TimoshenkoBHA(model, include_imbalance=False)
    context = system.CreateDefaultContext()
    system.set_spinning(context, 120 * np.pi / 30)
    system.GetInputPort("nodal_forces").FixValue(context, np.zeros(model.n_phys))
    top = model.phys_dof(1, SPIN)
    bit_speed = 8 * (model.node_of(bha.bit_node) - 1) + 5   # phidot in the node-kinematics layout
    ss = linearize_to_control(system, context, system.GetInputPort("nodal_forces"),
                              system.GetOutputPort("node_kinematics"), inputs=[top], outputs=[bit_speed],
                              input_names=["top_torque"], output_names=["bit_speed"])
    assert ss.ninputs == 1 and ss.noutputs == 1 and ss.nstates == 2 * model.n

    free = assemble(bha, refine=2, supports="free")   # torsion is unaffected by lateral supports
    spin_dofs = [free.phys_dof(n, SPIN) for n in range(1, free.n_nodes + 1)]
    J = np.sum(free.M[np.ix_(spin_dofs, spin_dofs)])
    c = np.sum(free.C[np.ix_(spin_dofs, spin_dofs)])
    k = bha.drill_pipe.torsional_stiffness + 1.0   # plus FEM_BHA.m's KTHETA restraint
    GJ_over_L = bha.sections[0].G * bha.sections[0].polar_moment / bha.length
    for w in (0.002, 0.005, 0.01):  # rad/s, far below the 4 Hz internal mode
        response = complex(np.squeeze(ss(1j * w)))
        rigid = 1j * w / (J * (1j * w) ** 2 + c * 1j * w + k)
        # the rigid model neglects the BHA's twist under the distributed mud damping
        # torque: a relative error of order c w / (2 GJ/L) (0.1-0.5% here)
        bound = c * w / (2 * GJ_over_L)
        assert abs(response - rigid) / abs(rigid) < 2 * bound
    # and far from rigid at 10 rad/s (near the first internal torsional modes)
    w = 10.0
    assert abs(complex(np.squeeze(ss(1j * w))) - 1j * w / (J * (1j * w) ** 2 + c * 1j * w + k)) > 0.05 * abs(
        1j * w / (J * (1j * w) ** 2 + c * 1j * w + k))


def test_bad_selection_is_refused():
    model = assemble(thesis_bha(), supports="pinned")
    system = TimoshenkoBHA(model, include_imbalance=False)
    context = system.CreateDefaultContext()
    system.GetInputPort("nodal_forces").FixValue(context, np.zeros(model.n_phys))
    with pytest.raises(ValueError, match="inputs = \\[9999\\]: valid indices"):
        linearize_to_control(system, context, system.GetInputPort("nodal_forces"),
                             system.GetOutputPort("state"), inputs=[9999])
