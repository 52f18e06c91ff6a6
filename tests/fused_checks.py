"""Shared check of a fused diagram against its composed twin (BHA whirl, FEM drillstring)."""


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
