"""The SEA biped (thesis chapter 6): RAMone walking and running, rigid and series-elastic."""

from planner.sweep import Curve, Sweep
from planner.systems import System, register
from planner.systems.biped.model import MJCF, NAME, Model, make_rigid, rigid_spec
from planner.systems.biped.problem import Config, ModelConfig, Task, build_problem, stages
from planner.systems.biped.twin import twin

# the chapter's study: 0.2 to 2.4 m/s in steps of 0.2, each gait and actuation from the
# speed its preset plans (walking 0.5, running 1 m/s: both found there from the naive
# guess); a solve gets at most 600 s (chosen: the longest measured, the series-elastic walk
# from the naive guess through its three stages, took 231 s)
SWEEP = Sweep("task.speed", tuple(round(0.2 * i, 1) for i in range(1, 13)), (
    Curve("walk", "sea", "walk", (), 0.5),
    Curve("run", "sea", "run", (), 1.0),
    Curve("walk", "rigid", "walk", ("model.actuation=rigid",), 0.5),
    Curve("run", "rigid", "run", ("model.actuation=rigid",), 1.0),
), unit="m/s", settings=("solver.time_limit=600",), legs=2)

SYSTEM = register(System(
    name=NAME, summary="RAMone's planar biped, series-elastic or rigid, walking and running "
    "at least cost of transport (thesis ch. 6)", config_class=Config, build=build_problem,
    mjcf=MJCF, stages=stages, twin=twin, sweep=SWEEP))

__all__ = ["MJCF", "NAME", "SYSTEM", "Config", "Model", "ModelConfig", "Task", "build_problem",
           "make_rigid", "rigid_spec", "stages", "twin"]
