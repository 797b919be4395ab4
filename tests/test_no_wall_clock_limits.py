"""The suite must pass on a machine busy with other work, so no test fails because a clock ran
out: no per-test timeout, no ``timeout=`` on a subprocess or a wait, no polling deadline, no
solver time limit under ``SOLVER_LIMIT_S`` but in a test of the time limit itself. Where how
long something takes is the behaviour under test, the test measures it and asserts it against
what it measured in the same run."""

import ast
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLOCK_NAMES = {"timeout", "timeout_s", "deadline"}


# a solver's wall-clock limit below this in a test is one a busy machine can run out (the
# presets' own are 120-900 s); only a test of the time limit itself sets a shorter one
SOLVER_LIMIT_S = 600.0
# a limit in a test's text: an override (``solver.time_limit=N``) or a line of a task file
# written by the test (``time_limit = N``), not a message that quotes one
LIMIT_TEXT = re.compile(r"time_limit=([0-9.eE+-]+)|(?:^|\n)\s*time_limit\s*=\s*([0-9.eE+-]+)")


def _solver_limits(tree: ast.AST, path: Path) -> list[str]:
    """``time_limit=`` keywords and ``solver.time_limit=`` overrides under ``SOLVER_LIMIT_S``
    outside tests whose name says they test the time limit."""
    found = []
    for fn in ast.walk(tree):
        if not isinstance(fn, ast.FunctionDef) or "time_limit" in fn.name:
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.keyword) and node.arg == "time_limit":
                v = node.value
                seconds = v.value if isinstance(v, ast.Constant) else None
            elif isinstance(node, ast.Constant) and isinstance(node.value, str) and \
                    LIMIT_TEXT.search(node.value):
                m = LIMIT_TEXT.search(node.value)
                seconds = float(m.group(1) or m.group(2))
            else:
                continue
            if not isinstance(seconds, (int, float)) or seconds < SOLVER_LIMIT_S:
                found.append(f"{path.name}:{node.lineno} time_limit in {fn.name}")
    return found


def _limits(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), str(path))
    found = _solver_limits(tree, path)
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            found += [f"{path.name}:{node.lineno} {k.arg}=" for k in node.keywords
                      if k.arg in CLOCK_NAMES and not (isinstance(k.value, ast.Constant)
                                                       and k.value.value is None)]
        if isinstance(node, ast.Attribute) and node.attr == "timeout" and \
                isinstance(node.value, ast.Attribute) and node.value.attr == "mark":
            found.append(f"{path.name}:{node.lineno} pytest.mark.timeout")
        if isinstance(node, ast.Name) and node.id in CLOCK_NAMES and \
                isinstance(node.ctx, ast.Store):
            found.append(f"{path.name}:{node.lineno} {node.id} =")
        if isinstance(node, ast.arg) and node.arg in CLOCK_NAMES:
            found.append(f"{path.name}:{node.lineno} parameter {node.arg}")
    return found


def test_the_test_suite_sets_no_wall_clock_limit_a_busy_machine_can_run_out():
    ini = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert "timeout" not in ini, "a per-test timeout in pyproject.toml"
    found = [hit for f in sorted((ROOT / "tests").rglob("*.py"))
             if f.name != Path(__file__).name for hit in _limits(f)]
    assert not found, "wall-clock limits in tests: " + ", ".join(found)


def test_the_scan_finds_each_kind_of_limit(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("import pytest, subprocess, time\n"
                     "@pytest.mark.timeout(5)\n"
                     "def f(timeout=3):\n"
                     "    subprocess.run(['true'], timeout=9)\n"
                     "    deadline = time.time() + 4\n")
    kinds = [hit.split(" ", 1)[1] for hit in _limits(probe)]
    assert sorted(kinds) == sorted(["pytest.mark.timeout", "parameter timeout", "timeout=",
                                    "deadline ="])


def test_the_scan_finds_a_short_solver_time_limit_outside_a_test_of_it(tmp_path):
    probe = tmp_path / "probe.py"
    # the probe's limits are made here, so that no short limit is written in the suite
    short, long = SOLVER_LIMIT_S * 0.43, SOLVER_LIMIT_S * 6
    probe.write_text("def test_a_plan():\n"
                     f"    solve(nlp, SolverOptions(time_limit={short:g}))\n"
                     f"    twinplan('plan', '--set', 'solver.time_limit={short / 9:g}')\n"
                     f"    run('[solver]\\ntime_limit = {short / 2:g}\\n')\n"
                     f"    twinplan('plan', '--set', 'solver.time_limit={long:g}')\n"
                     "def test_the_time_limit_is_reported():\n"
                     f"    solve(nlp, SolverOptions(time_limit={short:g}))\n")
    assert [hit.split(" ", 1)[1] for hit in _limits(probe)] == [
        "time_limit in test_a_plan"] * 3
