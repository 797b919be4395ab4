"""Forward dynamics of the branching fixture: CasADi interpreted and compiled vs mj_forward.

All three evaluate the same random states in the same run. CasADi evaluates a batch through
``Function.map`` with the states already held as CasADi matrices (numpy→DM conversion is
excluded: it costs more than the dynamics). MuJoCo is timed twice: ``mj_forward`` alone on a
loaded state (its floor), and loading each state into ``MjData`` then ``mj_forward``. Figures are
medians over repeats, per state, in microseconds; ratios are against the mj_forward floor.

    python benchmarks/dynamics_eval.py [--states 1000] [--repeats 15]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from planner.codegen import compiled  # noqa: E402
from planner.multibody import load_mjcf  # noqa: E402
from tests.multibody.states import random_state, unconstrained  # noqa: E402

FIXTURE = ROOT / "tests" / "multibody" / "fixtures" / "branching_tree.xml"


def per_state_us(fn, n_states: int, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) / n_states * 1e6)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()

    m = unconstrained(mujoco.MjModel.from_xml_path(str(FIXTURE)))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    states = [random_state(m, rng) for _ in range(args.states)]
    Q, V, U = (ca.DM(np.array([s[k] for s in states]).T) for k in range(3))

    os.environ["TWINPLAN_CACHE"] = tempfile.mkdtemp(prefix="twinplan-bench-")  # a real build
    tree = load_mjcf(FIXTURE)
    fd = tree.dynamics.forward_dynamics
    t0 = time.perf_counter()
    fd_compiled = compiled(fd.map(args.states))
    compile_s = time.perf_counter() - t0
    fd_interpreted = fd.map(args.states)

    # the three agree before anything is timed
    a_int = np.array(fd_interpreted(Q, V, U))
    a_cmp = np.array(fd_compiled(Q, V, U))
    a_mj = []
    for q, v, u in states:
        d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, v, u
        mujoco.mj_forward(m, d)
        a_mj.append(d.qacc.copy())
    a_mj = np.array(a_mj).T
    max_err = float(max(np.abs(a_int - a_mj).max(), np.abs(a_cmp - a_mj).max()))

    def mujoco_load_and_forward():
        for q, v, u in states:
            d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, v, u
            mujoco.mj_forward(m, d)

    def mujoco_forward_only():
        for _ in range(args.states):
            mujoco.mj_forward(m, d)

    res = {
        "benchmark": "dynamics_eval",
        "fixture": FIXTURE.name, "nq": m.nq, "nv": m.nv, "states": args.states,
        "repeats": args.repeats,
        "casadi_instructions": fd.n_instructions(),
        "compile_s": round(compile_s, 2),
        "max_abs_diff_vs_mujoco": max_err,
        "us_per_state": {
            "casadi_interpreted": per_state_us(lambda: fd_interpreted(Q, V, U), args.states,
                                               args.repeats),
            "casadi_compiled": per_state_us(lambda: fd_compiled(Q, V, U), args.states,
                                            args.repeats),
            "mj_forward": per_state_us(mujoco_forward_only, args.states, args.repeats),
            "mj_forward_with_state_load": per_state_us(mujoco_load_and_forward, args.states,
                                                       args.repeats),
        },
        "versions": {"casadi": ca.__version__, "mujoco": mujoco.__version__,
                     "python": platform.python_version(), "machine": platform.machine()},
    }
    t = res["us_per_state"]
    res["ratio_to_mj_forward"] = {k: round(t[k] / t["mj_forward"], 3)
                                  for k in ("casadi_interpreted", "casadi_compiled")}
    res["goal_compiled_le_mj_forward"] = res["ratio_to_mj_forward"]["casadi_compiled"] <= 1.0
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
