"""Event times of the FEM drillstring against an independent scipy reference
(reference/fem_drillstring_events.py: the drive, imbalance, gyroscopics at the actual spin,
the PDC bit's cutting law with its state-dependent delay (method of steps on DOP853's dense
output) and the guards written out again on the assembled FE matrices, DOP853 at rtol 1e-12
with event functions).

Table 5 and Table 6, each with three changes that bring the events early in a short run:

* the rock bottom at t = 0 is the helix of steady drilling at 3x the steady depth of cut (as
  left by drilling at a higher WOB; ``PdcBit.set_steady_drilling``), the string in the
  scenario's steady state: the WOB jumps at t = 0 and the bit bounces. Table 5: three bounces
  and landings from 0.097 s, after one delay (0.075 s), so all of them meet rock cut after
  t = 0 (the delay on the integrated history); Table 6: a bounce at 0.062 s on the helix cut
  before t = 0, a second at 0.094 s on rock cut at 0.031 s. The test asserts that some bit
  event reads the integrated history;
* the imbalance halved (e = 1.5 mm) so that the first wall impact (node-6 stabilizer) comes
  after those bit events (Table 5 0.122 s, Table 6 0.101 s): until it the reference needs no
  contact law;
* the bottom-hole profile on 4096 nodes per blade pitch instead of 512: the profile
  interpolates the rock surface linearly between its nodes, an O(h^2) error once the surface
  is no longer the straight helix. Table 5, first bounce against the reference: 1.5e-6 s late
  at 512 nodes, 2.5e-8 s at 4096 (61x for 8x: h^2); Table 6, second bounce: 3.5e-7 s at 512,
  1.2e-8 s at 4096.

Tolerance 1e-6 s, from convergence on both sides (measured against the reference at rtol
1e-12): the reference at rtol 1e-10 gives every event time within 2e-13 s of it (and with
chunks of 2 ms and steps below 1e-5 s instead of 5 ms and 2e-5 s, the same times to 1e-10 s).
Ours, every event to the impact, 4096 profile nodes: Table 5 within 1.3e-7 s at the
scenario's accuracy 1e-7 (event accuracy 1e-7), 4.3e-8 s at 1e-8 (1e-9), 2.5e-8 s at 1e-9
(1e-10), 2.2e-8 s at 1e-8 (1e-9) with 16,384 nodes; Table 6 within 6.4e-8, 1.2e-8, 6.1e-9 s
at the same three accuracies. This test runs at accuracy 1e-8, event accuracy 1e-9 (20x
margin) and asserts every event up to the impact, not only the first bounce and impact.
"""

import dataclasses

import numpy as np
import pytest

from downhole_dynamics.conventions import AXIAL, DOFS_PER_NODE, SPIN
from downhole_dynamics.diagrams.drillstring import (build_fem_drillstring, load_drillstring_scenario,
                                                    simulation_options)
from downhole_dynamics.diagrams.simulate import simulate
from reference.fem_drillstring_events import simulate_reference

HISTORY_DEPTH_FACTOR = 3.0     # rock left by steady drilling at 3x the steady depth of cut
IMBALANCE_FACTOR = 0.5         # e = 1.5 mm instead of 3 mm
PROFILE_NODES = 4096


def _scenario(name="thesis_table5", profile_nodes=PROFILE_NODES):
    s = load_drillstring_scenario(name)
    imbalances = tuple(dataclasses.replace(i, unbalance=i.unbalance * IMBALANCE_FACTOR) for i in s.bha.imbalances)
    return s.with_changes(bha=s.bha.with_changes(imbalances=imbalances),
                          bit=dataclasses.replace(s.bit, profile_nodes=profile_nodes))


def _initial_conditions(built, history_depth):
    """The scenario's steady start, with the bottom of steady drilling at ``history_depth``."""
    steady = built.initial_conditions(None)
    n_phys = built.full_model.n_phys
    bit = DOFS_PER_NODE * (built.full_model.node_of(built.scenario.bha.bit_node) - 1)

    def setup(root):
        steady(root)
        u = built.bha.GetMyContextFromRoot(root).get_continuous_state_vector().CopyToVector()[:n_phys]
        built.bit.set_steady_drilling(built.bit.GetMyContextFromRoot(root), angle=u[bit + SPIN],
                                      position=u[bit + AXIAL], depth_of_cut=history_depth)
    return setup


