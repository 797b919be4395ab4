"""``twinplan plan|run --mjcf FILE --task TASK.toml``: your own model end to end, and its bad
inputs as one line with their exit code and nothing under a final name."""

import json
from pathlib import Path

import pytest

from tests.cli.test_plan_cli import twinplan

EXAMPLES = Path(__file__).parents[2] / "docs" / "examples"
ACROBOT = str(EXAMPLES / "acrobot.xml")
SWING_UP = str(EXAMPLES / "acrobot_swing_up.toml")


@pytest.mark.parametrize(("model", "task"), [
    ("acrobot.xml", "acrobot_swing_up.toml"),
    ("cartpole.xml", "cartpole_swing_up.toml"),
    ("arm.xml", "arm_reach.toml"),  # a site's goal position
    ("floating_arm.xml", "floating_arm_fold.toml"),  # a free joint and a ball joint
])
def test_the_examples_plan_and_pass_in_their_twins(tmp_path, model, task):
    r = twinplan("run", "--mjcf", str(EXAMPLES / model), "--task", str(EXAMPLES / task),
                 "--out", str(tmp_path), "--run-id", "r")
    assert r.returncode == 0, r.stderr
    run = tmp_path / f"mjcf.{Path(model).stem}" / "r"
    rep = json.loads((run / "report.json").read_text())
    assert rep["exit_code"] == 0 and rep["validation"]["passed"]
    assert rep["plan"]["status"] == "success"
    assert {"plan.json", "replay.mcap", "view.rrd", "report.md"} <= {p.name for p in
                                                                     run.iterdir()}
    # a saved plan is validated again from its run directory alone
    r = twinplan("validate", str(run), "--out", str(tmp_path), "--run-id", "again")
    assert r.returncode == 0, r.stderr


def test_a_plan_whose_model_file_changed_is_refused(tmp_path):
    model = tmp_path / "acrobot.xml"
    model.write_text(Path(ACROBOT).read_text())
    r = twinplan("plan", "--mjcf", str(model), "--task", SWING_UP, "--out", str(tmp_path),
                 "--run-id", "r", "--set", "transcription.intervals=20")
    assert r.returncode == 0, r.stderr
    model.write_text(model.read_text().replace('gear="10"', 'gear="12"'))
    r = twinplan("validate", str(tmp_path / "mjcf.acrobot" / "r"), "--out", str(tmp_path))
    assert r.returncode == 3
    assert "changed since the plan was made" in r.stderr and len(r.stderr.splitlines()) == 1


def test_a_plan_made_in_one_checkout_replays_in_another(tmp_path):
    import shutil

    first, second = tmp_path / "first", tmp_path / "second"
    (first / "models").mkdir(parents=True)
    shutil.copy(ACROBOT, first / "models" / "acrobot.xml")
    shutil.copy(SWING_UP, first / "models" / "swing_up.toml")
    r = twinplan("plan", "--mjcf", "models/acrobot.xml", "--task", "models/swing_up.toml",
                 "--out", "logs", "--run-id", "r", cwd=first)
    assert r.returncode == 0, r.stderr
    plan = json.loads((first / "logs" / "mjcf.acrobot" / "r" / "plan.json").read_text())
    assert plan["config"]["model"]["mjcf"] == "models/acrobot.xml"
    shutil.copytree(first, second)
    shutil.rmtree(first)
    r = twinplan("validate", "logs/mjcf.acrobot/r", "--out", "logs", "--run-id", "v",
                 cwd=second)
    assert r.returncode == 0, r.stderr
    r = twinplan("validate", str(second / "logs/mjcf.acrobot/r"), "--out", str(tmp_path),
                 cwd=tmp_path)
    assert r.returncode == 3 and "no such MJCF file (relative to" in r.stderr


def _task(tmp_path, text: str) -> str:
    path = tmp_path / "task.toml"
    path.write_text(text)
    return str(path)


def _model(tmp_path, text: str) -> str:
    path = tmp_path / "model.xml"
    path.write_text(text)
    return str(path)


