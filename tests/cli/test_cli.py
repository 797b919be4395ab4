"""The console script: version, listing, usage errors as one line with exit code 2."""

import subprocess
import sys

import casadi
import mujoco

from planner import __version__


def run(*args):
    return subprocess.run([sys.executable, "-m", "validate.cli", *args], capture_output=True,
                          text=True)


def test_version_names_the_engines():
    r = run("--version")
    assert r.returncode == 0
    assert r.stdout.strip() == (f"twinplan {__version__} (casadi {casadi.__version__}, "
                                f"mujoco {mujoco.__version__})")


def test_list_shows_the_registry():
    from planner import systems

    registry = systems.load_all()
    r = run("list")
    assert r.returncode == 0 and registry
    for name, system in registry.items():
        line = next(line for line in r.stdout.splitlines() if line.startswith(name))
        assert all(task in line for task in system.tasks())


def test_unknown_command_is_a_usage_error():
    r = run("fly")
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "fly" in r.stderr
    assert "Traceback" not in r.stderr
