"""``twinplan recovery``: failure rate against push impulse, on common random numbers."""

import json

import mujoco
import numpy as np
import pytest

from tests.validate.conftest import SYSTEM
from tests.validate.test_validate_cli import twinplan
from validate import scenario as scenario_mod
from validate.disturbances import Disturbances
from validate.recovery import swept


def test_every_level_keeps_each_draws_push_direction_and_time():
    levels = swept(scenario_mod.load(SYSTEM, "pushes"), [0.05, 0.2])
    m = mujoco.MjModel.from_xml_path(str(SYSTEM.mjcf))
    pushes = []
    for sc in levels:
        d = Disturbances(sc.disturbances, 11)
        d.prepare(m, None, 4000)
        pushes.append(d.pushes[0])
    a, b = pushes
    assert a["start_s"] == b["start_s"]
    np.testing.assert_allclose(np.array(b["impulse_Ns"]), 4 * np.array(a["impulse_Ns"]))
    assert np.linalg.norm(a["impulse_Ns"]) == pytest.approx(0.05, rel=1e-9)


def test_recovery_sweep_of_the_swing_up(swing_up_plan, tmp_path):
    """Unpushed, the swing-up meets its criteria; pushed by 0.5 N s it never does (its upright
    end is unstable open-loop: README, 0/20 at 0.1 N s)."""
    r = twinplan("recovery", str(swing_up_plan), "--impulses", "0,0.5", "--draws", "3",
                 "--jobs", "2", "--out", str(tmp_path), "--run-id", "s")
    assert r.returncode == 0, r.stderr
    run = tmp_path / "cart_pendulum" / "s"
    data = json.loads((run / "recovery.json").read_text())
    assert [lv["impulse_Ns"] for lv in data["levels"]] == [0.0, 0.5]
    calm, pushed = data["levels"]
    assert calm["draws"] == pushed["draws"] == 3 and len(set(data["seeds"])) == 3
    assert calm["failed"] == 0 and pushed["failed"] == 3
    assert calm["fall_rate"] == calm["failure_rate"]  # no gait metrics: a fall is a failure
    lo, hi = pushed["failure_rate_ci95"]
    assert lo < 1.0 == hi
    assert (run / "recovery.png").read_bytes()[:4] == b"\x89PNG"
    assert "| 0.5 | 3/3 |" in (run / "recovery.md").read_text()
    assert not list(run.glob("*.mcap")) and not list(run.glob("*.partial"))
    manifest = json.loads((run / "manifest.json").read_text())
    assert set(manifest["files"]) >= {"plan.json", "recovery.json", "recovery.png"}


def test_recovery_refuses_bad_input_in_one_line(swing_up_plan, tmp_path):
    for args in (["--impulses", "0,a"], ["--impulses", "0,-1"],
                 ["--impulses", "1", "--scenario", "nominal"]):
        r = twinplan("recovery", str(swing_up_plan), *args, "--out", str(tmp_path))
        assert r.returncode == 2, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
