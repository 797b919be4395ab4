"""One progress line on a terminal for long jobs (a campaign's draws, a study's solves, one
draw's replay and recording, a screenshot): a bar, the count, the time spent and an estimate
of the time left. Only on a terminal and not under ``CI=true`` (``wanted``): a log or a CI
runner's console gets no carriage returns.

The estimate is the mean time per finished item times the items left, divided among nothing:
the items of a pool finish at the pool's pace, so its mean already counts the workers. It is
shown once at least one item has finished and, because the first items of a study may be the
slow ones (or the fast), it is an estimate (``about``), not a promise.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from typing import TextIO


def wanted(stream: TextIO | None = None) -> bool:
    """Whether a progress line belongs on ``stream`` (stderr by default): a terminal, and not a
    CI runner (``CI`` set to true, as GitHub Actions, GitLab and most runners set it)."""
    stream = stream if stream is not None else sys.stderr
    ci = os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")
    return bool(getattr(stream, "isatty", lambda: False)()) and not ci


_STEPS = {"on": False}


def show_steps(on: bool) -> None:
    """Whether this process shows the lines of ``steps`` (a command running one draw in its
    own process turns them on; a pool's workers never do)."""
    _STEPS["on"] = bool(on)


def steps(label: str) -> ProgressLine:
    """A progress line for one stage of a long job in this process (the replay's steps, the
    recording's): quiet unless ``show_steps`` turned the lines on."""
    return ProgressLine(label, _STEPS["on"])


def duration(seconds: float) -> str:
    """``42 s``, ``3 min 05 s``, ``2 h 07 min``."""
    s = round(seconds)
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


class ProgressLine:
    """``line(done, total, note="")`` redraws the line; the last item ends it. ``already``:
    the items done before this line started (a resumed job's), left out of the pace. Quiet
    (``on`` false) it writes nothing. ``clock`` is for tests."""

    def __init__(self, label: str, on: bool = True, already: int = 0,
                 stream: TextIO | None = None, clock: Callable[[], float] = time.monotonic,
                 width: int = 30):
        self.label, self.on, self.already, self.width = label, on, already, width
        self.stream = stream if stream is not None else sys.stderr
        self.clock = clock
        self.start = clock()

    def text(self, done: int, total: int, note: str = "") -> str:
        elapsed = self.clock() - self.start
        bar = "#" * (self.width * done // total) if total else ""
        out = f"  {self.label} [{bar:<{self.width}s}] {done}/{total}"
        if note:
            out += f"  {note}"
        out += f"  {duration(elapsed)}"
        finished_here = done - self.already
        if finished_here > 0 and done < total:
            left = elapsed / finished_here * (total - done)
            out += f", about {duration(left)} left"
        return out

    def __call__(self, done: int, total: int, note: str = "") -> None:
        if not self.on:
            return
        self.stream.write("\r" + self.text(done, total, note))
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()
