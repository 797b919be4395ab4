"""The system contract (docs/adding_a_system.md), checked over every registered system: each task
preset builds and plans (with a few iterations: the pipeline, not the optimum), each plan
re-loads bit for bit, the twin map round-trips the plan's states through MuJoCo's qpos/qvel and
its controls through the actuators' ctrl, and each shipped scenario loads and checks against
the twin."""

import mujoco
import numpy as np
import pytest

from planner import systems
from planner.config import to_dict
from planner.ocp.plan import Plan
from planner.ocp.problem import Build, call
from planner.planning import plan_task
from validate import scenario as scenario_mod
from validate.conventions import TwinMap
from validate.validate_run import check_campaign, check_plan_for

REGISTRY = systems.load_all()
PRESETS = [(name, task) for name, s in sorted(REGISTRY.items()) for task in s.tasks()]
SCENARIOS = [(name, sc) for name, s in sorted(REGISTRY.items()) for sc in s.scenarios()]
FAST = ["solver.max_iter=2"]  # the pipeline end to end, not the optimum


@pytest.fixture(scope="module")
def plans(tmp_path_factory):
    """One quick plan per system (its first task preset), saved and re-loaded."""
    out = {}
    for name, system in REGISTRY.items():
        task = system.tasks()[0]
        outcome = plan_task(system, system.load_config(task, FAST))
        out[name] = outcome.plan.save(tmp_path_factory.mktemp(name) / "plan.json")
    return out


@pytest.mark.parametrize(("name", "task"), PRESETS)
def test_every_preset_builds_a_problem_with_a_guess_per_phase(name, task):
    system = REGISTRY[name]
    build = system.build(system.load_config(task))
    assert isinstance(build, Build)
    problem = build.problem
    assert set(build.guess) == {p.name for p in problem.phases}
    for phase in problem.phases:
        g = build.guess[phase.name]
        assert g.states.shape == (phase.intervals + 1, problem.nx)
        assert g.controls.shape == (phase.intervals, problem.nu)
        assert np.all(np.isfinite(g.states)) and np.all(np.isfinite(g.controls))
        z = g.algebraic[0] if g.algebraic is not None else np.zeros(phase.nz)
        params = np.concatenate([np.atleast_1d(q.value) for q in problem.parameters]) \
            if problem.parameters else np.zeros(0)
        xdot = call(phase.ode, x=g.states[0], u=g.controls[0], z=z, p=params)
        assert np.all(np.isfinite(np.array(xdot)))


@pytest.mark.parametrize(("name", "task"), PRESETS)
def test_every_preset_plans_and_its_plan_reloads_bit_for_bit(name, task, tmp_path):
    system = REGISTRY[name]
    config = system.load_config(task, FAST)
    outcome = plan_task(system, config)
    plan = outcome.plan
    failed = plan.extra.get("failed_stage")  # a staged task stopped early: that stage's plan
    if failed:
        config = next(s.config for s in system.stages(config) if s.name == failed)
    assert plan.system == name and plan.task == config.task.kind
    assert plan.config == to_dict(config)
    again = Plan.load(plan.save(tmp_path / "plan.json"))
    assert again.hash == plan.hash
    np.testing.assert_array_equal(again.states, plan.states)
    np.testing.assert_array_equal(again.controls, plan.controls)
    for companion in outcome.companions.values():
        assert Plan.load(companion.save(tmp_path / "c.json")).hash == companion.hash


@pytest.mark.parametrize(("name", "task"), PRESETS)
def test_the_twin_map_round_trips_states(name, task):
    """Every sixth node of the preset's guess (its states lie on the manifold, as a converged
    plan's do) through qpos/qvel and back."""
    system = REGISTRY[name]
    config = system.load_config(task)
    guess = next(iter(system.build(config).guess.values()))
    twin = system.twin(getattr(config.transcription, "rotation", "quat"))
    m = mujoco.MjModel.from_xml_path(str(system.mjcf))
    d = mujoco.MjData(m)
    tmap = TwinMap(m, twin.joints_of_state(guess.states[0]),
                   twin.actuators_of_control(guess.controls[0], 0), twin.bodies)
    for x in guess.states[::6]:
        tmap.set_state(d, twin.joints_of_state(x))
        back = twin.state_of_joints(tmap.state_values(d.qpos, d.qvel), 0)
        np.testing.assert_allclose(back, x, atol=1e-12)


@pytest.mark.parametrize(("name", "task"), PRESETS)
@pytest.mark.parametrize("cycle", [0, 1])
def test_the_twin_map_round_trips_controls(name, task, cycle):
    """Random controls through per-actuator ctrl and back, in both labels of a walker's
    cycles."""
    system = REGISTRY[name]
    config = system.load_config(task)
    guess = next(iter(system.build(config).guess.values()))
    twin = system.twin(getattr(config.transcription, "rotation", "quat"))
    rng = np.random.default_rng(cycle)
    for _ in range(5):
        u = rng.normal(size=guess.controls.shape[1])
        ctrl = twin.actuators_of_control(u, cycle)
        if not ctrl:  # a system without actuators has nothing to read back
            continue
        np.testing.assert_allclose(twin.control_of_actuators(ctrl, cycle), u, rtol=1e-13,
                                   atol=1e-13)


@pytest.mark.parametrize(("name", "scenario"), SCENARIOS)
def test_every_shipped_scenario_checks_against_its_twin(name, scenario, plans, tmp_path):
    system = REGISTRY[name]
    sc = scenario_mod.load(system, scenario)
    check_campaign(system, sc, None, 2)
    path = plans[name]
    if any(k == "force_noise" and s.intensity == "plan" for k, s in sc.disturbances):
        # the noise a robust plan was designed for: a robust plan, planned to convergence
        # (only a converged robust stage carries the noise model its covariance assumed)
        task = next(t for t in system.tasks()
                    if any(getattr(system.load_config(t).task, "noise_intensity", ())))
        outcome = plan_task(system, system.load_config(task))
        assert outcome.result.status.converged
        path = outcome.plan.save(tmp_path / "noisy.json")
    check_plan_for(system, Plan.load(path), path, sc)
