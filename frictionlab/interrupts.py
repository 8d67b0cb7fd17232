"""SIGTERM and Ctrl-C as exceptions a command's clean-up sees, never lost inside CasADi.

A signal handler runs between two bytecodes of the main thread, wherever it is.  When
that is Python code a C extension called back, the extension may clear the exception
the handler raised and carry on: CasADi's wrapper does so in the ``shape`` / ``size1``
checks SWIG makes while it picks an overload of ``_casadi.minus`` and the like.  The
interrupt was then lost and the command ran to its end (SIGTERM to ``frictionlab
codegen`` lost it in 2 of 7 tries, and 21 of 30 in a loop of SX arithmetic).

So each interrupt is checked :data:`RETRY_S` later, through a one-shot ``SIGALRM``
armed for that purpose: if no ``KeyboardInterrupt`` (:class:`Terminated` is one) is
being handled then, in an ``except`` or ``finally`` block or a context manager's exit
on its way out, it was lost, and it is raised again.  While it is being handled the
clean-up is left alone and the check comes again later; the timer is cancelled and the
previous handlers are restored when the ``with`` block ends.
"""

from __future__ import annotations

import signal
import sys
import types

RETRY_S = 0.05
"""Delay [s] between an interrupt and the check that it was not lost (and between two
checks while it is handled)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, ``timeout``, a CI cancel), raised like Ctrl-C so that every
    clean-up path (temporary files, the run status) runs; exit code 143."""


class InterruptHandlers:
    """SIGTERM raises :class:`Terminated`, SIGINT ``KeyboardInterrupt`` (when its handler
    is Python's default), for the duration of a ``with`` block in the main thread, and
    neither is lost in a C extension's callback (see the module notes).

    Outside the main thread, where handlers cannot be set, the block runs with the
    handlers as they are.
    """

    def __init__(self) -> None:
        self._previous: dict[int, object] = {}
        self._pending: type[KeyboardInterrupt] | None = None

    def __enter__(self) -> InterruptHandlers:
        try:
            self._previous[signal.SIGTERM] = signal.signal(signal.SIGTERM, self._on_signal)
        except ValueError:  # not the main thread
            return self
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._previous[signal.SIGINT] = signal.signal(signal.SIGINT, self._on_signal)
        return self

    def __exit__(self, *exc) -> None:
        if getattr(signal, "SIGALRM", None) in self._previous:  # a check may be armed
            signal.setitimer(signal.ITIMER_REAL, 0.0)
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()
        self._pending = None

    def _on_signal(self, signum: int, frame: types.FrameType | None) -> None:
        self._pending = Terminated if signum == signal.SIGTERM else KeyboardInterrupt
        self._arm_check()
        raise self._pending

    def _on_check(self, signum: int, frame: types.FrameType | None) -> None:
        if self._pending is None:
            return
        self._arm_check()
        if not isinstance(sys.exc_info()[1], KeyboardInterrupt):
            raise self._pending  # the last one was cleared where it was raised

    def _arm_check(self) -> None:
        if not hasattr(signal, "setitimer"):  # no SIGALRM (Windows): raise once only
            return
        if signal.SIGALRM not in self._previous:
            self._previous[signal.SIGALRM] = signal.signal(signal.SIGALRM, self._on_check)
        signal.setitimer(signal.ITIMER_REAL, RETRY_S)
