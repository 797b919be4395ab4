"""docs/ci.md as a CI job would run it: the repository laid out with the floating arm, the
page's scenario, and every ``twinplan`` command of the page, as written, in order."""

import re
import shlex
import shutil
from pathlib import Path

from tests.cli.test_mjcf_cli import EXAMPLES
from tests.cli.test_plan_cli import twinplan

PAGE = Path(__file__).parents[2] / "docs" / "ci.md"
RUN = "logs/mjcf.floating_arm/ci"


def _blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)


def _commands(block: str) -> list[list[str]]:
    joined = re.sub(r"\\\n\s*", " ", block)
    out = []
    for line in joined.splitlines():
        line = line.strip().split(" | ")[0]  # `| tee` only copies the output
        if line.startswith("twinplan "):
            out.append(shlex.split(line.replace('"$RUN"', RUN))[1:])
    return out


def test_the_ci_page_runs_as_written(tmp_path):
    text = PAGE.read_text()
    (tmp_path / "models").mkdir()
    (tmp_path / "ci").mkdir()
    (tmp_path / "logs").mkdir()
    shutil.copy(EXAMPLES / "floating_arm.xml", tmp_path / "models" / "floating_arm.xml")
    shutil.copy(EXAMPLES / "floating_arm_fold.toml", tmp_path / "models" / "fold.toml")
    (scenario,) = _blocks(text, "toml")
    (tmp_path / "ci" / "pushes.toml").write_text(scenario)
    setup, workflow = _commands(_blocks(text, "bash")[0]), _commands(_blocks(text, "yaml")[0])
    assert [c[0] for c in setup] == ["plan", "validate"]
    assert [c[0] for c in workflow] == ["validate", "compare"]
    for args in setup + workflow:
        r = twinplan(*args, cwd=tmp_path)
        assert r.returncode == 0, (args, r.stderr)
    ci = tmp_path / RUN
    assert (tmp_path / "logs" / "junit.xml").is_file()
    for name in ("report.md", "report.png", "view.rrd"):
        assert (ci / name).is_file(), name
    assert list(ci.glob("*.mcap")), "the first draw's MCAP"
