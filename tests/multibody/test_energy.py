"""The springs' energy and the dampers' power of the tree, against MuJoCo's own accounts
(``mj_energyPos`` with gravity off; ``qfrc_damper``)."""

import mujoco
import numpy as np
import pytest

from planner.multibody import load_mjcf
from tests.multibody.states import FIXTURES, random_state


@pytest.mark.parametrize("fixture", ["every_field", "passive_joints"])
def test_elastic_energy_and_damping_power_are_mujocos(fixture):
    path = FIXTURES / f"{fixture}.xml"
    m = mujoco.MjModel.from_xml_path(str(path))
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    m.opt.gravity[:] = 0.0  # MuJoCo's potential energy is then the springs' alone
    d = mujoco.MjData(m)
    tree = load_mjcf(path)
    dyn = tree.dynamics
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, v, _ = random_state(m, rng)
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        qi = tree.to_internal(q)
        assert float(dyn.elastic_energy(qi)) == pytest.approx(d.energy[0], rel=1e-9, abs=1e-12)
        assert float(dyn.damping_power(qi, v)) == pytest.approx(-d.qvel @ d.qfrc_damper,
                                                                rel=1e-9, abs=1e-12)
        assert d.energy[0] > 0 and -d.qvel @ d.qfrc_damper > 0  # both fixtures have them
