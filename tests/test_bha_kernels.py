"""The compiled free-acceleration inputs of the FE BHA (systems/bha_kernels.py, issue 18).

* It gives the Python path's free acceleration and gathered values (``_FloatKernel`` with
  ``compiled = None``: BoreholeContact.wrench per contact) to the bit (the same steps and events
  in a run need that: a last-bit difference changes the error-controlled steps), over random
  states with every fused contact near the wall in every mode it ports (free, sliding_positive,
  sliding_negative, rolling; 1-D and 2-D stick contacts; xdot = 0 and not; Stribeck and plain
  Coulomb), for a full and a Craig-Bampton model, with a drive at another kT and port forces.
  Dense and sparse gyroscopic products (shared by both paths).
* Its fallback rule: what it does not port (the regularized ``contact`` mode, a held slip
  direction, a non-BoreholeContact or regularized fused contact, ``DOWNHOLE_BHA_KERNEL=0``) goes
  to the Python path, whose result the call then returns.
* Its port of math.hypot (CPython's algorithm) gives math.hypot's bits, from subnormal to huge.
* The uncompiled function (plain Python) gives the compiled one's numbers.
"""

import math

import numpy as np
import pytest

from downhole_dynamics.analysis.modal import craig_bampton
from downhole_dynamics.bha import thesis_bha
from downhole_dynamics.conventions import AXIAL, DOFS_PER_NODE, LAT_Y, LAT_Z, SPIN
from downhole_dynamics.fem import assemble
from downhole_dynamics.friction import FrictionLaw
from downhole_dynamics.systems import bha_kernels
from downhole_dynamics.systems.borehole_contact import (FREE, ROLLING, SLIDING_NEGATIVE, SLIDING_POSITIVE,
                                                        BoreholeContact, BoreholeContactParams)
from downhole_dynamics.systems.timoshenko_bha import TimoshenkoBHA
from downhole_dynamics.validation import ParameterError

RPM120 = 4.0 * np.pi
NODES = (1, 6, 7)


def fused_bha(reduced=False, axial=False, friction_model="exact", contact_type=BoreholeContact):
    """The thesis BHA with fused contacts at both stabilizers and the bit gauge; node 6's contact
    plain Coulomb (mu_s = mu_k), the others Stribeck; ``axial``: 2-D stick contacts."""
    desc = thesis_bha()
    model = assemble(desc)
    if reduced:
        model = craig_bampton(model, boundary_nodes=list(NODES), n_modes=12)
    contacts = []
    for node in NODES:
        R, clearance = desc.contact_radius(node)
        law = FrictionLaw.coulomb(0.2) if node == 6 else FrictionLaw(0.24, 0.2, stribeck_decay=100.0)
        params = BoreholeContactParams(clearance=clearance, contact_radius=R, wall_stiffness=2e8,
                                       contact_damping=1e3, friction=law, friction_model=friction_model,
                                       axial_stick=axial, slip_stop_speed=1e-3 if axial else 0.0)
        contacts.append((node, contact_type(params, name=f"contact{node}")))
    bha = TimoshenkoBHA(model, attachment_nodes=[4], gravity=True, fused_contacts=contacts,
                        rolling_contacts=[(node, c.params.contact_radius, axial) for node, c in contacts])
    return bha, model, [c for _, c in contacts]


def random_state(bha, model, contacts, rng):
    """Nodes spinning and whirling, each contact node within +-0.1 % of its clearance (so the
    normal force takes both signs), axial speed zero at some contact nodes."""
    u = 1e-4 * rng.standard_normal(model.n_phys)
    u_dot = 1e-1 * rng.standard_normal(model.n_phys)
    u_dot[np.arange(model.n_nodes) * DOFS_PER_NODE + SPIN] += RPM120 * rng.uniform(-1.5, 1.5)
    for node, contact in zip(NODES, contacts):
        base = DOFS_PER_NODE * (model.node_of(node) - 1)
        angle = rng.uniform(0.0, 2.0 * np.pi)
        r = contact.params.clearance * (1.0 + 1e-3 * rng.uniform(-1.0, 1.0))
        u[base + LAT_Y], u[base + LAT_Z] = r * np.cos(angle), r * np.sin(angle)
        if rng.random() < 0.3:
            u_dot[base + AXIAL] = 0.0
    return np.concatenate([bha.generalized_from_physical(u), bha.generalized_from_physical(u_dot)])


def python_path(kernel, *args, **kwargs):
    compiled, kernel.compiled = kernel.compiled, None
    try:
        return kernel.free_acceleration(*args, **kwargs)
    finally:
        kernel.compiled = compiled


