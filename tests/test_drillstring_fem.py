"""The FEM drillstring (thesis Tables 4-6): Timoshenko BHA + drill-pipe lump + top drive +
PDC bit + a borehole contact at every node.

Facts checked: the spin-up time constant tau = C_total / k_T (digest 2.4 analytical note);
small lateral motion about steady rotation at the frequency of the modal analysis of the
same structure; energy closes over a Table 5 run with impacts; the scenarios read Tables
5 and 6; bad input is refused before any simulation.
"""

import numpy as np
import pytest

from downhole_dynamics.analysis.modal import craig_bampton, damped_modes
from downhole_dynamics.diagrams.drillstring import (SCENARIO_DIR, build_fem_drillstring, fem_contact_name, load_drillstring_scenario,
                                  run_drillstring, simulation_options)
from downhole_dynamics.diagrams.simulate import simulate
from downhole_dynamics.conventions import LAT_Y, SPIN
from downhole_dynamics.validation import ParameterError
from tests.fused_checks import assert_fused_matches_composed


@pytest.fixture(scope="module")
def table6():
    return load_drillstring_scenario("thesis_table6")


@pytest.fixture(scope="module")
def table5():
    return load_drillstring_scenario("thesis_table5")


def test_scenarios_carry_tables_5_and_6(table5, table6):
    rpm = 60 / (2 * np.pi)
    assert table5.speed * rpm == pytest.approx(100) and table6.speed * rpm == pytest.approx(120)
    assert table5.friction.mu_kinetic == 0.07 and table6.friction.mu_kinetic == 0.2
    assert table5.friction.mu_static == pytest.approx(1.2 * 0.07)
    assert table5.bha.sections[0].id == pytest.approx(4 * 0.0254)
    assert table6.bha.sections[0].id == pytest.approx(4.5 * 0.0254)
    for s in (table5, table6):
        assert s.bha.wellbore.wall_stiffness == 2e8 and s.code_wall_stiffness == 2e9
        assert s.static_load == 50e3
        # e = 3 mm at node 6 times the whole BHA mass (code): 60.41 kg m with ID 4.5 in
        (imbalance,) = s.bha.imbalances
        assert imbalance.node == 6
        assert imbalance.unbalance == pytest.approx(0.003 * s.bha.mass)
    assert table6.bha.imbalances[0].unbalance == pytest.approx(60.41, rel=1e-3)
    assert table6.with_code_wall_stiffness().bha.wellbore.wall_stiffness == 2e9
    names = [fem_contact_name(table6.bha, n) for n in table6.contact_nodes]
    assert names == ["top_stabilizer", "collar_node2", "collar_node3", "collar_node4", "collar_node5",
                     "stabilizer_node6", "bit_gauge"]
    built = build_fem_drillstring(table6)
    # collars touch at c_BH = 4.75 - 3.375 in = 34.925 mm; stabilizers and bit gauge at 12.7 mm
    clearances = [built.contacts[n].params.clearance for n in table6.contact_nodes]
    np.testing.assert_allclose(clearances, [0.0127] + [0.034925] * 4 + [0.0127] * 2, rtol=1e-9)
    # the hook holds the buoyed weight less W0: the bit carries W0 (with the steady depth of cut)
    weight = float(np.sum(built.full_model.f_gravity[0::6]))
    assert built.hook_force == pytest.approx(50e3 - weight)
    assert built.steady["wob"] == pytest.approx(50e3, rel=1e-3)