BAD = {
    "malformed task": (lambda t: ACROBOT, lambda t: _task(t, "[task\nhorizon = 1"), 2,
                       "invalid TOML"),
    "unknown joint": (lambda t: ACROBOT, lambda t: _task(t, "[task]\ngoal = { knee = 1.0 }"),
                      2, "no joint 'knee'"),
    "unknown keyframe": (lambda t: ACROBOT, lambda t: _task(t, '[task]\nstart_keyframe = "x"'),
                         2, "no keyframe 'x'"),
    "unknown key": (lambda t: ACROBOT, lambda t: _task(t, "[task]\nhorizn = 1.0"), 2,
                    "task.horizn: unknown key"),
    # the joint's range (degrees in the file, radians compiled), not an infeasible solve
    "goal outside a joint's range": (
        lambda t: _model(t, Path(ACROBOT).read_text().replace(
            '<joint name="elbow"/>', '<joint name="elbow" range="-60 60"/>')),
        lambda t: _task(t, "[task]\ngoal = { elbow = 1.5 }"), 2,
        "task.goal: joint 'elbow' at 1.5 rad is outside its range [-1.0472, 1.0472]"),
    "start outside a joint's range": (
        lambda t: _model(t, Path(ACROBOT).read_text().replace(
            '<joint name="elbow"/>', '<joint name="elbow" range="-60 60"/>')),
        lambda t: _task(t, "[task]\nstart = { elbow = -2 }"), 2,
        "task.start: joint 'elbow' at -2 rad is outside its range [-1.0472, 1.0472]"),
    # inside the range but inside the joint's margin too, where MuJoCo's limit already acts
    "goal within a joint's margin": (
        lambda t: _model(t, Path(ACROBOT).read_text().replace(
            '<joint name="elbow"/>', '<joint name="elbow" range="-60 60" margin="0.1"/>')),
        lambda t: _task(t, "[task]\ngoal = { elbow = 1.0 }"), 2,
        "task.goal: joint 'elbow' at 1 rad is outside its range [-0.947198, 0.947198] (its "
        "range less its margin 0.1)"),
    "qpos0 outside a joint's range": (  # Gymnasium's ant: its ankles' ranges exclude 0
        lambda t: _model(t, Path(ACROBOT).read_text().replace(
            '<joint name="elbow"/>', '<joint name="elbow" range="30 70"/>')),
        lambda t: _task(t, "[task]\ngoal = { shoulder = 0.5 }"), 2,
        "task.start: joint 'elbow' at 0 rad is outside its range [0.523599, 1.22173] in "),
    "MuJoCo rejects it": (lambda t: _model(t, "<mujoco><worldbody><body>"), lambda t: SWING_UP,
                          3, "model.xml"),
    "a refused element": (lambda t: _model(t, Path(ACROBOT).read_text().replace(
        "<actuator>", '<equality><joint joint1="shoulder" joint2="elbow"/></equality>'
        "<actuator>")), lambda t: SWING_UP, 3, "equality"),
    "no such model": (lambda t: str(t / "none.xml"), lambda t: SWING_UP, 3, "no such MJCF"),
    # dry friction, which the planner's dynamics leave out: refused unless asked to ignore it
    "frictionloss": (lambda t: _model(t, Path(ACROBOT).read_text().replace(
        '<joint name="elbow"/>', '<joint name="elbow" frictionloss="0.2"/>')),
        lambda t: SWING_UP, 3, "joint 'elbow' has frictionloss 0.2"),
}


@pytest.mark.parametrize("case", list(BAD))
@pytest.mark.parametrize("command", ["plan", "run"])
def test_bad_input_is_one_line_with_its_exit_code_and_leaves_no_file_nor_empty_run_folder(
        tmp_path, case, command):
    model, task, code, message = BAD[case]
    out = tmp_path / "logs"
    r = twinplan(command, "--mjcf", model(tmp_path), "--task", task(tmp_path),
                 "--out", str(out))
    assert r.returncode == code, r.stderr
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.stderr
    assert not out.exists(), sorted(out.rglob("*"))  # plan left an empty mjcf.<model>/ here


