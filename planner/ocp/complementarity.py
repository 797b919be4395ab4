"""Contact-implicit planning: contact forces as decision variables, tied to the gaps by relaxed
complementarity; no contact schedule given.

Per contact point and interval, the contact's algebraic variables hold over the interval (a
time-stepping scheme: under ``semi_implicit_euler`` they act as an impulse on the step's end
velocity, so a gap that closes closes plastically) and are tied to the interval's end state
x_{k+1}. Two friction laws:

- ``sticking`` (a contact point that does not slip while it pushes):
  z = (λ_n, λ_t), λ_n ≥ 0, |λ_t| ≤ μ λ_n, and

      gap ≥ 0,   λ_n · gap ≤ σ,   |λ_n · v_t| ≤ σ.

- ``coulomb`` (maximum dissipation: the point may slide; Stewart and Trinkle 1996, Posa,
  Cantu and Tedrake 2014): z = (λ_n, λ⁺, λ⁻, γ) ≥ 0, λ_t = λ⁺ − λ⁻, γ the sliding speed, and

      gap ≥ 0,                       λ_n · gap ≤ σ        (no force across an open gap)
      ψ⁺ = γ + v_t ≥ 0,              λ⁺ · ψ⁺ ≤ σ
      ψ⁻ = γ − v_t ≥ 0,              λ⁻ · ψ⁻ ≤ σ          (friction opposes sliding)
      c = μ λ_n − λ⁺ − λ⁻ ≥ 0,       γ · c ≤ σ            (sliding only on the cone's edge)

At σ = 0 these are exact complementarity conditions; σ > 0 is Scholtes' relaxation, each
product at most σ. σ is an NLP parameter, so a homotopy drives it down without rebuilding the
NLP. The residual of a solution is its largest product (in absolute value).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from planner.ocp.problem import Algebraic, Constraint

# a node whose point is within this of the ground is in contact when a solution's schedule is
# read (chosen: 1 mm, well above the gap a converged solve leaves under a resting point, 1e-9 m
# and less, and below any lift a hop makes)
CONTACT_GAP = 1e-3
PRODUCTS = {"coulomb": ("normal·gap", "tangential_plus·(slide+v_t)",
                       "tangential_minus·(slide−v_t)", "slide·cone"),
            "sticking": ("normal·gap", "normal·v_t")}
SIZE = {"coulomb": 4, "sticking": 2}


@dataclass(frozen=True)
class ContactPoint:
    """A point that may touch the ground: its gap (x → metres, ≥ 0) and its velocity along the
    ground's tangent (x → m/s), its friction coefficient, and a guess of the normal force;
    ``geom``, the twin's geom the point belongs to where that is not its own name (a capsule's
    two end caps are two points of one geom), and ``body``, the body that carries it."""

    name: str
    gap: ca.Function
    tangential_velocity: ca.Function
    friction: float
    force_guess: float = 0.0
    law: Literal["sticking", "coulomb"] = "coulomb"
    geom: str = ""
    body: str = ""  # the rigid body it is a point of, where known

    @property
    def size(self) -> int:
        return SIZE[self.law]


def algebraic(contacts: tuple[ContactPoint, ...]) -> tuple[Algebraic, ...]:
    """The per-interval variables of every contact: (λ_n, λ_t) sticking, (λ_n, λ⁺, λ⁻, γ)
    under Coulomb's law."""
    out = []
    for c in contacts:
        if c.law == "sticking":
            out.append(Algebraic(f"{c.name}.contact", 2, np.array([0.0, -np.inf]), np.inf,
                                 np.array([c.force_guess, 0.0])))
        else:
            out.append(Algebraic(f"{c.name}.contact", 4, 0.0, np.inf,
                                 np.array([c.force_guess, 0.0, 0.0, 0.0])))
    return tuple(out)


def _offsets(contacts, offset: int) -> list[int]:
    out = []
    for c in contacts:
        out.append(offset)
        offset += c.size
    return out


def forces(z, contacts: tuple[ContactPoint, ...], offset: int = 0) -> list[tuple]:
    """(λ_t, λ_n) of each contact from the stacked algebraic variables ``z`` (its contacts'
    variables from ``offset`` on)."""
    out = []
    for c, base in zip(contacts, _offsets(contacts, offset), strict=True):
        if c.law == "sticking":
            out.append((z[base + 1], z[base]))
        else:
            out.append((z[base + 1] - z[base + 2], z[base]))
    return out


def _factors(x, z, contact: ContactPoint, base: int):
    """The complementarity pairs (a, b) of a contact; under ``sticking`` the second pair's b
    (v_t) is not sign-constrained."""
    vt = contact.tangential_velocity(x)
    n = z[base]
    if contact.law == "sticking":
        return ((n, contact.gap(x)), (n, vt))
    tp, tm, s = (z[base + j] for j in range(1, 4))
    return ((n, contact.gap(x)), (tp, s + vt), (tm, s - vt),
            (s, contact.friction * n - tp - tm))


def _function_name(text: str) -> str:
    """``text`` as a CasADi function name: letters, digits and single underscores, a letter
    first (a contact's name may hold brackets: a capsule's end cap ``foot[0]``)."""
    out = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]", "_", text)).strip("_")
    return out if out[:1].isalpha() else f"c_{out}"


