"""One BLAS thread inside symcal's hot paths.

The matrices of an identification are small (tens of columns): a BLAS that
spawns a thread per core gains nothing on them, and on a machine where
another job holds a core it oversubscribes the cores and slows a fit by an
order of magnitude. :func:`one_blas_thread` limits every loaded BLAS to one
thread for the duration of a ``with`` block (threadpoolctl), and restores it
after. Without threadpoolctl it does nothing.
"""

from __future__ import annotations

from contextlib import contextmanager

__all__ = ["one_blas_thread"]

_CONTROLLER = []


@contextmanager
def one_blas_thread():
    """Limit the BLAS thread pools to one thread inside the block (reentrant)."""
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        yield
        return
    if not _CONTROLLER:
        _CONTROLLER.append(ThreadpoolController())
    ctrl = _CONTROLLER[0]
    if all(p.num_threads == 1 for p in ctrl.select(user_api="blas").lib_controllers):
        yield
        return
    with ctrl.limit(limits=1, user_api="blas"):
        yield
