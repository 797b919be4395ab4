"""Planning cost against the number of bodies: n-link chains through the ``--mjcf`` path.

Each chain (``tests/multibody/chains.py``: 1 m and 1 kg whatever n, a ±5 N m motor on every
degree of freedom, hinges in a plane or ball joints in 3-D) reaches a bent pose at rest in 1.5 s
from hanging straight down: every joint at 1/n rad at the end (a ball joint rotated by 1/n rad
about x), 30 intervals, the least effort. Each configuration runs in a process of its own, from
an empty build cache, and reports: IPOPT's iterations and status, wall and CPU time per
iteration (CPU time is what a busy machine distorts least), the share of it in the NLP's
function evaluations, the time to build the NLP (symbolic) and to compile it, the size of the
generated C and the peak memory of the process and of the compiler.

Configurations, side by side in one run:

- ``crba``: accelerations from the composite-rigid-body mass matrix and its symbolic LDLᵀ
  (``Dynamics.forward_dynamics_crba``, the form the planner used before), against
- ``aba``: the articulated-body algorithm (``Dynamics.forward_dynamics``), and
- ``rnea``: implicit collocation, the accelerations variables and the recursive Newton–Euler
  residual M(q) a + b(q, v) − τ = 0 a constraint at every collocation point
  (``transcription.dynamics = implicit``), and
- ``lifted``: the same with every link's twist, acceleration and wrench variables too, the
  recursion's steps equations between neighbouring links (``transcription.dynamics = lifted``:
  derivatives with O(n) non-zeros, where the RNEA residual's are dense);
- ``shooting``: multiple shooting with one RK4 step per interval (the task file's defaults), and
  ``radau``: Radau IIA collocation of degree 3 (L-stable: the chain's fastest gravity mode,
  about 7.5 n rad/s, is past RK4's stability limit on a 50 ms step from n ≈ 8 on);
- interpreted and compiled NLPs.

Every solve runs ``--iterations`` IPOPT iterations (5 by default) from the same straight-line
guess: the figures are per iteration, not per solve, and are comparable across n; whether and
in how many iterations each form converges is a separate question (the solve's status is
reported). Ball chains stop at ``--max-ball`` links (8): the benchmark then ends within about
an hour on 2 cores. An NLP whose generated C is over ``SOURCE_LIMIT_MB`` (the goal's 20 MB) runs
interpreted (``native`` says so), its source's size reported; the old form is not compiled
above 8 links.

    python benchmarks/scaling.py [--links 2 4 8 16 32] [--iterations 5] [--max-ball 8]
                                 [--forms radau/lifted ...] [--update results/scaling.json]

``--forms`` measures only the forms named (transcription/algorithm); ``--update`` then writes
the file given with those forms' runs at the chains measured (joint and n) replaced by the new
ones and every other run kept, each run stamped with the date it was measured.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

HORIZON_S, INTERVALS = 1.5, 30
# Compiled only up to the goal's size of generated C: gcc -O1 took over 13 min and 5.7 GB for
# the 25 MB Hessian of the 16-link chain's shooting NLP; a larger NLP runs interpreted and its
# source's size is still reported.
SOURCE_LIMIT_MB = 20.0
CRBA_COMPILED_MAX_N = 8  # chosen: its C grows faster than the new forms' (8.5 MB at n = 8)
FORMS = (("shooting", "crba"), ("shooting", "aba"), ("radau", "aba"), ("radau", "rnea"),
         ("radau", "lifted"))


def task_toml(n: int, joint: str, transcription: str) -> str:
    if joint == "hinge":
        goal = ", ".join(f"j{i} = {1.0 / n!r}" for i in range(n))
    else:
        c, s = float(np.cos(0.5 / n)), float(np.sin(0.5 / n))
        goal = ", ".join(f"j{i} = [{c!r}, {s!r}, 0.0, 0.0]" for i in range(n))
    method = ('method = "collocation"\nscheme = "radau"\ndegree = 3\n'
              if transcription == "radau" else 'method = "multiple_shooting"\n')
    return (f"[task]\ngoal = {{ {goal} }}\nhorizon = {HORIZON_S}\n"
            f"[transcription]\nintervals = {INTERVALS}\n{method}")


def measure(model: Path, task: str, spec: dict) -> dict:
    """Plan the MJCF file ``model`` with the task file's text ``task`` in this process, the
    dynamics form and solver settings of ``spec`` (``algorithm``: crba, aba or rnea;
    ``compiled``; ``max_iter``; ``time_limit``, s, 1800 unless given), from an empty build
    cache, and measure."""
    from planner import codegen
    from planner.multibody.dynamics import Dynamics
    from planner.ocp import solve
    from planner.planning import transcribe
    from planner.systems.mjcf_model import load_config, system_for

    if spec["algorithm"] == "crba":
        Dynamics.forward_dynamics = Dynamics.__dict__["forward_dynamics_crba"]
    sizes = []
    generate = codegen.nlp_sources

    def measured_sources(solver, directory):
        out = generate(solver, directory)
        sizes.append(sum(p.stat().st_size for p in out))
        return out

    codegen.nlp_sources = measured_sources
    work = Path(tempfile.mkdtemp(prefix="twinplan-bench-"))
    os.environ["TWINPLAN_CACHE"] = str(work / "cache")
    os.environ["TWINPLAN_MAX_NLP_SOURCE_MB"] = str(SOURCE_LIMIT_MB)
    (work / "task.toml").write_text(task)
    dynamics = {"rnea": "implicit", "lifted": "lifted"}.get(spec["algorithm"], "explicit")
    overrides = [*spec.get("overrides", ()),
                 f"solver.compiled={str(spec['compiled']).lower()}",
                 f"solver.max_iter={spec['max_iter']}",
                 f"solver.time_limit={spec.get('time_limit', 1800)}",
                 f"transcription.dynamics={dynamics}"]
    t0 = time.perf_counter()
    config = load_config(model, work / "task.toml", overrides)
    tr = transcribe(config, system_for(model).build(config))
    transcribe_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    options = config.solver.options_for(tr)
    r = solve(tr.nlp, options)
    total = time.perf_counter() - t0
    self_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    cc_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    iters = max(r.iterations, 1)
    return {
        **spec, "status": r.status.value, "iterations": r.iterations, "cost": r.cost,
        "ordering": options.ordering,
        "native": r.compiled or "interpreted",
        "wall_per_iteration_s": r.wall_s / iters, "cpu_per_iteration_s": r.cpu_s / iters,
        "eval_fraction": r.eval_wall_s / r.wall_s if r.wall_s else None,
        "transcribe_s": transcribe_s,
        "compile_s": total - r.wall_s if spec["compiled"] else None,
        "solve_s": r.wall_s, "plan_s": transcribe_s + total,
        "c_source_mb": sizes[-1] / 1e6 if sizes else None,
        "peak_rss_mb": self_kb / 1024,
        "compiler_peak_rss_mb": cc_kb / 1024 if spec["compiled"] and cc_kb else None,
    }


def child(spec: dict) -> dict:
    """One chain's configuration, in this process."""
    from tests.multibody.chains import chain_xml

    n, joint = spec["n"], spec["joint"]
    model = Path(tempfile.mkdtemp(prefix="twinplan-scaling-")) / f"chain{n}_{joint}.xml"
    model.write_text(chain_xml(n, joint))
    return measure(model, task_toml(n, joint, spec["transcription"]), spec)


