"""A user's model planned through its own contacts with the ground (``task.contacts =
"implicit"``): the contact dynamics against MuJoCo's, the refusals, and a two-link leg's hop
replayed in its own file."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from planner.errors import ConfigError, ModelError
from planner.ocp.complementarity import forces
from planner.systems.mjcf_model import load_config, system_for
from planner.systems.mjcf_model.model import Model
from planner.systems.mjcf_model.problem import build

LEG = Path(__file__).parents[2] / "docs" / "examples" / "leg.xml"
HOP = """
[task]
contacts = "implicit"
start_keyframe = "stand"
goal = { x = 0.3, z = 0.55654954, hip = 0.5, knee = -1.0 }
horizon = 0.8

[transcription]
integrator = "semi_implicit_euler"
intervals = 40
"""


def _task(tmp_path: Path, text: str = HOP) -> Path:
    path = tmp_path / "hop.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("law", ["sticking", "coulomb"])
def test_the_contact_dynamics_are_mujocos_with_the_contact_forces_applied(law):
    model = Model(LEG)
    contacts = model.contact_points(law)
    ode = model.contact_ode(contacts)
    m = mujoco.MjModel.from_xml_path(str(LEG))
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    d = mujoco.MjData(m)
    points = {p.name: p for p in model.ground_points()}
    rng = np.random.default_rng(7)
    for _ in range(3):
        q, v = m.qpos0 + rng.normal(scale=0.3, size=m.nq), rng.normal(size=m.nv)
        u, z = rng.uniform(-1, 1, m.nu), rng.uniform(0, 5, sum(c.size for c in contacts))
        d.qpos[:], d.qvel[:], d.ctrl[:] = q, v, u
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        qfrc = np.zeros(m.nv)
        for c, (lam_t, lam_n) in zip(contacts, forces(z, contacts), strict=True):
            p = points[c.name]
            b = m.body(p.body).id
            R = d.xmat[b].reshape(3, 3)
            at = d.xpos[b] + R @ p.local - p.radius * p.normal
            f = float(lam_t) * model.ground_tangent + float(lam_n) * p.normal
            mujoco.mj_applyFT(m, d, f, np.zeros(3), at, b, qfrc)
        d.qfrc_applied[:] = qfrc
        mujoco.mj_forward(m, d)
        xdot = np.asarray(ode(np.r_[q, v], u, z)).ravel()
        np.testing.assert_allclose(xdot[m.nq:], d.qacc, rtol=1e-9, atol=1e-9)


def test_the_leg_moves_in_a_plane_along_x():
    np.testing.assert_allclose(np.abs(Model(LEG).ground_tangent), [1.0, 0.0, 0.0], atol=1e-12)


def test_a_contact_implicit_task_needs_the_time_stepping_integrator(tmp_path):
    with pytest.raises(ConfigError, match="semi_implicit_euler"):
        load_config(LEG, _task(tmp_path, HOP.replace("semi_implicit_euler", "rk4")))


def test_a_start_inside_the_ground_is_refused_naming_the_geom(tmp_path):
    task = _task(tmp_path, HOP.replace('start_keyframe = "stand"',
                                       "start = { z = 0.5, hip = 0.5, knee = -1.0 }"))
    with pytest.raises(ConfigError, match=r"geom 'foot' .* mm into the ground"):
        build(load_config(LEG, task))


def test_a_model_that_turns_in_3d_is_refused_for_contact_implicit_planning(tmp_path):
    ball = LEG.read_text().replace('<joint name="hip" type="hinge" axis="0 1 0" '
                                   'range="-1.5 1.5"/>', '<joint name="hip" type="ball"/>')
    ball = ball.replace('<motor name="hip" joint="hip" gear="25" ctrlrange="-1 1"/>', "")
    ball = ball.replace('qpos="0 0.55655 0.5 -1.0"', 'qpos="0 0.55655 1 0 0 0 -1.0"')
    path = tmp_path / "ball_leg.xml"
    path.write_text(ball)
    task = HOP.replace("hip = 0.5, ", "")
    with pytest.raises(ModelError, match="joint 'hip' is a ball joint"):
        build(load_config(path, _task(tmp_path, task)))


def test_a_staged_plan_keeps_what_its_build_records(tmp_path):
    """A σ homotopy's plan once lost its build's ``extra`` (the model's SHA-256 among it)."""
    from planner.planning import plan_task

    config = load_config(LEG, _task(tmp_path, HOP.replace(
        "horizon = 0.8", "horizon = 0.8\nsigma_start = 1e-2\nsigma = 1e-3")))
    outcome = plan_task(system_for(LEG), config)
    assert outcome.result.status.converged
    extra = outcome.plan.extra
    assert [s["stage"] for s in extra["stages"]] == ["sigma_1e-02", "sigma_1e-03"]
    assert extra["contacts"] == "implicit"
    assert extra["mjcf_sha256"] == Model(LEG).digest
    assert set(extra["complementarity"]["contacts"]) == {"foot", "torso"}


def test_the_guess_holds_the_start_at_rest_on_its_foot(tmp_path):
    """The contact-implicit guess stands still: its controls and the foot's force balance
    gravity at the start, so that every interval's dynamics hold at the guess."""
    b = build(load_config(LEG, _task(tmp_path)))
    phase, guess = b.problem.phases[0], b.guess["motion"]
    xdot = np.asarray(phase.ode(guess.states[0], guess.controls[0], guess.algebraic[0])).ravel()
    np.testing.assert_allclose(xdot, 0.0, atol=1e-9)
    names = [c.name for c in b.problem.contact_points]
    foot = sum(c.size for c in b.problem.contact_points[:names.index("foot")])
    assert guess.algebraic[0][foot] > 0  # the foot carries the weight


def test_task_bounds_keep_a_joint_within_them_and_refuse_a_start_outside(tmp_path):
    text = HOP.replace("horizon = 0.8", "horizon = 0.8\nbounds = { hip = [0.2, 0.8] }")
    b = build(load_config(LEG, _task(tmp_path, text)))
    names = list(b.problem.state_names)
    assert (b.problem.x_lb[names.index("hip")], b.problem.x_ub[names.index("hip")]) == (0.2, 0.8)
    for bad, why in (("hip = [0.6, 0.8]", "task.start: joint 'hip' at 0.5 is outside"),
                     ("knee = [0.1, 0.0]", "low < high"), ("ankle = [0, 1]", "no joint")):
        with pytest.raises(ConfigError, match=why):
            build(load_config(LEG, _task(tmp_path, HOP.replace(
                "horizon = 0.8", f"horizon = 0.8\nbounds = {{ {bad} }}"))))


def test_two_stage_plans_on_the_contact_schedule_its_first_stage_found(tmp_path):
    """``strategy = "two_stage"``: the homotopy to σ = 1e-3, its schedule read off, then the
    plan on that schedule: the foot exactly on the floor in each stance (pressing on it),
    above it and free of force in each flight, the durations free and summing to the
    horizon, and the plan's stances those of its phases."""
    from planner.planning import plan_task
    from validate.contacts import planned_stances

    config = load_config(LEG, _task(tmp_path, HOP.replace(
        "horizon = 0.8", "horizon = 0.8\nstrategy = \"two_stage\"")))
    outcome = plan_task(system_for(LEG), config)
    assert outcome.result.status.converged
    plan = outcome.plan
    stages = [s["stage"] for s in plan.extra["stages"]]
    assert stages == ["sigma_1e00", "sigma_1e-01", "sigma_1e-02", "sigma_1e-03", "scheduled"]
    assert plan.extra["derived_from"]["stage"] == "sigma_1e-03"
    schedule = plan.config["task"]["schedule"]
    assert len(schedule) == len(plan.phases) >= 3  # a flight at least, between two stances
    assert [bool(held) for _, held in schedule][:3] == [True, False, True]
    assert sum(ph.stop - ph.start for ph in plan.phases) == len(plan.controls)
    assert plan.t[-1] == pytest.approx(0.8, abs=1e-9)
    model = Model(LEG)
    foot = next(c for c in model.contact_points("sticking") if c.name == "foot")
    gaps = np.asarray(foot.gap.map(len(plan.t))(plan.states.T)).ravel()
    normal = np.asarray(plan.extra["contact_forces"]["foot"]["normal"])
    weight = model.moving_mass * 9.81
    for ph, (_, held) in zip(plan.phases, schedule, strict=True):
        ends = gaps[ph.start + 1:ph.stop + 1]  # each interval's end state
        if held:
            np.testing.assert_allclose(ends, 0.0, atol=1e-7)
            assert normal[ph.start:ph.stop].min() >= 0.01 * weight - 1e-6
        else:
            assert ends.min() > -1e-7
            np.testing.assert_allclose(normal[ph.start:ph.stop], 0.0, atol=1e-7)
    # each phase's step within half its planned length either way (the time stepping's
    # error is not the optimum's to exploit), and the plan says which phases a bound shaped
    h = 0.8 / len(plan.controls)
    for ph in plan.phases:
        n = ph.stop - ph.start
        assert n * h * 0.5 - 1e-9 <= plan.t[ph.stop] - plan.t[ph.start] <= n * h * 1.5 + 1e-9
    assert isinstance(plan.extra["complementarity"]["on_duration_bound"], list)
    runs = planned_stances(plan)["foot"]
    assert runs[0][0] == 0.0 and runs[-1][1] == pytest.approx(0.8)
    assert len(runs) == sum(1 for _, held in schedule if held)
    assert plan.extra["complementarity"]["residual"] < 1e-6


def test_a_schedule_naming_no_contact_point_is_refused(tmp_path):
    text = HOP.replace("horizon = 0.8", "horizon = 0.8\nschedule = [[0.4, [\"foot\"]], "
                       "[0.4, [\"heel\"]]]")
    with pytest.raises(ConfigError, match=r"task.schedule\[1\]: no contact point 'heel'"):
        build(load_config(LEG, _task(tmp_path, text)))
    text = HOP.replace("horizon = 0.8", "horizon = 0.8\nstrategy = \"two_stage\"\n"
                       "friction_law = \"coulomb\"")
    with pytest.raises(ConfigError, match="stances stick"):
        load_config(LEG, _task(tmp_path, text))
