"""Hypothesis strategies and reference helpers for the Lie-group tests."""

import numpy as np
from hypothesis import strategies as st

# The angles the house style asks for: the two singular points of the maps and a regular one.
ANGLES = [0.0, 1e-8, 1.0, np.pi - 1e-6]

floats = st.floats(-1.0, 1.0, allow_nan=False)
unit_axes = st.tuples(floats, floats, floats).filter(
    lambda a: np.linalg.norm(a) > 1e-3).map(lambda a: np.array(a) / np.linalg.norm(a))
angles = st.one_of(st.sampled_from(ANGLES), st.floats(0.0, np.pi - 1e-6))
rotvecs = st.builds(lambda n, t: n * t, unit_axes, angles)
vectors = st.tuples(floats, floats, floats).map(lambda a: 2.0 * np.array(a))
twists = st.builds(lambda v, w: np.concatenate([v, w]), vectors, rotvecs)
quats = st.builds(lambda a, b: np.concatenate([a, b]), st.tuples(floats), vectors).filter(
    lambda q: np.linalg.norm(q) > 1e-2).map(lambda q: q / np.linalg.norm(q))


def expm(A, terms=30):
    """Matrix exponential by scaling and squaring of a Taylor series (test reference only)."""
    s = max(0, int(np.ceil(np.log2(max(np.linalg.norm(A, 1), 1e-300)))) + 1)
    B = A / 2**s
    out, term = np.eye(len(A)), np.eye(len(A))
    for k in range(1, terms):
        term = term @ B / k
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def assert_finite(*arrays):
    for a in arrays:
        assert np.all(np.isfinite(a)), a