def configurations(links: list[int], iterations: int, max_ball: int, forms=FORMS):
    runs, left_out = [], []
    for joint in ("hinge", "ball"):
        for n in links:
            if joint == "ball" and n > max_ball:
                continue
            for transcription, algorithm in forms:
                if joint == "ball" and algorithm == "crba":
                    continue  # the old form is measured on the planar chains
                for compiled in (False, True):
                    spec = {"joint": joint, "n": n, "transcription": transcription,
                            "algorithm": algorithm, "compiled": compiled,
                            "max_iter": iterations}
                    if algorithm == "crba" and compiled and n > CRBA_COMPILED_MAX_N:
                        left_out.append({**spec, "why": "the old form is compiled up to "
                                         f"n = {CRBA_COMPILED_MAX_N} only (its interpreted "
                                         "NLP is measured at every n)"})
                        continue
                    runs.append(spec)
    return runs, left_out


def fit_exponent(rows: list[dict], key: str, lo: int, hi: int) -> float | None:
    """The slope of log(key) against log(n) between n = lo and n = hi."""
    pts = {r["n"]: r[key] for r in rows if r.get(key)}
    if lo not in pts or hi not in pts:
        return None
    return float(np.log(pts[hi] / pts[lo]) / np.log(hi / lo))


def exponents(rows: list[dict]) -> dict[str, float]:
    """Per joint, form and mode, the growth exponent of the CPU time per iteration from n = 4
    to the largest n at which the configuration ran as labelled (a compiled NLP that fell back
    to interpreted counts as neither)."""
    out = {}
    for joint in ("hinge", "ball"):
        for transcription, algorithm in FORMS:
            for compiled in (False, True):
                sel = [r for r in rows if (r["joint"], r["transcription"], r["algorithm"],
                                           r["compiled"]) ==
                       (joint, transcription, algorithm, compiled) and r["status"] != "error"
                       and r["native"] == ("native" if compiled else "interpreted")]
                if not sel:
                    continue
                e = fit_exponent(sel, "cpu_per_iteration_s", 4, max(r["n"] for r in sel))
                if e is not None:
                    mode = "compiled" if compiled else "interpreted"
                    label = f"{joint}/{transcription}/{algorithm}/{mode}"
                    out[label] = {"p": e, "from": 4, "to": max(r["n"] for r in sel)}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--links", type=int, nargs="+", default=[2, 4, 8, 16, 32])
    parser.add_argument("--iterations", type=int, default=5)
    parser.add_argument("--max-ball", type=int, default=8)
    parser.add_argument("--forms", nargs="+", metavar="TRANSCRIPTION/ALGORITHM",
                        choices=[f"{t}/{a}" for t, a in FORMS])
    parser.add_argument("--update", type=Path, metavar="JSON")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(json.loads(args.child))))
        return
    forms = [tuple(f.split("/")) for f in args.forms] if args.forms else FORMS
    runs, left_out = configurations(args.links, args.iterations, args.max_ball, forms)
    rows = []
    for spec in runs:
        print(f"scaling: {spec}", file=sys.stderr, flush=True)
        p = subprocess.run([sys.executable, __file__, "--child", json.dumps(spec)],
                           capture_output=True, text=True, cwd=ROOT)
        if p.returncode != 0:
            rows.append({**spec, "status": "error",
                         "error": (p.stderr.strip().splitlines() or ["?"])[-1]})
        else:
            rows.append(json.loads(p.stdout.strip().splitlines()[-1]))
        rows[-1]["measured"] = time.strftime("%Y-%m-%d")
        print(f"scaling: {json.dumps(rows[-1])}", file=sys.stderr, flush=True)
    links, max_ball = args.links, args.max_ball
    if args.update is not None and args.update.exists():
        before = json.loads(args.update.read_text())
        rows, left_out = merged(before, forms, rows, left_out)
        links = sorted({*before["links"], *links})
        max_ball = max(before["max_ball"], max_ball)
    out = {"benchmark": "scaling", "horizon_s": HORIZON_S, "intervals": INTERVALS,
           "links": links, "iterations": args.iterations, "max_ball": max_ball,
           "runs": rows, "left_out": left_out}
    out["exponents"] = exponents(rows)
    from planner.planning import versions

    out["versions"] = versions()
    text = json.dumps(out, indent=2)
    if args.update is not None:
        part = args.update.with_suffix(".json.partial")
        part.write_text(text + "\n")
        part.replace(args.update)
    print(text)


def merged(old: dict, forms, rows: list[dict], left_out: list[dict]):
    """The runs of ``old`` with those of ``forms`` at the chains measured again (joint and n)
    replaced by ``rows`` (and the same for the configurations left out)."""
    again = {(r["joint"], r["n"]) for r in [*rows, *left_out]}

    def kept(r):
        return (r["transcription"], r["algorithm"]) not in forms or \
            (r["joint"], r["n"]) not in again
    return ([r for r in old["runs"] if kept(r)] + rows,
            [r for r in old["left_out"] if kept(r)] + left_out)


if __name__ == "__main__":
    main()
