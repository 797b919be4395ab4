"""``docs/benchmarks.md`` from the benchmark scripts' JSON in ``benchmarks/results/``, so the
figures there are the scripts' own. A test checks that the page is this rendering.

    python benchmarks/dynamics_eval.py > benchmarks/results/dynamics_eval.json   # and the others
    python benchmarks/render.py            # writes docs/benchmarks.md
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # planner's settings, where a figure follows from them

from benchmarks.scaling import exponents, fit_exponent  # noqa: E402  (the one definition of the growth)

RESULTS = ROOT / "benchmarks" / "results"
PAGE = ROOT / "docs" / "benchmarks.md"


def _load(name: str) -> dict:
    return json.loads((RESULTS / f"{name}.json").read_text())


def _s(x: float) -> str:
    return f"{x:.3g} s" if x < 10 else f"{x:.1f} s"


def _table(header: tuple[str, ...], rows) -> list[str]:
    """A Markdown table: the header, its rule, a line per row of cells."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]


def _section(intro: str, header: tuple[str, ...], rows, *after: str | None) -> list[str]:
    """A section of the page: its introducing paragraph, its table, then each of the
    paragraphs ``after`` that is there (a verdict the results may not support is None)."""
    out = [intro, "", *_table(header, rows), ""]
    for paragraph in after:
        if paragraph:
            out += [paragraph, ""]
    return out


def dynamics(d: dict) -> list[str]:
    us, ratio, v = d["us_per_state"], d["ratio_to_mj_forward"], d["versions"]
    return [
        f"Forward dynamics of the {d['nv']}-DoF branching fixture (free base, two ball joints, "
        "hinges, a slide, a two-joint body), per state, median of "
        f"{d['repeats']} repeats over {d['states']} random states "
        f"(`python benchmarks/dynamics_eval.py`; casadi {v['casadi']}, mujoco {v['mujoco']}, "
        f"{v['machine']}):", "",
        *_table(("evaluation", "µs per state", "ratio to `mj_forward`"), [
            ("CasADi `Function`, interpreted", f"{us['casadi_interpreted']:.3g}",
             f"{ratio['casadi_interpreted']:.2g}"),
            ("CasADi `Function`, compiled (C code generation, gcc -O3)",
             f"{us['casadi_compiled']:.2g}", f"{ratio['casadi_compiled']:.2g}"),
            ("MuJoCo `mj_forward` (state already loaded)", f"{us['mj_forward']:.3g}", 1),
            ("MuJoCo: load state into `MjData`, then `mj_forward`",
             f"{us['mj_forward_with_state_load']:.3g}",
             f"{us['mj_forward_with_state_load'] / us['mj_forward']:.3g}")]), "",
        f"The tree and MuJoCo agree on these states to {d['max_abs_diff_vs_mujoco']:.1e}.", ""]


def planning(d: dict) -> list[str]:
    rows = [("/".join(label.split("/")[:-1]), label.split("/")[-1], r["iterations"],
             _s(r["median_solve_s"]), f"{r['eval_fraction']:.0%}", _s(r["median_ipopt_s"]),
             _s(r["build_s"]) if "build_s" in r else "–")
            for label, r in d["configurations"].items()]
    return _section(
        f"Planning the default swing-up from the naive guess, median of {d['repeats']} solves "
        "(`python benchmarks/plan_cart_pendulum.py`; a fresh cache, so the first compiled call "
        "builds):",
        ("transcription", "NLP functions", "iterations", "solve time",
         "in function evaluations", "in IPOPT", "build"), rows,
        f"Compiling makes the default multiple shooting {d['speedup_compiled']:.2g}× faster; "
        f"the fastest configuration is {d['fastest']}, with {d['fastest_eval_fraction']:.0%} "
        "of its time in evaluating the NLP's functions. Each function the NLP evaluates "
        "(objective, constraints, their derivatives, the Lagrangian Hessian) is generated as "
        "its own C file and compiled side by side on the cores, then linked into one library, "
        "cached by the hash of its C sources (`$TWINPLAN_CACHE`, default "
        "`~/.cache/twinplan`): a second process, and every task that differs only in bounds "
        "and guess, reuses it. In this run collocation factorized its KKT systems with "
        "MUMPS's quasi-dense AMD ordering (`solver.ordering = auto` then; METIS's since, "
        "[planning.md](planning.md)), multiple shooting with MUMPS's own pick.")


def matrix(d: dict) -> list[str]:
    rows = [(r["rotation"], r["method"], r["status"], r["iterations"], f"{r['cost']:.6g}",
             _s(r["wall_s"])) for r in d["rows"]]
    solved = [r for r in d["rows"] if r["status"] == "success"]
    groups: dict = {}  # costs within 0.01% of each other: one optimum
    for r in solved:
        key = next((k for k in groups if abs(r["cost"] - k) < 1e-4 * k), r["cost"])
        groups.setdefault(key, []).append(r)
    common = max(groups.values(), key=len)
    costs = [r["cost"] for r in common]
    return _section(
        "The default swing-up from the naive guess with every transcription (interpreted; the "
        "guess's rates per `guess_rates = auto`), `python benchmarks/swing_up_matrix.py`:",
        ("rotation", "transcription", "status", "iterations", "cost", "solve time"), rows,
        f"{len(solved)} of {len(d['rows'])} transcriptions solve it; {len(common)} reach the "
        f"same optimum (cost {min(costs):.6g} to {max(costs):.6g}), the other "
        f"{len(solved) - len(common)} land in other local optima (3-D pumping ones of higher "
        "cost, or another in-plane one). Warm-started from one solution, every transcription "
        "converges to its own version of the same optimum "
        "(`test_transcriptions_agree_on_the_optimal_cost`, `-m slow`).")


def resimulation(d: dict) -> list[str]:
    return [f"Re-simulating the swing-up plan's piecewise-constant controls with 100 RKMK4 "
            f"sub-steps per interval (`python benchmarks/resimulate_swing_up.py`; bounded in "
            f"`tests/systems/test_cart_pendulum.py`) lands {d['max_pose_error_m']:.2g} m from "
            f"its planned final position, {d['max_orientation_coordinate_error']:.2g} off in "
            f"the orientation coordinates and {d['max_rate_error']:.2g} in the rates: the "
            f"accuracy of the transcription ({d['transcription']}, {d['intervals']} intervals) "
            "itself.", ""]


NAIVE_AIM_S = 30.0  # s: the aim for a gait from the naive guess, whole pipeline
RK4_PRESETS = ("multiple shooting, RK4: 12 steps per interval walking, 4 running (the presets "
               "before collocation)")


def _gait_rows(gaits: list[dict]) -> list[tuple]:
    rows = []
    for g in gaits:
        w, c = g.get("interpreted"), g.get("compiled")
        if c and "not_compiled" in c:
            c, skipped = None, "not compiled: " + c["not_compiled"].removeprefix(
                "interpreted: ").split(" ($")[0]
        else:
            skipped = "–"
        rows.append((f"{g['gait']}, {g['actuation']}", f"{g['speed']:.1f} m/s",
                     f"{g['naive']['status']}, {g['naive']['last_stage_iterations']} its, "
                     f"{_s(g['naive']['wall_s'])}",
                     f"{w['iterations'][0]} its, {_s(w['median_solve_s'])}" if w else "–",
                     f"{w['eval_share']:.0%}" if w else "–",
                     f"{_s(c['median_solve_s'])} (build {_s(c['first_solve_with_build_s'])})"
                     if c else skipped,
                     f"{(c or w)['ratio_to_tropic']:.2f}" if (c or w) else "–",
                     _validity_cell((c or w or {}).get("validity"))))
    return rows


def _validity_cell(v: dict | None) -> str:
    """What the warm-started plan's fine re-integration found, in a table cell."""
    if not v or v.get("passed") is None:
        return "–"
    if v["passed"]:
        return "passes"
    more = len(v["failed"]) - 1
    return "fails: " + v["failed"][0] + (f" (and {more} more)" if more else "")


GAIT_HEADER = ("gait", "speed", "naive guess (last stage its, all stages)",
               "warm-started, interpreted", "function evaluations",
               "warm-started, compiled (first solve with the build)",
               "warm ÷ TROPIC (compiled where run)", "warm-started plan, re-integrated")


