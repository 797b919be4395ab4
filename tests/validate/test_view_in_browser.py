"""The Rerun view as a user opens it: ``rerun --serve-web`` on loopback, Rerun's web viewer in
headless Chromium (Debian's ``chromium``; ``.ci/run`` installs it and sets
``TWINPLAN_REQUIRE_BROWSER``, so in CI a missing browser fails instead of skipping)."""

import os
import shutil
import socket
from pathlib import Path

import numpy as np
import pytest

from tests.cli.test_plan_cli import twinplan
from tests.validate.conftest import run_compass_gait
from validate import screenshot

HAVE_BROWSER = shutil.which("chromium") is not None
if not HAVE_BROWSER and os.environ.get("TWINPLAN_REQUIRE_BROWSER"):
    raise RuntimeError("TWINPLAN_REQUIRE_BROWSER is set but chromium is not on the PATH")
needs_browser = pytest.mark.skipif(not HAVE_BROWSER, reason="chromium is not installed")


def test_a_blank_page_is_not_a_drawn_view():
    import io

    from PIL import Image

    for color in ((255, 255, 255), (230, 120, 40)):  # empty, or one colour everywhere
        buf = io.BytesIO()
        Image.new("RGB", screenshot.SIZE, color).save(buf, format="PNG")
        counts = screenshot._pixels(buf.getvalue())
        assert not screenshot.drawn(counts), (color, counts)


def test_a_missing_recording_is_a_one_line_error(tmp_path):
    r = twinplan("screenshot", str(tmp_path / "nothing" / "view.rrd"))
    assert r.returncode == 2 and "no such recording" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


BOX = '<div style="position:absolute;left:{}%;top:{}%;width:20%;height:25%;background:{}"></div>'
DRAWN_PAGE = ('<!doctype html><html><body style="margin:0;background:#fff">'  # the panes in the
              + BOX.format(10, 20, "rgb(230,120,40)")  # twin's and the plan's colours
              + BOX.format(70, 30, "rgb(230,120,40)") + BOX.format(70, 60, "rgb(40,90,230)")
              + "</body></html>")


def _descendants(pid: int) -> list[int]:
    children = {}
    for d in filter(str.isdigit, os.listdir("/proc")):
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError):
            continue
        children.setdefault(ppid, []).append(int(d))
    out, todo = [], [pid]
    while todo:
        out += children.get(todo[-1], [])
        todo = todo[:-1] + children.get(todo[-1], [])
    return out


def _stall_gpu_process(pid: int, seconds: float) -> None:
    """Stop the browser's GPU process (which composites every frame) for ``seconds``: the frame
    a screenshot waits for arrives that late, as on a starved machine."""
    import signal
    import time

    gpu = [q for q in _descendants(pid)
           if b"--type=gpu-process" in Path(f"/proc/{q}/cmdline").read_bytes()]
    assert gpu, "no GPU process under the browser"
    os.kill(gpu[0], signal.SIGSTOP)
    try:
        time.sleep(seconds)
    finally:
        os.kill(gpu[0], signal.SIGCONT)


@needs_browser
def test_a_view_drawn_late_in_its_load_budget_still_gets_its_own_capture_budget(tmp_path):
    """The main job's view took ~112 s of the 120 s budget to draw on a busy machine, which
    left 8 s for the capture ("Page.screenshot: Timeout 7950 ms exceeded"). The capture's
    budget counts from the draw. Here the load's budget is spent the moment the view is drawn
    (the clock given to the capture jumps past its end), and the frame is held back for 5 s:
    the screenshot still comes, within the capture's own budget."""
    import threading
    import time

    page, pid_file, browser = tmp_path / "drawn.html", tmp_path / "pid", tmp_path / "chromium"
    page.write_text(DRAWN_PAGE)
    browser.write_text(f"#!/bin/sh\necho $$ > {pid_file}\nexec {shutil.which('chromium')} "
                       '"$@"\n')
    browser.chmod(0o755)
    jump, stalls = [0.0], []

    def clock():
        return time.monotonic() + jump[0]

    def stage(name):
        if name == "drawn":
            jump[0] = 7200.0  # the load's hour is over
            stalls.append(threading.Thread(target=_stall_gpu_process,
                                           args=(int(pid_file.read_text()), 5.0)))
            stalls[0].start()

    try:
        counts, _ = screenshot.capture(page.as_uri(), tmp_path / "drawn.png.partial",
                                       str(browser), clock() + 3600.0, label="drawn",
                                       capture_s=600.0, stage=stage, budget=3600.0,
                                       clock=clock)
    finally:
        for t in stalls:
            t.join()
    assert stalls, "the view was never drawn"
    assert screenshot.drawn(counts), counts
    assert (tmp_path / "drawn.png.partial").stat().st_size > 0


def test_the_screenshots_default_load_budget_grows_with_the_recording(tmp_path):
    small, large = tmp_path / "small.rrd", tmp_path / "large.rrd"
    small.write_bytes(b"x" * 100_000)
    large.write_bytes(b"x" * 12_000_000)
    assert screenshot.load_budget(small) == pytest.approx(62.0)
    assert screenshot.load_budget(large) == pytest.approx(300.0)


@needs_browser
def test_the_viewer_draws_the_passive_gaits_view_and_stops_its_processes(tmp_path):
    """Six steps of the passive gait: the 3-D pane shows the twin, the plot pane the plan and
    the twin over the replay; afterwards the viewer's ports are closed."""
    import math

    from PIL import Image

    run = run_compass_gait(tmp_path, "passive", 6, "b")
    result = screenshot.take(run / "view.rrd", tmp_path / "view.png", load_s=math.inf,
                             capture_s=math.inf)
    assert result["drawn"] and not result["panics"], result
    image = np.asarray(Image.open(tmp_path / "view.png").convert("RGB"))
    assert image.shape == (screenshot.SIZE[1], screenshot.SIZE[0], 3)
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 200  # a drawn page, not a blank one
    assert not (tmp_path / "view.png.partial").exists()
    for port in result["ports"]:
        with socket.socket() as s:
            assert s.connect_ex(("127.0.0.1", port)) != 0, port
