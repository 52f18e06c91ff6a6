"""Parameter validation with messages a user can act on.

Every parameter dataclass validates itself in ``__post_init__`` with these
helpers, so bad input is refused before any simulation starts, with a message
that names the parameter, its value, its unit and the valid range::

    ParameterError: wellbore.diameter = 0.2 m: must be > bit OD 0.2159 m

CLIs turn :class:`ParameterError` into one line on stderr and exit code 2
(see :func:`analysis._cli.run`).
"""

from __future__ import annotations

import math
from typing import Iterable

__all__ = [
    "ParameterError", "check_finite", "check_positive", "check_nonnegative",
    "check_range", "check_integer", "check_choice", "check_less", "fmt",
]


class ParameterError(ValueError):
    """A parameter outside its valid range. The message is the whole story."""


def fmt(value) -> str:
    """Compact, exact-enough formatting of a number for error messages."""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return str(value)
    try:
        return f"{float(value):.6g}"
    except (TypeError, ValueError):
        return repr(value)


def _label(name: str, value, unit: str) -> str:
    unit_text = f" {unit}" if unit else ""
    return f"{name} = {fmt(value)}{unit_text}"


def check_finite(name: str, value, unit: str = "") -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r}: expected a number{' in ' + unit if unit else ''}") from None
    if not math.isfinite(number):
        raise ParameterError(f"{_label(name, value, unit)}: must be a finite number")
    return number


def check_positive(name: str, value, unit: str = "") -> float:
    number = check_finite(name, value, unit)
    if not number > 0:
        raise ParameterError(f"{_label(name, value, unit)}: must be > 0")
    return number


def check_nonnegative(name: str, value, unit: str = "") -> float:
    number = check_finite(name, value, unit)
    if number < 0:
        raise ParameterError(f"{_label(name, value, unit)}: must be >= 0")
    return number


def check_range(name: str, value, low, high, unit: str = "", *,
                low_inclusive: bool = True, high_inclusive: bool = True) -> float:
    number = check_finite(name, value, unit)
    ok_low = number >= low if low_inclusive else number > low
    ok_high = number <= high if high_inclusive else number < high
    if not (ok_low and ok_high):
        left = "[" if low_inclusive else "("
        right = "]" if high_inclusive else ")"
        unit_text = f" {unit}" if unit else ""
        raise ParameterError(f"{_label(name, value, unit)}: valid range is "
                             f"{left}{fmt(low)}, {fmt(high)}{right}{unit_text}")
    return number


def check_less(name: str, value, limit, limit_name: str, unit: str = "", *, strict: bool = True) -> float:
    """``value`` must be below another parameter ``limit_name`` (e.g. ID < OD)."""
    number = check_finite(name, value, unit)
    ok = number < limit if strict else number <= limit
    if not ok:
        unit_text = f" {unit}" if unit else ""
        rel = "<" if strict else "<="
        raise ParameterError(f"{_label(name, value, unit)}: must be {rel} {limit_name} = {fmt(limit)}{unit_text}")
    return number


def check_integer(name: str, value, low: int | None = None, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, (int,)) and not (
            isinstance(value, float) and value.is_integer()):
        raise ParameterError(f"{name} = {value!r}: must be an integer")
    number = int(value)
    if low is not None and number < low:
        raise ParameterError(f"{name} = {number}: must be >= {low}")
    if high is not None and number > high:
        raise ParameterError(f"{name} = {number}: must be <= {high}")
    return number


def check_choice(name: str, value, choices: Iterable):
    choices = tuple(choices)
    if value not in choices:
        raise ParameterError(f"{name} = {value!r}: must be one of {', '.join(map(repr, choices))}")
    return value


def check_speed_grid(name: str, values, unit: str = "rpm"):
    """A 1-D array of at least one non-negative, strictly increasing speed (a sweep's speed axis)."""
    import numpy as np

    values = np.asarray(values, float)
    if values.ndim != 1 or values.size < 1:
        raise ParameterError(f"{name}: give at least one speed")
    for value in values:
        check_nonnegative(name, value, unit)
    if np.any(np.diff(values) <= 0):
        raise ParameterError(f"{name}: speeds must be strictly increasing")
    return values
