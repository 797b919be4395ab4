"""Contact events: debounced per pair of geoms."""

from types import SimpleNamespace

import mujoco
import numpy as np

from validate.contacts import close_gaps, contact_events

XML = """<mujoco><worldbody><geom name="floor" type="plane" size="1 1 .1"/>
<body><freejoint/><geom name="a" size=".1"/></body>
<body pos="1 0 0"><freejoint/><geom name="b" size=".1"/></body></worldbody></mujoco>"""


def trace_of(steps: list[list[tuple[int, int]]], dt: float = 0.001):
    counts = np.array([len(s) for s in steps])
    geoms = np.array([p for s in steps for p in s], dtype=np.int64).reshape(-1, 2)
    return SimpleNamespace(contact_counts=counts, contact_geoms=geoms, timestep=dt,
                           t=np.arange(len(steps) + 1) * dt)


def test_close_gaps_fills_only_short_interior_gaps():
    on = np.array([0, 1, 0, 1, 0, 0, 0, 1, 0], dtype=bool)
    np.testing.assert_array_equal(close_gaps(on, 2), [0, 1, 1, 1, 0, 0, 0, 1, 0])
    np.testing.assert_array_equal(close_gaps(on, 4), [0, 1, 1, 1, 1, 1, 1, 1, 0])


def test_one_step_drop_outs_do_not_end_a_contact():
    m = mujoco.MjModel.from_xml_string(XML)
    fa = (0, 1)  # floor–a
    steps = [[], [fa], [fa], [], [fa], [fa], [], [], [], [], [], [(2, 0)], []]
    events = contact_events(trace_of(steps), m, debounce_s=0.002)
    assert [(round(t, 3), text) for t, _, text in events] == [
        (0.001, "contact floor–a starts"), (0.006, "contact floor–a ends"),
        (0.011, "contact floor–b starts"), (0.012, "contact floor–b ends")]


def test_a_contact_lasting_to_the_end_has_no_end_event():
    m = mujoco.MjModel.from_xml_string(XML)
    events = contact_events(trace_of([[], [(0, 1)], [(0, 1)]]), m)
    assert [text for *_, text in events] == ["contact floor–a starts"]
