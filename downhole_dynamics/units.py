"""Unit conversions at the edges of the program.

Everything inside the package is SI (m, kg, s, N, Pa, rad). Field units (in,
ft, lbf, psi, rpm, ...) are converted here and nowhere else: scenario files,
CLIs and plots call these functions, systems never do.

Two ways to state a quantity in a scenario file, both explicit:

* a key with a unit suffix, ``od_in = 6.75`` or ``length_m = 200``;
* a string value with a unit, ``od = "6.75 in"``.

:func:`to_si` converts either form for a quantity of a known dimension and
raises :class:`UnitError` naming the key when the unit is missing, unknown, or
of the wrong dimension.
"""

from __future__ import annotations

import math
import re

__all__ = [
    "UnitError", "DIMENSIONS", "to_si", "from_si", "convert", "parse_quantity",
    "IN", "FT", "LBF", "LBM", "PSI", "RPM", "G0",
    "rpm_to_rad_s", "rad_s_to_rpm", "in_to_m", "m_to_in", "ft_to_m", "m_to_ft",
    "lbf_to_n", "n_to_lbf", "psi_to_pa", "pa_to_psi",
]

# Exact definitions (NIST SP 811).
IN = 0.0254            # m
FT = 0.3048            # m
LBM = 0.45359237       # kg
G0 = 9.80665           # m/s^2, standard gravity
LBF = LBM * G0         # N
PSI = LBF / IN**2      # Pa
RPM = 2.0 * math.pi / 60.0  # rad/s per rev/min
HOUR = 3600.0


class UnitError(ValueError):
    """A quantity whose unit is missing, unknown or of the wrong dimension."""


# Factor to SI for each accepted unit spelling, grouped by dimension. Unit
# spellings are case sensitive where SI prefixes demand it (mm vs Mm).
DIMENSIONS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "km": 1e3, "in": IN, "ft": FT},
    "mass": {"kg": 1.0, "g": 1e-3, "t": 1e3, "lb": LBM, "lbm": LBM},
    "force": {"N": 1.0, "kN": 1e3, "MN": 1e6, "lbf": LBF, "klbf": 1e3 * LBF},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9, "bar": 1e5,
                 "psi": PSI, "ksi": 1e3 * PSI, "Msi": 1e6 * PSI},
    "density": {"kg_m3": 1.0, "kg/m3": 1.0, "g_cm3": 1e3, "g/cm3": 1e3, "sg": 1e3,
                "lb_ft3": LBM / FT**3, "lb/ft3": LBM / FT**3,
                # pounds per US gallon, the usual mud weight unit
                "ppg": LBM / (231.0 * IN**3), "lb_gal": LBM / (231.0 * IN**3)},
    "angular_speed": {"rad_s": 1.0, "rad/s": 1.0, "rpm": RPM, "hz": 2 * math.pi,
                      "Hz": 2 * math.pi},
    "frequency": {"Hz": 1.0, "hz": 1.0, "rad_s": 1.0 / (2 * math.pi),
                  "rad/s": 1.0 / (2 * math.pi), "rpm": 1.0 / 60.0},
    "speed": {"m_s": 1.0, "m/s": 1.0, "mm_s": 1e-3, "mm/s": 1e-3, "in_s": IN, "in/s": IN,
              "ft_s": FT, "ft/s": FT, "ft_h": FT / HOUR, "ft/h": FT / HOUR,
              "m_h": 1.0 / HOUR, "m/h": 1.0 / HOUR},
    "time": {"s": 1.0, "ms": 1e-3, "min": 60.0, "h": HOUR},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "stiffness": {"N_m": 1.0, "N/m": 1.0, "N_mm": 1e3, "N/mm": 1e3, "kN_m": 1e3,
                  "kN/m": 1e3, "MN_m": 1e6, "MN/m": 1e6, "lbf_in": LBF / IN,
                  "lbf/in": LBF / IN, "lbf_ft": LBF / FT, "lbf/ft": LBF / FT},
    "damping": {"N_s_m": 1.0, "N*s/m": 1.0, "Ns/m": 1.0, "kN_s_m": 1e3,
                "lbf_s_in": LBF / IN, "lbf*s/in": LBF / IN},
    "torsional_stiffness": {"N_m_rad": 1.0, "N*m/rad": 1.0, "Nm/rad": 1.0,
                            "kN_m_rad": 1e3, "kN*m/rad": 1e3,
                            "lbf_ft_rad": LBF * FT, "lbf*ft/rad": LBF * FT},
    "torsional_damping": {"N_m_s_rad": 1.0, "N*m*s/rad": 1.0, "Nms/rad": 1.0,
                          "lbf_ft_s_rad": LBF * FT},
    "moment_of_inertia": {"kg_m2": 1.0, "kg*m2": 1.0, "kg*m^2": 1.0,
                          "lb_ft2": LBM * FT**2, "lb*ft2": LBM * FT**2,
                          "lb_in2": LBM * IN**2},
    "torque": {"N_m": 1.0, "N*m": 1.0, "Nm": 1.0, "kN_m": 1e3, "kN*m": 1e3,
               "lbf_ft": LBF * FT, "lbf*ft": LBF * FT, "ft_lbf": LBF * FT},
    # distributed (per unit length) damping of mud on the string
    "damping_per_length": {"N_s_m2": 1.0, "N*s/m2": 1.0, "N*s/m^2": 1.0},
    "torsional_damping_per_length": {"N_m_s_rad_m": 1.0, "N*s/rad": 1.0, "N_s_rad": 1.0},
    "mass_per_length": {"kg_m": 1.0, "kg/m": 1.0, "lb_ft": LBM / FT, "lb/ft": LBM / FT},
    "length_per_force_length": {  # cable elongation coefficient
        "m_N_m": 1.0, "mm_kN_km": 1e-3 / 1e3 / 1e3, "ft_klbf_kft": FT / (1e3 * LBF) / (1e3 * FT)},
    "dimensionless": {"": 1.0, "1": 1.0, "-": 1.0},
}


