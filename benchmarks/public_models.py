"""Every MJCF model under a folder through ``load_mjcf``: which load, which are refused and why,
how far the loaded trees' accelerations are from MuJoCo's on random states, and whether the
model can be planned through its contacts with the ground (``task.contacts = "implicit"``:
its points that may touch a world-fixed plane, or why not).

A file MuJoCo cannot compile on its own (an included fragment, a missing asset) or without
degrees of freedom is counted apart. The relative error is max |a − qacc| / max(1, max |qacc|)
over ``--states`` random states, MuJoCo's constraints and actuators off (the tree's dynamics
are the constraint-free ones).

    python benchmarks/public_models.py DIR [--states 3]

e.g. on a checkout of google-deepmind/dm_control: DIR = dm_control/suite, or the folder of its
locomotion walkers.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from planner.errors import ModelError  # noqa: E402
from planner.multibody import load_mjcf  # noqa: E402
from tests.multibody.states import random_state  # noqa: E402


def check(path: Path, states: int) -> dict:
    try:
        m = mujoco.MjModel.from_xml_path(str(path))
    except Exception as e:  # not a model on its own
        return {"file": str(path), "outcome": "not a model", "reason": str(e).split("\n")[0]}
    if m.nv == 0:
        return {"file": str(path), "outcome": "not a model", "reason": "no degrees of freedom"}
    try:
        tree = load_mjcf(path)
    except ModelError as e:
        return {"file": str(path), "outcome": "refused",
                "reason": str(e).split("unsupported: ", 1)[-1]}
    m.opt.disableflags |= (mujoco.mjtDisableBit.mjDSBL_CONSTRAINT |
                           mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    err = 0.0
    for _ in range(states):
        q, v, tau = random_state(m, rng)
        d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, v, tau
        mujoco.mj_forward(m, d)
        a = tree.forward_dynamics(q, v, tau)
        err = max(err, float(np.max(np.abs(a - d.qacc)) / max(1.0, np.max(np.abs(d.qacc)))))
    return {"file": str(path), "outcome": "loaded", "nv": int(m.nv), "relative_error": err,
            "contact_implicit": contact_implicit(path)}


def contact_implicit(path: Path) -> dict:
    """The model's points that may touch the ground, as a contact-implicit plan takes them, or
    the refusal that says why it cannot (its actuators, a joint, a shape, 3-D motion)."""
    from planner.systems.mjcf_model.model import Model

    try:
        model = Model(path)
        points = model.ground_points()
        tangent = model.ground_tangent  # refuses 3-D motion
    except ModelError as e:
        return {"refused": str(e).split(": ", 1)[-1]}
    return {"points": len(points), "geoms": sorted({p.geom for p in points}),
            "tangent": tangent.tolist()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--states", type=int, default=3)
    args = parser.parse_args()
    mujoco.set_mju_user_warning(lambda msg: None)
    rows = [check(p, args.states) for folder in args.folders
            for p in sorted(folder.rglob("*.xml"))]
    loaded = [r for r in rows if r["outcome"] == "loaded"]
    out = {"benchmark": "public_models", "mujoco": mujoco.__version__,
           "files": len(rows), "loaded": len(loaded),
           "refused": sum(r["outcome"] == "refused" for r in rows),
           "not_a_model": sum(r["outcome"] == "not a model" for r in rows),
           "max_relative_error": max((r["relative_error"] for r in loaded), default=None),
           "models": rows}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
