"""Plan files round-trip exactly and reject tampering, truncation and garbage."""

import json

import numpy as np
import pytest

from planner.errors import ConfigError
from planner.ocp.plan import PhaseSpan, Plan


def make_plan(seed=0):
    rng = np.random.default_rng(seed)
    N = 7
    return Plan(system="demo", task="t", config={"task": {"horizon": 1.5}},
                t=np.linspace(0, 1.5, N + 1), states=rng.normal(size=(N + 1, 3)),
                controls=rng.normal(size=(N, 2)) * 1e-17, state_names=("a", "b", "c"),
                control_names=("u", "w"), phases=(PhaseSpan("free", 0, N, ("foot",)),),
                solver={"status": "success", "cost": 0.1 + 0.2}, versions={"casadi": "x"})


def test_round_trip_is_exact(tmp_path):
    plan = make_plan()
    path = plan.save(tmp_path / "plan.json")
    back = Plan.load(path)
    np.testing.assert_array_equal(back.states, plan.states)
    np.testing.assert_array_equal(back.controls, plan.controls)
    np.testing.assert_array_equal(back.t, plan.t)
    assert back.hash == plan.hash and back.phases == plan.phases
    assert back.solver["cost"] == 0.1 + 0.2
    assert not list(tmp_path.glob("*.partial"))


def test_hash_depends_on_content():
    assert make_plan(0).hash != make_plan(1).hash


def test_tampered_plan_is_rejected(tmp_path):
    path = make_plan().save(tmp_path / "plan.json")
    doc = json.loads(path.read_text())
    doc["states"][0][0] += 1e-12
    path.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match="hash mismatch"):
        Plan.load(path)


@pytest.mark.parametrize("content", [b"", b"\x00\x01binary", b"{\"schema\": 1}", b"[1, 2]",
                                     b"{\"schema\": 99}"])
def test_unreadable_plans_are_one_line_errors(tmp_path, content):
    path = tmp_path / "bad.json"
    path.write_bytes(content)
    with pytest.raises(ConfigError) as err:
        Plan.load(path)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_truncated_plan_is_rejected(tmp_path):
    path = make_plan().save(tmp_path / "plan.json")
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ConfigError, match="not a readable plan"):
        Plan.load(path)


def test_compiled_solve_leaves_no_build_files_behind(tmp_path, monkeypatch):
    """CasADi writes generated C sources into the working directory; a compiled solve must not
    leave them there."""
    import casadi as ca

    from planner.ocp import NLP, SolverOptions, solve

    monkeypatch.setenv("TWINPLAN_CACHE", str(tmp_path.parent / f"{tmp_path.name}-cache"))
    monkeypatch.chdir(tmp_path)
    nlp = NLP()
    x = nlp.variable("x", 2, guess=0.0)
    nlp.minimize(ca.sumsqr(x - 1))
    r = solve(nlp, SolverOptions(compiled=True))
    assert r.status.value == "success"
    np.testing.assert_allclose(r.x, [1, 1], atol=1e-8)
    assert list(tmp_path.iterdir()) == []
