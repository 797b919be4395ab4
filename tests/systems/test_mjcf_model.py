"""Any MJCF model as a system (``--mjcf``): its dynamics are MuJoCo's with its actuators, what
it cannot represent is refused by name, and its examples plan and pass in their twins."""

from pathlib import Path

import casadi as ca
import mujoco
import numpy as np
import pytest

from planner.errors import ConfigError, ModelError
from planner.systems.mjcf_model import load_config, system_for
from planner.systems.mjcf_model.model import Model

FIXTURE = Path(__file__).parent / "fixtures" / "actuated.xml"
EXAMPLES = Path(__file__).parents[2] / "docs" / "examples"


def _random_state(model: Model, m: mujoco.MjModel, rng) -> np.ndarray:
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    mujoco.mj_integratePos(m, d.qpos, rng.normal(size=m.nv), 1.0)  # unit quaternions
    return np.concatenate([d.qpos, rng.normal(size=m.nv)])


def test_the_models_accelerations_are_mujocos_under_every_actuator_kind():
    model = Model(FIXTURE)
    m = mujoco.MjModel.from_xml_path(str(FIXTURE))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    assert model.control_names == ("shoulder", "extend", "wrist", "shoulder_assist")
    for _ in range(5):
        x = _random_state(model, m, rng)
        lo = np.where(m.actuator_ctrllimited, m.actuator_ctrlrange[:, 0], -0.5)
        hi = np.where(m.actuator_ctrllimited, m.actuator_ctrlrange[:, 1], 0.5)
        u = rng.uniform(lo, hi)  # MuJoCo clamps ctrl to its range; the plan's bounds hold it
        d.qpos[:], d.qvel[:], d.ctrl[:] = x[:m.nq], x[m.nq:], u
        mujoco.mj_forward(m, d)
        assert np.all(np.abs(d.actuator_force[3]) < 40)  # inside the forcerange: not clipped
        np.testing.assert_allclose(np.asarray(model.force_fn(x, u)).ravel(), d.actuator_force,
                                   rtol=1e-10, atol=1e-10)
        xdot = np.asarray(model.ode(x, u)).ravel()
        np.testing.assert_allclose(xdot[m.nq:], d.qacc, rtol=1e-8, atol=1e-8)


def test_motors_and_velocity_servos_on_a_ball_joint_act_about_their_gear_axis(tmp_path):
    """MuJoCo's gear[0:3] of a ball joint's actuator is an axis in the child frame."""
    path = _with(tmp_path, '<motor name="x" joint="ball" gear="2 0 0 0 0 0"/>'
                           '<motor name="tilted" joint="ball" gear="0 0.6 0.8 0 0 0"/>'
                           '<velocity name="damp" joint="ball" kv="0.7" gear="0.3 -1 0.2 0 0 0"/>'
                           '<motor name="hinge" joint="j" gear="3"/>')
    model = Model(path)
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(8)
    for _ in range(5):
        x, u = _random_state(model, m, rng), rng.uniform(-1, 1, m.nu)
        d.qpos[:], d.qvel[:], d.ctrl[:] = x[:m.nq], x[m.nq:], u
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(np.asarray(model.force_fn(x, u)).ravel(), d.actuator_force,
                                   rtol=1e-10, atol=1e-10)
        xdot = np.asarray(model.ode(x, u)).ravel()
        np.testing.assert_allclose(xdot[m.nq:], d.qacc, rtol=1e-8, atol=1e-8)


def test_an_actuator_on_a_free_joint_is_refused_by_name(tmp_path):
    path = tmp_path / "free.xml"
    path.write_text('<mujoco><worldbody><body name="b"><freejoint name="f"/><geom size="0.1"/>'
                    '</body></worldbody><actuator><motor name="a" joint="f"/></actuator>'
                    '</mujoco>')
    with pytest.raises(ModelError, match="actuator 'a' drives a free joint"):
        Model(path)


