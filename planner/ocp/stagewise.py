"""The stage-wise order of an NLP: the form a structure-exploiting solver (FATROP) reads.

A stage is a node of the grid: its states, and the controls and algebraic variables held over
the interval that follows (``NLP.variable(..., stage=…)``). In
stage-wise order the variables run stage by stage, and each stage's constraints are its path
constraints (rows on that stage's variables alone) followed by its gap-closing constraints
(equality rows on this stage and one state of the next, written x_{k+1} − F(x_k, u_k): a row
built as F − x_{k+1} has its sign turned). Which rows are which is read from the constraint
Jacobian's sparsity and its value at the guess, so any transcription whose variables carry
stages can be ordered; an NLP with a variable of no stage (a free duration shared by all its
intervals) or with a row that couples non-neighbouring stages (periodicity, first to last) is
refused, naming it; a multiple-shooting transcription in carried form has neither.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from planner.ocp.nlp import NLP


class NotStagewise(ValueError):
    """The NLP has no stage-wise form; the message names the variable or row in the way."""


@dataclass(frozen=True)
class StageOrder:
    """Stage-wise variable i is the NLP's variable ``x[i]``; stage-wise row j is the NLP's row
    ``g[j]`` times ``sign[j]``."""

    x: np.ndarray
    g: np.ndarray
    sign: np.ndarray
    stages: int
    nx: np.ndarray  # per stage: its states, its controls, its path rows
    nu: np.ndarray
    ng: np.ndarray

    def structure(self) -> dict:
        """FATROP's options for this structure, given rather than detected: a collocation
        interval's equations would read as gaps to its detection."""
        return {"structure_detection": "manual", "N": self.stages - 1,
                "nx": self.nx.tolist(), "nu": self.nu.tolist(), "ng": self.ng.tolist()}

    def bounds(self, lbg: np.ndarray, ubg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The NLP's constraint bounds in stage-wise order (a turned row's bounds swapped)."""
        lo, hi = lbg[self.g], ubg[self.g]
        flip = self.sign < 0
        return np.where(flip, -hi, lo), np.where(flip, -lo, hi)


def _variable_stages(nlp: NLP) -> tuple[np.ndarray, np.ndarray]:
    """Per NLP variable: its stage and the index of its block."""
    stage = np.full(nlp.x.shape[0], -1)
    block = np.zeros(nlp.x.shape[0], int)
    for i, (name, *_) in enumerate(nlp.variables):
        b = nlp._x_blocks[name]
        block[b.start:b.start + b.size] = i
        if name not in nlp.stages:
            if b.size:
                raise NotStagewise(f"variable {name!r} is no stage's state or control: "
                                   "the transcription assigns it to no stage")
            continue
        first, per = nlp.stages[name]
        stage[b.start:b.start + b.size] = np.repeat(first + np.arange(b.cols) // per, b.rows)
    return stage, block


def stage_order(nlp: NLP) -> StageOrder:
    """The stage-wise order of ``nlp``'s variables and constraints, or ``NotStagewise``."""
    stage, block = _variable_stages(nlp)
    n = stage.size
    jac = ca.Function("constraint_jacobian", [nlp.x, nlp.p], [ca.jacobian(nlp.g, nlp.x)])
    rows, cols = (np.asarray(a) for a in jac.sparsity_out(0).get_triplet())
    ng = nlp.g.shape[0]
    lo = np.full(ng, np.iinfo(int).max)
    hi = np.full(ng, -1)
    np.minimum.at(lo, rows, stage[cols])
    np.maximum.at(hi, rows, stage[cols])
    lo[hi < 0] = 0  # a row on no variable: a path row of the first stage
    hi[hi < 0] = 0
    lbg, ubg = nlp.lbg, nlp.ubg
    kind = np.ones(ng, int)  # 1 path, 0 gap: a stage's gap rows lead its rows
    sign = np.ones(ng)
    later = np.full(ng, -1)  # a gap row's state of the next stage
    for r in np.flatnonzero(hi - lo > 1)[:1]:
        raise NotStagewise(f"constraint {nlp.describe_row(int(r))} couples stages {lo[r]} and "
                           f"{hi[r]}")
    J = ca.DM(jac(nlp.x0, nlp.p0))
    for r in np.flatnonzero(hi - lo == 1):
        next_ = cols[(rows == r) & (stage[cols] == hi[r])]
        coefficient = float(J[int(r), int(next_[0])]) if next_.size == 1 else 0.0
        if next_.size != 1 or lbg[r] != ubg[r] or abs(abs(coefficient) - 1.0) > 1e-12:
            raise NotStagewise(f"constraint {nlp.describe_row(int(r))} couples stages {lo[r]} "
                               f"and {hi[r]} but is not a gap x_(k+1) − F(x_k, u_k) = 0")
        kind[r], sign[r], later[r] = 0, np.sign(coefficient), next_[0]
    # a block is a state when a gap lands on it: its variables lead each stage, the controls
    # (and algebraic and collocation variables) follow
    state_blocks = np.unique(block[later[later >= 0]])
    is_state = np.isin(block, state_blocks)
    x_order = np.lexsort((np.arange(n), block, ~is_state, stage))
    stages = int(stage.max()) + 1 if n else 0
    position = np.empty(n, int)
    position[x_order] = np.arange(n)
    reached = np.zeros(n, int)
    np.add.at(reached, later[later >= 0], 1)
    for i in np.flatnonzero(is_state & (stage > 0) & (reached != 1))[:1]:
        raise NotStagewise(f"state {nlp.describe_variable(int(i))} is reached by "
                           f"{reached[i]} gap rows, not one")
    # a stage's gap rows in the order of the next stage's states they land on
    g_order = np.lexsort((np.where(later >= 0, position[np.maximum(later, 0)], 0),
                          np.arange(ng) * kind, kind, lo))
    per_stage = np.bincount(stage, minlength=stages)
    nx = np.bincount(stage[is_state], minlength=stages)
    ngs = np.bincount(lo[kind == 1], minlength=stages)
    return StageOrder(x_order, g_order, sign[g_order], stages, nx, per_stage - nx, ngs)
