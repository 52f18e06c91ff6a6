"""The lumped 3-mass, 6-DOF-per-mass drillstring (thesis Table 3, Fig. 46).

Facts checked: the scenario's numbers are the listing's formulas (digest 2.3 verified
values); the imbalance orbit of the time-domain model is the frequency-domain
steady state of the same lateral chain; energy closes over a run with impacts and
bit-rock contact; bad input is refused with a message naming the field.
"""

import dataclasses
import math

import numpy as np
import pytest

from downhole_dynamics.diagrams.drillstring import (LUMPED_CONTACTS, SCENARIO_DIR, build_lumped_drillstring,
                                  load_drillstring_scenario, run_drillstring, simulation_options)
from downhole_dynamics.diagrams.simulate import simulate
from downhole_dynamics.conventions import LAT_Y, LAT_Z
from downhole_dynamics.validation import ParameterError
from downhole_dynamics.systems import lumped_kernels
from downhole_dynamics.systems.lumped_drillstring import LUMPS, LumpedDrillstring, LumpedDrillstringParams

IN = 0.0254


@pytest.fixture(scope="module")
def table3():
    return load_drillstring_scenario("thesis_table3")


def _bit_gauge_at_1mm(table3):
    """Table 3 with the bit gauge's clearance reduced to 1 mm: it impacts and slides within 0.3 s."""
    contacts = list(table3.contacts)
    contacts[2] = dataclasses.replace(contacts[2], clearance=1e-3)
    return table3.with_changes(contacts=tuple(contacts))


def test_table3_values_are_the_listings_formulas(table3):
    # Lumped_Drillstring.m block I: 6.75 x 4 in collar, 90 m, steel 7850 kg/m^3, E = 200 GPa
    od, id_, length, rho, E = 6.75 * IN, 4 * IN, 90.0, 7850.0, 200e9
    area = math.pi / 4 * (od**2 - id_**2)
    mass = rho * area * length
    transverse = mass / 96 * (3 * (od**2 + id_**2) + length**2)     # the code's formula
    p = table3.string
    assert p.masses[1] == pytest.approx(mass, rel=1e-4)                # 10,583 kg (Table 3's 1.30583e4 is a typo)
    assert p.transverse_inertias[1] == pytest.approx(transverse, rel=1e-4)   # 8.9296e5
    assert p.bha_lateral_stiffness == pytest.approx(0.5 * 12 * E * transverse / length**3 / 1000, rel=1e-4)
    assert p.bha_axial_stiffness == pytest.approx(5 * area * E / length, rel=1e-4)
    # J_e = M_BHA e^2 = 192.88 kg m^2 on the BHA spin (eq. 63)
    j_bha = (mass + 1.0) / 8 * (od**2 + id_**2)
    assert p.polar_inertias[1] == pytest.approx(j_bha + mass * 0.135**2, rel=1e-4)
    assert p.bha_tilt_stiffness == 2e6                                 # the code's 2 K_phixy,dp
    # F_e = e M_BHA omega^2 = 307 kN at 140 rpm (digest 2.3)
    assert p.unbalance * table3.speed**2 == pytest.approx(307.08e3, rel=1e-3)
    # clearances 0.2 in (stabilizer, bit) and 0.325 in (collar) in the 7.4 in hole
    clearances = [c.clearance for c in table3.contacts]
    np.testing.assert_allclose(clearances, [0.2 * IN, 0.325 * IN, 0.2 * IN], rtol=1e-9)