def test_a_system_and_a_model_together_are_a_usage_error(tmp_path):
    r = twinplan("plan", "cart_pendulum", "--mjcf", ACROBOT, "--task", SWING_UP,
                 "--out", str(tmp_path))
    assert r.returncode == 2 and "not both" in r.stderr


CONTACT = """<mujoco><worldbody><geom name="floor" type="plane" size="2 2 0.1"/>
  <body name="link" pos="0 0 0.5"><joint name="hinge" axis="0 1 0"/>
  <geom name="link" type="capsule" fromto="0 0 0 0 0 -0.6" size="0.03" mass="1"/></body>
  </worldbody><actuator><motor name="m" joint="hinge" ctrlrange="-5 5"/></actuator></mujoco>"""


def test_a_model_that_can_touch_is_planned_contact_free_with_one_warning(tmp_path):
    task = _task(tmp_path, "[task]\ngoal = { hinge = 0.5 }\nhorizon = 1.0\n"
                           "[transcription]\nintervals = 20\n")
    r = twinplan("plan", "--mjcf", _model(tmp_path, CONTACT), "--task", task,
                 "--out", str(tmp_path / "logs"), "--run-id", "r")
    assert r.returncode == 0, r.stderr
    warnings = [line for line in r.stderr.splitlines() if line.startswith("warning:")]
    assert warnings == [f"warning: {tmp_path / 'model.xml'}: geoms 'floor' and 'link' can "
                        "touch in the twin; the plan is contact-free"]
    plan = json.loads((tmp_path / "logs" / "mjcf.model" / "r" / "plan.json").read_text())
    assert plan["extra"]["contact_free"] == {"pairs": 1, "example": ["floor", "link"]}
    r = twinplan("validate", str(tmp_path / "logs" / "mjcf.model" / "r"), "--out",
                 str(tmp_path / "logs"), "--run-id", "v", cwd=tmp_path)
    assert r.returncode in (0, 8), r.stderr  # the twin's floor is real; the verdict is its own
    report = (tmp_path / "logs" / "mjcf.model" / "v" / "report.md").read_text()
    assert "**Planned contact-free**: the twin can make contacts the plan does not know about " \
           "(1 geom pair(s), e.g. `floor` and `link`)." in report
    r = twinplan("plan", "--mjcf", str(tmp_path / "model.xml"), "--task", task,
                 "--out", str(tmp_path / "refused"), "--contacts", "refuse")
    assert r.returncode == 3 and "(--contacts refuse)" in r.stderr
    assert not (tmp_path / "refused").exists()


def test_every_disturbance_kind_applies_to_an_mjcf_model(tmp_path):
    arm, reach = str(EXAMPLES / "arm.xml"), str(EXAMPLES / "arm_reach.toml")
    r = twinplan("plan", "--mjcf", arm, "--task", reach, "--out", str(tmp_path), "--run-id", "p")
    assert r.returncode == 0, r.stderr
    scenario = tmp_path / "all.toml"
    scenario.write_text("""[scenario]
description = "every kind at once"
[[disturbance]]
kind = "push"
body = "fore"
start = 0.2
duration = 0.02
force = [0.0, 0.0, 1.0]
[[disturbance]]
kind = "parameter"
body = "fore"
mass_scale = [0.95, 1.05]
[[disturbance]]
kind = "actuator"
noise_std = [0.01, 0.01]
[[disturbance]]
kind = "initial_error"
joints = ["shoulder"]
qpos_std = [0.01]
qvel_std = [0.0]
[[disturbance]]
kind = "force_noise"
joints = ["elbow"]
intensity = [0.001]
""")
    r = twinplan("validate", str(tmp_path / "mjcf.arm" / "p"), "--scenario", str(scenario),
                 "--draws", "2", "--jobs", "1", "--out", str(tmp_path), "--run-id", "v")
    assert r.returncode in (0, 8), r.stderr
    draws = [json.loads(line) for line in
             (tmp_path / "mjcf.arm" / "v" / "draws.jsonl").read_text().splitlines()]
    for d in draws:
        applied = d["disturbances"]
        assert applied["parameters"][0]["body"] == "fore"
        assert applied["initial"][0]["joint"] == "shoulder"
        assert applied["pushes"] and applied["pushes"][0]["body"] == "fore"
    bad = twinplan("validate", str(tmp_path / "mjcf.arm" / "p"), "--out", str(tmp_path),
                   "--disturbance", "kind=push body=hip start=0.1 duration=0.1 force=[1,0,0]")
    assert bad.returncode == 2 and "'hip'" in bad.stderr


