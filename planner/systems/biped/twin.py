"""How a biped plan drives its MuJoCo twin: the state is the tree's (the twin's joints one for
one; leg a is the stance leg of the plan's first half-cycle, the legs swap roles every
touchdown), the four motor torques go to the motors, and the rigid robot's twin is the MJCF
edited as the planner's model is."""

from __future__ import annotations

from functools import cache

import numpy as np

from planner.systems import Criterion, Gait, Twin
from planner.systems.biped.model import JOINTS, Model, make_rigid
from planner.systems.biped.problem import config_of

# chosen: a biped whose hip is lower than 0.25 m has fallen (walking and running keep it above
# 0.38 m: the leg is 0.4667 m long to the foot's bottom, the knee at most 1.2 rad flexed there)
FALL_HEIGHT = 0.25


def _swapped(name: str) -> str:
    return name.replace("_a", "_@").replace("_b", "_a").replace("_@", "_b")


@cache  # immutable, and every draw of a campaign asks for it
def twin(rotation: str = "quat") -> Twin:
    """The series-elastic robot's map; a rigid plan's twin is the same map on the edited
    model (its joints are a subset: the motors are the joints)."""
    models = {a: Model(a) for a in ("sea", "rigid")}

    def model_of(x):
        return models["sea"] if len(x) == models["sea"].nx else models["rigid"]

    def joints_of_state(x):
        m = model_of(x)
        q, v = np.asarray(x[:m.nq], float), np.asarray(x[m.nq:2 * m.nq], float)
        return {n: ([q[i]], [v[i]]) for i, n in enumerate(m.joint_names)}

    def state_of_joints(j, cycle=0):
        m = models["sea"] if "motor_hip_a" in j else models["rigid"]
        names = [(_swapped(n) if cycle % 2 else n) for n in m.joint_names]
        q = [j[n][0][0] for n in names]
        v = [j[n][1][0] for n in names]
        return np.array([*q, *v, 0.0])  # the energy spent is the plan's account, not a state

    def actuators_of_control(u, cycle=0):
        names = [(_swapped(n) if cycle % 2 else n) for n in JOINTS]
        return {n: float(u[i]) for i, n in enumerate(names)}

    def control_of_actuators(ctrl, cycle=0):
        names = [(_swapped(n) if cycle % 2 else n) for n in JOINTS]
        return np.array([ctrl[n] for n in names])

    def edit(spec, plan):
        return make_rigid(spec) if config_of(plan).model.actuation == "rigid" else []

    def joint_error(Xp, Xs):
        idx = [2, 3, 4, 5]  # hips and knees
        return np.abs(Xs[:, idx] - Xp[:, idx]).max(axis=1)

    def positions(plan):  # all but x, the distance walked
        return range(1, model_of(plan.states[0]).nq)

    def rates(plan):
        m = model_of(plan.states[0])
        return range(m.nq, 2 * m.nq)

    # chosen: every planned step walked; open loop an unstable gait falls, and the report says
    # when; heel strikes within 0.05 rad and 0.5 rad/s, the period within 10 ms
    criteria = (Criterion("missing_steps", 0.0, "steps"),
                Criterion("max_heel_strike_angle_error", 0.05, "rad"),
                Criterion("max_heel_strike_rate_error", 0.5, "rad/s"),
                Criterion("step_period_error", 0.01, "s"))
    gait = Gait(reset_geoms=("foot_a", "foot_b"), trunk="trunk", fall_height=FALL_HEIGHT,
                positions=positions, rates=rates, airborne_s=0.05)
    return Twin(joints_of_state, state_of_joints, actuators_of_control, control_of_actuators,
                bodies=("trunk", "thigh_a", "shank_a", "thigh_b", "shank_b"),
                errors={"joint_angles": (joint_error, 0.1, "rad")}, criteria=criteria,
                gait=gait, edit=edit)
