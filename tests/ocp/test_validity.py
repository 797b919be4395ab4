"""The validity check between nodes (``planner.ocp.validity``): on a point mass whose motion is
known in closed form, and on the biped's stored study gaits that a review found invalid."""

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from planner.ocp.problem import Constraint, Impact, Phase, Problem
from planner.ocp.transcription import Segment
from planner.ocp.validity import check, checked

ROOT = Path(__file__).resolve().parents[2]


def _mass(impact=None, friction=None, bounds=None, first_node=0):
    """A unit point mass on a line above a floor at 0: x = (height, rate), u the force; the
    floor's force on it is (t, n) = (u, 9.81 + u) (a made-up contact for the cone test)."""
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    ode = ca.Function("ode", [x, u], [ca.vertcat(x[1], u)], ["x", "u"], ["xdot"])
    height = Constraint("clearance", ca.Function("h", [x], [x[0]], ["x"], ["h"]), np.zeros(1),
                        np.full(1, np.inf), first_node=first_node)
    force = ca.Function("f", [x, u], [ca.vertcat(u, 9.81 + u)], ["x", "u"], ["lambda"])
    phase = Phase("fly", ode, 1, 1.0, ca.Function("l", [x], [0], ["x"], ["l"]), np.full(1, -10),
                  np.full(1, 10), duration_bounds=bounds, path=(height,),
                  contact_force=force if friction else None, friction=friction, impact=impact)
    return Problem("mass", ("z", "dz"), ("F",), (phase,), np.full(2, -np.inf),
                   np.full(2, np.inf))


def _flight(v0: float, h: float = 1.0) -> Segment:
    """From the floor at rate v0, under the constant force that brings it back to the floor
    at the interval's end: x(t) = v0 t − v0 t² / h."""
    a = -2 * v0 / h
    return Segment("fly", np.array([0.0, h]), np.array([[0.0, v0], [0.0, -v0]]),
                   np.array([[a]]), np.zeros((1, 0)), h)


def test_a_motion_that_dips_below_the_floor_between_nodes_fails_by_its_depth():
    """Both nodes on the floor, the path under it in between by h/4 at mid-interval."""
    r = check(_mass(), [_flight(-1.0)], [])
    assert not r["passed"]
    assert r["path"]["fly.clearance"] == pytest.approx(0.25, rel=1e-3)
    assert any("fly.clearance" in f for f in r["failed"])


def test_a_motion_above_the_floor_between_nodes_passes():
    r = check(_mass(), [_flight(1.0)], [])
    assert r["passed"], r["failed"]
    assert r["path"]["fly.clearance"] == 0.0


def test_a_foot_just_lifted_that_dips_inside_its_first_interval_fails():
    """A clearance held from the phase's second node on (a foot lifting off at the first) was
    not checked in the first interval at all: a foot leaving with a downward rate went through
    the floor there unreported. Its first node is left out, the points after it are not."""
    r = check(_mass(first_node=1), [_flight(-1.0)], [])
    assert not r["passed"]
    assert r["path"]["fly.clearance"] == pytest.approx(0.25, rel=1e-3)
    below = _flight(1.0)  # its first node 1 mm under the floor, the integrator's error there
    below.states[0, 0] = -1e-3
    below.controls[0, 0] = -1.9  # and above it at the end: x(1) = 0.049
    assert check(_mass(first_node=1), [below], [])["passed"]
    assert not check(_mass(first_node=0), [below], [])["passed"]


def test_a_force_outside_its_friction_cone_fails_and_one_inside_passes():
    # u = −2: (t, n) = (−2, 7.81), |t| / μn = 2 / (0.2 · 7.81) > 1 for μ = 0.2, < 1 for μ = 1
    assert not check(_mass(friction=0.2), [_flight(1.0)], [])["passed"]
    inside = check(_mass(friction=1.0), [_flight(1.0)], [])
    assert inside["passed"] and inside["force"]["cone_ratio"] == pytest.approx(2 / 7.81)


def test_an_impulse_that_pulls_fails():
    x = ca.SX.sym("x", 2)
    pulling = Impact(ca.Function("i", [x], [ca.vertcat(0.0, x[1])]), ("foot",), 1.0)
    r = check(_mass(impact=pulling), [_flight(1.0)], [])  # ends at rate −1: impulse −1
    assert not r["passed"] and r["impulse"]["tensile"] == pytest.approx(-1.0)
    assert "an impulse pulls" in " ".join(r["failed"])


def test_a_phase_on_its_duration_bound_is_reported():
    r = check(_mass(bounds=(1.0, 2.0)), [_flight(1.0)], [])
    assert r["on_bound"] == ["fly duration at its min 1 s"] and not r["passed"]
    assert check(_mass(bounds=(0.5, 2.0)), [_flight(1.0)], [])["passed"]


def test_only_problems_that_declare_friction_or_impacts_are_checked():
    assert not checked(_mass())
    assert checked(_mass(friction=1.0))


def _stored(name: str) -> dict:
    from planner import systems
    from planner.ocp.plan import Plan
    from planner.planning import config_of_plan, segments_of

    system = systems.get("biped")
    plan = Plan.load(ROOT / "docs" / "results" / "study_biped" / name)
    config = config_of_plan(plan, system, name)
    return check(system.build(config).problem, segments_of(plan), [config.task.speed])


def test_a_rigid_walk_whose_touchdown_would_pull_the_trailing_foot_is_rejected_by_the_check():
    r = _stored("plan.walk-rigid-0.60.json")
    assert not r["passed"]
    assert r["impulse"]["tensile"] < -1.0  # N s: the ground would have to pull the foot down
    assert any(f.startswith("an impulse pulls") for f in r["failed"])


def test_a_stored_gait_whose_swing_foot_dips_between_nodes_fails_the_check():
    r = _stored("plan.walk-rigid-1.00.json")
    assert r["path"]["single.clearance_lifted"] > 1e-4  # m below the floor between nodes
    assert any("single.clearance_lifted" in f for f in r["failed"])
