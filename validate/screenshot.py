"""A screenshot of a run's ``view.rrd`` as a user sees it: Rerun's web viewer, served by
``rerun --serve-web`` on loopback, loaded in headless Chromium with the WebGL renderer (the
default WebGPU path crashes on a software rasterizer: "createBuffer failed … too large").

Needs Debian's ``chromium`` and the Python package ``playwright`` (the ``view`` extra), which
drives the browser through the Chrome DevTools protocol; playwright's own browser download is
not used. The viewer has loaded the recording when its panes are drawn: the twin's colour in
the 3-D pane and both the plan's and the twin's colours in the plot pane, on the page's pixels.

Two budgets bound the waits: the load's (the server, the browser, the viewer until its panes are
drawn), scaled by default to the recording's size because a software renderer's time to draw
grows with it (``load_budget``), and the capture's, counted from the moment the panes are drawn,
so a load that used most of its budget still leaves the capture its own. Every process started is
stopped.
"""

from __future__ import annotations

import io
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path
from urllib.parse import quote

import numpy as np

from planner.errors import ConfigError, OutputError

SIZE = (1600, 900)  # px, chosen: the blueprint's panes at a laptop screen's size
CHROMIUM_FLAGS = (  # headless as root on a machine without network or GPU
    "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader")
# the blueprint's layout (validate.record_rerun.blueprint): the 3-D view in the left 3/5 above
# the events table, the plots in the right 2/5; fractions of the page, margins for the bars
PANE_3D = (0.06, 0.75, 0.0, 0.58)  # rows from, to; columns from, to
PANE_PLOTS = (0.10, 0.95, 0.61, 1.0)
MIN_PIXELS = {"3d_sim": 150, "plots_sim": 800, "plots_plan": 300}  # chosen: a few lines' worth
# chosen, from the main job's 11.9 MB view: drawn in ~112 s in the software renderer on a busy
# 2-core machine; the default gives 298 s for it, 60 s for a small recording
LOAD_BASE_S, LOAD_PER_MB_S = 60.0, 20.0
CAPTURE_S = 60.0  # chosen: one frame of a drawn view takes a few seconds on a loaded core


def load_budget(rrd: Path) -> float:
    """The default seconds for the load: a base plus a share per megabyte of the recording."""
    return LOAD_BASE_S + LOAD_PER_MB_S * Path(rrd).stat().st_size / 1e6


def _pixels(png: bytes) -> dict:
    """How many pixels of the twin's (orange) and the plan's (blue) colours each pane holds."""
    from PIL import Image

    a = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    R, G, B = a[..., 0], a[..., 1], a[..., 2]
    sim = (R > 170) & (G > 70) & (G < 170) & (B < 100) & (R - B > 100)
    plan = (B > 190) & (R < 150) & (B - R > 70)
    H, W = R.shape

    def pane(mask, box):
        r0, r1, c0, c1 = box
        return int(mask[int(r0 * H):int(r1 * H), int(c0 * W):int(c1 * W)].sum())

    return {"3d_sim": pane(sim, PANE_3D), "plots_sim": pane(sim, PANE_PLOTS),
            "plots_plan": pane(plan, PANE_PLOTS)}


def drawn(counts: dict) -> bool:
    return all(counts[k] >= n for k, n in MIN_PIXELS.items())


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rerun() -> str:
    here = Path(sys.executable).parent / "rerun"
    found = str(here) if here.is_file() else shutil.which("rerun")
    if not found:
        raise ConfigError("rerun: the Rerun viewer's command is not installed (pip install "
                          "rerun-sdk)")
    return found


def _browser(chromium: str | None) -> str:
    path = chromium or shutil.which("chromium") or shutil.which("chromium-browser")
    if not path or not Path(path).exists():
        raise ConfigError("chromium: no Chromium found (Debian: apt-get install chromium; or "
                          "give --chromium PATH)")
    return path


def _wait_http(url: str, deadline: float, server: subprocess.Popen) -> None:
    while True:
        if server.poll() is not None:
            raise OutputError(f"rerun --serve-web exited with {server.returncode} before "
                              "serving the viewer")
        try:
            with urllib.request.urlopen(url, timeout=2):
                return
        except OSError:
            if time.monotonic() > deadline:
                raise OutputError(f"{url}: the web viewer did not answer in time; give it "
                                  "longer with --timeout SECONDS") from None
            time.sleep(0.2)