def test_spin_up_follows_the_first_order_law(table6):
    """Contacts and bit off, from rest, the table turning at omega: the string's spin is
    omega (1 - exp(-t / tau)), tau = C_total / k_T = 14,500 / 600 = 24.2 s (digest 2.4), within
    1e-3 of omega after the J / C = 7 ms transient. Individual nodes lead or lag the mean by the
    twist rate of the torsionally flexible collars (C_total phidot-dot over the element
    stiffness, ~5e-3 omega here), so the law is checked on the damping-weighted mean spin
    (the speed the damping torque sees). Craig-Bampton (nodes 1, 7 + 4 modes) keeps it fast."""
    scenario = table6.with_changes(contact_nodes=(), bit_on=False, start="rest", accuracy=1e-5)
    built = build_fem_drillstring(scenario, reduction=lambda m: craig_bampton(m, [1, 7], 4))
    res = run_drillstring(scenario, t_final=3.0, built=built, progress=False, log_period=0.02,
                          max_step_size=0.02)
    damping = np.diag(built.full_model.C)[SPIN::6]
    tau = damping.sum() / built.model.drive_stiffness
    assert tau == pytest.approx(14500 / 600)
    t = res.t
    spin = res["nodes"][:, 5::8] @ damping / damping.sum()
    error = spin / scenario.speed - (1 - np.exp(-t / tau))
    late = t > 0.05
    print(f"spin-up: max |phidot/omega - (1 - exp(-t/tau))| = {np.abs(error[late]).max():.3g}")
    assert np.abs(error[late]).max() < 1e-3
    assert spin[-1] / scenario.speed == pytest.approx(1 - np.exp(-3.0 / tau), abs=1e-3)


def test_small_lateral_motion_whirls_at_the_modal_frequency(table6):
    """Bit and contacts off, steady rotation at 120 rpm, gravity, K_G and gyroscopics on: a
    small (0.1 mm) initial state along one complex mode of the modal analysis of the same
    model (free lateral supports, as the contacts leave it) oscillates at that mode's damped
    frequency; zero crossings over 3 periods, within 0.5 %."""
    scenario = table6.with_changes(contact_nodes=(), bit_on=False, accuracy=1e-8)
    scenario = scenario.with_changes(bha=scenario.bha.with_changes(imbalances=()))
    built = build_fem_drillstring(scenario)
    modes = damped_modes(built.full_model, scenario.speed, n_modes=26)
    # the highest lateral forward mode below the torsional ones (~2.1 Hz, a few periods in 1.5 s)
    lateral = [k for k, w in enumerate(modes.whirl) if w == "forward"]
    k = lateral[-1]
    frequency = modes.frequency_hz[k]
    assert 1.0 < frequency < 5.0
    shape, eigenvalue = modes.shapes[:, k], modes.eigenvalues[k]
    size = np.abs(shape[LAT_Y::6])
    node = int(np.argmax(size)) + 1
    amplitude = 1e-4 / size.max()
    du, dv = np.real(amplitude * shape), np.real(amplitude * eigenvalue * shape)
    setup = built.initial_conditions()

    def start(root):
        setup(root)
        context = built.bha.GetMyContextFromRoot(root)
        x = context.get_continuous_state_vector().CopyToVector()
        n = built.model.n
        built.bha.set_state(context, x[:n] + du, x[n:] + dv)

    res = simulate(built.diagram, 3.2 / frequency, set_initial_conditions=start, log=built.log_ports(),
                   log_period=2e-3, progress=False, **simulation_options(scenario))
    y, t = res["nodes"][:, 8 * (node - 1)], res.t
    up = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    crossings = t[up] - y[up] * (t[up + 1] - t[up]) / (y[up + 1] - y[up])
    measured = (crossings.size - 1) / (crossings[-1] - crossings[0])
    print(f"mode {k}: modal {frequency:.6f} Hz, simulated {measured:.6f} Hz")
    assert crossings.size >= 3
    assert measured == pytest.approx(frequency, rel=5e-3)


def _trapezoid(t, power):
    return float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t)))


