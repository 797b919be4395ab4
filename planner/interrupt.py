"""A stop request from a signal handler to long-running library code.

An exception raised inside IPOPT's callbacks would be swallowed by CasADi (and one raised
inside Rerun's logging calls is turned into a warning by the SDK), so a handler sets ``STOP``
(with the exit code to report) as well as raising; the solver's iteration callback stops at its
next iteration, and code after such library calls runs ``check()``, which raises
``Interrupted`` if a stop was requested.
"""

from __future__ import annotations

import contextlib
import signal
import threading

STOP = threading.Event()
POLLED = threading.Event()  # set while code that polls STOP runs (a solve)
_CODE = [130]


def request_stop(exit_code: int) -> None:
    _CODE[0] = exit_code
    STOP.set()


@contextlib.contextmanager
def polled():
    """Inside the block a signal only sets ``STOP`` and the block's code polls it (a solve:
    its iteration callback stops the solver at the next iteration). An exception raised in a
    handler there would land inside the callback, where CasADi prints its traceback and every
    input of the callback before the solver gives up."""
    POLLED.set()
    try:
        yield
    finally:
        POLLED.clear()


def exit_code() -> int:
    return _CODE[0]


def check() -> None:
    """Raise ``Interrupted`` if a signal asked to stop (its exception may have been swallowed)."""
    if STOP.is_set():
        from planner.errors import Interrupted

        raise Interrupted("interrupted by a signal", _CODE[0])


@contextlib.contextmanager
def deferred():
    """SIGINT and SIGTERM held back while the block runs (where a library builds an object
    that an exception raised half-way would leave broken, e.g. a Rerun ``RecordingStream``
    whose destructor then prints a traceback); a signal that came meanwhile is delivered, and
    its handler runs, as the block ends.

    The handlers are swapped for ones that only note the signal: Python runs every handler in
    the main thread, whichever thread the process's signal reached. (Masking the signals in
    the main thread is not enough: the kernel then hands them to another thread — Rerun's, a
    worker pool's — and Python runs the handler at once.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    previous = {s: signal.signal(s, lambda signum, _frame: pending.append(signum))
                for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            # None: a handler installed outside Python, which cannot be put back
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        for s in dict.fromkeys(pending):
            signal.raise_signal(s)
