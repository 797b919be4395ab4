"""The plan artifact (docs/planning.md): one self-describing JSON file that can be validated again
without re-planning.

It holds the system id, the task and its resolved configuration, the time grid, states, controls
and how controls are interpolated, the phase schedule (which contacts are active on every
interval), the solver's outcome, the versions of the tools, and a SHA-256 content hash. Floats are
written with Python's shortest round-trip representation, so save → load is exact; a file whose
hash does not match its content is rejected.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from planner.errors import ConfigError

SCHEMA = 1


def _canonical(content: dict) -> bytes:
    return json.dumps(content, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


@dataclass(frozen=True)
class PhaseSpan:
    """A phase of a plan as its intervals [start, stop), with its active contacts (the
    problem's ``planner.ocp.problem.Phase`` it was solved as is not stored)."""

    name: str
    start: int
    stop: int
    contacts: tuple[str, ...] = ()


@dataclass(frozen=True)
class Plan:
    system: str
    task: str
    config: dict
    t: np.ndarray  # (N + 1,) node times
    states: np.ndarray  # (N + 1, nx)
    controls: np.ndarray  # (N, nu)
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    phases: tuple[PhaseSpan, ...]
    solver: dict
    versions: dict
    control_interpolation: str = "piecewise_constant"
    transcription: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def rotation(self) -> str:
        """The orientation coordinates its states carry: ``dcm`` where they name a rotation
        matrix's entries (``R_00`` …), else ``quat`` (quaternions ``q_w`` …, or none)."""
        return "dcm" if "R_00" in self.state_names else "quat"

    def content(self) -> dict:
        return {
            "schema": SCHEMA, "system": self.system, "task": self.task, "config": self.config,
            "transcription": self.transcription,
            "t": self.t.tolist(), "states": self.states.tolist(),
            "controls": self.controls.tolist(), "state_names": list(self.state_names),
            "control_names": list(self.control_names),
            "control_interpolation": self.control_interpolation,
            "phases": [{"name": p.name, "start": p.start, "stop": p.stop,
                        "contacts": list(p.contacts)} for p in self.phases],
            "solver": self.solver, "versions": self.versions, "extra": self.extra,
        }

    @property
    def hash(self) -> str:
        return hashlib.sha256(_canonical(self.content())).hexdigest()

    @property
    def horizon(self) -> float:
        return float(self.t[-1] - self.t[0])

    def save(self, path: str | Path) -> Path:
        """Write the plan as ``path`` (through ``path.partial``, renamed when complete)."""
        path = Path(path)
        doc = {**self.content(), "hash": self.hash}
        partial = path.with_name(path.name + ".partial")
        with partial.open("w") as f:
            json.dump(doc, f, allow_nan=False)
            f.flush()
            os.fsync(f.fileno())
        os.replace(partial, path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Plan:
        """Read a plan; unreadable, malformed or tampered files are one-line ``ConfigError``s."""
        path = Path(path)
        try:
            doc = json.loads(path.read_text())
        except FileNotFoundError:
            raise ConfigError(f"{path}: no such plan file") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise ConfigError(f"{path}: not a readable plan ({e})") from None
        if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
            raise ConfigError(f"{path}: not a twinplan plan of schema {SCHEMA}")
        try:
            plan = cls(
                system=doc["system"], task=doc["task"], config=doc["config"],
                t=np.array(doc["t"], dtype=float), states=np.array(doc["states"], dtype=float),
                controls=np.array(doc["controls"], dtype=float),
                state_names=tuple(doc["state_names"]), control_names=tuple(doc["control_names"]),
                phases=tuple(PhaseSpan(p["name"], p["start"], p["stop"], tuple(p["contacts"]))
                             for p in doc["phases"]),
                solver=doc["solver"], versions=doc["versions"],
                control_interpolation=doc["control_interpolation"],
                transcription=doc.get("transcription", ""), extra=doc.get("extra", {}))
        except (KeyError, TypeError, ValueError) as e:
            raise ConfigError(f"{path}: malformed plan ({type(e).__name__}: {e})") from None
        if plan.hash != doc.get("hash"):
            raise ConfigError(f"{path}: content hash mismatch (the file was altered)")
        n = len(plan.t)
        if plan.states.shape != (n, len(plan.state_names)) or \
                plan.controls.shape != (n - 1, len(plan.control_names)):
            raise ConfigError(f"{path}: states or controls do not match the time grid")
        return plan
