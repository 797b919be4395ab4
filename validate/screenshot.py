"""A screenshot of a run's ``view.rrd`` as a user sees it: Rerun's web viewer, served by
``rerun --serve-web`` on loopback, loaded in headless Chromium with the WebGL renderer (the
default WebGPU path crashes on a software rasterizer: "createBuffer failed … too large").

Needs Debian's ``chromium`` and the Python package ``playwright`` (the ``view`` extra), which
drives the browser through the Chrome DevTools protocol; playwright's own browser download is
not used. The viewer has loaded the recording when its panes are drawn: the twin's colour in
the 3-D pane and both the plan's and the twin's colours in the plot pane, on the page's pixels.
Every wait is bounded and every process started is stopped.
"""

from __future__ import annotations

import io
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
                raise OutputError(f"{url}: the web viewer did not answer in time") from None
            time.sleep(0.2)


def take(rrd: Path, out: Path, chromium: str | None = None, timeout_s: float = 120.0) -> dict:
    """Serve ``rrd``, load it in Chromium, wait until its panes are drawn, and write the page's
    screenshot to ``out`` (via ``.partial``). Returns the pixel counts, the seconds it took and
    the viewer's console errors."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        raise ConfigError("playwright: not installed (pip install 'twinplan[view]')") from None
    rrd, out = Path(rrd), Path(out)
    if not rrd.is_file():
        raise ConfigError(f"{rrd}: no such recording")
    browser_path, rerun = _browser(chromium), _rerun()
    web, grpc = _free_port(), _free_port()
    start = time.monotonic()
    deadline = start + timeout_s
    server = subprocess.Popen(
        [rerun, "--serve-web", str(rrd), "--web-viewer-port", str(web), "--port", str(grpc),
         "--bind", "127.0.0.1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True, env={**os.environ, "RUST_LOG": "off"})
    partial = out.with_name(out.name + ".partial")
    try:
        _wait_http(f"http://127.0.0.1:{web}/", deadline, server)
        url = (f"http://127.0.0.1:{web}/?url={quote(f'rerun+http://127.0.0.1:{grpc}/proxy', '')}"
               "&renderer=webgl")
        counts, console = capture(url, partial, browser_path, deadline, label=str(rrd))
    finally:
        _stop(server)
    os.replace(partial, out)
    panics = [c for c in console if "panicked" in c]
    return {"file": str(out), "pixels": counts, "drawn": drawn(counts), "panics": panics,
            "console_errors": len(console), "seconds": round(time.monotonic() - start, 1),
            "ports": [web, grpc]}


def capture(url: str, partial: Path, browser_path: str, deadline: float, label: str
            ) -> tuple[dict, list[str]]:
    """Load ``url`` in headless Chromium, take screenshots until its panes are drawn, then write
    one more to ``partial``. Every browser call waits until ``deadline`` (a ``time.monotonic``
    instant), never by Playwright's own 30 s default: a page rendering on a loaded core's
    software rasterizer can take longer than that for one frame. Returns the pixel counts and
    the page's console errors."""
    from playwright.sync_api import Error as PlaywrightError
    from playwright.sync_api import sync_playwright

    def left_ms() -> float:
        return max(deadline - time.monotonic(), 1.0) * 1000

    console: list[str] = []
    with sync_playwright() as p:
        try:
            browser = p.chromium.launch(executable_path=browser_path, headless=True,
                                        args=list(CHROMIUM_FLAGS), timeout=left_ms())
        except PlaywrightError as e:
            raise OutputError(f"chromium: {str(e).splitlines()[0]}") from None
        try:
            page = browser.new_page(viewport={"width": SIZE[0], "height": SIZE[1]})
            page.on("console", lambda m: m.type == "error" and console.append(m.text))
            page.on("pageerror", lambda e: console.append(f"page error: {e}"))
            page.goto(url, timeout=left_ms())
            counts = {}
            while time.monotonic() < deadline:
                counts = _pixels(page.screenshot(timeout=left_ms()))
                if drawn(counts):
                    break
                time.sleep(1.0)
            else:
                raise OutputError(f"{label}: the viewer did not draw the recording in time "
                                  f"(pixels: {counts})")
            time.sleep(2.0)  # the plots' last frame settled
            page.screenshot(path=str(partial), type="png", timeout=left_ms())
            counts = _pixels(partial.read_bytes())
        except PlaywrightError as e:
            raise OutputError(f"chromium: {str(e).splitlines()[0]}") from None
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
