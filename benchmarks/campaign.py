"""Campaign throughput: draws per second of ``twinplan validate --draws K --record none`` on 1
and 2 local workers, against raw ``mujoco.rollout`` of the same draws, in one run.

The draws: the passive compass gait (zero torque, so the replay's restart of the plan at each
heel strike changes nothing and a fixed input sequence is the same replay) for ``--steps``
steps under generalized-force white noise on both leg hinges; each draw's per-step noise comes
from its own seed as in the campaign. ``mujoco.rollout`` gets the same initial state and the
same per-step ``qfrc_applied`` (``control_spec = CTRL | QFRC_APPLIED``); the final states of
the two are compared. Twinplan's draws also find contacts, heel strikes, metrics and the
verdict; rollout only steps. The two are timed in turn, ``--repeats`` times, and the ratio is
the median of the paired ratios; the goal is ≥ 0.8 of rollout's throughput per worker.

    python benchmarks/campaign.py [--draws 32] [--steps 4] [--repeats 5]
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
from validate.replay import replay
from validate.validation import draw_seeds, sweep

W = 3e-3  # (N m)² s, the robust task's noise


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=32)
    parser.add_argument("--steps", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=5)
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
        raw = _Rollout(system, plan, scenario, seeds)
        ours: dict = {1: [], 2: []}
        theirs: dict = {1: [], 2: []}
        for _ in range(args.repeats):  # interleaved, so drifts of a noisy machine hit both
            for jobs in (1, 2):
                t0 = time.perf_counter()
                sweep(system, plan_path, [scenario], seeds, jobs, False)
                ours[jobs].append(args.draws / (time.perf_counter() - t0))
                theirs[jobs].append(raw.rate(jobs))
        rollout.shutdown_persistent_pool()
        agree = raw.agreement()
    med = {k: float(np.median(v)) for k, v in ours.items()}
    raw_med = {k: float(np.median(v)) for k, v in theirs.items()}
    ratio = {k: float(np.median(np.array(ours[k]) / np.array(theirs[k]))) for k in ours}
    out = {"benchmark": "campaign", "draws": args.draws, "steps_per_draw": args.steps,
           "repeats": args.repeats,
           "twinplan_draws_per_s": {str(k): v for k, v in med.items()},
           "rollout_draws_per_s": {str(k): v for k, v in raw_med.items()},
           "ratio_per_worker": {str(k): v for k, v in ratio.items()},
           "scaling_1_to_2_workers": {"twinplan": med[2] / med[1],
                                      "rollout": raw_med[2] / raw_med[1]},
           "final_states_max_difference": agree,
           "goal_ratio_ge_0.8": all(v >= 0.8 for v in ratio.values())}
    print(json.dumps(out, indent=2))


class _Rollout:
    """The same draws as fixed input sequences through ``mujoco.rollout``."""

    def __init__(self, system, plan, scenario, seeds):
        # the campaign's own replay of the first draw: its length (the planned steps and the
        # gait's grace) is rollout's, and its final state is compared with rollout's
        self.trace, tw = replay(system, plan, Disturbances(scenario.disturbances, seeds[0]),
                                0.0, scenario.settings.cycles, contacts=False)
        m = self.m = tw.m
        K = self.trace.steps
        d = mujoco.MjData(m)
        tw.map.set_state(d, system.twin("quat").joints_of_state(plan.states[0]))
        mujoco.mj_forward(m, d)
        full = mujoco.mjtState.mjSTATE_FULLPHYSICS
        x0 = np.zeros(mujoco.mj_stateSize(m, full))
        mujoco.mj_getState(m, d, x0, full)
        inputs = []
        for s in seeds:
            dist = Disturbances(scenario.disturbances, s)
            dist.prepare(m, tw.map, K)
            inputs.append(np.hstack([np.zeros((K, m.nu)), dist.qfrc]))
        self.U = np.stack(inputs)
        self.X0 = np.tile(x0, (len(seeds), 1))
        self.spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED
        self.datas = {n: [mujoco.MjData(m) for _ in range(n)] for n in (1, 2)}

    def rate(self, threads: int) -> float:
        t0 = time.perf_counter()
        self.state, _ = rollout.rollout(self.m, self.datas[threads], self.X0, self.U,
                                        control_spec=self.spec, persistent_pool=threads > 1)
        return len(self.X0) / (time.perf_counter() - t0)

    def agreement(self) -> float:
        """The campaign's own replay of the first draw ends where rollout's does."""
        m, trace = self.m, self.trace
        final = self.state[0, -1, 1:1 + m.nq + m.nv]
        return float(np.max(np.abs(final - np.concatenate([trace.qpos[-1], trace.qvel[-1]]))))

if __name__ == "__main__":
    main()