def _of_ordering(d: dict, ordering: str | None) -> list[dict]:
    return [g for g in d["gaits"] if g.get("ordering") == ordering]


def gaits(d: dict, before: dict | None = None) -> list[str]:
    """The biped's gaits: naive and warm-started solves under the planner's ordering, against
    TROPIC's published figure, the other orderings of the same run and the RK4 presets' run
    (``before``: ``biped_gaits_rk4.json``, the same script earlier)."""
    orderings = d.get("orderings") or [None]
    first = {**d, "gaits": _of_ordering(d, orderings[0])}
    v = d["versions"]
    forms = sorted({g.get("transcription", RK4_PRESETS) for g in d["gaits"]})
    under = (f", MUMPS's {orderings[0]} ordering (the planner's for collocation)"
             if orderings[0] else "")
    held = {g.get("path_constraints") for g in d["gaits"]} - {None}
    forms_note = {"points": "; path constraints held at the collocation points inside each "
                            "interval too", "nodes": "; path constraints held at the nodes only"}
    under += "".join(forms_note[h] for h in sorted(held))
    if not held and d.get("orderings"):  # a collocated run from before the setting
        under += ("; path constraints held at the nodes only (the run predates "
                  "`transcription.path = points`)")
    out = _section(
        f"The biped's gaits (`python benchmarks/biped_gaits.py --compiled`; casadi "
        f"{v['casadi']}, {v['machine']}): from the naive guess, the task's whole staged "
        f"pipeline at the speed {d['step_m_s']} m/s above; warm-started from that gait, the "
        f"last stage alone at the speed given, IPOPT with MUMPS{under}, interpreted and "
        f"compiled, median of {d['repeats']}; transcribed as {', '.join(forms)}. The anchor is "
        f"a published figure, not a run here: TROPIC's {d['tropic_warm_s']} s per warm-started "
        "7-DoF RABBIT gait (IPOPT with MA57, a desktop CPU).",
        GAIT_HEADER, _gait_rows(first["gaits"]), _tropic_verdict(first))
    for other in orderings[1:]:
        out += [f"The same run under MUMPS's {other} ordering:", "",
                *_table(GAIT_HEADER, _gait_rows(_of_ordering(d, other))), "",
                _ordering_verdict(d, orderings[0], other), ""]
    if before is not None:
        out += [f"The same script's earlier run, the gaits transcribed by {RK4_PRESETS}:", ""]
        out += gaits(before)[2:]
        out += _speedups(first, before)
    return out


def _ordering_verdict(d: dict, ours: str, other: str) -> str:
    """Per gait, the warm-started compiled solve under ``other`` against ``ours``: time per
    iteration, iterations, whole solve, and whether the two reached the same cost."""
    theirs = {(g["gait"], g["actuation"]): g for g in _of_ordering(d, other)}
    parts = []
    for g in _of_ordering(d, ours):
        o = theirs.get((g["gait"], g["actuation"]))
        a, b = (g.get("compiled") or {}), ((o or {}).get("compiled") or {})
        if "median_iteration_ms" not in a or "median_iteration_ms" not in b:
            continue
        same = abs(a["cost"][0] - b["cost"][0]) <= 1e-6 * max(1.0, abs(b["cost"][0]))
        parts.append(f"{g['gait']}, {g['actuation']}: {b['median_iteration_ms']:.3g} against "
                     f"{a['median_iteration_ms']:.3g} ms per iteration, {b['iterations'][0]} "
                     f"against {a['iterations'][0]} iterations, "
                     f"{b['median_solve_s'] / a['median_solve_s']:.2f}× the solve's time, "
                     + ("the same cost" if same else
                        f"cost {b['cost'][0]:.7g} against {a['cost'][0]:.7g}"))
    return (f"{other} against {ours}, warm-started and compiled: " + "; ".join(parts) + "."
            if parts else f"No gait converged compiled under both {ours} and {other}.")


def _speedups(d: dict, before: dict) -> list[str]:
    """Per gait, the RK4 presets' times over the collocated ones (separate runs, one machine)."""
    def best(g):
        c = g.get("compiled") or {}
        return c.get("median_solve_s") or (g.get("interpreted") or {}).get("median_solve_s")

    old = {(g["gait"], g["actuation"]): g for g in before["gaits"]}
    parts = []
    for g in d["gaits"]:
        o = old.get((g["gait"], g["actuation"]))
        if o is None or not best(g) or not best(o):
            continue
        naive = o["naive"]["wall_s"] / g["naive"]["wall_s"]
        parts.append(f"{g['gait']}, {g['actuation']} {naive:.1f}× from the naive guess and "
                     f"{best(o) / best(g):.0f}× warm-started")
    return ["Collocation against the RK4 presets (each at its fastest, compiled where it "
            "built): " + "; ".join(parts) + ".", ""] if parts else []


def _tropic_verdict(d: dict) -> str:
    ratios = [(g.get("compiled") if "median_solve_s" in g.get("compiled", {}) else
               g.get("interpreted") or {}).get("ratio_to_tropic") for g in d["gaits"]]
    ratios = [r for r in ratios if r is not None]
    if not ratios:
        return "No warm-started solve converged."
    met = sum(r <= 0.5 for r in ratios)
    naive = [g for g in d["gaits"] if g["naive"]["status"] in ("success", "acceptable")]
    fast = [f"{g['gait']}, {g['actuation']} ({_s(g['naive']['wall_s'])})" for g in naive
            if g["naive"]["wall_s"] <= NAIVE_AIM_S]
    return (f"The aim, half TROPIC's time (ratio ≤ 0.5): met by {met} of {len(ratios)} gaits; "
            f"the ratios run from {min(ratios):.2f} to {max(ratios):.2f}. From the naive guess, "
            f"the whole pipeline in ≤ {NAIVE_AIM_S:g} s: met by "
            + (", ".join(fast) if fast else "no gait") + ".")


def hopper(d: dict) -> list[str]:
    """The hopper's strategies side by side, beside NOSNOC's hopper OCP."""
    rows = []
    for name, s in d["strategies"].items():
        run = s["runs"][0]
        rows.append((name, f"{s['converged']}/{len(s['runs'])}", f"{s['median_iterations']:.0f}",
                     _s(s["median_cpu_s"]), _s(s["median_wall_s"]), f"{s['median_cost']:.5f}",
                     "exact" if run["exact_contact"] else f"{s['median_residual']:.1e}",
                     "–" if run["schedule_moved_s"] is None
                     else f"{run['schedule_moved_s'] * 1e3:.0f} ms"))
    n = d.get("nosnoc")
    if n:
        rows.append(("NOSNOC", f"{sum(r['status'] == 'success' for r in n['runs'])}/"
                     f"{len(n['runs'])}", f"{n['median_iterations']:.0f}",
                     _s(n["median_cpu_s"]), _s(n["median_wall_s"]), "(its own cost)",
                     f"{n['median_residual']:.1e}", "–"))
    t, v = d["task"], d["versions"]
    intro = (f"The hopper's {t['distance_m']} m hop in {t['horizon_s']} s "
           f"(`python benchmarks/hopper_strategies.py --repeats {d['repeats']}`; casadi "
           f"{v['casadi']}, {v['machine']}): each strategy from standing still with no force "
           "known, median of the repeats; CPU is IPOPT's, summed over a strategy's solves; "
           "wall is the whole task, the NLPs' construction included. The residual is the "
           "final plan's largest complementarity product (a hybrid plan's contacts are exact); "
           "“moved” is how far the hybrid stage moved the contact-implicit stage's touchdown "
           "and lift-off times. NOSNOC runs its own hopper model and tracking cost (its "
           "example's), so its cost is not comparable.")
    c = d.get("comparison")
    verdict = (f"The fastest strategy, {c['best_strategy']}, takes "
               f"{c['cpu_ratio_to_nosnoc']:.2f}× NOSNOC's CPU time "
               f"({c['wall_ratio_to_nosnoc']:.2f}× its wall time, setup included) to a "
               f"residual of {c['residual']:.1e} against NOSNOC's {c['nosnoc_residual']:.1e}."
               if c else None)
    return _section(intro, ("strategy", "converged", "iterations", "CPU", "wall", "cost",
                            "residual", "moved"), rows, verdict)


def _left_out_flag(d: dict) -> str:
    left = d.get("left_out") or []
    return " --no-jit" if len(left) == 2 else " --no-fatrop-jit" if left else ""