@pytest.mark.slow
def test_energy_closes_over_a_table5_run(table5):
    """Table 5 (100 rpm, mu 0.07, ID 4 in), steady start, 0.2 s: the node-6 stabilizer impacts
    the wall from 0.085 s. Drive work + hook work + imbalance work (the thesis's imbalance is a
    prescribed rotating force) = damping + contact work (wall and friction) + rock work +
    change of mechanical energy (kinetic, strain, gravity, pipe spring), within 1 % of the
    drive work."""
    built = build_fem_drillstring(table5)
    res = run_drillstring(table5, t_final=0.2, built=built, progress=False, log_period=0.0)
    assert any(e.contact == "stabilizer_node6" and e.from_mode == "free" for e in res.events)
    model = built.model
    t = res.t
    n = model.n
    q, qdot = res["state"][:, :n], res["state"][:, n:]
    udot = model.to_physical(qdot)
    mechanical = res["energy.total"]
    damping = _trapezoid(t, np.einsum("ij,jk,ik->i", qdot, model.C, qdot))
    drive = _trapezoid(t, res["drive.torque"] * res["table.speed"])
    hook = _trapezoid(t, built.hook_force * udot[:, 0])
    (imbalance,) = table5.bha.imbalances
    base = 6 * (model.node_of(imbalance.node) - 1)
    phi, phidot = model.to_physical(q)[:, base + SPIN], udot[:, base + SPIN]
    force = imbalance.unbalance * phidot**2
    imbalance_work = _trapezoid(t, force * (np.cos(phi) * udot[:, base + 1] + np.sin(phi) * udot[:, base + 2]))
    contact_work = 0.0
    for node, contact in built.contacts.items():
        b = 6 * (model.node_of(node) - 1)
        contact_work += _trapezoid(t, np.sum(res[f"{contact.get_name()}.wrench"] * udot[:, b:b + 6], axis=1))
    b = 6 * (model.node_of(table5.bha.bit_node) - 1)
    rock = _trapezoid(t, np.sum(res["bit.wrench"] * udot[:, b:b + 6], axis=1))
    change = mechanical[-1] - mechanical[0]
    residual = drive + hook + imbalance_work + contact_work + rock - damping - change
    print(f"energy (J): drive {drive:.6g}, hook {hook:.6g}, imbalance {imbalance_work:.6g}, "
          f"contacts {contact_work:.6g}, rock {rock:.6g}, damping {damping:.6g}, change {change:.6g}, "
          f"residual {residual:.3g}")
    assert contact_work < 0 and rock < 0
    assert abs(residual) < 0.01 * abs(drive)


def test_bad_input_is_refused_before_simulation(table6, tmp_path):
    with pytest.raises(ParameterError, match="valid range is 1..7"):
        table6.with_changes(contact_nodes=(1, 9))
    with pytest.raises(ParameterError, match="listed twice"):
        table6.with_changes(contact_nodes=(1, 1))
    with pytest.raises(ParameterError, match="stick mode"):
        table6.with_changes(start="rest")
    text = (SCENARIO_DIR / "thesis_table6.toml").read_text()
    (tmp_path / "thesis_bha.toml").write_text((SCENARIO_DIR / "thesis_bha.toml").read_text())
    for old, new, message in (("node = 6                          # Table 6", "node = 12", "imbalance.node = 12"),
                              ('nodes = "all"', "nodes = [1, 6, 8]", "node = 8"),
                              ("id_in = 4.5", "id_in = 7.0", "id")):
        bad = tmp_path / "bad_table6.toml"
        assert old in text
        bad.write_text(text.replace(old, new))
        with pytest.raises(ParameterError, match=message):
            load_drillstring_scenario(bad)


@pytest.mark.slow
def test_table5_starts_with_discrete_impacts_at_the_bottom_stabilizer(table5):
    """Table 5 (mu 0.07), steady start, 0.3 s: the node-6 stabilizer, which carries the
    imbalance, hits the wall repeatedly and leaves it each time (contact intervals of ~10 ms,
    under a tenth of the 0.6 s revolution: discrete impacts, the thesis's Fig. 50 (e)), never rolls;
    the upper stabilizer, 167 m away, stays free."""
    res = run_drillstring(table5, t_final=0.3, progress=False, log_period=1e-3)
    impacts = [e for e in res.events if e.contact == "stabilizer_node6" and e.from_mode == "free"]
    separations = [e for e in res.events if e.contact == "stabilizer_node6" and e.to_mode == "free"]
    assert len(impacts) >= 2 and len(separations) >= 2
    durations = [s.t - i.t for i, s in zip(impacts, separations)]
    assert max(durations) < 0.1 * 2 * np.pi / table5.speed             # a tenth of a revolution
    assert "rolling" not in set(res.mode_of("stabilizer_node6"))
    assert set(res.mode_of("top_stabilizer")) == {"free"}


