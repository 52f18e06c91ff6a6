"""Diagram builders, scenario files and the :func:`simulate` entry point."""

from downhole_dynamics.diagrams.simulate import ModeEvent, SimulationError, SimulationResults, simulate

__all__ = ["simulate", "SimulationResults", "SimulationError", "ModeEvent"]
