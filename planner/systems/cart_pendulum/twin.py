"""How a cart-pendulum plan drives its MuJoCo twin, and what "it followed the plan" means.
"""

from __future__ import annotations

from functools import cache
from typing import Literal

import numpy as np

from planner.lie import quat, so3
from planner.systems import Criterion, Twin
from planner.systems.cart_pendulum.model import (
    PENDULUM_AXIS,
    Model,
)


@cache  # immutable, and every draw of a campaign asks for it
def twin(rotation: Literal["quat", "dcm"] = "quat") -> Twin:
    """How plans in ``rotation`` form drive the MJCF twin (docs/adding_a_system.md)."""
    model = Model(rotation)
    r, b, n = model.wheel_radius, model.half_track, model.n_rot

    def joints_of_state(x):
        x = np.asarray(x, dtype=float)
        yaw, speed, yaw_rate = x[2], x[3 + n], x[4 + n]
        rot = x[3:3 + n]
        q = rot / np.linalg.norm(rot) if rotation == "quat" else \
            quat.from_dcm(so3.from_vec(rot))
        return {
            "x": ([x[0]], [speed * np.cos(yaw)]), "y": ([x[1]], [speed * np.sin(yaw)]),
            "yaw": ([yaw], [yaw_rate]),
            # the suspensions start at their rest position (they are welded in the model), the
            # wheels at angle zero (cyclic) spinning as rolling demands
            "suspension_left": ([0.0], [0.0]), "suspension_right": ([0.0], [0.0]),
            "spin_left": ([0.0], [(speed - b * yaw_rate) / r]),
            "spin_right": ([0.0], [(speed + b * yaw_rate) / r]),
            "pivot": (np.asarray(q, dtype=float), x[5 + n:8 + n]),
        }

    def state_of_joints(j, cycle=0):
        yaw = float(j["yaw"][0][0])
        vx, vy = float(j["x"][1][0]), float(j["y"][1][0])
        q = np.asarray(j["pivot"][0], dtype=float)
        q = q / np.linalg.norm(q)
        return np.concatenate([[j["x"][0][0], j["y"][0][0], yaw], model.rotation_coords(q),
                               [vx * np.cos(yaw) + vy * np.sin(yaw), j["yaw"][1][0]],
                               j["pivot"][1]])

    def actuators_of_control(u, cycle=0):
        left, right = model.wheel_torques(float(u[0]), float(u[1]))
        return {"drive_left": left, "drive_right": right}

    def control_of_actuators(ctrl, cycle=0):
        left, right = ctrl["drive_left"], ctrl["drive_right"]
        return np.array([(left + right) / r, b * (right - left) / r])

    def rod(X):
        """World direction of the rod at each state (T × 3)."""
        X = np.atleast_2d(X)
        out = np.empty((len(X), 3))
        for k, x in enumerate(X):
            rot = x[3:3 + n]
            R = quat.to_dcm(rot / np.linalg.norm(rot)) if rotation == "quat" else \
                so3.from_vec(rot)
            c, s_ = np.cos(x[2]), np.sin(x[2])
            Rz = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
            out[k] = Rz @ np.asarray(R) @ np.array(PENDULUM_AXIS)
        return out

    def rod_angle(Xp, Xs):
        cos = np.clip(np.sum(rod(Xp) * rod(Xs), axis=1), -1.0, 1.0)
        return np.arccos(cos)

    errors = {
        # tolerances chosen: 5 cm and 0.1 rad are where the cart would miss a 1 m goal visibly
        # and the rod (0.6 m) would be off by 6 cm at the bob
        "position": (lambda Xp, Xs: np.hypot(*(Xs[:, :2] - Xp[:, :2]).T), 0.05, "m"),
        "heading": (lambda Xp, Xs: np.abs(np.angle(np.exp(1j * (Xs[:, 2] - Xp[:, 2])))), 0.1,
                    "rad"),
        "rod_angle": (rod_angle, 0.1, "rad"),
    }
    # Default criteria (chosen; README "Validation"): the cart stays within 5 cm and 0.1 rad of
    # its path all along; the rod, open-loop unstable near upright (e-folding time ≈ 0.23 s,
    # the 1.44 s small-swing period over 2π), keeps an RMS error under 0.15 rad and ends within
    # 0.8 rad (46°) of the planned direction, still above the horizontal.
    criteria = (
        Criterion("max_position_error", 0.05, "m"),
        Criterion("max_heading_error", 0.1, "rad"),
        Criterion("rms_rod_angle_error", 0.15, "rad"),
        Criterion("final_rod_angle_error", 0.8, "rad"),
    )
    return Twin(joints_of_state, state_of_joints, actuators_of_control, control_of_actuators,
                bodies=("chassis", "wheel_left", "wheel_right", "pendulum"), errors=errors,
                criteria=criteria)
