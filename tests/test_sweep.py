"""The gait sweep (``twinplan study biped``): continuation order, the findings read from the
rows, and a small sweep run whole: files written, each converged point's ledger closed and its
plan saved, the second point continued from the first."""

import json
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from planner.ocp.plan import Plan
from planner.sweep import Curve, order
from planner.sweep_report import crossing, findings

COARSE = ["--set", "transcription.intervals=8", "--set", "transcription.substeps=2"]


def test_a_curve_is_continued_outwards_from_its_start():
    values = (0.2, 0.4, 0.6, 0.8, 1.0)
    assert order(values, 0.55) == (2, [3, 4], [1, 0])
    assert order(values, 0.0) == (0, [1, 2, 3, 4], [])


def test_crossing_is_interpolated_between_common_points():
    walk = {0.4: 0.1, 0.6: 0.2, 0.8: 0.4}
    run = {0.6: 0.3, 0.8: 0.3, 1.0: 0.2}
    assert crossing(walk, run) == pytest.approx(0.6 + 0.2 * 0.1 / 0.2)
    assert crossing({0.4: 0.1, 0.6: 0.2}, {0.4: 0.3, 0.6: 0.4}) is None


def _row(curve, v, cot, discretisation=0.0, valid=True):
    return {"curve": curve, "value": v, "converged": cot is not None,
            "cot_positive_work": cot, "positive_work": 1.0, "discretisation": discretisation,
            "validity": {"passed": valid, "failed": [] if valid else ["an impulse pulls"]}}


def test_findings_name_the_crossing_and_where_elasticity_saves():
    curves = [Curve("walk", "sea", "walk", (), 0.5), Curve("run", "sea", "run", (), 1.0),
              Curve("walk", "rigid", "walk", (), 0.5), Curve("run", "rigid", "run", (), 1.0)]
    rows = [_row("walk/sea", 0.5, 0.1), _row("walk/sea", 1.0, 0.5),
            _row("run/sea", 0.5, 0.3), _row("run/sea", 1.0, 0.3),
            _row("walk/rigid", 0.5, 0.2), _row("walk/rigid", 1.0, 0.4),
            _row("run/rigid", 0.5, 0.01, valid=False), _row("run/rigid", 1.0, 0.6),
            _row("walk/rigid", 1.5, 0.01, discretisation=0.5),  # fed by its integrator
            _row("walk/sea", 1.5, 0.9)]  # the invalid rigid run would make the rigid curves cross
    text = findings(rows, curves, "m/s")
    assert text[0] == "sea: walk and run cost the same at 0.75 m/s."
    assert text[1].startswith("rigid: walk is the cheaper gait at every speed where both")
    assert text[2] == "walk: sea spends less than rigid at 0.5 m/s, more at 1.0 m/s."
    assert text[3] == "run: sea spends less than rigid at 1.0 m/s, more at no speed."


def test_a_study_with_no_physical_gait_draws_no_finding():
    curves = [Curve("walk", "sea", "walk", (), 0.5), Curve("run", "sea", "run", (), 1.0)]
    rows = [_row("walk/sea", 0.5, 0.1, valid=False), _row("run/sea", 0.5, 0.3, valid=False),
            _row("walk/sea", 1.0, 0.5, discretisation=0.5), _row("run/sea", 1.0, 0.3,
                                                                  valid=False)]
    (text,) = findings(rows, curves, "m/s")
    assert text.startswith("No gait of the study is a physical one")
    unchecked = [{k: v for k, v in r.items() if k != "validity"} for r in rows]
    assert findings(unchecked, curves, "m/s") == [text]  # a gait not checked is no finding


def test_a_small_sweep_closes_every_ledger_and_continues(tmp_path):
    r = subprocess.run([sys.executable, "-m", "validate.cli", "study", "biped", "--grid",
                        "0.5,0.6", "--curve", "walk/rigid", "--jobs", "1", "--out",
                        str(tmp_path), "--run-id", "s", *COARSE],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    run = tmp_path / "biped" / "s"
    doc = json.loads((run / "study.json").read_text())
    points = doc["points"]
    assert [(p["value"], p["started_from"]) for p in points] == [(0.5, "naive"),
                                                                 (0.6, "neighbour")]
    assert all(p["converged"] for p in points)
    for p in points:
        assert abs(p["residual"]) <= 1e-6 * p["positive_work"]
        plan = Plan.load(run / f"plan.walk-rigid-{p['value']:.2f}.json")
        assert plan.extra["energy_ledger"]["cot_positive_work"] == p["cot_positive_work"]
        assert plan.states[-1][0] == pytest.approx(p["value"] * p["period"], rel=1e-6)
        assert p["validity"]["failed"] == plan.extra["validity"]["failed"]  # checked as planned
    assert (run / "study.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| walk/rigid | 0.60 | success" in (run / "study.md").read_text()


def _plan_of(phases):
    """A plan's phases and times only: (duration, contacts) per phase."""
    from planner.ocp.plan import PhaseSpan

    t, out, k = [0.0], [], 0
    for duration, contacts in phases:
        t += list(t[-1] + duration * np.linspace(0, 1, 4)[1:])
        out.append(PhaseSpan(f"p{len(out)}", k, k + 3, contacts))
        k += 3
    return SimpleNamespace(t=t, phases=tuple(out))


@pytest.mark.parametrize(("phases", "gait", "duty"), [
    # double stance then single: each foot down 2·0.1 + 0.3 of the 2·0.4 s stride
    (((0.1, ("foot_a", "foot_b")), (0.3, ("foot_a",))), "walk", 0.5 / 0.8),
    (((0.3, ("foot_a",)), (0.1, ())), "run", 0.3 / 0.8),
    # a walk's double stance or a run's flight shrunk to nothing: one foot leaves as the
    # other lands, each down half the stride
    (((0.0, ("foot_a", "foot_b")), (0.4, ("foot_a",))), "instant transfer", 0.5),
    (((0.4, ("foot_a",)), (0.0, ())), "instant transfer", 0.5),
])
def test_the_gait_is_read_from_its_phases_not_from_its_preset(phases, gait, duty):
    from planner.sweep import contact_timing

    timing = contact_timing(_plan_of(phases), legs=2)
    assert timing["gait_measured"] == gait
    assert timing["duty_factor"] == pytest.approx(duty, rel=1e-12)
    assert timing["double_support_s"] == pytest.approx(
        sum(d for d, c in phases if len(c) >= 2), abs=1e-15)
    assert timing["flight_s"] == pytest.approx(sum(d for d, c in phases if not c), abs=1e-15)
