"""Predicted against simulated spread, for a noise campaign of a plan that carries the
covariance its planner predicted (a robust gait, or the nominal optimum beside it).

The heel-strike (pre-impact) states of every draw after the first ``skip`` steps — the twin
starts on the orbit with no spread, which builds up at the square of the multipliers per step
— give the empirical covariance; the plan gives the covariance of the state at the heel strike
itself, its periodic covariance at the strike's nominal time carried along the flow onto the
guard (``P_heel_strike``). Agreement is reported per component (standard deviations and
their ratio) and as one number, ‖P_twin − P_plan‖_F / ‖P_plan‖_F. The plan's chance
constraints, evaluated on the twin's states at their nodes in every step, give each
constraint's empirical violation rate (the worst node's, with its Wilson 95% interval)
against the design's 1 − p.
"""

from __future__ import annotations

import numpy as np

from validate.metrics import wilson

SKIP_STEPS = 3  # chosen: the spread builds up as ρ² per step; after 3 steps of the nominal
# gait (ρ = 0.61) 5% of the steady-state variance is still missing, of the robust one 0.04%


def applies(plan, result) -> bool:
    """A gait campaign of a plan planned with a noise model (a robust gait, or its nominal
    optimum, which has no periodic covariance when it is unstable open loop); ``result``:
    one draw of the campaign (every draw of a campaign has the same metrics)."""
    return "covariance" in plan.extra and "heel_strike_states" in result.metrics


