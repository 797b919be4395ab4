"""Collocation holds path constraints between its nodes: a point mass driven down at a floor
and back up, at the least effort, on 3 intervals, the lowest point between two nodes (the
floor a path constraint y ≥ 0)."""

import casadi as ca
import numpy as np
import pytest

from planner.ocp import Constraint, Phase, Problem, SolverOptions, collocation, solve

Y0, V0 = 1.0, -5.0  # m, m/s: coasting, it would reach y = −0.25 m at t = 0.5 s


def _dive(path_inside: bool, degree: int = 3, scheme: str = "radau"):
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    ode = ca.Function("ode", [x, u], [ca.vertcat(x[1], u[0])], ["x", "u"], ["xdot"])
    effort = ca.Function("l", [x, u], [u[0] ** 2], ["x", "u"], ["l"])
    floor = Constraint("clearance", ca.Function("h", [x], [x[0]], ["x"], ["h"]),
                       np.zeros(1), np.full(1, np.inf))
    T = ca.SX.sym("T")
    ends = [Constraint(name, ca.Function(name, [x, T], [x - ca.DM(value)], ["x", "T"], ["c"]),
                       np.zeros(2), np.zeros(2))
            for name, value in (("start", [Y0, V0]), ("end", [Y0, -V0]))]
    dive = Phase("dive", ode, 3, 1.0, effort, np.full(1, -100.0), np.full(1, 100.0),
                 path=(floor,))
    problem = Problem("dive", ("y", "v"), ("a",), (dive,), np.full(2, -np.inf),
                      np.full(2, np.inf), initial=(ends[0],), final=(ends[1],))
    tr = collocation(problem, degree, scheme, path_inside=path_inside)
    r = solve(tr.nlp, SolverOptions(tol=1e-10))
    assert r.status.value == "success"
    return tr, r


@pytest.mark.parametrize("scheme", ["radau", "legendre"])
def test_a_collocated_motion_dips_through_the_floor_between_nodes_only_if_asked(scheme):
    tr, r = _dive(path_inside=False, scheme=scheme)
    dipped = tr.nlp.value("dive.xc", r.x)[0]
    assert dipped.min() < -1e-3  # held at the nodes only, the path dips between them
    tr, r = _dive(path_inside=True, scheme=scheme)
    assert tr.nlp.value("dive.xc", r.x)[0].min() >= -1e-7  # IPOPT relaxes bounds by 1e-8
    assert tr.nlp.value("dive.x", r.x)[0].min() >= -1e-7  # IPOPT relaxes bounds by 1e-8


def test_radaus_last_point_is_the_next_node_and_is_not_constrained_twice():
    tr, _ = _dive(path_inside=True)
    rows = [tr.nlp.describe_row(i) for i in range(tr.nlp.g.shape[0])]
    inside = [row for row in rows if "clearance.inside" in row]
    assert len(inside) == 3 * 2  # two of the three Radau points are inside each interval


def test_the_transcription_setting_reaches_the_collocation():
    from planner.ocp.settings import TranscriptionConfig

    tr, _ = _dive(path_inside=True)
    problem = tr.problem
    rows = lambda t: sum("inside" in t.nlp.describe_row(i)  # noqa: E731
                         for i in range(t.nlp.g.shape[0]))
    on = TranscriptionConfig(method="collocation", scheme="radau").apply(problem)
    off = TranscriptionConfig(method="collocation", scheme="radau", path="nodes").apply(problem)
    assert rows(on) == 6 and rows(off) == 0

