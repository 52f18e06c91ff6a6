"""Shared check of a fused diagram against its composed twin (BHA whirl, FEM drillstring)."""

import numpy as np


def derivatives_and_rolling_forces(built, set_state, mode_sets):
    """Diagram time derivatives and the BHA's rolling_force for each set of contact modes at the
    one state ``set_state(built, context)`` gives (modes per contact node, applied in turn)."""
    diagram = built.diagram
    context = diagram.CreateDefaultContext()
    set_state(built, context)
    out = []
    for modes in mode_sets:
        for node, mode in modes.items():
            contact = built.contacts[node]
            contact.set_mode(contact.GetMyContextFromRoot(context), mode)
        out.append((diagram.EvalTimeDerivatives(context).CopyToVector(),
                    built.bha.GetOutputPort("rolling_force").Eval(built.bha.GetMyContextFromRoot(context))))
    return out


def assert_fused_matches_composed(composed_built, fused_built, set_state, mode_sets):
    """The fused diagram's derivatives and rolling forces equal the composed one's to round-off
    (1e-12 relative) in every mode set, and the comparison is a real one: the contacts push
    (> 1 kN in the first set). Returns the composed results for further checks."""
    composed = derivatives_and_rolling_forces(composed_built, set_state, mode_sets)
    fused = derivatives_and_rolling_forces(fused_built, set_state, mode_sets)
    for (xdot_c, lam_c), (xdot_f, lam_f) in zip(composed, fused):
        np.testing.assert_allclose(xdot_f, xdot_c, rtol=1e-12, atol=1e-12 * np.max(np.abs(xdot_c)))
        np.testing.assert_allclose(lam_f, lam_c, rtol=1e-12, atol=1e-9)
    assert np.max(np.abs(composed[0][1])) > 1e3          # the contacts do push: a real comparison
    return composed
