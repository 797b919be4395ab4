"""Contact modes: a schedule read off a time-stepping solution, and each phase's held and free
contact conditions, on a planar body written here (x = (p_x, p_z, θ) and their rates)."""

import casadi as ca
import numpy as np
import pytest

from planner.ocp.complementarity import ContactPoint
from planner.ocp.contact_modes import (
    Mode,
    held_conditions,
    phase_intervals,
    phase_parts,
    schedule,
)

NX = 6


def _point(name: str, local: tuple[float, float, float], body: str, radius: float = 0.0):
    """A point at ``local`` = (along the body's x axis, across the plane of motion, along its
    z axis) of a body moving in the x–z plane."""
    x = ca.SX.sym("x", NX)
    th = x[2]
    a, _, c = local
    z = x[1] + a * ca.sin(-th) + c * ca.cos(th)
    px = x[0] + a * ca.cos(th) + c * ca.sin(th)
    vx = ca.jtimes(px, x[:3], x[3:])
    fn = name.replace("[", "_").replace("]", "")
    return ContactPoint(name, ca.Function(f"g_{fn}", [x], [z - radius], ["x"], ["gap"]),
                        ca.Function(f"v_{fn}", [x], [vx], ["x"], ["v_t"]), 0.8,
                        law="sticking", geom=body, body=body)


def test_a_schedule_reads_each_points_stances_from_its_gaps():
    t = np.linspace(0.0, 1.0, 101)
    heel = np.where((t <= 0.40) | (t >= 0.70), 0.0, 0.05)
    toe = np.where((t <= 0.42) | (t >= 0.695), 0.0, 0.05)  # within min_phase of the heel
    modes = schedule(t, np.column_stack([heel, toe]), ("heel", "toe"), 0.02)
    assert [m.held for m in modes] == [("heel", "toe"), (), ("heel", "toe")]
    d = [m.duration for m in modes]
    assert sum(d) == pytest.approx(1.0)
    # the heel leaves after the interval ending at 0.40, the toe after the one ending at 0.42:
    # one switch at their mean; both land on the interval from 0.69 (its end gap closed)
    assert d[0] == pytest.approx(0.41)
    assert d[2] == pytest.approx(0.31)


def test_a_short_flight_joins_its_stances_and_a_lone_touch_becomes_a_phase():
    t = np.linspace(0.0, 1.0, 101)
    foot = np.where((t <= 0.3) | ((t > 0.31) & (t <= 0.5)) | (t >= 0.9), 0.0, 0.02)
    modes = schedule(t, foot[:, None], ("foot",), 0.02)
    assert [m.held for m in modes] == [("foot",), (), ("foot",)]
    assert modes[0].duration == pytest.approx(0.5)


def test_a_flat_capsule_holds_two_normal_conditions_and_one_tangential():
    heel = _point("foot[0]", (-0.1, 0.0, 0.0), "foot", 0.02)
    toe = _point("foot[1]", (0.1, 0.0, 0.0), "foot", 0.02)
    normal, tangential = held_conditions((heel, toe), ("foot[0]", "foot[1]"), NX)
    assert normal == {"foot[0]", "foot[1]"} and len(tangential) == 1
    normal, tangential = held_conditions((heel, toe), ("foot[1]",), NX)
    assert normal == tangential == {"foot[1]"}


def test_box_corners_that_coincide_in_the_plane_count_once():
    corners = tuple(_point(f"box[{i}]", (a, w, -0.05), "box")
                    for i, (a, w) in enumerate([(-0.1, -0.1), (-0.1, 0.1), (0.1, -0.1),
                                                (0.1, 0.1)]))
    names = tuple(c.name for c in corners)
    normal, tangential = held_conditions(corners, names, NX)
    assert normal == {"box[0]", "box[2]"} and tangential == {"box[0]"}
    # the conditions kept are independent: their Jacobian has full row rank at a pose on the
    # ground, where all four are
    x = ca.SX.sym("x", NX)
    kept = ca.vertcat(*[c.gap(x) for c in corners if c.name in normal],
                      *[c.tangential_velocity(x) for c in corners if c.name in tangential])
    J = np.asarray(ca.Function("J", [x], [ca.jacobian(kept, x)])(np.r_[0, 0.05, 0, 0, 0, 0]))
    assert np.linalg.matrix_rank(J) == 3


def test_a_phase_fixes_what_it_does_not_hold_and_bounds_the_bodys_total_force():
    heel = _point("foot[0]", (-0.1, 0.0, 0.0), "foot", 0.02)
    toe = _point("foot[1]", (0.1, 0.0, 0.0), "foot", 0.02)
    other = _point("hand", (0.0, 0.0, 0.0), "hand", 0.02)
    contacts = (heel, toe, other)
    algebraic, cons = phase_parts(contacts, ("foot[0]", "foot[1]"), NX, 6)
    lb = np.concatenate([np.atleast_1d(a.lb) for a in algebraic])
    ub = np.concatenate([np.atleast_1d(a.ub) for a in algebraic])
    np.testing.assert_array_equal(lb, [0, -np.inf, 0, 0, 0, 0])  # the toe's λ_t left out
    np.testing.assert_array_equal(ub, [np.inf, np.inf, np.inf, 0, 0, 0])  # the hand free
    by = {c.name: c for c in cons}
    assert set(by) == {"held", "foot.cone", "clearance"}
    assert by["held"].fn.size_out(0) == (3, 1)
    cone = by["foot.cone"].fn
    # 10 N on the heel and 10 N on the toe bear 15 N of friction at μ = 0.8 on the heel alone
    assert np.all(np.asarray(cone(np.r_[10, 15, 10, 0, 0, 0])) >= 0)
    assert np.any(np.asarray(cone(np.r_[10, 17, 10, 0, 0, 0])) < 0)
    by_push = {c.name: c for c in phase_parts(contacts, ("foot[1]",), NX, 6, 2.0)[1]}
    assert float(by_push["foot.cone"].lb[2]) == 2.0  # the body's least push


def test_coulomb_contacts_have_no_schedule():
    c = _point("foot", (0, 0, 0), "foot")
    from dataclasses import replace

    with pytest.raises(ValueError, match="stick"):
        phase_parts((replace(c, law="coulomb"),), ("foot",), NX, 4)


def test_phases_share_the_intervals_by_duration():
    modes = (Mode(0.3, ("a",)), Mode(0.01, ()), Mode(0.29, ("a",)))
    assert phase_intervals(modes, 60) == [30, 2, 29]
