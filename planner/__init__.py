"""twinplan's planner: Lie-group math, multibody models, integrators, optimal control."""

__version__ = "0.1.0"