def rockit(d: dict) -> list[str]:
    """The swing-up by twinplan and by rockit from the same functions, guess and bounds."""
    best = d["configurations"][d["peer_best"]]["median_solve_s"] if d["peer_best"] else None
    rows, failed = [], []
    for name, c in d["configurations"].items():
        if "failed" in c:
            failed.append(f"{name}: {c['failed'].rstrip('.')}")
            continue
        rows.append((name, c["iterations"][-1], _s(c["median_solve_s"]),
                     f"{c['eval_share']:.0%}", f"{c['cost']:.10f}",
                     "yes" if c["same_optimum"] else "no",
                     f"{c['median_solve_s'] / best:.2f}" if best else "–",
                     _s(c["build_s"]) if "build_s" in c else "–"))
    v = d["versions"]
    intro = (f"The cart-pendulum swing-up (RK4 multiple shooting, 50 intervals of 2 steps) "
             f"planned by twinplan and by rockit {v['rockit']} from twinplan's own CasADi "
             f"functions, guess and bounds, to the same tolerance (`python benchmarks/"
             f"vs_rockit.py --repeats {d['repeats']}{_left_out_flag(d)}`; casadi "
             f"{v['casadi']}, {v['machine']}); "
             "median solve time after a first solve that builds, the build (compiled "
             "configurations) apart:")
    verdict = (f"twinplan's fastest configuration ({d['twinplan_best']}) takes "
               f"{d['ratio_to_best_peer']:.2f}× the time of the fastest peer configuration "
               f"({d['peer_best']}); the goal, at most {d['goal_ratio']}×, is "
               f"{'met' if d['goal_met'] else 'not met'}"
               f"{' against the configurations measured here' if d.get('left_out') else ''}."
               if d["ratio_to_best_peer"] is not None else None)
    left = " ".join(
        ([f"Left out: {', '.join(d['left_out'])} — {d['left_out_reason']}."]
         if d.get("left_out") else [])
        + [f"Tried, and refused by CasADi: {f}." for f in failed]) or None
    return _section(intro, ("configuration", "iterations", "solve", "in function evaluations",
                            "cost", "same optimum", "÷ best peer", "build"), rows, verdict, left)


def solvers(d: dict) -> list[str]:
    """IPOPT against FATROP on every preset."""
    rows, refused = [], []
    for name, r in d["presets"].items():
        if not r["stagewise"]:
            refused.append(f"- {name}: {r['reason']}")
            continue
        a, b = r["ipopt"], r["fatrop"]
        both = all(x["status"] in ("success", "acceptable") for x in (a, b))
        rows.append((name, r["stages"], f"{a['status']}, {a['iterations']}",
                     _s(a["median_solve_s"]), f"{b['status']}, {b['iterations']}",
                     _s(b["median_solve_s"]), f"{a['cost']:.8g} / {b['cost']:.8g}",
                     ("yes" if r["same_optimum"] else "no") if both else "– (not both solved)",
                     f"{r['fatrop_over_ipopt']:.2f}" if both else "–",
                     f"{r.get('repeats', d['repeats'])}, {r.get('measured', 'before')}"))
    verdict = ("FATROP wins on every preset it can take" if d["fatrop_wins_everywhere"] else
               "FATROP does not win across the presets, so IPOPT stays the default")
    intro = (f"IPOPT against FATROP on every task preset, each planned as `twinplan plan` "
             f"plans it, the whole pipeline from the preset's guess (`python "
             f"benchmarks/solvers.py`; casadi {d['versions']['casadi']}, "
             f"{d['versions']['machine']}; median solve of each preset's runs, a preset "
             "measured again with `--presets … --update` dated; collocation's interval "
             "variables are its stage's controls):")
    return _section(intro, ("preset", "stages", "IPOPT: status, iterations", "IPOPT solve",
                            "FATROP: status, iterations", "FATROP solve",
                            "cost IPOPT / FATROP", "same optimum", "FATROP ÷ IPOPT",
                            "runs, measured"), rows,
                    "FATROP takes only stage-wise NLPs; these presets have none:",
                    "\n".join(refused), f"{verdict}.")


def step_form(d: dict) -> list[str]:
    """A step written out against one that calls the ODE, per integrator."""
    from planner.ocp.settings import CALLS_PAY

    rows = []
    for integrator, r in d["integrators"].items():
        q = r["calls_over_inline"]
        for form in ("inline", "calls"):
            i, c = r[f"{form}, interpreted"], r[f"{form}, compiled"]
            rows.append((integrator, form, i["iterations"], _s(i["median_solve_s"]),
                         _s(c["build_s"]), f"{c['library_bytes'] / 1e6:.1f} MB",
                         _s(c["median_solve_s"]), f"{c['eval_share']:.0%}"))
        rows.append((integrator, "calls ÷ inline", "", f"{q['interpreted_solve']:.2f}",
                     f"{q['build_s']:.2f}", "", f"{q['compiled_solve']:.2f}",
                     "same optimum" if r["same_optimum"] else "different optima"))
    v = d["versions"]
    intro = (f"The swing-up's multiple-shooting step written out as one expression (`inline`) "
             f"against one that calls the ODE at each stage (`calls`, `transcription.step`), "
             f"per integrator (`python benchmarks/step_form.py --repeats {d['repeats']}`; "
             f"casadi {v['casadi']}, {v['machine']}): interpreted solve, and compiled: the "
             "build from an empty cache, the library, the solve; medians.")
    return _section(intro, ("integrator", "step", "iterations", "interpreted solve", "build",
                            "library", "compiled solve", "compiled: in evaluations"), rows,
                    "`auto`, the default, calls where the compiled build was measured to pay "
                    f"(`planner.ocp.settings.CALLS_PAY`: {', '.join(CALLS_PAY)}) and writes "
                    "the step out otherwise. RKMK4's step calls two SX Functions, a stage "
                    "(the point x₀ ⊕ (Δz, ΔΩ), the ODE there and dexp⁻¹) and the landing "
                    "retraction, so only linear combinations stay in the MX graph; with its "
                    "retractions left in that graph its build and solve had been slower "
                    "than the written-out step's.")


def drake(d: dict) -> list[str]:
    """The passive compass gait by twinplan's collocation and by Drake's."""
    rows = [("Drake, DirectCollocation + IPOPT", d["drake"]["iterations"],
             _s(d["drake"]["median_solve_s"]), "–", "–")]
    for name, r in d["twinplan"].items():
        rows.append((f"twinplan, {name.replace('_', ', ')}", r["iterations"],
                     _s(r["median_solve_s"]), _s(r["build_s"]) if r["build_s"] else "–",
                     f"{d['fixed_point_difference_by_configuration'][name]:.1e}"))
    intro = ("The passive compass gait's limit cycle by Drake's Hermite–Simpson collocation "
             "and by twinplan's Gauss–Legendre collocation, 40 intervals, tol 1e-8, the same "
             "guess (`python benchmarks/compass_gait_vs_drake.py`); medians:")
    out = _section(intro, ("configuration", "iterations", "solve", "build",
                           "fixed point − Drake's"), rows,
                   f"twinplan's degree-2 compiled collocation (Drake's order) takes "
                   f"{d['time_ratio_twinplan_to_drake']:.2f}× Drake's time.")
    if "presets" not in d:
        return out
    preset_rows = []
    for task, solvers in d["presets"].items():
        for name, r in solvers.items():
            if "refused" in r:
                preset_rows.append((task, name.upper(), "refused: " + r["refused"].split(
                    ": ", 1)[-1], "–", "–", "–", "–"))
                continue
            preset_rows.append((task, name.upper(), f"{r['status']}, "
                                + " + ".join(str(i) for i in r["iterations"]),
                                _s(r["median_solve_s"]), f"{r['cost']:.10g}",
                                f"{r['ratio_to_drake']:.2f}", f"{r['ratio_to_passive']:.2f}"))
    out += _section("Every compass-gait preset planned as `twinplan plan` plans it (its own "
                    "multiple shooting, interpreted; a robust preset's nominal stage, then its "
                    "robust one, iterations per stage), the same run, medians:",
                    ("preset", "solver", "status, iterations", "solve", "cost",
                     "÷ Drake's passive solve", "÷ twinplan's passive solve (IPOPT)"),
                    preset_rows)
    return out


