"""``twinplan validate``/``run``/``inspect``/``recover``: files, exit codes, determinism."""

import json
import subprocess
import sys

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from planner.ocp.plan import Plan


def twinplan(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "validate.cli", *args], capture_output=True,
                          text=True, cwd=cwd)


NOISY = """
[scenario]
description = "a push and force noise"
seed = 11
[[disturbance]]
kind = "push"
body = "pendulum"
start = [0.5, 1.0]
duration = 0.1
magnitude = 1.0
[[disturbance]]
kind = "force_noise"
joints = ["x"]
intensity = [0.001]
"""


@pytest.fixture(scope="module")
def noisy_run(swing_up_plan, tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    scenario = root / "noisy.toml"
    scenario.write_text(NOISY)
    r = twinplan("validate", str(swing_up_plan), "--scenario", str(scenario), "--out",
                 str(root), "--run-id", "a")
    return root, scenario, r


def test_validate_writes_a_complete_run_directory(noisy_run):
    root, _, r = noisy_run
    assert r.returncode in (0, 8), r.stderr
    run = root / "cart_pendulum" / "a"
    names = {p.name for p in run.iterdir()}
    assert names == {"plan.json", "scenario.toml", "replay.mcap", "view.rrd", "report.json",
                     "report.md", "report.png", "manifest.json", "campaign.json", "draws.jsonl"}
    manifest = json.loads((run / "manifest.json").read_text())
    assert set(manifest["files"]) == names - {"manifest.json"}
    report = json.loads((run / "report.json").read_text())
    assert report["schema"] == 1 and report["exit_code"] == r.returncode
    assert report["validation"]["scenario"] == "noisy" and report["validation"]["seeds"] == [11]
    assert set(report["validation"]["criteria"]) >= {"max_position_error",
                                                      "final_rod_angle_error"}
    assert report["validation"]["passed"] == (r.returncode == 0)
    assert report["plan"]["horizon_s"] == 4.0 and "yaw_torque" in report["plan"][
        "control_names"]
    assert "| criterion |" in (run / "report.md").read_text()
    assert (run / "report.png").read_bytes()[:4] == b"\x89PNG"


def test_mcap_holds_plan_and_simulation(noisy_run):
    root, _, _ = noisy_run
    path = root / "cart_pendulum" / "a" / "replay.mcap"
    plan = Plan.load(root / "cart_pendulum" / "a" / "plan.json")
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert topics == {
            "/plan/state": "twinplan.State", "/plan/control": "twinplan.Control",
            "/plan/tf": "foxglove.FrameTransforms", "/sim/state": "twinplan.State",
            "/sim/control": "twinplan.Control", "/sim/tf": "foxglove.FrameTransforms",
            "/sim/contacts": "foxglove.SceneUpdate", "/sim/disturbance": "twinplan.Disturbance",
            "/events": "foxglove.Log", "/metrics": "twinplan.Metrics"}
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert meta["run"]["plan_hash"] == plan.hash
        assert json.loads(meta["draw"]["seed"]) == 11
        sim = [(msg.log_time, m) for _, _, msg, m in reader.iter_decoded_messages(
            topics=["/sim/state"])]
        plan_states = [m for *_, m in reader.iter_decoded_messages(topics=["/plan/state"])]
        disturb = [m for *_, m in reader.iter_decoded_messages(topics=["/sim/disturbance"])]
        contacts = [m for *_, m in reader.iter_decoded_messages(topics=["/sim/contacts"])]
        events = [m.message for *_, m in reader.iter_decoded_messages(topics=["/events"])]
    assert len(sim) == 4001 and sim[-1][0] == 4_000_000_000  # log_time is sim time in ns
    # the manifest's determinism hash is that of the recorded /sim/state stream itself
    import hashlib

    h = hashlib.sha256()
    with path.open("rb") as f:
        for _, _, msg in make_reader(f).iter_messages(topics=["/sim/state"]):
            h.update(msg.log_time.to_bytes(8, "little") + msg.data)
    manifest = json.loads((path.parent / "manifest.json").read_text())
    assert manifest["draws"][0]["sim_state_sha256"] == h.hexdigest()
    np.testing.assert_allclose(np.array([m.x for m in plan_states]), plan.states, atol=0)
    # every step carries the force noise; the push shows as xfrc rows on the pendulum
    assert len(disturb) == 4000 and disturb[0].bodies == ["pendulum"]
    pushed = [d for d in disturb if any(d.xfrc)]
    assert 95 <= len(pushed) <= 105
    arrows = contacts[2000].entities[0].arrows
    assert len(arrows) == 2 and all(a.shaft_length > 0.3 for a in arrows)  # ~53 N each
    assert any(e.startswith("push on pendulum") for e in events)


def test_rrd_verifies_and_holds_the_plan_beside_the_simulation(noisy_run):
    from rerun.chunk import RrdReader

    root, _, _ = noisy_run
    path = root / "cart_pendulum" / "a" / "view.rrd"
    rerun = next(p for p in (sys.executable.rsplit("/", 1)[0] + "/rerun", "rerun"))
    v = subprocess.run([rerun, "rrd", "verify", str(path)], capture_output=True, text=True)
    assert v.returncode == 0, v.stderr
    reader = RrdReader(str(path))
    assert len(reader.blueprints()) == 1
    entities = {c.entity_path for c in reader.stream().to_chunks()}
    for e in ("/world/plan/pendulum", "/world/sim/pendulum", "/world/sim/contacts",
              "/plots/w_y/plan", "/plots/w_y/sim", "/plots/force/sim",
              "/plots/contact_normal_force/sim", "/events"):
        assert e in entities, e


def test_the_same_seed_gives_bit_identical_sim_state_in_fresh_processes(noisy_run,
                                                                          swing_up_plan):
    root, scenario, r = noisy_run
    r2 = twinplan("validate", str(swing_up_plan), "--scenario", str(scenario), "--out",
                  str(root), "--run-id", "b")
    r3 = twinplan("validate", str(swing_up_plan), "--scenario", str(scenario), "--seed", "12",
                  "--out", str(root), "--run-id", "c")
    assert r2.returncode == r.returncode and r3.returncode in (0, 8)
    h = [json.loads((root / "cart_pendulum" / run / "manifest.json").read_text())["draws"][0][
        "sim_state_sha256"] for run in ("a", "b", "c")]
    assert h[0] == h[1] != h[2]


def test_inspect_and_recover_a_truncated_file(noisy_run, tmp_path):
    root, _, _ = noisy_run
    path = root / "cart_pendulum" / "a" / "replay.mcap"
    from mcap.reader import make_reader

    with path.open("rb") as f:
        total = sum(1 for _ in make_reader(f).iter_messages())
    r = twinplan("inspect", str(path))
    assert total > 20000  # 4000 steps of state, control, tf and contacts, and the rest
    assert r.returncode == 0 and f"complete, {total} messages, 0.000 – 4.000 s" in r.stdout
    assert "/sim/state" in r.stdout
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    r = twinplan("inspect", str(cut))
    assert r.returncode == 0 and "INCOMPLETE" in r.stdout
    out = tmp_path / "rescued.mcap"
    r = twinplan("recover", str(cut), str(out))
    assert r.returncode == 0, r.stderr
    n = int(r.stdout.split(": ")[1].split()[0])
    assert 1000 < n < total  # complete chunks of the first half
    with out.open("rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == n
    # refusing to overwrite, and garbage in: one line, exit 2, nothing written
    assert twinplan("recover", str(cut), str(out)).returncode == 7
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all" * 10)
    r = twinplan("recover", str(junk), str(tmp_path / "x.mcap"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.mcap").exists() and not (tmp_path / "x.mcap.partial").exists()


def test_a_diverging_replay_exits_6(swing_up_plan, tmp_path):
    scenario = tmp_path / "shove.toml"
    scenario.write_text('[[disturbance]]\nkind = "push"\nbody = "pendulum"\nstart = 1.0\n'
                        'duration = 0.01\nforce = [1e12, 0.0, 0.0]\n')
    r = twinplan("validate", str(swing_up_plan), "--scenario", str(scenario), "--out",
                 str(tmp_path), "--run-id", "d")
    assert r.returncode == 6, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "diverged at t = 1.0" in r.stderr
    report = json.loads((tmp_path / "cart_pendulum" / "d" / "report.json").read_text())
    assert report["validation"]["metrics"]["divergence"]["cause"].startswith("MuJoCo warning")
    assert not report["validation"]["passed"]
    assert not list(tmp_path.rglob("MUJOCO_LOG.TXT"))


def test_a_failing_criterion_exits_8(swing_up_plan, tmp_path):
    scenario = tmp_path / "strict.toml"
    scenario.write_text("[criteria]\nfinal_rod_angle_error = 0.01\n")
    r = twinplan("validate", str(swing_up_plan), "--scenario", str(scenario), "--out",
                 str(tmp_path), "--run-id", "e")
    assert r.returncode == 8
    assert "criteria not met: final_rod_angle_error" in r.stderr


@pytest.mark.parametrize(("args", "message"), [
    (["--scenario", "typhoon"], "unknown scenario 'typhoon'"),
    (["--draws", "0"], "--draws: need at least 1"),
])
def test_bad_validate_input_exits_2(swing_up_plan, tmp_path, args, message):
    r = twinplan("validate", str(swing_up_plan), *args, "--out", str(tmp_path))
    assert r.returncode == 2 and message in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_bad_scenario_file_and_missing_plan_exit_2(swing_up_plan, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[disturbance]]\nkind = "push"\nduration = "long"\n')
    r = twinplan("validate", str(swing_up_plan), "--scenario", str(bad), "--out",
                 str(tmp_path / "out"))
    assert r.returncode == 2 and "disturbance[0].duration: expected a number" in r.stderr
    r = twinplan("validate", str(tmp_path / "nowhere"), "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "no such plan file" in r.stderr
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").rglob("*.json"))


def test_noise_of_the_plan_on_a_plan_without_a_noise_model_exits_2(swing_up_plan, tmp_path):
    scenario = tmp_path / "plan_noise.toml"
    scenario.write_text('[[disturbance]]\nkind = "force_noise"\njoints = ["x"]\n'
                        'intensity = "plan"\n')
    r = twinplan("validate", str(swing_up_plan), "--scenario", str(scenario), "--out",
                 str(tmp_path / "out"))
    assert r.returncode == 2 and 'intensity: "plan", but the plan' in r.stderr
    assert "has no noise model" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_noise_of_the_plan_for_a_task_without_a_robust_stage_exits_2_before_planning(tmp_path):
    r = twinplan("run", "compass_gait", "--task", "passive", "--scenario", "noise", "--out",
                 str(tmp_path / "out"))
    assert r.returncode == 2 and "plans no noise model (it has no robust stage)" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


def test_a_claims_campaign_of_one_draw_exits_2_before_planning(tmp_path):
    r = twinplan("run", "compass_gait", "--task", "robust", "--scenario", "noise", "--out",
                 str(tmp_path / "out"))
    assert r.returncode == 2 and "need at least 2 draws, got 1" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


@pytest.mark.parametrize("flag", [["--grid", "0.5"], ["--curve", "walk/rigid"],
                                  ["--recheck", "study.json"]])
def test_resume_refuses_the_study_flags_it_used_to_ignore(tmp_path, flag):
    """``resume`` took a study's ``--grid``, ``--curve`` and ``--recheck`` and did nothing
    with them; it refuses them now (exit 2) and touches nothing."""
    run = tmp_path / "run"
    run.mkdir()
    r = twinplan("resume", str(run), *flag)
    assert r.returncode == 2
    assert "unrecognized arguments" in r.stderr
    assert list(run.iterdir()) == []
