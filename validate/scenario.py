"""Validation scenarios: what to inject, how long to replay, and the criteria, from TOML.

    [scenario]
    description = "three pushes on the pendulum"
    seed = 0            # the draw seed when --seed is not given
    run_on = 0.0        # s replayed past the plan's horizon with the actuators off
    cycles = 1          # a periodic plan's controls repeated this many times
    pass_rate = 1.0     # the fraction of a campaign's draws that must pass
    claims = false      # also judge the plan's claims under its noise (validate.claims)
    fall_rate = 0.0     # with claims: the fall rate claimed (fail when its 95% CI is above)
    spread_tolerance = 0.25  # with claims: largest ‖P_twin − P‖/‖P‖

    [criteria]          # overrides of the system's default limits, by metric name
    final_rod_angle_error = 0.3

    [[disturbance]]     # any number, see validate.disturbances
    kind = "push"
    ...

Each system ships ready-made scenarios in ``planner/systems/<system>/scenarios/``; a scenario
is named by file path or by the name of a shipped one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from planner.config import build, load_toml, require
from planner.errors import ConfigError
from validate import disturbances


@dataclass(frozen=True)
class Settings:
    description: str = ""
    seed: int = 0
    run_on: float = 0.0
    cycles: int = 1
    pass_rate: float = 1.0  # a campaign passes when at least this fraction of draws pass
    claims: bool = False  # and when the plan's claims under its noise hold (validate.claims)
    fall_rate: float = 0.0
    spread_tolerance: float = 0.25

    def check(self, where: str) -> None:
        require(self.seed >= 0, f"{where}.seed", f"must be non-negative, got {self.seed}")
        require(0 <= self.pass_rate <= 1, f"{where}.pass_rate", "need 0 <= pass_rate <= 1")
        require(self.run_on >= 0, f"{where}.run_on", f"must be non-negative, got {self.run_on}")
        require(self.cycles >= 1, f"{where}.cycles", f"need at least 1, got {self.cycles}")
        require(0 <= self.fall_rate <= 1, f"{where}.fall_rate", "need 0 <= fall_rate <= 1")
        require(self.spread_tolerance > 0, f"{where}.spread_tolerance",
                f"must be positive, got {self.spread_tolerance}")


@dataclass(frozen=True)
class Scenario:
    name: str
    settings: Settings
    disturbances: tuple = ()
    criteria: dict = field(default_factory=dict)
    source: str = ""

    def to_dict(self) -> dict:
        from planner.config import to_dict

        return {"name": self.name, "scenario": to_dict(self.settings),
                "criteria": dict(self.criteria),
                "disturbance": [{"kind": k, **to_dict(s)} for k, s in self.disturbances]}


def from_dict(data: dict, name: str, source: str) -> Scenario:
    unknown = sorted(set(data) - {"scenario", "criteria", "disturbance"})
    if unknown:
        raise ConfigError(f"{source}: {unknown[0]}: unknown table (known: criteria, "
                          "disturbance, scenario)")
    settings = build(Settings, data.get("scenario", {}), f"{source}: scenario")
    criteria = data.get("criteria", {})
    if not isinstance(criteria, dict):
        raise ConfigError(f"{source}: criteria: expected a table")
    for key, value in criteria.items():
        if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
            raise ConfigError(f"{source}: criteria.{key}: expected a non-negative number, got "
                              f"{value!r}")
    tables = data.get("disturbance", [])
    if not isinstance(tables, list):
        raise ConfigError(f"{source}: disturbance: expected [[disturbance]] tables")
    return Scenario(name, settings, disturbances.parse(tables, source),
                    {k: float(v) for k, v in criteria.items()}, source)


def for_plan(scenario: Scenario, plan) -> Scenario:
    """The scenario with every ``force_noise`` of intensity ``"plan"`` given the noise the
    plan's covariance was computed for (``extra.covariance.noise_intensity``)."""
    from dataclasses import replace

    items = list(scenario.disturbances)
    for i, (kind, spec) in enumerate(items):
        if kind == "force_noise" and spec.intensity == "plan":
            w = (plan.extra.get("covariance") or {}).get("noise_intensity")
            if not w or not all(isinstance(v, int | float) and v > 0 for v in w):
                raise ConfigError(f"{scenario.source}: disturbance[{i}].intensity: \"plan\", but "
                                  f"the plan ({plan.task}) has no noise model (it is not a "
                                  "robust plan or its companion)")
            items[i] = (kind, replace(spec, intensity=tuple(float(v) for v in w)))
    return replace(scenario, disturbances=tuple(items))


def flag_table(text: str, flag: str) -> dict:
    """``"kind=push body=pendulum magnitude=2"`` → a table (values parsed as TOML)."""
    from planner.config import parse_override

    table = {}
    for item in text.split():
        if "=" not in item:
            raise ConfigError(f"{flag} {text!r}: {item!r} is not key=value")
        keys, value = parse_override(item)
        if len(keys) != 1:
            raise ConfigError(f"{flag} {text!r}: {item!r} is not key=value")
        table[keys[0]] = value
    if not table:
        raise ConfigError(f"{flag}: empty")
    return table


def load(system, name_or_path: str | None, disturbances: list[str] = (),
         criteria: list[str] = ()) -> Scenario:
    """A shipped scenario of ``system`` by name, or a scenario file (None is ``nominal``),
    with disturbances added (``--disturbance "kind=push body=… …"``) and criteria set
    (``--criterion name=limit``) from the command line."""
    name_or_path = name_or_path or "nominal"
    path = Path(name_or_path)
    if not path.suffix:
        shipped = system.scenarios_dir / f"{name_or_path}.toml"
        if not shipped.is_file():
            raise ConfigError(f"unknown scenario {name_or_path!r} for {system.name} (known: "
                              f"{', '.join(system.scenarios()) or 'none'}; or give a file)")
        path = shipped
    data = load_toml(path)
    source = str(path)
    if disturbances or criteria:
        data = dict(data)
        data["disturbance"] = list(data.get("disturbance", [])) + [
            flag_table(t, "--disturbance") for t in disturbances]
        extra = dict(data.get("criteria", {}))
        for text in criteria:
            extra.update(flag_table(text, "--criterion"))
        data["criteria"] = extra
        source += " with command-line additions"
    return from_dict(data, path.stem, source)
