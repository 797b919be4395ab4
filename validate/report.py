"""``report.json`` (the verdict users' CI reads; schema 1, docs/validation.md), ``report.md``
and the PNG of the key plan-vs-sim curves."""

from __future__ import annotations

import json

import numpy as np

SCHEMA = 1


def plan_section(plan) -> dict:
    """The plan's part of the report: the solver's outcome and the plan's shape."""
    return {"status": plan.solver.get("status"), "iterations": plan.solver.get("iterations"),
            "cost": plan.solver.get("cost"), "wall_s": plan.solver.get("wall_s"),
            "return_status": plan.solver.get("return_status"),
            "solver": plan.solver.get("solver", "ipopt"),
            "worst_constraint": plan.solver.get("worst_constraint"),
            "state_names": list(plan.state_names), "control_names": list(plan.control_names),
            "horizon_s": plan.horizon, "hash": plan.hash}


def _head(system: str, plan, exit_code: int) -> dict:
    head = {"schema": SCHEMA, "system": system, "task": plan.task, "exit_code": exit_code,
            "plan": plan_section(plan)}
    if "periodic" in plan.extra:
        head["periodic"] = plan.extra["periodic"]
    if "energy_ledger" in plan.extra:
        head["energy_ledger"] = plan.extra["energy_ledger"]
    if "contact_free" in plan.extra:  # an MJCF model planned without the contacts it can make
        head["contact_free"] = plan.extra["contact_free"]
    if "frictionloss_ignored" in plan.extra:  # and without its dry friction
        head["frictionloss_ignored"] = plan.extra["frictionloss_ignored"]
    for key in ("stages", "derived_from"):
        if key in plan.extra:
            head[key] = plan.extra[key]
    if "complementarity" in plan.extra:
        c = plan.extra["complementarity"]
        head["complementarity"] = {"residual": c["residual"], "products": c["products"],
                                   "stances": {n: v["stances"] for n, v in
                                               c["contacts"].items()}}
    if "robust" in plan.extra:  # the robust gait beside its nominal optimum
        rob = plan.extra["robust"]
        head["robust"] = {k: rob[k] for k in ROBUST_KEYS if k in rob}
        for k in ("nominal", "robust"):
            if k in head["robust"]:
                head["robust"][k] = {a: b for a, b in rob[k].items() if a != "cholesky"}
    return head


ROBUST_KEYS = ("noise_intensity", "confidence", "gamma", "continued_from", "nominal", "robust")


def failed_plan_json(system: str, plan, exit_code: int, files: list) -> dict:
    """The report of a plan that failed: the solver's status, nothing validated."""
    return {**_head(system, plan, exit_code), "validation": None, "files": files}


def report_json(system: str, plan, exit_code: int, scenario, first, draws: int,
                root_seed: int, seeds: list, summary: dict, files: list) -> dict:
    """``first``: the result of draw 0 (a single draw's criteria and metrics are reported in
    full); ``seeds``: those of the first draws (draw i's seed is
    ``SeedSequence(root_seed).spawn(draws)[i].generate_state(1)[0]``)."""
    return {
        **_head(system, plan, exit_code),
        "validation": {
            "scenario": scenario.name, "draws": draws, "root_seed": root_seed,
            "seeds": seeds,
            "criteria": first.criteria if draws == 1 else {
                name: {"limit": first.criteria[name]["limit"],
                       "value": summary["criteria"][name]["pass_rate_ci95"],
                       "passed": summary["criteria"][name]["passed"] == draws}
                for name in first.criteria},
            "passed": summary["campaign_passed"],
            **({"claims": summary["claims"]} if "claims" in summary else {}),
            **({"required_pass_rate": summary["required_pass_rate"]} if draws > 1 else {}),
            "metrics": first.metrics if draws == 1 else summary,
        },
        "files": files,
    }


def _fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def failed_plan_md(report: dict) -> str:
    p = report["plan"]
    return "\n".join([
        f"# Plan of {report['system']} / {report['task']}: failed", "",
        f"{p.get('solver', 'ipopt').upper()} ended with {p['return_status']} "
        f"({p['status']}, exit {report['exit_code']}) "
        f"after {p['iterations']} iterations, cost {_fmt(p['cost'])}; worst constraint "
        f"{p['worst_constraint'] or '–'}. Nothing was validated; the last iterate is "
        "`plan.failed.json`.", "",
        "Files: " + ", ".join(f"`{f}`" for f in report["files"]), ""])


