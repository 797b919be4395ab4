"""How a hopper plan drives its MuJoCo twin: the state is the tree's (the twin's four joints one
for one), the torque and the thrust go to their motors; "it followed the plan" means the body
stayed near its planned path and the foot landed and left when the plan said."""

from __future__ import annotations

from functools import cache

import numpy as np

from planner.systems import Criterion, Twin
from planner.systems.hopper.model import ACTUATORS, JOINTS


@cache  # immutable, and every draw of a campaign asks for it
def twin(rotation: str = "quat") -> Twin:
    def joints_of_state(x):
        x = np.asarray(x, dtype=float)
        return {n: ([x[i]], [x[4 + i]]) for i, n in enumerate(JOINTS)}

    def state_of_joints(j, cycle=0):
        return np.array([*(j[n][0][0] for n in JOINTS), *(j[n][1][0] for n in JOINTS)])

    def actuators_of_control(u, cycle=0):
        return {n: float(u[i]) for i, n in enumerate(ACTUATORS)}

    def control_of_actuators(ctrl, cycle=0):
        return np.array([ctrl[n] for n in ACTUATORS])

    errors = {
        # tolerances chosen: 5 cm is a tenth of the standing height, where a landing visibly
        # misses; 0.1 rad tilts the 0.5 m leg's foot 5 cm off its planned foothold
        "body_position": (lambda Xp, Xs: np.hypot(*(Xs[:, :2] - Xp[:, :2]).T), 0.05, "m"),
        "leg_angle": (lambda Xp, Xs: np.abs(Xs[:, 2] - Xp[:, 2]), 0.1, "rad"),
    }
    # chosen: open loop the body ends within 5 cm of its goal, no touchdown or lift-off more
    # than 20 ms (one contact-implicit interval) off the plan's, and as many stances as planned
    criteria = (Criterion("final_body_position_error", 0.05, "m"),
                Criterion("max_touchdown_time_error", 0.02, "s"),
                Criterion("max_lift_off_time_error", 0.02, "s"),
                Criterion("stance_count_error", 0.0, "stances"))
    return Twin(joints_of_state, state_of_joints, actuators_of_control, control_of_actuators,
                bodies=("body", "housing", "foot"), errors=errors, criteria=criteria)
