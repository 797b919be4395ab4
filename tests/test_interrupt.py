"""Signals held back over a block that must not be torn."""

import os
import signal

from planner import interrupt


def test_a_signal_during_a_deferred_block_is_handled_when_it_ends():
    seen = []
    old = signal.signal(signal.SIGTERM, lambda *_: seen.append("handled"))
    try:
        with interrupt.deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            seen.append("block done")
        seen.append("after")
    finally:
        signal.signal(signal.SIGTERM, old)
    assert seen == ["block done", "handled", "after"]
