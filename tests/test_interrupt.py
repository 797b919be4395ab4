"""Signals held back over a block that must not be torn."""

import os
import signal
import threading
import time

from planner import interrupt


def _signalled_during_a_deferred_block() -> list[str]:
    seen = []
    old = signal.signal(signal.SIGTERM, lambda *_: seen.append("handled"))
    try:
        with interrupt.deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)  # the block's work, while the signal is delivered
            seen.append("block done")
        seen.append("after")
    finally:
        signal.signal(signal.SIGTERM, old)
    return seen


def test_a_signal_during_a_deferred_block_is_handled_when_it_ends():
    assert _signalled_during_a_deferred_block() == ["block done", "handled", "after"]


def test_a_signal_to_a_process_with_other_threads_is_still_deferred():
    # a signal blocked in the main thread is delivered to another thread that does not block
    # it (Rerun's, a worker pool's), and Python runs the handler at once: blocking it in the
    # main thread alone deferred nothing
    done = threading.Event()
    other = threading.Thread(target=done.wait, daemon=True)
    other.start()
    try:
        assert _signalled_during_a_deferred_block() == ["block done", "handled", "after"]
    finally:
        done.set()
        other.join()


def test_a_deferred_block_leaves_the_handlers_as_it_found_them():
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with interrupt.deferred():
        pass
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
