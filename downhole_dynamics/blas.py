"""BLAS threading for small dense problems.

Our matrices are small (tens to a few thousand rows). Multi-threaded OpenBLAS
gains nothing on them and, on a loaded machine, loses badly: a 396-DOF
generalized eigenproblem took 3.4 s with the default threads and 0.10 s with
one thread while other processes shared the two cores (measured here). So the
analyses and simulate() run single-threaded BLAS; parallelism, where it pays,
comes from processes (sweeps), not BLAS threads.
"""

from __future__ import annotations

import contextlib
import functools

from threadpoolctl import threadpool_limits

__all__ = ["single_threaded_blas", "with_single_threaded_blas"]


@contextlib.contextmanager
def single_threaded_blas():
    with threadpool_limits(limits=1, user_api="blas"):
        yield


def with_single_threaded_blas(function):
    """Decorator form of :func:`single_threaded_blas`."""
    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        with single_threaded_blas():
            return function(*args, **kwargs)
    return wrapper
