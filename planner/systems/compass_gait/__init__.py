"""The compass-gait biped (thesis chapter 7): model, periodic gait tasks, twin map."""

from planner.systems import System, register
from planner.systems.compass_gait.model import MJCF, NAME, STATE_NAMES, Model
from planner.systems.compass_gait.problem import (
    CONVENTION,
    Config,
    Task,
    build_problem,
    chance_functions,
    robustness,
    stages,
)
from planner.systems.compass_gait.twin import STONES, monte_carlo, step_chord, twin

SYSTEM = register(System(
    name=NAME, summary="planar compass-gait biped, passive and actuated gaits (thesis ch. 7)",
    config_class=Config, build=build_problem, mjcf=MJCF, stages=stages, twin=twin))

__all__ = ["CONVENTION", "MJCF", "NAME", "STATE_NAMES", "STONES", "SYSTEM", "Config", "Model",
           "Task", "build_problem", "chance_functions", "monte_carlo", "robustness", "stages",
           "step_chord", "twin"]