def integrator_warning(b: dict | None) -> str | None:
    """A warning where the transcription's integrator supplied more than 1% of a plan's
    positive motor work (``planner.sweep_report.DISCRETISATION_LIMIT``)."""
    from planner.sweep_report import DISCRETISATION_LIMIT

    if not b or abs(b["discretisation"]) <= DISCRETISATION_LIMIT * b["positive_work"]:
        return None
    return (f"the transcription's integrator supplied {b['discretisation']:.4g} J against "
            f"{b['positive_work']:.4g} J of positive motor work: a gait of the discretised "
            "model, not of the robot (raise transcription.substeps)")


def ledger_md(b: dict) -> list[str]:
    """The plan's energy ledger over its period (``planner.ocp.ledger``)."""
    rows = [("positive motor work", b["positive_work"]), ("negative motor work",
                                                          b["negative_work"]),
            ("positive electrical work", b["electrical_work"]),
            ("of which copper losses", b["electrical_losses"]),
            ("damping losses", b["damping_losses"]), ("impact losses", b["impact_losses"]),
            ("work of held contacts (integrator drift)", b["contact_work"]),
            ("discretisation (the transcription's integrator)", b["discretisation"]),
            ("stored energy, end − start", b["stored_change"]),
            ("taken in by the springs", b["springs_intake"]), ("residual", b["residual"])]
    return [f"Energy ledger of the planned period ({b['period']:.4g} s, {b['distance']:.4g} m): "
            f"cost of transport {b['cot_positive_work']:.4g} by positive motor work, "
            f"{b['cot_electrical']:.4g} by positive electrical work; peak motor power "
            f"{b['peak_power']:.4g} W.", "", "| term | J |", "|---|---|",
            *[f"| {name} | {value:.6g} |" for name, value in rows], ""] + \
        ([f"**Warning**: {integrator_warning(b)}.", ""] if integrator_warning(b) else [])


