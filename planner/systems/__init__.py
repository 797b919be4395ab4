"""The registry of systems: one module per system registers itself here on import."""

from __future__ import annotations

from typing import Protocol

from planner.errors import ConfigError


class System(Protocol):
    """What a registered system provides (DESIGN.md, "Contracts")."""

    name: str
    summary: str


REGISTRY: dict[str, System] = {}


def register(system: System) -> System:
    """Add a system under its name; a second system with the same name is an error."""
    if system.name in REGISTRY:
        raise ValueError(f"system {system.name!r} is registered twice")
    REGISTRY[system.name] = system
    return system


def get(name: str) -> System:
    """The system called ``name``; an unknown name lists the known ones."""
    try:
        return REGISTRY[name]
    except KeyError:
        known = ", ".join(sorted(REGISTRY)) or "none registered"
        raise ConfigError(f"unknown system {name!r} (known: {known})") from None
