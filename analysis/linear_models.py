"""Bridge to python-control: a linearized Drake system or diagram as a
``control.StateSpace``.

    from downhole_dynamics.analysis.linear_models import linearize_to_control
    sys_ss = linearize_to_control(bha, context, input_port=bha.GetInputPort("nodal_forces"),
                                  output_port=bha.GetOutputPort("node_kinematics"),
                                  inputs=[top_spin_dof], outputs=[bit_phidot_index])
    control.bode_plot(sys_ss)

Drake's ``Linearize`` differentiates the system with AutoDiff about the
state and inputs in ``context`` (every system in the loop must support
AutoDiff; TimoshenkoBHA does). The operating point need not be an
equilibrium: about a steadily spinning BHA the Jacobian is the Campbell
model at that speed. Columns of B and rows of C/D may be selected so the
result has the few inputs and outputs a frequency response needs.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.primitives import Linearize

from downhole_dynamics.validation import ParameterError

__all__ = ["linearize_to_control", "linearize_matrices"]


def linearize_matrices(system, context, input_port=None, output_port=None):
    """(A, B, C, D) of ``system`` linearized about ``context`` (ports optional)."""
    kwargs = {"equilibrium_check_tolerance": np.inf}
    if input_port is not None:
        kwargs["input_port_index"] = input_port.get_index()
    if output_port is not None:
        kwargs["output_port_index"] = output_port.get_index()
    linear = Linearize(system, context, **kwargs)
    return linear.A(), linear.B(), linear.C(), linear.D()


def linearize_to_control(system, context, input_port=None, output_port=None, inputs=None, outputs=None,
                         input_names=None, output_names=None, name: str | None = None):
    """A ``control.StateSpace`` of the linearization, with selected input
    entries (indices into ``input_port``) and output entries (indices into
    ``output_port``)."""
    import control
    A, B, C, D = linearize_matrices(system, context, input_port, output_port)
    if inputs is not None:
        inputs = list(inputs)
        if B.shape[1] == 0 or max(inputs) >= B.shape[1] or min(inputs) < 0:
            raise ParameterError(f"inputs = {inputs}: valid indices are 0..{B.shape[1] - 1}")
        B, D = B[:, inputs], D[:, inputs]
    if outputs is not None:
        outputs = list(outputs)
        if C.shape[0] == 0 or max(outputs) >= C.shape[0] or min(outputs) < 0:
            raise ParameterError(f"outputs = {outputs}: valid indices are 0..{C.shape[0] - 1}")
        C, D = C[outputs], D[outputs]
    kwargs = {}
    if input_names is not None:
        kwargs["inputs"] = list(input_names)
    if output_names is not None:
        kwargs["outputs"] = list(output_names)
    if name is not None:
        kwargs["name"] = name
    return control.ss(A, B, C, D, **kwargs)
