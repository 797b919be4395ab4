"""Where a gait's twin departs from its plan: noise-free replays of compass-gait plans in the twin
as shipped and with the foot contact changed (stiffer, higher friction), the stance angle's
offset from the plan one plan interval after the first heel strike and its mean offset at the
heel strikes of steps 4–10, beside the analytic model's impact impulse ratio |Λ_t|/Λ_n at the
plan's strike (the friction the model's impact needs).

    python benchmarks/strike_offset.py PLAN.json [PLAN.json ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner import systems
from planner.ocp.plan import Plan
from planner.systems.compass_gait import Model
from validate.disturbances import Disturbances
from validate.replay import plan_states_of, replay

CONTACT = 'solref="0.001 1"'
FRICTION = 'friction="1.0 0.005 0.0001"'
VARIANTS = {  # name -> (text replaced in the twin's MJCF, its replacement)
    "as shipped": [],
    "contact 5x stiffer (solref 0.2 ms, timestep 0.05 ms)": [
        (CONTACT, 'solref="0.0002 1"'), ('timestep="0.0002"', 'timestep="0.00005"')],
    "friction 3": [(FRICTION, 'friction="3.0 0.005 0.0001"')],
}
STEPS = 10


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("plans", nargs="+")
    args = parser.parse_args()
    base = systems.get("compass_gait")
    src = Path(base.mjcf).read_text()
    out = {"benchmark": "strike_offset", "steps": STEPS, "plans": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for path in args.plans:
            plan = Plan.load(path)
            row = {"impact_impulse_ratio": impulse_ratio(plan), "variants": {}}
            for i, (name, edits) in enumerate(VARIANTS.items()):
                xml = src
                for a, b in edits:
                    assert a in xml, a
                    xml = xml.replace(a, b)
                mjcf = Path(tmp) / f"variant{i}.xml"
                mjcf.write_text(xml)
                row["variants"][name] = offsets(dataclasses.replace(base, mjcf=mjcf), plan)
            out["plans"][path] = row
    print(json.dumps(out, indent=2))


def offsets(system, plan) -> dict:
    """θ_st offsets (mrad) from a noise-free replay of ``STEPS`` steps."""
    trace, tw = replay(system, plan, Disturbances((), 0), 0.0, STEPS, contacts=False)
    m = tw.m
    hinge = [m.jnt_qposadr[m.joint(j).id] for j in ("leg_a", "leg_b")]
    strikes = trace.touchdowns
    theta_st = [-trace.qpos[k, hinge[1 - foot]] for k, foot in strikes]
    first = None
    if strikes:
        k0 = strikes[0][0] + 1 + trace.steps_per_interval
        if k0 < len(trace.t):
            x = plan_states_of(trace, system, plan, tw.map, [k0])[0]
            first = float((x[0] - plan.states[1][0]) * 1e3)
    later = np.array(theta_st[3:]) - plan.states[-1][0]
    return {"strikes": len(strikes), "after_first_strike_mrad": first,
            "mean_at_strikes_4_on_mrad": float(later.mean() * 1e3) if len(later) else None}


def impulse_ratio(plan) -> float:
    """|Λ_t|/Λ_n of the model's impact at the plan's pre-impact state: the change of the
    walker's linear momentum (the impulse at the new stance foot), in the slope's frame."""
    slope = np.deg2rad(plan.config["task"]["slope_deg"])
    model = Model(slope)
    x_minus = np.asarray(plan.states[-1], dtype=float)
    x_plus = np.array(model.impact(ca.DM(x_minus))).ravel()
    p = []
    for x in (x_minus, x_plus):
        q, v = (np.array(ca.DM(e)).ravel() for e in model.floating(ca.DM(x)))
        p.append((np.array(model.tree.mass_matrix(q)) @ v)[:2])  # the hip's x, z rows
    dp = p[1] - p[0]
    along = np.array([np.cos(slope), -np.sin(slope)])
    normal = np.array([np.sin(slope), np.cos(slope)])
    return float(abs(dp @ along) / (dp @ normal))


if __name__ == "__main__":
    main()
