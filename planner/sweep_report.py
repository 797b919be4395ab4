"""What a gait sweep (``planner.sweep``) found: its table, its findings and its figure.

Findings, from the rows alone (the physical ones, ``physical``: converged, fed by the robot and
not its integrator, and passing the validity check between nodes, ``planner.ocp.validity``;
a point not checked is no finding): for each actuation, the speed
where walking and running cost the same (the cost-of-transport curves crossing between two
grid points where both gaits exist, interpolated linearly); for each gait, the speeds where
series-elastic actuation spends less than rigid and where it spends more.
"""

from __future__ import annotations

import itertools

import numpy as np

MEASURE = "cot_positive_work"
# chosen: a plan whose transcription's integrator supplies more than 1% of its positive motor
# work (``discretisation`` in its ledger) is a gait of the discretised model, not of the robot;
# it is shown, marked, and left out of the findings
DISCRETISATION_LIMIT = 0.01


def fed(r: dict) -> bool:
    """A converged point whose energy the robot, not its integrator, supplies."""
    return bool(r["converged"]) and abs(r["discretisation"]) <= \
        DISCRETISATION_LIMIT * r["positive_work"]


def valid(r: dict) -> bool:
    """A converged point whose plan passed the validity check (None: not checked)."""
    return bool((r.get("validity") or {}).get("passed"))


def physical(r: dict) -> bool:
    """A point that can be a finding: fed by the robot and valid between its nodes."""
    return fed(r) and valid(r)


def mark(r: dict) -> str:
    """† fed by its integrator, ‡ failed (or had no) validity check."""
    return ("" if fed(r) else " †") + ("" if valid(r) else " ‡")


def flaws(r: dict) -> str:
    """What a converged point's validity check found, shortest first: "–" if nothing."""
    v = r.get("validity")
    if v is None:
        return "not checked"
    return "; ".join(sorted(v["failed"], key=len)) or "–"


def _fmt(v, fmt: str) -> str:
    return "–" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, fmt)


