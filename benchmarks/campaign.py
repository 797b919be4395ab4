"""Campaign throughput: draws per second of ``twinplan validate --draws K --record none`` on 1
and 2 local workers, against raw ``mujoco.rollout`` of the same draws, in one run.

The draws: the passive compass gait (zero torque, so the replay's restart of the plan at each
heel strike changes nothing and a fixed input sequence is the same replay) for ``--steps``
steps under generalized-force white noise on both leg hinges; each draw's per-step noise comes
from its own seed as in the campaign. ``mujoco.rollout`` gets the same initial state and the
same per-step ``qfrc_applied`` (``control_spec = CTRL | QFRC_APPLIED``); the final states of
the two are compared. Twinplan's draws also find contacts, heel strikes, metrics and the
verdict; rollout only steps. Medians of ``--repeats``; the goal is ≥ 0.8 of rollout's
throughput per worker.

    python benchmarks/campaign.py [--draws 16] [--steps 4] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner import systems
from planner.planning import plan_task
from validate import scenario as scenario_mod
from validate.disturbances import Disturbances
from validate.replay import build_twin, replay
from validate.validation import draw_seeds, sweep

W = 3e-3  # (N m)² s, the robust task's noise


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=16)
    parser.add_argument("--steps", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    system = systems.get("compass_gait")
    with tempfile.TemporaryDirectory() as tmp:
        outcome = plan_task(system, system.load_config("passive"))
        plan_path = outcome.plan.save(Path(tmp) / "plan.json")
        plan = outcome.plan
        scenario = scenario_mod.from_dict(
            {"scenario": {"cycles": args.steps},
             "disturbance": [{"kind": "force_noise", "joints": ["leg_a", "leg_b"],
                              "intensity": [W, W]}]}, "noise", "benchmark")
        seeds = draw_seeds(7, args.draws)
        ours = {}
        for jobs in (1, 2):
            walls = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                sweep(system, plan_path, [scenario], seeds, jobs, False)
                walls.append(time.perf_counter() - t0)
            ours[jobs] = args.draws / float(np.median(walls))
        raw, agree = _rollout(system, plan, scenario, seeds, args.repeats)
    out = {"benchmark": "campaign", "draws": args.draws, "steps_per_draw": args.steps,
           "twinplan_draws_per_s": {str(k): v for k, v in ours.items()},
           "rollout_draws_per_s": {str(k): v for k, v in raw.items()},
           "ratio_per_worker": {str(k): ours[k] / raw[k] for k in ours},
           "scaling_1_to_2_workers": {"twinplan": ours[2] / ours[1], "rollout": raw[2] / raw[1]},
           "final_states_max_difference": agree,
           "goal_ratio_ge_0.8": all(ours[k] / raw[k] >= 0.8 for k in ours)}
    print(json.dumps(out, indent=2))


def _rollout(system, plan, scenario, seeds, repeats) -> tuple[dict, float]:
    """The same draws as fixed input sequences through ``mujoco.rollout``."""
    dist0 = Disturbances(scenario.disturbances, seeds[0])
    tw = build_twin(system, plan, dist0, scenario.settings.cycles)
    m = tw.m
    spi = round((plan.t[1] - plan.t[0]) / m.opt.timestep)
    K = spi * len(plan.controls) * scenario.settings.cycles
    d = mujoco.MjData(m)
    spec = system.twin("quat")
    tw.map.set_state(d, spec.joints_of_state(plan.states[0]))
    mujoco.mj_forward(m, d)
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    x0 = np.zeros(mujoco.mj_stateSize(m, full))
    mujoco.mj_getState(m, d, x0, full)
    inputs = []
    for s in seeds:
        dist = Disturbances(scenario.disturbances, s)
        dist.prepare(m, tw.map, K)
        inputs.append(np.hstack([np.zeros((K, m.nu)), dist.qfrc]))
    U = np.stack(inputs)
    X0 = np.tile(x0, (len(seeds), 1))
    control_spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED
    rates = {}
    for threads in (1, 2):
        datas = [mujoco.MjData(m) for _ in range(threads)]
        walls = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            state, _ = rollout.rollout(m, datas, X0, U, control_spec=control_spec,
                                       persistent_pool=threads > 1)
            walls.append(time.perf_counter() - t0)
        rates[threads] = len(seeds) / float(np.median(walls))
    rollout.shutdown_persistent_pool()
    # the campaign's own replay of the first draw ends where rollout's does
    trace, _ = replay(system, plan, Disturbances(scenario.disturbances, seeds[0]), 0.0,
                      scenario.settings.cycles)
    nq = m.nq
    final = state[0, -1, 1:1 + nq + m.nv]
    agree = float(np.max(np.abs(final - np.concatenate([trace.qpos[-1], trace.qvel[-1]]))))
    return rates, agree


if __name__ == "__main__":
    main()
