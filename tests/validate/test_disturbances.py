"""Each disturbance kind does what it says, measured in the recorded data."""

import mujoco
import numpy as np
import pytest

from planner.errors import ConfigError
from planner.ocp.plan import Plan
from tests.validate.conftest import SYSTEM
from validate.disturbances import Disturbances, parse
from validate.replay import build_twin, replay


def _replay(plan_path, tables, seed=0):
    plan = Plan.load(plan_path)
    return plan, *replay(SYSTEM, plan, Disturbances(parse(tables, "test"), seed))


def _momentum(m, qpos, qvel):
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = qpos, qvel
    mujoco.mj_forward(m, d)
    mujoco.mj_subtreeVel(m, d)
    return m.body_subtreemass[0] * d.subtree_linvel[0]


@pytest.mark.parametrize("direction", [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.6, 0.0, 0.8]])
def test_a_push_changes_the_momentum_by_its_impulse(swing_up_plan, direction):
    """Horizontal Δp of the whole twin over the push window = push impulse + ∫ ground contact
    forces dt, every term taken from the recorded trace; the push's share within 2%. (The
    chassis rides at a fixed height on its slide joints, so vertically the world holds it and
    only the horizontal momentum is free.)"""
    _plan, trace, tw = _replay(swing_up_plan, [{"kind": "push", "body": "pendulum", "start": 1.2,
                                               "duration": 0.05, "magnitude": 4.0,
                                               "direction": direction}])
    m, dt = tw.m, trace.timestep
    k0, k1 = round(1.2 / dt), round(1.25 / dt)
    impulse = np.array(trace.disturbance_report["pushes"][0]["impulse_Ns"])
    np.testing.assert_allclose(impulse, 0.2 * np.array(direction) / np.linalg.norm(direction),
                               atol=1e-12)
    applied = trace.xfrc["pendulum"][:, :3].sum(axis=0) * dt
    np.testing.assert_allclose(applied, impulse, atol=1e-12)
    dp = _momentum(m, trace.qpos[k1], trace.qvel[k1]) - _momentum(m, trace.qpos[k0],
                                                                  trace.qvel[k0])
    offsets = np.concatenate([[0], np.cumsum(trace.contact_counts)])
    ground = trace.contact_force[offsets[k0]:offsets[k1]].sum(axis=0) * dt
    push_share = (dp - ground)[:2]
    assert np.linalg.norm(push_share - impulse[:2]) < 0.02 * np.linalg.norm(impulse[:2]), \
        (push_share, impulse)


def test_random_push_direction_and_time_replay_bit_for_bit(swing_up_plan):
    table = [{"kind": "push", "body": "chassis", "start": [0.5, 2.0], "duration": 0.1,
              "magnitude": [1.0, 3.0], "direction": "horizontal"}]
    _, a, _ = _replay(swing_up_plan, table, seed=7)
    _, b, _ = _replay(swing_up_plan, table, seed=7)
    _, c, _ = _replay(swing_up_plan, table, seed=8)
    assert a.disturbance_report == b.disturbance_report
    np.testing.assert_array_equal(a.qpos, b.qpos)
    assert a.disturbance_report != c.disturbance_report
    push = a.disturbance_report["pushes"][0]
    assert 0.5 <= push["start_s"] <= 2.0 and abs(push["force_N"][2]) == 0.0
    assert 1.0 <= np.linalg.norm(push["force_N"]) <= 3.0


def test_sagittal_pushes_lie_in_the_xz_plane_with_the_full_magnitude(swing_up_plan):
    table = [{"kind": "push", "body": "chassis", "start": 1.0, "duration": 0.1,
              "magnitude": 2.0, "direction": "sagittal"}]
    forces = [np.array(_replay(swing_up_plan, table, seed=s)[1].disturbance_report["pushes"][0][
        "force_N"]) for s in range(6)]
    for f in forces:
        assert f[1] == 0.0 and np.linalg.norm(f) == pytest.approx(2.0)
    assert len({np.sign(f[0]) for f in forces} | {np.sign(f[2]) for f in forces}) == 2


def test_force_noise_has_the_configured_covariance(swing_up_plan, tmp_path):
    """Per step qfrc ~ N(0, W/Δt); the recorded samples' variance matches within 4 standard
    errors (4 √(2/n) relative) and the DOFs are uncorrelated."""
    W = [0.02, 0.005]
    _plan, trace, tw = _replay(swing_up_plan, [{"kind": "force_noise", "joints": ["x", "yaw"],
                                               "intensity": W}], seed=3)
    dofs = tw.map.dof_indices(["x", "yaw"])
    q = trace.qfrc[:, dofs]
    n = len(q)
    var = q.var(axis=0)
    expected = np.array(W) / trace.timestep
    assert np.all(np.abs(var / expected - 1) < 4 * np.sqrt(2 / n)), (var, expected)
    assert abs(np.corrcoef(q.T)[0, 1]) < 4 / np.sqrt(n)
    others = np.delete(trace.qfrc, dofs, axis=1)
    assert not others.any()


