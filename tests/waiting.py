"""Waiting in tests without a wall-clock limit: a busy machine may take any time, so a test
waits for what it needs and fails only when that can no longer come (the process it waits on
has exited)."""

from __future__ import annotations

import subprocess
import time


def wait_for(condition, process: subprocess.Popen | None = None, poll: float = 0.05) -> None:
    """Poll ``condition()`` until it holds. With ``process``, fail as soon as that process has
    exited with the condition still unmet (it will not be met then)."""
    while not condition():
        if process is not None and process.poll() is not None:
            if condition():
                return
            raise AssertionError(f"the process exited ({process.returncode}) before the "
                                 "condition held")
        time.sleep(poll)


def within(seconds: float, condition, poll: float = 0.05) -> bool:
    """Whether ``condition()`` comes to hold within ``seconds``: for a test whose behaviour is
    how soon something happens (a process stopping after a signal), never as a guard against a
    hang. Give ``seconds`` a margin a busy machine keeps."""
    until = time.monotonic() + seconds
    while not condition():
        if time.monotonic() > until:
            return bool(condition())
        time.sleep(poll)
    return True
