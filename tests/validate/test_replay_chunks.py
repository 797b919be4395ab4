"""The chunked ``mujoco.rollout`` replay against a plain step-by-step loop of the same open-loop
semantics: a heel strike restarts the plan's controls, the noise is the draw's."""

import mujoco
import numpy as np
import pytest

from planner import systems
from tests.validate.conftest import compass_gait_plan
from validate import scenario as scenario_mod
from validate.disturbances import Disturbances
from validate.replay import GAIT_GRACE, build_twin, replay

SYSTEM = systems.get("compass_gait")
CYCLES = 4


@pytest.fixture(scope="module")
def actuated():
    return compass_gait_plan("actuated")


def _noise(plan, seed):
    sc = scenario_mod.from_dict({"scenario": {"cycles": CYCLES}, "disturbance": [
        {"kind": "force_noise", "joints": ["leg_a", "leg_b"], "intensity": [3e-3, 3e-3]}]},
        "noise", "test")
    return Disturbances(sc.disturbances, seed)


def _stepwise(plan, dist):
    """One mj_step at a time: the plan's control by the time since the last heel strike (a
    foot touching after more than 0.2 s in the air), the draw's generalized-force noise."""
    twin = SYSTEM.twin("quat")
    tw = build_twin(SYSTEM, plan, dist, CYCLES)
    m = tw.m
    d = mujoco.MjData(m)
    tw.map.set_state(d, twin.joints_of_state(plan.states[0]))
    mujoco.mj_forward(m, d)
    spi = round((plan.t[1] - plan.t[0]) / m.opt.timestep)
    N = len(plan.controls)
    K = spi * N * CYCLES + round(GAIT_GRACE * spi * N)  # as the replay, half a step more
    dist.prepare(m, tw.map, K)
    feet = [m.geom("foot_a").id, m.geom("foot_b").id]
    since = [0.0, 0.0]
    cycle, k_cycle, strikes = 0, 0, []
    for k in range(K):
        t = d.time
        u = plan.controls[min(k_cycle // spi, N - 1)] if cycle < CYCLES else np.zeros(1)
        d.ctrl[:] = tw.map.ctrl(twin.actuators_of_control(u, cycle))
        d.qfrc_applied[:] = dist.qfrc[k]
        mujoco.mj_step(m, d)
        k_cycle += 1
        touching = {g for c in d.contact[:d.ncon] for g in c.geom}
        for i, g in enumerate(feet):
            if g not in touching:
                since[i] = t if since[i] is None else since[i]
                continue
            if since[i] is not None and t - since[i] > twin.gait.airborne_s:
                strikes.append((k, i))
                cycle, k_cycle = cycle + 1, 0
            since[i] = None
    return strikes, d.qpos.copy(), d.qvel.copy()


def test_the_chunked_replay_restarts_at_the_heel_strikes_a_stepwise_loop_finds(actuated):
    trace, _ = replay(SYSTEM, actuated, _noise(actuated, 5), 0.0, CYCLES, contacts=False)
    strikes, qpos, qvel = _stepwise(actuated, _noise(actuated, 5))
    assert trace.status == "completed" and len(strikes) >= CYCLES - 1
    assert trace.touchdowns == strikes
    # equal up to the contact solver's warm start, which a new chunk does not carry: measured
    # 7e-6 (qpos) and 1.2e-5 (qvel) after four steps of this gait and half a step more
    np.testing.assert_allclose(trace.qpos[-1], qpos, atol=5e-5)
    np.testing.assert_allclose(trace.qvel[-1], qvel, atol=1e-4)
    k0 = strikes[0][0]
    assert trace.cycle[k0] == 0 and trace.cycle[k0 + 1] == 1  # the strike's state ends cycle 0


def test_contact_sensors_count_what_the_recomputed_contacts_list(actuated):
    fast, _ = replay(SYSTEM, actuated, _noise(actuated, 6), 0.0, CYCLES, contacts=False)
    full, tw = replay(SYSTEM, actuated, _noise(actuated, 6), 0.0, CYCLES, contacts=True)
    np.testing.assert_array_equal(fast.qpos, full.qpos)
    np.testing.assert_array_equal(fast.contact_counts, full.contact_counts)
    assert len(fast.contact_pos) == 0 and len(full.contact_pos) == full.contact_counts.sum()
    feet = {tw.m.geom("foot_a").id, tw.m.geom("foot_b").id}
    assert all(feet & set(pair) for pair in full.contact_geoms.tolist())
    # the stance foot carries the walker: about its weight (20 kg) along the vertical
    steps = np.repeat(np.arange(len(full.contact_counts)), full.contact_counts)
    weight = np.bincount(steps, weights=np.abs(full.contact_force[:, 2]))
    assert np.median(weight) == pytest.approx(20 * 9.8, rel=0.2)


def test_poses_from_the_sensors_are_the_bodies_at_each_state(actuated):
    trace, tw = replay(SYSTEM, actuated, _noise(actuated, 7), 0.0, 2, contacts=False)
    m = tw.m
    d = mujoco.MjData(m)
    bodies = list(tw.map.bodies.values())
    for k in (0, 1000, len(trace.t) - 2, len(trace.t) - 1):
        d.qpos[:], d.qvel[:] = trace.qpos[k], trace.qvel[k]
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(trace.xpos[k], d.xpos[bodies], atol=1e-12)
        np.testing.assert_allclose(trace.xquat[k], d.xquat[bodies], atol=1e-12)


def test_a_twin_from_another_mjcf_file_is_compiled_anew(actuated, tmp_path):
    """The process's compiled-twin cache is keyed by the MJCF file too: a twin with a stiffer
    contact is not served the default twin's model."""
    import dataclasses

    src = SYSTEM.mjcf.read_text()
    stiff = tmp_path / "compass_gait.xml"
    assert 'solref="0.002 1"' in src
    stiff.write_text(src.replace('solref="0.002 1"', 'solref="0.001 1"'))
    default = build_twin(SYSTEM, actuated, Disturbances((), 0), 2)
    other = build_twin(dataclasses.replace(SYSTEM, mjcf=stiff), actuated, Disturbances((), 0), 2)
    foot = default.m.geom("foot_a").id
    assert default.m.geom_solref[foot][0] == 0.002
    assert other.m.geom_solref[foot][0] == 0.001