def take(rrd: Path, out: Path, chromium: str | None = None, load_s: float | None = None,
         capture_s: float = CAPTURE_S, stage=None) -> dict:
    """Serve ``rrd``, load it in Chromium, wait until its panes are drawn (within ``load_s``,
    by default ``load_budget(rrd)``), and write the page's screenshot to ``out`` (via
    ``.partial``, within ``capture_s`` of the draw; either may be ``math.inf``).
    ``stage(name)`` hears "serving", "loading", "drawn" and "captured". Returns the pixel
    counts, the seconds it took and the viewer's console errors."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        raise ConfigError("playwright: not installed (pip install 'twinplan[view]')") from None
    rrd, out = Path(rrd), Path(out)
    if not rrd.is_file():
        raise ConfigError(f"{rrd}: no such recording")
    browser_path, rerun = _browser(chromium), _rerun()
    load_s = load_budget(rrd) if load_s is None else load_s
    stage = stage or (lambda name: None)
    web, grpc = _free_port(), _free_port()
    start = time.monotonic()
    deadline = start + load_s
    stage("serving")
    server = subprocess.Popen(
        [rerun, "--serve-web", str(rrd), "--web-viewer-port", str(web), "--port", str(grpc),
         "--bind", "127.0.0.1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True, env={**os.environ, "RUST_LOG": "off"})
    partial = out.with_name(out.name + ".partial")
    try:
        _wait_http(f"http://127.0.0.1:{web}/", deadline, server)
        url = (f"http://127.0.0.1:{web}/?url={quote(f'rerun+http://127.0.0.1:{grpc}/proxy', '')}"
               "&renderer=webgl")
        counts, console = capture(url, partial, browser_path, deadline, label=str(rrd),
                                  capture_s=capture_s, stage=stage, budget=load_s)
    finally:
        _stop(server)
    os.replace(partial, out)
    panics = [c for c in console if "panicked" in c]
    return {"file": str(out), "pixels": counts, "drawn": drawn(counts), "panics": panics,
            "console_errors": len(console), "seconds": round(time.monotonic() - start, 1),
            "ports": [web, grpc]}


def capture(url: str, partial: Path, browser_path: str, deadline: float, label: str,
            capture_s: float = CAPTURE_S, stage=None, budget: float | None = None,
            clock=time.monotonic) -> tuple[dict, list[str]]:
    """Load ``url`` in headless Chromium, take screenshots until its panes are drawn, then write
    one more to ``partial``. Until drawn, every browser call waits until ``deadline`` (a
    ``time.monotonic`` instant; ``budget`` the seconds it stands for, for the message); the
    last screenshot has ``capture_s`` from the draw. Never Playwright's own 30 s default: a
    page rendering on a loaded core's software rasterizer can take longer than that for one
    frame. Returns the pixel counts and the page's console errors. ``clock`` is for tests."""
    from playwright.sync_api import Error as PlaywrightError
    from playwright.sync_api import sync_playwright

    stage = stage or (lambda name: None)
    budget = f"{budget:.0f} s" if budget is not None else "its time"
    longer = "; give it longer with --timeout SECONDS"

    def left_ms() -> float:  # Playwright's 0: no limit (an infinite budget)
        return 0 if math.isinf(deadline) else max(deadline - clock(), 1.0) * 1000

    console: list[str] = []
    with sync_playwright() as p:
        try:
            browser = p.chromium.launch(executable_path=browser_path, headless=True,
                                        args=list(CHROMIUM_FLAGS), timeout=left_ms())
        except PlaywrightError as e:
            raise OutputError(f"chromium: {str(e).splitlines()[0]}") from None
        try:
            stage("loading")
            try:
                page = browser.new_page(viewport={"width": SIZE[0], "height": SIZE[1]})
                page.on("console", lambda m: m.type == "error" and console.append(m.text))
                page.on("pageerror", lambda e: console.append(f"page error: {e}"))
                page.goto(url, timeout=left_ms())
                counts = {}
                while clock() < deadline:
                    counts = _pixels(page.screenshot(timeout=left_ms()))
                    if drawn(counts):
                        break
                    time.sleep(1.0)
                else:
                    raise OutputError(f"{label}: the viewer did not draw the recording in "
                                      f"{budget} (pixels: {counts}){longer}")
            except PlaywrightError as e:
                raise OutputError(f"chromium: {str(e).splitlines()[0]} (loading {label}, "
                                  f"budget {budget}){longer}") from None
            stage("drawn")
            try:
                time.sleep(2.0)  # the plots' last frame settled
                page.screenshot(path=str(partial), type="png",
                                timeout=0 if math.isinf(capture_s) else capture_s * 1000)
            except PlaywrightError as e:
                raise OutputError(f"chromium: {str(e).splitlines()[0]} (the capture after the "
                                  f"view was drawn; give it longer with --capture-timeout "
                                  "SECONDS)") from None
            counts = _pixels(partial.read_bytes())
            stage("captured")
        finally:
            browser.close()
    return counts, console


def _stop(server: subprocess.Popen) -> None:
    if server.poll() is None:
        os.killpg(server.pid, signal.SIGTERM)
        try:
            server.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(server.pid, signal.SIGKILL)
            server.wait()
