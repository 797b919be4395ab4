"""Every shipped scenario's verdict can fail: for each, a plan and a disturbance added on the
command line for which ``twinplan validate`` exits 8 and says which criterion failed. (The
compass gait's ``noise`` scenario, whose verdict is a robust plan's claims, is shown failing in
tests/systems/test_compass_gait_robust.py, beside the robust plan it needs.)"""

from pathlib import Path

import pytest

from planner import systems
from tests.cli.test_plan_cli import twinplan

EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"
ELSEWHERE = {("compass_gait", "noise")}


def _push(body: str, newtons: float, direction: str, start: float = 0.3,
          duration: float = 0.2) -> str:
    return (f"kind=push body={body} start={start} duration={duration} magnitude={newtons} "
            f"direction={direction}")


# (system, scenario) -> (how to plan: twinplan plan arguments, the plan file, a push that
# the plan does not survive, draws)
CASES = {
    ("cart_pendulum", "nominal"): (("cart_pendulum", "--task", "swing_up"), "plan.json",
                                   _push("pendulum", 20.0, "[1,0,0]"), 1),
    ("cart_pendulum", "pushes"): (("cart_pendulum", "--task", "swing_up"), "plan.json",
                                  _push("pendulum", 20.0, "[1,0,0]"), 2),
    ("compass_gait", "nominal"): (("compass_gait", "--task", "passive"), "plan.json",
                                  _push("hip", 100.0, "[-1,0,0]"), 1),
    ("compass_gait", "pushes"): (("compass_gait", "--task", "passive"), "plan.json",
                                 _push("hip", 100.0, "[-1,0,0]"), 2),
    ("compass_gait", "push_recovery"): (("compass_gait", "--task", "passive"), "plan.json",
                                        _push("hip", 100.0, "[-1,0,0]"), 1),
    ("hopper", "nominal"): (("hopper", "--task", "hop"), "plan.json",
                            _push("body", 200.0, "[0,0,-1]", start=0.1), 1),
    ("biped", "nominal"): (("biped", "--task", "run", "--set", "solver.max_iter=3"),
                           "plan.failed.json", _push("trunk", 500.0, "[-1,0,0]", start=0.05),
                           1),
    ("mjcf_model", "nominal"): (("--mjcf", str(EXAMPLES / "acrobot.xml"), "--task",
                                 str(EXAMPLES / "acrobot_swing_up.toml")), "plan.json",
                                _push("lower_arm", 20.0, "[1,0,0]"), 1),
}


def test_every_shipped_scenario_has_a_case():
    shipped = {(name, s) for name, system in systems.load_all().items()
               for s in system.scenarios()}
    shipped |= {("mjcf_model", s.stem) for s in
                (Path(systems.__file__).parent / "mjcf_model" / "scenarios").glob("*.toml")}
    assert shipped == set(CASES) | ELSEWHERE


@pytest.fixture(scope="module")
def plans(tmp_path_factory):
    root, made = tmp_path_factory.mktemp("plans"), {}

    def plan(args: tuple, name: str) -> Path:
        if args not in made:
            out = root / f"p{len(made)}"
            r = twinplan("plan", *args, "--out", str(out), "--run-id", "r")
            assert r.returncode in (0, 5), r.stderr
            made[args] = next(out.rglob(name))
        return made[args]

    return plan


@pytest.mark.parametrize(("system", "scenario"), sorted(CASES))
def test_the_shipped_scenario_fails_a_plan_it_should(system, scenario, plans, tmp_path):
    args, name, push, draws = CASES[(system, scenario)]
    plan = plans(args, name)
    r = twinplan("validate", str(plan), "--scenario", scenario, "--disturbance", push,
                 "--draws", str(draws), "--record", "none", "--out", str(tmp_path),
                 "--run-id", "v")
    assert r.returncode == 8, (r.returncode, r.stderr)
    assert "criteria not met" in r.stderr or "claim not met" in r.stderr