def test_a_mass_error_shows_in_the_compiled_model(swing_up_plan):
    plan = Plan.load(swing_up_plan)
    nominal = build_twin(SYSTEM, plan, Disturbances((), 0)).m
    tables = [{"kind": "parameter", "body": "pendulum", "mass_scale": 1.3},
              {"kind": "parameter", "geom": "tyre_left", "friction_scale": 0.5},
              {"kind": "parameter", "joint": "pivot", "damping": 0.01}]
    tw = build_twin(SYSTEM, plan, Disturbances(parse(tables, "test"), 0))
    b = nominal.body("pendulum").id
    assert tw.m.body_mass[b] == pytest.approx(1.3 * nominal.body_mass[b], rel=1e-12)
    assert tw.m.body_mass[0:b].sum() == pytest.approx(nominal.body_mass[0:b].sum())
    g = nominal.geom("tyre_left").id
    assert tw.m.geom_friction[g, 0] == pytest.approx(0.5 * nominal.geom_friction[g, 0])
    j = nominal.joint("pivot").dofadr[0]
    np.testing.assert_allclose(tw.m.dof_damping[j:j + 3], nominal.dof_damping[j:j + 3] + 0.01)


def test_a_slope_turns_gravity(swing_up_plan):
    plan = Plan.load(swing_up_plan)
    tw = build_twin(SYSTEM, plan, Disturbances(parse(
        [{"kind": "parameter", "slope": 0.1}], "test"), 0))
    np.testing.assert_allclose(tw.m.opt.gravity, 9.81 * np.array([np.sin(0.1), 0,
                                                                  -np.cos(0.1)]))


def test_initial_error_stays_on_the_manifold(swing_up_plan):
    angles = []
    for seed in range(20):
        _plan, trace, tw = _replay(swing_up_plan, [{"kind": "initial_error",
                                                   "joints": ["pivot", "x"],
                                                   "qpos_std": [0.05, 0.01]}], seed=seed)
        qa = tw.map.joints["pivot"][0]
        q = trace.qpos[0, qa:qa + 4]
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
        angles.append(2 * np.arccos(min(abs(q[0]), 1.0)))  # the plan starts at q = 1
    # the rotation angle of an isotropic error of std σ per axis has RMS σ √3
    assert np.sqrt(np.mean(np.square(angles))) == pytest.approx(0.05 * np.sqrt(3), rel=0.35)


def test_actuator_bias_delay_and_saturation(swing_up_plan):
    _plan, trace, _tw = _replay(swing_up_plan, [{"kind": "actuator", "bias": [0.1], "delay": 5,
                                               "saturation": 0.2}])
    cmd, applied = trace.ctrl_cmd, trace.ctrl  # ctrlrange ±2.5 N m, saturated at ±0.5
    np.testing.assert_allclose(applied[:5], 0.1)
    np.testing.assert_allclose(applied[5:], np.clip(cmd[:-5] + 0.1, -0.5, 0.5))
    assert np.abs(applied).max() <= 0.5 + 1e-12 < np.abs(cmd).max()


def test_actuator_noise_is_seeded(swing_up_plan):
    table = [{"kind": "actuator", "noise_std": [0.05, 0.02]}]
    _, a, _ = _replay(swing_up_plan, table, seed=1)
    _, b, _ = _replay(swing_up_plan, table, seed=1)
    np.testing.assert_array_equal(a.ctrl, b.ctrl)
    noise = a.ctrl - a.ctrl_cmd
    np.testing.assert_allclose(noise.std(axis=0), [0.05, 0.02], rtol=0.1)


@pytest.mark.parametrize(("table", "message"), [
    ({"kind": "shove"}, "is not one of"),
    ({"kind": "push", "duration": -1.0}, "duration: must be positive"),
    ({"kind": "push", "magnitude": [3.0, 1.0]}, "magnitude: need lo <= hi"),
    ({"kind": "push", "body": "pendulum", "colour": 1}, "colour: unknown key"),
    ({"kind": "actuator", "saturation": 0.0}, "saturation"),
    ({"kind": "initial_error", "joints": ["x"], "qpos_std": [0.1, 0.2]}, "need one per joint"),
    ({"kind": "parameter", "mass_scale": -1.0}, "mass_scale: must be positive"),
])
def test_bad_disturbances_are_config_errors(table, message):
    with pytest.raises(ConfigError, match=message):
        parse([table], "scenario.toml")


def test_unknown_body_is_named(swing_up_plan):
    with pytest.raises(ConfigError, match="no body 'torso'"):
        _replay(swing_up_plan, [{"kind": "push", "body": "torso", "magnitude": 1.0}])
