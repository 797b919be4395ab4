"""The registry of systems. A system is one package beside this file (``<name>/``: its model, its
tasks, its twin map, and the folders ``tasks/`` and ``scenarios/`` of presets) that registers
``SYSTEM``, with its twin in ``mjcf/<name>/``; adding one is one more name in ``MODULES``. A
package installed beside twinplan adds its own through the ``twinplan.systems`` entry points."""

from __future__ import annotations

import importlib
import importlib.metadata
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from planner.config import apply_overrides, build, load_toml
from planner.errors import ConfigError

MODULES = ("cart_pendulum", "compass_gait", "biped", "hopper")
HOME = Path(__file__).parent


@dataclass(frozen=True)
class Criterion:
    """A validation criterion: the metric ``metric`` must not exceed ``limit``."""

    metric: str
    limit: float
    unit: str = ""


def _level(plan) -> float:
    return 0.0


@dataclass(frozen=True)
class Stones:
    """Stepping stones in lanes, one lane per foot (``lanes``: lateral offsets, m, in the order
    of ``Gait.reset_geoms``): each lane is a row of stones ``depth`` deep with a pit from
    ``pit_behind`` behind to ``pit_ahead`` ahead of every foothold of the *other* feet, so a
    swing foot passing low never scuffs and stance feet only ever touch stones."""

    lanes: tuple[float, ...]
    pit_behind: float
    pit_ahead: float
    depth: float


@dataclass(frozen=True)
class Gait:
    """What makes a twin a walker's, as data for the generic gait code (``validate.gait``,
    ``validate.terrain``). A repeated periodic plan starts its next cycle when one of
    ``reset_geoms`` (the feet, in the order they land: cycle c stands on foot c mod n and
    swings foot c + 1 mod n) touches down after more than ``airborne_s`` in the air — a heel
    strike — not on the plan's clock. The ground falls downhill towards +x at ``slope(plan)``
    (rad); a walker whose ``trunk`` body is less than ``fall_height`` above it has fallen.
    ``positions(plan)`` and ``rates(plan)``: the state's indices that a heel strike's
    configuration and rate errors are taken over (default: the first and the second half of
    the state; a coordinate that grows step by step, a distance walked, is left out).
    ``stride(plan)``: the distance between successive footholds along the ground (m), where
    ``stones`` are laid. ``chance(plan)``: the plan's chance constraints as functions h(x, u) ≥
    0, by name, to evaluate on the twin's states; those in ``ends_step`` are violated at a node
    that a step ends before (a swing foot that reached the ground early). ``model_monte_carlo``
    (plan, intensity, draws, steps, seed) → the analytic model's own Monte Carlo under
    generalized-force noise ({"states": pre-impact states (draws, steps, nx), "chance":
    violations per node, as ``validate.gait`` counts them in the twin})."""

    reset_geoms: tuple[str, ...]
    trunk: str
    fall_height: float
    airborne_s: float = 0.2
    slope: Callable = _level
    positions: Callable | None = None
    rates: Callable | None = None
    stride: Callable | None = None
    stones: Stones | None = None
    chance: Callable | None = None
    ends_step: tuple[str, ...] = ()
    model_monte_carlo: Callable | None = None


@dataclass(frozen=True)
class Twin:
    """How a plan drives the system's MuJoCo twin, in names, never in MuJoCo array offsets
    (``validate.conventions`` resolves those): plan state → per-joint (qpos, qvel) values, the
    twin's joints → plan state, plan controls → per-actuator ctrl; which bodies to draw and
    push; the error signals that say how far the twin is from the plan (name → (function of
    (planned states, simulated states) → per-time values, tolerance that marks divergence,
    unit)); the default criteria; and for a walker its ``gait``. Each map has its inverse
    (tested: they round-trip)."""

    joints_of_state: Callable  # x (nx,) -> {joint: (qpos values, qvel values)}
    # ({joint: (qpos values, qvel values)}, cycle) -> x (nx,); the cycle of a periodic plan
    # relabels (a walker's legs swap roles every step)
    state_of_joints: Callable
    actuators_of_control: Callable  # (u (nu,), cycle) -> {actuator: ctrl}
    control_of_actuators: Callable  # ({actuator: ctrl}, cycle) -> u (nu,)
    bodies: tuple[str, ...]
    errors: dict  # name -> (fn(X_plan, X_sim) -> (T,), tolerance, unit)
    criteria: tuple[Criterion, ...]
    gait: Gait | None = None
    # (MjSpec, plan) -> what it changed: the twin edited for this plan's own configuration
    # (another actuation of the robot, say), before disturbances and terrain
    edit: Callable | None = None

    # plan -> the criteria a plan of this twin is judged on besides ``criteria``: those of
    # what the plan itself decides (a contact-implicit plan's contact schedule)
    plan_criteria: Callable | None = None

    @property
    def reset_geoms(self) -> tuple[str, ...]:
        return self.gait.reset_geoms if self.gait else ()

    def criteria_for(self, plan) -> tuple[Criterion, ...]:
        """The criteria a replay of ``plan`` is judged on."""
        return self.criteria + (tuple(self.plan_criteria(plan)) if self.plan_criteria else ())


