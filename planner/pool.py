"""Solves on a process pool (IPOPT's MUMPS is not thread-safe), results in submission order."""

from __future__ import annotations

import concurrent.futures as cf
from collections.abc import Callable


def solve_all(fn: Callable, work: list, jobs: int, progress=None) -> list:
    """``fn`` of each item of ``work`` on ``jobs`` processes; ``progress(done, total)``."""
    out = []
    with cf.ProcessPoolExecutor(max_workers=jobs) as pool:
        for i, result in enumerate(pool.map(fn, work), 1):
            out.append(result)
            if progress:
                progress(i, len(work))
    return out
