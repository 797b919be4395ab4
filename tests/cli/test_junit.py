"""``--junit FILE``: the verdict as a JUnit XML report that validates against the schema CI
services read, a test case per criterion and per draw, failures with value and limit."""

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import xmlschema

from tests.cli.test_mjcf_cli import ACROBOT, SWING_UP
from tests.cli.test_plan_cli import twinplan

SCHEMA = xmlschema.XMLSchema(Path(__file__).parent / "fixtures" / "junit.xsd")


def test_the_schema_refuses_what_ci_services_would():
    bad = ('<testsuite name="x" timestamp="2026-01-01T00:00:00" hostname="h" tests="1" '
           'failures="0" errors="0"><properties/><testcase name="a" classname="b"/>'
           "<system-out/><system-err/></testsuite>")  # no time on the suite or the case
    assert not SCHEMA.is_valid(bad)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("junit")
    passed = twinplan("run", "--mjcf", ACROBOT, "--task", SWING_UP, "--out", str(root),
                      "--run-id", "ok", "--junit", str(root / "ok.xml"))
    failed = twinplan("validate", str(root / "mjcf.acrobot" / "ok"), "--out", str(root),
                      "--run-id", "strict", "--draws", "2", "--jobs", "1",
                      "--criterion", "rms_angle_error=1e-12", "--junit", str(root / "bad.xml"))
    return root, passed, failed


def test_a_passed_run_is_a_suite_without_failures(runs):
    root, r, _ = runs
    assert r.returncode == 0, r.stderr
    SCHEMA.validate(str(root / "ok.xml"))
    suite = ET.parse(root / "ok.xml").getroot()
    names = [c.get("name") for c in suite.iter("testcase")]
    assert names == ["plan", "rms_angle_error", "final_angle_error", "draw 0 (seed 0)"]
    assert suite.get("tests") == "4" and suite.get("failures") == "0"
    assert not list(suite.iter("failure"))
    assert not list(root.glob("*.partial"))


def test_a_failed_criterion_carries_its_value_and_limit(runs):
    root, _, r = runs
    assert r.returncode == 8, r.stderr
    SCHEMA.validate(str(root / "bad.xml"))
    suite = ET.parse(root / "bad.xml").getroot()
    failures = {c.get("name"): c.find("failure") for c in suite.iter("testcase")
                if c.find("failure") is not None}
    draws = [c.get("name") for c in suite.iter("testcase") if c.get("name").startswith("draw ")]
    assert len(draws) == 2 and set(failures) == {"rms_angle_error", *draws}
    assert failures["rms_angle_error"].get("message") == \
        "rms_angle_error ≤ 1e-12 met by 0 of 2 draws (pass rate 95% CI [0.0%, 65.8%])"
    for d in draws:  # each draw names the criterion it missed, with its value and limit
        assert failures[d].get("message").startswith("rms_angle_error = ")
        assert failures[d].get("message").endswith(" > 1e-12")
    assert suite.get("failures") == str(len(failures))


def test_a_failed_plan_is_a_failed_plan_case(tmp_path):
    r = twinplan("run", "--mjcf", ACROBOT, "--task", SWING_UP, "--out", str(tmp_path),
                 "--junit", str(tmp_path / "j.xml"), "--set", "solver.max_iter=2")
    assert r.returncode == 5, r.stderr
    SCHEMA.validate(str(tmp_path / "j.xml"))
    (case,) = ET.parse(tmp_path / "j.xml").getroot().iter("testcase")
    assert case.get("name") == "plan"
    assert case.find("failure").get("message").startswith("plan iteration_limit after 2")
