"""The robust gait (thesis chapter 7): the periodic covariance inside the NLP, the back-offs,
and the nominal optimum beside it."""

import numpy as np
import pytest

from planner.ocp.plan import Plan
from tests.cli.test_plan_cli import twinplan


@pytest.fixture(scope="module")
def robust_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("robust")
    r = twinplan("plan", "compass_gait", "--task", "robust", "--out", str(root), "--run-id", "r")
    assert r.returncode == 0, r.stderr
    return root / "compass_gait" / "r"


def test_the_robust_gait_is_stable_and_meets_every_backed_off_constraint(robust_run):
    plan = Plan.load(robust_run / "plan.json")
    rob = plan.extra["robust"]
    nominal, robust = rob["nominal"], rob["robust"]
    assert rob["gamma"] == pytest.approx(2.0, abs=1e-3)
    assert robust["stable"] and robust["spectral_radius"] < nominal["spectral_radius"]
    assert robust["spectral_radius"] == pytest.approx(plan.extra["periodic"]["spectral_radius"])
    for name, c in robust["chance"].items():
        assert c["min_slack"] > -1e-6, name  # h − γσ ≥ 0 at every node
    # the nominal optimum takes the swing foot closer to the slope than its spread allows
    assert nominal["chance"]["swing_clearance"]["min_slack"] < -1e-3
    assert robust["cost"] > nominal["cost"]  # robustness costs torque
    x = plan.states[0]
    assert 2 * np.sin((x[0] - x[1]) / 2) / plan.horizon == pytest.approx(0.6, abs=1e-6)


def test_the_nlps_covariance_is_the_orbits_periodic_covariance(robust_run):
    """P⁻ as the NLP found it (its Cholesky factor) equals the periodic solution of the
    discrete Lyapunov equation along the solved orbit, computed afterwards from scratch."""
    from planner import systems
    from planner.ocp.robust import add_covariance, covariance_of
    from planner.systems import compass_gait as cg

    plan = Plan.load(robust_run / "plan.json")
    config = systems.get("compass_gait").load_config("robust")
    tr = cg._transcribe(config)
    robust = cg.robustness(config, np.array(plan.extra["robust"]["nominal_states"]))
    cov = add_covariance(tr, robust, config.transcription.substeps)
    tr.set_guess("stance", plan.states, plan.controls, plan.horizon)
    tr.nlp.set_guess("cov.L", np.asarray(plan.extra["robust"]["robust"]["cholesky"]))
    w = tr.nlp.x0
    P_nlp = np.array(cov.pre_jump(w))
    P = covariance_of(tr, w, robust, config.transcription.substeps)["P_minus"]
    np.testing.assert_allclose(P_nlp, P, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(P, plan.extra["robust"]["robust"]["P_pre_impact"], rtol=1e-9)


def test_the_robust_gait_needs_multiple_shooting(tmp_path):
    r = twinplan("plan", "compass_gait", "--task", "robust", "--set",
                 "transcription.method=collocation", "--out", str(tmp_path))
    assert r.returncode == 2 and "multiple_shooting" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
