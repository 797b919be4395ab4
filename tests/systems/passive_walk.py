"""An open-loop passive walk of the compass gait's twin across its two-lane stepping stones
(``validate.terrain.stepping_stones``), read step by step from MuJoCo: a check of
the twin itself, from the Newton fixed point of the step map, without a plan."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from planner.systems.compass_gait.twin import FALL_HEIGHT


@dataclass(frozen=True)
class Walk:
    strike_times: np.ndarray  # s
    pre_impact_states: np.ndarray  # (steps, 4): θ_st, θ_sw, θ̇_st, θ̇_sw at each heel strike
    footholds: np.ndarray  # m along the slope
    fell_at: float | None
    max_slip: float = 0.0  # m: largest drift of a foot along the slope while it touches
    bounces: int = 0  # touch-downs after less than 0.2 s in the air (not heel strikes)
    rebounds: tuple = ()  # (s after the foot's strike, s in the air) of bounces over 1 ms


def walk(m: mujoco.MjModel, d: mujoco.MjData, slope: float, leg_length: float, steps: int,
         max_time: float) -> Walk:
    """Step ``d`` with zero controls until ``steps`` heel strikes, a fall (hip lower than
    ``FALL_HEIGHT`` above the slope) or ``max_time``. A heel strike is a foot touching a stone
    after more than 0.2 s in the air; the state is read before that step (the contact's impulse
    acts within it), in the convention of ``planner.systems.compass_gait`` (θ = −hinge angle)."""
    feet = [m.geom("foot_a").id, m.geom("foot_b").id]
    hip = m.body("hip").id
    airborne_since = [None, 0.0]
    times, states, footholds = [], [], []
    along = np.array([np.cos(slope), -np.sin(slope)])
    normal = np.array([np.sin(slope), np.cos(slope)])
    fell = None
    anchor = [d.geom_xpos[feet[0]][[0, 2]] @ along, None]  # where each touching foot landed
    max_slip, bounces, rebounds = 0.0, 0, []
    struck = [0.0, 0.0]  # each foot's last heel strike
    while d.time < max_time and len(times) < steps:
        before = (d.qpos.copy(), d.qvel.copy())  # a heel strike's state: before its step
        mujoco.mj_step(m, d)
        touching = [False, False]
        for c in d.contact[:d.ncon]:
            for i, f in enumerate(feet):
                if f in (c.geom1, c.geom2):
                    touching[i] = True
        for i in range(2):
            if not touching[i] and airborne_since[i] is None:
                airborne_since[i] = d.time
            if touching[i]:
                here = d.geom_xpos[feet[i]][[0, 2]] @ along
                if airborne_since[i] is not None and d.time - airborne_since[i] > 0.2:
                    stance = 1 - i  # the other leg carried the walker until now
                    th, w = -before[0][2:4], -before[1][2:4]
                    times.append(d.time)
                    states.append([th[stance], th[i], w[stance], w[i]])
                    footholds.append(here)
                    anchor[i] = here
                    struck[i] = d.time
                elif airborne_since[i] is not None and anchor[i] is not None:
                    bounces += 1
                    if d.time - airborne_since[i] > 1e-3:
                        rebounds.append((airborne_since[i] - struck[i],
                                         d.time - airborne_since[i]))
                if anchor[i] is not None:
                    max_slip = max(max_slip, abs(here - anchor[i]))
                airborne_since[i] = None
        if d.xpos[hip][[0, 2]] @ normal < FALL_HEIGHT:
            fell = float(d.time)
            break
    return Walk(np.array(times), np.array(states).reshape(-1, 4), np.array(footholds), fell,
                max_slip, bounces, tuple(rebounds))
