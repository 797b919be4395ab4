"""Campaigns on a Dask cluster, and a killed campaign resumed without redoing its draws."""

import json
import signal
import subprocess

import pytest

from planner import systems
from tests.validate.conftest import start_campaign
from tests.validate.test_validate_cli import twinplan
from tests.waiting import wait_for


def _draws(run) -> list[dict]:
    return json.loads((run / "manifest.json").read_text())["draws"]


def _criteria(run) -> list:
    lines = (run / "draws.jsonl").read_text().splitlines()
    rows = sorted((json.loads(line) for line in lines), key=lambda r: r["index"])
    return [(r["index"], r["seed"], r["criteria"]) for r in rows]


def test_a_campaign_on_a_local_dask_cluster_matches_the_process_pool(swing_up_plan, tmp_path):
    distributed = pytest.importorskip("distributed")
    args = ("validate", str(swing_up_plan), "--scenario", "pushes", "--draws", "4",
            "--out", str(tmp_path))
    pool = twinplan(*args, "--jobs", "2", "--run-id", "pool")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        dask = twinplan(*args, "--scheduler", cluster.scheduler_address, "--run-id", "dask")
    assert pool.returncode == dask.returncode and pool.returncode in (0, 8), dask.stderr
    a, b = tmp_path / "cart_pendulum" / "pool", tmp_path / "cart_pendulum" / "dask"
    assert [d["sim_state_sha256"] for d in _draws(a)] == [d["sim_state_sha256"]
                                                          for d in _draws(b)]
    assert _criteria(a) == _criteria(b)


def test_an_unreachable_scheduler_is_one_line_and_exit_2(swing_up_plan, tmp_path):
    pytest.importorskip("distributed")
    r = twinplan("validate", str(swing_up_plan), "--draws", "2", "--scheduler",
                 "tcp://127.0.0.1:9", "--out", str(tmp_path))
    assert r.returncode == 2 and "Dask scheduler" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_a_killed_campaign_resumes_without_redoing_finished_draws(swing_up_plan, tmp_path):
    p = start_campaign(swing_up_plan, tmp_path, "k", "--scenario", "pushes", "--draws", "6",
                       "--jobs", "1", stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run = tmp_path / "cart_pendulum" / "k"
    wait_for((run / "draw-2.mcap").exists, p)
    p.send_signal(signal.SIGTERM)
    p.communicate()
    assert p.returncode == 143
    finished = {f.name: f.stat().st_mtime_ns for f in run.glob("draw-*.mcap")}
    assert 2 <= len(finished) < 6 and not (run / "report.json").exists()
    r = twinplan("resume", str(run))
    assert r.returncode in (0, 8), r.stderr
    assert all((run / n).stat().st_mtime_ns == t for n, t in finished.items())  # not redone
    assert len(list(run.glob("draw-*.mcap"))) == 6 and not list(run.glob("*.partial"))
    report = json.loads((run / "report.json").read_text())
    assert report["validation"]["draws"] == 6
    # the same draws as an uninterrupted campaign with the same seeds
    whole = twinplan("validate", str(swing_up_plan), "--scenario", "pushes", "--draws", "6",
                     "--out", str(tmp_path), "--run-id", "w")
    assert whole.returncode == r.returncode
    assert [d["sim_state_sha256"] for d in _draws(run)] == [
        d["sim_state_sha256"] for d in _draws(tmp_path / "cart_pendulum" / "w")]
    again = twinplan("resume", str(run))
    assert again.returncode == 2 and "complete" in again.stderr


def test_a_campaign_draws_mcap_gets_its_final_name_only_once_the_draw_is_logged(swing_up_plan,
                                                                               tmp_path):
    """A stop between a draw's file and its log line left a published file that the resume
    ran again; the campaign now hands the draw over with its MCAP still ``.partial``, and the
    log's writer publishes it after the line, a stop held back between the two."""
    from planner import systems
    from validate import scenario
    from validate.validation import campaign

    system = systems.get("cart_pendulum")
    seen = []

    def on_result(r):
        names = [n for n in r.files if n.endswith(".mcap")]
        seen.append([((tmp_path / n).exists(), (tmp_path / f"{n}.partial").exists())
                     for n in names])

    campaign(system, swing_up_plan, scenario.load(system, None), 1, 2, tmp_path, {}, 1,
             False, "all", None, on_result)
    assert seen == [[(False, True)], [(False, True)]]


# the shipped pushes scenario, each draw replayed on for 15 s: draws long enough to stop mid-way
PUSHES = (systems.get("cart_pendulum").scenarios_dir / "pushes.toml").read_text()
LONG_DRAWS = PUSHES.replace("[scenario]\n", "[scenario]\nrun_on = 15.0\n", 1)
assert LONG_DRAWS != PUSHES


def test_sigterm_stops_a_campaigns_workers_at_once_and_resume_finishes_it(swing_up_plan,
                                                                         tmp_path):
    """SIGTERM to a campaign on a pool of 2 took about 230 s to exit 143, the workers computing
    their draws to the end; a CI runner kills a few seconds after its SIGTERM. The workers
    must stop at once: the campaign exits with neither draw finished, in a small share of the
    time the same draws take uninterrupted on this machine, measured here under the same load
    (an absolute bound would fail a correct run on a busy machine)."""
    import time

    scenario = tmp_path / "long.toml"
    scenario.write_text(LONG_DRAWS)
    p = start_campaign(swing_up_plan, tmp_path, "t", "--scenario", str(scenario), "--draws",
                       "2", "--jobs", "2", stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                       text=True)
    run = tmp_path / "cart_pendulum" / "t"
    wait_for((run / "campaign.json").exists, p)
    time.sleep(3.0)  # both workers inside their draws (each about 14 s)
    sent = time.monotonic()
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate()
    took = time.monotonic() - sent
    assert p.returncode == 143, err
    assert len(err.strip().splitlines()) == 1 and "interrupted" in err
    assert not list(run.glob("draw-*.mcap")) and not (run / "report.json").exists()
    r = twinplan("resume", str(run))
    assert r.returncode in (0, 8), r.stderr
    started = time.monotonic()
    whole = twinplan("validate", str(swing_up_plan), "--scenario", str(scenario), "--draws",
                     "2", "--jobs", "2", "--out", str(tmp_path), "--run-id", "w")
    uninterrupted = time.monotonic() - started
    assert whole.returncode == r.returncode
    # finishing the draws in flight would have taken most of a draw (SIGTERM came 3 s into
    # draws of about 14 s); stopped at once, the exit takes a small share of it
    assert took < 0.25 * uninterrupted, (f"exited {took:.1f} s after SIGTERM; the draws take "
                                          f"{uninterrupted:.1f} s")
    assert _criteria(run) == _criteria(tmp_path / "cart_pendulum" / "w")
    assert [d["sim_state_sha256"] for d in _draws(run)] == [
        d["sim_state_sha256"] for d in _draws(tmp_path / "cart_pendulum" / "w")]