def impact(d: dict) -> list[str]:
    """The compass gait's heel strike in the twin against the planner's impact map, and its
    strikes and step period against the plan's, per contact setting and gait."""
    judged = f"{d['judged_after_s'] * 1e3:g} ms"
    gaits = list(next(iter(d["settings"].values())))
    impact_rows, strike_rows = [], []
    for name, per_gait in d["settings"].items():
        cells, strikes = [], []
        for g in gaits:
            r = per_gait[g]
            e = r["impact_error"][judged]
            cells.append("–" if e["max_angle_rad"] is None else
                         f"{e['max_angle_rad'] * 1e3:.2f} / {e['max_rate_rad_s']:.3f}")
            st, T = r.get("settled_strikes"), r.get("step_period_error_s")
            strikes.append("–" if st is None or T is None else
                           f"{st['max_angle_error_rad'] * 1e3:.2f} / "
                           f"{st['max_rate_error_rad_s']:.3f} / {T * 1e3:+.2f}")
        met = all(per_gait[g]["goal_met"] for g in gaits)
        impact_rows.append((name, *cells, "yes" if met else "no"))
        strike_rows.append((name, *strikes))
    goal = d["goal"]
    intro = (f"The heel strikes of every compass gait in the twin, replayed {d['steps']} steps "
             f"without noise (`python benchmarks/impact.py --steps {d['steps']}`; MuJoCo "
             f"{d['versions']['mujoco']}). First the impact alone: at each of the twin's "
             f"strikes its state {judged} after the strike against the planner's impact map Δ "
             f"applied to the twin's own state at the strike and flowed {judged} in the "
             "analytic model; largest angle error (mrad) / rate error (rad/s) over the "
             f"strikes. Goal: within {goal['angle_rad'] * 1e3:g} mrad and "
             f"{goal['rate_rad_s']:g} rad/s on every gait.")
    after = ("Then the orbit the twin settles on: the largest error of its pre-impact states "
             "from the fourth strike on against the plan's (mrad / rad/s), and its mean step "
             "period less the plan's (ms):")
    return [*_section(intro, ("setting", *gaits, "goal met"), impact_rows),
            *_section(after, ("setting", *gaits), strike_rows)]


def goals(r: dict | None, s: dict | None, f: dict | None = None,
          dk: dict | None = None, st: dict | None = None) -> list[str]:
    """The planning-speed goals beside what the scripts measured."""
    rows = []
    if r is not None:
        ours = r["configurations"][r["twinplan_best"]]
        verdict = "met" if r["goal_met"] else "not met"
        if r.get("left_out"):  # the best peer may be among them
            verdict += f" against the peers measured; {' and '.join(r['left_out'])} not measured"
        rows.append(("swing-up: at most 0.33× the best peer configuration",
                     f"{r['ratio_to_best_peer']:.2f}× ({r['twinplan_best']} against "
                     f"{r['peer_best']})", verdict))
        rows.append(("function evaluations at most half of the solve time (swing-up)",
                     f"{ours['eval_share']:.0%} ({r['twinplan_best']})",
                     "met" if ours["eval_share"] <= 0.5 else "not met"))
        quasi = r["configurations"].get("twinplan, IPOPT, compiled, limited-memory Hessian")
        exact = r["configurations"].get("twinplan, IPOPT, compiled")
        if quasi is not None and exact is not None:
            rows.append(("function evaluations at most half of the solve time (swing-up, "
                         "IPOPT's limited-memory Hessian: no Hessian evaluated)",
                         f"{quasi['eval_share']:.0%}, at "
                         f"{quasi['median_solve_s'] / exact['median_solve_s']:.1f}× the exact "
                         f"Hessian's solve time ({quasi['iterations'][-1]} iterations)",
                         ("met, but slower" if quasi["median_solve_s"] > exact["median_solve_s"]
                          else "met") if quasi["eval_share"] <= 0.5 else "not met"))
        build = r["configurations"].get("twinplan, IPOPT, compiled", {}).get("build_s")
        if build is not None:
            rows.append(("a compiled build at most 20 s per NLP (swing-up)", _s(build),
                         "met" if build <= 20 else "not met"))
    if f is not None:  # the build of the step form `auto` picks for each integrator
        from planner.ocp.settings import CALLS_PAY

        builds = {k: v["calls, compiled" if k in CALLS_PAY else "inline, compiled"]["build_s"]
                  for k, v in f["integrators"].items()}
        worst = max(builds, key=builds.get)
        rows.append(("a compiled build at most 20 s per NLP (the swing-up, every integrator, "
                     "the step form `auto` picks)", f"{_s(min(builds.values()))} to "
                     f"{_s(builds[worst])} ({worst})",
                     "met" if builds[worst] <= 20 else "not met"))
    if s is not None:
        shares = [(n, p[k]["eval_share"]) for n, p in s["presets"].items() if p["stagewise"]
                  for k in ("ipopt", "fatrop")]
        if shares:
            worst = max(shares, key=lambda t: t[1])
            rows.append(("function evaluations at most half of the solve time (every "
                         "stage-wise preset, either solver)", f"up to {worst[1]:.0%} ({worst[0]})",
                         "met" if worst[1] <= 0.5 else "not met"))
    if r is None:
        rows.append(("swing-up: at most 0.33× the best peer configuration", "not measured "
                     "(`benchmarks/vs_rockit.py` has no results here)", "–"))
    if dk is not None:
        rows.append(("compass gait: at most 0.25× Drake (the passive gait of Drake's problem; "
                     "every preset, the robust ones against twinplan's own passive solve, in the "
                     "presets table above)",
                     f"{dk['time_ratio_twinplan_to_drake']:.2f}×",
                     "met" if dk["goal_met"] else "not met"))
    else:
        rows.append(("compass gait: at most 0.25× Drake, every periodic preset",
                     "not re-measured with these solvers; the last measurement is on "
                     "[systems/compass_gait.md](systems/compass_gait.md)", "–"))
    if st is not None and st.get("goal_s"):
        rows.append(("the chapter-4 study at N = 200 within 10 minutes on 2 cores",
                     f"{st['wall_s'] / 60:.1f} min ({st['solves']} solves, the builds included)",
                     "met" if st["goal_met"] else "not met"))
    else:
        rows.append(("the chapter-4 study at N = 200 within 10 minutes on 2 cores",
                     "not measured (`benchmarks/study_cart_pendulum.py` has no results here)",
                     "–"))
    return _section("Planning-speed goals beside the measurements above:",
                    ("goal", "measured", "verdict"), rows)


