"""One reader for every scenario file: units, defaults, types, unknown keys, one error.

Every loader (BHA, rotor-stator, 2-DOF drilling, wireline) reads its TOML
through :func:`read_toml` and walks it with :class:`Table`, so the same bad
input gets the same one-line :class:`~downhole_dynamics.validation.ParameterError`
everywhere, naming the key, the value and what is valid::

    table = Table(read_toml(path), path.name)
    rotor = table.table("rotor")
    mass = rotor.quantity("mass", "mass")                # mass_kg = 12 or mass = "12 kg"
    count = rotor.integer("count", default=0, low=0)     # 2.7 and true are refused
    coated = rotor.boolean("coated", default=False)      # "false" is refused, not read as true
    rotor.done()                                         # unknown keys -> error listing the accepted ones

Files: a UTF-8 byte-order mark is accepted; binary or non-UTF-8 files and
TOML syntax errors are refused with the file name and the position.
"""

from __future__ import annotations

import math
import tomllib
import warnings
from pathlib import Path
from typing import Any, Iterable

from downhole_dynamics import units
from downhole_dynamics.validation import ParameterError, fmt

__all__ = ["read_toml", "read_text", "read_fields", "rename_deprecated", "Table", "REQUIRED"]


class _Required:
    def __repr__(self):
        return "REQUIRED"


REQUIRED: Any = _Required()       # the default of a key that must be given


def read_text(path) -> str:
    """The text of a UTF-8 file (a byte-order mark is dropped); binary files are refused."""
    path = Path(path)
    data = path.read_bytes()
    if b"\x00" in data:
        raise ParameterError(f"{path}: not a text file (byte {data.index(b'\x00')} is NUL); "
                             f"expected UTF-8 text")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise ParameterError(f"{path}: not UTF-8 text (byte {error.start} = 0x{data[error.start]:02x}); "
                             f"save the file as UTF-8") from None


def read_toml(path) -> dict:
    """Parse a TOML file; syntax errors name the file, line and column."""
    path = Path(path)
    text = read_text(path)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ParameterError(f"{path}: not valid TOML: {error}") from None


def _describe(value) -> str:
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return repr(value)