def test_a_joint_too_stiff_for_the_steps_is_one_warning_line(tmp_path):
    damped = tmp_path / "floating_arm.xml"
    damped.write_text((EXAMPLES / "floating_arm.xml").read_text().replace(
        'type="ball" damping="0"', 'type="ball" damping="0.02"'))
    r = twinplan("plan", "--mjcf", str(damped), "--task", str(EXAMPLES / "floating_arm_fold.toml"),
                 "--out", str(tmp_path / "logs"), "--set", "solver.max_iter=1")
    warnings = [line for line in r.stderr.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "joint 'tail' is damped" in warnings[0]
    assert warnings[0].endswith("transcription.substeps = 4 or more")


def test_unnamed_elements_break_validation_after_a_successful_plan(tmp_path):
    """Gymnasium's reacher leaves its actuators unnamed: the plan called them ``actuator0``, the
    twin could not find that name, and a successful plan ended in exit 3 with no report. The
    planner and the twin name a file's unnamed elements the same way now."""
    text = (Path(ACROBOT).read_text()
            .replace('<motor name="elbow" joint="elbow"', '<motor joint="elbow"')
            .replace('<body name="lower_arm" pos="0 0 1">', '<body pos="0 0 1">')
            .replace('<geom name="lower_arm" ', '<geom '))
    assert 'name="elbow" joint' not in text and 'name="lower_arm"' not in text
    # a named element holding an unnamed one's generated name: the generated one gives way
    text = text.replace('<site name="tip" pos="0 0 1"/>', '<site name="tip" pos="0 0 1"/>'
                        '<body name="body2" pos="0 0 1"><geom size="0.01" type="sphere" '
                        'mass="0.001"/></body>')
    model = tmp_path / "unnamed.xml"
    model.write_text(text)
    task = _task(tmp_path, "[task]\nstart_keyframe = \"hanging\"\ngoal = { elbow = 0.2 }\n"
                           "goal_at_rest = false\nhorizon = 0.5\n[transcription]\nintervals = 10\n")
    r = twinplan("run", "--mjcf", str(model), "--task", task, "--out", str(tmp_path),
                 "--run-id", "r")
    assert r.returncode in (0, 8), r.stderr
    run = tmp_path / "mjcf.unnamed" / "r"
    plan = json.loads((run / "plan.json").read_text())
    assert plan["control_names"] == ["actuator0"]
    assert (run / "report.json").exists() and (run / "replay.mcap").exists()
    from planner.multibody.mjcf import compile_mjcf

    m = compile_mjcf(model)
    assert [m.body(i).name for i in range(m.nbody)] == ["world", "upper_arm", "body2_",
                                                        "body2"]


def test_frictionloss_is_never_silently_dropped_from_a_plan(tmp_path):
    """A model's frictionloss was loaded and left out of the plan without a word (dm_control's
    finger); refused by default now, and planned without it only when asked, said in one line,
    in the plan and in the report."""
    model = _model(tmp_path, Path(ACROBOT).read_text().replace(
        '<joint name="elbow"/>', '<joint name="elbow" frictionloss="0.2"/>'))
    task = _task(tmp_path, "[task]\nstart_keyframe = \"hanging\"\ngoal = { elbow = 0.2 }\n"
                           "horizon = 0.5\n[transcription]\nintervals = 10\n")
    r = twinplan("run", "--mjcf", model, "--task", task, "--out", str(tmp_path),
                 "--run-id", "r", "--frictionloss", "ignore")
    assert r.returncode in (0, 8), r.stderr
    assert [line for line in r.stderr.splitlines() if "frictionloss" in line] == [
        f"warning: {model}: joint 'elbow': frictionloss 0.2 left out of the plan "
        "(--frictionloss ignore); the twin applies it"]
    run = tmp_path / "mjcf.model" / "r"
    plan = json.loads((run / "plan.json").read_text())
    assert plan["extra"]["frictionloss_ignored"] == [{"element": "joint 'elbow'",
                                                       "frictionloss": 0.2}]
    assert "**Planned without dry friction**" in (run / "report.md").read_text()
    r = twinplan("plan", "cart_pendulum", "--task", "swing_up", "--frictionloss", "ignore",
                 "--out", str(tmp_path))
    assert r.returncode == 2 and "applies to a model given with --mjcf" in r.stderr


def test_a_plan_riding_a_joints_range_limit_is_said_in_one_line(tmp_path):
    """Gymnasium's inverted double pendulum: the plan rode the slider's range end, where
    MuJoCo's soft limit pushed the replay off it (error 1e-7 to 1e-2 at 0.80 s); nothing warned."""
    import math

    model = _model(tmp_path, Path(ACROBOT).read_text().replace(
        '<joint name="elbow"/>', '<joint name="elbow" range="-60 60"/>'))
    end = math.radians(60)
    task = _task(tmp_path, f"[task]\ngoal = {{ elbow = {end!r} }}\nhorizon = 1.0\n"
                           "[transcription]\nintervals = 10\n")
    r = twinplan("plan", "--mjcf", model, "--task", task, "--out", str(tmp_path), "--run-id", "r")
    assert r.returncode == 0, r.stderr
    [line] = [x for x in r.stderr.splitlines() if "range limit" in x]
    assert line.startswith(f"warning: {model}: joint 'elbow' rides its range limit at ")
    assert "t = 1 s" in line  # the goal's node, at the end
    task = _task(tmp_path, "[task]\ngoal = { elbow = 0.5 }\nhorizon = 1.0\n"
                           "[transcription]\nintervals = 10\n")
    r = twinplan("plan", "--mjcf", model, "--task", task, "--out", str(tmp_path), "--run-id", "s")
    assert r.returncode == 0 and "range limit" not in r.stderr, r.stderr


def test_the_legs_hop_touches_down_in_its_twin_when_the_plan_says(tmp_path):
    """The two-link leg planned through its own contact with the floor (``contacts =
    "implicit"``, no schedule given): the solver finds a flight, and the twin, the same file,
    lands within 10 ms of the plan's touchdown, makes as many stances and follows the plan."""
    r = twinplan("run", "--mjcf", str(EXAMPLES / "leg.xml"), "--task",
                 str(EXAMPLES / "leg_hop.toml"), "--out", str(tmp_path), "--run-id", "r")
    assert r.returncode == 0, r.stderr  # every criterion met, the contact schedule's too
    rep = json.loads((tmp_path / "mjcf.leg" / "r" / "report.json").read_text())
    assert rep["plan"]["status"] == "success"
    assert rep["complementarity"]["residual"] < 1e-5
    schedule = rep["validation"]["metrics"]["contact_schedule"]
    assert schedule["torso"]["planned"] == schedule["torso"]["twin"] == []  # never down
    planned, twin = schedule["foot"]["planned"], schedule["foot"]["twin"]
    assert len(planned) >= 2 and len(twin) == len(planned)
    assert planned[0][1] < planned[1][0]  # a flight between the first two stances
    assert abs(twin[1][0] - planned[1][0]) < 0.01
    # the torso–foot pair is one the plan leaves out, and the report says so as such
    assert "**Contacts not planned**" in (tmp_path / "mjcf.leg" / "r" / "report.md").read_text()
    # the Rerun view plots the foot's planned normal force beside the simulated one
    from rerun.chunk import RrdReader

    entities = {c.entity_path for c in RrdReader(str(tmp_path / "mjcf.leg" / "r" / "view.rrd"))
                .stream().to_chunks()}
    assert {"/plots/contact_force/foot/plan", "/plots/contact_force/foot/sim"} <= entities