def floors(d: dict) -> list[str]:
    """The levers left to the unmet goals, measured against what they would have to beat."""
    dyn, ip = d["dynamics"], d["ipopt"]
    rows = []
    for what in ("jacobian", "hessian"):
        r = dyn[what]
        for form, label in (("ad", "CasADi's AD through the map (as the NLP has it)"),
                            ("symbolic", "per interval, symbolic, mapped")):
            rows.append((what, label, _s(r[form]["build_s"]),
                         f"{r[form]['source_bytes'] / 1e6:.1f} MB",
                         f"{r[form]['median_eval_ms']:.2f} ms"))
        q = r["symbolic_over_ad"]
        rows.append((what, "symbolic ÷ AD", f"{q['build']:.2f}", "",
                     f"{q['eval']:.2f} (values agree to {r['largest_difference']:.0e})"))
    v = d["versions"]
    intro = (f"The swing-up's dynamics derivatives ({dyn['integrator']}, {dyn['intervals']} "
             f"intervals of {dyn['substeps']} steps) two ways, each generated and compiled as "
             f"the NLP is, from an empty cache (`python benchmarks/derivatives.py --repeats "
             f"{d['repeats']}`; casadi {v['casadi']}, {v['machine']}, {v['cores']} cores); "
             "median evaluation at the guess:")
    h = dyn["hessian"]
    per = dyn["per_interval_instructions"]
    after = (f"Per interval the symbolic Jacobian is {per['jacobian']} instructions and the "
             f"Hessian {per['hessian']}, {per['jacobian'] / dyn['step_instructions']:.0f}× and "
             f"{per['hessian'] / dyn['step_instructions']:.0f}× the step's own "
             f"{dyn['step_instructions']}: the exact derivatives cost what they cost, and "
             f"taking them symbolically saves {1 - h['symbolic_over_ad']['eval']:.0%} of the "
             f"Hessian's evaluation at {h['symbolic_over_ad']['build']:.1f}× its build "
             f"({_s(h['symbolic']['build_s'])} for this one function"
             + (", over the 20 s build goal" if h["symbolic"]["build_s"] > 20 else "")
             + "). The NLP keeps CasADi's AD.")
    runs = [(label, r["iterations"], f"{r['median_solve_s'] * 1e3:.2f} ms",
             f"{r['median_eval_s'] * 1e3:.2f} ms", f"{r['outside_evaluations_s'] * 1e3:.2f} ms")
            for label, r in ip["runs"].items()]
    end = ip["runs"]["to the end"]["outside_evaluations_s"]
    intro2 = (f"IPOPT's own time on the compass gait ({ip['problem']}; Drake's problem of "
              "`benchmarks/compass_gait_vs_drake.py`): stopped after 0 and 1 iterations and "
              "run to the end, the same run, medians:")
    verdict = (f"IPOPT's setup takes {ip['ipopt_setup_s'] * 1e3:.2f} ms, its first iteration "
               f"{ip['ipopt_first_iteration_s'] * 1e3:.2f} ms, each later "
               f"one {ip['ipopt_per_later_iteration_s'] * 1e3:.2f} ms, outside the NLP's "
               f"evaluations. Drake's solve took {ip['drake_median_solve_s'] * 1e3:.1f} ms "
               f"({ip['drake_iterations']} iterations) in the same run, so the goal's budget "
               f"was {ip['budget_s'] * 1e3:.2f} ms; IPOPT's own {end * 1e3:.2f} ms "
               + ("are over it: with IPOPT and MUMPS the goal is out of reach on this problem "
                  "even were the evaluations free." if end > ip["budget_s"] else
                  "are within it."))
    return [*_section(intro, ("derivative", "form", "build", "C source", "evaluation"), rows,
                      after),
            *_section(intro2, ("IPOPT run", "iterations", "solve", "in evaluations",
                               "outside evaluations"), runs, verdict)]


FORM_NAMES = {("shooting", "crba"): "shooting, mass matrix LDLᵀ (before)",
              ("shooting", "aba"): "shooting, articulated-body",
              ("radau", "aba"): "Radau, articulated-body",
              ("radau", "rnea"): "Radau, implicit (RNEA)",
              ("radau", "lifted"): "Radau, lifted Newton–Euler"}


def _scaling_rows(d: dict, joint: str, compiled: bool) -> list[tuple]:
    rows = []
    for (tr, alg), label in FORM_NAMES.items():
        for r in d["runs"]:
            if (r["joint"], r["transcription"], r["algorithm"], r["compiled"]) != \
                    (joint, tr, alg, compiled):
                continue
            if r["status"] == "error":
                rows.append((label, r["n"], "error: " + r["error"], "", "", "", ""))
                continue
            native = "" if not compiled or r["native"] == "native" else "ran interpreted"
            build = (f"{r['transcribe_s']:.1f} + {r['compile_s']:.1f}" if compiled
                     else f"{r['transcribe_s']:.2f}")
            c_mb = f"{r['c_source_mb']:.1f}" if r.get("c_source_mb") else "–"
            rows.append((label, r["n"], f"{r['cpu_per_iteration_s'] * 1e3:.3g}",
                         f"{r['eval_fraction']:.0%}", build, c_mb,
                         f"{r['peak_rss_mb']:.0f}" + (f" ({native})" if native else "")))
    return rows


def scaling(d: dict) -> list[str]:
    """Planning cost against the number of bodies: the chains of ``benchmarks/scaling.py``."""
    v = d["versions"]
    out = ["## Planning cost against the number of bodies", "",
           f"`python benchmarks/scaling.py` (casadi {v['casadi']}, mujoco {v['mujoco']}): "
           "n-link chains, 1 m and 1 kg whatever n, a motor on every degree of freedom, reach a "
           f"bent pose at rest in {d['horizon_s']} s on {d['intervals']} intervals through the "
           f"`--mjcf` path; {d['iterations']} IPOPT iterations from the same guess per "
           "configuration, each in a fresh process with an empty build cache. CPU time per "
           "iteration (a busy machine distorts it least); the share of the wall time in the "
           "NLP's evaluations; the build, symbolic NLP + compilation (s); the generated C; the "
           "process's peak memory." + _scaling_dates(d), ""]
    for joint, title in (("hinge", "Planar chains (hinges)"), ("ball", "3-D chains (ball "
                                                                        "joints)")):
        for compiled in (False, True):
            rows = _scaling_rows(d, joint, compiled)
            if not rows:
                continue
            out += [f"{title}, {'compiled' if compiled else 'interpreted'}:", "",
                    *_table(("form", "n", "ms per iteration", "in evaluations", "build (s)",
                             "C (MB)", "peak MB"), rows), ""]
    exps = exponents(d["runs"])
    if exps:
        out += ["Growth of the CPU time per iteration as n^p, from n = 4 to the largest n at "
                "which the configuration ran as labelled (a compiled NLP over the source limit "
                "runs interpreted and counts as neither):", "",
                *_table(("configuration", "n", "p"), [
                    (k, f"{e['from']}–{e['to']}", f"{e['p']:.2f}")
                    for k, e in sorted(exps.items())]), ""]
    left = sorted({(r["joint"], r["transcription"], r["algorithm"], r["compiled"])
                   for r in d["left_out"]})
    for joint, tr, alg, compiled in left:
        ns = sorted(r["n"] for r in d["left_out"] if (r["joint"], r["transcription"],
                                                      r["algorithm"], r["compiled"]) ==
                    (joint, tr, alg, compiled))
        out += [f"Left out, chosen to keep the run within the hour: {FORM_NAMES[(tr, alg)]}, "
                f"{'compiled' if compiled else 'interpreted'}, at n = "
                f"{', '.join(map(str, ns))} (its interpreted NLP is measured at every n).", ""]
    out += _scaling_verdict(d)
    out += ["Figure: CPU time per iteration, interpreted (solid) and compiled (dashed; a "
            "compiled configuration over the source limit is drawn where it ran interpreted).",
            "", "![time per iteration against links](figures/scaling.png)", ""]
    return out


def _scaling_dates(d: dict) -> str:
    """Which forms were re-measured on their own (``scaling.py --update``), and when."""
    dated, orders = {}, {}
    for r in d["runs"]:
        f = (r["transcription"], r["algorithm"])
        if "measured" in r:
            dated.setdefault(f, set()).add(r["measured"])
        if "ordering" in r:
            orders.setdefault(f, set()).add(r["ordering"])

    def under(f):
        return f" (MUMPS's {', '.join(sorted(orders[f]))} ordering)" if f in orders else ""
    if not dated or len(dated) == len(FORM_NAMES):
        return ""
    return (" Measured in separate runs on the same machine: " + "; ".join(
        f"{FORM_NAMES[f]} on {', '.join(sorted(ds))}{under(f)}" for f, ds in dated.items())
        + "; the other forms in one earlier run.")


def _lifted_verdict(rows: list[dict], top: int) -> list[str]:
    """The lifted recursion against the recursive residual it lifts, at the largest n."""
    def at(alg, n, compiled=False):
        return next((r for r in rows if r["algorithm"] == alg and r["n"] == n
                     and r["compiled"] == compiled and r["transcription"] == "radau"), None)
    rnea, lifted = at("rnea", top), at("lifted", top)
    if rnea is None or lifted is None:
        return []
    sizes = {alg: [(r["n"], r["c_source_mb"]) for r in rows if r["algorithm"] == alg
                   and r["compiled"] and r.get("c_source_mb")] for alg in ("rnea", "lifted")}
    growth = {alg: fit_exponent([{"n": n, "c": c} for n, c in pts], "c", 4, top)
              for alg, pts in sizes.items()}
    line = (f"Lifting the recursion (each link's twist, acceleration and wrench variables) at "
            f"n = {top}, interpreted: {lifted['cpu_per_iteration_s'] * 1e3:.3g} ms per iteration "
            f"against {rnea['cpu_per_iteration_s'] * 1e3:.3g} for the recursive residual, "
            f"{lifted['eval_fraction']:.0%} of it in evaluations against "
            f"{rnea['eval_fraction']:.0%}")
    if all(g is not None for g in growth.values()):
        line += (f"; its generated C grows as n^{growth['lifted']:.2f} (the recursive "
                 f"residual's as n^{growth['rnea']:.2f})")
    ratio = lifted["cpu_per_iteration_s"] / rnea["cpu_per_iteration_s"]
    than = ("more than" if ratio > 1.1 else "less than" if ratio < 0.9 else "about as much as")
    return [line + ". The derivatives shrink to O(n) non-zeros, and the factorizations of the "
            "KKT systems, with about 18 more variables per link and collocation point, cost "
            f"{than} the dense blocks they replace ({ratio:.2f}× the time per iteration)."
            + _per_n(rows, at)]