def test_the_state_is_qpos_then_qvel_joint_by_joint():
    model = Model(FIXTURE)
    assert model.state_names[:7] == ("base.x", "base.y", "base.z", "base.q_w", "base.q_x",
                                     "base.q_y", "base.q_z")
    assert model.state_names[7:14] == ("tail.q_w", "tail.q_x", "tail.q_y", "tail.q_z",
                                       "shoulder", "extend", "wrist")
    assert model.state_names[14:20] == ("base.v_x", "base.v_y", "base.v_z", "base.w_x",
                                        "base.w_y", "base.w_z")
    assert [(b.coords, b.omega) for b in model.layout.blocks] == [
        (slice(3, 7), slice(17, 20)), (slice(7, 11), slice(20, 23))]
    assert model.keyframes["bent"][0][11] == 0.5


def _with(tmp_path: Path, actuator: str, extra: str = "") -> Path:
    path = tmp_path / "model.xml"
    path.write_text(f"""<mujoco><worldbody><body name="b"><joint name="j" type="hinge"/>
      <joint name="s" type="slide"/><geom size="0.1" mass="1"/>
      <body name="c"><joint name="ball" type="ball"/><geom size="0.1" mass="1"/></body>
      </body></worldbody>{extra}<actuator>{actuator}</actuator></mujoco>""")
    return path


@pytest.mark.parametrize(("actuator", "extra", "why"), [
    ('<general name="a" joint="j" dyntype="integrator"/>', "", "activation dynamics"),
    ('<general name="a" joint="j" gaintype="affine" gainprm="1 1 0"/>', "", "AFFINE gain"),
    ('<motor name="a" tendon="t"/>',
     '<tendon><fixed name="t"><joint joint="j" coef="1"/></fixed></tendon>', "TENDON"),
    ('<position name="a" joint="ball" kp="3"/>', "", "length-dependent bias on a ball joint"),
])
def test_an_actuator_the_planner_cannot_represent_is_refused_by_name(tmp_path, actuator,
                                                                     extra, why):
    with pytest.raises(ModelError, match=f"actuator 'a' .*{why}"):
        Model(_with(tmp_path, actuator, extra))


def test_a_task_naming_an_unknown_joint_keyframe_or_site_is_refused_by_name(tmp_path):
    task = tmp_path / "task.toml"
    for body, match in [('goal = { knee = 1.0 }', "task.goal.knee: no joint 'knee'"),
                        ('goal_keyframe = "up"', "no keyframe 'up'"),
                        ('goal = { shoulder = [1.0, 2.0] }', "a hinge joint takes 1 values"),
                        ('site = "nose"\nsite_weight = 1.0', "no site 'nose'")]:
        task.write_text(f"[task]\n{body}\n")
        config = load_config(EXAMPLES / "acrobot.xml", task)
        with pytest.raises(ConfigError, match=match):
            system_for(EXAMPLES / "acrobot.xml").build(config)


def test_a_task_file_cannot_choose_the_model(tmp_path):
    task = tmp_path / "task.toml"
    task.write_text('[model]\nmjcf = "other.xml"\n')
    with pytest.raises(ConfigError, match=r"\[model\]: set by the command line"):
        load_config(EXAMPLES / "acrobot.xml", task)


def test_the_ball_joint_limit_and_the_forcerange_are_path_constraints(tmp_path):
    path = _with(tmp_path, '<motor name="a" joint="j" forcerange="-2 2"/>')
    text = path.read_text().replace('type="ball"', 'type="ball" range="0 60"')
    path.write_text(text.replace("<mujoco>", '<mujoco><compiler angle="degree"/>'))
    task = tmp_path / "task.toml"
    task.write_text("[task]\ngoal = { j = 0.5 }\n")
    config = load_config(path, task)
    phase = system_for(path).build(config).problem.phases[0]
    names = {c.name: c for c in phase.path}
    assert set(names) == {"actuator_forcerange", "ball_range"}
    assert list(names["actuator_forcerange"].lb) == [-2.0]
    x = np.zeros(11)
    x[2:6] = [np.cos(0.6), np.sin(0.6), 0, 0]  # 68.8° about x: outside the 60° cone
    assert float(names["ball_range"].fn(x)) < 0
    x[2:6] = [np.cos(0.4), np.sin(0.4), 0, 0]  # 45.8°: inside
    assert float(names["ball_range"].fn(x)) > 0


