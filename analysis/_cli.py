"""Shared command-line plumbing: bad input is one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path
from typing import Callable, Sequence

from downhole_dynamics.units import UnitError
from downhole_dynamics.validation import ParameterError

__all__ = ["ArgumentParser", "run", "parse_range", "parse_int_list", "CliError", "prepare_output_dir",
           "add_output_arguments", "check_limit"]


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


def check_limit(name: str, value: float, low: float, high: float, unit: str = "", why: str = "") -> float:
    """A CLI number inside its plausible range ``(low, high]``: a one-line error naming both ends."""
    import math
    unit_text = f" {unit}" if unit else ""
    if not (math.isfinite(value) and low < value <= high):
        reason = f" ({why})" if why else ""
        raise CliError(f"{name} {value:g}{unit_text}: valid range is ({low:g}, {high:g}]{unit_text}{reason}")
    return value


def add_output_arguments(parser: argparse.ArgumentParser, *, resume: bool = True, default: str | None = None) -> None:
    """``--out DIR`` (required unless ``default``), ``--overwrite`` and, for sweeps, ``--resume``."""
    where = f"default {default}; " if default else ""
    parser.add_argument("--out", required=default is None, default=default,
                        help=f"output folder ({where}must be new or empty; see --overwrite)")
    parser.add_argument("--overwrite", action="store_true", help="replace the contents of an existing --out folder")
    if resume:
        parser.add_argument("--resume", action="store_true",
                            help="continue the run in --out: keep what is finished, run the rest")


def prepare_output_dir(text, *, resume: bool = False, overwrite: bool = False) -> Path:
    """Check and create the output folder before any computation starts.

    Refused with one line: an empty name, a path that is a file or lies below
    a file, a folder we cannot write into, and an existing non-empty folder
    unless ``resume`` (keep it) or ``overwrite`` (empty it first).
    """
    if text is None or not str(text).strip():
        raise CliError("--out '': give an output folder")
    if resume and overwrite:
        raise CliError("--resume and --overwrite: give one (resume keeps the finished cells, overwrite deletes them)")
    path = Path(text).expanduser()
    if path.exists() and not path.is_dir():
        raise CliError(f"--out {text}: is a file, not a folder")
    for parent in path.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise CliError(f"--out {text}: {parent} is a file, not a folder")
            break
    if path.is_dir() and any(path.iterdir()):
        if overwrite:
            here = Path.cwd().resolve()
            target = path.resolve()
            if target == Path.home().resolve() or target == here or target in here.parents:
                raise CliError(f"--out {text} --overwrite: refusing to empty the home or current folder "
                               f"or one above it")
            for child in target.iterdir():
                if child.is_dir() and not child.is_symlink():
                    shutil.rmtree(child)
                else:
                    child.unlink()
        elif not resume:
            raise CliError(f"--out {text}: folder exists and is not empty; --resume to continue it, "
                           f"--overwrite to replace it")
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".write_test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as error:
        raise CliError(f"--out {text}: cannot write there ({error.strerror or error})") from None
    return path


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


def add_fe_model_arguments(parser: argparse.ArgumentParser, *, supports_default: str, supports_help: str,
                           mesh_help: str) -> None:
    """--supports, --mass, --no-preload, --max-element-length: how a BHA file becomes an FE model
    (one set of options for every analysis that assembles one)."""
    from downhole_dynamics.fem import SUPPORT_OPTIONS

    parser.add_argument("--supports", default=supports_default, choices=SUPPORT_OPTIONS, help=supports_help)
    parser.add_argument("--mass", default="consistent", choices=("consistent", "lumped"))
    parser.add_argument("--no-preload", action="store_true", help="ignore the static axial load (K_G)")
    parser.add_argument("--max-element-length", type=float, default=None, help=mesh_help)


def fe_model_options(args) -> dict:
    """The keyword arguments of :func:`add_fe_model_arguments`'s options, checked."""
    if args.max_element_length is not None:
        from downhole_dynamics.validation import check_positive

        check_positive("--max-element-length", args.max_element_length, "m")
    return {"supports": args.supports, "mass": args.mass, "axial_preload": not args.no_preload,
            "max_element_length": args.max_element_length}
