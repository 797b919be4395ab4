"""The libraries' own messages kept off the terminal: CasADi's warnings (a solve that meets NaN
prints one per evaluation, dozens of lines), MuJoCo's (a deprecated attribute of a user's
model) and Python's warnings. While a command runs they are collected (and logged at debug
level); at its end they go to the run directory's ``messages.log`` and stderr gets one line
that counts them.

CasADi writes through Python's ``sys.stderr`` in pieces (``"CasADi - "``, the date, the text,
…), so the filter decides per line: a line that begins as CasADi's goes to the collection,
anything else (our own progress lines, warnings and errors) passes at once.
"""

from __future__ import annotations

import logging
import re
import sys
import warnings
from pathlib import Path

log = logging.getLogger(__name__)

CASADI = "CasADi - "
MESSAGES: list[tuple[str, str]] = []  # (library, text) in the order they came


_CASADI_LINE = re.compile(r'^\S+ \S+ [A-Z]+\("(?P<text>.*)"\) \[(?P<where>[^\]]*)\]$')


def note(library: str, text: str) -> None:
    text = " ".join(str(text).split())
    m = _CASADI_LINE.match(text) if library == "CasADi" else None
    if m:  # its date and source file left out
        text = m["text"]
    if text:
        MESSAGES.append((library, text))
        log.debug("%s: %s", library, text)


def _may_be_casadi(text: str) -> bool:
    """Whether ``text`` is, or may grow into, a line of CasADi's."""
    return text.startswith(CASADI) or CASADI.startswith(text)


class _Filter:
    """A text stream in front of ``stream`` that takes CasADi's lines out."""

    def __init__(self, stream):
        self.stream, self.line = stream, ""

    def write(self, text: str) -> int:
        if not self.line and not _may_be_casadi(text):
            return self.stream.write(text)
        self.line += text
        while self.line.startswith(CASADI) and "\n" in self.line:
            head, _, self.line = self.line.partition("\n")
            note("CasADi", head[len(CASADI):])
        if self.line and not _may_be_casadi(self.line):  # began as CasADi's would, was not
            rest, self.line = self.line, ""
            self.write(rest)
        return len(text)

    def flush(self) -> None:
        self.stream.flush()

    def __getattr__(self, name):
        return getattr(self.stream, name)


def install() -> None:
    """Collect the libraries' messages from now on, in this process."""
    import mujoco

    if not isinstance(sys.stderr, _Filter):
        sys.stderr = _Filter(sys.stderr)
    mujoco.set_mju_user_warning(lambda msg: note("MuJoCo", msg))
    warnings.showwarning = (lambda message, category, filename, lineno, file=None, line=None:
                            note("warnings", f"{category.__name__}: {message} "
                                             f"({Path(filename).name}:{lineno})"))


def report(run: Path | None) -> str | None:
    """Write what was collected to ``run``/messages.log (when a run directory exists) and
    return the one line for stderr, or None when the libraries said nothing."""
    if not MESSAGES:
        return None
    taken, MESSAGES[:] = list(MESSAGES), []
    counts: dict[str, int] = {}
    for library, _ in taken:
        counts[library] = counts.get(library, 0) + 1
    by = ", ".join(f"{lib} {n}" for lib, n in counts.items())
    first = taken[0][1]
    first = first if len(first) <= 120 else first[:117] + "..."
    said = f"{len(taken)} message(s) from the libraries ({by})"
    if run is None or not run.is_dir():
        return f"warning: {said}, the first: {first}"
    path = run / "messages.log"
    with open(path, "a") as f:
        f.writelines(f"{library}: {text}\n" for library, text in taken)
    return f"warning: {path}: {said}, the first: {first}"
