"""How a gait plan drives the compass gait's MuJoCo twin: the twin map, its gait (heel strikes
on two-lane stepping stones, falls, the chance constraints to evaluate in the twin) and the
analytic model's own Monte Carlo to compare the twin's spread with."""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from planner.ocp.montecarlo import hybrid_monte_carlo
from planner.systems import Criterion, Gait, Stones, Twin
from planner.systems.compass_gait.model import Model
from planner.systems.compass_gait.problem import chance_functions, config_of

FALL_HEIGHT = Model().fall_height  # m above the slope, of the hip (the model's, from its MJCF)

# Two-lane stepping stones against scuffing: in the rigid model the straight swing leg's foot
# passes up to 3.5 mm below the slope between 0.26 m behind and 0.02 m ahead of the stance
# foot, so each lane (y = ±0.1 m, one per leg: the twin's legs are 0.2 m apart) has a pit
# from 0.3 m behind to 0.2 m ahead of every foothold of the other leg (chosen: a margin of
# 0.04 m behind and 0.18 m ahead of the measured scuff), stones 0.1 m deep.
STONES = Stones(lanes=(0.1, -0.1), pit_behind=0.3, pit_ahead=0.2, depth=0.1)


def step_chord(x_minus, leg_length: float = 1.0) -> float:
    """Distance between the feet at a heel strike."""
    return float(2 * leg_length * np.sin((x_minus[1] - x_minus[0]) / 2))


@cache  # immutable, and every draw of a campaign asks for it
def twin(rotation: str = "quat") -> Twin:
    """How a gait plan drives the twin: leg a is the stance leg of the plan's first step; the
    hip torque alternates between the hinges as the legs swap."""
    model = Model()

    def joints_of_state(x):
        q, v = (np.array(ca.DM(e)).ravel() for e in model.floating(ca.DM(np.asarray(x,
                                                                                      float))))
        return {"x": ([q[0]], [v[0]]), "z": ([q[1]], [v[1]]), "leg_a": ([q[2]], [v[2]]),
                "leg_b": ([q[3]], [v[3]])}

    def state_of_joints(j, cycle=0):
        st, sw = ("leg_a", "leg_b") if cycle % 2 == 0 else ("leg_b", "leg_a")
        return np.array([-j[st][0][0], -j[sw][0][0], -j[st][1][0], -j[sw][1][0]])

    def actuators_of_control(u, cycle=0):
        tau = float(u[0]) if cycle % 2 == 0 else -float(u[0])
        return {"hip_a": tau, "hip_b": -tau}

    def control_of_actuators(ctrl, cycle=0):
        return np.array([ctrl["hip_a"] if cycle % 2 == 0 else ctrl["hip_b"]])  # the stance hip

    errors = {
        # the first step on the plan's grid; later steps are judged at their heel strikes
        "leg_angles": (lambda Xp, Xs: np.abs(Xs[:, :2] - Xp[:, :2]).max(axis=1), 0.01, "rad"),
    }
    # chosen: every planned step walked; heel strikes within 10 mrad and 0.2 rad/s of the plan
    # (measured on the passive gait, `twinplan run compass_gait --task passive`: 1.8 mrad,
    # 0.034 rad/s over 50 steps); the period within 2 ms (measured 0.96 ms)
    criteria = (Criterion("missing_steps", 0.0, "steps"),
                Criterion("max_heel_strike_angle_error", 0.01, "rad"),
                Criterion("max_heel_strike_rate_error", 0.2, "rad/s"),
                Criterion("step_period_error", 0.002, "s"))
    gait = Gait(reset_geoms=("foot_a", "foot_b"), trunk="hip", fall_height=FALL_HEIGHT,
                slope=lambda plan: np.deg2rad(config_of(plan).task.slope_deg),
                stride=lambda plan: step_chord(plan.states[-1], model.leg_length),
                stones=STONES, chance=lambda plan: chance_functions(config_of(plan).task),
                ends_step=("swing_clearance",), model_monte_carlo=monte_carlo)
    return Twin(joints_of_state, state_of_joints, actuators_of_control, control_of_actuators,
                bodies=("hip", "leg_a", "leg_b"), errors=errors, criteria=criteria, gait=gait)


def monte_carlo(plan, intensity: float, draws: int, steps: int, seed: int = 0,
                dt: float = 2e-4, airborne_s: float = 0.2) -> dict:
    """The analytic model's own Monte Carlo of a gait plan under white-noise torques of
    ``intensity`` W on both hinges (``planner.ocp.montecarlo``): a strike is the guard crossed
    with the feet at least the task's ``min_step`` apart (with the legs nearly together it is
    the rigid swing foot passing through the slope, not a strike), more than ``airborne_s``
    into the step; a walker whose hip drops below the model's ``fall_height`` has fallen. The
    swing clearance is counted as the twin counts it: a step that ends before a clearance node
    violates it there — the rigid model's swing foot reaches the slope only at the strike."""
    task = config_of(plan).task
    model = Model(np.deg2rad(task.slope_deg))
    l, slope = model.leg_length, model.slope

    def admissible(X):
        return 2 * l * np.sin((X[1] - X[0]) / 2) >= task.min_step

    def fallen(X):
        return l * np.cos(X[0] + slope) < model.fall_height

    return hybrid_monte_carlo(model.stance, model.ode_noise, plan, intensity, draws, steps,
                              seed, dt, airborne_s, admissible, fallen, ("swing_clearance",))