@pytest.mark.slow
def test_node6_stabilizer_rolls_with_whirl_minus_r_over_r_spin(table6):
    """Exact rolling in the full drillstring (bit, gravity, seven contacts): the node-6
    stabilizer started against the wall (2.5 mm into the 2e8 N/m wall, which carries the
    m Omega^2 r of its ~107 rad/s backward whirl) with no slip, V_rel = R phidot + Omega r = 0.
    While it rolls: |V_rel| <= 1e-6 m/s and whirl = -(R/r) phidot within 0.5 %. The rolling
    radius is the actual r, not the clearance c of the thesis's -(R/c) phidot: the elastic wall
    is penetrated by F_N / K_f, here 2.5 mm of 12.7 mm (a fast start), so R/c would be 20 % off."""
    R, c = table6.bha.contact_radius(6)
    r0 = c + 2.5e-3
    lateral = {6: (r0, 0.0, 0.0, -R * table6.speed)}
    # it rolls for ~5.7 ms, slides back and rolls again (measured over 0.03 s): the first interval suffices
    res = run_drillstring(table6, t_final=0.008, progress=False, log_period=2e-4, lateral=lateral)
    rolling = res.mode_of("stabilizer_node6") == "rolling"
    # (samples at the steps, at most every 2e-4 s: while rolling the steps are ~0.3 ms)
    assert rolling.sum() > 10, res.events[:5]
    starts = [e.t for e in res.events if e.contact == "stabilizer_node6" and e.to_mode == "rolling"]
    ends = [e.t for e in res.events if e.contact == "stabilizer_node6" and e.from_mode == "rolling"]
    assert starts and ends and ends[0] - starts[0] > 5e-3, res.events[:5]
    name = "stabilizer_node6"
    assert np.max(np.abs(res[f"{name}.v_rel"][rolling])) <= 1e-6
    theory = -(R / res[f"{name}.r"]) * res[f"{name}.phidot"]
    np.testing.assert_allclose(res[f"{name}.whirl_speed"][rolling], theory[rolling], rtol=5e-3)
    assert np.all(res[f"{name}.whirl_speed"][rolling] < 0)             # backward whirl



def test_fused_drillstring_has_the_composed_diagram_dynamics(table6):
    """build_fem_drillstring(fused=True) (the BHA evaluates its seven contacts' wrenches, the bit's
    wrench enters through nodal_forces) against the composed diagram (every contact and the bit
    wired to wrench_node<N>): the same derivatives to round-off, with the bit on bottom and the
    bit gauge, node-6 stabilizer, a collar node and the top stabilizer in every contact mode."""
    R6, c6 = table6.bha.contact_radius(6)
    R4, c4 = table6.bha.contact_radius(4)
    lateral = {7: (c6 + 1e-4, 5e-4, 0.0, 0.01), 6: (1e-4, c6 + 1e-4, -0.01, 0.0),
               4: (-(c4 + 2e-4), 0.0, 0.0, 0.03), 1: (0.0, -(c6 + 1e-5), 0.02, 0.0)}
    mode_sets = [{7: "sliding_negative", 6: "rolling", 4: "sliding_positive", 1: "sliding_positive"},
                 {7: "rolling", 6: "rolling", 4: "free", 1: "free"},
                 {7: "sliding_positive", 6: "sliding_negative", 4: "rolling", 1: "rolling"},
                 {7: "free", 6: "free", 4: "free", 1: "free"}]
    def _set_state(built, context):
        built.initial_conditions(lateral)(context)

    composed = assert_fused_matches_composed(build_fem_drillstring(table6, fused=False),
                                             build_fem_drillstring(table6, fused=True), _set_state, mode_sets)
    # and the pushing changes the derivatives (the free set differs from the contact sets)
    assert np.max(np.abs(composed[0][0] - composed[3][0])) > 1e-3 * np.max(np.abs(composed[3][0]))
