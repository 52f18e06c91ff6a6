"""The inner loop of the PDC bit's delay memory, in Python floats (issue 18).

:meth:`downhole_dynamics.bit_rock.BottomHoleProfile.record` runs once per
accepted integrator step and writes every profile node the blades crossed in
the step: the bit position where the blade passed the node, from cubic
Hermite angle and position in time (three Newton steps on the angle cubic),
kept if deeper than the rock there. A 5 ms step at 4 rad/s crosses ~13 nodes.
numpy's per-call overhead on these few-element arrays (~100 us a step) made
this the largest cost of a step; this loop on Python floats costs ~1.5 us a
node. The operations are those of the numpy path
(:meth:`BottomHoleProfile._positions_at`) in the same order, so both give the
same numbers (``tests/test_fused_axial_torsional.py`` checks it bit for bit).

numba was measured and not kept: compiled, a one-node record fell from 10.5
to 4.6 us, but importing numba takes 0.5-0.9 s and loading the cached kernel
~1 s in every process, more than the estimated 0.2-0.6 s it saves over a 60 s
stick-slip run (~31,000 steps).
"""

from __future__ import annotations

__all__ = ["cut_nodes"]


def cut_nodes(out, nodes, first, last, spacing, phi0, x0, w0, v0, phi1, x1, w1, v1, duration):
    """For nodes k = first..last: ``out[k % nodes] = max(out[k % nodes], x_pass(k spacing))``,
    x_pass the bit position where the blade passed angle k spacing between the step ends
    (phi0, x0, w0, v0) and (phi1, x1, w1, v1), ``duration`` apart (linear in angle when the
    Hermite angle is not monotone or the step has no duration)."""
    sweep = phi1 - phi0
    dx = x1 - x0
    hermite = duration > 0.0
    b1 = b2 = b3 = c2 = c3 = g0 = 0.0
    if hermite:
        m0, m1 = w0 * duration / sweep, w1 * duration / sweep
        if m0 < 0.0 or m1 < 0.0 or m0 * m0 + m1 * m1 > 9.0:
            hermite = False
        else:
            b1, b2, b3 = m0, 3.0 - 2.0 * m0 - m1, m0 + m1 - 2.0
            g0, g1 = v0 * duration, v1 * duration
            c2, c3 = 3.0 * dx - 2.0 * g0 - g1, g0 + g1 - 2.0 * dx
    for node in range(first, last + 1):
        target = (node * spacing - phi0) / sweep
        if hermite:
            s = target
            for _ in range(3):
                value = ((b3 * s + b2) * s + b1) * s - target
                slope = (3.0 * b3 * s + 2.0 * b2) * s + b1
                s = s - value / (slope if slope > 0.0 else 1.0)
                s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s      # np.clip(s, 0, 1)
            passed = x0 + ((c3 * s + c2) * s + g0) * s
        else:
            passed = x0 + target * dx
        index = node % nodes
        if passed > out[index]:
            out[index] = passed

