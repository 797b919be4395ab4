"""The cart-pendulum system (thesis chapter 4): model, tasks, twin map.
"""

from planner.systems import System, register
from planner.systems.cart_pendulum.model import MJCF, NAME, PENDULUM_AXIS, Model, random_rotation
from planner.systems.cart_pendulum.problem import Config, Task, _build, build_problem
from planner.systems.cart_pendulum.twin import twin

SYSTEM = register(System(
    name=NAME, summary="differential-drive cart with a spherical pendulum (thesis ch. 4)",
    config_class=Config, build=_build, mjcf=MJCF, twin=twin, study_task="large_rotation"))

__all__ = ["MJCF", "NAME", "PENDULUM_AXIS", "SYSTEM", "Config", "Model", "Task", "build_problem",
           "random_rotation", "twin"]
