"""Whirl of the thesis BHA: TimoshenkoBHA with a BoreholeContact at each stabilizer and the bit gauge.

::

    drive (angle, speed) --> bha.rotary_table
    bha.kinematics_node<N> --> contact<N>.node_kinematics
    contact<N>.contact_wrench --> bha.wrench_node<N>
    contact<N>.rolling_active --(mux)--> bha.rolling_active
    bha.rolling_force --(demux)--> contact<N>.rolling_force

``build_bha_whirl(fused=True)`` (what ``run_bha_whirl`` uses): the BHA computes
the contact wrenches itself from each contact's ``mode_code`` and ``wrench``
function (TimoshenkoBHA ``fused_contacts``), and the contacts read their node
kinematics through a C++ MatrixGain on ``bha.state`` for their witnesses and
outputs only::

    contact<N>.mode_code --(mux)--> bha.contact_modes
    bha.state --(MatrixGain: the node-N gather, C++)--> contact<N>.node_kinematics

The same contact as the rotor-stator's, on the FE structure: the BHA holds
each rolling contact's no-slip constraint with its (consistent) mass matrix,
several rolling contacts at once in one KKT solve. Defaults: the thesis BHA
(diagrams/scenarios/thesis_bha.toml) with its imbalance at node 6, contacts at
the top stabilizer (node 1), the node-6 stabilizer and the bit gauge (node 7),
Table 6 friction (mu_0 = 0.2, mu_s = 1.2 mu_0, Stribeck decay 1e2 s/m of the
FEM code), contact damping C_f = 1000 N s/m (Table 4), constant 120 rpm drive.

Constant spin drive: the rotary table turns at omega from an angle that
already winds the drill-pipe spring up to the torque the mud damping takes at
omega (C_total omega / k_T), so the string spins steadily from t = 0 instead
of collapsing and spinning up over ~24 s as in the thesis (digest section 2.4).

Typical use::

    from downhole_dynamics.diagrams.bha_whirl import BHAWhirlScenario, run_bha_whirl
    res = run_bha_whirl(BHAWhirlScenario(t_final=0.5))
    res.events, res["stabilizer_node6.whirl_speed"]
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, Integrator, MatrixGain, Multiplexer

from downhole_dynamics.diagrams.simulate import SimulationResults, simulate
from downhole_dynamics.bha import BHA, thesis_bha
from downhole_dynamics.conventions import DOFS_PER_NODE, SPIN
from downhole_dynamics.fem import assemble
from downhole_dynamics.friction import FrictionLaw
from downhole_dynamics.units import rpm_to_rad_s
from downhole_dynamics.validation import ParameterError, check_nonnegative, check_positive
from downhole_dynamics.systems.borehole_contact import BoreholeContact, BoreholeContactParams
from downhole_dynamics.systems.timoshenko_bha import TimoshenkoBHA

__all__ = ["BHAWhirlScenario", "BHAWhirlDiagram", "build_bha_whirl", "run_bha_whirl", "contact_name",
           "connect_node_kinematics", "TABLE6_FRICTION"]

# Table 6 (mu_0 = 0.2) with the FEM code's Stribeck law: mu_s = 1.2 mu_0, delta = 1e2 s/m
TABLE6_FRICTION = FrictionLaw(mu_static=0.24, mu_kinetic=0.2, stribeck_decay=1e2)


def contact_name(bha: BHA, node: int) -> str:
    """Label of the contact at ``node`` in results and event logs."""
    if node == 1:
        return "top_stabilizer"
    if node == bha.bit_node:
        return "bit_gauge"
    return f"stabilizer_node{node}"


@dataclasses.dataclass(frozen=True)
class BHAWhirlScenario:
    bha: BHA = dataclasses.field(default_factory=thesis_bha)
    contact_nodes: tuple = (1, 6, 7)
    friction: FrictionLaw = TABLE6_FRICTION
    contact_damping: float = 1000.0      # N s/m, C_f of Table 4
    spin_speed: float = rpm_to_rad_s(120.0)
    refine: int = 1                      # mesh refinement of the description mesh
    t_final: float = 1.0

    def __post_init__(self):
        if not self.contact_nodes:
            raise ParameterError("contact_nodes: give at least one node")
        for node in self.contact_nodes:
            if not 1 <= node <= self.bha.n_nodes:
                raise ParameterError(f"contact_nodes: node = {node}: valid range is 1..{self.bha.n_nodes}")
        check_nonnegative("contact_damping", self.contact_damping, "N*s/m")
        check_positive("spin_speed", self.spin_speed, "rad/s")
        check_positive("t_final", self.t_final, "s")


@dataclasses.dataclass
class BHAWhirlDiagram:
    diagram: object
    bha: TimoshenkoBHA
    contacts: dict          # node -> BoreholeContact
    drive: Integrator
    model: object
    scenario: BHAWhirlScenario
    windup: float           # initial rotary-table lead over the string (rad)

    def contact(self, node: int) -> BoreholeContact:
        return self.contacts[node]

    def set_spinning(self, root, *, lateral=None):
        """Every node spinning at the drive speed, drive wound up; ``lateral``:
        {node: (y, z, ydot, zdot)} overrides at description nodes."""
        context = self.bha.GetMyContextFromRoot(root)
        self.bha.set_spinning(context, self.scenario.spin_speed)
        if lateral:
            q = np.array(context.get_continuous_state_vector().CopyToVector()[:self.model.n])
            v = np.array(context.get_continuous_state_vector().CopyToVector()[self.model.n:])
            for node, (y, z, ydot, zdot) in lateral.items():
                physical = self.model.node_of(node)
                for dof, value in ((1, y), (2, z)):
                    q[self.model.phys_dof(physical, dof)] = value
                for dof, value in ((1, ydot), (2, zdot)):
                    v[self.model.phys_dof(physical, dof)] = value
            self.bha.set_state(context, q, v)
        self.drive.GetMyContextFromRoot(root).SetContinuousState([self.windup])

    def log_ports(self) -> dict:
        ports = {self.contacts[n].get_name(): self.contacts[n].GetOutputPort("diagnostics") for n in self.contacts}
        ports["energy"] = self.bha.GetOutputPort("energy")
        ports["rolling_force"] = self.bha.GetOutputPort("rolling_force")
        return ports


def connect_node_kinematics(builder: DiagramBuilder, bha: TimoshenkoBHA, node: int, input_port) -> MatrixGain:
    """Feed ``kinematics_node<node>`` of ``bha`` to ``input_port`` through a C++ MatrixGain on the
    BHA's (C++) state port: the same values as the Python output port, but no Python callback
    in each derivative evaluation (measured: see README, performance)."""
    gain = builder.AddSystem(MatrixGain(bha.kinematics_matrix(node)))
    gain.set_name(f"{bha.get_name()}_kinematics_node{node}")
    builder.Connect(bha.GetOutputPort("state"), gain.get_input_port())
    builder.Connect(gain.get_output_port(), input_port)
    return gain


def build_bha_whirl(scenario: BHAWhirlScenario, *, fused: bool = False) -> BHAWhirlDiagram:
    """The diagram of the module docstring. ``fused``: the BHA computes the contacts' wrenches
    inside its own derivatives (TimoshenkoBHA ``fused_contacts``, from each contact's mode and
    its ``wrench`` function) instead of reading their ``contact_wrench`` ports: the same
    dynamics (tests/test_bha_whirl.py checks the derivatives equal) in one Python callback
    per evaluation instead of seven. The contacts keep their modes, witnesses and outputs."""
    bha_desc = scenario.bha
    model = assemble(bha_desc, refine=scenario.refine)
    nodes = tuple(scenario.contact_nodes)
    radii = {node: bha_desc.contact_radius(node) for node in nodes}   # (R, clearance)
    builder = DiagramBuilder()
    contacts = {}
    for node in nodes:
        R, clearance = radii[node]
        params = BoreholeContactParams(clearance=clearance, contact_radius=R,
                                       wall_stiffness=bha_desc.wellbore.wall_stiffness,
                                       contact_damping=scenario.contact_damping, friction=scenario.friction)
        contacts[node] = builder.AddSystem(BoreholeContact(params, name=contact_name(bha_desc, node)))
    imbalance_nodes = {i.node for i in bha_desc.imbalances}
    rolling = [(node, radii[node][0]) for node in nodes]
    if fused:
        bha = builder.AddSystem(TimoshenkoBHA(model, attachment_nodes=sorted(imbalance_nodes - set(nodes)),
                                              rolling_contacts=rolling,
                                              fused_contacts=[(node, contacts[node]) for node in nodes]))
    else:
        bha = builder.AddSystem(TimoshenkoBHA(model, attachment_nodes=sorted(set(nodes) | imbalance_nodes),
                                              rolling_contacts=rolling))
    bha.set_name("bha")
    for node in nodes:
        contact = contacts[node]
        if fused:
            # kinematics for the contact's witnesses and outputs only (read once or twice per step)
            connect_node_kinematics(builder, bha, node, contact.GetInputPort("node_kinematics"))
        else:
            # the BHA's Python port, not the C++ MatrixGain gather: its cache also depends on time,
            # so it is recomputed in the first stage of a step Drake's RK5 retries after rejecting
            # one (a state-only cache is not, and the retry then reads the rejected step's last stage)
            builder.Connect(bha.GetOutputPort(f"kinematics_node{node}"), contact.GetInputPort("node_kinematics"))
            builder.Connect(contact.GetOutputPort("contact_wrench"), bha.GetInputPort(f"wrench_node{node}"))
    if fused:
        modes = builder.AddSystem(Multiplexer([1] * len(nodes)))
        for k, node in enumerate(nodes):
            builder.Connect(contacts[node].GetOutputPort("mode_code"), modes.get_input_port(k))
        builder.Connect(modes.get_output_port(), bha.GetInputPort("contact_modes"))
    active = builder.AddSystem(Multiplexer([1] * len(nodes)))
    forces = builder.AddSystem(Demultiplexer(len(nodes), 1))
    for k, node in enumerate(nodes):
        builder.Connect(contacts[node].GetOutputPort("rolling_active"), active.get_input_port(k))
        builder.Connect(forces.get_output_port(k), contacts[node].GetInputPort("rolling_force"))
    builder.Connect(active.get_output_port(), bha.GetInputPort("rolling_active"))
    builder.Connect(bha.GetOutputPort("rolling_force"), forces.get_input_port())
    # constant-speed drive: angle integrates the speed, starting wound up
    speed = builder.AddSystem(ConstantVectorSource([scenario.spin_speed]))
    angle = builder.AddSystem(Integrator(1))
    table = builder.AddSystem(Multiplexer([1, 1]))
    builder.Connect(speed.get_output_port(), angle.get_input_port())
    builder.Connect(angle.get_output_port(), table.get_input_port(0))
    builder.Connect(speed.get_output_port(), table.get_input_port(1))
    builder.Connect(table.get_output_port(), bha.GetInputPort("rotary_table"))
    diagram = builder.Build()
    diagram.set_name("bha_whirl")
    # torque to hold omega against the spin damping, carried by the drill-pipe spring
    windup = (_spin_damping_total(model) * scenario.spin_speed / model.drive_stiffness
              if model.drive_stiffness else 0.0)
    return BHAWhirlDiagram(diagram, bha, contacts, angle, model, scenario, windup)


def _spin_damping_total(model) -> float:
    """Torque per unit common spin speed that the damping takes: s^T C s, s = rigid spin (N m s/rad)."""
    rigid_spin = np.zeros(model.n_phys)
    rigid_spin[SPIN::DOFS_PER_NODE] = 1.0
    s = model.to_generalized(rigid_spin) if model.T is not None else rigid_spin
    return float(s @ model.C @ s)


def run_bha_whirl(scenario: BHAWhirlScenario, *, lateral=None, accuracy: float = 1e-7,
                  event_accuracy: float = 1e-7, max_step_size: float = 2e-3, log_period: float = 1e-3,
                  progress: bool | None = None, fused: bool = True, crossing_prediction: bool = True,
                  integrator: str = "runge_kutta5", settled_crossings: bool = True,
                  **kwargs) -> SimulationResults:
    """Build and run; ``lateral`` = {node: (y, z, ydot, zdot)} initial overrides (m, m/s).

    ``fused`` (build_bha_whirl), ``crossing_prediction`` and ``settled_crossings`` (simulate) only change how fast
    the same model runs (``integrator``: runge_kutta5 takes 34k evaluations for 1 s,
    bogacki_shampine3 77k, runge_kutta3 111k, measured); False for both is the plain composed diagram with Drake's own
    step and isolation choices (bench/bench_bha_whirl.py compares them).

    Event isolation to 1e-9 s (event_accuracy 1e-7): the bit gauge's slip
    stops with |dV_rel/dt| up to ~100 m/s^2, so a 1e-8 s window would leave
    ~1e-6 m/s of slip at the switch to rolling (measured 1.2e-6 vs 1.1e-7).
    """
    built = build_bha_whirl(scenario, fused=fused)
    return simulate(built.diagram, scenario.t_final,
                    set_initial_conditions=lambda root: built.set_spinning(root, lateral=lateral),
                    log=built.log_ports(), integrator=integrator, accuracy=accuracy,
                    event_accuracy=event_accuracy, max_step_size=max_step_size, log_period=log_period,
                    progress=progress, crossing_prediction=crossing_prediction,
                    settled_crossings=settled_crossings and crossing_prediction, **kwargs)