@pytest.mark.parametrize("reduced", [False, True])
@pytest.mark.parametrize("axial", [False, True])
@pytest.mark.parametrize("sparse_gyroscopic", [False, True])
def test_compiled_free_acceleration_equals_the_python_path(reduced, axial, sparse_gyroscopic, monkeypatch):
    from downhole_dynamics.systems import timoshenko_bha
    if sparse_gyroscopic:
        monkeypatch.setattr(timoshenko_bha, "_DENSE_GYRO_MAX_ENTRIES", 0)
    bha, model, contacts = fused_bha(reduced=reduced, axial=axial)
    kernel = bha._kernel
    assert kernel.dense_gyro != sparse_gyroscopic
    assert kernel.compiled is not None
    rng = np.random.default_rng(18)
    extra = 1e-2 * rng.standard_normal(model.n)
    pressing = {mode: 0 for mode in (SLIDING_POSITIVE, SLIDING_NEGATIVE, ROLLING)}
    for trial in range(300):
        x = random_state(bha, model, contacts, rng)
        modes = [float(m) for m in rng.integers(FREE, ROLLING + 1, size=len(NODES))]
        change = None if trial % 2 else 0.3 * model.drive_stiffness
        args = (x, modes, rng.uniform(-1.0, 1.0), 1.3 * model.drive_stiffness, change,
                extra if trial % 3 == 0 else None)
        a, values = kernel.free_acceleration(*args)
        a_python, values_python = python_path(kernel, *args)
        np.testing.assert_array_equal(a, a_python)
        assert values == values_python
        for j, (mode, contact) in enumerate(zip(modes, contacts)):
            g = _kinematics(contact, values_python[6 * j:6 * j + 6])
            if mode != FREE and g.r > 0.0 and contact._normal_force(g, int(mode)) > 0.0:
                pressing[int(mode)] += 1          # the contact presses on the wall: a wrench in both
    assert min(pressing.values()) > 20          # every mode ported with force on the wall, many times


def _kinematics(contact, values):
    from downhole_dynamics.systems.borehole_contact import _Kinematics
    y, z, ydot, zdot, phidot, xdot = values
    return _Kinematics(y, z, ydot, zdot, phidot, xdot, contact.params.contact_radius, contact.params.clearance)


def test_the_hypot_port_gives_math_hypot_to_the_bit():
    bha, model, _ = fused_bha()
    bha._kernel.compiled(np.zeros(2 * model.n), [0.0] * 3, 0.0, None, None)   # compiles the helpers too
    rng = np.random.default_rng(11)
    pairs = rng.standard_normal((20000, 2)) * 10.0 ** rng.uniform(-300, 300, size=(20000, 2))
    pairs = np.vstack([pairs, [[0.0, 4.146592814417177e-162], [5e-324, 1e-320], [0.0, 0.0], [3.0, 4.0],
                               [1e308, 1e308], [np.inf, np.nan], [np.nan, 1.0], [-2.0, -0.0]]])
    compiled = bha_kernels._hypot
    python = compiled.py_func
    for a, b in pairs.tolist():
        expected = math.hypot(a, b)
        for value in (python(a, b), compiled(a, b)):
            assert value == expected or (math.isnan(value) and math.isnan(expected)), (a, b)


def test_the_uncompiled_kernel_gives_the_compiled_numbers():
    bha, model, contacts = fused_bha()
    compiled = bha._kernel.compiled
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = random_state(bha, model, contacts, rng)
        dynamic = np.concatenate([[0.4 * model.drive_stiffness],
                                  rng.integers(FREE, ROLLING + 1, size=len(NODES)).astype(float)])
        results = []
        for function in (bha_kernels.fill_inputs, bha_kernels._fill_inputs):
            values, inputs = np.zeros_like(compiled.values), np.zeros_like(compiled.inputs)
            assert function(x, dynamic, compiled.floats, compiled.ints, values, inputs) == 0
            results.append(inputs)
        np.testing.assert_array_equal(results[0], results[1])


def test_what_the_kernel_does_not_port_goes_to_the_python_path(monkeypatch):
    bha, model, contacts = fused_bha(axial=True)
    kernel = bha._kernel
    x = random_state(bha, model, contacts, np.random.default_rng(7))
    # per call: a contact in the regularized "contact" mode (4), a held slip direction
    for modes, held in (([1.0, 4.0, 2.0], None), ([1.0, 1.0, 2.0], [(), (0.6, 0.8), ()])):
        assert kernel.compiled(x, modes, 0.0, None, held) is None
        a, values = kernel.free_acceleration(x, modes, 0.0, 0.0, None, None, held)
        a_python, values_python = python_path(kernel, x, modes, 0.0, 0.0, None, None, held)
        np.testing.assert_array_equal(a, a_python)
    # no held direction (all ()): the kernel serves
    assert kernel.compiled(x, [1.0, 1.0, 2.0], 0.0, None, [(), (), ()]) is not None
    # at build: a regularized contact, a contact type of its own, the switch
    assert fused_bha(friction_model="regularized")[0]._kernel.compiled is None

    class OwnContact(BoreholeContact):
        pass

    assert fused_bha(contact_type=OwnContact)[0]._kernel.compiled is None
    monkeypatch.setenv("DOWNHOLE_BHA_KERNEL", "0")
    assert fused_bha()[0]._kernel.compiled is None
    # no fused contacts: nothing to compile
    assert TimoshenkoBHA(assemble(thesis_bha()))._kernel.compiled is None


