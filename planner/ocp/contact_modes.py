"""Contact modes: the schedule a contact-implicit solution found, and the problem on it with
each contact point held or free phase by phase (the second stage of the two-stage strategy,
thesis chapter 5).

A contact-implicit solve (``planner.ocp.complementarity``) decides when each point lands and
leaves, but only to within its relaxation σ and at its grid's nodes. Read off as a schedule —
phases of free duration, each with the set of points on the ground — it becomes a problem with
no complementarity at all: in a phase, a point that is *held* has zero gap and zero tangential
velocity at each interval's end state and pushes (λ_n ≥ 0) inside its friction cone; a point
that is *free* carries no force and stays above the ground. The time stepping stays the
contact-implicit one (its forces act as impulses over an interval, so a touchdown is the
plastic impact of the held phase's first interval), the switching times move with the phases'
durations, and the contact conditions hold exactly by construction.

A rigid body's held points are not all independent: in the plane a body on the ground has
three coordinates and at most three contact conditions (a flat capsule's two end caps fix its
height and pitch, and one horizontal position: not four conditions). Per body the held
conditions kept are its distinct normal ones (two at most; a box's corners that coincide in the
plane of motion count once) and one tangential one, the friction cone taken on the body's total
force; the conditions left out follow from those kept, and their forces are zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import casadi as ca
import numpy as np

from planner.ocp.complementarity import CONTACT_GAP, ContactPoint, _function_name
from planner.ocp.problem import Algebraic, Constraint, Guess


@dataclass(frozen=True)
class Mode:
    """One phase of a contact schedule: its duration and the points on the ground in it."""

    duration: float
    held: tuple[str, ...]


def _runs(on: np.ndarray) -> list[tuple[int, int]]:
    """The runs [a, b) of True in a boolean sequence."""
    change = np.diff(np.concatenate([[0], on.astype(int), [0]]))
    return list(zip(np.flatnonzero(change == 1), np.flatnonzero(change == -1), strict=True))


def at_least(durations: tuple[float, ...], shortest: float) -> tuple[float, ...]:
    """Phase durations lengthened to at least ``shortest`` each, the others shortened in
    proportion so that the total stays (a stance of one node, such as a foot lifted at the
    first interval, becomes a phase a problem of free durations can hold)."""
    d = np.asarray(durations, dtype=float)
    short = d < shortest
    d[~short] *= (d.sum() - short.sum() * shortest) / d[~short].sum()
    d[short] = shortest
    return tuple(float(v) for v in d)


def schedule(t: np.ndarray, gaps: np.ndarray, names: tuple[str, ...],
             min_phase: float) -> tuple[Mode, ...]:
    """The contact schedule of a time-stepping solution: node times ``t`` (N+1), each point's
    gap at each node (N+1 × points). An interval is in contact for a point whose gap at the
    interval's end is within ``CONTACT_GAP`` (its force acts over the interval, closing it);
    a point's flights shorter than ``min_phase`` join its stances; switching times of
    different points closer than ``min_phase`` become one (their mean), and none is kept
    within ``min_phase`` of either end; each phase holds the points whose stances cover its
    middle, phases holding the same points are joined, and each lasts at least
    ``min_phase``."""
    t = np.asarray(t, dtype=float)
    on = np.asarray(gaps)[1:] < CONTACT_GAP
    stances, switches = {}, []
    for j, name in enumerate(names):
        merged: list[list[int]] = []
        for a, b in _runs(on[:, j]):
            if merged and t[a] - t[merged[-1][1]] < min_phase:
                merged[-1][1] = b
            else:
                merged.append([a, b])
        stances[name] = [(t[a], t[b]) for a, b in merged]
        switches += [s for run in stances[name] for s in run]
    t0, t1 = float(t[0]), float(t[-1])
    inner = sorted(s for s in switches if t0 + min_phase <= s <= t1 - min_phase)
    clusters: list[list[float]] = []
    for s in inner:
        if clusters and s - clusters[-1][-1] < min_phase:
            clusters[-1].append(s)
        else:
            clusters.append([s])
    edges = [t0, *(float(np.mean(c)) for c in clusters), t1]
    modes: list[list] = []
    for a, b in pairwise(edges):
        mid = (a + b) / 2
        held = tuple(n for n in names if any(lo <= mid <= hi for lo, hi in stances[n]))
        if modes and modes[-1][1] == held:
            modes[-1][0] += b - a
        else:
            modes.append([b - a, held])
    durations = at_least(tuple(d for d, _ in modes), min_phase)
    return tuple(Mode(d, held) for d, (_, held) in zip(durations, modes, strict=True))


def _normal_rows(contacts: tuple[ContactPoint, ...], nx: int) -> np.ndarray:
    """Each point's gap gradient at one generic state (seeded): two points whose gradients
    agree there coincide in the plane of motion."""
    x = ca.SX.sym("x", nx)
    rows = ca.Function("rows", [x], [ca.vertcat(*[ca.jacobian(c.gap(x), x)
                                                  for c in contacts])])
    state = np.random.default_rng(0).uniform(-0.5, 0.5, nx)
    return np.asarray(rows(state))


def held_conditions(contacts: tuple[ContactPoint, ...], held: tuple[str, ...],
                    nx: int) -> tuple[set[str], set[str]]:
    """Of the points ``held`` on the ground, those whose normal condition (zero gap) and those
    whose tangential one (no sliding) a phase imposes: per body its distinct normal ones, two
    at most, and one tangential one (``contacts`` a point's ``body``; a point without one is
    its own body)."""
    rows = _normal_rows(contacts, nx)
    normal, tangential, bodies = set(), set(), {}
    for i, c in enumerate(contacts):
        if c.name in held:
            bodies.setdefault(c.body or c.name, []).append(i)
    for members in bodies.values():
        kept: list[int] = []
        for i in members:
            scale = max(np.abs(rows[i]).max(), 1e-12)
            if len(kept) < 2 and all(np.abs(rows[i] - rows[k]).max() > 1e-9 * scale
                                     for k in kept):
                kept.append(i)
        normal |= {contacts[i].name for i in kept}
        tangential.add(contacts[members[0]].name)
    return normal, tangential


def phase_parts(contacts: tuple[ContactPoint, ...], held: tuple[str, ...], nx: int,
                nz: int, min_push: float = 0.0
                ) -> tuple[tuple[Algebraic, ...], tuple[Constraint, ...]]:
    """A phase's contact variables (the sticking layout (λ_n, λ_t) of every point, as the
    contact-implicit problem's, those it does not impose fixed at zero) and its constraints,
    held at each interval's end state: the held conditions (``held_conditions``) equal to
    zero, each held body's total force inside its friction cone and its normal force at
    least ``min_push`` (N: a body held on the ground with no force on it grazes it, and the
    least push keeps a schedule's stance one that presses), every free point's gap ≥ 0."""
    if any(c.law != "sticking" for c in contacts):
        raise ValueError("a contact schedule's stances stick: the contacts' law must be "
                         "'sticking'")
    normal, tangential = held_conditions(contacts, held, nx)
    algebraic = tuple(Algebraic(f"{c.name}.contact", 2,
                                np.array([0.0, -np.inf if c.name in tangential else 0.0]),
                                np.array([np.inf if c.name in normal else 0.0,
                                          np.inf if c.name in tangential else 0.0]),
                                np.array([c.force_guess if c.name in normal else 0.0, 0.0]))
                      for c in contacts)
    x, z = ca.SX.sym("x", nx), ca.SX.sym("z", nz)
    index = {c.name: 2 * i for i, c in enumerate(contacts)}
    out = []
    equal = [c.gap(x) for c in contacts if c.name in normal] + \
            [c.tangential_velocity(x) for c in contacts if c.name in tangential]
    if equal:
        out.append(Constraint("held", ca.Function("held", [x], [ca.vertcat(*equal)], ["x"],
                                                  ["c"]),
                              np.zeros(len(equal)), np.zeros(len(equal)), nodes="end"))
    bodies: dict[str, list[ContactPoint]] = {}
    for c in contacts:
        if c.name in held:
            bodies.setdefault(c.body or c.name, []).append(c)
    for body, members in bodies.items():
        n = sum(z[index[c.name]] for c in members)
        t = sum(z[index[c.name] + 1] for c in members)
        mu = min(c.friction for c in members)
        out.append(Constraint(f"{body}.cone", ca.Function(
            _function_name(f"{body}_cone"), [z], [ca.vertcat(mu * n - t, mu * n + t, n)],
            ["z"], ["c"]), np.array([0.0, 0.0, min_push]), np.full(3, np.inf), nodes="end"))
    free = [c.gap(x) for c in contacts if c.name not in held]
    if free:
        out.append(Constraint("clearance", ca.Function("clearance", [x], [ca.vertcat(*free)],
                                                       ["x"], ["gap"]),
                              np.zeros(len(free)), np.full(len(free), np.inf), nodes="end"))
    return algebraic, tuple(out)


def phase_names(modes: tuple[Mode, ...]) -> list[str]:
    """``phase_0``, ``phase_1``, …: the phases of a schedule."""
    return [f"phase_{i}" for i in range(len(modes))]


def phase_intervals(modes: tuple[Mode, ...], intervals: int) -> list[int]:
    """Each phase's share of ``intervals`` by its duration (at least two each)."""
    total = sum(m.duration for m in modes)
    return [max(2, round(intervals * m.duration / total)) for m in modes]


def guess_from(segment, t0: float, duration: float, intervals: int) -> Guess:
    """A phase's guess from a solution on another grid (``segment``: node times, states,
    controls, algebraic variables): its states at the phase's node times (linear between the
    solution's nodes), its controls and algebraic variables those of the solution's interval
    under each of the phase's interval midpoints."""
    t = t0 + np.linspace(0.0, duration, intervals + 1)
    X = np.column_stack([np.interp(t, segment.t, segment.states[:, i])
                         for i in range(segment.states.shape[1])])
    mid = (t[:-1] + t[1:]) / 2
    idx = np.clip(np.searchsorted(segment.t, mid) - 1, 0, len(segment.controls) - 1)
    Z = segment.algebraic[idx] if segment.algebraic is not None and segment.algebraic.size \
        else None
    return Guess(X, segment.controls[idx], duration, Z)