def test_imbalance_orbit_is_the_frequency_domain_steady_state(table3):
    """Contacts out of reach, no load and no spin damping: the string spins at omega exactly,
    the imbalance is the force u omega^2 (cos omega t, sin omega t) on the BHA lump, and the
    lateral chain (springs, dampers, diagonal masses) answers with the steady orbit
    Re[(K - omega^2 M + i omega C)^-1 F e^{i omega t}]. Started on that orbit (the scenario's
    start = "orbit"), the time-domain model must stay on it (to the integrator's accuracy)."""
    far = tuple(dataclasses.replace(c, clearance=1.0) for c in table3.contacts)
    # no spin damping and no axial spring to ground: nothing loads the spin or lifts the bit
    # (1 mm above the rock) onto the formation
    string = dataclasses.replace(table3.string, spin_damping=0.0, pipe_axial_stiffness=0.0)
    scenario = table3.with_changes(contacts=far, string=string, start="orbit",
                              top_drive=dataclasses.replace(table3.top_drive, hook_load=0.0))
    built = build_lumped_drillstring(scenario)
    M, K, C = string.matrices()
    omega = scenario.speed
    y = [LumpedDrillstring.dof(lump, LAT_Y) for lump in LUMPS]
    # complex amplitude of y + i z: the y-chain driven by F = u omega^2 at the BHA lump
    Ky, Cy, My = K[np.ix_(y, y)], C[np.ix_(y, y)], np.diag(M[y])
    force = np.array([0.0, string.unbalance * omega**2, 0.0])
    amplitude = np.linalg.solve(Ky - omega**2 * My + 1j * omega * Cy, force)
    # the scenario's start = "orbit" puts every lump on this orbit
    np.testing.assert_allclose(string.imbalance_orbit(omega), amplitude, rtol=1e-12)
    start_on_orbit = built.initial_conditions()

    res = simulate(built.diagram, 0.25, set_initial_conditions=start_on_orbit, log=built.log_ports(),
                   log_period=5e-3, progress=False, **simulation_options(scenario))
    t = res.t
    for k, lump in enumerate(LUMPS):
        orbit = amplitude[k] * np.exp(1j * omega * t)
        simulated = res[f"{lump}_lump.y"] + 1j * res[f"{lump}_lump.z"]
        # within 1e-4 of the orbit radius (accuracy 1e-6 on mm-size states over ~1 revolution)
        assert np.max(np.abs(simulated - orbit)) < 1e-4 * abs(amplitude[k]), lump
    assert not res.events


def _trapezoid(t, power):
    return float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t)))


@pytest.mark.slow
def test_energy_closes_over_impacts_and_bit_contact(table3):
    """Drive + hook + imbalance + contact + rock work = change of mechanical energy + damping,
    within 1 % of the drive work, over 0.45 s with the bit landing and the bit gauge (clearance
    reduced to 1 mm so it hits early) impacting and sliding."""
    scenario = _bit_gauge_at_1mm(table3)
    res = run_drillstring(scenario, t_final=0.45, log_period=0.0, progress=False)
    assert any(e.contact == "bit_gauge" and e.from_mode == "free" for e in res.events)
    assert any(e.contact == "bit" and e.to_mode == "on_bottom" for e in res.events)
    t = res.t
    kinetic, potential, dissipation, imbalance = res["string_energy"].T
    mechanical = kinetic + potential + res["pipe.spring"]
    v = res["state"][:, 18:]
    drive = _trapezoid(t, res["motor.power"])           # constant-speed table: torque x omega
    work_in = {"drive": drive, "hook": _trapezoid(t, scenario.top_drive.hook_load * v[:, 0]),
               "imbalance": _trapezoid(t, imbalance)}
    # contact and rock wrenches (fx, fy, fz, mx, my, mz) on each lump's six velocities
    contact_work = sum(_trapezoid(t, np.sum(res[f"{name}.wrench"] * v[:, 6 * k:6 * k + 6], axis=1))
                       for k, name in enumerate(LUMPED_CONTACTS))
    rock_work = _trapezoid(t, np.sum(res["bit.wrench"] * v[:, 12:18], axis=1))
    damping = _trapezoid(t, dissipation)
    balance = sum(work_in.values()) + contact_work + rock_work - (mechanical[-1] - mechanical[0]) - damping
    print(f"energy (J): in {work_in}, contacts {contact_work:.6g}, rock {rock_work:.6g}, "
          f"change {mechanical[-1] - mechanical[0]:.6g}, damping {damping:.6g}, residual {balance:.3g}")
    assert abs(balance) < 0.01 * abs(drive)


