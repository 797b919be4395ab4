"""The libraries' own messages (CasADi's NaN warnings, MuJoCo's deprecations) go to the run's
``messages.log``; stderr gets one line that counts them."""

import io
import sys
import warnings
from pathlib import Path

import casadi as ca
import mujoco

from tests.cli.test_plan_cli import twinplan
from validate import messages

ACROBOT = Path(__file__).parents[2] / "docs" / "examples" / "acrobot.xml"


def test_casadis_nan_warnings_leave_stderr_and_our_own_lines_pass(monkeypatch, tmp_path):
    """A solve meeting NaN printed one CasADi warning per evaluation (42 lines from one plan of
    dm_control's finger); they are collected, and what else is written passes at once."""
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    monkeypatch.setattr(warnings, "showwarning", warnings.showwarning)
    monkeypatch.setattr(messages, "MESSAGES", [])
    handler = mujoco.get_mju_user_warning()
    try:
        messages.install()
        x = ca.SX.sym("x")
        solver = ca.nlpsol("s", "ipopt", {"x": x, "f": ca.log(x) ** 2 + x, "g": x},
                           {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False})
        sys.stderr.write("\r  solves [###   ] 1/2")  # a progress line, unbroken
        solver(x0=-1.0, lbg=-10, ubg=10)
        print("error: ours", file=sys.stderr)
        assert solver.stats()["return_status"] == "Invalid_Number_Detected"
    finally:
        mujoco.set_mju_user_warning(handler)
    assert err.getvalue() == "\r  solves [###   ] 1/2error: ours\n"
    assert messages.MESSAGES and all(lib == "CasADi" for lib, _ in messages.MESSAGES)
    assert "NaN detected" in messages.MESSAGES[0][1]
    run = tmp_path / "run"
    run.mkdir()
    n = len(messages.MESSAGES)
    line = messages.report(run)
    assert line.startswith(f"warning: {run / 'messages.log'}: {n} message(s) from the "
                           f"libraries (CasADi {n}), the first: ")
    assert len((run / "messages.log").read_text().splitlines()) == n
    assert messages.MESSAGES == [] and messages.report(run) is None


def test_a_mujoco_deprecation_is_one_line_and_no_mujoco_log_file(tmp_path):
    """Gymnasium's half_cheetah uses ``settotalmass``: MuJoCo printed its two-line deprecation
    warning on stderr and appended it to MUJOCO_LOG.TXT in the working directory."""
    model = tmp_path / "acrobot.xml"
    model.write_text(ACROBOT.read_text().replace("<mujoco model=\"acrobot\">",
                                                 "<mujoco model=\"acrobot\">\n"
                                                 "<compiler settotalmass=\"2\"/>"))
    assert "settotalmass" in model.read_text()
    task = tmp_path / "task.toml"
    task.write_text("[task]\ngoal = { shoulder = 0.2 }\nhorizon = 1.0\n"
                    "[transcription]\nintervals = 10\n")
    r = twinplan("plan", "--mjcf", str(model), "--task", str(task), "--out", str(tmp_path),
                 "--run-id", "r", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    run = tmp_path / "mjcf.acrobot" / "r"
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(
        f"warning: {run / 'messages.log'}: 1 message(s) from the libraries ("), lines
    assert "settotalmass" in lines[0]
    assert "settotalmass" in (run / "messages.log").read_text()
    assert not list(tmp_path.rglob("MUJOCO_LOG.TXT"))
