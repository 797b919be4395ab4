"""A campaign's verdict on what a plan claims under its own noise (a scenario with
``claims = true``, for plans with a noise model: a robust gait, or the nominal optimum beside
it).

A robust plan is designed to stay up open loop, to hold each chance constraint with probability
p, and to spread at its heel strikes as its periodic covariance predicts. Each claim is judged
from the campaign's rates with their Wilson 95% intervals: the fall rate fails when its interval
lies above the scenario's ``fall_rate`` (0: no falls claimed); each chance constraint's
violation rate at its worst node fails when its interval lies above the design's 1 − p; the
spread fails when ‖P_twin − P‖_F / ‖P‖_F exceeds the scenario's ``spread_tolerance``. A claim a
plan does not make is left out: a nominal optimum has no design confidence, and an orbit
unstable open loop has no predicted covariance.
"""

from __future__ import annotations


def judge(spread: dict, fall_rate: float, spread_tolerance: float) -> list[dict]:
    """The claims judged from ``spread`` (``validate.spread.SpreadStats.result``)."""
    lo, hi = spread["fall_rate_ci95"]
    out = [{"claim": "falls", "measured": spread["fall_rate"], "ci95": [lo, hi],
            "limit": fall_rate, "passed": lo <= fall_rate,
            "text": f"fell in {spread['fell']} of {spread['draws']} draws "
                    f"({spread['fall_rate']:.1%}, 95% CI [{lo:.1%}, {hi:.1%}]) against "
                    f"at most {fall_rate:.1%}"}]
    design = spread.get("design_violation_rate")
    if design is not None:
        for name, c in spread["chance"].items():
            lo, hi = c["worst_node_rate_ci95"]
            out.append({"claim": name, "measured": c["worst_node_rate"], "ci95": [lo, hi],
                        "limit": design, "node": c["worst_node"], "passed": lo <= design,
                        "text": f"{name} violated at node {c['worst_node']} in "
                                f"{c['worst_node_rate']:.2%} of the steps (95% CI [{lo:.2%}, "
                                f"{hi:.2%}]) against a design of at most {design:.2%}"})
    rel = spread.get("relative_error")
    if rel is not None:
        out.append({"claim": "spread", "measured": rel, "ci95": None,
                    "limit": spread_tolerance, "passed": rel <= spread_tolerance,
                    "text": f"heel-strike spread ‖P_twin − P‖/‖P‖ = {rel:.3f} against at most "
                            f"{spread_tolerance:g}"})
    return out


def failed(claims: list[dict]) -> list[str]:
    """One line per claim that failed."""
    return [c["text"] for c in claims if not c["passed"]]
