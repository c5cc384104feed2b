"""Ctrl-C inside a native solver is an interrupt, not a failed solve.

CasADi's IPOPT interface checks for Ctrl-C between iterations: it calls
Python's signal handler, catches the ``KeyboardInterrupt`` that handler
raises, logs ``KeyboardInterruptException`` and returns normally, with the
status ``NonIpopt_Exception_Thrown``. The caller then sees an unconverged
solve and carries on. :func:`interrupt_recorded` installs, around such a
call, a SIGINT handler that records the interrupt (and still raises, so the
solver stops at once), and raises ``KeyboardInterrupt`` when the call returns.

SCS (a cvxpy solver) goes further: it replaces the process's SIGINT handler with its own
while it runs, so Python never sees the Ctrl-C; SCS stops with the status
``interrupted`` and cvxpy reports a solver error. :func:`solve_conic` runs a cvxpy problem
(SCS only) through cvxpy's own staged API (``get_problem_data``, ``solve_via_data``,
``unpack_results``), reads the native status before cvxpy maps it to an error, and raises
``KeyboardInterrupt`` when the solver was interrupted.

Other code swallows a Ctrl-C too (an import that catches every exception, a native
library that turns it into a ``SystemError``). :func:`watch_interrupts` therefore records,
for a whole command, every SIGINT that arrives (and still raises, at once): the command
calls :meth:`InterruptWatch.check` before it writes its outputs, and takes an exception
that arrives after a recorded Ctrl-C as the interrupt it is.

Signal handlers belong to the main thread: in any other thread (a Monte-Carlo
worker) the block runs unchanged, as it does when the program has its own
SIGINT handler.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

__all__ = ["interrupt_recorded", "Interruptible", "solve_conic", "watch_interrupts",
           "InterruptWatch"]


class InterruptWatch:
    """The SIGINTs of a command (:func:`watch_interrupts`): ``hits``, and :meth:`check`."""

    def __init__(self):
        self.hits = []
        #: Set once the command's work is done and its outputs are being committed: a
        #: Ctrl-C from then on is recorded and does not stop it (its files are written, and
        #: its exit status is its own).
        self.done = False

    def __call__(self, signum, frame):  # the SIGINT handler
        self.hits.append(signum)
        if not self.done:
            raise KeyboardInterrupt

    def check(self) -> None:
        """Raise ``KeyboardInterrupt`` if a Ctrl-C came, even one that was swallowed."""
        if self.hits:
            raise KeyboardInterrupt


@contextmanager
def watch_interrupts(process: bool = False):
    """Record every Ctrl-C during the block (see the module); yields the
    :class:`InterruptWatch`. Outside the main thread, or when the program has its own
    SIGINT handler, it records nothing. With `process` (the block is the whole program: the
    ``symcal`` command), a block whose work was done (``watch.done``) leaves SIGINT ignored,
    so that a Ctrl-C while the interpreter exits cannot turn a finished run's status into
    130."""
    watch = InterruptWatch()
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield watch
        return
    previous = signal.signal(signal.SIGINT, watch)
    try:
        yield watch
    finally:
        signal.signal(signal.SIGINT,
                      signal.SIG_IGN if process and watch.done else previous)


@contextmanager
def interrupt_recorded():
    """Raise ``KeyboardInterrupt`` after the block if Ctrl-C came during it, even if
    the code inside swallowed it (see the module)."""
    outer = signal.getsignal(signal.SIGINT) if \
        threading.current_thread() is threading.main_thread() else None
    if not (outer is signal.default_int_handler or isinstance(outer, InterruptWatch)):
        yield
        return
    hits = []

    def handler(signum, frame):
        hits.append(signum)
        if isinstance(outer, InterruptWatch):
            outer.hits.append(signum)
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


def solve_conic(problem, solver: str, **solver_opts):
    """``problem.solve(solver=solver, **solver_opts)`` for a cvxpy `problem`, where Ctrl-C
    inside the native solver is ``KeyboardInterrupt`` (see the module), not a solver error.

    Returns the problem's optimal value; a failed solve raises cvxpy's ``SolverError``.
    """
    with interrupt_recorded():
        if solver.upper() != "SCS":  # the others leave SIGINT to Python
            return problem.solve(solver=solver, **solver_opts)
        data, chain, inverse = problem.get_problem_data(solver)
        raw = chain.solve_via_data(problem, data, False, False, solver_opts)
        if _was_interrupted(raw):
            raise KeyboardInterrupt
        problem.unpack_results(raw, chain, inverse)
    return problem.value


def _was_interrupted(raw) -> bool:
    """Whether a solver's raw result says it stopped on SIGINT (SCS: ``status_val`` -5,
    ``status`` "interrupted")."""
    info = raw.get("info") if isinstance(raw, dict) else None
    if not isinstance(info, dict):
        return False
    return info.get("status_val", info.get("statusVal")) == -5 or \
        "interrupt" in str(info.get("status", "")).lower()