class Table:
    """A TOML table being read: every read removes its key, :meth:`done` refuses the rest.

    ``where`` names the table in messages (``rotor``, ``sections[2]``).
    ``consume=True`` reads ``data`` in place (its keys are removed as they are
    read), for callers that check the leftovers themselves.
    """

    def __init__(self, data, where: str, *, consume: bool = False):
        if not isinstance(data, dict):
            raise ParameterError(f"{where} = {_describe(data)}: expected a table ([{where}] with keys)")
        self.data = data if consume else dict(data)
        self.where = where
        self.read: list[str] = []        # names read, for the list of accepted keys

    def _label(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def __contains__(self, name: str) -> bool:
        return name in self.data

    def has_quantity(self, name: str, dimension: str) -> bool:
        """Whether ``name`` is given in any spelling (``name``, ``name_<unit>``)."""
        return any(k == name or (k.startswith(name + "_") and k[len(name) + 1:] in units.DIMENSIONS[dimension])
                   for k in self.data)

    # ------------------------------------------------------------------ values
    def quantity(self, name: str, dimension: str, default=REQUIRED):
        """A quantity in SI (``name_<unit> = number`` or ``name = "number unit"``)."""
        self.read.append(f"{name}[_<unit>]")
        try:
            value = units.to_si(self.data, name, dimension, required=default is REQUIRED,
                                default=None if default is REQUIRED else default, where=self.where)
        except units.UnitError as error:
            raise ParameterError(str(error)) from None
        if value is not None and not math.isfinite(value):
            raise ParameterError(f"{self._label(name)} = {fmt(value)}: must be a finite number")
        return value

    def number(self, name: str, default=REQUIRED, unit: str = "") -> float:
        """A plain (dimensionless or unit-in-name) number; strings and booleans are refused."""
        self.read.append(name)
        raw = self._pop(name, default)
        if raw is default and default is not REQUIRED:
            return default
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            unit_text = f" in {unit}" if unit else ""
            raise ParameterError(f"{self._label(name)} = {_describe(raw)}: expected a number{unit_text}")
        if not math.isfinite(raw):
            raise ParameterError(f"{self._label(name)} = {fmt(raw)}: must be a finite number")
        return float(raw)

    def integer(self, name: str, default=REQUIRED, *, low: int | None = None, high: int | None = None) -> int:
        """An integer; 2.7, "2" and booleans are refused (2.0 is read as 2)."""
        self.read.append(name)
        raw = self._pop(name, default)
        if raw is default and default is not REQUIRED:
            return default
        if isinstance(raw, bool) or not (isinstance(raw, int) or (isinstance(raw, float) and raw.is_integer())):
            raise ParameterError(f"{self._label(name)} = {_describe(raw)}: must be an integer")
        value = int(raw)
        if (low is not None and value < low) or (high is not None and value > high):
            span = f"[{'-inf' if low is None else low}, {'inf' if high is None else high}]"
            raise ParameterError(f"{self._label(name)} = {value}: valid range is {span}")
        return value

    def boolean(self, name: str, default=REQUIRED) -> bool:
        """true or false; strings ("false", "no") and numbers are refused."""
        self.read.append(name)
        raw = self._pop(name, default)
        if raw is default and default is not REQUIRED:
            return default
        if not isinstance(raw, bool):
            raise ParameterError(f"{self._label(name)} = {_describe(raw)}: must be true or false (TOML booleans, "
                                 f"no quotes)")
        return raw

    def string(self, name: str, default=REQUIRED, choices: Iterable[str] | None = None):
        self.read.append(name)
        raw = self._pop(name, default)
        if raw is default and default is not REQUIRED:
            return default
        if not isinstance(raw, str):
            raise ParameterError(f"{self._label(name)} = {_describe(raw)}: expected a string")
        if choices is not None:
            choices = tuple(choices)
            if raw not in choices:
                raise ParameterError(f"{self._label(name)} = {raw!r}: must be one of {', '.join(map(repr, choices))}")
        return raw

    def numbers(self, name: str, default=REQUIRED) -> tuple:
        """An array of plain numbers."""
        self.read.append(name)
        raw = self._pop(name, default)
        if raw is default and default is not REQUIRED:
            return default
        if not isinstance(raw, list) or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in raw):
            raise ParameterError(f"{self._label(name)} = {_describe(raw)}: expected an array of numbers")
        if not all(math.isfinite(v) for v in raw):
            raise ParameterError(f"{self._label(name)} = {raw!r}: every value must be finite")
        return tuple(float(v) for v in raw)

    def raw(self, name: str, default=None):
        """A value taken as written (the caller checks it)."""
        self.read.append(name)
        return self.data.pop(name, default)

    # ------------------------------------------------------------------ sub-tables
    def table(self, name: str, default=REQUIRED) -> "Table | Any":
        """A sub-table ``[where.name]``; ``default`` (e.g. ``{}`` or None) if absent."""
        self.read.append(f"[{name}]")
        if name not in self.data:
            if default is REQUIRED:
                raise ParameterError(f"{self._label(name)}: missing table [{self._label(name)}]")
            return Table(default, self._label(name)) if isinstance(default, dict) else default
        return Table(self.data.pop(name), self._label(name))

    def tables(self, name: str) -> list["Table"]:
        """An array of tables ``[[name]]`` (absent: empty)."""
        self.read.append(f"[[{name}]]")
        raw = self.data.pop(name, [])
        if not isinstance(raw, list) or not all(isinstance(item, dict) for item in raw):
            shown = repr(raw) if isinstance(raw, list) else _describe(raw)
            raise ParameterError(f"{self._label(name)} = {shown}: expected an array of tables "
                                 f"([[{self._label(name)}]])")
        return [Table(item, f"{self._label(name)}[{i}]") for i, item in enumerate(raw)]

    # ------------------------------------------------------------------ end
    def done(self, accepted: str | Iterable[str] | None = None) -> None:
        """Refuse keys nobody read, naming the accepted ones."""
        if self.data:
            keys = ", ".join(sorted(self.data))
            if accepted is None:
                accepted = self.read
            accepted = accepted if isinstance(accepted, str) else ", ".join(accepted)
            where = self.where or "top level"
            tail = f"; accepted: {accepted}" if accepted else ""
            raise ParameterError(f"{where}: unknown key(s) {keys}{tail}")

    def _pop(self, name, default):
        if name not in self.data:
            if default is REQUIRED:
                raise ParameterError(f"{self._label(name)}: missing")
            return default
        return self.data.pop(name)


def read_fields(table: Table, required: dict, optional: dict | None = None, plain: dict | None = None) -> dict:
    """A whole scenario section as a dict of keyword arguments (SI): ``required``/``optional``
    map field name to dimension (units.DIMENSIONS); ``plain`` fields map to their type
    ("integer", "string"). Reads the section to the end: unknown keys are an error.

        top_drive = TopDriveParams(**read_fields(table.table("top_drive"), {"speed": "angular_speed"}))
    """
    values = {name: table.quantity(name, dimension) for name, dimension in required.items()}
    for name, dimension in (optional or {}).items():
        value = table.quantity(name, dimension, default=None)
        if value is not None:
            values[name] = value
    for name, kind in (plain or {}).items():
        if name in table:
            values[name] = table.integer(name) if kind == "integer" else table.string(name)
    table.done()
    return values


def rename_deprecated(data: dict, old: str, new: str, where: str = "") -> dict:
    """Accept a scenario key's old spelling: ``data[old]`` moves to ``data[new]`` with a
    DeprecationWarning (both given: an error). Returns ``data`` (changed in place)."""
    if old not in data:
        return data
    prefix = f"{where}: " if where else ""
    if new in data:
        raise ParameterError(f"{prefix}give [{new}] only ([{old}] is its old name)")
    warnings.warn(f"{prefix}[{old}] is now called [{new}]; rename it in the file", DeprecationWarning, stacklevel=3)
    data[new] = data.pop(old)
    return data
