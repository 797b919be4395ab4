"""A campaign's verdict on a robust plan's claims, judged from rates and their 95% intervals."""

import pytest

from planner.errors import ConfigError
from validate import claims, scenario
from validate.metrics import wilson


def _spread(fell=0, draws=300, violations=231, samples=3000, design=1 - 0.9772, rel=0.1):
    rate = violations / samples
    return {"draws": draws, "fell": fell, "fall_rate": fell / draws,
            "fall_rate_ci95": wilson(fell, draws), "design_violation_rate": design,
            "relative_error": rel,
            "chance": {"swing_clearance": {"worst_node": 37, "worst_node_rate": rate,
                                           "worst_node_rate_ci95": wilson(violations, samples),
                                           "overall_rate": rate / 3},
                       "normal_force": {"worst_node": 0, "worst_node_rate": 0.0,
                                        "worst_node_rate_ci95": wilson(0, samples),
                                        "overall_rate": 0.0}}}


def test_a_noise_campaign_whose_clearance_is_violated_above_its_design_fails():
    """The verdict that could not fail: 7.7% of the steps violated the clearance at its worst
    node against a design of at most 2.28% — now a failed claim that says by how much."""
    judged = {c["claim"]: c for c in claims.judge(_spread(), 0.0, 0.25)}
    assert not judged["swing_clearance"]["passed"]
    assert judged["swing_clearance"]["ci95"][0] > 1 - 0.9772
    assert judged["normal_force"]["passed"] and judged["falls"]["passed"]
    assert judged["spread"]["passed"]
    text = claims.failed(list(judged.values()))
    assert text == ["swing_clearance violated at node 37 in 7.70% of the steps (95% CI [6.80%, "
                    "8.71%]) against a design of at most 2.28%"]


def test_a_violation_rate_whose_interval_reaches_the_design_holds():
    # 2.6% measured, its interval [2.1%, 3.2%] reaching down past 2.28%
    judged = claims.judge(_spread(violations=78), 0.0, 0.25)
    assert all(c["passed"] for c in judged)


def test_one_fall_fails_a_plan_that_claims_none_and_a_wider_spread_fails_its_tolerance():
    judged = {c["claim"]: c for c in claims.judge(_spread(fell=1, violations=0, rel=0.4), 0.0,
                                                   0.25)}
    assert not judged["falls"]["passed"] and not judged["spread"]["passed"]
    assert judged["swing_clearance"]["passed"]
    allowed = {c["claim"]: c for c in claims.judge(_spread(fell=1, violations=0), 0.05, 0.25)}
    assert allowed["falls"]["passed"]


def test_a_plan_without_a_design_or_a_prediction_makes_only_the_claim_it_makes():
    s = _spread(design=None, rel=None)
    assert [c["claim"] for c in claims.judge(s, 0.0, 0.25)] == ["falls"]


@pytest.mark.parametrize(("key", "value", "message"), [
    ("fall_rate", 1.5, "need 0 <= fall_rate <= 1"),
    ("spread_tolerance", 0.0, "must be positive"),
])
def test_a_claims_scenario_with_a_bad_limit_is_refused(key, value, message):
    with pytest.raises(ConfigError, match=message):
        scenario.from_dict({"scenario": {"claims": True, key: value}}, "s", "s.toml")


def test_the_interval_of_no_falls_starts_at_exactly_zero():
    """Rounded, the Wilson interval of 0 in 300 started at 1e-17: one fall's worth of 'above
    a claim of no falls' with none."""
    assert wilson(0, 300)[0] == 0.0 and wilson(300, 300)[1] == 1.0
    assert claims.judge(_spread(violations=0), 0.0, 0.25)[0]["passed"]
