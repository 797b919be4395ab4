"""Where the planner's linear covariance stops predicting the twin: the nominal and the robust
compass gait (``--task robust``) under white-noise torques of intensity f·W for a range of
factors f, W = 3e-3 (N m)² s the robust task's. The prediction scales as f (the covariance is
linear in W along a fixed orbit); the twin's heel-strike covariance and the analytic model's
own Monte Carlo are measured with ``--draws`` draws of 10 steps at each level. Prints JSON:
per gait and factor, the relative error ‖P_measured − f P‖/‖f P‖ of twin and model, the
standard-deviation ratios and the fall rate.

    python benchmarks/spread_vs_noise.py [--draws 40] [--factors 0.1,0.3,1,3,10]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner import systems
from planner.ocp.plan import Plan
from planner.systems.compass_gait import monte_carlo
from validate import scenario as scenario_mod
from validate import spread
from validate.plan_run import run_plan
from validate.validation import draw_seeds, sweep

W = 3e-3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=40)
    parser.add_argument("--factors", default="0.1,0.3,1,3,10")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    factors = [float(f) for f in args.factors.split(",")]
    system = systems.get("compass_gait")
    out = {"benchmark": "spread_vs_noise", "intensity": W, "draws": args.draws, "gaits": {}}
    with tempfile.TemporaryDirectory() as tmp:
        pr = run_plan(system, system.load_config("robust"), tmp, "r", progress=False)
        seeds = draw_seeds(11, args.draws)
        for gait, name in (("nominal", "plan.nominal.json"), ("robust", "plan.json")):
            path = pr.run.path / name
            plan = Plan.load(path)
            levels = [scenario_mod.from_dict(
                {"scenario": {"cycles": 10},
                 "disturbance": [{"kind": "force_noise", "joints": ["leg_a", "leg_b"],
                                  "intensity": [f * W, f * W]}]}, f"noise x{f:g}", "benchmark")
                for f in factors]
            results = sweep(system, path, levels, seeds, args.jobs, False)
            rows = []
            for f, rs in zip(factors, results, strict=True):
                cov = dict(plan.extra["covariance"])
                cov["P_heel_strike"] = (f * np.asarray(cov["P_heel_strike"])).tolist()
                scaled = replace(plan, extra={**plan.extra, "covariance": cov})
                model = monte_carlo(plan, f * W, args.draws, 10, seed=11)
                d = spread.compare(scaled, rs, model=model)
                rows.append({"factor": f, "fell": d["fell"], "fall_rate_ci95": d["fall_rate_ci95"],
                             "twin_samples": d["samples"],
                             "twin_relative_error": d.get("relative_error"),
                             "twin_std_ratio": d.get("std_ratio"),
                             "model_relative_error": d.get("model", {}).get("relative_error"),
                             "model_std_ratio": d.get("model", {}).get("std_ratio")})
            out["gaits"][gait] = rows
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