@dataclass(frozen=True)
class System:
    """What a registered system provides (docs/adding_a_system.md)."""

    name: str
    summary: str
    config_class: type
    build: Callable  # config -> planner.ocp.problem.Build (the problem and its guess)
    mjcf: Path
    twin: Callable | None = None  # rotation ("quat"/"dcm") -> Twin
    # config -> the solves of a staged task (planner.stages), else the task is one solve
    stages: Callable | None = None
    study_task: str = ""  # the preset ``twinplan study`` draws its random tasks from
    study_columns: tuple = ()  # planner.study.Column: the ways every random task is solved
    sweep: object = None  # or the planner.sweep.Sweep ``twinplan study`` runs
    home: Path | None = None  # where tasks/ and scenarios/ are (default: its package here)

    @property
    def scenarios_dir(self) -> Path:
        return (self.home or HOME / self.name) / "scenarios"

    def scenarios(self) -> list[str]:
        return sorted(p.stem for p in self.scenarios_dir.glob("*.toml"))

    @property
    def tasks_dir(self) -> Path:
        return (self.home or HOME / self.name) / "tasks"

    def tasks(self) -> list[str]:
        return sorted(p.stem for p in self.tasks_dir.glob("*.toml"))

    def load_config(self, task: str, overrides: list[str] = ()):
        """The resolved configuration of a task preset with ``key=value`` overrides."""
        path = self.tasks_dir / f"{task}.toml"
        if not path.is_file():
            raise ConfigError(f"unknown task {task!r} for {self.name} "
                              f"(known: {', '.join(self.tasks()) or 'none'})")
        data = apply_overrides(load_toml(path), list(overrides))
        source = str(path) + (" with --set " + " ".join(overrides) if overrides else "")
        return _complete(build(self.config_class, data, source), source)

    def config_from_dict(self, data: dict, source: str):
        return _complete(build(self.config_class, data, source), source)


def _complete(config, source: str):
    """``config`` if it has what planning and the run's records read (its ``task`` with a
    ``kind``, its ``transcription`` and ``solver``), else a refusal naming the missing key:
    found before a solve, not after it."""
    kind = type(config).__name__
    for key in ("task", "transcription", "solver"):
        if not hasattr(config, key):
            raise ConfigError(f"{source}: {key}: the system's configuration ({kind}) has no "
                              f"{key} field")
    if not isinstance(getattr(config.task, "kind", None), str):
        raise ConfigError(f"{source}: task.kind: the system's task ({type(config.task).__name__})"
                          " has no kind, the string that plans and runs record as their task")
    return config


REGISTRY: dict[str, System] = {}


def register(system: System) -> System:
    """Add a system under its name; a second system with the same name is an error."""
    if system.name in REGISTRY:
        raise ValueError(f"system {system.name!r} is registered twice")
    REGISTRY[system.name] = system
    return system


def unregister(name: str) -> None:
    """Remove a registered system (one defined for a session, such as a test's)."""
    REGISTRY.pop(name, None)


# the entry-point group through which a package installed beside twinplan adds its systems:
# each entry names a module that registers its system when imported
ENTRY_POINTS = "twinplan.systems"


def load_all() -> dict[str, System]:
    """Import every system module (each registers itself once): the shipped ones, then every
    module an installed package declares in the ``twinplan.systems`` entry-point group. A
    plugin that cannot be imported is refused, naming it."""
    for name in MODULES:
        importlib.import_module(f"planner.systems.{name}")
    for entry in importlib.metadata.entry_points(group=ENTRY_POINTS):
        try:
            entry.load()
        except Exception as e:  # a plugin's own failure, reported as a configuration error
            raise ConfigError(f"system plugin {entry.name!r} ({entry.value}, entry point "
                              f"group {ENTRY_POINTS}): cannot be imported: "
                              f"{type(e).__name__}: {e}") from None
    return REGISTRY


def of_plan(plan) -> System:
    """The system a plan was made with: a registered one by name, or an MJCF model's from the
    file the plan records (``planner.systems.mjcf_model``)."""
    if plan.system.startswith("mjcf."):
        from planner.systems.mjcf_model import system_of_plan

        return system_of_plan(plan)
    return get(plan.system)


def get(name: str) -> System:
    """The system called ``name``; an unknown name lists the known ones."""
    load_all()
    try:
        return REGISTRY[name]
    except KeyError:
        known = ", ".join(sorted(REGISTRY)) or "none registered"
        raise ConfigError(f"unknown system {name!r} (known: {known})") from None
