"""Run-time guards shared by all our LeafSystems.

Drake's error-controlled integrators retry a step forever when the
derivatives are NaN (measured: a million RHS calls at t = 0 with no
progress), so every system checks its own derivatives and raises
:class:`NonFiniteError` naming itself, the time and the entries. The check
costs about a microsecond per evaluation. :func:`diagrams.simulate` turns the
error into a stopped run with that message.
"""

from __future__ import annotations

import numpy as np

__all__ = ["NonFiniteError", "require_finite"]


class NonFiniteError(FloatingPointError):
    """A system computed NaN or infinity."""


def require_finite(system, context, values, what: str = "time derivatives", names=None) -> None:
    """Raise :class:`NonFiniteError` if a float array ``values`` has NaN/inf.

    AutoDiff or symbolic arrays (dtype object) are not checked.
    """
    values = np.asarray(values)
    if values.dtype == object or np.isfinite(values).all():
        return
    bad = np.flatnonzero(~np.isfinite(values.ravel()))
    labels = [names[i] for i in bad[:6]] if names is not None else bad[:6].tolist()
    more = "..." if bad.size > 6 else ""
    raise NonFiniteError(f"{system.get_name()!r}: non-finite {what} at t = {context.get_time():.9g} s "
                         f"(entries {labels}{more})")
