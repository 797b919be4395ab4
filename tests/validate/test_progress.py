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
