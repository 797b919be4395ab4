"""The SEA biped (thesis chapter 6): RAMone walking and running, rigid and series-elastic."""

from planner.systems import System, register
from planner.systems.biped.model import MJCF, NAME, Model, make_rigid, rigid_spec
from planner.systems.biped.problem import Config, ModelConfig, Task, build_problem, stages
from planner.systems.biped.twin import twin

SYSTEM = register(System(
    name=NAME, summary="RAMone's planar biped, series-elastic or rigid, walking and running "
    "at least cost of transport (thesis ch. 6)", config_class=Config, build=build_problem,
    mjcf=MJCF, stages=stages, twin=twin))

__all__ = ["MJCF", "NAME", "SYSTEM", "Config", "Model", "ModelConfig", "Task", "build_problem",
           "make_rigid", "rigid_spec", "stages", "twin"]
