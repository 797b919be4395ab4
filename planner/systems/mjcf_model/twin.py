"""How a plan of an MJCF model drives the model itself as its twin: the state is (qpos, qvel)
joint by joint, the controls are the actuators' ctrl; "it followed the plan" means every joint
stayed near its planned path."""

from __future__ import annotations

import numpy as np

from planner.systems import Criterion, Twin
from planner.systems.mjcf_model.model import Model

# tolerances chosen (as for the built-in systems): 0.1 rad is where a 0.5 m link's tip is 5 cm
# off its path, visibly; 5 cm for the translations
ANGLE_TOL, DISPLACEMENT_TOL = 0.1, 0.05
# criteria chosen: open loop the twin ends within 0.2 rad and 10 cm of the planned end state,
# and keeps an RMS error within the tolerances above; an unstable goal (an inverted pendulum)
# is reached by a replay that diverges only after the plan ends
FINAL_ANGLE, FINAL_DISPLACEMENT = 0.2, 0.1
# chosen: a site's error is reported for the first few of a model's sites (a reach's tip, a
# finger's touch points), not for the dozens a large model declares
SITES_SHOWN = 4


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angles between quaternions row by row."""
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    return 2 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=1)), 0.0, 1.0))


def twin_of(model: Model) -> Twin:
    slices = model.slices
    angles, displacements = [], []  # (kind, position slice) per joint
    for j in model.joints:
        sq, _ = slices[j.name]
        if j.kind == "hinge":
            angles.append(("scalar", sq))
        elif j.kind == "slide":
            displacements.append(("scalar", sq))
        else:
            angles.append(("quat", slice(sq.stop - 4, sq.stop)))
            if j.kind == "free":
                displacements.append(("vector", slice(sq.start, sq.start + 3)))

    def worst(parts):
        def error(Xp, Xs):
            cols = []
            for kind, s in parts:
                if kind == "quat":
                    cols.append(_angle(Xp[:, s], Xs[:, s]))
                else:
                    cols.append(np.linalg.norm(Xs[:, s] - Xp[:, s], axis=1))
            return np.max(np.column_stack(cols), axis=1)
        return error

    def joints_of_state(x):
        x = np.asarray(x, dtype=float)
        out = {}
        for j in model.joints:
            sq, sv = slices[j.name]
            q = x[sq].copy()
            if j.kind in ("ball", "free"):
                q[-4:] = q[-4:] / np.linalg.norm(q[-4:])
            out[j.name] = (q, x[sv])
        return out

    def state_of_joints(values, cycle=0):
        return np.concatenate([np.asarray(values[j.name][0], dtype=float) for j in model.joints]
                              + [np.asarray(values[j.name][1], dtype=float)
                                 for j in model.joints])

    def actuators_of_control(u, cycle=0):
        return {a.name: float(u[i]) for i, a in enumerate(model.actuators)}

    def control_of_actuators(ctrl, cycle=0):
        return np.array([ctrl[a.name] for a in model.actuators])

    errors, criteria = {}, []
    if angles:
        errors["angle"] = (worst(angles), ANGLE_TOL, "rad")
        criteria += [Criterion("rms_angle_error", ANGLE_TOL, "rad"),
                     Criterion("final_angle_error", FINAL_ANGLE, "rad")]
    if displacements:
        errors["displacement"] = (worst(displacements), DISPLACEMENT_TOL, "m")
        criteria += [Criterion("rms_displacement_error", DISPLACEMENT_TOL, "m"),
                     Criterion("final_displacement_error", FINAL_DISPLACEMENT, "m")]
    for name in model.sites[:SITES_SHOWN]:  # task space: where each site is against the plan
        errors[f"{name}_position"] = (_site_error(model, name), DISPLACEMENT_TOL, "m")
    return Twin(joints_of_state, state_of_joints, actuators_of_control, control_of_actuators,
                bodies=model.bodies, errors=errors, criteria=tuple(criteria),
                plan_criteria=schedule_criteria)


# chosen, as the built-in hopper's: a touchdown or a lift-off 20 ms off the plan's visibly
# changes a hop (a 0.3 m/s foot moves 6 mm in that time)
EVENT_TOL = 0.02


def schedule_criteria(plan) -> tuple[Criterion, ...]:
    """A contact-implicit plan is judged on the contact schedule its solver found as well:
    every touchdown and lift-off in the twin within ``EVENT_TOL`` of the plan's, or within one
    of its intervals where they are longer (its solver puts each event at a node), and as many
    stances per geom as planned."""
    if plan.extra.get("contacts") != "implicit":
        return ()
    tol = max(float(plan.t[1] - plan.t[0]), EVENT_TOL)
    return (Criterion("max_touchdown_time_error", tol, "s"),
            Criterion("max_lift_off_time_error", tol, "s"),
            Criterion("stance_count_error", 0.0, "stances"))


def _site_error(model: Model, name: str):
    """(planned states, twin states) → the distance between the site's planned and simulated
    world positions, per node."""
    position = model.site_position(name)

    def error(Xp, Xs):
        a = np.asarray(position.map(len(Xp))(np.asarray(Xp, float).T))
        b = np.asarray(position.map(len(Xs))(np.asarray(Xs, float).T))
        return np.linalg.norm(a - b, axis=0)
    return error
