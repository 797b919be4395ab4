"""Errors that carry their exit code (listed in docs/layout.md), raised anywhere, mapped by the
CLI. The outcomes that are reported rather than raised (a solver limit, a diverged twin, an
unmet criterion) take their exit codes from the same classes, so each code is written once.

Each message is one line naming the file, key or element at fault.
"""

from __future__ import annotations


class TwinplanError(Exception):
    """Base of the errors the CLI reports as one stderr line with the code below."""

    exit_code = 1

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))


class ConfigError(TwinplanError):
    """Bad configuration or usage: arguments, task files, keys, values, output paths."""

    exit_code = 2


class ModelError(TwinplanError):
    """A model that cannot be loaded or that uses content the planner does not support."""

    exit_code = 3


class PlanFailed(TwinplanError):
    """The optimiser ended without a (locally) optimal plan."""

    exit_code = 4


class SolverLimit(TwinplanError):
    """The optimiser hit an iteration or time limit."""

    exit_code = 5


class SimulationDiverged(TwinplanError):
    """The twin's simulation produced a warning or a non-finite state."""

    exit_code = 6


class OutputError(TwinplanError):
    """Outputs could not be written completely."""

    exit_code = 7


class CriteriaNotMet(TwinplanError):
    """The replay ran, but a validation criterion failed."""

    exit_code = 8


class Interrupted(TwinplanError):
    """Stopped by SIGINT (130) or SIGTERM (143)."""

    def __init__(self, message: str, exit_code: int = 130):
        super().__init__(message)
        self.exit_code = exit_code