def constraints(contacts: tuple[ContactPoint, ...], nx: int, nz: int, n_params: int,
                sigma_index: int, offset: int = 0) -> tuple[Constraint, ...]:
    """Per contact: its factors ≥ 0 and its products ≤ σ (σ = p[sigma_index]), held at each
    interval's end state under the interval's forces; sticking, the friction cone too."""
    x, z, p = ca.SX.sym("x", nx), ca.SX.sym("z", nz), ca.SX.sym("p", n_params)
    sigma = p[sigma_index]
    out = []
    for c, base in zip(contacts, _offsets(contacts, offset), strict=True):
        pairs = _factors(x, z, c, base)
        products = ca.vertcat(*[a * b for a, b in pairs])
        if c.law == "sticking":
            n, t = z[base], z[base + 1]
            factors = ca.vertcat(pairs[0][1], c.friction * n - t, c.friction * n + t)
            relaxed = ca.vertcat(products[0] - sigma, products[1] - sigma, products[1] + sigma)
            lo, hi = np.array([-np.inf, -np.inf, 0.0]), np.array([0.0, 0.0, np.inf])
        else:
            factors = ca.vertcat(*[b for _, b in pairs])
            relaxed = products - sigma
            lo, hi = np.full(4, -np.inf), np.zeros(4)
        k = factors.shape[0]
        out.append(Constraint(f"{c.name}.factors", ca.Function(
            _function_name(f"{c.name}_factors"), [x, z], [factors], ["x", "z"], ["factors"]),
            np.zeros(k), np.full(k, np.inf), nodes="end"))
        out.append(Constraint(f"{c.name}.complementarity", ca.Function(
            _function_name(f"{c.name}_complementarity"), [x, z, p], [relaxed],
            ["x", "z", "p"], ["products"]),
            lo, hi, nodes="end"))
    return tuple(out)


def residuals(states: np.ndarray, algebraic_values: np.ndarray,
              contacts: tuple[ContactPoint, ...], offset: int = 0) -> dict:
    """Each product's largest magnitude over the intervals (its end state, its forces), per
    contact and over all: the solution's complementarity residual. ``states`` N+1 × nx,
    ``algebraic_values`` N × nz. A factor's violation of its sign (within the solver's
    tolerance) counts as zero."""
    nx, nz = states.shape[1], algebraic_values.shape[1]
    x, z = ca.SX.sym("x", nx), ca.SX.sym("z", nz)
    out, worst = {}, 0.0
    for c, base in zip(contacts, _offsets(contacts, offset), strict=True):
        pairs = _factors(x, z, c, base)
        signed = c.law == "sticking"
        fn = ca.Function("products", [x, z], [ca.vertcat(*[
            ca.fmax(a, 0) * (ca.fabs(b) if signed and i == 1 else ca.fmax(b, 0))
            for i, (a, b) in enumerate(pairs)])])
        values = np.asarray(fn.map(len(algebraic_values))(states[1:].T, algebraic_values.T))
        per = {name: float(values[j].max(initial=0.0))
               for j, name in enumerate(PRODUCTS[c.law])}
        out[c.name] = per
        worst = max(worst, *per.values())
    return {"max": worst, "contacts": out}


def stances(t: np.ndarray, gaps: np.ndarray, min_phase: float) -> list[tuple[float, float]]:
    """The stance intervals [(touchdown, lift-off), …] of node times ``t`` and the point's gap
    at each node: runs of nodes within ``CONTACT_GAP`` of the ground; a flight shorter than
    ``min_phase`` joins its two stances."""
    contact = gaps < CONTACT_GAP
    runs, start = [], None
    for k, c in enumerate(contact):
        if c and start is None:
            start = k
        if not c and start is not None:
            runs.append([t[start], t[k - 1]])
            start = None
    if start is not None:
        runs.append([t[start], t[-1]])
    merged = []
    for run in runs:
        if merged and run[0] - merged[-1][1] < min_phase:
            merged[-1][1] = run[1]
        else:
            merged.append(run)
    return [tuple(r) for r in merged]


def union(runs: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Overlapping or touching intervals merged, in order."""
    out: list[list[float]] = []
    for a, b in sorted(runs):
        if out and a <= out[-1][1] + 1e-12:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]


def stances_by_geom(contacts: dict) -> dict[str, list[tuple[float, float]]]:
    """Per geom the stances of its points in a ``report``'s ``contacts`` (a capsule's two caps
    touch as one geom)."""
    by_geom: dict[str, list] = {}
    for name, c in contacts.items():
        by_geom.setdefault(c.get("geom", name), []).extend(tuple(s) for s in c["stances"])
    return {geom: union(runs) for geom, runs in by_geom.items()}


def report(contacts: tuple[ContactPoint, ...], segment, min_phase: float = 0.0) -> dict:
    """A contact-implicit solution's contacts: its complementarity residual (the largest
    product, per product too), and per contact the stances it found (touchdown and lift-off
    times, ``stances``) and the force on each interval (tangential, normal)."""
    res = residuals(segment.states, segment.algebraic, contacts)
    out = {"residual": res["max"], "products": res["contacts"], "contacts": {}}
    n = len(segment.states)
    lam = forces(segment.algebraic.T, contacts)
    for c, (lam_t, lam_n) in zip(contacts, lam, strict=True):
        gaps = np.asarray(c.gap.map(n)(segment.states.T)).ravel()
        out["contacts"][c.name] = {
            "stances": [list(s) for s in stances(segment.t, gaps, min_phase)],
            "tangential_force": np.asarray(lam_t).ravel().tolist(),
            "normal_force": np.asarray(lam_n).ravel().tolist(), "min_gap": float(gaps.min()),
            "geom": c.geom or c.name}
    return out
