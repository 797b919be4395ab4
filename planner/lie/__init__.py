"""SO(3), SE(3), unit quaternions and DCMs for numpy arrays and CasADi symbols alike."""

from planner.lie import quat, se3, so3

__all__ = ["quat", "se3", "so3"]
