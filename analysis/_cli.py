"""Shared command-line plumbing: bad input is one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import sys
from typing import Callable, Sequence

from downhole_dynamics.units import UnitError
from downhole_dynamics.validation import ParameterError

__all__ = ["ArgumentParser", "run", "parse_range", "parse_int_list", "CliError"]


class CliError(Exception):
    """A user error detected by a CLI itself (message printed as is)."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse that reports errors as one line (no usage dump) and exits 2."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def parse_range(text: str, name: str, *, integer_count: bool = True) -> tuple[float, float, int]:
    """Parse ``START:STOP:N`` (N points, inclusive) as used by the sweep CLIs."""
    parts = text.split(":")
    if len(parts) != 3:
        raise CliError(f"{name} {text!r}: expected START:STOP:N, e.g. 0:200:41")
    try:
        start, stop = float(parts[0]), float(parts[1])
        count = int(parts[2])
    except ValueError:
        raise CliError(f"{name} {text!r}: START and STOP must be numbers and N an integer") from None
    if count < 1:
        raise CliError(f"{name} {text!r}: N = {count} must be >= 1")
    if count > 1 and not stop > start:
        raise CliError(f"{name} {text!r}: STOP must be greater than START")
    return start, stop, count


def parse_int_list(text: str, name: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CliError(f"{name} {text!r}: expected comma-separated integers, e.g. 1,8") from None
    if not values:
        raise CliError(f"{name} {text!r}: give at least one value")
    return values


def run(main: Callable[[Sequence[str] | None], int | None], argv: Sequence[str] | None = None) -> int:
    """Run ``main`` and turn user errors into one line on stderr with exit code 2."""
    try:
        code = main(argv)
    except (ParameterError, UnitError, CliError, FileNotFoundError, IsADirectoryError) as error:
        message = str(error)
        if isinstance(error, (FileNotFoundError, IsADirectoryError)) and error.filename:
            message = f"{error.filename}: {error.strerror}"
        print(f"error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return int(code or 0)
