"""A run's verdict as a JUnit XML report, the format CI services display (``--junit FILE``).

One ``<testsuite>`` (the strict Apache Ant form — ``properties``, the test cases, ``system-out``
and ``system-err`` — that every consumer reads): a test case for the plan, one per criterion of
the verdict, one per claim a campaign judges (``validate.claims``) and one per draw. A criterion
that failed carries its measured value and its limit, a claim its rate, interval and design;
a draw that failed names the criteria it missed, or how its replay ended (diverged, fell). A
scenario that requires no draw to pass marks its criteria and draws skipped (reported, not
judged). The file is written under ``FILE.partial`` and renamed when complete.
"""

from __future__ import annotations

import json
import os
import socket
import time
import xml.etree.ElementTree as ET
from pathlib import Path


def _g(v) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def _case(suite: ET.Element, classname: str, name: str, seconds: float = 0.0,
          failure: tuple[str, str, str] | None = None, skipped: str | None = None) -> bool:
    case = ET.SubElement(suite, "testcase", name=name, classname=classname,
                         time=f"{max(seconds, 0.0):.3f}")
    if skipped:
        ET.SubElement(case, "skipped", message=skipped)
        return False
    if failure:
        kind, message, text = failure
        ET.SubElement(case, "failure", message=message, type=kind).text = text
    return failure is not None


def _criterion_failure(name: str, c: dict, v: dict) -> tuple[str, str, str] | None:
    if c.get("passed", True):
        return None
    unit = f" {c['unit']}" if c.get("unit") else ""
    if isinstance(c["value"], list):  # a campaign's: the 95% interval of its pass rate
        met = (v.get("metrics") or {}).get("criteria", {}).get(name, {}).get("passed", "?")
        lo, hi = c["value"]
        message = (f"{name} ≤ {_g(c['limit'])}{unit} met by {met} of {v.get('draws')} draws "
                   f"(pass rate 95% CI [{lo:.1%}, {hi:.1%}])")
    else:
        message = f"{name} = {_g(c['value'])}{unit} exceeds its limit {_g(c['limit'])}{unit}"
    return "criterion", message, json.dumps(c)


def _draw_failure(d: dict) -> tuple[str, str, str] | None:
    if d.get("passed", False):
        return None
    missed = [f"{k} = {_g(c['value'])} > {_g(c['limit'])}"
              for k, c in d.get("criteria", {}).items() if not c.get("passed", True)]
    status = d.get("status", "?")
    if status != "completed":
        message = f"replay {status}" + (f"; {', '.join(missed)}" if missed else "")
        return status, message, json.dumps({"status": status, "missed": missed})
    return "criteria", ", ".join(missed) or "criteria not met", json.dumps({"missed": missed})


def document(report: dict, draws: list[dict], run_dir: str) -> ET.Element:
    """The ``<testsuite>`` of a run's ``report.json`` and its draws."""
    system, task = report.get("system", "?"), report.get("task", "?")
    v = report.get("validation") or {}
    scenario = v.get("scenario", "none")
    prefix = f"twinplan.{system}.{scenario}"
    suite = ET.Element("testsuite", name=f"twinplan {system}/{task} ({scenario})",
                       timestamp=time.strftime("%Y-%m-%dT%H:%M:%S"),
                       hostname=socket.gethostname() or "localhost")
    props = ET.SubElement(suite, "properties")
    plan = report.get("plan") or {}
    for name, value in (("run", run_dir), ("exit_code", report.get("exit_code")),
                        ("plan_status", plan.get("status")), ("plan_cost", plan.get("cost")),
                        ("draws", v.get("draws"))):
        if value is not None:
            ET.SubElement(props, "property", name=name, value=_g(value))
    failures, tests = 0, 0
    status = plan.get("status", "?")
    failures += _case(suite, f"{prefix}.plan", "plan", float(plan.get("wall_s") or 0.0),
                      None if status in ("success", "acceptable") else
                      ("plan", f"plan {status} after {plan.get('iterations')} iterations",
                       json.dumps(plan)))
    tests += 1
    # a scenario requiring no draw to pass (pass_rate 0) reports its per-draw criteria only
    reported = ("reported, not judged: the scenario requires no draw to pass"
                if v.get("required_pass_rate") == 0 else None)
    skipped = 0
    for name, c in (v.get("criteria") or {}).items():
        failures += _case(suite, f"{prefix}.criteria", name, failure=_criterion_failure(name, c, v),
                          skipped=reported)
        tests, skipped = tests + 1, skipped + bool(reported)
    for c in v.get("claims") or []:
        failures += _case(suite, f"{prefix}.claims", c["claim"], failure=None if c["passed"]
                          else ("claim", c["text"], json.dumps(c)))
        tests += 1
    for d in draws:
        failures += _case(suite, f"{prefix}.draws", f"draw {d['index']} (seed {d['seed']})",
                          failure=_draw_failure(d), skipped=reported)
        tests, skipped = tests + 1, skipped + bool(reported)
    suite.set("tests", str(tests))
    suite.set("failures", str(failures))
    suite.set("errors", "0")
    suite.set("skipped", str(skipped))
    suite.set("time", f"{float(plan.get('wall_s') or 0.0):.3f}")
    ET.SubElement(suite, "system-out").text = f"report: {run_dir}/report.md"
    ET.SubElement(suite, "system-err").text = ""
    return suite


def write(run_path: Path, target: str | Path) -> Path:
    """Write the JUnit report of the run directory ``run_path`` to ``target``."""
    report = json.loads((run_path / "report.json").read_text())
    draws_file = run_path / "draws.jsonl"
    draws = [json.loads(line) for line in draws_file.read_text().splitlines() if line.strip()] \
        if draws_file.exists() else []
    draws.sort(key=lambda d: d["index"])
    tree = ET.ElementTree(document(report, draws, str(run_path)))
    ET.indent(tree)
    target = Path(target)
    partial = target.with_name(target.name + ".partial")
    with partial.open("wb") as f:
        tree.write(f, encoding="utf-8", xml_declaration=True)
        f.flush()
        os.fsync(f.fileno())
    os.replace(partial, target)
    return target
