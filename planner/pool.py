"""Solves on a process pool (IPOPT's MUMPS is not thread-safe), results in submission order.

The workers share the cores: each one's BLAS (casadi's OpenBLAS, which MUMPS calls) gets its
share of them instead of a thread per core. Two workers on two cores with two BLAS threads
each spend much of their time in the kernel, yielding to each other's threads (figures:
docs/planning.md). A user's ``OPENBLAS_NUM_THREADS`` is left as set.
"""

from __future__ import annotations

import concurrent.futures as cf
import ctypes
import os
from collections.abc import Callable
from pathlib import Path


def cores() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0))


def _share_cores(threads: int) -> None:
    os.environ["OPENBLAS_NUM_THREADS"] = str(threads)  # for a BLAS not loaded yet
    import casadi

    blas = Path(casadi.__file__).parent / "libcasadi-tp-openblas.so.0"
    if blas.exists():  # one loaded already (before the fork) reads no environment
        ctypes.CDLL(str(blas)).openblas_set_num_threads(threads)


def solve_all(fn: Callable, work: list, jobs: int, progress=None) -> list:
    """``fn`` of each item of ``work`` on ``jobs`` processes; ``progress(done, total)``."""
    share = {} if "OPENBLAS_NUM_THREADS" in os.environ else {
        "initializer": _share_cores, "initargs": (max(1, cores() // jobs),)}
    out = []
    with cf.ProcessPoolExecutor(max_workers=jobs, **share) as pool:
        for i, result in enumerate(pool.map(fn, work), 1):
            out.append(result)
            if progress:
                progress(i, len(work))
    return out
