"""The passive compass gait replayed open-loop in its MuJoCo twin on two-lane stepping stones
(``tests/systems/passive_walk.py``). Prints JSON: steps walked, step period, foothold drift per
step, the largest heel-strike state error against the planned pre-impact state, and the struck
foot's rebounds. ``--damping-ratio`` replaces the feet's contact damping ratio (shipped: 1).

    python benchmarks/twin_compass_gait.py [--steps 60] [--damping-ratio 2]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import casadi as ca
import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.systems.compass_gait import MJCF, STONES, Model
from tests.systems.passive_walk import walk
from validate.terrain import stepping_stones


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--damping-ratio", type=float, default=None)
    args = parser.parse_args()
    cg = Model()
    x_star, T = cg.passive_gait([0.2187, -0.3234, -1.0918, -0.3772, 0.735])
    x_minus = np.array(cg.flow()(T, x_star, 0)).ravel()
    l = cg.leg_length
    step = 2 * l * np.sin((x_minus[1] - x_minus[0]) / 2)  # chord between the feet at strike
    spec = mujoco.MjSpec.from_file(str(MJCF))
    stepping_stones(spec, cg.slope, step, args.steps, STONES)
    if args.damping_ratio is not None:
        for foot in ("foot_a", "foot_b"):
            spec.geom(foot).solref[1] = args.damping_ratio
    m = spec.compile()
    d = mujoco.MjData(m)
    q, v = (np.array(ca.DM(a)).ravel() for a in cg.floating(ca.DM(x_star)))
    d.qpos[:], d.qvel[:] = q, v
    w = walk(m, d, cg.slope, l, args.steps, (args.steps + 2) * T)
    errors = np.abs(w.pre_impact_states - x_minus)
    drift = w.footholds - step * np.arange(1, len(w.footholds) + 1)
    out = {
        "benchmark": "twin_compass_gait", "steps_requested": args.steps,
        "steps_walked": len(w.strike_times), "fell_at_s": w.fell_at,
        "planned_step_s": T,
        "mean_step_s": float(np.mean(np.diff(w.strike_times))) if len(drift) > 1 else None,
        "planned_step_m": float(step),
        "foothold_drift_per_step_m": float(np.polyfit(np.arange(len(drift)), drift, 1)[0])
        if len(drift) > 2 else None,
        "final_foothold_drift_m": float(drift[-1]) if len(drift) else None,
        "max_heel_strike_angle_error_rad": float(errors[:, :2].max()) if len(drift) else None,
        "max_heel_strike_rate_error_rad_s": float(errors[:, 2:].max()) if len(drift) else None,
        "planned_pre_impact_state": x_minus.tolist(),
        "last_pre_impact_state": w.pre_impact_states[-1].tolist() if len(drift) else None,
        "max_stance_foot_slip_m": w.max_slip, "bounces": w.bounces,
        "bounces_per_step": w.bounces / max(len(w.strike_times), 1),
        # the struck foot leaving the stone again: when after its strike, for how long
        "rebounds_over_1ms": len(w.rebounds),
        "rebound_left_after_strike_s": [min(r[0] for r in w.rebounds),
                                        max(r[0] for r in w.rebounds)] if w.rebounds else None,
        "rebound_longest_s": max(r[1] for r in w.rebounds) if w.rebounds else None,
        "foot_solref": m.geom_solref[m.geom("foot_a").id].tolist(),
        "timestep_s": m.opt.timestep, "mujoco": mujoco.__version__,
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
