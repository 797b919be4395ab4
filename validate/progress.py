"""One progress line on a terminal for long jobs (a campaign's draws, a study's solves): a bar,
the count, the time spent and an estimate of the time left.

The estimate is the mean time per finished item times the items left, divided among nothing:
the items of a pool finish at the pool's pace, so its mean already counts the workers. It is
shown once at least one item has finished and, because the first items of a study may be the
slow ones (or the fast), it is an estimate (``about``), not a promise.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO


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
