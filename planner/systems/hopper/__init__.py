"""The planar one-legged hopper (thesis chapter 5): hops through contacts nobody scheduled."""

from planner.study import Column
from planner.systems import System, register
from planner.systems.hopper.model import MJCF, NAME, Model
from planner.systems.hopper.problem import Config, Task, build_problem, stages
from planner.systems.hopper.twin import twin

# the chapter-5 study: every random task solved by each strategy from the same naive guess
STUDY_COLUMNS = tuple(Column(s, (f"task.strategy={s}",)) for s in
                      ("single", "homotopy", "two_stage"))

SYSTEM = register(System(
    name=NAME, summary="a planar one-legged hopper hopping to a goal through contacts the "
    "solver finds: contact-implicit, homotopy and two-stage (thesis ch. 5)",
    config_class=Config, build=build_problem, mjcf=MJCF, stages=stages, twin=twin,
    study_task="large", study_columns=STUDY_COLUMNS))

__all__ = ["MJCF", "NAME", "SYSTEM", "Config", "Model", "Task", "build_problem", "stages", "twin"]
