"""One implementation, two backends.

Every operation of the math layer is written once as a *kernel* in CasADi operations. Called with
CasADi symbols (SX, MX) or DM, the kernel runs directly and returns expressions. Called with numpy
arrays or floats, the kernel is traced once per input shape into a named ``casadi.Function``, which
is then evaluated and its outputs returned as numpy arrays: column vectors as 1-D arrays, 1x1 as
float, matrices as 2-D arrays.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import casadi as ca
import numpy as np

Symbolic = (ca.SX, ca.MX, ca.DM)


def is_symbolic(*args) -> bool:
    """True when any argument is a CasADi matrix (SX, MX or DM)."""
    return any(isinstance(a, Symbolic) for a in args)


def to_numpy(value) -> np.ndarray | float:
    """A DM as numpy: (n, 1) -> (n,), (1, 1) -> float, (n, m) -> (n, m)."""
    a = np.array(value.full() if isinstance(value, ca.DM) else value, dtype=float)
    if a.shape == (1, 1):
        return float(a[0, 0])
    if a.ndim == 2 and a.shape[1] == 1:
        return a[:, 0]
    return a


def _as_casadi(a):
    """Numpy values to DM so that CasADi operators never meet numpy broadcasting."""
    if isinstance(a, Symbolic):
        return a
    return ca.DM(np.asarray(a, dtype=float))


def dual(*inputs: str, outputs: tuple[str, ...] = ("out",)) -> Callable:
    """Make a CasADi kernel callable on numpy as well as on CasADi arguments.

    ``inputs`` names the arguments and ``outputs`` the results of the traced ``casadi.Function``,
    which is named after the kernel.
    """

    def decorate(kernel: Callable) -> Callable:
        traced: dict[tuple, ca.Function] = {}

        def function_for(shapes: tuple) -> ca.Function:
            if shapes not in traced:
                syms = [ca.SX.sym(n, *(s if len(s) == 2 else (s[0] if s else 1, 1)))
                        for n, s in zip(inputs, shapes, strict=True)]
                out = kernel(*syms)
                out = out if isinstance(out, tuple) else (out,)
                traced[shapes] = ca.Function(kernel.__name__, syms, list(out),
                                             list(inputs), list(outputs))
            return traced[shapes]

        @functools.wraps(kernel)
        def wrapper(*args):
            if is_symbolic(*args):
                return kernel(*[_as_casadi(a) for a in args])
            arrays = [np.asarray(a, dtype=float) for a in args]
            f = function_for(tuple(a.shape for a in arrays))
            res = f(*arrays)
            if isinstance(res, tuple | list):
                return tuple(to_numpy(r) for r in res)
            return to_numpy(res)

        wrapper.function_for = function_for
        return wrapper

    return decorate