def _per_n(rows: list[dict], at) -> str:
    ns = sorted({r["n"] for r in rows if r["algorithm"] == "lifted" and not r["compiled"]})
    ratios = {n: at("lifted", n)["cpu_per_iteration_s"] / at("rnea", n)["cpu_per_iteration_s"]
              for n in ns if at("rnea", n) is not None}
    slower = [n for n, x in ratios.items() if x > 1.1]
    if slower and len(slower) == len(ratios):
        verdict = ("`implicit` stays the default, faster at every n measured; `lifted` stays an "
                   "option, its derivatives local to each link, for trees whose dense blocks "
                   "would outgrow the memory.")
    elif slower:
        verdict = ("`implicit` stays the default, faster at the sizes people plan most "
                   f"(n = {', '.join(map(str, slower))}), and `lifted` is offered for larger "
                   "trees.")
    else:
        verdict = "lifted is at least as fast at every n measured."
    return (" Lifted over recursive, interpreted, per n: " + ", ".join(
        f"{x:.2f}× at n = {n}" for n, x in ratios.items()) + "; " + verdict)


def _scaling_verdict(d: dict) -> list[str]:
    """The issue's goals on the planar chains, each against its measurement, and which form
    the measurements favour."""
    ok = [r for r in d["runs"] if r["status"] != "error" and r["joint"] == "hinge"]
    top = max(r["n"] for r in ok)
    compiled_top = [r for r in ok if r["n"] == top and r["compiled"]
                    and r["native"] == "native"]
    interp_top = [r for r in ok if r["n"] == top and not r["compiled"]]
    out = []
    if interp_top:
        best = min(interp_top, key=lambda r: r["cpu_per_iteration_s"])
        old = [r for r in interp_top if r["algorithm"] == "crba"]
        line = (f"At n = {top}, interpreted, the fastest form is "
                f"{FORM_NAMES[(best['transcription'], best['algorithm'])]} at "
                f"{best['cpu_per_iteration_s'] * 1e3:.3g} ms per iteration")
        if old and best["algorithm"] != "crba":
            line += (f", {old[0]['cpu_per_iteration_s'] / best['cpu_per_iteration_s']:.1f}× "
                     "faster than the form the planner used before")
        out += [line + "."]
    exps = {k: e for k, e in exponents(d["runs"]).items()
            if k.startswith("hinge/") and e["to"] == top}
    if exps:
        within = sorted(k for k, e in exps.items() if e["p"] <= 2.0)
        closest = min(exps, key=lambda k: exps[k]["p"])
        out += [f"Time per iteration growing at most as n² from n = 4 to {top} (the goal): "
                + (", ".join(f"{k.split('/', 1)[1]} (p = {exps[k]['p']:.2f})" for k in within)
                   if within else f"no configuration; the closest is "
                   f"{closest.split('/', 1)[1]}, p = {exps[closest]['p']:.2f}") + "."]
    if compiled_top:
        best = min(compiled_top, key=lambda r: r["cpu_per_iteration_s"])
        met = best["cpu_per_iteration_s"] <= 0.1
        out += [f"The {top}-link chain compiled: {best['cpu_per_iteration_s'] * 1e3:.3g} ms per "
                f"iteration at best ({FORM_NAMES[(best['transcription'], best['algorithm'])]}); "
                f"the goal, ≤ 100 ms, is {'met' if met else 'not met'}."]
    else:
        out += [f"The {top}-link chain compiled (goal: ≤ 100 ms per iteration): not met, no "
                "form's generated C is within the source limit at that size, so none compiles."]
    if interp_top:
        shares = ", ".join(f"{FORM_NAMES[(r['transcription'], r['algorithm'])]} "
                           f"{1 - r['eval_fraction']:.0%}" for r in interp_top)
        out += [f"Where the time goes at n = {top}, interpreted: outside the NLP's evaluations "
                f"(IPOPT's own work: its linear algebra and line search) {shares} of each "
                "iteration. Multiple shooting spends its time evaluating the exact Hessian "
                "through the integrator; collocation's KKT systems carry a dense block per "
                "collocation point (the dynamics' dependence on every coordinate), and the IPOPT "
                "log of the 8-link implicit solve shows the Hessian regularised in every "
                "iteration (its lg(rg) column), each regularisation a further factorization."]
    out += _lifted_verdict(ok, top)
    builds = [r for r in ok if r["compiled"] and r["native"] == "native"]
    if builds:
        by_form = {}
        for r in builds:
            by_form.setdefault((r["transcription"], r["algorithm"]), []).append(r)
        lines = []
        for form, rs in by_form.items():
            worst = max(rs, key=lambda r: r["compile_s"])
            largest = max(rs, key=lambda r: r["c_source_mb"] or 0)
            ns = sorted(r["n"] for r in rs)
            lines.append(f"{FORM_NAMES[form]} compiles at n = {', '.join(map(str, ns))}, "
                         f"at most {worst['compile_s']:.0f} s (n = {worst['n']}) and "
                         f"{largest['c_source_mb']:.1f} MB of C (n = {largest['n']})")
        over = sorted({(r["transcription"], r["algorithm"], r["n"]) for r in ok
                       if r["compiled"] and r["native"] != "native"})
        text = "Builds (goal: ≤ 30 s and ≤ 20 MB of C at every n): " + "; ".join(lines) + "."
        if over:
            text += (" Over the 20 MB limit, so run interpreted: " + ", ".join(
                f"{FORM_NAMES[(t, a)]} at n = {n}" for t, a, n in over) + ".")
        out += [text]
    return [p for line in out for p in (line, "")]


def humanoid(d: dict) -> list[str]:
    """MuJoCo's humanoid planned as a user's model, each form against the goal."""
    v = d["versions"]
    rows, met = [], []
    for r in d["runs"]:
        form = FORM_NAMES.get((r["transcription"], r["algorithm"]), r["algorithm"])
        mode = "compiled" if r["compiled"] else "interpreted"
        if r["status"] == "error":
            rows.append((form, mode, "error: " + r["error"], "", "", "", ""))
            continue
        ran = "" if not r["compiled"] or r["native"] == "native" else " (ran interpreted)"
        rows.append((form, mode + ran, r["status"], r["iterations"], f"{r['plan_s']:.1f}",
                     f"{r['cpu_per_iteration_s'] * 1e3:.3g}", f"{r['peak_rss_mb']:.0f}"))
        if (r["status"] == "success" and r["plan_s"] <= d["goal_wall_s"]
                and r["peak_rss_mb"] <= d["goal_peak_mb"]):
            met.append(f"{form}, {mode}")
    goal = ", ".join(d["goal"])
    return _section(
        f"## MuJoCo's humanoid as a user's model\n\n`python benchmarks/humanoid.py "
        f"PATH/{d['model']}` (the file of google-deepmind/mujoco's `model/humanoid/`, unchanged; "
        f"casadi {v['casadi']}, mujoco {v['mujoco']}): a free base and 21 hinges, in free fall, "
        f"reach in {d['horizon_s']:g} s a pose that pins {goal}, on {d['intervals']} intervals; "
        "the whole plan's wall time (NLP built, compiled, solved; IPOPT stopped at "
        f"{d['runs'][0]['time_limit']:g} s of solving) and the process's peak memory:",
        ("form", "NLP", "status", "iterations", "plan (s)", "ms per iteration",
                    "peak MB"), rows,
        f"Goal: the plan in ≤ {d['goal_wall_s']:g} s and ≤ {d['goal_peak_mb'] / 1024:g} GB — "
        + (f"met by {'; '.join(met)}." if met else "met by no configuration."))


