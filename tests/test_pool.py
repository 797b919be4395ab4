"""The solve pool: results in submission order, and workers that share the cores."""

import ctypes
import os
from pathlib import Path

import casadi as ca

from planner.pool import solve_all

OPENBLAS = Path(ca.__file__).parent / "libcasadi-tp-openblas.so.0"


def _blas_threads_after_an_ipopt_solve(_):
    x = ca.SX.sym("x")
    solver = ca.nlpsol("s", "ipopt", {"x": x, "f": (x - 1) ** 2},
                       {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"})
    solver(x0=0)
    return ctypes.CDLL(str(OPENBLAS)).openblas_get_num_threads()


def test_pool_results_come_in_submission_order():
    assert solve_all(abs, [-3, 2, -1, 0], jobs=2) == [3, 2, 1, 0]


def test_workers_blas_threads_share_the_cores_instead_of_oversubscribing_them(monkeypatch):
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    cores = len(os.sched_getaffinity(0))
    assert solve_all(_blas_threads_after_an_ipopt_solve, [0, 1], jobs=cores) == [1, 1]
    assert solve_all(_blas_threads_after_an_ipopt_solve, [0], jobs=1) == [cores]


def test_a_users_blas_threads_are_left_as_set(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")
    assert solve_all(_blas_threads_after_an_ipopt_solve, [0, 1], jobs=1) == [1, 1]