def report_md(report: dict, first, summary: dict, figure: str | None) -> str:
    v = report["validation"]
    lines = [f"# Validation of {report['system']} / {report['task']}", "",
             f"Scenario `{v['scenario']}`, {v['draws']} draw(s), seeds {v['seeds'][:5]}"
             f"{' …' if len(v['seeds']) > 5 else ''}. Verdict: "
             f"**{'passed' if v['passed'] else 'failed'}** (exit {report['exit_code']}).", ""]
    p = report["plan"]
    lines += [f"Plan: {p['status']} after {p['iterations']} iterations, cost {_fmt(p['cost'])}, "
              f"horizon {p['horizon_s']} s, hash `{p['hash'][:12]}`.", ""]
    if "contact_free" in report:
        c = report["contact_free"]
        a, b = c["example"]
        what = "Contacts not planned" if "complementarity" in report else "Planned contact-free"
        lines += [f"**{what}**: the twin can make contacts the plan does not know "
                  f"about ({c['pairs']} geom pair(s), e.g. `{a}` and `{b}`).", ""]
    if "frictionloss_ignored" in report:
        f = report["frictionloss_ignored"]
        lines += [f"**Planned without dry friction**: the twin applies the frictionloss of "
                  f"{len(f)} element(s) the plan left out (e.g. {f[0]['element']}, "
                  f"{f[0]['frictionloss']:g}).", ""]
    if "periodic" in report:
        o = report["periodic"]
        mults = ", ".join(f"{complex(*f['value']):.4g}" + (" (trivial)" if f["trivial"] else "")
                          for f in o["floquet_multipliers"])
        lines += [f"Periodic orbit: period {o['period_s']:.6g} s, fixed point "
                  f"{[round(x, 5) for x in o['fixed_point']]} ({o['convention']}); Floquet "
                  f"multipliers {mults}; spectral radius {o['spectral_radius']:.4g} "
                  f"({'stable' if o['spectral_radius'] < 1 else 'unstable'} open loop).", ""]
    if "energy_ledger" in report:
        lines += ledger_md(report["energy_ledger"])
    if "robust" in report:
        lines += robust_md(report["robust"])
    single = report["validation"]["draws"] == 1
    if single and "steps_walked" in first.metrics:
        g = first.metrics
        fell = "did not fall" if g["fell_at_s"] is None else f"fell at {g['fell_at_s']:.3f} s"
        lines += [f"Gait: {g['steps_walked']} heel strikes for {g['steps_planned']} planned "
                  f"steps, {fell}; heel strikes within {_fmt(g['max_heel_strike_angle_error'])} "
                  f"rad and {_fmt(g['max_heel_strike_rate_error'])} rad/s of the plan's "
                  f"pre-impact state; step period {_fmt(g['step_period_error'])} s off.", ""]
        if g.get("heel_strike_error_growth") is not None:
            pred = g.get("floquet_steps_for_growth")
            lines += [f"Open loop the heel-strike error grew ×{g['heel_strike_error_growth']:.3g} "
                      f"per step over {g['steps_walked']} strikes"
                      + (f" (the Floquet spectral radius predicts ×{g['spectral_radius']:.3g} "
                         f"per step: that growth in {pred:.1f} steps)" if pred is not None
                         else "") + ".", ""]
        if g.get("phase_schedule"):
            lines += ["| phase | planned start after the strike [s] | in the twin (median) [s] "
                      "| cycles where its contacts occur |", "|---|---|---|---|"]
            for name, ph in g["phase_schedule"].items():
                lines.append(f"| {name} | {ph['planned_start_s']:.4f} | "
                             f"{_fmt(ph['median_start_s'])} | {ph['cycles_seen']} of "
                             f"{ph['cycles']} |")
            lines.append("")
        if g.get("twin_cot") is not None:
            planned = g.get("planned_cot")
            lines += [f"Cost of transport (positive actuator work) in the twin over the steps "
                      f"walked: {g['twin_cot']:.4g}"
                      + (f", planned {planned:.4g}" if planned is not None else "") + ".", ""]
    if single and first.metrics.get("contact_schedule"):
        lines += _schedule_md(first.metrics["contact_schedule"], report)
    if single:
        r = first
        lines += ["| criterion | value | limit | passed |", "|---|---|---|---|"]
        for name, c in r.criteria.items():
            lines.append(f"| {name} | {_fmt(c['value'])} {c['unit']} | {_fmt(c['limit'])} | "
                         f"{'yes' if c['passed'] else 'NO'} |")
        early = r.metrics.get("nodes_after_twin_strike", 0)
        phase = (f"; each node against the twin's state in the node's phase: the twin struck "
                 f"before the plan's last {early} node(s), compared with its state at its "
                 f"strike, just before the impact" if early else "")
        lines += ["", "Error signals on the plan grid (time to divergence: first node where the "
                  f"error exceeds its tolerance{phase}):", "",
                  "| signal | max | RMS | final | tolerance | divergence at |",
                  "|---|---|---|---|---|---|"]
        for name, e in r.metrics["errors"].items():
            lines.append(f"| {name} [{e['unit']}] | {_fmt(e['max'])} | {_fmt(e['rms'])} | "
                         f"{_fmt(e['final'])} | {_fmt(e['tolerance'])} | "
                         f"{_fmt(e['divergence_time_s'])}"
                         f"{'' if e['divergence_time_s'] is None else ' s'} |")
        lines += ["", "Per coordinate (simulated − planned, on the plan grid):", "",
                  "| coordinate | RMS | max | final |", "|---|---|---|---|"]
        for name, s in r.metrics["per_state"].items():
            lines.append(f"| {name} | {_fmt(s['rms'])} | {_fmt(s['max'])} | "
                         f"{_fmt(s['final'])} |")
        if r.metrics.get("divergence"):
            dv = r.metrics["divergence"]
            lines += ["", f"**Diverged** at step {dv['step']} (t = {dv['time_s']:.4f} s): "
                      f"{dv['cause']}."]
    else:
        lo, hi = summary["pass_rate_ci95"]
        lines += [f"Passed {summary['passed']}/{summary['draws']} draws "
                  f"({summary['pass_rate']:.1%}, 95% CI [{lo:.1%}, {hi:.1%}]); diverged "
                  f"{summary['diverged']}.", "",
                  "| criterion | draws passed | 95% CI | median | p95 | max |",
                  "|---|---|---|---|---|---|"]
        for name, c in summary["criteria"].items():
            a, b = c["pass_rate_ci95"]
            lines.append(f"| {name} | {c['passed']} | [{a:.1%}, {b:.1%}] | {_fmt(c['median'])} "
                         f"| {_fmt(c['p95'])} | {_fmt(c['max'])} |")
    if summary.get("claims") is not None:
        judged = summary.get("required_pass_rate", 1.0) > 0
        lines += ["", "The plan's claims under its noise (the campaign's verdict"
                  + (", with the draws' pass rate" if judged else "; the per-draw criteria "
                     "above are reported, not judged") + "):", "",
                  "| claim | measured | 95% CI | limit | held |", "|---|---|---|---|---|"]
        for c in summary["claims"]:
            ci = "–" if c["ci95"] is None else f"[{c['ci95'][0]:.2%}, {c['ci95'][1]:.2%}]"
            rate = c["claim"] != "spread" and c["measured"] is not None
            fmt = (lambda v: f"{v:.2%}") if rate else _fmt
            name = c["claim"] + (f" (worst node {c['node']})" if "node" in c else "")
            lines.append(f"| {name} | {fmt(c['measured'])} | {ci} | "
                         f"{'–' if c['limit'] is None else fmt(c['limit'])} | "
                         f"{'yes' if c['passed'] else '**no**'} |")
    if "spread" in report:
        sp = report["spread"]
        lo, hi = sp["fall_rate_ci95"]
        mean, a, b = sp["steps_walked_ci95"]
        lines += ["", f"Fell {sp['fell']}/{sp['draws']} (95% CI [{lo:.1%}, {hi:.1%}]); steps "
                  f"walked {mean:.2f} per draw (95% CI [{a:.2f}, {b:.2f}]). Spread at heel "
                  f"strike: {sp['samples']} strikes after the first {sp['skip_steps']} steps "
                  "of each draw."]
        if sp["P_plan"] is None:
            lines.append("The plan predicts no spread: its orbit is unstable open loop.")
        if "std_ratio" in sp:
            lines.append("Standard deviation, twin / predicted: " + ", ".join(
                f"{n} {q:.3f}" for n, q in zip(sp["state_names"], sp["std_ratio"], strict=True))
                + f"; ‖P_twin − P‖/‖P‖ = {sp['relative_error']:.3f}.")
        if "model" in sp:
            mo = sp["model"]
            a, b = mo["fall_rate_ci95"]
            lines.append(f"Analytic model's Monte Carlo: {mo['fell']}/{mo['draws']} draws "
                         f"short of every step (95% CI [{a:.1%}, {b:.1%}])" + (
                             "; std / predicted: " + ", ".join(f"{q:.3f}" for q in
                                                              mo["std_ratio"])
                             + f"; ‖P_model − P‖/‖P‖ = {mo['relative_error']:.3f}."
                             if "std_ratio" in mo else "."))
        in_model = sp.get("model", {}).get("chance", {})
        lines += ["", "| chance constraint | worst node | violated there | 95% CI | overall | "
                  "analytic model: worst node, rate |", "|---|---|---|---|---|---|"]
        for name, c in sp["chance"].items():
            a, b = c["worst_node_rate_ci95"]
            mc = in_model.get(name)
            lines.append(f"| {name} | {c['worst_node']} | {c['worst_node_rate']:.2%} | "
                         f"[{a:.1%}, {b:.1%}] | {c['overall_rate']:.2%} | " + (
                             "–" if mc is None else
                             f"{mc['worst_node']}, {mc['worst_node_rate']:.2%}") + " |")
        if sp.get("design_violation_rate") is not None:
            lines.append(f"\nDesigned for at most {sp['design_violation_rate']:.2%} per node.")
        lines += ["", "![heel-strike spread](spread.png)"]
    if figure:
        lines += ["", f"![plan vs sim]({figure})"]
    lines += ["", "Files: " + ", ".join(f"`{f}`" for f in report["files"]), ""]
    return "\n".join(lines)


