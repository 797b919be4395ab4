"""Disturbances injected into a replay (docs/validation.md), described in scenario TOML.

A scenario is a list of ``[[disturbance]]`` tables, each with a ``kind``:

- ``push``: a world-frame wrench on a named body for ``duration`` s from ``start`` s, given as
  ``force`` (N) or as ``magnitude`` (N) and ``direction`` (a vector, ``"horizontal"`` for a
  uniformly random horizontal direction, ``"sagittal"`` for uniform in the x–z plane, the plane
  of a planar walker, or ``"random"`` for uniform on the sphere); ``torque``
  (N m) optional.
- ``initial_error``: Gaussian errors of the named joints' positions and velocities (standard
  deviations ``qpos_std``, ``qvel_std``, one per joint DOF group); ball and free joints get a
  rotation error on the manifold, their ``qpos_std`` being an angle.
- ``parameter``: a model error applied through ``MjSpec`` before compiling: ``mass_scale`` of a
  body (all its geoms' masses), ``friction_scale`` of a geom, ``damping`` added to a joint,
  ``slope`` (rad, ground tilt about +y, realised by turning gravity).
- ``actuator``: Gaussian ``noise_std``, constant ``bias`` (per actuator or one for all),
  ``delay`` in steps, ``saturation`` (fraction of each ``ctrlrange``).
- ``force_noise``: generalized-force white noise on the named joints' DOFs with intensity
  (power spectral density) ``intensity``, one per DOF; each step draws qfrc ~ N(0, W/Δt), so the
  impulse over a step has covariance W Δt, as a continuous white noise of intensity W would.
  ``intensity = "plan"`` takes the noise the plan's covariance was computed for: exactly the
  noise a robust plan was designed for.

Any number written as ``[lo, hi]`` where a scalar is expected is drawn uniformly per draw. Each
disturbance takes its own random stream from the draw's seed (``SeedSequence(seed).spawn``), so
a draw replays alone bit for bit and adding a disturbance does not change the others' draws.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import mujoco
import numpy as np

from planner.config import require
from planner.errors import ConfigError
from validate import conventions

Value = float | tuple[float, float]


def draw(value: Value, rng: np.random.Generator) -> float:
    """A scalar, or a uniform draw from [lo, hi]."""
    if isinstance(value, tuple):
        return float(rng.uniform(value[0], value[1]))
    return float(value)


def _low(value: Value) -> float:
    return value[0] if isinstance(value, tuple) else value


def _check_range(value: Value, where: str) -> None:
    if isinstance(value, tuple):
        require(value[0] <= value[1], where, f"need lo <= hi, got {list(value)}")


@dataclass(frozen=True)
class Push:
    body: str = "pendulum"
    start: Value = 1.0
    duration: float = 0.1
    force: tuple[float, float, float] | None = None
    magnitude: Value = 0.0
    direction: tuple[float, float, float] | Literal["horizontal", "sagittal", "random"] = \
        "horizontal"
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def check(self, where: str) -> None:
        require(self.duration > 0, f"{where}.duration", f"must be positive, got {self.duration}")
        _check_range(self.start, f"{where}.start")
        _check_range(self.magnitude, f"{where}.magnitude")
        require(_low(self.start) >= 0, f"{where}.start", f"must be non-negative, got "
                f"{self.start}")
        require(_low(self.magnitude) >= 0, f"{where}.magnitude", "must be non-negative (the "
                f"direction gives the sense), got {self.magnitude}")
        if isinstance(self.direction, tuple):
            require(np.linalg.norm(self.direction) > 0, f"{where}.direction", "must not be zero")


@dataclass(frozen=True)
class InitialError:
    joints: tuple[str, ...] = ()
    qpos_std: tuple[float, ...] = ()
    qvel_std: tuple[float, ...] = ()

    def check(self, where: str) -> None:
        for key in ("qpos_std", "qvel_std"):
            v = getattr(self, key)
            require(len(v) in (0, len(self.joints)), f"{where}.{key}",
                    f"need one per joint ({len(self.joints)}), got {len(v)}")
            require(all(s >= 0 for s in v), f"{where}.{key}", "must be non-negative")


@dataclass(frozen=True)
class Parameter:
    body: str = ""
    mass_scale: Value = 1.0
    geom: str = ""
    friction_scale: Value = 1.0
    joint: str = ""
    damping: Value = 0.0
    slope: Value = 0.0

    def check(self, where: str) -> None:
        for key in ("mass_scale", "friction_scale", "damping", "slope"):
            _check_range(getattr(self, key), f"{where}.{key}")
        lo = self.mass_scale[0] if isinstance(self.mass_scale, tuple) else self.mass_scale
        require(lo > 0, f"{where}.mass_scale", "must be positive")
        lo = self.friction_scale[0] if isinstance(self.friction_scale, tuple) else \
            self.friction_scale
        require(lo >= 0, f"{where}.friction_scale", "must be non-negative")


@dataclass(frozen=True)
class Actuator:
    noise_std: tuple[float, ...] = ()
    bias: tuple[float, ...] = ()
    delay: int = 0
    saturation: float = 1.0

    def check(self, where: str) -> None:
        require(self.delay >= 0, f"{where}.delay", f"must be non-negative, got {self.delay}")
        require(0 < self.saturation <= 1, f"{where}.saturation", "need 0 < saturation <= 1")
        require(all(s >= 0 for s in self.noise_std), f"{where}.noise_std", "must be >= 0")


@dataclass(frozen=True)
class ForceNoise:
    joints: tuple[str, ...] = ()
    # per DOF, or "plan": the noise the plan's covariance was computed for (a robust plan's)
    intensity: tuple[float, ...] | Literal["plan"] = ()

    def check(self, where: str) -> None:
        if self.intensity != "plan":
            require(all(w >= 0 for w in self.intensity), f"{where}.intensity", "must be >= 0")


KINDS = {"push": Push, "initial_error": InitialError, "parameter": Parameter,
         "actuator": Actuator, "force_noise": ForceNoise}


@dataclass(frozen=True)
class Applied:
    """What one disturbance does in one draw, resolved against the compiled model."""

    kind: str
    index: int
    spec: object
    rng: np.random.Generator = field(repr=False)


def parse(tables: list, source: str) -> tuple:
    """Disturbance specs from a scenario's ``[[disturbance]]`` tables."""
    from planner.config import build

    out = []
    for i, t in enumerate(tables):
        where = f"disturbance[{i}]"
        if not isinstance(t, dict) or "kind" not in t:
            raise ConfigError(f"{source}: {where}.kind: missing (one of {', '.join(KINDS)})")
        kind = t["kind"]
        if kind not in KINDS:
            raise ConfigError(f"{source}: {where}.kind: {kind!r} is not one of "
                              f"{', '.join(KINDS)}")
        body = {k: v for k, v in t.items() if k != "kind"}
        try:
            out.append((kind, build(KINDS[kind], body, f"{source}: {where}")))
        except ConfigError as e:
            raise ConfigError(str(e).replace(f"{source}: {where}: ", f"{source}: {where}.", 1)) \
                from None
    return tuple(out)