def table(rows: list[dict], key: str, unit: str) -> str:
    head = (f"| curve | {key} [{unit}] | status | from | CoT (positive work) | CoT (electrical) "
            "| step [m] | half-cycle [s] | peak power [W] | spring share | spectral radius | "
            "discretisation / work | ledger residual / work | IPOPT its | solve [s] | "
            "double support [s] | flight [s] | duty factor | gait (measured) | "
            "validity: what failed |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        if not r["converged"]:
            lines.append(f"| {r['curve']} | {r['value']:.2f} | {r['status']} | "
                         f"{r.get('started_from', '–')} |" + " – |" * 9 +
                         f" {_fmt(r.get('iterations'), 'd')} | {_fmt(r.get('wall_s'), '.0f')} "
                         "|" + " – |" * 5)
            continue
        lines.append(
            f"| {r['curve']} | {r['value']:.2f} | {r['status']}{mark(r)} | "
            f"{r['started_from']} | "
            f"{r['cot_positive_work']:.4f} | {r['cot_electrical']:.4f} | "
            f"{r['distance']:.3f} | {r['period']:.3f} | {r['peak_power']:.1f} | "
            f"{r['spring_share']:.2f} | {_fmt(r['spectral_radius'], '.3g')} | "
            f"{r['discretisation'] / r['positive_work']:+.3f} | "
            f"{_fmt(r['residual_relative'], '.1e')} | {r['iterations']} | {r['wall_s']:.0f} | "
            f"{_fmt(r.get('double_support_s'), '.3f')} | {_fmt(r.get('flight_s'), '.3f')} | "
            f"{_fmt(r.get('duty_factor'), '.3f')} | {r.get('gait_measured') or '–'} | "
            f"{flaws(r)} |")
    return "\n".join(lines) + "\n"


def markdown(doc: dict, curves) -> str:
    """``study.md`` of a sweep's ``study.json``: what ran and how long, the table, the
    findings."""
    return (f"{doc['system']} sweep of {doc['key']} over {len(doc['values'])} values, "
            f"{len(doc['curves'])} curves: {doc['wall_s']:.0f} s on {doc['jobs']} processes.\n\n"
            + table(doc["points"], doc["key"], doc["unit"]) + FOOTNOTE + "\n"
            + "".join(f"- {f}\n" for f in findings(doc["points"], curves, doc["unit"])))


def compact(rows: list[dict], curves, key: str, unit: str) -> str:
    """Cost of transport (positive motor work; electrical in brackets) per value and curve,
    "–" where the gait was not found."""
    values = sorted({r["value"] for r in rows})
    by = {(r["curve"], r["value"]): r for r in rows}
    lines = [f"| {key} [{unit}] | " + " | ".join(c.name for c in curves) + " |",
             "|" + "---|" * (len(curves) + 1)]
    for v in values:
        cells = []
        for c in curves:
            r = by.get((c.name, v))
            cells.append("–" if r is None or not r["converged"] else
                         f"{r['cot_positive_work']:.3f} ({r['cot_electrical']:.3f})"
                         + mark(r))
        lines.append(f"| {v:.1f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n" + FOOTNOTE


FOOTNOTE = (f"\n† the transcription's integrator supplied more than "
            f"{DISCRETISATION_LIMIT:.0%} of the positive motor work (the ledger's "
            "discretisation term): a gait of the discretised model, not of the robot. "
            "‡ the plan failed the validity check on its fine re-integration (a contact force "
            "or impulse that pulls or leaves its friction cone, a constraint violated between "
            "nodes, a phase on its duration bound): not a physical gait. Both are left out of "
            "the findings.\n")


def _curve(rows, name):
    ok = [r for r in rows if r["curve"] == name and physical(r)]
    return {r["value"]: r[MEASURE] for r in ok}


def crossing(a: dict, b: dict) -> float | None:
    """The value where curve a − curve b changes sign between neighbouring common points
    (linear interpolation), or None."""
    common = sorted(set(a) & set(b))
    for v0, v1 in itertools.pairwise(common):
        d0, d1 = a[v0] - b[v0], a[v1] - b[v1]
        if d0 == 0:
            return v0
        if d0 * d1 < 0:
            return v0 + (v1 - v0) * d0 / (d0 - d1)
    return None


def findings(rows: list[dict], curves, unit: str) -> list[str]:
    if not any(physical(r) for r in rows):
        return ["No gait of the study is a physical one (each fails the validity check or "
                "is fed by its integrator, as the table says): no finding is drawn from it."]
    out = []
    gaits = list(dict.fromkeys(c.gait for c in curves))
    actuations = list(dict.fromkeys(c.actuation for c in curves))
    for act in actuations:
        if len(gaits) < 2:
            break
        a, b = _curve(rows, f"{gaits[0]}/{act}"), _curve(rows, f"{gaits[1]}/{act}")
        common = sorted(set(a) & set(b))
        v = crossing(a, b)
        if v is not None:
            out.append(f"{act}: {gaits[0]} and {gaits[1]} cost the same at {v:.2f} {unit}.")
        elif common:
            cheaper = gaits[0] if a[common[0]] < b[common[0]] else gaits[1]
            out.append(f"{act}: {cheaper} is the cheaper gait at every speed where both exist "
                       f"({common[0]:.2f}–{common[-1]:.2f} {unit}); the curves do not cross.")
        else:
            out.append(f"{act}: no speed where both {gaits[0]} and {gaits[1]} were found "
                       "(gaits fed by their integrator or failing the validity check left "
                       "out).")
    if len(actuations) >= 2:
        for g in gaits:
            s, r = _curve(rows, f"{g}/{actuations[0]}"), _curve(rows, f"{g}/{actuations[1]}")
            common = sorted(set(s) & set(r))
            less = [v for v in common if s[v] < r[v]]
            more = [v for v in common if s[v] >= r[v]]
            if not common:
                out.append(f"{g}: no speed where both {actuations[0]} and {actuations[1]} "
                           "were found (gaits fed by their integrator or failing the validity "
                           "check left out).")
                continue
            out.append(f"{g}: {actuations[0]} spends less than {actuations[1]} at "
                       f"{_speeds(less, unit)}, more at {_speeds(more, unit)}.")
    return out


def _speeds(values, unit: str) -> str:
    return ", ".join(f"{v:.1f}" for v in values) + f" {unit}" if values else "no speed"


def figure(rows: list[dict], curves, key: str, unit: str, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4))
    styles = {"sea": "-", "rigid": "--"}
    colours = {}
    for ax, (measure, title) in zip(axes, ((MEASURE, "cost of transport, positive motor work"),
                                           ("cot_electrical",
                                            "cost of transport, positive electrical work")),
                                    strict=True):
        for c in curves:
            mine = [r for r in rows if r["curve"] == c.name]
            ok = [r for r in mine if physical(r)]
            colour = colours.setdefault(c.gait, f"C{len(colours)}")
            ax.plot([r["value"] for r in ok], [r[measure] for r in ok], styles.get(
                c.actuation, ":"), marker="o", color=colour, label=c.name)
            odd = [r for r in mine if r["converged"] and not physical(r)]
            ax.plot([r["value"] for r in odd], [r[measure] for r in odd], "o", mfc="none",
                    color=colour, markersize=9,
                    label=f"{c.name}: not physical † ‡" if odd else None)
            bad = [r["value"] for r in mine if not r["converged"]]
            ax.plot(bad, [0.0] * len(bad), "x", color=colour, markersize=9,
                    label=f"{c.name}: not found" if bad else None)
        ax.set_xlabel(f"{key} [{unit}]")
        ax.set_ylabel("CoT")
        ax.set_title(title, fontsize=10)
        ax.set_ylim(bottom=-0.01)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)