def robust_md(rob: dict) -> list[str]:
    """The robust gait beside its nominal optimum: cost, spectral radius, step time, each
    chance constraint's smallest value against its largest back-off γσ, and the post-impact
    standard deviations (the step-to-step covariance)."""
    w = rob.get("noise_intensity")
    lines = [f"Robust gait under white-noise torques W = {w} (N m)² s, each chance constraint "
             f"with p = {rob['confidence']:.4g} (γ = {rob['gamma']:.3g}):", ""]
    names = sorted({n for k in ("nominal", "robust") for n in (rob.get(k) or {}).get("chance",
                                                                                     {})})
    lines += ["| gait | cost | spectral radius | step time | " + " | ".join(
        f"{n}: min / back-off" for n in names) + " | post-impact std |",
        "|---|---|---|---|" + "---|" * len(names) + "---|"]
    for k in ("nominal", "robust"):
        g = rob.get(k)
        if not g:
            continue
        cells = []
        for n in names:
            c = g["chance"].get(n)
            cells.append("–" if c is None else f"{_fmt(c['min_value'])} / "
                         f"{_fmt(c['max_margin'])}" + (" (violated)" if c["min_slack"] < -1e-6
                                                       else ""))
        P = g.get("P_post_impact")
        std = "none: unstable open loop" if P is None else ", ".join(
            f"{v:.3g}" for v in np.sqrt(np.clip(np.diag(np.asarray(P)), 0, None)))
        lines.append(f"| {k} | {_fmt(g['cost'])} | {_fmt(g['spectral_radius'])} "
                     f"({'stable' if g['spectral_radius'] < 1 else 'unstable'}) | "
                     f"{_fmt(g['period_s'])} s | " + " | ".join(cells) + f" | {std} |")
    c = rob.get("continued_from")
    if c:
        lines += ["", f"Started from the plan of the `{c['task']}` task (cost {_fmt(c['cost'])}, "
                  f"spectral radius {_fmt(c['spectral_radius'])})."]
    return [*lines, ""]


