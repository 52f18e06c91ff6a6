"""python -m downhole_dynamics COMMAND ... (see downhole_dynamics.cli)."""

from downhole_dynamics.cli import console

console()
