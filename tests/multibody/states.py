"""Random states of a MuJoCo model and MuJoCo's reference quantities for them."""

from pathlib import Path

import mujoco
import numpy as np

FIXTURES = Path(__file__).parent / "fixtures"


def random_qpos(m: mujoco.MjModel, rng: np.random.Generator) -> np.ndarray:
    q = np.zeros(m.nq)
    for j in range(m.njnt):
        a, kind = m.jnt_qposadr[j], m.jnt_type[j]
        if kind == mujoco.mjtJoint.mjJNT_FREE:
            q[a:a + 3] = rng.uniform(-1, 1, 3)
            quat = rng.normal(size=4)
            q[a + 3:a + 7] = quat / np.linalg.norm(quat)
        elif kind == mujoco.mjtJoint.mjJNT_BALL:
            quat = rng.normal(size=4)
            q[a:a + 4] = quat / np.linalg.norm(quat)
        elif kind == mujoco.mjtJoint.mjJNT_HINGE:
            q[a] = rng.uniform(-np.pi, np.pi)
        else:
            q[a] = rng.uniform(-0.5, 0.5)
    return q


def random_state(m, rng):
    return random_qpos(m, rng), rng.normal(size=m.nv) * 2, rng.normal(size=m.nv) * 3


def unconstrained(m: mujoco.MjModel) -> mujoco.MjModel:
    """The model without contacts, limits or other constraints: smooth dynamics only."""
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    return m


def mujoco_reference(m, d, q, v, tau):
    """(M, qfrc_bias, qacc) of MuJoCo at the state, tau applied as qfrc_applied."""
    d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, v, tau
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return M, d.qfrc_bias.copy(), d.qacc.copy()
