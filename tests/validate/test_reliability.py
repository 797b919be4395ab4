"""Defects found by driving twinplan from outside (bad input, kills, a full disk), each test
named after the defect it pins down."""

import dataclasses
import os

import pytest

from tests.validate.test_validate_cli import twinplan
from validate import record_mcap


def _crashed_recording(path):
    """What a killed recorder leaves: ``<path>.partial`` with complete chunks and no footer."""
    rec = record_mcap.Recorder(path, {"run": {"system": "test"}})
    for k in range(2000):
        rec.add("/sim/state", k * 1e-3, record_mcap.MSG["State"](t=k * 1e-3, x=[k, 2.0 * k]))
        if k % 500 == 499:
            rec.flush()
    rec.f.close()  # no finish(): the writer dies here
    return rec.partial


def test_recover_of_a_partial_into_its_final_name_keeps_the_input(tmp_path):
    partial = _crashed_recording(tmp_path / "draw-0.mcap")
    before = partial.read_bytes()
    r = twinplan("recover", str(partial), str(tmp_path / "draw-0.mcap"))
    assert r.returncode == 0, r.stderr
    assert partial.read_bytes() == before  # the input is untouched
    assert "2000 messages recovered" in r.stdout
    # and a refused recovery (output exists) leaves the input too
    again = twinplan("recover", str(partial), str(tmp_path / "draw-0.mcap"))
    assert again.returncode == 7 and partial.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["draw-0.mcap", "draw-0.mcap.partial"]


@pytest.mark.parametrize("alias", ["same", "symlink", "hardlink"])
def test_recover_refuses_an_output_that_is_its_input(tmp_path, alias):
    partial = _crashed_recording(tmp_path / "a.mcap")
    before = partial.read_bytes()
    out = partial
    if alias == "symlink":
        out = tmp_path / "link.mcap"
        out.symlink_to(partial)
    elif alias == "hardlink":
        out = tmp_path / "hard.mcap"
        os.link(partial, out)
    r = twinplan("recover", str(partial), str(out))
    assert r.returncode == 7 and len(r.stderr.strip().splitlines()) == 1
    assert partial.read_bytes() == before


def test_recover_writes_nothing_when_the_input_is_not_mcap(tmp_path):
    junk = tmp_path / "junk.mcap.partial"
    junk.write_bytes(b"\x00" * 100)
    r = twinplan("recover", str(junk), str(tmp_path / "junk.mcap"))
    assert r.returncode == 2 and junk.read_bytes() == b"\x00" * 100
    assert [p.name for p in tmp_path.iterdir()] == ["junk.mcap.partial"]


def test_recovered_file_is_indexed_and_holds_the_complete_chunks(tmp_path):
    partial = _crashed_recording(tmp_path / "x.mcap")
    out = tmp_path / "rescued.mcap"
    r = record_mcap.recover(partial, out)
    s = record_mcap.summarize(out)
    assert s["complete"] and s["messages"] == r["messages"] == 2000
    assert s["metadata"]["run"]["system"] == "test"


# -- bad input is refused before the run directory exists ------------------------------------

def _refused(r, message: str, root) -> None:
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not root.exists() or not any(root.rglob("*")), sorted(root.rglob("*"))


def test_negative_seed_is_a_usage_error_and_creates_nothing(swing_up_plan, tmp_path):
    out = tmp_path / "out"
    r = twinplan("validate", str(swing_up_plan), "--seed", "-1", "--out", str(out))
    _refused(r, "--seed -1: expected a non-negative integer", out)


def test_refused_command_leaves_no_run_directory_so_the_retry_works(swing_up_plan, tmp_path):
    out = tmp_path / "out"
    r = twinplan("validate", str(swing_up_plan), "--draws", "0", "--run-id", "retry",
                 "--out", str(out))
    _refused(r, "--draws: need at least 1", out)
    again = twinplan("validate", str(swing_up_plan), "--run-id", "retry", "--out", str(out))
    assert again.returncode in (0, 8), again.stderr


