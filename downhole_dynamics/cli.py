"""The command line: one ``downhole`` command with a subcommand per analysis.

    downhole campbell --out out/campbell          (= downhole-campbell ..., python -m downhole_dynamics campbell ...)
    downhole --help                               lists the subcommands

Each subcommand is the ``main(argv)`` of a module in ``downhole_dynamics.analysis``,
run through ``analysis._cli.run`` (bad input: one line on stderr, exit code 2).
Modules are imported only when their subcommand runs (pydrake takes seconds to load).
"""

from __future__ import annotations

import importlib
import sys
from typing import Sequence

__all__ = ["COMMANDS", "main", "run_command"]

# subcommand -> (module in downhole_dynamics.analysis, one-line description)
COMMANDS = {
    "campbell": ("campbell", "Campbell diagram and critical speeds of a BHA"),
    "rotor-stator": ("rotor_stator", "rotor-stator whirl (thesis Table 2, Figs. 39-41)"),
    "stick-slip-map": ("stick_slip_map", "stick-slip / bit-bounce map over rpm x WOB"),
    "soft-string": ("soft_string", "soft-string torque and drag planner (Johancsik)"),
    "wireline-study": ("wireline_study", "wireline conveyance studies (thesis Figs. 9-26, Table 1)"),
    "differential-sticking": ("differential_sticking", "differential sticking of a wireline tool (Figs. 11-15)"),
    "unbalance-response": ("unbalance_response", "steady unbalance response, peaks, AF and API 684 margins"),
    "drillstring": ("drillstring", "coupled drillstring, lumped 3-mass or FEM (Tables 3, 5, 6; Figs. 46, 50, 51)"),
}


def run_command(command: str, argv: Sequence[str] | None) -> int:
    from downhole_dynamics.analysis._cli import run

    module = importlib.import_module(f"downhole_dynamics.analysis.{COMMANDS[command][0]}")
    return run(module.main, argv)


def _usage() -> str:
    width = max(map(len, COMMANDS))
    lines = ["usage: downhole COMMAND [options]   (downhole COMMAND --help for its options)", "", "commands:"]
    lines += [f"  {name:<{width}}  {text}" for name, (_, text) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0 if argv else 2
    command, rest = argv[0], argv[1:]
    if command not in COMMANDS:
        print(f"error: unknown command {command!r}; one of: {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    return run_command(command, rest)


def _entry_point(command: str):
    def entry() -> None:
        sys.exit(run_command(command, sys.argv[1:]))

    entry.__name__ = command.replace("-", "_")
    entry.__doc__ = f"Console script downhole-{command}."
    return entry


# the console scripts downhole-<command> of pyproject.toml
campbell = _entry_point("campbell")
rotor_stator = _entry_point("rotor-stator")
stick_slip_map = _entry_point("stick-slip-map")
soft_string = _entry_point("soft-string")
wireline_study = _entry_point("wireline-study")
differential_sticking = _entry_point("differential-sticking")
unbalance_response = _entry_point("unbalance-response")
drillstring = _entry_point("drillstring")


def console() -> None:
    sys.exit(main())