def scaling_figure(d: dict, path: Path) -> None:
    """CPU time per iteration against n, log-log, each form interpreted and compiled."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, joint in zip(axes, ("hinge", "ball"), strict=True):
        for color, ((tr, alg), label) in enumerate(FORM_NAMES.items()):
            for compiled, style in ((False, "-o"), (True, "--s")):
                pts = sorted((r["n"], r["cpu_per_iteration_s"]) for r in d["runs"]
                             if (r["joint"], r["transcription"], r["algorithm"], r["compiled"])
                             == (joint, tr, alg, compiled) and r["status"] != "error")
                if pts:
                    n, t = zip(*pts, strict=True)
                    ax.loglog(n, t, style, color=f"C{color}", label=f"{label}, "
                              f"{'compiled' if compiled else 'interpreted'}")
        ns = sorted({r["n"] for r in d["runs"] if r["joint"] == joint})
        ax.set_xticks(ns, [str(n) for n in ns])
        ax.minorticks_off()
        ax.set_title({"hinge": "planar chains", "ball": "3-D chains of ball joints"}[joint])
        ax.set_xlabel("links n")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("CPU time per IPOPT iteration [s]")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def render() -> str:
    lines = ["# Measured figures", "",
             "Generated by `python benchmarks/render.py` from the JSON the benchmark scripts "
             "printed (`benchmarks/results/`); each figure names the command that made it. The "
             "compass gait's figures (against Drake, campaigns, spread) are on its page, "
             "[systems/compass_gait.md](systems/compass_gait.md).", ""]
    lines += dynamics(_load("dynamics_eval"))
    lines += planning(_load("plan_cart_pendulum"))
    lines += matrix(_load("swing_up_matrix"))
    lines += resimulation(_load("resimulate_swing_up"))
    if (RESULTS / "biped_gaits.json").is_file():
        lines += gaits(_load("biped_gaits"), _load("biped_gaits_rk4")
                       if (RESULTS / "biped_gaits_rk4.json").is_file() else None)
    if (RESULTS / "hopper_strategies.json").is_file():
        lines += hopper(_load("hopper_strategies"))
    r = _load("vs_rockit") if (RESULTS / "vs_rockit.json").is_file() else None
    s = _load("solvers") if (RESULTS / "solvers.json").is_file() else None
    if r is not None:
        lines += rockit(r)
    if s is not None:
        lines += solvers(s)
    f = _load("step_form") if (RESULTS / "step_form.json").is_file() else None
    dk = _load("compass_gait_vs_drake") if (RESULTS / "compass_gait_vs_drake.json").is_file() \
        else None
    if f is not None:
        lines += step_form(f)
    if dk is not None:
        lines += drake(dk)
    st = _load("study_cart_pendulum") if (RESULTS / "study_cart_pendulum.json").is_file() \
        else None
    if r is not None or s is not None:
        lines += goals(r, s, f, dk, st)
    if (RESULTS / "derivatives.json").is_file():
        lines += floors(_load("derivatives"))
    if (RESULTS / "scaling.json").is_file():
        lines += scaling(_load("scaling"))
    if (RESULTS / "humanoid.json").is_file():
        lines += humanoid(_load("humanoid"))
    if (RESULTS / "linear_solvers.json").is_file():
        lines += linear_solvers(_load("linear_solvers"))
    return "\n".join(lines).rstrip() + "\n"


def linear_solvers(d: dict) -> list[str]:
    """IPOPT's MUMPS against SPRAL on the same problems, in the same run."""
    def cell(r: dict) -> str:
        if "cpu_per_iteration_s" not in r:
            return f"{r['status']}: {r.get('error', '')}"
        return (f"{r['status']}, {r['iterations']} its, cost {r['cost']:.6g}, "
                f"{_s(r['cpu_per_iteration_s'])} CPU / {_s(r['wall_per_iteration_s'])} wall "
                "per iteration")

    def solve_wall(r: dict) -> float:
        return r["iterations"] * r["wall_per_iteration_s"]

    rows, per_iteration, per_solve = [], [], []
    for c in d["cases"]:
        q = c.get("spral_over_mumps")
        whole = solve_wall(c["spral"]) / solve_wall(c["mumps"]) if q else None
        rows.append((c["case"], cell(c["mumps"]), cell(c["spral"]),
                     f"{q['cpu']:.2f} / {q['wall']:.2f}" if q else "–",
                     f"{whole:.2f}" if q else "–"))
        if q:
            per_iteration.append(q["wall"])
            per_solve.append((c["case"], whole))
    v = d["versions"]
    intro = (f"## IPOPT's linear solver\n\n`python benchmarks/linear_solvers.py` (casadi "
             f"{v.get('casadi', '?')}, {d['cpus']} cores): the same problems factorized by "
             "MUMPS (the planner's ordering for each transcription) and by SPRAL "
             "(`solver.linear_solver = \"spral\"`, its defaults, OpenMP on every core), in "
             "the same run; the chains (`benchmarks/scaling.py`'s, implicit Radau, "
             f"interpreted) for {d['iterations']} iterations from one guess, the other "
             f"cases to convergence, medians of {d['repeats']}; the solve's wall time is its "
             "iterations times its wall time per iteration.")
    faster = [f"{n} ({w:.2f}×)" for n, w in per_solve if w < 1]
    verdict = (f"SPRAL's wall time per iteration is {min(per_iteration):.2f}× to "
               f"{max(per_iteration):.2f}× MUMPS's"
               + (f"; its whole solve is shorter only on {', '.join(faster)}, where it takes "
                  "fewer iterations" if faster else "") +
               ". MUMPS stays the default; `spral` stays an option.") if per_iteration else None
    return _section(intro, ("case", "MUMPS", "SPRAL", "SPRAL ÷ MUMPS per iteration, CPU / wall",
                            "SPRAL ÷ MUMPS, the solve's wall time"), rows, verdict)


def campaign(d: dict) -> list[str]:
    """The noise campaign's throughput against ``mujoco.rollout`` of the same draws."""
    intro = (f"Campaign throughput, `python benchmarks/campaign.py` ({d['draws']} draws of the "
             f"passive gait under the same noise, {d['steps_per_draw']} steps per draw, "
             "measured and judged, not recorded, against `mujoco.rollout` of the same draws as "
             f"fixed input sequences, timed in turn {d['repeats']} times; the ratio is the "
             "median of the paired ratios; both end in the same final state within "
             f"{d['final_states_max_difference']:.1g}):")
    rows = [(k, f"{d['twinplan_draws_per_s'][k]:.1f}", f"{d['rollout_draws_per_s'][k]:.1f}",
             f"{d['ratio_per_worker'][k]:.2f}") for k in d["twinplan_draws_per_s"]]
    sc = d["scaling_1_to_2_workers"]
    after = (f"Two workers give {sc['twinplan']:.2f}× one (rollout's own threads "
             f"{sc['rollout']:.2f}×).")
    return _section(intro, ("workers", "twinplan draws/s", "`mujoco.rollout` draws/s", "ratio"),
                    rows, after)


def spread_vs_noise(d: dict) -> list[str]:
    """The heel-strike spread against the linear prediction as the noise grows."""
    def cell(ratio, fell=0):
        if not ratio:
            return "–"
        lo, hi = min(ratio), max(ratio)
        text = f"{lo:.2f}–{hi:.2f}" if hi < 3 else f"{lo:.2g}–{hi:.2g}"
        return text + (f", {fell} of {d['draws']} fell" if fell else "")

    gaits = d["gaits"]
    rows = []
    for i, row in enumerate(gaits["nominal"]):
        cells = []
        for g in ("nominal", "robust"):
            r = gaits[g][i]
            cells += [cell(r["model_std_ratio"]), cell(r["twin_std_ratio"], r["fell"])]
        rows.append((f"{row['factor']:g}", *cells))
    intro = ("Where the linear prediction breaks down, `python benchmarks/spread_vs_noise.py "
             f"--draws {d['draws']}` (noise f·W on a fixed plan, W = {d['intensity']:g} (N m)² s, "
             f"the prediction scaled by f; {d['draws']} draws of 10 steps per level): std of the "
             "measured spread over the predicted one (range over the four states) and falls in "
             "the twin:")
    return _section(intro, ("f", "nominal: analytic model", "nominal: twin",
                            "robust: analytic model", "robust: twin"), rows)