def test_warm_start_from_another_systems_plan_is_refused(tmp_path):
    from planner import systems
    from planner.ocp.plan import Plan

    cart = Plan.load(_swing_up_copy(tmp_path))
    gait = dataclasses.replace(cart, system="compass_gait")
    path = gait.save(tmp_path / "relabelled.json")
    out = tmp_path / "out"
    r = twinplan("plan", "compass_gait", "--task", "passive", "--warm-start", str(path),
                 "--out", str(out))
    _refused(r, "are not the 4 states of compass_gait/passive", out)
    r = twinplan("plan", "compass_gait", "--task", "passive", "--warm-start",
                 str(_swing_up_copy(tmp_path)), "--out", str(out))
    _refused(r, "a plan of 'cart_pendulum', not of 'compass_gait'", out)
    assert systems.get("compass_gait")


def test_validate_of_a_plan_relabelled_to_another_system_is_refused(tmp_path):
    from planner.ocp.plan import Plan

    cart = Plan.load(_swing_up_copy(tmp_path))
    path = dataclasses.replace(cart, system="compass_gait").save(tmp_path / "relabelled.json")
    out = tmp_path / "out"
    r = twinplan("validate", str(path), "--out", str(out))
    _refused(r, "relabelled.json: config", out)


def test_warm_start_with_other_state_names_is_refused(tmp_path):
    """A DCM plan of the swing-up warm-starting the quaternion task: same system, other states."""
    out = tmp_path / "out"
    r = twinplan("plan", "cart_pendulum", "--task", "swing_up", "--set",
                 "transcription.rotation='dcm'", "--set", "solver.max_iter=1", "--out",
                 str(tmp_path / "dcm"), "--run-id", "d")
    assert r.returncode in (0, 4, 5), r.stderr
    plan = next((tmp_path / "dcm").rglob("plan*.json"))
    r = twinplan("plan", "cart_pendulum", "--task", "swing_up", "--warm-start", str(plan),
                 "--out", str(out))
    _refused(r, "its states", out)


@pytest.mark.parametrize(("disturbance", "message"), [
    ("kind=push body=no_such_body start=0.5 duration=0.1 magnitude=1",
     "disturbance[0].body: the twin has no body 'no_such_body'"),
    ("kind=parameter joint=no_such_joint damping=0.1",
     "disturbance[0].joint: the twin has no joint 'no_such_joint'"),
    ("kind=initial_error joints=['nope'] qpos_std=[0.1]",
     "disturbance[0].joints: the twin has no joint driven by the plan 'nope'"),
    ("kind=force_noise joints=['nope'] intensity=[0.1]",
     "disturbance[0].joints: the twin has no joint 'nope'"),
    ("kind=push body=pendulum start=0.5 duration=0.1 magnitude=-1",
     "disturbance[0].magnitude: must be non-negative"),
    ("kind=push body=pendulum start=-0.5 duration=0.1 magnitude=1",
     "disturbance[0].start: must be non-negative"),
    ("kind=push body=pendulum start=0.5 duration=-0.1 magnitude=1",
     "disturbance[0].duration: must be positive"),
    ("kind=force_noise joints=['x'] intensity=[-0.1]", "disturbance[0].intensity: must be >= 0"),
])
def test_scenario_errors_are_found_before_anything_is_written(swing_up_plan, tmp_path,
                                                              disturbance, message):
    out = tmp_path / "out"
    r = twinplan("validate", str(swing_up_plan), "--disturbance", disturbance, "--out", str(out))
    _refused(r, message, out)


def test_run_checks_the_scenario_before_planning(tmp_path):
    out = tmp_path / "out"
    r = twinplan("run", "cart_pendulum", "--task", "swing_up", "--disturbance",
                 "kind=push body=no_such_body start=0.5 duration=0.1 magnitude=1",
                 "--out", str(out))
    _refused(r, "the twin has no body 'no_such_body'", out)