def test_bad_input_is_refused_with_the_field_named(table3, tmp_path):
    with pytest.raises(ParameterError, match="masses"):
        dataclasses.replace(table3.string, masses=(1.0, 2.0))
    with pytest.raises(ParameterError, match="eccentricity"):
        dataclasses.replace(table3.string, eccentricity=-0.1)
    text = (SCENARIO_DIR / "thesis_table3.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("bha_radius_in = 3.375", "bha_radius_in = 3.8"))
    with pytest.raises(ParameterError, match="clearance"):
        load_drillstring_scenario(bad)
    with pytest.raises(ParameterError, match="unknown"):
        load_drillstring_scenario("thesis_table99")
    bad.write_text(text.replace('start = "code"', 'start = "sideways"'))
    with pytest.raises(ParameterError, match="initial.start"):
        load_drillstring_scenario(bad)


def test_old_borehole_section_is_read_with_a_deprecation_warning(table3, tmp_path):
    # the file's [wellbore] was [borehole] before the one-vocabulary rename
    old = tmp_path / "old.toml"
    old.write_text((SCENARIO_DIR / "thesis_table3.toml").read_text().replace("[wellbore]", "[borehole]"))
    with pytest.warns(DeprecationWarning, match=r"\[borehole\] is now called \[wellbore\]"):
        scenario = load_drillstring_scenario(old)
    assert scenario.string == table3.string and scenario.contacts == table3.contacts


def test_parameters_refuse_a_wrong_lump_count():
    with pytest.raises(ParameterError, match="3 values"):
        LumpedDrillstringParams(masses=(1, 1), polar_inertias=(1, 1, 1), transverse_inertias=(1, 1, 1),
                                    pipe_axial_stiffness=1, pipe_lateral_stiffness=1, pipe_tilt_stiffness=1,
                                    pipe_axial_damping=0, pipe_lateral_damping=0, bha_axial_stiffness=1,
                                    bha_lateral_stiffness=1, bha_tilt_stiffness=1, bha_torsional_stiffness=1,
                                    bha_axial_damping=0, bha_lateral_damping=0, spin_damping=0, tilt_damping=0)


def test_thesis_torque_sign_flips_the_contact_torque_on_the_spin(table3):
    """quirks.thesis_torque_sign: the code's T_z = -sign(phidot) F_t R (digest C.10). With the bit
    lump 1 mm into the wall and sliding, the bit's spin acceleration differs between the two
    signs by exactly 2 R F_t / J_bit, and the thesis-sign contacts cannot roll."""
    accelerations, friction = {}, {}
    for thesis in (False, True):
        scenario = table3.with_changes(thesis_torque_sign=thesis,
                                  string=dataclasses.replace(table3.string,
                                                             contact_torque_sign=-1.0 if thesis else 1.0),
                                  contacts=tuple(dataclasses.replace(c, allow_rolling=not thesis)
                                                 for c in table3.contacts))
        built = build_lumped_drillstring(scenario)
        root = built.diagram.CreateDefaultContext()
        built.initial_conditions()(root)
        context = built.string.GetMyContextFromRoot(root)
        x = context.get_continuous_state_vector().CopyToVector()
        x[LumpedDrillstring.dof("bit", LAT_Y)] = scenario.contacts[2].clearance + 1e-3
        context.SetContinuousState(x)
        gauge = built.contacts["bit_gauge"]
        gauge.set_mode(gauge.GetMyContextFromRoot(root), "sliding_positive")
        derivatives = built.string.EvalTimeDerivatives(context).CopyToVector()
        accelerations[thesis] = derivatives[18 + LumpedDrillstring.dof("bit", 3)]
        friction[thesis] = gauge.GetOutputPort("diagnostics").Eval(gauge.GetMyContextFromRoot(root))[5]
        assert all(c.params.allow_rolling != thesis for c in built.contacts.values())
    assert friction[False] == pytest.approx(friction[True]) and friction[False] < 0
    R, J = table3.contacts[2].contact_radius, table3.string.polar_inertias[2]
    assert accelerations[False] - accelerations[True] == pytest.approx(2 * R * friction[False] / J, rel=1e-9)


def _pressed_into_the_wall(scenario, seed):
    """q, v with every lump 1 mm into its wall (at a random angle), the bit 1 mm into the rock,
    random lateral and spin speeds."""
    rng = np.random.default_rng(seed)
    q, v = np.zeros(18), np.zeros(18)
    for k, lump in enumerate(LUMPS):
        angle = rng.uniform(0, 2 * math.pi)
        r = scenario.contacts[k].clearance + 1e-3
        q[LumpedDrillstring.dof(lump, LAT_Y)], q[LumpedDrillstring.dof(lump, LAT_Z)] = r * math.cos(angle), r * math.sin(angle)
        q[LumpedDrillstring.dof(lump, 3)] = rng.uniform(0, 6)
        v[LumpedDrillstring.dof(lump, LAT_Y)], v[LumpedDrillstring.dof(lump, LAT_Z)] = rng.normal(0, 0.1, 2)
        v[LumpedDrillstring.dof(lump, 3)] = rng.uniform(5, 20)
        v[LumpedDrillstring.dof(lump, 0)] = rng.normal(0, 1e-3)
    q[LumpedDrillstring.dof("bit", 0)] = 2e-3
    return q, v


@pytest.mark.parametrize("seed, contact_modes, spin, bottom", [
    (0, ("free", "free", "free"), "sliding_positive", "on_bottom"),
    (1, ("sliding_positive", "sliding_negative", "sliding_positive"), "sliding_positive", "on_bottom"),
    (2, ("sliding_positive", "free", "sliding_negative"), "stuck", "on_bottom"),      # the stick row alone
    (3, ("rolling", "sliding_positive", "rolling"), "stuck", "on_bottom"),            # stick + two rolling rows
    (4, ("sliding_negative", "rolling", "free"), "sliding_negative", "off_bottom"),
])
def test_fused_string_equals_the_composed_diagram(table3, seed, contact_modes, spin, bottom):
    """build_lumped_drillstring(fused=True) computes the contact wrenches and the Stribeck bit
    inside the string: in every mode combination its derivatives, rolling forces (trial forces
    when not rolling), bit wrench, bit loads, rock torque and stick guards (with the bit's torque
    capacity) are the composed diagram's (same laws on the same floats: equal to rounding)."""
    from downhole_dynamics.systems._bit_base import CONTACT_NAMES
    q, v = _pressed_into_the_wall(table3, seed)
    out = {}
    for fused in (False, True):
        built = build_lumped_drillstring(table3, fused=fused)
        root = built.diagram.CreateDefaultContext()
        built.initial_conditions()(root)
        context = built.string.GetMyContextFromRoot(root)
        built.string.set_state(context, q, v)
        for name, mode in zip(LUMPED_CONTACTS, contact_modes):
            built.contacts[name].set_mode(built.contacts[name].GetMyContextFromRoot(root), mode)
        built.string.stick.set_mode(context, spin)
        if fused:
            built.string.set_bit_contact(context, bottom)
        else:
            code = {name: c for c, name in CONTACT_NAMES.items()}[bottom]
            built.bit.GetMyContextFromRoot(root).get_mutable_abstract_state(built.bit.contact_index).set_value(code)
        bit_context = built.bit.GetMyContextFromRoot(root)
        out[fused] = np.concatenate([
            built.string.EvalTimeDerivatives(context).CopyToVector()[:36],     # (the fused one hosts the table too)
            built.string.GetOutputPort("rolling_force").Eval(context),
            built.string.GetOutputPort("bit_torque").Eval(context),
            built.bit.GetOutputPort("bit_wrench").Eval(bit_context),
            built.bit.GetOutputPort("bit_loads").Eval(bit_context),
            list(built.string.stick.guard_values(context).values())])     # stuck: the capacity margins
    assert np.any(out[False][18:36] != 0.0)
    np.testing.assert_allclose(out[True], out[False], rtol=1e-12, atol=1e-12 * np.max(np.abs(out[False])))


def test_fused_run_is_the_composed_run(table3):
    """0.3 s with the bit landing and the bit gauge (clearance 1 mm) impacting and sliding: the
    fused diagram takes the same steps and meets the same events at the same times as the
    composed one (same model, same floats)."""
    scenario = _bit_gauge_at_1mm(table3)
    runs = {fused: run_drillstring(scenario, t_final=0.3, log_period=0.0, progress=False,
                                   built=build_lumped_drillstring(scenario, fused=fused))
            for fused in (False, True)}
    composed, fused = runs[False], runs[True]
    assert any(e.contact == "bit_gauge" for e in composed.events)
    assert [(e.contact, e.from_mode, e.to_mode) for e in fused.events] == \
        [(e.contact, e.from_mode, e.to_mode) for e in composed.events]
    np.testing.assert_allclose([e.t for e in fused.events], [e.t for e in composed.events], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fused["state"][-1], composed["state"][-1], rtol=1e-9, atol=1e-12)


# ------------------------------------------------------------------ hosted top drive
@pytest.mark.parametrize("controller, damping", [("constant_speed", "ground"), ("constant_speed", "relative"),
                                                 ("pi", "ground")])
@pytest.mark.parametrize("seed, contact_modes, spin", [
    (0, ("free", "free", "free"), "sliding_positive"),
    (1, ("sliding_positive", "sliding_negative", "sliding_positive"), "sliding_negative"),
    (2, ("sliding_positive", "free", "rolling"), "stuck"),              # the Python path
])
def test_hosted_drive_is_the_top_drive_system(table3, seed, contact_modes, spin, controller, damping):
    """build_lumped_drillstring(host_drive=True) (the default) moves the top drive's table states
    and laws into the string: its derivatives (string and table), the drive's ports (rotary_table,
    drive_torque, motor, energy) and the string's are those of the same fused diagram with a
    TopDrive system (host_drive=False) at the same state, table angle and speed, PI integral
    and operating point (TopDrive's laws on the same floats: equal to 1e-12)."""
    top = dataclasses.replace(table3.top_drive, controller=controller, damping_reference=damping,
                              proportional_gain=5e3 if controller == "pi" else 0.0, integral_gain=2e3)
    scenario = table3.with_changes(top_drive=top)
    q, v = _pressed_into_the_wall(table3, seed)
    table = (0.37, top.speed * 0.93, 0.011)          # a wound-up pipe, the table off its set speed
    operating = (top.speed * 1.05, 0.8 * top.hook_load)
    out = {}
    for hosted in (False, True):
        built = build_lumped_drillstring(scenario, host_drive=hosted)
        assert (built.top_drive is built.string) == hosted
        assert built.string.compiled == (hosted is False or controller == "constant_speed")
        root = built.diagram.CreateDefaultContext()
        built.initial_conditions()(root)
        context = built.string.GetMyContextFromRoot(root)
        top_context = built.top_drive.GetMyContextFromRoot(root)
        built.string.set_state(context, q, v)
        built.top_drive.set_operating_point(top_context, *operating)
        built.top_drive.set_table(top_context, *table)
        for name, mode in zip(LUMPED_CONTACTS, contact_modes):
            built.contacts[name].set_mode(built.contacts[name].GetMyContextFromRoot(root), mode)
        built.string.stick.set_mode(context, spin)
        derivatives = built.string.EvalTimeDerivatives(context).CopyToVector()
        table_rates = (derivatives[36:] if hosted else
                       built.top_drive.EvalTimeDerivatives(top_context).CopyToVector())
        ports = built.log_ports()
        out[hosted] = np.concatenate([derivatives[:36], table_rates] + [
            ports[label].Eval(ports[label].get_system().GetMyContextFromRoot(root))
            for label in ("drive", "table", "pipe", "motor", "state", "string_energy", "bit_torque")])
    assert np.any(out[False][18:36] != 0.0) and out[False][36] != 0.0
    np.testing.assert_allclose(out[True], out[False], rtol=1e-12, atol=1e-12 * np.max(np.abs(out[False])))


def test_hosted_drive_run_is_the_top_drive_systems_run(table3):
    """0.3 s with the bit landing and the bit gauge (clearance 1 mm) impacting and sliding: the
    hosted drive takes the same steps and meets the same events at the same times, bit for bit
    (the same floats: the diagram's state is the same numbers in another order, RK5 works entry
    by entry and its error norm is a maximum)."""
    scenario = _bit_gauge_at_1mm(table3)
    runs = {hosted: run_drillstring(scenario, t_final=0.3, log_period=0.0, progress=False,
                                    built=build_lumped_drillstring(scenario, host_drive=hosted))
            for hosted in (False, True)}
    assert any(e.contact == "bit_gauge" for e in runs[False].events)
    assert [(e.t, e.contact, e.to_mode) for e in runs[True].events] == \
        [(e.t, e.contact, e.to_mode) for e in runs[False].events]
    assert runs[True].stats["steps"] == runs[False].stats["steps"]
    assert runs[True].stats["derivative_evaluations"] == runs[False].stats["derivative_evaluations"]
    for label in ("state", "table", "drive", "pipe", "motor"):
        np.testing.assert_array_equal(runs[True][label], runs[False][label])


def test_bundled_log_is_the_log_ports_signals(table3):
    """run_drillstring logs the string's thirteen ports through its one ``logged`` port and splits
    it back: the same signals (labels, columns, order) with the same values, bit for bit, as
    logging log_ports() one by one, over 0.3 s with impacts, sliding and the bit landing."""
    scenario = _bit_gauge_at_1mm(table3)
    bundled = run_drillstring(scenario, t_final=0.3, log_period=0.0, progress=False)
    built = build_lumped_drillstring(scenario)
    assert built.log_all_ports() is not None
    one_by_one = simulate(built.diagram, 0.3, set_initial_conditions=built.initial_conditions(),
                          log=built.log_ports(), log_period=0.0, progress=False, **simulation_options(scenario))
    assert any(e.contact == "bit_gauge" for e in bundled.events)
    assert list(bundled.signals) == list(one_by_one.signals)
    for name, values in one_by_one.signals.items():
        np.testing.assert_array_equal(bundled.signals[name], values, err_msg=name)
    assert bundled.modes == one_by_one.modes
    assert build_lumped_drillstring(scenario, host_drive=False).log_all_ports() is None


def test_a_stopped_runs_bundled_log_is_split_too(table3):
    """A run that stops (here on a state bound every state exceeds at once) hands back, in its
    SimulationError, what was logged under log_ports' labels, as a completed run does."""
    from downhole_dynamics.diagrams.simulate import SimulationError
    with pytest.raises(SimulationError) as stop:
        run_drillstring(table3, t_final=0.1, log_period=0.0, progress=False, max_state_abs=1e-3)
    signals = stop.value.results.signals
    assert "logged" not in signals and signals["pipe_lump.y"].size and signals["state"].shape[1] == 36


def test_hosted_drive_needs_the_fused_build(table3):
    with pytest.raises(ParameterError, match="host_drive = True needs fused"):
        build_lumped_drillstring(table3, fused=False, host_drive=True)


def test_default_build_hosts_only_a_constant_speed_drive(table3):
    """The compiled derivative covers the kinematic table: a speed controller keeps its TopDrive
    system by default, so the string's derivative stays compiled."""
    hosted = build_lumped_drillstring(table3)
    assert hosted.top_drive is hosted.string and hosted.string.compiled == lumped_kernels.AVAILABLE
    pi = table3.with_changes(top_drive=dataclasses.replace(table3.top_drive, controller="pi", proportional_gain=5e3))
    built = build_lumped_drillstring(pi)
    assert built.top_drive is not built.string and built.string.compiled == lumped_kernels.AVAILABLE


# ------------------------------------------------------------------ compiled derivative (numba)
compiled_only = pytest.mark.skipif(not lumped_kernels.AVAILABLE, reason="numba not installed")


def _variant(scenario, variant):
    """Table 3 with the thesis's contact torque sign, a tilted bit, or the code's tanh bit friction."""
    if variant == "thesis_sign":
        return scenario.with_changes(thesis_torque_sign=True,
                                     string=dataclasses.replace(scenario.string, contact_torque_sign=-1.0),
                                     contacts=tuple(dataclasses.replace(c, allow_rolling=False)
                                                    for c in scenario.contacts))
    if variant == "tilt":
        return scenario.with_changes(bit=dataclasses.replace(scenario.bit, tilt=0.05))
    if variant == "tanh":
        return scenario.with_changes(bit=dataclasses.replace(
            scenario.bit, friction=dataclasses.replace(scenario.bit.friction, regularization="tanh")))
    return scenario


@compiled_only
@pytest.mark.parametrize("seed, contact_modes, spin, bottom, variant", [
    (0, ("free", "free", "free"), "sliding_positive", "on_bottom", None),
    (1, ("sliding_positive", "sliding_negative", "sliding_positive"), "sliding_positive", "on_bottom", None),
    (5, ("sliding_negative", "free", "sliding_positive"), "sliding_negative", "on_bottom", None),
    (6, ("free", "sliding_positive", "free"), "sliding_positive", "off_bottom", None),
    (7, ("sliding_positive", "sliding_positive", "sliding_negative"), "sliding_positive", "on_bottom", "thesis_sign"),
    (8, ("free", "sliding_negative", "sliding_positive"), "sliding_negative", "on_bottom", "tilt"),
    (9, ("sliding_positive", "free", "free"), "sliding_positive", "on_bottom", "tanh"),
    (2, ("sliding_positive", "free", "sliding_negative"), "stuck", "on_bottom", None),      # falls back
    (3, ("rolling", "sliding_positive", "rolling"), "sliding_positive", "on_bottom", None),  # falls back
])
def test_compiled_derivatives_are_the_python_paths_bit_for_bit(table3, seed, contact_modes, spin, bottom, variant):
    """The fused string's compiled derivative (systems/lumped_kernels.py) repeats the Python
    path's floats operation for operation: equal to the last bit in every mode combination it
    covers (and it hands the others, stuck and rolling, to the Python path), so a run's event
    times do not move with it (a different rounding moves the late, chaotic ones)."""
    built = build_lumped_drillstring(_variant(table3, variant))
    string = built.string
    assert string.compiled
    root = built.diagram.CreateDefaultContext()
    built.initial_conditions()(root)
    context = string.GetMyContextFromRoot(root)
    for name, mode in zip(LUMPED_CONTACTS, contact_modes):
        built.contacts[name].set_mode(built.contacts[name].GetMyContextFromRoot(root), mode)
    string.stick.set_mode(context, spin)
    string.set_bit_contact(context, bottom)
    rng = np.random.default_rng(seed)
    for _ in range(20):
        q, v = _pressed_into_the_wall(table3, int(rng.integers(1 << 30)))
        q[LumpedDrillstring.dof("bit", 0)] = rng.uniform(-2e-3, 2e-3)      # on and off the rock surface
        out = {}
        for compiled in (True, False):
            string.compiled = compiled
            string.set_state(context, q, v)              # a fresh evaluation, not the cached one
            out[compiled] = string.EvalTimeDerivatives(context).CopyToVector()
        assert np.any(out[False][18:] != 0.0)
        np.testing.assert_array_equal(out[True], out[False])


@compiled_only
def test_compiled_derivative_follows_mode_and_operating_point_changes(table3):
    """The compiled derivative reads the contact modes, the spin direction, the bit's contact and
    W0 from a cache entry: changed in the same Context (as an event or a sweep changes them), the
    next evaluation uses the new values (equal to the Python path's, which reads them directly)."""
    built = build_lumped_drillstring(table3)
    string = built.string
    root = built.diagram.CreateDefaultContext()
    built.initial_conditions()(root)
    context = string.GetMyContextFromRoot(root)
    q, v = _pressed_into_the_wall(table3, 11)
    string.set_state(context, q, v)
    seen = set()
    gauge = built.contacts["bit_gauge"]
    for spin, bottom, hook, wall in [("sliding_positive", "on_bottom", 50e3, "free"),
                                     ("sliding_negative", "on_bottom", 50e3, "free"),
                                     ("sliding_negative", "off_bottom", 50e3, "free"),
                                     ("sliding_positive", "off_bottom", 20e3, "free"),
                                     ("sliding_positive", "on_bottom", 20e3, "free"),
                                     ("sliding_positive", "on_bottom", 20e3, "sliding_positive"),
                                     ("sliding_positive", "on_bottom", 20e3, "sliding_negative")]:
        gauge.set_mode(gauge.GetMyContextFromRoot(root), wall)
        string.stick.set_mode(context, spin)
        string.set_bit_contact(context, bottom)
        string.set_operating_point(context, table3.speed, hook)
        out = {}
        for compiled in (True, False):
            string.compiled = compiled
            out[compiled] = string.EvalTimeDerivatives(context).CopyToVector()
        np.testing.assert_array_equal(out[True], out[False])
        seen.add(tuple(out[True]))
    assert len(seen) == 7       # every change moved the derivatives


@compiled_only
def test_compiled_hypot_is_pythons():
    """The kernel's r = hypot(y, z) is CPython's math.hypot to the last bit (the C library's
    differs in the last bit for ~0.2 % of arguments), subnormals, zeros, inf and NaN included."""
    rng = np.random.default_rng(7)
    pairs = [(a * 10.0 ** e, b * 10.0 ** f) for a, b, e, f in zip(rng.normal(size=20000), rng.normal(size=20000),
                                                                 rng.uniform(-9, 2, 20000), rng.uniform(-9, 2, 20000))]
    pairs += [(0.0, 0.0), (-0.0, 0.0), (0.0, 1e-320), (5e-324, 5e-324), (1e-310, -3e-310), (1e308, 1e308),
              (1e-200, 1e-170), (3.0, 4.0), (math.inf, math.nan), (math.nan, 1.0)]
    for a, b in pairs:
        ours, python = lumped_kernels.python_hypot(a, b), math.hypot(a, b)
        assert ours == python or (math.isnan(ours) and math.isnan(python)), (a, b, ours, python)


@compiled_only
def test_compiled_run_is_the_python_run(table3):
    """0.3 s with the bit gauge (clearance 1 mm) impacting and sliding and the bit landing: the
    same steps, events and states, bit for bit, with and without the compiled derivative."""
    scenario = _bit_gauge_at_1mm(table3)
    runs = {}
    for compiled in (True, False):
        built = build_lumped_drillstring(scenario)
        built.string.compiled = compiled
        runs[compiled] = run_drillstring(scenario, t_final=0.3, log_period=0.0, progress=False, built=built)
    assert any(e.contact == "bit_gauge" for e in runs[False].events)
    assert [(e.t, e.contact, e.to_mode) for e in runs[True].events] == \
        [(e.t, e.contact, e.to_mode) for e in runs[False].events]
    assert runs[True].stats["derivative_evaluations"] == runs[False].stats["derivative_evaluations"]
    np.testing.assert_array_equal(runs[True]["state"], runs[False]["state"])


def test_compiled_needs_the_fused_build(table3):
    """compiled=True where the loop does not apply (the composed string reads its loads from
    ports) is refused with a one-line reason, not silently ignored."""
    with pytest.raises(ParameterError, match="compiled = True needs"):
        LumpedDrillstring(table3.string, compiled=True)


def test_step_report_is_get_modes_and_guard_values_in_every_mode(table3):
    # simulate() asks the fused string once per step (step_report) instead of get_modes and
    # guard_values: the same dicts in every spin and bit mode, also when the mode changes back
    built = build_lumped_drillstring(table3, fused=True)
    root = built.diagram.CreateDefaultContext()
    built.initial_conditions()(root)
    string = built.string
    context = string.GetMyContextFromRoot(root)
    string.set_state(context, *_pressed_into_the_wall(table3, 5))
    for spin in ("sliding_positive", "stuck", "sliding_negative", "sliding_positive"):
        for bottom in ("on_bottom", "off_bottom", "on_bottom"):
            string.stick.set_mode(context, spin)
            string.set_bit_contact(context, bottom)
            modes, guards, hint = string.step_report(context)
            assert modes == string.get_modes(context) == {string.stick.label: spin, string.bit_label: bottom}
            assert guards == string.guard_values(context) and hint is None
            assert string.step_report(context, False) == (modes, None, None)
