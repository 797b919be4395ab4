"""Kinematic trees, their body-form Newton–Euler dynamics, and the MJCF reader.

Public facade: ``load_mjcf(path, weld=()) -> Tree`` with ``nq``, ``nv``, ``mass_matrix(q)``,
``bias_forces(q, v)`` and ``forward_dynamics(q, v, tau)`` in MuJoCo's layouts.
"""

from planner.multibody.dynamics import Dynamics
from planner.multibody.facade import Tree, load_mjcf
from planner.multibody.mjcf import tree_from_model
from planner.multibody.tree import Body, Joint, Site, TreeSpec

__all__ = ["Body", "Dynamics", "Joint", "Site", "Tree", "TreeSpec", "load_mjcf", "tree_from_model"]
