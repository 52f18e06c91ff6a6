"""BHA description: TOML loading, unit conversion, refinement, and bad input.

Bad input must be refused before any analysis with a message naming the key,
its value and the valid range (CLI: exit code 2, one line, no traceback).
"""

import math
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from downhole_dynamics import units
from downhole_dynamics.bha import BHA, Bit, GaugeWellbore, Section, Stabilizer, bha_from_dict, load_bha, thesis_bha
from downhole_dynamics.validation import ParameterError

ROOT = Path(__file__).resolve().parents[1]

MINIMAL = textwrap.dedent("""
    name = "test BHA"
    [[sections]]
    length_m = 30
    od_in = 6.75
    id_in = 2.8125
    youngs_modulus_GPa = 207
    poisson_ratio = 0.3
    density_kg_m3 = 7850
    elements = 3
    [[stabilizers]]
    node = 2
    blade_od_in = 8.25
    [bit]
    od_in = 8.5
    blades = 6
    [wellbore]
    diameter_in = 8.75
""")


def write(tmp_path, text, name="bha.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_thesis_bha_values():
    bha = thesis_bha()
    assert bha.n_nodes == 7 and bha.length == pytest.approx(200.0)
    s = bha.sections[0]
    assert s.od == pytest.approx(6.75 * 0.0254) and s.id == pytest.approx(4.5 * 0.0254)
    # M_BHA = pi/4 rho L (OD^2 - ID^2) = 20,136.9 kg (digest 3.6.1)
    assert bha.mass == pytest.approx(20136.9, rel=1e-5)
    assert [st.node for st in bha.stabilizers] == [1, 6]
    # clearances cST = cDB = 0.5 in, cBH = 1.375 in (digest 2.4)
    assert bha.contact_radius(6)[1] == pytest.approx(0.5 * 0.0254)
    assert bha.contact_radius(7)[1] == pytest.approx(0.5 * 0.0254)
    assert bha.contact_radius(4)[1] == pytest.approx(1.375 * 0.0254)
    assert bha.drill_pipe.mass == pytest.approx(10877, rel=1e-4)
    assert bha.bit.blades == 8


def test_units_in_keys_and_values_are_equivalent(tmp_path):
    a = load_bha(write(tmp_path, MINIMAL))
    b = load_bha(write(tmp_path, MINIMAL.replace("od_in = 6.75", 'od = "171.45 mm"')
                       .replace("length_m = 30", 'length = "98.4251968503937 ft"'), "b.toml"))
    assert b.sections[0].od == pytest.approx(a.sections[0].od, rel=1e-12)
    assert b.sections[0].length == pytest.approx(a.sections[0].length, rel=1e-12)


def test_old_borehole_section_is_read_with_a_deprecation_warning(tmp_path):
    # [borehole] was the section's name before the one-vocabulary rename: files keep working
    new = load_bha(write(tmp_path, MINIMAL))
    with pytest.warns(DeprecationWarning, match=r"\[borehole\] is now called \[wellbore\]"):
        old = load_bha(write(tmp_path, MINIMAL.replace("[wellbore]", "[borehole]"), "old.toml"))
    assert old.wellbore == new.wellbore and old.wellbore.diameter == pytest.approx(units.in_to_m(8.75), rel=1e-12)
    both = MINIMAL + "[borehole]\ndiameter_in = 8.75\n"
    with pytest.raises(ParameterError, match=r"give \[wellbore\] only"):
        load_bha(write(tmp_path, both, "both.toml"))


def test_refinement_keeps_description_nodes():
    bha = thesis_bha()
    mesh = bha.mesh(max_element_length=2.0)
    assert mesh.n_elements == 6 * 17
    for node in range(1, 8):
        assert mesh.node_x[mesh.node_of(node) - 1] == pytest.approx(200.0 * (node - 1) / 6)
    assert max(mesh.element_length) <= 2.0 + 1e-12


@pytest.mark.parametrize("change,pattern", [
    (("length_m = 30", "length_m = -30"), r"length = -30 m: must be > 0"),
    (("length_m = 30", "length_m = 0"), r"length = 0 m: must be > 0"),
    (("id_in = 2.8125", "id_in = 7.0"), r"id = 0.1778 m: must be < od = 0.17145 m"),
    (("blade_od_in = 8.25", "blade_od_in = 8.75"), r"blade_od = 0.22225 m: must be < wellbore.diameter"),
    (("node = 2", "node = 9"), r"stabilizers\[0\].node = 9: valid range is 1..4"),
    (("elements = 3", "elements = 3\ncolor = 'red'"), r"sections\[0\]: unknown key\(s\) color"),
    (("od_in = 6.75", "od = 6.75"), r"sections\[0\].od = 6.75: missing unit"),
    (("od_in = 6.75", "od_furlong = 6.75"), r"sections\[0\].od_furlong: unknown unit 'furlong' for a length"),
    (("od_in = 6.75", 'od = "6.75 parsec"'), r"unknown unit 'parsec'"),
    (("poisson_ratio = 0.3", "poisson_ratio = 0.7"), r"poisson_ratio = 0.7: valid range is \(-1, 0.5\)"),
    (("blades = 6", "blades = 0"), r"bit.blades = 0: must be >= 1"),
    (("diameter_in = 8.75", "diameter_in = 8.0"), r"bit.od = 0.2159 m: must be <= wellbore.diameter"),
])
def test_bad_input_is_named(tmp_path, change, pattern):
    text = MINIMAL.replace(*change)
    assert text != MINIMAL
    with pytest.raises((ParameterError, units.UnitError), match=pattern):
        load_bha(write(tmp_path, text))


def test_unknown_top_level_table(tmp_path):
    with pytest.raises(ParameterError, match=r"unknown key\(s\) motor"):
        load_bha(write(tmp_path, MINIMAL + "\n[motor]\nrpm = 3\n"))


def test_campbell_cli_bad_file_exits_2_with_one_line(tmp_path):
    path = write(tmp_path, MINIMAL.replace("length_m = 30", "length_m = -30"))
    proc = subprocess.run([sys.executable, str(ROOT / "analysis" / "campbell.py"), str(path), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "length = -30 m: must be > 0" in lines[0]
    assert "Traceback" not in proc.stderr


@settings(max_examples=60, deadline=None)
@given(length=st.floats(-10, 10), od=st.floats(-0.5, 0.5), id_=st.floats(-0.5, 0.5))
def test_section_validation_property(length, od, id_):
    """A section is accepted exactly when length > 0, od > 0 and 0 <= id < od."""
    valid = length > 0 and od > 0 and 0 <= id_ < od
    try:
        Section(length=length, od=od, id=id_, youngs_modulus=2e11, density=7850, elements=1, poisson_ratio=0.3)
        accepted = True
    except ParameterError as error:
        accepted = False
        assert " = " in str(error) and ("must be" in str(error) or "valid range" in str(error))
    assert accepted == valid


@settings(max_examples=40, deadline=None)
@given(blade=st.floats(0.15, 0.3), hole=st.floats(0.2, 0.3))
def test_stabilizer_must_fit_in_hole(blade, hole):
    section = Section(length=10, od=0.15, id=0.05, youngs_modulus=2e11, density=7850, elements=2, poisson_ratio=0.3)
    make = lambda: BHA(sections=(section,), bit=Bit(od=min(0.16, hole)), wellbore=GaugeWellbore(diameter=hole),
                       stabilizers=(Stabilizer(node=2, blade_od=blade),))
    if blade < hole:
        assert make().stabilizers[0].blade_od == blade
    else:
        with pytest.raises(ParameterError, match="blade_od"):
            make()


def test_shear_modulus_or_poisson_but_not_both():
    common = dict(length=1, od=0.1, id=0.0, youngs_modulus=2e11, density=7850)
    assert Section(**common, shear_modulus=8e10).nu == pytest.approx(0.25)
    with pytest.raises(ParameterError, match="exactly one of poisson_ratio or shear_modulus"):
        Section(**common)
    with pytest.raises(ParameterError, match="exactly one of poisson_ratio or shear_modulus"):
        Section(**common, poisson_ratio=0.3, shear_modulus=8e10)


def test_python_api_equals_file():
    data = {"name": "api", "sections": [{"length_m": 30, "od_in": 6.75, "id_in": 2.8125, "youngs_modulus_GPa": 207,
                                         "poisson_ratio": 0.3, "density_kg_m3": 7850, "elements": 3}],
            "bit": {"od_in": 8.5, "blades": 6}, "wellbore": {"diameter_in": 8.75}}
    from_dict = bha_from_dict(data)
    direct = BHA(sections=(Section(length=30, od=6.75 * 0.0254, id=2.8125 * 0.0254, youngs_modulus=207e9,
                                   density=7850, elements=3, poisson_ratio=0.3),),
                 bit=Bit(od=8.5 * 0.0254, blades=6), wellbore=GaugeWellbore(diameter=8.75 * 0.0254), name="api")
    assert from_dict.sections == direct.sections and from_dict.bit == direct.bit
    assert math.isclose(from_dict.wellbore.diameter, direct.wellbore.diameter)


# --- machine rotors: [[supports]] bearings, [loads] axial_force, no bit/borehole (issue 15) ---

ROTOR = textwrap.dedent("""
    name = "machine rotor"
    [[sections]]
    length_m = 1.2
    od_mm = 60
    id_mm = 0
    youngs_modulus_GPa = 210
    poisson_ratio = 0.3
    density_kg_m3 = 7850
    elements = 4
    [[supports]]
    node = 1
    kxx_N_m = 1e7
    kyy = "2e4 N/mm"
    cxx_N_s_m = 500
    cyy_N_s_m = 500
    kxy_N_m = -3e5
    [[supports]]
    node = 5
    kxx_N_m = 1e7
    kyy_N_m = 1e7
    [loads]
    axial_force_kN = 12
""")


def test_machine_rotor_file_with_bearings_and_axial_force(tmp_path):
    bha = load_bha(write(tmp_path, ROTOR))
    assert bha.bit is None and bha.wellbore is None
    first, second = bha.supports
    assert (first.node, first.kxx, first.kyy, first.kxy, first.kyx, first.cxx) == (1, 1e7, 2e7, -3e5, 0.0, 500.0)
    assert second.node == 5 and second.cxx == 0.0
    assert bha.loads.axial_force == pytest.approx(12e3)


@pytest.mark.parametrize("change,pattern", [
    (("node = 5\nkxx_N_m = 1e7", "node = 5\nkxx_N_m = -1e7"), r"supports.kxx = -1e\+07 N/m: must be >= 0"),
    (("node = 5", "node = 6"), r"supports\[1\].node = 6: valid range is 1..5"),
    (("kxy_N_m = -3e5", "kzz_N_m = 1"), r"supports\[0\]: unknown key\(s\) kzz_N_m"),
    (("axial_force_kN = 12", "axial_force = 12"), r"loads.axial_force = 12: missing unit"),
])
def test_bad_bearing_and_load_input_is_named(tmp_path, change, pattern):
    text = ROTOR.replace(*change)
    assert text != ROTOR
    with pytest.raises((ParameterError, units.UnitError), match=pattern):
        load_bha(write(tmp_path, text))


def test_stabilizers_need_a_borehole(tmp_path):
    text = MINIMAL.split("[bit]")[0]
    with pytest.raises(ParameterError, match=r"stabilizers: need a \[wellbore\]"):
        load_bha(write(tmp_path, text))
