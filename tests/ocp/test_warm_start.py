"""Warm starts from a saved plan: each phase of the problem started from its own part of the
plan, at the plan's own phase durations."""

from pathlib import Path

import numpy as np
import pytest

from planner import systems
from planner.ocp.plan import Plan
from planner.planning import segments_of, transcribe

PLANS = Path(__file__).resolve().parents[2] / "docs" / "results" / "study_biped"


def test_a_warm_start_from_a_multi_phase_plan_gives_each_phase_its_own_part():
    """Before: every phase got the whole plan resampled onto its grid and the whole cycle's
    duration, so a walk's double stance started as long as the half-cycle, its contact forces
    off by 150 N."""
    system = systems.get("biped")
    config = system.load_config("walk", ["model.actuation=rigid", "task.speed=0.6"])
    plan = Plan.load(PLANS / "plan.walk-rigid-0.60.json")
    tr = transcribe(config, system.build(config), plan)
    segments = {s.phase: s for s in segments_of(plan)}
    assert len(segments) == 2
    for phase in tr.problem.phases:
        seg = segments[phase.name]
        duration = float(tr.nlp.value(f"{phase.name}.T", tr.nlp.x0).ravel()[0])
        assert duration == pytest.approx(seg.duration, rel=1e-12)
        X = tr.nlp.value(f"{phase.name}.x", tr.nlp.x0)
        X = X if X.shape[0] == len(plan.state_names) else X.T
        np.testing.assert_allclose(X[:, 0], seg.states[0], atol=1e-12)
    assert sum(s.duration for s in segments.values()) == pytest.approx(plan.horizon)


def test_a_warm_start_whose_phases_are_not_the_problems_is_refused_by_name():
    from planner.errors import ConfigError

    system = systems.get("biped")
    config = system.load_config("run", ["model.actuation=rigid"])
    plan = Plan.load(PLANS / "plan.walk-rigid-0.60.json")
    with pytest.raises(ConfigError, match=r"warm start: the plan's phases \['double', "
                                          r"'single'\] are not the problem's \['stance', "
                                          r"'flight'\]"):
        transcribe(config, system.build(config), plan)
