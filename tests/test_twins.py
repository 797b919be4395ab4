"""Every registered system's twin compiles, steps under random controls without a MuJoCo
warning, and documents its numbers."""

import mujoco
import numpy as np
import pytest

from planner import systems

REGISTRY = systems.load_all()


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_twin_steps_under_random_controls_without_warnings(name):
    m = mujoco.MjModel.from_xml_path(str(REGISTRY[name].mjcf))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    for _ in range(20):
        d.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(m, d, nstep=100)
    assert [w.number for w in d.warning] == [0] * len(d.warning)
    assert np.all(np.isfinite(d.qpos)) and d.time == pytest.approx(2000 * m.opt.timestep)


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_twin_folder_has_its_readme(name):
    readme = REGISTRY[name].mjcf.parent / "README.md"
    assert readme.is_file() and "| quantity |" in readme.read_text()