def study(d: dict) -> list[str]:
    """The chapter-4 study's table and its running time."""
    def f(v, fmt):
        return "–" if v is None else format(v, fmt)

    rows = [(t["column"], f"{t['success_rate']:.1%}", f(t["median_iterations"], ".0f"),
             f(t["mean_iterations"], ".1f"), f(t["mean_cpu_s"], ".2f"),
             f(t["mean_relative_objective"], "+.2%"), f(t["max_invariant_drift"], ".1e"))
            for t in d["table"]]
    intro = (f"`{d['command']}` (timed by `python benchmarks/study_cart_pendulum.py`; casadi "
             f"{d['versions']['casadi']}, {d['versions']['machine']}): {d['solves']} solves in "
             f"{d['wall_s'] / 60:.1f} min on {d['jobs']} processes (each with its share of the "
             "cores for MUMPS's BLAS threads, `planner/pool.py`), from an empty cache of "
             "compiled code (one build per column, shared by all its tasks; `mean CPU s` "
             "excludes it).")
    after = None
    if "statuses" in d:
        counts = ", ".join(f"{n} {k}" for k, n in sorted(d["statuses"].items(),
                                                         key=lambda kv: -kv[1]))
        share = {k: v / d["solver_wall_s"] for k, v in d["solver_wall_s_by_status"].items()}
        after = (f"Solves by status: {counts}; {d['tasks_solved_by_no_column']} of the "
                 f"{d['tasks']} tasks were solved by no column. Of the solvers' "
                 f"{d['solver_wall_s'] / 60:.0f} min, "
                 + ", ".join(f"{v:.0%} went to {k} solves" for k, v in
                             sorted(share.items(), key=lambda kv: -kv[1])) + ".")
        if "solver_eval_wall_s" in d:  # the floor: IPOPT's own time, evaluations aside
            own = (d["solver_wall_s"] - d["solver_eval_wall_s"]) / d["jobs"]
            after += (f" The NLP's evaluations took "
                      f"{d['solver_eval_wall_s'] / d['solver_wall_s']:.0%} of it; IPOPT's own "
                      f"time, the rest, comes to {own / 60:.1f} min on each of the "
                      f"{d['jobs']} processes"
                      + (", over the 10-minute goal even were every evaluation free."
                         if d.get("goal_s") and own > d["goal_s"] else "."))
    return _section(intro, ("column", "success", "median its", "mean its", "mean CPU s",
                            "objective vs best", "max drift"), rows, after)


def _stances(runs) -> str:
    return ", ".join(f"{a:.3f}–{b:.3f}" for a, b in runs) or "–"


def legged_plans(d: dict) -> list[str]:
    """Legged models planned through their own contacts, beside the built-in hopper."""
    rows = []
    for c in d["cases"]:
        what = (f"`twinplan run {c['case']} --task {c['task']}`" if not c["model"] else
                f"`{Path(c['model']).name}` with `{Path(c['task']).name}`")
        what += "".join(f", `--set {s}`" for s in c.get("settings", []))
        if "status" not in c:
            rows.append((c["case"], what, f"exit {c['exit_code']}", *["–"] * 8))
            continue
        feet = {g: s for g, s in (c.get("schedule") or {}).items() if s["planned"] or s["twin"]}
        rises = c.get("clearance_m") or {}
        schedule = "; ".join(
            f"{g}{f' (rises {rises[g] * 1e3:.1f} mm)' if s['planned'] and g in rises else ''}: "
            f"{_stances(s['planned'])} (twin {_stances(s['twin'])})"
            for g, s in feet.items()) or "–"
        err = [c.get("max_touchdown_time_error_s"), c.get("max_lift_off_time_error_s")]
        rows.append((
            c["case"], what, c["status"], f"{c['cost']:.5g}" if "cost" in c else "–",
            str(c["iterations"]), _s(c["cpu_s"]),
            f"{c['moved_m']:.2f} m in {c['horizon_s']:g} s",
            "exact (schedule)" if (c.get("stages") or [{}])[-1].get("stage") == "scheduled"
            else f"{c['residual']:.1e}" if c.get("residual") is not None else "exact (hybrid)",
            schedule, " / ".join("–" if e is None else f"{e * 1e3:.0f} ms" for e in err),
            f"exit {c['exit_code']}"))
    intro = (f"`python benchmarks/legged_plans.py` (casadi {d['casadi']}, mujoco "
             f"{d['mujoco']}, {d['cpus']} cores): each case is `twinplan run` as a user runs "
             "it, in its own process from an empty build cache; iterations and CPU are "
             "IPOPT's, summed over the stages (a contact-implicit plan's σ homotopy; the "
             "built-in hopper's two-stage strategy ends in an exact hybrid plan, a model "
             "file's in an exact plan on the contact schedule it found). The stances "
             "are the plan's per contact geom (s), the twin's in brackets, with how high the "
             "geom's lowest point rises over the plan; the errors are the "
             "largest touchdown and lift-off time errors of the twin; the exit code is the "
             "verdict's (8: a criterion not met).")
    return _section(intro, ("case", "model and task", "plan", "cost", "iterations", "CPU",
                            "moved",
                            "residual", "stances, plan (twin)", "touchdown / lift-off error",
                            "verdict"), rows)


def public_models_gymnasium(d: dict) -> list[str]:
    """Each of Gymnasium's MuJoCo assets: does it load, and can it be planned through its
    contacts with the ground."""
    rows = []
    for r in d["models"]:
        name = f"`{Path(r['file']).name}`"
        if r["outcome"] != "loaded":
            rows.append((name, f"{r['outcome']}: {r['reason']}", "–"))
            continue
        c = r["contact_implicit"]
        contacts = (f"refused: {c['refused']}" if "refused" in c else
                    f"{c['points']} points on {len(c['geoms'])} geoms "
                    f"({', '.join(c['geoms'])})")
        rows.append((name, f"loads, {r['nv']} dofs, accelerations within "
                     f"{r['relative_error']:.0e} of MuJoCo's", contacts))
    intro = (f"`python benchmarks/public_models.py DIR` on `gymnasium/envs/mujoco/assets` "
             f"(mujoco {d['mujoco']}): {d['loaded']} of {d['files']} files load; for each, "
             "what `contacts = \"implicit\"` would plan, or why it is refused.")
    return _section(intro, ("file", "the model", "planned through its contacts"), rows)


COMPASS = PAGE.parent / "systems" / "compass_gait.md"
CART_PENDULUM = PAGE.parent / "systems" / "cart_pendulum.md"
# per page, the blocks it may mark for generation
PAGE_BLOCKS = {COMPASS: {"impact": impact, "spread_vs_noise": spread_vs_noise,
                         "campaign": campaign},
               CART_PENDULUM: {"study_cart_pendulum": study},
               PAGE.parent / "your_own_model.md": {
                   "legged_plans": legged_plans,
                   "public_models_gymnasium": public_models_gymnasium}}


def _block(name: str) -> tuple[str, str]:
    source = f"benchmarks/results/{name}.json"
    return (f"<!-- generated by python benchmarks/render.py from {source} -->",
            f"<!-- end of the generated {name} table -->")


def system_page(text: str, blocks: dict) -> str:
    """A system's page with each generated block it marks rendered from the stored
    results."""
    for name, render_block in blocks.items():
        begin, end = _block(name)
        if begin not in text:  # the page quotes these results nowhere
            continue
        a, b = text.index(begin), text.index(end)
        lines = render_block(_load(name))
        text = text[:a] + begin + "\n\n" + "\n".join(lines).rstrip() + "\n\n" + text[b:]
    return text


def main() -> None:
    PAGE.write_text(render())
    for page, blocks in PAGE_BLOCKS.items():
        page.write_text(system_page(page.read_text(), blocks))
    if (RESULTS / "study_cart_pendulum.json").is_file():  # the study's figure, from its table
        sys.path.insert(0, str(ROOT))
        from planner.study import figure

        figure(_load("study_cart_pendulum")["table"],
               PAGE.parent / "figures" / "study_cart_pendulum_n200.png")
    if (RESULTS / "scaling.json").is_file():
        scaling_figure(_load("scaling"), PAGE.parent / "figures" / "scaling.png")
    print(f"{PAGE}: written from {len(list(RESULTS.glob('*.json')))} results", file=sys.stderr)


if __name__ == "__main__":
    main()
