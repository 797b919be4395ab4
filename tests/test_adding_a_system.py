"""The worked example of docs/adding_a_system.md: a bouncing ball defined from the public API
— its MJCF twin, its periodic problem (one flight phase, the ground as guard, the bounce as
jump), a task preset, its twin map and a scenario — registered, planned and validated in its
twin like the shipped systems."""

from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from planner import systems
from planner.config import require
from planner.ocp import Constraint, Phase, Problem
from planner.ocp.problem import Build, Guess
from planner.ocp.settings import SolverConfig, TranscriptionConfig
from planner.planning import plan_task
from planner.systems import Criterion, System, Twin

TWIN = """<mujoco model="ball">
  <!-- a 10 cm ball on a slide joint above the floor: radius chosen; contact solref
       (time constant, damping ratio) = (0.002 s, 0): stiff and without damping, so a bounce
       returns nearly all the energy, as the plan's elastic jump assumes -->
  <option timestep="0.0005"/>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1" solref="0.002 0"/>
    <body name="ball" pos="0 0 0">
      <joint name="z" type="slide" axis="0 0 1"/>
      <geom name="ball" type="sphere" size="0.1" mass="1" solref="0.002 0"/>
    </body>
  </worldbody>
</mujoco>
"""
RADIUS, G = 0.1, 9.81

TASK = """[task]
apex = 0.5

[transcription]
integrator = "rk4"
intervals = 30

[solver]
tol = 1e-10
"""

SCENARIO = """[scenario]
description = "the plan replayed for three bounces"
cycles = 3
"""


@dataclass(frozen=True)
class Task:
    """Bounce periodically to ``apex`` (m above the ground, of the ball's bottom)."""

    kind: str = "bounce"
    apex: float = 0.5

    def check(self, where: str) -> None:
        require(self.apex > 0, f"{where}.apex" if where else "apex", "must be positive")


@dataclass(frozen=True)
class Config:
    task: Task = field(default_factory=Task)
    transcription: TranscriptionConfig = field(default_factory=TranscriptionConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)


def build(config: Config) -> Build:
    """One flight phase from a bounce to the next: ḣ = v, v̇ = −g; the guard is the ground
    (h = 0), the jump the elastic bounce v⁺ = −v⁻; periodic in h (the speed returns by energy
    conservation), launched at √(2 g apex)."""
    x, u, T = ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("T")
    ode = ca.Function("ode", [x, u], [ca.vertcat(x[1], -G)], ["x", "u"], ["xdot"])
    none = ca.Function("l", [x, u], [0], ["x", "u"], ["l"])
    ground = ca.Function("ground", [x], [x[0]], ["x"], ["g"])
    bounce = ca.Function("bounce", [x], [ca.vertcat(x[0], -x[1])], ["x"], ["x_plus"])
    v0 = np.sqrt(2 * G * config.task.apex)
    launch = Constraint("launch", ca.Function("launch", [x, T], [x[1]], ["x", "T"], ["v"]),
                        np.array([v0]), np.array([v0]))
    N = config.transcription.intervals
    flight = Phase("flight", ode, N, 2 * v0 / G * 0.8, none, np.zeros(1), np.zeros(1),
                   duration_bounds=(0.05, 5.0), guard=ground, jump=bounce,
                   contacts=("ball",))
    problem = Problem("ball/bounce", ("h", "v"), ("none",), (flight,), np.full(2, -np.inf),
                      np.full(2, np.inf), initial=(launch,), periodic=True, periodic_skip=(1,),
                      convention="height of the ball's bottom and its speed, just after a bounce")
    s = np.linspace(0.0, 1.0, N + 1)[:, None]
    guess = np.hstack([config.task.apex * np.sin(np.pi * s), v0 * (1 - 2 * s)])
    return Build(problem, {"flight": Guess(guess, np.zeros((N, 1)), 2 * v0 / G * 0.8)})


def twin(rotation: str = "quat") -> Twin:
    """The plan's height is the ball's bottom: the slide joint carries the centre."""
    return Twin(
        joints_of_state=lambda x: {"z": ([x[0] + RADIUS], [x[1]])},
        state_of_joints=lambda j, cycle=0: np.array([j["z"][0][0] - RADIUS, j["z"][1][0]]),
        actuators_of_control=lambda u, cycle=0: {},
        control_of_actuators=lambda ctrl, cycle=0: np.zeros(1),  # the ball has no actuator
        bodies=("ball",),
        errors={"height": (lambda Xp, Xs: np.abs(Xs[:, 0] - Xp[:, 0]), 0.02, "m")},
        criteria=(Criterion("max_height_error", 0.02, "m"),))


def _lay_out(home: Path) -> None:
    """The example's folder: its preset, its scenario and its twin."""
    (home / "tasks").mkdir(parents=True)
    (home / "scenarios").mkdir()
    (home / "tasks" / "bounce.toml").write_text(TASK)
    (home / "scenarios" / "nominal.toml").write_text(SCENARIO)
    (home / "ball.xml").write_text(TWIN)


@pytest.fixture
def ball(tmp_path):
    home = tmp_path / "ball"
    _lay_out(home)
    system = systems.register(System(
        name="ball", summary="a ball bouncing on the floor (the adding-a-system example)",
        config_class=Config, build=build, mjcf=home / "ball.xml", twin=twin, home=home))
    yield system
    systems.unregister("ball")