def test_a_plan_reaches_its_goal_exactly_where_the_goal_pins_it():
    system = system_for(EXAMPLES / "acrobot.xml")
    config = load_config(EXAMPLES / "acrobot.xml", EXAMPLES / "acrobot_swing_up.toml",
                         ["transcription.intervals=40"])
    from planner.planning import plan_task

    out = plan_task(system, config)
    assert out.result.status.value == "success"
    np.testing.assert_allclose(out.plan.states[0], [np.pi, 0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(out.plan.states[-1], [0, 0, 0, 0], atol=1e-7)
    assert np.all(np.abs(out.plan.controls) <= 1 + 1e-8)
    assert out.plan.extra["mjcf_sha256"] == Model(EXAMPLES / "acrobot.xml").digest
    assert ca.__version__  # the plan records casadi's version among its versions
    assert out.plan.versions["casadi"] == ca.__version__


def test_the_arm_ends_with_its_hand_at_the_goal_and_a_plane_it_cannot_leave_is_refused(tmp_path):
    from planner.planning import plan_task

    arm = EXAMPLES / "arm.xml"
    config = load_config(arm, EXAMPLES / "arm_reach.toml")
    out = plan_task(system_for(arm), config)
    assert out.result.status.value == "success"
    hand = Model(arm).site_position("hand")
    np.testing.assert_allclose(np.asarray(hand(out.plan.states[-1])).ravel(), [0.4, 0.0, 1.5],
                               atol=1e-7)
    task = tmp_path / "task.toml"
    task.write_text('[task]\nsite = "hand"\nsite_goal = [0.4, 0.1, 1.5]\nsite_final = true\n')
    with pytest.raises(ConfigError, match=r"holds site .hand. at y = 0; it cannot reach 0\.1"):
        system_for(arm).build(load_config(arm, task))


def test_a_free_horizon_and_a_weighted_sum_of_costs_trade_time_against_effort(tmp_path):
    from planner.planning import plan_task

    arm = EXAMPLES / "arm.xml"
    task = tmp_path / "task.toml"
    horizons = {}
    for weight in (0.05, 0.5):
        task.write_text(f"""[task]
start = {{ shoulder = -1.5707963, elbow = 0.0 }}
goal = {{ shoulder = 0.0, elbow = 0.0 }}
free_time = true
horizon = 1.0
time_bounds = [0.3, 3.0]
time_weight = {weight}
site = "hand"
site_goal = [1.0, 0.0, 1.0]
site_weight = 0.1
[transcription]
integrator = "rk4"
intervals = 30
""")
        out = plan_task(system_for(arm), load_config(arm, task))
        assert out.result.status.value == "success"
        horizons[weight] = out.plan.horizon
    assert 0.3 < horizons[0.5] < horizons[0.05] < 3.0  # time dearer: a faster motion


def test_a_damped_joint_too_stiff_for_the_plans_steps_is_warned_of(tmp_path):
    from planner.systems.mjcf_model import stiffness_warning

    task = EXAMPLES / "floating_arm_fold.toml"
    assert stiffness_warning(load_config(EXAMPLES / "floating_arm.xml", task)) is None
    damped = tmp_path / "floating_arm.xml"  # the tail's 1e-4 kg m² axis under 0.02 N m s/rad
    damped.write_text((EXAMPLES / "floating_arm.xml").read_text().replace(
        'type="ball" damping="0"', 'type="ball" damping="0.02"'))
    rates = Model(damped).damping_rates()
    assert 150 < rates["tail"] < 250  # 1/s: a 5 ms mode
    warning = stiffness_warning(load_config(damped, task))
    assert "joint 'tail' is damped on a 0.00" in warning
    assert warning.endswith("transcription.substeps = 4 or more")
    assert stiffness_warning(load_config(damped, task, ["transcription.substeps=4"])) is None
    for model, task in (("acrobot.xml", "acrobot_swing_up.toml"), ("arm.xml", "arm_reach.toml"),
                        ("cartpole.xml", "cartpole_swing_up.toml")):
        assert stiffness_warning(load_config(EXAMPLES / model, EXAMPLES / task)) is None


def test_the_damping_rates_of_a_model_with_one_degree_of_freedom(tmp_path):
    path = tmp_path / "one.xml"  # its mass matrix is 1 × 1
    path.write_text("""<mujoco><worldbody><body name="link"><joint name="hinge" axis="0 1 0"
      damping="0.5"/><geom type="capsule" fromto="0 0 0 0 0 -0.6" size="0.03" mass="1"/>
      </body></worldbody><actuator><motor name="m" joint="hinge"/></actuator></mujoco>""")
    rates = Model(path).damping_rates()
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    M = np.zeros((1, 1))
    mujoco.mj_fullM(m, d, M)
    assert rates == pytest.approx({"hinge": 0.5 / M[0, 0]})


def test_the_stiffness_check_reads_coupled_links_as_mujoco_linearizes_them(tmp_path):
    """dm_control's finger: its joints taken alone read 272 /s and the advice was 5 substeps
    where 16 were needed; its light distal link damped against the proximal one is a
    1510 /s mode. The rates are the eigenvalues of the model linearized at its reference pose,
    here against MuJoCo's own finite-difference linearization of a 10 ns Euler step
    (A_h = I + h A + O(h²): λ to a relative 1e-4 at these rates)."""
    path = tmp_path / "two.xml"
    path.write_text("""<mujoco><option gravity="0 0 0" timestep="1e-8" integrator="Euler"/>
      <worldbody><body name="proximal"><joint name="proximal" axis="0 -1 0" damping="2.5"
      stiffness="3"/><geom type="capsule" fromto="0 0 0 0 0 -0.17" size="0.03" mass="0.5"/>
      <body name="distal" pos="0 0 -0.18"><joint name="distal" axis="0 -1 0" damping="2.5"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.16" size="0.028" mass="0.05"/></body></body>
      </worldbody><actuator><motor name="m" joint="proximal"/></actuator></mujoco>""")
    rates = Model(path).damping_rates()
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    A = np.zeros((2 * m.nv, 2 * m.nv))
    mujoco.mjd_transitionFD(m, d, 1e-6, True, A, None, None, None)
    lam = np.linalg.eigvals((A - np.eye(2 * m.nv)) / m.opt.timestep)
    assert max(rates.values()) == pytest.approx(np.abs(lam).max(), rel=1e-3)
    assert max(rates, key=rates.get) == "distal"
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    alone = 2.5 / M[1, 1]  # the distal joint taken alone: what the check read before
    assert rates["distal"] > 1.5 * alone


# dm_control's suite pendulum (suite/pendulum.xml): a 1 kg point at 0.5 m on a hinge damped at
# 0.1 N m s/rad, a ±1 N m motor; upright is 0. The keyframes are swings about hanging (π), a
# guess of pumping it up.
PENDULUM = """<mujoco model="pendulum"><option timestep="0.02"><flag contact="disable"/></option>
  <worldbody><body name="pole" pos="0 0 .6"><joint name="hinge" type="hinge" axis="0 1 0"
  damping="0.1"/><geom name="pole" type="capsule" fromto="0 0 0 0 0 0.5" size="0.02" mass="0"/>
  <geom name="mass" type="sphere" pos="0 0 0.5" size="0.05" mass="1"/></body></worldbody>
  <actuator><motor name="torque" joint="hinge" gear="1" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator><keyframe><key name="a" qpos="3.7"/><key name="b" qpos="2.5"/>
  <key name="c" qpos="4.5"/><key name="d" qpos="1.7"/></keyframe></mujoco>"""


def test_a_guess_through_keyframes_solves_what_the_straight_line_guess_cannot(tmp_path):
    """dm_control's pendulum swung up in 8 s: from the straight-line guess IPOPT ends at a
    point of local infeasibility; from a guess through four swings (task.guess_keyframes) it
    solves. An unknown keyframe there is refused, named."""
    from planner.planning import plan_task

    model = tmp_path / "pendulum.xml"
    model.write_text(PENDULUM)
    base = "[task]\nstart = { hinge = 3.14159 }\ngoal = { hinge = 0 }\nhorizon = 8\n"
    line, swings = tmp_path / "line.toml", tmp_path / "swings.toml"
    line.write_text(base)
    swings.write_text(base + 'guess_keyframes = ["a", "b", "c", "d"]\n')
    straight = plan_task(system_for(model), load_config(model, line)).result
    pumped = plan_task(system_for(model), load_config(model, swings)).result
    assert straight.status.value == "infeasible"
    assert pumped.status.value == "success"
    bad = tmp_path / "bad.toml"
    bad.write_text(base + 'guess_keyframes = ["a", "zz"]\n')
    with pytest.raises(ConfigError, match=r"task.guess_keyframes\[1\]: no keyframe 'zz'"):
        plan_task(system_for(model), load_config(model, bad))


def test_a_reachs_task_space_error_is_in_the_twins_error_signals():
    """The report gave no task-space error for a reach: each of a model's first sites is an
    error signal now, its planned against its simulated world position."""
    from planner.systems.mjcf_model.twin import twin_of

    model = Model(EXAMPLES / "arm.xml")
    twin = twin_of(model)
    fn, tol, unit = twin.errors["hand_position"]
    Xp = np.zeros((3, model.nx))
    Xs = Xp.copy()
    Xs[2, model.slices["shoulder"][0]] = 0.1  # the shoulder 0.1 rad off at the last node
    e = fn(Xp, Xs)
    p = model.site_position("hand")
    moved = np.linalg.norm(np.asarray(p(Xs[2]) - p(Xp[2])).ravel())
    assert e[:2] == pytest.approx([0.0, 0.0]) and e[2] == pytest.approx(moved) and moved > 0.01
    assert (tol, unit) == (0.05, "m")


def test_a_bodys_position_and_orientation_goal_is_reached_on_the_group(tmp_path):
    """Only a site could be a target, and only its position: a body's frame is one now, and a
    goal orientation ``goal_quat`` is held on SO(3) (R_goalᵀ R = I) at the end. The arm's
    forearm is sent to the pose it has at shoulder −0.3, elbow 0.9 rad, given as a position and
    a quaternion; the rows a planar arm cannot move (its frame never tilts out of its plane)
    are left out, not posed as zero rows."""
    from planner.lie import quat
    from planner.planning import plan_task

    model = Model(EXAMPLES / "arm.xml")
    q = np.zeros(model.nx)
    q[model.slices["shoulder"][0]], q[model.slices["elbow"][0]] = -0.3, 0.9
    p, R = (np.asarray(v) for v in model.frame_pose(body="fore")(q))
    w = np.asarray(quat.from_dcm(ca.DM(R))).ravel()
    task = tmp_path / "pose.toml"
    goal, rotation = [float(v) for v in p.ravel()], [float(v) for v in w]
    task.write_text(f"""[task]\nstart = {{ shoulder = -1.5707963, elbow = 0.0 }}\nbody = "fore"
site_goal = {goal}\ngoal_quat = {rotation}\nsite_final = true\nhorizon = 1.0
orientation_weight = 0.1\n[transcription]\nintervals = 20\n""")
    out = plan_task(system_for(EXAMPLES / "arm.xml"), load_config(EXAMPLES / "arm.xml", task))
    assert out.result.status.value == "success"
    end = out.plan.states[-1]
    pe, Re = (np.asarray(v) for v in model.frame_pose(body="fore")(end))
    assert np.linalg.norm(pe - p) < 1e-6
    angle = np.arccos(np.clip((np.trace(R.T @ Re) - 1) / 2, -1, 1))
    assert angle < 1e-5
    assert end[model.slices["shoulder"][0]][0] + end[model.slices["elbow"][0]][0] == \
        pytest.approx(0.6, abs=1e-5)  # the forearm's angle in the plane: shoulder + elbow
    turned = tmp_path / "turned.toml"  # the cart-pole's cart only slides: it cannot turn
    turned.write_text('[task]\nbody = "cart"\nsite_goal = [0.0, 0.0, 1.0]\nsite_final = true\n'
                      'goal_quat = [0.9238795, 0.0, 0.3826834, 0.0]\n')
    cartpole = EXAMPLES / "cartpole.xml"
    with pytest.raises(ConfigError, match=r"task\.goal_quat: the model cannot turn body 'cart'"):
        system_for(cartpole).build(load_config(cartpole, turned))
    bad = tmp_path / "bad.toml"
    bad.write_text('[task]\nbody = "nowhere"\nsite_final = true\n')
    with pytest.raises(ConfigError, match=r"task\.body: no moving body 'nowhere'"):
        plan_task(system_for(EXAMPLES / "arm.xml"), load_config(EXAMPLES / "arm.xml", bad))
