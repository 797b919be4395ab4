"""The suite must pass on a machine busy with other work, so no test fails because a clock ran
out: no per-test timeout, no ``timeout=`` on a subprocess or a wait, no polling deadline. Where
how long something takes is the behaviour under test, the test measures it and asserts it."""

import ast
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLOCK_NAMES = {"timeout", "timeout_s", "deadline"}


def _limits(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), str(path))
    found = []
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
