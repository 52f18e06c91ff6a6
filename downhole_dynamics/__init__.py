"""Core shared pieces of downhole-dynamics: units, parameter validation,
the BHA description and the finite-element matrices.

The user-facing layers are the top-level packages ``systems`` (Drake
LeafSystems), ``diagrams`` (builders, scenarios, :func:`diagrams.simulate`) and
``analysis`` (analyses and CLIs). Data flows one way:
analysis -> diagrams -> systems -> downhole_dynamics.
"""

__version__ = "0.1.0"
