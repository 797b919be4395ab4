"""A stop request from a signal handler to long-running library code.

An exception raised inside IPOPT's callbacks would be swallowed by CasADi, so a handler sets
``STOP`` (with the exit code to report) and the solver's iteration callback stops at its next
iteration; the library then raises ``Interrupted``.
"""

from __future__ import annotations

import threading

STOP = threading.Event()
_CODE = [130]


def request_stop(exit_code: int) -> None:
    _CODE[0] = exit_code
    STOP.set()


def exit_code() -> int:
    return _CODE[0]
