"""The solve pool: results in submission order, and workers that share the cores."""

import ctypes
import os
import subprocess
import sys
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


def test_a_users_blas_threads_are_left_as_set():
    """Set in the environment the process started with, as a user sets it (the BLAS of this
    process may be loaded already, and reads no environment any more)."""
    code = ("from planner.pool import solve_all; "
            "from tests.test_pool import _blas_threads_after_an_ipopt_solve as f; "
            "print(solve_all(f, [0, 1], jobs=1))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=Path(__file__).resolve().parents[1],
                          env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    assert done.returncode == 0, done.stderr
    assert done.stdout.split("\n")[-2] == "[1, 1]"
