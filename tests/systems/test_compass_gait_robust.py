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
    from planner.ocp.robust import covariance_of
    from planner.systems import compass_gait as cg

    plan = Plan.load(robust_run / "plan.json")
    config = systems.get("compass_gait").load_config("robust")
    robust = cg.robustness(config, np.array(plan.extra["robust"]["nominal_states"]))
    tr, cov = _robust_nlp(plan)
    w = tr.nlp.x0
    P_nlp = np.array(cov.pre_jump(w))
    P = covariance_of(tr, w, robust, config.transcription.substeps)["P_minus"]
    np.testing.assert_allclose(P_nlp, P, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(P, plan.extra["robust"]["robust"]["P_pre_impact"], rtol=1e-9)


def _robust_nlp(plan):
    from planner import systems
    from planner.ocp.robust import add_covariance
    from planner.systems import compass_gait as cg

    config = systems.get("compass_gait").load_config("robust")
    tr = config.transcription.apply(cg.build_problem(config).problem)
    robust = cg.robustness(config, np.array(plan.extra["robust"]["nominal_states"]))
    cov = add_covariance(tr, robust, config.transcription.substeps)
    tr.set_guess("stance", plan.states, plan.controls, plan.horizon)
    tr.nlp.set_guess("cov.L", np.asarray(plan.extra["robust"]["robust"]["cholesky"]))
    return tr, cov


def test_the_lifted_node_covariances_start_on_their_recursion(robust_run):
    """The node covariances and interval sensitivities lifted into the NLP, guessed by running
    the recursion forward (``Covariance.fill_guess``), satisfy the NLP's own per-interval
    constraints (written apart, ``_propagation``) and, at the solved orbit, the
    periodicity."""
    import casadi as ca

    tr, cov = _robust_nlp(Plan.load(robust_run / "plan.json"))
    nlp = tr.nlp
    g = ca.Function("g", [nlp.x], [nlp.g])
    before = np.array(g(nlp.x0)).ravel()
    cov.fill_guess(nlp)
    after = np.array(g(nlp.x0)).ravel()
    rows = {b.name: slice(b.start, b.start + b.size) for b, *_ in nlp.constraints}
    assert np.abs(before[rows["cov.stance.propagation"]]).max() > 1e-2  # zeros are no guess
    assert np.abs(after[rows["cov.stance.propagation"]]).max() < 1e-9
    assert np.abs(before[rows["cov.stance.A.sensitivity"]]).max() > 0.5
    assert np.abs(after[rows["cov.stance.A.sensitivity"]]).max() < 1e-12
    assert np.abs(after[rows["cov.periodicity"]]).max() < 1e-6


def test_the_robust_nlps_hessian_couples_only_neighbouring_intervals():
    """Lifted, the covariance keeps the Lagrangian Hessian banded: no entry joins the states
    of nodes more than one interval apart along the cycle (the last node, before the heel
    strike, neighbours the first through the jump). Written as a function of the whole
    trajectory, each node's covariance depended on every earlier state: the Hessian was
    dense."""
    import casadi as ca

    from planner import systems
    from planner.ocp.robust import add_covariance
    from planner.systems import compass_gait as cg

    config = systems.get("compass_gait").load_config("robust")
    tr = config.transcription.apply(cg.build_problem(config).problem)
    robust = cg.robustness(config, np.zeros((41, 4)))
    add_covariance(tr, robust, config.transcription.substeps)
    nlp = tr.nlp
    solver = ca.nlpsol("s", "ipopt", {"x": nlp.x, "f": nlp.objective, "g": nlp.g})
    H = solver.get_function("nlp_hess_l").sparsity_out(0)
    rows, cols = (np.array(a) for a in H.get_triplet())
    node = np.full(nlp.x.shape[0], -1)
    x = nlp._x_blocks["stance.x"]
    node[x.start:x.start + x.size] = np.repeat(np.arange(x.cols), x.rows)
    both = (node[rows] >= 0) & (node[cols] >= 0)
    apart = np.abs(node[rows] - node[cols])[both] % (x.cols - 1)
    assert both.sum() > 0
    assert np.minimum(apart, x.cols - 1 - apart).max() <= 1


def test_a_lifted_covariance_off_its_recursion_gives_no_nan_back_off():
    """An iterate whose lifted node covariances are not positive semidefinite (the recursion
    not yet satisfied) made the back-off's square root NaN; IPOPT cut the step and CasADi
    printed a warning. The variance is read as zero there."""
    import casadi as ca

    from planner import systems
    from planner.ocp.robust import add_covariance
    from planner.systems import compass_gait as cg

    config = systems.get("compass_gait").load_config("robust")
    tr = config.transcription.apply(cg.build_problem(config).problem)
    add_covariance(tr, cg.robustness(config, np.zeros((41, 4))), config.transcription.substeps)
    nlp = tr.nlp
    nlp.set_guess("cov.stance", -np.ones((10, 40)))  # every node's variance negative
    g = np.array(ca.Function("g", [nlp.x], [nlp.g])(nlp.x0)).ravel()
    backoff = [b for b, *_ in nlp.constraints if b.name.endswith(".backoff")]
    assert backoff
    for b in backoff:
        assert np.isfinite(g[b.start:b.start + b.size]).all(), b.name


def test_the_robust_gait_needs_multiple_shooting(tmp_path):
    r = twinplan("plan", "compass_gait", "--task", "robust", "--set",
                 "transcription.method=collocation", "--out", str(tmp_path))
    assert r.returncode == 2 and "multiple_shooting" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def _noise_campaign(run, plan_name: str, draws: int, run_id: str, code: int = 0) -> dict:
    """The ``noise`` scenario's campaign; ``code``: its exit code, the verdict on the plan's
    claims (8: one failed)."""
    import json

    r = twinplan("validate", str(run / plan_name), "--scenario", "noise", "--draws", str(draws),
                 "--record", "none", "--jobs", "2", "--out", str(run.parent.parent),
                 "--run-id", run_id)
    assert r.returncode == code, r.stderr
    out = run.parent / run_id
    import tomllib

    scenario = tomllib.loads((out / "scenario.toml").read_text())
    # the plan's own noise, resolved
    assert scenario["disturbance"][0]["intensity"] == [0.003, 0.003]
    assert (out / "spread.png").read_bytes()[:4] == b"\x89PNG"
    spread = json.loads((out / "report.json").read_text())["spread"]
    assert spread["model"]["samples"] > 500  # the analytic model's Monte Carlo beside the twin
    return spread


def test_the_noise_scenario_fails_a_robust_plan_that_falls(robust_run, tmp_path):
    """The scenario's verdict is the plan's claims: pushed over in every draw, the robust gait
    breaks its claim of no falls (exit 8), whatever the per-draw criteria, which it only
    reports."""
    r = twinplan("validate", str(robust_run / "plan.json"), "--scenario", "noise",
                 "--disturbance", "kind=push body=hip start=0.3 duration=0.2 magnitude=100 "
                 "direction=[-1,0,0]", "--draws", "4", "--record", "none", "--jobs", "2",
                 "--out", str(tmp_path), "--run-id", "f", "--junit", str(tmp_path / "j.xml"))
    assert r.returncode == 8, r.stderr
    assert "claim not met: fell in 4 of 4 draws (100.0%" in r.stderr
    import xml.etree.ElementTree as ET

    cases = {(c.get("classname"), c.get("name")): c
             for c in ET.parse(tmp_path / "j.xml").getroot().iter("testcase")}
    falls = cases["twinplan.compass_gait.noise.claims", "falls"]
    assert "fell in 4 of 4 draws" in falls.find("failure").get("message")
    skipped = cases["twinplan.compass_gait.noise.criteria", "max_heel_strike_angle_error"]
    assert "reported, not judged" in skipped.find("skipped").get("message")


@pytest.fixture(scope="module")
def campaigns(robust_run):
    """K = 100 draws of the plan's noise in the twin, 10 steps each, nominal and robust."""
    return {name: _noise_campaign(robust_run, f, 100, f"noise-{name}")
            for name, f in (("nominal", "plan.nominal.json"), ("robust", "plan.json"))}


def test_the_twin_spreads_at_heel_strike_as_the_planner_predicts(campaigns):
    """Measured (K = 100): standard deviations 0.95× the prediction for the nominal gait,
    1.05–1.21× for the robust one; no draw falls."""
    for name, s in campaigns.items():
        assert s["samples"] > 500 and s["fell"] == 0, name
        assert all(0.8 < q < 1.4 for q in s["std_ratio"]), (name, s["std_ratio"])
        assert s["relative_error"] < 0.8, name


def test_the_nominal_gait_violates_the_clearance_the_robust_one_is_designed_for(campaigns):
    """The nominal optimum's swing foot meets the slope early in 9% of steps at the last node
    (predicted: Φ(−1.28) = 10%), far above the robust design's 1 − p = 2.3%; the stance foot
    never loses its grip in either gait."""
    nominal, robust = campaigns["nominal"], campaigns["robust"]
    design = robust["design_violation_rate"]
    assert design == pytest.approx(1 - 0.9772)
    lo, _ = nominal["chance"]["swing_clearance"]["worst_node_rate_ci95"]
    assert lo > design
    # and the twin keeps the robust gait's design (measured K = 1000: 2.20%, [1.93%, 2.51%]),
    # where, before its feet's contact parameters took effect, it violated it in 7.7–7.9%
    assert robust["chance"]["swing_clearance"]["worst_node_rate_ci95"][0] < design
    for s in (nominal, robust):
        for name in ("normal_force", "friction_downhill", "friction_uphill"):
            assert s["chance"][name]["overall_rate"] == 0.0


@pytest.mark.slow
def test_noise_campaigns_of_a_thousand_draws(robust_run):
    """K = 1000 each (measured: 15 and 14 min on 2 cores, the analytic model's Monte Carlo
    included): the same comparisons with tighter intervals; the robust gait keeps its design
    (2.20% [1.93%, 2.51%] against 2.28%), the nominal one does not and claims none (9.88%)."""
    nominal = _noise_campaign(robust_run, "plan.nominal.json", 1000, "noise-1000-nominal")
    robust = _noise_campaign(robust_run, "plan.json", 1000, "noise-1000-robust")
    for s in (nominal, robust):
        assert s["samples"] > 5000 and all(0.8 < q < 1.4 for q in s["std_ratio"])
        assert s["fall_rate_ci95"][1] < 0.01
    assert robust["chance"]["swing_clearance"]["worst_node_rate"] < \
        nominal["chance"]["swing_clearance"]["worst_node_rate"]
    assert robust["chance"]["swing_clearance"]["worst_node_rate_ci95"][0] <= \
        robust["design_violation_rate"]


def test_the_analytic_models_own_monte_carlo_spreads_as_predicted(robust_run):
    """Small noise, the model the planner linearised: 100 draws of 10 steps give standard
    deviations within 15% of the predicted ones (measured: 0.98–1.00 over 200 draws)."""
    from planner.systems.compass_gait import monte_carlo

    for name in ("plan.nominal.json", "plan.json"):
        plan = Plan.load(robust_run / name)
        S = monte_carlo(plan, 3e-3, 100, 10, seed=1)["states"]
        assert not np.isnan(S).any()  # nobody falls at this noise
        X = S[:, 3:, :].reshape(-1, 4)
        C = np.cov(X, rowvar=False)
        P = np.asarray(plan.extra["covariance"]["P_heel_strike"])
        ratio = np.sqrt(np.diag(C) / np.diag(P))
        assert np.all((ratio > 0.85) & (ratio < 1.15)), (name, ratio)


@pytest.fixture(scope="module")
def steep_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("steep")
    r = twinplan("plan", "compass_gait", "--task", "robust_steep", "--out", str(root),
                 "--run-id", "s")
    assert r.returncode == 0, r.stderr
    return root / "compass_gait" / "s"


def test_where_the_nominal_gait_is_unstable_the_robust_one_is_stable(steep_run):
    """3° at 0.8 m/s: the nominal optimum's spectral radius is 1.39, so it has no periodic
    covariance; the robust problem, started from the 1.5° robust gait, finds ρ = 0.27."""
    rob = Plan.load(steep_run / "plan.json").extra["robust"]
    assert rob["nominal"]["spectral_radius"] > 1.2 and rob["nominal"]["P_pre_impact"] is None
    assert rob["robust"]["spectral_radius"] < 0.5 and rob["robust"]["stable"]
    assert rob["continued_from"]["task"] == "robust"
    assert rob["continued_from"]["spectral_radius"] < 1
    for name, c in rob["robust"]["chance"].items():
        assert c["min_slack"] > -1e-6, name
    assert (steep_run / "ipopt-robust.log").exists()  # the start's own solver log


def test_under_noise_the_unstable_nominal_gait_falls_and_the_robust_one_walks(steep_run):
    """K = 100 in the twin (the nominal gait falls in more than 10%: measured at K = 1000,
    59.5%, 7.8 steps walked of 10 on average; the robust gait in none). The robust gait's
    verdict is exit 8 all the same: its swing clearance is violated at its worst node in 3.9%
    of the steps [2.9%, 5.3%], above its design's 2.28% — the one claim it fails."""
    import json

    nominal = _noise_campaign(steep_run, "plan.nominal.json", 100, "noise-nominal", code=8)
    robust = _noise_campaign(steep_run, "plan.json", 100, "noise-robust", code=8)
    assert nominal["P_plan"] is None and "std_ratio" not in nominal
    assert nominal["fall_rate_ci95"][0] > 0.1 and robust["fell"] == 0
    assert robust["steps_walked_ci95"][1] < 10.01
    assert nominal["steps_walked_ci95"][2] < robust["steps_walked_ci95"][1]
    report = json.loads((steep_run.parent / "noise-robust" / "report.json").read_text())
    assert report["robust"]["nominal"]["stable"] is False
    claims = report["validation"]["claims"]
    assert [c["claim"] for c in claims if not c["passed"]] == ["swing_clearance"]
    assert {c["claim"] for c in claims} >= {"falls", "spread", "normal_force"}
    md = (steep_run.parent / "noise-robust" / "report.md").read_text()
    nominal_row = next(line for line in md.splitlines() if line.startswith("| nominal |"))
    assert "(unstable)" in nominal_row and "none: unstable open loop" in nominal_row


@pytest.mark.slow
def test_steep_noise_campaigns_of_a_thousand_draws(steep_run):
    """K = 1000 each on 3° at 0.8 m/s (measured: the unstable nominal gait fell in 595, the
    analytic model's walker in 509, the robust one in none; 13 min each on 2 cores). The
    robust gait spreads as predicted (0.98–1.04×) but its swing clearance is violated at its
    worst node in 3.73% of the steps [3.38%, 4.12%] against its design's 2.28%: exit 8, that
    claim alone."""
    import json

    nominal = _noise_campaign(steep_run, "plan.nominal.json", 1000, "noise-1000-nominal",
                              code=8)
    robust = _noise_campaign(steep_run, "plan.json", 1000, "noise-1000-robust", code=8)
    assert nominal["fall_rate_ci95"][0] > 0.1 and robust["fall_rate_ci95"][1] < 0.01
    assert all(0.8 < q < 1.4 for q in robust["std_ratio"])
    assert robust["chance"]["swing_clearance"]["worst_node_rate"] < \
        nominal["chance"]["swing_clearance"]["worst_node_rate"]
    assert robust["chance"]["swing_clearance"]["worst_node_rate_ci95"][0] > \
        robust["design_violation_rate"]
    report = json.loads((steep_run.parent / "noise-1000-robust" / "report.json").read_text())
    failed = [c["claim"] for c in report["validation"]["claims"] if not c["passed"]]
    assert failed == ["swing_clearance"]


def test_the_analytic_model_keeps_the_clearance_the_robust_design_promises(campaigns):
    """Counted in the analytic model's own Monte Carlo as in the twin (a step ending before a
    clearance node violates it there): the robust gait within its design's 2.3% (measured
    1.8% over 400 draws), the nominal one far outside (11.8%)."""
    design = campaigns["robust"]["design_violation_rate"]
    robust = campaigns["robust"]["model"]["chance"]["swing_clearance"]
    nominal = campaigns["nominal"]["model"]["chance"]["swing_clearance"]
    assert robust["samples_per_node"] >= 900 and robust["worst_node_rate_ci95"][0] < design
    assert nominal["worst_node_rate_ci95"][0] > design