# ---------------------------------------------------------------- the 2-D stick's compiled solves
def stick_bha(reduced=False):
    """fused_bha's thesis BHA with rolling rows at nodes 1, 6, 7: 2-D sticks at 1 and 6, the bit
    gauge (7) 1-D, as the FEM drillstring's where the bit can dwell."""
    bha, model, contacts = fused_bha(reduced=reduced, axial=True)
    rolling = [(node, c.params.contact_radius, node != 7) for node, c in zip(NODES, contacts)]
    return TimoshenkoBHA(model, attachment_nodes=[4], gravity=True, fused_contacts=list(zip(NODES, contacts)),
                         rolling_contacts=rolling), model, contacts


def python_stick(kernel, *args):
    compiled, kernel.compiled_stick = kernel.compiled_stick, None
    try:
        return kernel._constrained_2d(*args)
    finally:
        kernel.compiled_stick = compiled


def test_the_python_sum_port_gives_builtin_sum_to_the_bit():
    """CPython 3.12 sums floats with Neumaier's compensation: the port follows it (ties of |total|
    and |term|, cancellations, signed zeros, a single term, none)."""
    rng = np.random.default_rng(12)
    bha, model, contacts = stick_bha()
    x = random_state(bha, model, contacts, rng)
    a, values = bha._kernel.free_acceleration(x, [3.0] * 3, 0.0, 0.0, None, None)
    bha._kernel._constrained_2d(a, values, [True, True, False], True)       # compiles the helpers
    compiled = bha_kernels._python_sum
    python = compiled.py_func
    for _ in range(20000):
        n = int(rng.integers(0, 8))
        terms = rng.standard_normal(n) * 10.0 ** rng.uniform(-8, 8, n)
        if n > 1 and rng.random() < 0.4:
            terms[1] = -terms[0] * (1.0 + 1e-16 * rng.standard_normal())     # near cancellation
        if n > 2 and rng.random() < 0.2:
            terms[2] = terms[0]                                                # |total| ties |term|
        if n and rng.random() < 0.05:
            terms[0] = -0.0
        expected = sum(terms.tolist())
        padded = np.concatenate([terms, [0.0]])
        for value in (python(padded, n), compiled(padded, n)):
            assert value == expected and math.copysign(1.0, value) == math.copysign(1.0, expected), terms


@pytest.mark.parametrize("reduced", [False, True])
def test_compiled_stick_solves_equal_the_python_path(reduced):
    """Every rolling set of the three contacts, with and without trial forces, over random states:
    the constrained acceleration and every lambda to the bit (the steps and events of a run depend
    on the last bit)."""
    bha, model, contacts = stick_bha(reduced=reduced)
    kernel = bha._kernel
    assert kernel.compiled_stick is not None
    rng = np.random.default_rng(21)
    for _ in range(400):
        x = random_state(bha, model, contacts, rng)
        modes = [float(m) for m in rng.integers(FREE, ROLLING + 1, size=len(NODES))]
        a, values = kernel.free_acceleration(x, modes, 0.0, 0.0, None, None)
        active = [bool(flag) for flag in rng.integers(0, 2, size=len(NODES))]
        for trial in (False, True):
            a_python, lam_python = python_stick(kernel, a, values, active, trial)
            a_compiled, lam_compiled = kernel._constrained_2d(a, values, active, trial)
            np.testing.assert_array_equal(a_compiled, a_python)
            assert lam_compiled == lam_python
            assert all(type(value) is float for value in lam_compiled)
            if any(active) or trial:
                assert any(value != 0.0 for value in lam_compiled)


def test_compiled_stick_refuses_a_rolling_contact_at_the_centre_as_the_python_path(monkeypatch):
    bha, model, contacts = stick_bha()
    kernel = bha._kernel
    x = np.zeros(2 * model.n)
    a, values = kernel.free_acceleration(x, [3.0] * 3, 0.0, 0.0, None, None)
    messages = []
    for path in (python_stick, lambda k, *args: k._constrained_2d(*args)):
        with pytest.raises(ParameterError) as error:
            path(kernel, a, values, [False, True, False], False)
        messages.append(str(error.value))
    assert messages[0] == messages[1] and "node 6" in messages[0]
    # r = 0 where no one rolls: only no trial force there
    assert path(kernel, a, values, [False, False, False], True)[1] == [0.0] * kernel.n_lambda
    monkeypatch.setenv("DOWNHOLE_BHA_KERNEL", "0")
    assert stick_bha()[0]._kernel.compiled_stick is None


def test_node_kinematics_gather_equals_the_generic_one():
    bha, model, contacts = fused_bha()
    context = bha.CreateDefaultContext()
    x = random_state(bha, model, contacts, np.random.default_rng(4))
    context.SetContinuousState(x)
    np.testing.assert_array_equal(bha.GetOutputPort("node_kinematics").Eval(context),
                                  bha._all_kinematics(context).reshape(-1))
    np.testing.assert_array_equal(bha.GetOutputPort("kinematics_node4").Eval(context),
                                  bha._all_kinematics(context)[model.node_of(4) - 1])
