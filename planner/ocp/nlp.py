"""An NLP assembled from named blocks of variables and constraints.

Each constraint block keeps its name and shape, so a row of the stacked constraint vector (for
example one CasADi or IPOPT reports as violated) can be named: ``dyn_gap[12] row 3``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np


@dataclass
class Block:
    name: str
    start: int
    rows: int  # rows per column
    cols: int

    @property
    def size(self) -> int:
        return self.rows * self.cols


def _full(value, shape) -> np.ndarray:
    """``value`` broadcast to ``shape``; a 1-D value of ``shape[0]`` entries fills each column."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 1 and a.shape[0] == shape[0]:
        a = a[:, None]
    return np.broadcast_to(a, shape).copy()


@dataclass
class NLP:
    """Variables, bounds, guess, objective and constraints, ready for ``casadi.nlpsol``."""

    variables: list[tuple[str, ca.MX, np.ndarray, np.ndarray, np.ndarray]] = field(
        default_factory=list)
    constraints: list[tuple[Block, ca.MX, np.ndarray, np.ndarray]] = field(default_factory=list)
    objective: ca.MX = field(default_factory=lambda: ca.MX(0))
    parameters: list[tuple[str, ca.MX, np.ndarray]] = field(default_factory=list)
    _g_rows: int = 0
    _x_rows: int = 0
    _x_blocks: dict[str, Block] = field(default_factory=dict)
    # per variable block: the stage (node) of its first column and its columns per stage,
    # column k at stage + k // per; blocks without one (a free duration, a covariance) belong
    # to no stage
    stages: dict[str, tuple[int, int]] = field(default_factory=dict)

    def parameter(self, name: str, value) -> ca.MX:
        """An NLP parameter of ``value``'s size: fixed in a solve, changed without rebuilding
        the NLP (``set_parameter``)."""
        value = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
        p = ca.MX.sym(name, len(value))
        self.parameters.append((name, p, value))
        return p

    def set_parameter(self, name: str, value) -> None:
        i = [q[0] for q in self.parameters].index(name)
        n, p, old = self.parameters[i]
        value = np.asarray(value, dtype=float).ravel()
        if value.shape != old.shape:
            raise ValueError(f"parameter {name!r}: {old.size} values, got {value.size}")
        self.parameters[i] = (n, p, value)

    @property
    def p(self) -> ca.MX:
        return ca.vertcat(*[q[1] for q in self.parameters]) if self.parameters else \
            ca.MX(0, 1)

    @property
    def p0(self) -> np.ndarray:
        return np.concatenate([q[2] for q in self.parameters]) if self.parameters else \
            np.zeros(0)

    def variable(self, name: str, rows: int, cols: int = 1, lb=-np.inf, ub=np.inf,
                 guess=0.0, stage: int | None = None, per_stage: int = 1) -> ca.MX:
        """A ``rows × cols`` decision variable; bounds and guess broadcast to that shape.
        ``stage``: the stage of its first column, column k at stage + k // ``per_stage``
        (``planner.ocp.stagewise``; a collocation state's d columns share their interval's)."""
        v = ca.MX.sym(name, rows, cols)
        if stage is not None:
            self.stages[name] = (stage, per_stage)
        shape = (rows, cols)
        self.variables.append((name, v, _full(lb, shape), _full(ub, shape), _full(guess, shape)))
        self._x_blocks[name] = Block(name, self._x_rows, rows, cols)
        self._x_rows += rows * cols
        return v

    def constrain(self, name: str, expr: ca.MX, lb=0.0, ub=0.0) -> None:
        """lb ≤ expr ≤ ub, element-wise; ``expr`` is rows × cols, column k named ``name[k]``."""
        rows, cols = expr.shape
        block = Block(name, self._g_rows, rows, cols)
        self.constraints.append((block, ca.vec(expr), _full(lb, (rows, cols)).ravel("F"),
                                 _full(ub, (rows, cols)).ravel("F")))
        self._g_rows += rows * cols

    def minimize(self, expr) -> None:
        self.objective = self.objective + expr

    def set_guess(self, name: str, value) -> None:
        i = [v[0] for v in self.variables].index(name)
        n, v, lb, ub, _ = self.variables[i]
        self.variables[i] = (n, v, lb, ub, _full(value, lb.shape))

    @property
    def x(self) -> ca.MX:
        return ca.vertcat(*[ca.vec(v[1]) for v in self.variables])

    @property
    def g(self) -> ca.MX:
        return ca.vertcat(*[c[1] for c in self.constraints]) if self.constraints else ca.MX(0, 1)

    def _stack(self, k: int) -> np.ndarray:
        return np.concatenate([v[k].ravel("F") for v in self.variables])

    @property
    def lbx(self) -> np.ndarray:
        return self._stack(2)

    @property
    def ubx(self) -> np.ndarray:
        return self._stack(3)

    @property
    def x0(self) -> np.ndarray:
        return self._stack(4)

    @property
    def lbg(self) -> np.ndarray:
        return np.concatenate([c[2] for c in self.constraints]) if self.constraints else \
            np.zeros(0)

    @property
    def ubg(self) -> np.ndarray:
        return np.concatenate([c[3] for c in self.constraints]) if self.constraints else \
            np.zeros(0)

    def value(self, name: str, w: np.ndarray) -> np.ndarray:
        """The named variable's value in a stacked solution vector ``w`` (rows × cols)."""
        b = self._x_blocks[name]
        return np.asarray(w[b.start:b.start + b.size]).reshape((b.rows, b.cols), order="F")

    def describe_row(self, row: int) -> str:
        """``name[col] row r`` for a row of the stacked constraints."""
        for block, *_ in self.constraints:
            if block.start <= row < block.start + block.size:
                col, r = divmod(row - block.start, block.rows)
                return f"{block.name}[{col}] row {r}" if block.cols > 1 else \
                    f"{block.name} row {r}"
        raise IndexError(row)

    def describe_variable(self, index: int) -> str:
        """``name[col] row r`` for an entry of the stacked variables."""
        for name, block in self._x_blocks.items():
            if block.start <= index < block.start + block.size:
                col, r = divmod(index - block.start, block.rows)
                return f"{name}[{col}] row {r}" if block.cols > 1 else f"{name} row {r}"
        raise IndexError(index)

    def violation(self, g: np.ndarray) -> tuple[float, str]:
        """The largest bound violation of constraint values ``g`` and the row it occurs in."""
        lbg, ubg = self.lbg, self.ubg
        v = np.maximum(np.maximum(lbg - g, g - ubg), 0.0)
        if v.size == 0:
            return 0.0, ""
        i = int(np.argmax(v))
        return float(v[i]), self.describe_row(i)
