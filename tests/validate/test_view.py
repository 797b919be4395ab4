"""The Rerun view of a repeated plan: the plan on the twin's clock over the whole replay, its
ghost on the twin's footholds, the error signals and heel-strike errors as plots."""

import collections

import numpy as np
import pytest

from planner import systems
from tests.cli.test_plan_cli import twinplan
from tests.validate.conftest import compass_gait_plan
from validate import cycles
from validate.disturbances import Disturbances
from validate.replay import replay

SYSTEM = systems.get("compass_gait")
STEPS = 6


@pytest.fixture(scope="module")
def passive():
    return compass_gait_plan("passive")


def test_each_cycle_of_the_plan_starts_where_the_twin_began_it(passive):
    trace, _ = replay(SYSTEM, passive, Disturbances((), 0), 0.0, STEPS, contacts=False)
    clock = cycles.on_twin_clock(passive, trace, STEPS)
    strikes = [k for k, _ in trace.touchdowns]
    assert len(strikes) == STEPS and len(clock.start_steps) == STEPS
    # cycle c starts at the state after strike c: the first state in the cycle's labels
    np.testing.assert_array_equal(clock.start_steps[1:], np.array(strikes[:-1]) + 1)
    n = len(passive.t)
    assert clock.t.shape == (STEPS * n,) and clock.states.shape == (STEPS * n, 4)
    np.testing.assert_allclose(clock.t[::n], trace.t[clock.start_steps])
    # a twin step shorter than the plan's leaves its last nodes in the next cycle
    assert clock.within[:n].all() == (strikes[0] >= clock.rows[n - 1])


def test_the_ghost_stands_on_each_foothold_of_the_twin_in_its_labels(passive):
    """At each cycle's start the ghost's striking foot is the twin's, and its legs are the
    twin's legs (swapped every step): hip and both legs within a few mm and mrad of the twin,
    which starts each step within 2 mrad of the plan."""
    trace, tw = replay(SYSTEM, passive, Disturbances((), 0), 0.0, STEPS, contacts=False)
    clock = cycles.on_twin_clock(passive, trace, STEPS)
    g = cycles.ghost(SYSTEM, passive, trace, tw, clock)
    n = len(passive.t)
    for c, s in enumerate(clock.start_steps):
        np.testing.assert_allclose(g["xpos"][c * n], trace.xpos[s], atol=5e-3)
        np.testing.assert_allclose(np.abs(np.sum(g["xquat"][c * n] * trace.xquat[s], axis=1)),
                                   1.0, atol=1e-5)
    hips = g["xpos"][::n, 0, 0]
    assert np.all(np.diff(hips) > 0.3)  # and it walks on with the twin, step by step


def _rows(path) -> tuple[dict, dict]:
    from rerun.chunk import RrdReader

    rows, times = collections.Counter(), collections.defaultdict(list)
    for chunk in RrdReader(str(path)).stream().to_chunks():
        if chunk.is_static:
            continue
        rows[chunk.entity_path] += chunk.num_rows
        batch = chunk.to_record_batch()
        if "sim_time" in batch.schema.names:
            times[chunk.entity_path] += list(
                batch.column("sim_time").cast("int64").to_numpy() / 1e9)
    return rows, {k: np.sort(v) for k, v in times.items()}


def test_the_views_plan_series_span_the_replay(tmp_path):
    """Every state's plan series: a row per planned node for every step the twin walked, each
    step's first node at the twin's start of that step; the ghost likewise; the error signal
    and a heel-strike error point per step."""
    import json

    scenario = tmp_path / "short.toml"
    scenario.write_text(f"[scenario]\ncycles = {STEPS}\n")
    r = twinplan("run", "compass_gait", "--task", "passive", "--scenario", str(scenario),
                 "--out", str(tmp_path), "--run-id", "v")
    assert r.returncode == 0, r.stderr
    run = tmp_path / "compass_gait" / "v"
    report = json.loads((run / "report.json").read_text())
    m = report["validation"]["metrics"]
    walked = m["steps_walked"]
    assert walked == STEPS
    rows, times = _rows(run / "view.rrd")
    nodes = 41
    for name in ("theta_st", "theta_sw", "dtheta_st", "dtheta_sw"):
        assert rows[f"/plots/{name}/plan"] == nodes * walked, name
        t = times[f"/plots/{name}/plan"]
        assert t[-1] > m["heel_strike_times_s"][-2]  # the last step's plan, not the first's
        assert t[-1] == pytest.approx(times[f"/plots/{name}/sim"][-1], abs=0.6)
    assert rows["/world/plan/hip"] == nodes * walked
    assert rows["/plots/hip_torque/plan"] == (nodes - 1) * walked
    assert rows["/plots/errors/leg_angles"] >= (nodes - 2) * walked
    for name in ("theta_st", "dtheta_sw"):
        np.testing.assert_allclose(times[f"/plots/heel_strike_error/{name}"],
                                   m["heel_strike_times_s"], atol=1e-9)
