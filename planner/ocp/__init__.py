"""Optimal control: problems, transcriptions (multiple shooting, collocation), IPOPT, plans."""

from planner.ocp.nlp import NLP
from planner.ocp.problem import Constraint, Problem, axis_equals, orientation_equals, state_equals
from planner.ocp.solve import SolveResult, SolverOptions, Status, solve
from planner.ocp.transcription import Transcription, collocation, multiple_shooting

__all__ = [
    "NLP", "Constraint", "Problem", "SolveResult", "SolverOptions", "Status", "Transcription",
    "axis_equals", "collocation", "multiple_shooting", "orientation_equals", "solve",
    "state_equals",
]
