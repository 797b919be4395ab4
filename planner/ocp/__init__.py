"""Optimal control: problems of phases, transcriptions (multiple shooting, collocation),
periodic orbits, robust back-offs, IPOPT, plans."""

from planner.ocp.nlp import NLP
from planner.ocp.problem import (
    Algebraic,
    Constraint,
    ImplicitDynamics,
    Parameter,
    Phase,
    Problem,
    axis_equals,
    orientation_equals,
    state_equals,
)
from planner.ocp.solve import SolveResult, SolverOptions, Status, solve
from planner.ocp.transcription import Segment, Transcription, collocation, multiple_shooting

__all__ = [
    "NLP", "Algebraic", "Constraint", "ImplicitDynamics", "Parameter", "Phase", "Problem",
    "Segment", "SolveResult", "SolverOptions", "Status", "Transcription", "axis_equals",
    "collocation", "multiple_shooting", "orientation_equals", "solve", "state_equals",
]