def test_unknown_criterion_is_refused_with_the_known_ones(swing_up_plan, tmp_path):
    out = tmp_path / "out"
    r = twinplan("validate", str(swing_up_plan), "--criterion", "no_such_metric=1", "--out",
                 str(out))
    _refused(r, "criteria.no_such_metric: unknown criterion (known: ", out)
    assert "final_rod_angle_error" in r.stderr and "max_position_error" in r.stderr


def test_every_known_criterion_is_a_metric_of_a_replay(swing_up_plan):
    from planner import systems
    from planner.ocp.plan import Plan
    from validate import metrics, scenario
    from validate.validation import run_draw

    system = systems.get("cart_pendulum")
    r = run_draw(system, Plan.load(swing_up_plan), scenario.load(system, None), 0, 0,
                 swing_up_plan.parent, None, None, {})
    for name in metrics.criterion_names(system.twin("quat")):
        assert isinstance(r.metrics.get(name), float), name


def _swing_up_copy(tmp_path):
    from planner.planning import plan_task
    from tests.validate.conftest import SYSTEM

    key = "_swing_up"
    if key not in _CACHE:
        _CACHE[key] = plan_task(SYSTEM, SYSTEM.load_config("swing_up")).plan
    return _CACHE[key].save(tmp_path / f"swing_up-{len(list(tmp_path.iterdir()))}.json")


_CACHE: dict = {}


# -- a full disk -----------------------------------------------------------------------------

FULL_DISK = r'''
import errno, os, pathlib, sys
target, argv = sys.argv[1], sys.argv[2:]


class Full:
    """A file on a disk that fills up after ``room`` bytes."""

    def __init__(self, f, room):
        self.f, self.room = f, room

    def write(self, b):
        if len(b) > self.room:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.room -= len(b)
        return self.f.write(b)

    def __getattr__(self, name):
        return getattr(self.f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.f.close()


if target == "mcap":
    opened = pathlib.Path.open

    def full_open(self, mode="r", *args, **kwargs):
        f = opened(self, mode, *args, **kwargs)
        return Full(f, 200_000) if self.name.endswith(".mcap.partial") else f

    pathlib.Path.open = full_open
else:  # the file the SDK, matplotlib or our own writer opens for <target> is /dev/full
    from validate import rundir

    made = rundir.RunDir.__init__

    def init(self, *args, **kwargs):
        made(self, *args, **kwargs)
        (self.path / (target + ".partial")).symlink_to("/dev/full")

    rundir.RunDir.__init__ = init
from validate.cli import main
sys.exit(main(argv))
'''


@pytest.mark.parametrize("target", ["mcap", "view.rrd", "report.png", "report.json",
                                    "draws.jsonl"])
def test_a_full_disk_is_exit_7_in_one_line(swing_up_plan, tmp_path, target):
    import subprocess
    import sys

    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-c", FULL_DISK, target, "validate", str(swing_up_plan),
                        "--out", str(out), "--run-id", "f"], capture_output=True, text=True)
    assert r.returncode == 7, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "No space left on device" in r.stderr or "no space left" in r.stderr, r.stderr
    run = out / "cart_pendulum" / "f"
    final = {p.name for p in run.iterdir() if not p.name.endswith(".partial")}
    assert "report.json" not in final and "manifest.json" not in final
    for name in final:  # whatever has its final name is complete
        if name.endswith(".mcap"):
            assert record_mcap.summarize(run / name)["complete"]


def test_a_real_full_filesystem_is_exit_7_in_one_line(swing_up_plan, tmp_path):
    """The same on a 600 kB tmpfs (where this machine lets the tests mount one)."""
    import subprocess

    mnt = tmp_path / "small"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=600k", "tmpfs", str(mnt)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        r = twinplan("validate", str(swing_up_plan), "--out", str(mnt), "--run-id", "f")
        assert r.returncode == 7 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert "No space left on device" in r.stderr
        assert not (mnt / "cart_pendulum" / "f" / "replay.mcap").exists()
    finally:
        subprocess.run(["umount", str(mnt)], check=True)
