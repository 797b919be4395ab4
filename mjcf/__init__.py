"""The MuJoCo twins: one folder per system, each with its MJCF and a README of its numbers."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent


def path(system: str, file: str | None = None) -> Path:
    """The MJCF file of a system's twin (``<system>/<system>.xml`` unless ``file`` is given)."""
    return ROOT / system / (file or f"{system}.xml")