def check_names(specs: tuple, m: mujoco.MjModel, driven: set[str], source: str) -> None:
    """Refuse, before anything runs, a disturbance that names a body, geom or joint the twin
    ``m`` does not have (or, for an initial error, a joint the plan does not drive)."""
    obj = mujoco.mjtObj

    def names(kind) -> list[str]:
        n = {obj.mjOBJ_BODY: m.nbody, obj.mjOBJ_GEOM: m.ngeom, obj.mjOBJ_JOINT: m.njnt}[kind]
        return [x for x in (mujoco.mj_id2name(m, kind, i) for i in range(n)) if x]

    def need(name: str, kind, where: str, what: str, among=None) -> None:
        known = names(kind) if among is None else sorted(among)
        if name not in known:
            shown = ", ".join(known[:12]) + (" …" if len(known) > 12 else "")
            raise ConfigError(f"{source}: {where}: the twin has no {what} {name!r} "
                              f"(known: {shown or 'none'})")

    for i, (kind, spec) in enumerate(specs):
        where = f"disturbance[{i}]"
        if kind == "push":
            need(spec.body, obj.mjOBJ_BODY, f"{where}.body", "body")
        elif kind == "parameter":
            for key, k, what in (("body", obj.mjOBJ_BODY, "body"),
                                 ("geom", obj.mjOBJ_GEOM, "geom"),
                                 ("joint", obj.mjOBJ_JOINT, "joint")):
                if getattr(spec, key):
                    need(getattr(spec, key), k, f"{where}.{key}", what)
        elif kind == "initial_error":
            for name in spec.joints:
                need(name, obj.mjOBJ_JOINT, f"{where}.joints", "joint driven by the plan",
                     among=driven)
        elif kind == "force_noise":
            for name in spec.joints:
                need(name, obj.mjOBJ_JOINT, f"{where}.joints", "joint")