def figure(path, plan, trace_t, X_sim, twin, metrics: dict | None = None, cycles: int = 1,
           max_panels: int = 6, cycles_shown: int = 3) -> None:
    """The plan's states (dots at the nodes) against the twin's (lines), and the error signals.
    A repeated (periodic) plan is drawn over its first ``cycles_shown`` cycles, and a gait's
    heel-strike errors step by step over the whole replay."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(plan.state_names)
    period = plan.horizon
    shown_cycles = min(cycles, cycles_shown)
    t_plan = np.concatenate([plan.t + c * period for c in range(shown_cycles)])
    X_plan = np.tile(plan.states, (shown_cycles, 1))
    in_view = trace_t <= shown_cycles * period + 1e-9
    strikes = np.asarray((metrics or {}).get("heel_strike_errors", []), dtype=float)
    shown = [i for i in range(len(names)) if np.ptp(plan.states[:, i]) > 1e-6][:max_panels]
    n_extra = 2 if len(strikes) else 1
    fig, axes = plt.subplots(2, (len(shown) + n_extra + 1) // 2, figsize=(14, 5.5),
                             squeeze=False)
    flat = axes.ravel()
    for ax, i in zip(flat, shown, strict=False):
        ax.plot(trace_t[in_view], X_sim[in_view, i], color="#e07828", lw=1.2, label="twin")
        ax.plot(t_plan, X_plan[:, i], "o", ms=2.5, color="#3c78d8", label="plan")
        ax.set_title(names[i] + (f" (first {shown_cycles} of {cycles} cycles)"
                                 if cycles > 1 else ""), fontsize=9)
        ax.tick_params(labelsize=7)
    ax = flat[len(shown)]
    idx = np.round((plan.t - plan.t[0]) / (trace_t[1] - trace_t[0])).astype(np.int64)
    idx = idx[idx < len(X_sim)]
    for name, (fn, _, unit) in twin.errors.items():
        ax.semilogy(plan.t[:len(idx)], np.maximum(fn(plan.states[:len(idx)], X_sim[idx]), 1e-9),
                    label=f"{name} [{unit}]")
    ax.set_title("error signals" + (", first cycle" if cycles > 1 else ""), fontsize=9)
    ax.legend(fontsize=7)
    ax.tick_params(labelsize=7)
    if len(strikes):
        ax = flat[len(shown) + 1]
        for j, name in enumerate(names):
            ax.semilogy(np.arange(1, len(strikes) + 1), np.maximum(strikes[:, j], 1e-9), ".-",
                        ms=3, lw=0.8, label=name)
        ax.set_title("heel-strike error per step (|twin − plan|)", fontsize=9)
        ax.set_xlabel("step", fontsize=8)
        ax.legend(fontsize=7)
        ax.tick_params(labelsize=7)
    for extra in flat[len(shown) + n_extra:]:
        extra.axis("off")
    flat[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)


def dumps(report: dict) -> str:
    return json.dumps(report, indent=2, default=_default) + "\n"


def _default(o):
    if isinstance(o, np.floating | np.integer):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


def _schedule_md(schedule: dict, report: dict) -> list[str]:
    """The twin's stances beside the plan's, per contact (and the stances of the
    contact-implicit solve a hybrid plan was derived from)."""
    comp = report.get("complementarity")
    derived = (report.get("derived_from") or {}).get("stances", {})
    lines = ["Contact schedule (stances: touchdown → lift-off, s)"
             + (f"; the plan's complementarity residual {comp['residual']:.2g}" if comp
                else "; the plan's contacts exact (a hybrid plan)") + ":", "",
             "| contact | stance | planned | in the twin |"
             + (" found by the contact-implicit stage |" if derived else ""),
             "|---|---|---|---|" + ("---|" if derived else "")]

    def span(v):
        return "–" if v is None else f"{v[0]:.4f} → {v[1]:.4f}"

    for name, c in schedule.items():
        found = derived.get(name, [])
        for i in range(max(len(c["planned"]), len(c["twin"]))):
            cells = [c["planned"][i] if i < len(c["planned"]) else None,
                     c["twin"][i] if i < len(c["twin"]) else None]
            if derived:
                cells.append(found[i] if i < len(found) else None)
            lines.append(f"| {name} | {i + 1} | " + " | ".join(span(v) for v in cells) + " |")
    return [*lines, ""]
