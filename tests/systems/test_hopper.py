"""The hopper's model against its twin: numbers read from the MJCF, the free dynamics and the foot
force against MuJoCo's, a held foot, the touchdown, the standing equilibrium; reading a
contact-implicit solution's schedule into hybrid phases."""

import casadi as ca
import mujoco
import numpy as np
import pytest

from planner.ocp.contact_modes import at_least
from planner.stages import sigmas
from planner.systems.hopper.model import MJCF, Model
from planner.systems.hopper.problem import durations


@pytest.fixture(scope="module")
def model():
    return Model()


def _mujoco():
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    return m, mujoco.MjData(m)


def test_the_numbers_are_read_from_the_twin(model):
    assert model.mass == pytest.approx(1.1)
    assert model.friction == 0.45 and model.gravity == 9.81
    np.testing.assert_array_equal(model.control_max, [50.0, 50.0])
    assert model.leg_range == (0.1, 0.5)
    x = model.standing(0.3)
    assert float(ca.Function("g", [], [model.gap(ca.DM(x[:4]))])()["o0"]) == \
        pytest.approx(0.0, abs=1e-15)


def test_the_free_dynamics_and_the_foot_force_equal_mujocos(model):
    """ẋ with a foot force λ against MuJoCo's qacc with the same force applied at the foot
    ball's bottom point (mj_applyFT)."""
    m, d = _mujoco()
    contact = model.contact_point("sticking")
    f = model.free_dynamics(contact)
    rng = np.random.default_rng(5)
    foot = m.body("foot").id
    for _ in range(5):
        d.qpos[:] = [rng.normal(), 0.5 + 0.1 * rng.normal(), 0.4 * rng.normal(),
                     rng.uniform(0.15, 0.45)]
        d.qvel[:] = rng.normal(size=4)
        d.ctrl[:] = rng.normal(size=2) * 10
        lam_t, lam_n = rng.normal() * 3, abs(rng.normal()) * 10
        mujoco.mj_fwdPosition(m, d)  # the kinematics and the subtree centres mj_jac uses
        bottom = d.site_xpos[m.site("foot").id] - [0.0, 0.0, model.foot_radius]
        d.qfrc_applied[:] = 0
        mujoco.mj_applyFT(m, d, np.array([lam_t, 0.0, lam_n]), np.zeros(3), bottom, foot,
                          d.qfrc_applied)
        mujoco.mj_forward(m, d)
        xdot = np.array(f(np.r_[d.qpos, d.qvel], d.ctrl, [lam_n, lam_t])).ravel()
        np.testing.assert_allclose(xdot[4:], d.qacc, rtol=1e-10, atol=1e-9)


def test_a_held_foot_does_not_accelerate_and_a_touchdown_stops_it(model):
    rng = np.random.default_rng(6)
    stance, J, drift = model.stance_dynamics(), *model._foot
    for _ in range(3):
        x = np.r_[0.1, 0.45, 0.3 * rng.normal(), 0.4, rng.normal(size=4)]
        a = np.array(stance(x, rng.normal(size=2) * 10)).ravel()[4:]
        np.testing.assert_allclose(np.array(J(x[:4]) @ a + drift(x[:4], x[4:])).ravel(), 0,
                                   atol=1e-9)
        x_plus = np.array(model.touchdown()(x)).ravel()
        np.testing.assert_array_equal(x_plus[:4], x[:4])
        np.testing.assert_allclose(np.array(J(x[:4]) @ x_plus[4:]).ravel(), 0, atol=1e-12)


def test_standing_with_the_body_weight_on_the_leg_is_an_equilibrium(model):
    """Standing at rest with thrust m_body g the ground carries the whole weight and
    nothing moves."""
    x = model.standing(0.0)
    u = np.array([0.0, 1.0 * 9.81])  # the body's 1 kg on the leg
    lam = np.array(model.stance_force()(x, u)).ravel()
    np.testing.assert_allclose(lam, [0.0, model.mass * model.gravity], atol=1e-12)
    np.testing.assert_allclose(np.array(model.stance_dynamics()(x, u)).ravel(), 0, atol=1e-12)


