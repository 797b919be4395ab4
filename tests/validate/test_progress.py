"""The progress line of long jobs: bar, count, time spent, time left."""

import io

from validate.progress import ProgressLine, duration


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_durations_read_in_seconds_minutes_and_hours():
    assert duration(42.4) == "42 s"
    assert duration(185) == "3 min 05 s"
    assert duration(7620) == "2 h 07 min"


def test_the_time_left_is_the_pace_so_far_times_the_items_left():
    clock, out = Clock(), io.StringIO()
    line = ProgressLine("solves", stream=out, clock=clock, width=10)
    clock.t += 30.0
    line(3, 12)
    text = out.getvalue()
    assert "[##        ] 3/12" in text
    assert "30 s, about 1 min 30 s left" in text  # 10 s per solve, 9 to go


def test_a_resumed_job_paces_only_the_items_done_since_it_started():
    clock, out = Clock(), io.StringIO()
    line = ProgressLine("draws", already=8, stream=out, clock=clock)
    clock.t += 20.0
    line(10, 20, "passed 9")
    assert "10/20  passed 9  20 s, about 1 min 40 s left" in out.getvalue()


def test_no_estimate_before_the_first_item_nor_after_the_last():
    clock, out = Clock(), io.StringIO()
    line = ProgressLine("solves", already=4, stream=out, clock=clock)
    clock.t += 5.0
    assert "left" not in line.text(4, 10)
    line(10, 10)
    assert "left" not in out.getvalue()
    assert out.getvalue().endswith("\n")


def test_a_quiet_line_writes_nothing():
    out = io.StringIO()
    ProgressLine("solves", on=False, stream=out)(1, 2)
    assert out.getvalue() == ""


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_shows_on_a_terminal_and_not_under_ci_nor_into_a_file(monkeypatch):
    """``twinplan run`` printed nothing for the ~100 s of its replay; the line it shows now
    belongs on a terminal only: a CI runner's console (``CI=true``) and a log get none."""
    from validate.progress import wanted

    monkeypatch.delenv("CI", raising=False)
    assert wanted(Terminal()) and not wanted(io.StringIO())
    for value in ("true", "1", "yes", "TRUE"):
        monkeypatch.setenv("CI", value)
        assert not wanted(Terminal()), value
    monkeypatch.setenv("CI", "false")
    assert wanted(Terminal())


def test_a_replay_in_its_own_process_shows_its_steps_and_a_pools_workers_stay_quiet(
        swing_up_plan, capsys):
    from planner.ocp.plan import Plan
    from tests.validate.conftest import SYSTEM
    from validate import progress
    from validate.disturbances import Disturbances
    from validate.replay import replay

    plan = Plan.load(swing_up_plan)
    try:
        progress.show_steps(True)
        trace, _ = replay(SYSTEM, plan, Disturbances([], 0))
        shown = capsys.readouterr().err
        progress.show_steps(False)
        replay(SYSTEM, plan, Disturbances([], 0))
        quiet = capsys.readouterr().err
    finally:
        progress.show_steps(False)
    steps = len(trace.t) - 1
    assert "\r  replay [" in shown and f"{steps}/{steps}  steps" in shown, shown[-200:]
    assert shown.endswith("\n") and quiet == ""
