"""``twinplan compare RUN BASELINE``: a run's report against a baseline run's — the regression
gate of a team that changes its model or its solver settings.

Both runs must be of the same system, task, state and control names, scenario and number of
draws (else exit 2: there is nothing to compare). Compared, each with the direction that is
better: the plan's cost and iterations (lower), every criterion's value (lower; for a
campaign, the share of draws that met it, higher), the verdict (passed beats failed); the
plan's wall time is shown but judged only when given a tolerance (machines are noisy). A
metric is *worse* when it moved the wrong way by more than its relative tolerance (default
1%, ``--tolerance NAME=REL``, ``*`` for every metric); a verdict that went from passed to
failed is always worse. Any worse metric: exit 8.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from planner.config import parse_override
from planner.errors import ConfigError

DEFAULT_TOLERANCE = 0.01


@dataclass(frozen=True)
class Row:
    metric: str
    baseline: float | None
    value: float | None
    lower_is_better: bool
    tolerance: float | None  # None: shown, not judged

    @property
    def change(self) -> float | None:
        if self.baseline is None or self.value is None:
            return None
        if self.baseline == 0:
            return 0.0 if self.value == 0 else float("inf") * (1 if self.value > 0 else -1)
        return (self.value - self.baseline) / abs(self.baseline)

    @property
    def worse(self) -> bool:
        if self.tolerance is None or self.change is None:
            return self.baseline is not None and self.value is None  # a metric that vanished
        moved = self.change if self.lower_is_better else -self.change
        return moved > self.tolerance


def _report(run: str | Path) -> dict:
    path = Path(run)
    path = path / "report.json" if path.is_dir() else path
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no report.json (not a run directory?)") from None
    except (OSError, json.JSONDecodeError) as e:
        raise ConfigError(f"{path}: not a readable report ({e})") from None


def _metrics(rep: dict) -> dict[str, tuple[float | None, bool]]:
    """metric → (value, lower is better)."""
    plan = rep.get("plan") or {}
    out = {"plan.cost": (plan.get("cost"), True), "plan.iterations": (plan.get("iterations"), True),
           "plan.wall_s": (plan.get("wall_s"), True)}
    v = rep.get("validation") or {}
    draws = v.get("draws") or 1
    for name, c in (v.get("criteria") or {}).items():
        if isinstance(c.get("value"), list):  # a campaign: how many draws met it
            met = (v.get("metrics") or {}).get("criteria", {}).get(name, {}).get("passed")
            out[f"{name} (share met)"] = (None if met is None else met / draws, False)
        else:
            out[name] = (c.get("value"), True)
    if v:
        out["verdict passed"] = (1.0 if v.get("passed") else 0.0, False)
    return out


def tolerances(specs: list[str]) -> dict[str, float]:
    out = {}
    for spec in specs:
        keys, value = parse_override(spec)
        name = ".".join(keys)
        if isinstance(value, bool) or not isinstance(value, int | float) or value < 0:
            raise ConfigError(f"--tolerance {spec!r}: expected NAME=REL with REL ≥ 0")
        out[name] = float(value)
    return out


def compare(run: str | Path, baseline: str | Path, given: dict[str, float]) -> list[Row]:
    a, b = _report(run), _report(baseline)
    for key in ("system", "task"):
        if a.get(key) != b.get(key):
            raise ConfigError(f"{run} and {baseline} are runs of different {key}s "
                              f"({a.get(key)!r} against {b.get(key)!r}): nothing to compare")
    pa, pb = a.get("plan") or {}, b.get("plan") or {}
    for key in ("state_names", "control_names"):
        if pa.get(key) != pb.get(key):
            raise ConfigError(f"{run} and {baseline} plan different {key.replace('_', ' ')}: "
                              "nothing to compare")
    va, vb = a.get("validation") or {}, b.get("validation") or {}
    for key, what in (("scenario", "scenarios"), ("draws", "numbers of draws")):
        if va.get(key) != vb.get(key):
            raise ConfigError(f"{run} and {baseline} ran different {what} ({va.get(key)!r} "
                              f"against {vb.get(key)!r}): nothing to compare")
    ma, mb = _metrics(a), _metrics(b)
    unknown = sorted(set(given) - set(ma) - set(mb) - {"*"})
    if unknown:
        raise ConfigError(f"--tolerance {unknown[0]}: no such metric (metrics: "
                          f"{', '.join(sorted(set(ma) | set(mb)))})")
    default = given.get("*", DEFAULT_TOLERANCE)
    rows = []
    for name in dict.fromkeys([*mb, *ma]):
        value, lower = ma.get(name, (None, True))
        base, _ = mb.get(name, (None, lower))
        if name == "verdict passed":
            tol = 0.0
        elif name == "plan.wall_s":
            tol = given.get(name)
        else:
            tol = given.get(name, default)
        rows.append(Row(name, base, value, lower, tol))
    return rows


def fmt(v) -> str:
    return "–" if v is None else f"{v:.6g}"


def table(rows: list[Row]) -> str:
    lines = ["| metric | baseline | run | change | tolerance | |", "|---|---|---|---|---|---|"]
    for r in rows:
        change = "–" if r.change is None else f"{r.change:+.2%}"
        tol = "not judged" if r.tolerance is None else f"{r.tolerance:.2%}"
        lines.append(f"| {r.metric} | {fmt(r.baseline)} | {fmt(r.value)} | {change} | {tol} "
                     f"| {'WORSE' if r.worse else 'ok'} |")
    return "\n".join(lines) + "\n"