class SpreadStats:
    """The twin's heel-strike spread, accumulated draw by draw in memory that does not grow
    with the draws: each draw's pre-impact states after its first ``skip`` strikes and before
    a fall, as sums about the planned heel strike (the covariance is that of ``np.cov``),
    falls, steps walked (counted per value) and the chance constraints' per-node counts."""

    def __init__(self, plan, skip: int = SKIP_STEPS):
        self.plan, self.skip = plan, skip
        self.centre = np.asarray(plan.states[-1], dtype=float)
        nx = len(self.centre)
        self.draws = self.falls = self.samples = 0
        self.s1, self.s2 = np.zeros(nx), np.zeros((nx, nx))
        self.walked: dict[int, int] = {}
        self.chance: dict = {}

    def add(self, r) -> None:
        m = r.metrics
        self.draws += 1
        self.falls += m.get("fell_at_s") is not None or r.status == "diverged"
        self.walked[m["steps_walked"]] = self.walked.get(m["steps_walked"], 0) + 1
        fell = m.get("fell_at_s")
        rows = [x for x, t in zip(m["heel_strike_states"], m["heel_strike_times_s"],
                                  strict=True) if fell is None or t < fell][self.skip:]
        if rows:
            D = np.asarray(rows, dtype=float) - self.centre
            self.samples += len(D)
            self.s1 += D.sum(axis=0)
            self.s2 += D.T @ D
        for name, c in m.get("chance_in_twin", {}).items():
            acc = self.chance.setdefault(name, {"nodes": c["nodes"],
                                                "samples": [0] * len(c["nodes"]),
                                                "violations": [0] * len(c["nodes"])})
            acc["samples"] = [a + b for a, b in zip(acc["samples"], c["samples"], strict=True)]
            acc["violations"] = [a + b for a, b in zip(acc["violations"], c["violations"],
                                                       strict=True)]

    def covariance(self) -> np.ndarray:
        n = self.samples
        return (self.s2 - np.outer(self.s1, self.s1) / n) / (n - 1)

    def steps_walked(self) -> tuple[float, tuple[float, float, float]]:
        """The median and the mean with its normal-approximation 95% interval."""
        values = np.array(sorted(self.walked), dtype=float)
        counts = np.array([self.walked[int(v)] for v in values], dtype=float)
        n = counts.sum()
        cum = np.cumsum(counts)
        lo = values[np.searchsorted(cum, (n - 1) // 2 + 1)]
        hi = values[np.searchsorted(cum, n // 2 + 1)]
        mean = float((values * counts).sum() / n)
        var = float((counts * (values - mean) ** 2).sum() / (n - 1)) if n > 1 else 0.0
        half = 1.959963984540054 * np.sqrt(var / n) if n > 1 else 0.0
        return float((lo + hi) / 2), (mean, mean - half, mean + half)

    def result(self, model: dict | None = None) -> dict:
        """The twin's spread (and, given ``model`` — the analytic model's own Monte Carlo
        strikes, draws × steps × nx — the model's) against the plan's prediction."""
        plan, skip, n = self.plan, self.skip, self.draws
        cov = plan.extra["covariance"]
        nx = len(plan.state_names)
        P = None if cov.get("P_heel_strike") is None else np.asarray(cov["P_heel_strike"],
                                                                       float)
        median, mean_ci = self.steps_walked()
        out = {"draws": n, "fell": self.falls, "fall_rate": self.falls / n,
               "fall_rate_ci95": wilson(self.falls, n), "median_steps_walked": median,
               "steps_walked_ci95": mean_ci, "skip_steps": skip, "samples": self.samples,
               "state_names": list(plan.state_names), "P_plan": None if P is None else
               P.tolist()}
        if self.samples > nx:
            C = self.covariance()
            out.update({"P_twin": C.tolist(), "std_twin": np.sqrt(np.diag(C)).tolist(),
                        "mean_shift": (self.s1 / self.samples).tolist()})
            if P is not None:
                out.update({
                    "std_plan": np.sqrt(np.diag(P)).tolist(),
                    "std_ratio": (np.sqrt(np.diag(C)) / np.sqrt(np.diag(P))).tolist(),
                    "relative_error": float(np.linalg.norm(C - P) / np.linalg.norm(P))})
        if model is not None:
            out["model"] = _model_spread(model, plan, skip, P)
        confidence = (plan.extra.get("robust") or {}).get("confidence")  # a nominal: no design
        out["design_violation_rate"] = None if confidence is None else 1 - confidence
        out["chance"] = {name: _rates(c) for name, c in self.chance.items()}
        return out


def compare(plan, results, skip: int = SKIP_STEPS, model: dict | None = None) -> dict:
    """``SpreadStats`` of ``results`` (any iterable of draws)."""
    stats = SpreadStats(plan, skip)
    for r in results:
        stats.add(r)
    return stats.result(model)


def _model_spread(model: dict, plan, skip: int, P) -> dict:
    nx = len(plan.state_names)
    Y = np.asarray(model["states"], dtype=float)
    fell_model = int(np.isnan(Y[:, -1, 0]).sum())
    Y = Y[:, skip:, :].reshape(-1, nx)
    Y = Y[np.isfinite(Y).all(axis=1)]
    n_model = len(model["states"])
    out = {"draws": n_model, "fell": fell_model, "fall_rate_ci95": wilson(fell_model, n_model),
           "samples": len(Y), "chance": {name: _rates(c) for name, c in
                                         model.get("chance", {}).items()}}
    if len(Y) > nx:
        M = np.cov(Y, rowvar=False)
        out.update({"P_model": M.tolist(), "mean_shift": (Y.mean(axis=0) - plan.states[-1])
                    .tolist()})
        if P is not None:
            out.update({
                "std_ratio": (np.sqrt(np.diag(M)) / np.sqrt(np.diag(P))).tolist(),
                "relative_error": float(np.linalg.norm(M - P) / np.linalg.norm(P))})
    return out


def _rates(c: dict) -> dict:
    """A constraint's violation rate at its worst node (with its Wilson 95% interval) and
    over all its nodes, from per-node samples and violations."""
    rates = [v / s if s else 0.0 for v, s in zip(c["violations"], c["samples"], strict=True)]
    worst = int(np.argmax(rates)) if rates else 0
    total_v, total_s = sum(c["violations"]), sum(c["samples"])
    return {"worst_node": c["nodes"][worst] if rates else None,
            "worst_node_rate": rates[worst] if rates else 0.0,
            "worst_node_rate_ci95": wilson(c["violations"][worst], c["samples"][worst])
            if rates else (0.0, 1.0),
            "samples_per_node": min(c["samples"], default=0),
            "overall_rate": total_v / total_s if total_s else 0.0}


def ellipse(P2: np.ndarray, centre, k: float = 2.0, n: int = 100) -> np.ndarray:
    """Points of the k-σ ellipse of a 2 × 2 covariance around ``centre``."""
    vals, vecs = np.linalg.eigh(P2)
    t = np.linspace(0, 2 * np.pi, n)
    circle = np.stack([np.cos(t), np.sin(t)])
    return (vecs @ (k * np.sqrt(np.maximum(vals, 0))[:, None] * circle)).T + np.asarray(centre)


def figure(path, data: dict, plan, pairs=((0, 1), (0, 2), (2, 3))) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = data["state_names"]
    P = None if data["P_plan"] is None else np.asarray(data["P_plan"])
    centre = plan.states[-1]
    fig, axes = plt.subplots(1, len(pairs), figsize=(4.6 * len(pairs), 4.2))
    for ax, (i, j) in zip(np.atleast_1d(axes), pairs, strict=True):
        idx = [i, j]
        if P is not None:
            e = ellipse(P[np.ix_(idx, idx)], centre[idx])
            ax.plot(e[:, 0], e[:, 1], "--", color="#3c78d8", label="plan: predicted 2σ")
        if "P_twin" in data:
            C = np.asarray(data["P_twin"])
            mean = centre + np.asarray(data["mean_shift"])
            et = ellipse(C[np.ix_(idx, idx)], mean[idx])
            ax.plot(et[:, 0], et[:, 1], "-", color="#e07828", label="twin: empirical 2σ")
        if "P_model" in data.get("model", {}):
            M = np.asarray(data["model"]["P_model"])
            mean = centre + np.asarray(data["model"]["mean_shift"])
            em = ellipse(M[np.ix_(idx, idx)], mean[idx])
            ax.plot(em[:, 0], em[:, 1], ":", color="#2a9d3a", lw=1.6,
                    label="analytic model, Monte Carlo 2σ")
        ax.plot(*centre[idx], "+", color="k", ms=10, label="planned heel strike")
        ax.set_xlabel(names[i])
        ax.set_ylabel(names[j])
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=7)
    rel = data.get("relative_error")
    fig.suptitle(f"{plan.system} / {plan.task}: heel-strike spread, {data['samples']} strikes "
                 f"from {data['draws']} draws" + (f" (‖ΔP‖/‖P‖ = {rel:.2f})" if rel is not None
                                                  else ""), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)
