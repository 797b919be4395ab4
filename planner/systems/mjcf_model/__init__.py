"""Any MJCF model with a task file, as a system: ``twinplan plan --mjcf FILE --task TASK.toml``.

Not registered under a fixed name: ``system_for(path)`` makes the system of one file, named
``mjcf.<file stem>``. A plan of it records the file's path (``model.mjcf`` in its
configuration: relative to the working directory when the file lies under it, so a plan
committed with its model replays from any clone of the repository) and its SHA-256
(``extra.mjcf_sha256``); ``system_of_plan`` finds the system again from those, refusing a
file that changed since the plan was made.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np

from planner.config import apply_overrides, build, load_toml
from planner.errors import ConfigError, ModelError
from planner.systems import System
from planner.systems.mjcf_model.problem import Config, model_of, stages, unplanned_pairs
from planner.systems.mjcf_model.problem import build as _build
from planner.systems.mjcf_model.twin import twin_of

PREFIX = "mjcf."


@cache
def _system(path: str, digest: str) -> System:
    model = model_of(path)
    return System(
        name=PREFIX + Path(path).stem,
        summary=f"{Path(path).name}: {len(model.joints)} joints, {len(model.actuators)} "
                "actuators (--mjcf)",
        config_class=Config, build=_build, mjcf=Path(path), stages=stages,
        twin=lambda rotation="quat": twin_of(model_of(path)),
        home=Path(__file__).parent)  # its scenarios: the generic ones beside this file


def system_for(path: str | Path) -> System:
    """The system of the MJCF file at ``path`` (exit 3 where MuJoCo or the reader refuse it)."""
    model = model_of(path)
    return _system(str(model.path), model.digest)


def load_config(mjcf: str | Path, task: str | Path, overrides: list[str] = (),
                contacts: str | None = None, frictionloss: str | None = None) -> Config:
    """The resolved configuration of a task file for an MJCF model, with ``key=value``
    overrides; a model whose twin can make contacts is refused (exit 3) with ``contacts =
    refuse`` (``contact_warning``)."""
    model = model_of(mjcf)
    data = load_toml(task)
    if "model" in data:
        raise ConfigError(f"{task}: [model]: set by the command line (--mjcf, --contacts), "
                          "not by the task file")
    data["model"] = {"mjcf": recorded_path(model.path),
                     **({"contacts": contacts} if contacts else {}),
                     **({"frictionloss": frictionloss} if frictionloss else {})}
    data = apply_overrides(data, list(overrides))
    source = str(task) + (" with --set " + " ".join(overrides) if overrides else "")
    config = build(Config, data, source)
    contact_warning(config)
    frictionloss_warning(config)
    return config


def recorded_path(path: Path) -> str:
    """How a plan records its model: relative to the working directory when the file lies
    under it (a repository's checkout: the plan replays from another clone of it), else
    absolute."""
    try:
        return path.relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return str(path)


# the largest |λ| h on the negative real axis each integrator is stable for (RK4's 2.785;
# symplectic Euler's 2)
STABLE = {"rk4": 2.785, "baumgarte": 2.785, "rkmk4": 2.785, "rk4_projection": 2.785,
          "semi_implicit_euler": 2.0}


def stiffness_warning(config: Config) -> str | None:
    """What to tell a user whose plan's integrator steps are too long for a damped joint (the
    plan then draws on the integrator's instability, as the floating arm's did: its tail spun
    at 117 rad/s in the last interval): the first such joint and the substeps that would do."""
    model = model_of(config.model.mjcf)
    tr = config.transcription
    if tr.method != "multiple_shooting":
        return None
    h = config.task.horizon / (tr.intervals * tr.substeps)
    limit = STABLE[tr.integrator]
    stiff = {n: r for n, r in model.damping_rates().items() if r * h > limit}
    if not stiff:
        return None
    name = max(stiff, key=stiff.get)
    need = int(np.ceil(config.task.horizon * stiff[name] / (limit * tr.intervals)))
    return (f"{model.source}: joint {name!r} is damped on a {1 / stiff[name]:.3g} s time "
            f"constant; steps of {h:.3g} s are past {tr.integrator}'s stability limit, and the "
            f"plan may draw on the instability: transcription.substeps = {need} or more")


def contact_warning(config: Config) -> str | None:
    """What to tell a user whose twin can make contacts the plan does not know about (None
    when it cannot): every pair of a contact-free plan, the pairs other than with the ground
    of a contact-implicit one; with ``model.contacts = refuse`` that is a ``ModelError``."""
    model = model_of(config.model.mjcf)
    pairs = unplanned_pairs(config)
    if not pairs:
        return None
    a, b = pairs[0]
    more = f" and {len(pairs) - 1} more pairs" if len(pairs) > 1 else ""
    planned = ("the plan plans only their contacts with the ground"
               if config.task.contacts == "implicit" else "the plan is contact-free")
    text = f"{model.source}: geoms {a!r} and {b!r}{more} can touch in the twin; {planned}"
    if config.model.contacts == "refuse":
        raise ModelError(text + " (--contacts refuse)")
    return text


def frictionloss_warning(config: Config) -> str | None:
    """What to tell a user whose model has dry friction (``frictionloss``), which the planner's
    dynamics leave out and the twin applies: by default a ``ModelError`` naming the element
    (``model.frictionloss = refuse``); with ``ignore`` the line that says it was left out."""
    model = model_of(config.model.mjcf)
    if not model.frictionloss:
        return None
    (element, value), rest = model.frictionloss[0], len(model.frictionloss) - 1
    more = f" and {rest} more" if rest else ""
    if config.model.frictionloss == "refuse":
        raise ModelError(f"{model.source}: {element} has frictionloss {value:g}{more}: dry "
                         "friction, which the planner does not model and the twin applies "
                         "(--frictionloss ignore plans without it)")
    return (f"{model.source}: {element}{more}: frictionloss {value:g} left out of the plan "
            "(--frictionloss ignore); the twin applies it")


# chosen: a coordinate within this share of its range's width of an end rides on it (the
# solver's tolerance on a bound is 1e-8)
ON_LIMIT = 1e-6


def limit_warning(config: Config, plan) -> str | None:
    """What to tell a user whose plan rides a joint's range limit (None when none does):
    there MuJoCo's soft limit (``solreflimit``, from ``margin`` inside the range) pushes the
    twin back, so the open-loop replay leaves the plan."""
    model = model_of(config.model.mjcf)
    hits = []
    for j in model.joints:
        if j.kind not in ("hinge", "slide") or j.name not in model.ranges:
            continue
        lo, hi = model.ranges[j.name]
        q = plan.states[:, model.slices[j.name][0].start]
        tol = ON_LIMIT * (hi - lo) + 1e-12
        on = np.flatnonzero((q - lo < tol) | (hi - q < tol))
        if on.size:
            hits.append((float(plan.t[on[0]]), j.name, on.size))
    if not hits:
        return None
    t, name, n = min(hits)
    more = f" (and {len(hits) - 1} more joint(s))" if len(hits) > 1 else ""
    return (f"{model.source}: joint {name!r} rides its range limit at {n} node(s) from "
            f"t = {t:.3g} s{more}; MuJoCo's soft limit pushes back there, and the twin may "
            "leave the plan")


def system_of_plan(plan) -> System:
    """The system a saved plan of an MJCF model was made with, from its recorded file."""
    path = (plan.config.get("model") or {}).get("mjcf")
    if not path:
        raise ConfigError(f"plan of {plan.system!r} names no MJCF file (model.mjcf)")
    if not Path(path).is_file():
        where = "" if Path(path).is_absolute() else f" (relative to {Path.cwd()})"
        raise ModelError(f"{path}: no such MJCF file{where}, the model the plan was made "
                         "with; run from the directory it was planned in")
    system = system_for(path)
    recorded = plan.extra.get("mjcf_sha256")
    if recorded and recorded != model_of(path).digest:
        raise ModelError(f"{path}: the MJCF file changed since the plan was made "
                         "(its SHA-256 differs from the plan's)")
    return system


__all__ = ["PREFIX", "Config", "contact_warning", "frictionloss_warning", "limit_warning",
           "load_config", "stiffness_warning", "system_for", "system_of_plan"]