def test_a_schedule_becomes_phase_durations():
    stances = [(0.0, 0.5), (0.7, 0.9), (1.1, 1.5)]
    np.testing.assert_allclose(durations(stances, 1.5), [0.5, 0.2, 0.2, 0.2, 0.4])
    d = at_least((0.0, 0.3, 1.2), 0.02)  # a foot lifted at the first interval
    assert d[0] == 0.02 and sum(d) == pytest.approx(1.5)
    assert sigmas(1.0, 0.1, 1e-3) == pytest.approx([1.0, 0.1, 0.01, 1e-3])
    assert sigmas(1.0, 0.1, 3e-3)[-1] == 3e-3


def test_twinplan_run_hopper_hops_through_contacts_it_found_and_replays_them(tmp_path):
    """The preset end to end: the contact-implicit homotopy finds hops from standing still, the
    hybrid problem on their schedule converges, and the twin's replay writes a complete run
    directory whose report sets the twin's stances beside the plan's."""
    import json
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "validate.cli", "run", "hopper", "--task", "hop",
                        "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode in (0, 8), r.stderr
    run_dir = next((tmp_path / "hopper").iterdir())
    for name in ("plan.json", "report.json", "report.md", "replay.mcap", "view.rrd",
                 "report.png", "manifest.json"):
        assert (run_dir / name).is_file(), name
    plan = json.loads((run_dir / "plan.json").read_text())
    stages = plan["extra"]["stages"]
    assert [s["stage"] for s in stages] == ["sigma_1e00", "sigma_1e-01", "sigma_1e-02",
                                            "sigma_1e-03", "hybrid"]
    assert all(s["status"] == "success" for s in stages)
    schedule = plan["config"]["task"]["schedule"]
    assert len(schedule) >= 3 and sum(schedule) == pytest.approx(1.5)
    found = plan["extra"]["derived_from"]
    assert found["residual"] <= 1e-3 * 1.01 and len(found["stances"]["foot"]) >= 2
    goal = Model().standing(0.7)
    np.testing.assert_allclose(np.asarray(plan["states"][-1])[[0, 1, 2, 6, 7]],
                               goal[[0, 1, 2, 6, 7]], atol=1e-6)
    # the planned foot force: nothing in flight, pushing in stance, and rest to rest it carries
    # the whole weight: its impulse and the touchdowns' impulses (the jumps of the vertical
    # momentum, (M v)_y: every body rides on the y slide) are the weight's M g T
    normal = np.asarray(plan["extra"]["contact_forces"]["foot"]["normal"])
    h = np.diff(plan["t"])
    flying = np.zeros(len(h), dtype=bool)
    for ph in plan["phases"]:
        flying[ph["start"]:ph["stop"]] = ph["name"].startswith("flight")
    assert np.all(normal[flying] == 0) and np.all(normal[~flying] >= -1e-6)
    model = Model()

    def momentum(x):
        return float((model.tree.dynamics.mass_matrix(x[:4]) @ x[4:])[1])

    states = np.asarray(plan["states"])
    touchdowns = sum(momentum(states[ph["stop"]]) - momentum(np.asarray(
        plan["extra"]["phase_ends"][ph["name"]])) for ph in plan["phases"]
        if ph["name"].startswith("flight"))
    assert touchdowns > 0
    assert np.sum(normal * h) + touchdowns == pytest.approx(model.mass * 9.81 * 1.5, rel=0.02)
    from rerun.chunk import RrdReader

    entities = {c.entity_path for c in RrdReader(str(run_dir / "view.rrd")).stream().to_chunks()}
    assert {"/plots/contact_normal_force/plan", "/plots/contact_normal_force/sim"} <= entities
    report = json.loads((run_dir / "report.json").read_text())
    assert report["stages"][-1]["stage"] == "hybrid"
    text = (run_dir / "report.md").read_text()
    assert "Contact schedule" in text and "found by the contact-implicit stage" in text
