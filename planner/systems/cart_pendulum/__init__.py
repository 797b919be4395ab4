"""The cart-pendulum system (thesis chapter 4): model, tasks, twin map.
"""

from planner.study import Column
from planner.systems import System, register
from planner.systems.cart_pendulum.model import MJCF, NAME, PENDULUM_AXIS, Model, random_rotation
from planner.systems.cart_pendulum.problem import Config, Task, _build, build_problem
from planner.systems.cart_pendulum.twin import twin


def _column(rotation: str, method: str) -> Column:
    sets = [f"transcription.rotation={rotation}"]
    sets.append("transcription.method=collocation" if method == "collocation" else
                f"transcription.integrator={method}")
    return Column(f"{rotation}/{method}", tuple(sets))


# the chapter-4 study: {quaternion, DCM} × {RK4, Baumgarte-RK4, RKMK4} by multiple shooting, and
# Legendre collocation with quaternions
STUDY_COLUMNS = tuple(_column(r, m) for r, m in (
    ("quat", "rk4"), ("quat", "baumgarte"), ("quat", "rkmk4"), ("dcm", "rk4"),
    ("dcm", "baumgarte"), ("dcm", "rkmk4"), ("quat", "collocation")))

SYSTEM = register(System(
    name=NAME, summary="differential-drive cart with a spherical pendulum (thesis ch. 4)",
    config_class=Config, build=_build, mjcf=MJCF, twin=twin, study_task="large_rotation",
    study_columns=STUDY_COLUMNS))

__all__ = ["MJCF", "NAME", "PENDULUM_AXIS", "SYSTEM", "Config", "Model", "Task", "build_problem",
           "random_rotation", "twin"]