class Disturbances:
    """The disturbances of one draw: model edits, initial error, and per-step inputs."""

    def __init__(self, specs: tuple, seed: int):
        streams = np.random.SeedSequence(seed).spawn(max(len(specs), 1))
        self.items = [Applied(kind, i, spec, np.random.default_rng(streams[i]))
                      for i, (kind, spec) in enumerate(specs)]
        self.events: list[tuple[float, str, str]] = []  # (time, level, text)

    def of(self, kind: str):
        return [a for a in self.items if a.kind == kind]

    # -- before compiling --------------------------------------------------------------------
    def edit(self, spec: mujoco.MjSpec) -> list[dict]:
        """Apply the parameter errors to ``spec``; what was changed, for the report."""
        changes = []
        for a in self.of("parameter"):
            p = a.spec
            if p.body:
                body = _named(spec.body, p.body, "body", a.index)
                s = draw(p.mass_scale, a.rng)
                for g in body.geoms:
                    g.mass = g.mass * s
                    g.density = g.density * s
                changes.append({"body": p.body, "mass_scale": s})
            if p.geom:
                geom = _named(spec.geom, p.geom, "geom", a.index)
                s = draw(p.friction_scale, a.rng)
                geom.friction = np.asarray(geom.friction) * s
                changes.append({"geom": p.geom, "friction_scale": s})
            if p.joint:
                joint = _named(spec.joint, p.joint, "joint", a.index)
                c = draw(p.damping, a.rng)
                joint.damping[0] = joint.damping[0] + c
                changes.append({"joint": p.joint, "damping_added": c})
            slope = draw(p.slope, a.rng)
            if slope:
                g = np.linalg.norm(spec.option.gravity)
                spec.option.gravity = [g * np.sin(slope), 0.0, -g * np.cos(slope)]
                changes.append({"slope_rad": slope})
        return changes

    # -- at the start ------------------------------------------------------------------------
    def perturb_initial(self, m: mujoco.MjModel, d: mujoco.MjData, twin_map) -> list[dict]:
        """Apply the initial-state errors to ``d``'s qpos/qvel."""
        changes = []
        for a in self.of("initial_error"):
            e = a.spec
            for i, name in enumerate(e.joints):
                if name not in twin_map.joints:
                    raise ConfigError(f"disturbance[{a.index}].joints: the twin's plan does not "
                                      f"drive a joint {name!r}")
                qa, nq, va, nv, kind = twin_map.joints[name]
                if e.qpos_std:
                    s = e.qpos_std[i]
                    if kind in (mujoco.mjtJoint.mjJNT_BALL, mujoco.mjtJoint.mjJNT_FREE):
                        off = qa + (3 if kind == mujoco.mjtJoint.mjJNT_FREE else 0)
                        if kind == mujoco.mjtJoint.mjJNT_FREE:
                            d.qpos[qa:qa + 3] += a.rng.normal(0.0, s, 3)
                        delta = a.rng.normal(0.0, s, 3)
                        d.qpos[off:off + 4] = conventions.perturb_quaternion(
                            d.qpos[off:off + 4], delta)
                    else:
                        delta = a.rng.normal(0.0, s, nq)
                        d.qpos[qa:qa + nq] += delta
                    changes.append({"joint": name, "qpos_error": np.ravel(delta).tolist()})
                if e.qvel_std:
                    delta = a.rng.normal(0.0, e.qvel_std[i], nv)
                    d.qvel[va:va + nv] += delta
                    changes.append({"joint": name, "qvel_error": delta.tolist()})
        return changes

    # -- per step ----------------------------------------------------------------------------
    def prepare(self, m: mujoco.MjModel, twin_map, n_steps: int) -> None:
        """Draw everything random per step up front, so stepping does no sampling."""
        dt = m.opt.timestep
        self.n_steps = n_steps
        self.xfrc = {}  # body id -> (n_steps, 6)
        self.pushes = []
        for a in self.of("push"):
            p = a.spec
            body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, p.body)
            if body < 0:
                raise ConfigError(f"disturbance[{a.index}].body: the twin has no body {p.body!r}")
            start = draw(p.start, a.rng)
            if p.force is not None:
                force = np.asarray(p.force, dtype=float)
            else:
                mag = draw(p.magnitude, a.rng)
                if p.direction == "horizontal":
                    phi = a.rng.uniform(0.0, 2 * np.pi)
                    u = np.array([np.cos(phi), np.sin(phi), 0.0])
                elif p.direction == "sagittal":
                    phi = a.rng.uniform(0.0, 2 * np.pi)
                    u = np.array([np.cos(phi), 0.0, np.sin(phi)])
                elif p.direction == "random":
                    u = a.rng.normal(size=3)
                    u /= np.linalg.norm(u)
                else:
                    u = np.asarray(p.direction, dtype=float)
                    u /= np.linalg.norm(u)
                force = mag * u
            k0 = round(start / dt)
            k1 = k0 + max(round(p.duration / dt), 1)
            rows = self.xfrc.setdefault(body, np.zeros((n_steps, 6)))
            rows[max(k0, 0):max(min(k1, n_steps), 0)] += conventions.wrench_to_xfrc(
                force, p.torque)
            applied = max(min(k1, n_steps), 0) - max(k0, 0)
            self.pushes.append({"body": p.body, "start_s": k0 * dt, "duration_s": applied * dt,
                                "force_N": force.tolist(), "torque_Nm": list(p.torque),
                                "impulse_Ns": (force * applied * dt).tolist()})
            self.events.append((k0 * dt, "WARN", f"push on {p.body}: "
                                f"{np.round(force, 3)} N for {applied * dt:.3f} s"))
        self.qfrc = np.zeros((n_steps, m.nv))
        for a in self.of("force_noise"):
            f = a.spec
            dofs = twin_map.dof_indices(f.joints)
            if len(f.intensity) != len(dofs):
                raise ConfigError(f"disturbance[{a.index}].intensity: need one per DOF of "
                                  f"{list(f.joints)} ({len(dofs)}), got {len(f.intensity)}")
            std = np.sqrt(np.asarray(f.intensity, dtype=float) / dt)
            self.qfrc[:, dofs] += a.rng.normal(size=(n_steps, len(dofs))) * std
        nu = m.nu
        self.ctrl_noise = np.zeros((n_steps, nu))
        self.ctrl_bias = np.zeros(nu)
        self.delay = 0
        self.saturation = 1.0
        for a in self.of("actuator"):
            s = a.spec
            if s.noise_std:
                std = _per_actuator(s.noise_std, nu, a.index, "noise_std")
                self.ctrl_noise += a.rng.normal(size=(n_steps, nu)) * std
            if s.bias:
                self.ctrl_bias += _per_actuator(s.bias, nu, a.index, "bias")
            self.delay = max(self.delay, s.delay)
            self.saturation = min(self.saturation, s.saturation)

    def actuate_rows(self, cmd: np.ndarray, k0: int, k1: int, m: mujoco.MjModel) -> np.ndarray:
        """The ctrl the actuators apply at steps k0…k1−1 given every step's commanded ``cmd``
        (K × nu): the command ``delay`` steps earlier (zero before that), plus bias and noise,
        within the saturated range."""
        src = np.arange(k0, k1) - self.delay
        u = np.where((src >= 0)[:, None], cmd[np.maximum(src, 0)], 0.0)
        u = u + self.ctrl_bias + self.ctrl_noise[k0:k1]
        if self.saturation < 1.0:
            lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
            mid, half = (lo + hi) / 2, (hi - lo) / 2 * self.saturation
            limited = m.actuator_ctrllimited.astype(bool)
            u = np.where(limited, np.clip(u, mid - half, mid + half), u)
        return u


def _named(find, name: str, what: str, index: int):
    """The spec element ``find(name)`` (``MjSpec.body``, ``.geom``, ``.joint``), or a
    ``ConfigError`` naming the disturbance."""
    element = find(name)
    if element is None:
        raise ConfigError(f"disturbance[{index}].{what}: the twin has no {what} {name!r}")
    return element


def _per_actuator(values, nu: int, index: int, key: str) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.full(nu, v.item())
    if v.size != nu:
        raise ConfigError(f"disturbance[{index}].{key}: need 1 or {nu} values, got {v.size}")
    return v
