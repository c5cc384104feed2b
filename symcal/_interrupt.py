"""Ctrl-C inside a native solver is an interrupt, not a failed solve.

CasADi's IPOPT interface checks for Ctrl-C between iterations: it calls
Python's signal handler, catches the ``KeyboardInterrupt`` that handler
raises, logs ``KeyboardInterruptException`` and returns normally, with the
status ``NonIpopt_Exception_Thrown``. The caller then sees an unconverged
solve and carries on. :func:`interrupt_recorded` installs, around such a
call, a SIGINT handler that records the interrupt (and still raises, so the
solver stops at once), and raises ``KeyboardInterrupt`` when the call returns.

Signal handlers belong to the main thread: in any other thread (a Monte-Carlo
worker) the block runs unchanged, as it does when the program has its own
SIGINT handler.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

__all__ = ["interrupt_recorded", "Interruptible"]


@contextmanager
def interrupt_recorded():
    """Raise ``KeyboardInterrupt`` after the block if Ctrl-C came during it, even if
    the code inside swallowed it (see the module)."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield
        return
    hits = []

    def handler(signum, frame):
        hits.append(signum)
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if hits:
        raise KeyboardInterrupt


class Interruptible:
    """A callable (a CasADi ``nlpsol``) whose calls are run in :func:`interrupt_recorded`;
    every other attribute (``stats``, ...) is the wrapped object's."""

    def __init__(self, function):
        self._function = function

    def __call__(self, *args, **kwargs):
        with interrupt_recorded():
            return self._function(*args, **kwargs)

    def __getattr__(self, name):
        return getattr(self._function, name)
