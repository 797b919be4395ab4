"""Campaigns killed at the worst moments, then resumed; orphaned workers; memory that must not
grow with the draws.

A kill is injected deterministically: the campaign runs under a small wrapper that patches one
function of twinplan so that, at that point, the whole process group (the campaign's process
and its pool workers) gets SIGKILL, as an OOM killer or a lost machine would deliver it.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.validate.conftest import start_campaign
from tests.validate.test_validate_cli import twinplan
from tests.waiting import wait_for, within

DRAWS = "5"
ARGS = ("--scenario", "pushes", "--draws", DRAWS, "--jobs", "2")

KILL_AT = r'''
import os, signal, sys
point, argv = sys.argv[1], sys.argv[2:]


def kill():
    os.killpg(os.getpgid(0), signal.SIGKILL)


def after(module, name, when):
    """Kill the campaign when ``module.name`` is called and ``when(args)`` holds."""
    inner = getattr(module, name)

    def wrapper(*args, **kwargs):
        if when(args, "before"):
            kill()
        out = inner(*args, **kwargs)
        if when(args, "after"):
            kill()
        return out

    setattr(module, name, wrapper)


from validate import record_mcap, report, validate_run

draw = lambda args: args[0].path.name.startswith("draw-3")
if point == "start":  # before any draw has finished
    after(validate_run, "campaign", lambda a, w: w == "before")
elif point == "mid-chunk":  # draw 3's MCAP has flushed a chunk and is still being written
    after(record_mcap.Recorder, "flush", lambda a, w: w == "after" and draw(a))
elif point == "after-chunk":  # draw 3's MCAP is complete under its final name
    after(record_mcap.Recorder, "close", lambda a, w: w == "after" and draw(a))
elif point == "report":  # every draw is in; the report is being written
    after(report, "report_json", lambda a, w: w == "before")
elif point == "manifest":  # report.json and report.md are written, not the manifest
    after(validate_run.RunDir, "write_manifest", lambda a, w: w == "before")
elif point == "at-2.5s":  # a single replay's recorder, between two of its flushes
    after(record_mcap.Recorder, "add", lambda a, w: w == "before" and a[1] == "/sim/state"
          and a[2] >= 2.5)
from validate.cli import main
sys.exit(main(argv))
'''


def _campaign(plan, out, run_id, point=None) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "validate.cli"] if point is None else \
        [sys.executable, "-c", KILL_AT, point]
    return subprocess.run([*cmd, "validate", str(plan), *ARGS, "--out", str(out), "--run-id",
                           run_id], capture_output=True, text=True,
                          start_new_session=True)


def _results(run: Path) -> list[dict]:
    """Each draw's result in index order, without the run directory's own paths."""
    rows = [json.loads(line) for line in (run / "draws.jsonl").read_text().splitlines()]
    for r in rows:
        r["files"] = sorted(r["files"])
    return sorted(rows, key=lambda r: r["index"])


@pytest.fixture(scope="module")
def uninterrupted(swing_up_plan, tmp_path_factory):
    out = tmp_path_factory.mktemp("whole")
    r = _campaign(swing_up_plan, out, "whole")
    assert r.returncode in (0, 8), r.stderr
    return out / "cart_pendulum" / "whole", r.returncode


@pytest.mark.parametrize("point", ["start", "mid-chunk", "after-chunk", "report", "manifest"])
def test_a_campaign_killed_at_any_point_resumes_to_the_uninterrupted_results(
        swing_up_plan, tmp_path, uninterrupted, point):
    whole, code = uninterrupted
    killed = _campaign(swing_up_plan, tmp_path, "k", point)
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    run = tmp_path / "cart_pendulum" / "k"
    assert not (run / "manifest.json").exists()
    if point == "mid-chunk":
        assert (run / "draw-3.mcap.partial").stat().st_size > 0
    r = twinplan("resume", str(run))
    assert r.returncode == code, r.stderr
    assert not list(run.glob("*.partial"))
    assert _results(run) == _results(whole)
    manifest = json.loads((run / "manifest.json").read_text())
    assert [d["sim_state_sha256"] for d in manifest["draws"]] == [
        d["sim_state_sha256"] for d in json.loads((whole / "manifest.json").read_text())["draws"]]
    assert sorted(p.name for p in run.iterdir()) == sorted(p.name for p in whole.iterdir())
    report = json.loads((run / "report.json").read_text())
    assert report["validation"] == json.loads((whole / "report.json").read_text())["validation"]
    assert twinplan("resume", str(run)).returncode == 2  # complete now


def _alive(pids) -> list[int]:
    out = []
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
        except OSError:
            continue
        if state != "Z":
            out.append(pid)
    return out


def _session(sid: int) -> list[int]:
    pids = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                fields = (p / "stat").read_text().split(")")[-1].split()
            except OSError:
                continue
            if int(fields[3]) == sid:  # the session id
                pids.append(int(p.name))
    return pids


@pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")
def test_workers_of_a_killed_campaign_stop_with_it(swing_up_plan, tmp_path):
    p = start_campaign(swing_up_plan, tmp_path, "o", "--scenario", "pushes", "--draws", "40",
                       "--jobs", "2", stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       start_new_session=True)
    run = tmp_path / "cart_pendulum" / "o"
    wait_for(lambda: list(run.glob("draw-*.mcap")), p)
    workers = [pid for pid in _session(p.pid) if pid != p.pid]
    assert len(workers) >= 2, "the pool's workers were not found"
    p.send_signal(signal.SIGKILL)  # the campaign's process only, not its workers
    p.wait()
    dead = time.time_ns()
    # the behaviour under test: the workers stop with it (the kernel kills them as their
    # parent dies), so that none writes after its death; the wait is only a hang guard
    assert within(600, lambda: not _alive(workers)), "the workers outlived the campaign"
    late = [f.name for f in run.iterdir() if f.stat().st_mtime_ns > dead]
    assert not late, f"written after the campaign died: {late}"
    before = {f.name: f.stat().st_mtime_ns for f in run.iterdir()}
    time.sleep(1.5)
    assert {f.name: f.stat().st_mtime_ns for f in run.iterdir()} == before  # nothing more


def _rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError("no VmRSS")


@pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")
def test_a_billion_draws_campaign_does_not_grow_in_memory(swing_up_plan, tmp_path):
    p = start_campaign(swing_up_plan, tmp_path, "m", "--scenario", "pushes", "--draws",
                       "1000000000", "--record", "none", "--jobs", "2",
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    log = tmp_path / "cart_pendulum" / "m" / "draws.jsonl.partial"

    def drawing() -> bool:
        assert p.poll() is None, p.stderr.read().decode()
        return log.exists() and log.stat().st_size > 0

    try:
        wait_for(drawing, poll=0.1)
        first, lines0 = _rss_kb(p.pid), len(log.read_text().splitlines())
        time.sleep(20)
        assert p.poll() is None, p.stderr.read().decode()
        grown, lines1 = _rss_kb(p.pid) - first, len(log.read_text().splitlines())
    finally:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
    assert lines1 > lines0 + 4  # draws went on
    assert grown < 20_000, f"grew {grown} kB over {lines1 - lines0} draws"


def test_a_killed_recorder_loses_at_most_one_simulated_second(swing_up_plan, tmp_path):
    r = subprocess.run([sys.executable, "-c", KILL_AT, "at-2.5s", "validate", str(swing_up_plan),
                        "--out", str(tmp_path), "--run-id", "k"], capture_output=True,
                       text=True, start_new_session=True)
    assert r.returncode == -signal.SIGKILL, r.stderr
    run = tmp_path / "cart_pendulum" / "k"
    assert not (run / "replay.mcap").exists()
    rescued = tmp_path / "rescued.mcap"
    assert twinplan("recover", str(run / "replay.mcap.partial"), str(rescued)).returncode == 0
    from mcap.reader import make_reader

    with rescued.open("rb") as f:
        times = [m.log_time / 1e9 for _, _, m in make_reader(f).iter_messages(
            topics=["/sim/state"])]
    assert 2.5 - 1.0 <= max(times) < 2.5
    assert len(times) == len(set(times)) and times == sorted(times)
