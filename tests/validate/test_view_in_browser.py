"""The Rerun view as a user opens it: ``rerun --serve-web`` on loopback, Rerun's web viewer in
headless Chromium (Debian's ``chromium``; ``.ci/run`` installs it and sets
``TWINPLAN_REQUIRE_BROWSER``, so in CI a missing browser fails instead of skipping)."""

import os
import shutil
import socket

import numpy as np
import pytest

from tests.cli.test_plan_cli import twinplan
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


@needs_browser
def test_the_viewer_draws_the_passive_gaits_view_and_stops_its_processes(tmp_path):
    """Six steps of the passive gait: the 3-D pane shows the twin, the plot pane the plan and
    the twin over the replay; afterwards the viewer's ports are closed."""
    from PIL import Image

    scenario = tmp_path / "short.toml"
    scenario.write_text("[scenario]\ncycles = 6\n")
    r = twinplan("run", "compass_gait", "--task", "passive", "--scenario", str(scenario),
                 "--out", str(tmp_path), "--run-id", "b")
    assert r.returncode == 0, r.stderr
    run = tmp_path / "compass_gait" / "b"
    result = screenshot.take(run / "view.rrd", tmp_path / "view.png", timeout_s=240)
    assert result["drawn"] and not result["panics"], result
    image = np.asarray(Image.open(tmp_path / "view.png").convert("RGB"))
    assert image.shape == (screenshot.SIZE[1], screenshot.SIZE[0], 3)
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 200  # a drawn page, not a blank one
    assert not (tmp_path / "view.png.partial").exists()
    for port in result["ports"]:
        with socket.socket() as s:
            assert s.connect_ex(("127.0.0.1", port)) != 0, port