def test_the_example_system_plans_its_bounce(ball):
    config = ball.load_config("bounce")
    outcome = plan_task(ball, config)
    assert outcome.result.status.value == "success"
    plan = outcome.plan
    v0 = np.sqrt(2 * G * 0.5)
    assert plan.horizon == pytest.approx(2 * v0 / G, abs=1e-9)  # RK4: exact for free fall
    assert plan.states[:, 0].max() == pytest.approx(0.5, abs=2e-3)  # the apex, on the grid
    periodic = plan.extra["periodic"]
    assert periodic["spectral_radius"] == pytest.approx(1.0, abs=1e-9)  # neutral: energy


def test_the_example_system_is_validated_in_its_twin(ball, tmp_path):
    from validate import scenario as scenario_mod
    from validate.validation import run_draw

    plan = plan_task(ball, ball.load_config("bounce")).plan
    scenario = scenario_mod.load(ball, "nominal")
    r = run_draw(ball, plan, scenario, 0, 0, tmp_path, "replay.mcap", None, {})
    assert r.status == "completed"
    # the twin's soft contact takes a few ms per bounce; the first flight is followed to
    # within its criterion
    assert r.criteria["max_height_error"]["passed"], r.criteria
    assert (tmp_path / "replay.mcap").stat().st_size > 0


@dataclass(frozen=True)
class KindlessTask:
    apex: float = 0.5


@dataclass(frozen=True)
class KindlessConfig:
    task: KindlessTask = field(default_factory=KindlessTask)
    transcription: TranscriptionConfig = field(default_factory=TranscriptionConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)


def test_a_task_without_its_kind_is_refused_naming_the_key_before_the_solve(ball, tmp_path,
                                                                          capsys):
    """A new system whose task class had no ``kind``: the solve finished, then an
    AttributeError exited 1 (internal error). Now the configuration is refused, exit 2."""
    import signal

    from validate.cli import main

    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGTERM, signal.SIGINT)}
    home = ball.home
    systems.register(System(name="kindless", summary="a ball without a task kind",
                            config_class=KindlessConfig, build=build, mjcf=ball.mjcf,
                            twin=twin, home=home))
    try:
        code = main(["plan", "kindless", "--task", "bounce", "--out", str(tmp_path / "logs")])
    finally:
        systems.unregister("kindless")
        for sig, handler in handlers.items():  # main() installs its own
            signal.signal(sig, handler)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.strip().splitlines() == [err.strip()] and "task.kind:" in err
    assert "KindlessTask" in err and not (tmp_path / "logs").exists()


def _install_plugin(site: Path) -> None:
    """The worked example as a package of its own, ``twinplan_ball``, laid out in ``site`` as
    an installer lays out a wheel: the package (this module's definitions, then its
    registration, its twin, preset and scenario beside it) and its ``.dist-info`` declaring
    the ``twinplan.systems`` entry point."""
    import inspect
    import sys

    package = site / "twinplan_ball"
    _lay_out(package)
    source = inspect.getsource(sys.modules[__name__])
    (package / "__init__.py").write_text(
        source + "\n\nfrom pathlib import Path as _Path\n\n_HOME = _Path(__file__).parent\n"
        "SYSTEM = systems.register(System(name=\"ball\", summary=\"a ball bouncing on the "
        "floor, installed as a plugin\", config_class=Config, build=build, "
        "mjcf=_HOME / \"ball.xml\", twin=twin, home=_HOME))\n")
    info = site / "twinplan_ball-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: twinplan-ball\n"
                                   "Version: 0.1\n")
    (info / "entry_points.txt").write_text("[twinplan.systems]\nball = twinplan_ball\n")
    (info / "RECORD").write_text("")


def test_a_system_installed_beside_twinplan_is_listed_planned_and_validated(tmp_path):
    """A package outside the tree that declares a ``twinplan.systems`` entry point: ``list``
    shows its system, and ``run`` plans it and validates it in its twin."""
    import os
    import subprocess
    import sys

    site = tmp_path / "site"
    _install_plugin(site)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(site), str(Path(__file__).resolve().parents[1])])}
    twinplan = [sys.executable, "-m", "validate.cli"]
    listed = subprocess.run([*twinplan, "list"], capture_output=True, text=True, env=env,
                            cwd=tmp_path)
    assert listed.returncode == 0, listed.stderr
    assert any(line.startswith("ball ") and "installed as a plugin" in line
               for line in listed.stdout.splitlines())
    r = subprocess.run([*twinplan, "run", "ball", "--task", "bounce", "--out",
                        str(tmp_path / "logs"), "--run-id", "r"], capture_output=True,
                       text=True, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    report = (tmp_path / "logs" / "ball" / "r" / "report.md").read_text()
    assert "Verdict: **passed**" in report


def test_a_plugin_that_cannot_be_imported_is_refused_naming_it(tmp_path):
    import os
    import subprocess
    import sys

    site = tmp_path / "site"
    _install_plugin(site)
    (site / "twinplan_ball" / "__init__.py").write_text("raise ImportError('no numpy here')\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(site), str(Path(__file__).resolve().parents[1])])}
    r = subprocess.run([sys.executable, "-m", "validate.cli", "list"], capture_output=True,
                       text=True, env=env, cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [r.stderr.strip()]
    assert "system plugin 'ball' (twinplan_ball" in r.stderr and "no numpy here" in r.stderr
