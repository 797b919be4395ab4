"""Push recovery: how often the twin fails as the push grows (``twinplan recovery``).

A scenario's first ``push`` is swept over impulses J (its magnitude set to J / duration, the
duration fixed); every level replays the same draw seeds, so each draw keeps its push direction
and time across levels (common random numbers: the curve's steps are the pushes' effect, not
resampling noise). Draws are measured and judged, not recorded. A walker's draw *falls* when
its gait metrics find the hip down (``fell_at_s``) or the replay diverged; one that stands but
misses a step or strays from the plan's heel strikes only *fails a criterion*. A system
without gait metrics falls when it fails its criteria. Rates carry Wilson 95% intervals.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from planner.errors import ConfigError
from validate.metrics import wilson


def swept(scenario, impulses: list[float]) -> list:
    """The scenario once per impulse, its first push carrying that impulse."""
    pushes = [i for i, (kind, _) in enumerate(scenario.disturbances) if kind == "push"]
    if not pushes:
        raise ConfigError(f"scenario {scenario.name!r}: no push to sweep; add one with "
                          '--disturbance "kind=push body=… start=… duration=…"')
    i = pushes[0]
    push = scenario.disturbances[i][1]
    if push.force is not None:
        raise ConfigError(f"scenario {scenario.name!r}: disturbance[{i}] gives a force; the "
                          "sweep needs a magnitude and a direction")
    if not impulses or any(not np.isfinite(J) or J < 0 for J in impulses):
        raise ConfigError(f"--impulses: need non-negative finite numbers, got {impulses}")
    out = []
    for J in impulses:
        items = list(scenario.disturbances)
        items[i] = ("push", replace(push, magnitude=float(J) / push.duration))
        out.append(replace(scenario, disturbances=tuple(items)))
    return out


def fell(result) -> bool:
    m = result.metrics
    if "fell_at_s" in m:  # a walker
        return bool(m["fell_at_s"] is not None or result.status == "diverged")
    return not result.passed


def level(J: float, results) -> dict:
    n = len(results)
    falls = sum(fell(r) for r in results)
    failed = sum(not r.passed for r in results)
    row = {"impulse_Ns": J, "draws": n, "fell": falls, "fall_rate": falls / n,
           "fall_rate_ci95": wilson(falls, n), "failed": failed, "failure_rate": failed / n,
           "failure_rate_ci95": wilson(failed, n),
           "diverged": sum(r.status == "diverged" for r in results)}
    walked = [r.metrics["steps_walked"] for r in results if "steps_walked" in r.metrics]
    if walked:
        row["median_steps_walked"] = float(np.median(walked))
    return row


def figure(path, data: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = data["levels"]
    J = np.array([r["impulse_Ns"] for r in rows])
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for key, label, style in (("fall", "fell", "o-"), ("failure", "failed a criterion", "s--")):
        rate = np.array([r[f"{key}_rate"] for r in rows])
        ci = np.array([r[f"{key}_rate_ci95"] for r in rows])
        err = np.maximum([rate - ci[:, 0], ci[:, 1] - rate], 0.0)
        ax.errorbar(J, rate, yerr=err, fmt=style, capsize=3, label=f"{label} (95% CI)")
    ax.set_xlabel(f"push impulse on {data['body']} [N s] ({data['duration_s']} s, "
                  f"{data['direction']})")
    ax.set_ylabel(f"rate over {rows[0]['draws']} draws")
    ax.set_ylim(-0.03, 1.03)
    ax.set_title(f"push recovery of {data['system']} / {data['task']}, open loop", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def markdown(data: dict) -> str:
    lines = [f"# Push recovery of {data['system']} / {data['task']}", "",
             f"Scenario `{data['scenario']}`: a push on `{data['body']}` for "
             f"{data['duration_s']} s, direction {data['direction']}, start {data['start']}; "
             f"{data['levels'][0]['draws']} draws per level on the same seeds.", "",
             "| impulse [N s] | fell | 95% CI | failed a criterion | 95% CI | diverged | "
             "median steps |", "|---|---|---|---|---|---|---|"]
    for r in data["levels"]:
        a, b = r["fall_rate_ci95"]
        c, d = r["failure_rate_ci95"]
        lines.append(f"| {r['impulse_Ns']:g} | {r['fell']}/{r['draws']} | [{a:.0%}, {b:.0%}] | "
                     f"{r['failed']}/{r['draws']} | [{c:.0%}, {d:.0%}] | {r['diverged']} | "
                     f"{r.get('median_steps_walked', '–')} |")
    lines += ["", "![push recovery](recovery.png)", ""]
    return "\n".join(lines)