def _factor(dimension: str, unit: str, key: str) -> float:
    try:
        table = DIMENSIONS[dimension]
    except KeyError:  # programming error, not user input
        raise KeyError(f"unknown dimension {dimension!r}") from None
    if unit in table:
        return table[unit]
    accepted = ", ".join(u for u in table if u)
    raise UnitError(f"{key}: unknown unit {unit!r} for a {dimension.replace('_', ' ')}; "
                    f"accepted units: {accepted}")


_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(\S*)\s*$")


def parse_quantity(text: str, key: str = "value") -> tuple[float, str]:
    """Split ``"6.75 in"`` into ``(6.75, "in")``; raise :class:`UnitError` if it is not a number with a unit."""
    match = _QUANTITY.match(text)
    if not match:
        raise UnitError(f"{key}: cannot read {text!r} as a number followed by a unit")
    return float(match.group(1)), match.group(2)


def convert(value: float, unit: str, dimension: str, key: str = "value") -> float:
    """Convert ``value`` given in ``unit`` (of ``dimension``) to SI."""
    return float(value) * _factor(dimension, unit, key)


def from_si(value, unit: str, dimension: str):
    """Convert an SI value (scalar or numpy array) to ``unit``."""
    return value / _factor(dimension, unit, unit)


def to_si(table: dict, name: str, dimension: str, *, required: bool = True,
          default: float | None = None, where: str = "") -> float | None:
    """Read quantity ``name`` of ``dimension`` from a parsed TOML ``table``, in SI.

    Looks for ``name_<unit>`` keys (``od_in``) and a plain ``name`` key holding a
    string with a unit (``od = "6.75 in"``). A plain number without a unit is an
    error unless the dimension is ``dimensionless``. Exactly one spelling may be
    given. Keys found are removed from ``table`` so the caller can report any
    keys left over as unknown.
    """
    label = f"{where}.{name}" if where else name
    found = []
    for key in list(table):
        if key == name or (key.startswith(name + "_") and key[len(name) + 1:] in DIMENSIONS[dimension]):
            found.append(key)
    if len(found) > 1:
        raise UnitError(f"{label}: given more than once ({', '.join(found)}); give one")
    if not found:
        if required:
            for key in table:
                if key.startswith(name + "_"):
                    full = f"{where}.{key}" if where else key
                    _factor(dimension, key[len(name) + 1:], full)  # raises: unknown unit
            units = ", ".join(f"{name}_{u}" for u in list(DIMENSIONS[dimension])[:3] if u)
            raise UnitError(f"{label}: missing (give it with a unit, e.g. {units})")
        return default
    key = found[0]
    raw = table.pop(key)
    full = f"{where}.{key}" if where else key
    if key == name:
        if isinstance(raw, str):
            number, unit = parse_quantity(raw, full)
            return convert(number, unit, dimension, full)
        if dimension == "dimensionless" and isinstance(raw, (int, float)) and not isinstance(raw, bool):
            return float(raw)
        raise UnitError(f"{full} = {raw!r}: missing unit; write e.g. {name}_{next(u for u in DIMENSIONS[dimension] if u)} = {raw!r}")
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise UnitError(f"{full} = {raw!r}: expected a number")
    return convert(raw, key[len(name) + 1:], dimension, full)


# Convenience conversions for code at the edges (CLIs, plots, tests).
def rpm_to_rad_s(rpm):
    return rpm * RPM


def rad_s_to_rpm(omega):
    return omega / RPM


def in_to_m(inches):
    return inches * IN


def m_to_in(metres):
    return metres / IN


def ft_to_m(feet):
    return feet * FT


def m_to_ft(metres):
    return metres / FT


def lbf_to_n(lbf):
    return lbf * LBF


def n_to_lbf(newtons):
    return newtons / LBF


def psi_to_pa(psi):
    return psi * PSI


def pa_to_psi(pa):
    return pa / PSI