def _reference_parameters(s, built, setup) -> tuple:
    """The reference's inputs: FE matrices, numbers of the scenario, the initial state of our diagram."""
    model = built.full_model
    assert model.T is None and not np.any(model.node_polar_inertia)     # full FE model, no point-mass disks
    context = built.diagram.CreateDefaultContext()
    setup(context)
    x0 = built.bha.GetMyContextFromRoot(context).get_continuous_state_vector().CopyToVector()
    u0, v0 = x0[:model.n_phys], x0[model.n_phys:]
    table = built.top_drive.GetMyContextFromRoot(context).get_continuous_state_vector().GetAtIndex(0)
    bit_node = model.node_of(s.bha.bit_node) - 1
    gravity = model.f_gravity if s.gravity else np.zeros(model.n_phys)
    (imbalance,) = s.bha.imbalances
    b, f = s.bit, s.bit.friction
    assert f.regularization == "tanh" and f.gamma == 1.0 and b.tilt == 0.0     # what the reference writes out
    history_depth = HISTORY_DEPTH_FACTOR * built.steady["depth_of_cut"]
    p = dict(M=model.M, K=model.K, C=model.C, element_dofs=model.element_dofs,
             element_gyroscopic=model.element_gyroscopic, f_gravity=gravity, top_node=model.node_of(1) - 1,
             bit_node=bit_node, hook_force=s.static_load - float(np.sum(gravity[AXIAL::DOFS_PER_NODE])),
             drive_stiffness=model.drive_stiffness, table_angle=table, omega=s.speed,
             imbalance=(model.node_of(imbalance.node) - 1, imbalance.unbalance, imbalance.phase),
             contacts=[(node, model.node_of(node) - 1, s.bha.contact_radius(node)[1]) for node in s.contact_nodes],
             bit=dict(blades=b.blades, radius=b.radius, xi=b.cutting_inclination, epsilon=b.intrinsic_specific_energy,
                      sigma=b.contact_stress, l=b.wear_flat_length, gamma=b.wear_flat_factor, mu0=f.mu0,
                      alpha=f.alpha, beta=f.beta, nu=f.nu),
             history=(u0[DOFS_PER_NODE * bit_node + SPIN], u0[DOFS_PER_NODE * bit_node + AXIAL], history_depth))
    return p, u0, v0


def _our_events(built, setup, t_final, accuracy=1e-8, event_accuracy=1e-9):
    """[(t, what)] of our diagram (run_drillstring's build, set-up and simulate, with the bottom
    set up by ``setup``) up to its first wall impact, in the reference's names."""
    options = simulation_options(built.scenario)
    options.update(accuracy=accuracy, event_accuracy=event_accuracy)
    res = simulate(built.diagram, t_final, set_initial_conditions=setup, log=built.log_ports(), log_period=1e-3,
                   progress=False, **options)
    ours = []
    for event in res.events:
        if event.contact == "bit":
            assert event.to_mode in ("on_bottom", "off_bottom"), event      # no dwelling in this window
            ours.append((event.t, "lands" if event.to_mode == "on_bottom" else "bounce"))
        elif event.from_mode == "free":
            node = next(n for n, c in built.contacts.items() if c.get_name() == event.contact)
            ours.append((event.t, f"impact:{node}"))
            break
    return ours


def _reference_events(s, built, setup, **options):
    """The reference's events and, per bit event, the time of the pass that cut the rock it meets."""
    p, u0, v0 = _reference_parameters(s, built, setup)
    passes = []
    return simulate_reference(p, 0.2, u0, v0, passes=passes, **options), passes


@pytest.mark.slow
@pytest.mark.parametrize("name", ["thesis_table5", "thesis_table6"])
def test_first_bounce_and_impact_match_the_reference(name):
    s = _scenario(name)
    built = build_fem_drillstring(s)
    setup = _initial_conditions(built, HISTORY_DEPTH_FACTOR * built.steady["depth_of_cut"])
    reference, passes = _reference_events(s, built, setup)
    kinds = [what for _, what in reference]
    assert kinds[0] == "bounce" and "lands" in kinds and kinds[-1].startswith("impact"), reference
    # bit events that meet rock cut after t = 0: the delay on the integrated history is tested
    assert max(passes) > 0.0, passes
    ours = _our_events(built, setup, reference[-1][0] + 2e-3)
    print("reference:", reference, "passes:", passes, "ours:", ours)
    assert [what for _, what in ours] == kinds
    for (t_ours, what), (t_ref, _) in zip(ours, reference):
        assert t_ours == pytest.approx(t_ref, abs=1e-6), what
