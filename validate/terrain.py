"""Terrain a walker's plan is replayed on: stepping stones at the plan's footholds (``Stones``
of the twin's ``Gait``), added to the twin's MjSpec before it compiles."""

from __future__ import annotations

import mujoco
import numpy as np


def stepping_stones(spec: mujoco.MjSpec, slope: float, step: float, n: int, stones) -> None:
    """Stones in lanes on a ground falling towards +x at ``slope``: footholds are k·``step``
    along the ground (k = −1 … n+1), foot k mod (number of lanes) on foothold k; each lane is
    a row of stones with a pit from ``stones.pit_behind`` behind to ``stones.pit_ahead`` ahead
    of every foothold of the other lanes' feet (its neighbours k ± 1), so a stone runs from the
    pit of foothold k − 1 to that of k + 1."""
    along = np.array([np.cos(slope), 0.0, -np.sin(slope)])
    normal = np.array([np.sin(slope), 0.0, np.cos(slope)])
    lanes = len(stones.lanes)
    for k in range(-1, n + 2):
        lane = stones.lanes[k % lanes]
        start = (k - 1) * step + stones.pit_ahead
        stop = (k + 1) * step - stones.pit_behind
        centre = (start + stop) / 2 * along + np.array([0.0, lane, 0.0]) \
            - stones.depth / 2 * normal
        g = spec.worldbody.add_geom(name=f"stone_{k + 1}", type=mujoco.mjtGeom.mjGEOM_BOX,
                                    size=[(stop - start) / 2, 0.05, stones.depth / 2],
                                    pos=centre, euler=[0.0, slope, 0.0])
        g.contype, g.conaffinity = 0, 1
        g.rgba = [0.55, 0.5, 0.45, 1.0]


def add(spec: mujoco.MjSpec, plan, cycles: int, gait) -> list[dict]:
    """The gait's terrain for ``cycles`` steps of ``plan``; what was added, for the report."""
    if gait.stones is None or gait.stride is None:
        return []
    step = float(gait.stride(plan))
    stepping_stones(spec, gait.slope(plan), step, cycles + 1, gait.stones)
    return [{"stepping_stones": cycles + 4, "step_m": step}]
