"""The energy ledger of a plan: where the energy of one period goes, and whether the books
balance.

Each interval is re-integrated from its planned start state under its planned control by RK4
on ``SUBSTEPS`` steps, or 4 or 16 times as many where that leaves its books open (so that the
re-integration's own energy error is far below the figures), with
the work and losses as quadratures along that path: each actuator's positive and negative
mechanical work, the positive electrical work (mechanical power plus losses, where the
account has losses), the losses themselves, the dampers' dissipation, and the energy the
springs take in, and the work of held contacts' forces. A held foot is at rest on the exact
flow, but the transcription's integrator lets it drift slowly (micrometres per second), and
against a contact force of the robot's weight that is work: the **contact work**, a
discretisation artefact the ledger names. Over an interval the mechanical energy H then
changes by the motors' net work less the dissipation plus the contact work; what it does not
is the interval's **residual**: a power the
account does not see (a contact that works, a force the model has and the account lacks). At
each phase's end the jump (a plastic impact) removes H(x⁻) − H(Δ(x⁻)).

The transcription's own integrator (a few RK4 steps per interval) carries each interval to its
next node, not exactly where the fine path ends: that gap, in energy, is the
**discretisation** term. With it, the period's books read

    W⁺ − W⁻ − D − impacts + contact work + discretisation − ΔH_period = −Σ residuals,

all from the plan's numbers (an identity once the residuals are counted: the residuals are
the check). The cost of transport by either measure divides by the weight
and the distance covered over the period.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from planner.ocp.problem import EnergyAccount, Phase, Problem, call

SUBSTEPS = 256
# an interval whose residual exceeds CLOSED × (its work and losses, at least 1 J) is
# re-integrated with 4× the steps, at most REFINEMENTS times: a plan that rings fast (a stiff
# spring the transcription's integrator barely resolves) needs them
CLOSED, REFINEMENTS = 1e-10, 2
QUADRATURES = 7  # W⁺, W⁻, D, electrical W⁺, losses, springs' intake, contact work


def _fine_flow(account: EnergyAccount, phase: Phase, nx: int, nu: int, n_params: int,
               substeps: int) -> ca.Function:
    """(x, u, z, p, h) → (x at the interval's end, the ``QUADRATURES``) by RK4 on
    ``substeps`` steps."""
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
    z, p, h = ca.SX.sym("z", phase.nz), ca.SX.sym("p", n_params), ca.SX.sym("h")
    xdot = call(phase.ode, x=x, u=u, z=z, p=p)
    P = call(account.power, x=x, u=u)
    loss = call(account.losses, x=x, u=u) if account.losses is not None else ca.DM.zeros(1)
    U_dot = ca.jtimes(call(account.elastic, x=x), x, xdot)
    held = account.contact_power.get(phase.name)
    contact = call(held, x=x, u=u) if held is not None else ca.DM(0)
    rates = ca.vertcat(ca.sum1(ca.fmax(P, 0)), ca.sum1(ca.fmax(-P, 0)),
                       call(account.dissipation, x=x), ca.fmax(ca.sum1(P) + ca.sum1(loss), 0),
                       ca.sum1(loss), ca.fmax(U_dot, 0), contact)
    f = ca.Function("f", [x, u, z, p], [xdot, rates])
    y = ca.SX.sym("y", nx + QUADRATURES)
    dt = h / substeps

    def rhs(yy):
        a, b = f(yy[:nx], u, z, p)
        return ca.vertcat(a, b)

    k1 = rhs(y)
    k2 = rhs(y + dt / 2 * k1)
    k3 = rhs(y + dt / 2 * k2)
    k4 = rhs(y + dt * k3)
    step = ca.Function("step", [y, u, z, p, h], [y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    flow = step.fold(substeps)
    y0 = ca.vertcat(x, ca.DM.zeros(QUADRATURES))
    yf = flow(y0, u, z, p, h)
    return ca.Function(f"ledger_{phase.name}", [x, u, z, p, h], [yf[:nx], yf[nx:]])


def ledger(problem: Problem, segments, p) -> dict:
    """The energy ledger of one period of a solved problem (its segments, phase after phase;
    its NLP parameters ``p``)."""
    account = problem.energy
    H = account.mechanical
    p = ca.DM(np.atleast_1d(np.asarray(p, dtype=float))) if problem.n_params else ca.DM(0, 1)
    quad = np.zeros(QUADRATURES)
    residuals, discretisation, impacts, peak, refined = [], 0.0, 0.0, 0.0, 0
    for seg in segments:
        phase = problem.phase(seg.phase)
        flow = _fine_flow(account, phase, problem.nx, problem.nu, problem.n_params, SUBSTEPS)
        n = len(seg.controls)
        h = seg.duration / n
        Z = seg.algebraic if seg.algebraic is not None and seg.algebraic.size else \
            np.zeros((n, phase.nz))
        finer = {}
        for k in range(n):
            xk, uk = seg.states[k], seg.controls[k]
            h0 = float(call(H, x=xk))
            for level in range(REFINEMENTS + 1):  # 4× the steps until the books close
                if level and level not in finer:
                    finer[level] = _fine_flow(account, phase, problem.nx, problem.nu,
                                              problem.n_params, SUBSTEPS * 4 ** level)
                x_end, q = (finer[level] if level else flow)(xk, uk, Z[k], p, h)
                q = np.array(q).ravel()
                h1 = float(call(H, x=x_end))
                r = h1 - h0 - (q[0] - q[1] - q[2] + q[6])
                if abs(r) <= CLOSED * max(abs(q[0]) + abs(q[1]) + abs(q[2]), 1.0):
                    break
            refined = max(refined, level)
            quad += q
            residuals.append(r)
            discretisation += float(call(H, x=seg.states[k + 1])) - h1
            peak = max(peak, float(np.max(np.abs(np.array(call(account.power, x=xk, u=uk))))))
        if phase.jump is not None:
            x_minus = seg.states[-1]
            impacts += float(call(H, x=x_minus)) - float(call(H, x=phase.jump(x_minus)))
    first, last = segments[0].states[0], segments[-1].states[-1]
    jump = problem.phases[-1].jump
    after = jump(last) if jump is not None else last
    stored_change = float(call(H, x=after)) - float(call(H, x=first))
    distance = float(call(account.distance, x=last)) - float(call(account.distance, x=first))
    W_pos, W_neg, D, W_el, losses, springs, contact = quad
    residual = float(np.sum(residuals))
    return {
        "period": float(sum(s.duration for s in segments)),
        "distance": distance,
        "positive_work": W_pos,
        "negative_work": W_neg,
        "electrical_work": W_el,
        "electrical_losses": losses,
        "damping_losses": D,
        "impact_losses": impacts,
        "contact_work": contact,
        "discretisation": discretisation,
        "stored_change": stored_change,
        "springs_intake": springs,
        "spring_share": springs / (springs + W_pos) if springs + W_pos > 0 else 0.0,
        "peak_power": peak,
        "residual": residual,
        "residual_max_interval": float(np.max(np.abs(residuals))),
        "cot_positive_work": W_pos / (account.weight * distance) if distance else np.nan,
        "cot_electrical": W_el / (account.weight * distance) if distance else np.nan,
        "substeps": SUBSTEPS * 4 ** refined,  # the finest any interval needed
    }
