"""Open-loop replay of a plan in its system's MuJoCo twin.

The plan's first state is written to ``qpos/qvel`` through the system's twin map; each control is
applied exactly as the plan defines it (piecewise constant over its interval), with the MuJoCo
timestep set to the plan interval divided by a whole number of steps (the largest step no longer
than the twin's own). Optionally a periodic plan's controls repeat for ``cycles`` and the replay
runs on for ``run_on`` seconds with the actuators off. A walker's twin names the geoms whose
touchdown starts the next cycle (``Twin.phase_reset``: its heel strikes): the plan's control
is then a function of the time since the last heel strike, as the plan defines it, held at its
last value if the step runs long; the only thing the replay senses is that contact event.

Time alignment (notes/apis.md §1.3): the state (t_k, qpos_k, qvel_k) is recorded before
``mj_step``; the bodies' poses and the contacts computed inside that step belong to t_k too and
are recorded right after it. After the last step one ``mj_forward`` gives the poses at the end.

Divergence: auto-reset is disabled, so MuJoCo never silently rewinds; the first MuJoCo warning,
a non-finite value or a runaway speed stops the replay, which then reports ``diverged`` with the
step, time and cause (exit code 6 for a single replay).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import mujoco
import numpy as np

from planner.errors import ConfigError, ModelError
from validate.conventions import TwinMap, contact_force_world
from validate.disturbances import Disturbances

log = logging.getLogger(__name__)

RUNAWAY_SPEED = 1e3  # rad/s or m/s: chosen, two orders above anything these systems plan


def _route_mujoco_messages() -> None:
    # MuJoCo's default handler appends to MUJOCO_LOG.TXT in the working directory
    # (the replay reports the warning itself as a divergence; the text goes to the debug log)
    mujoco.set_mju_user_warning(lambda msg: log.info("mujoco: %s", msg.strip()))


_route_mujoco_messages()


@dataclass
class Trace:
    """What one replay recorded. States are at ``t`` (K+1 rows); per-step quantities (controls,
    applied disturbances, poses, contacts) at ``t[:-1]`` (K rows), poses also at the end."""

    t: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    ctrl_cmd: np.ndarray  # (K, nu) what the plan commanded, mapped to actuators
    ctrl: np.ndarray  # (K, nu) what the actuators applied (after disturbances)
    u_plan: np.ndarray  # (K, nu_plan) the plan's own controls at each step
    xpos: np.ndarray  # (K+1, nbody_drawn, 3)
    xquat: np.ndarray  # (K+1, nbody_drawn, 4) wxyz
    contact_counts: np.ndarray  # (K,)
    contact_pos: np.ndarray  # (M, 3)
    contact_force: np.ndarray  # (M, 3) on geom2 from geom1, world frame
    contact_geoms: np.ndarray  # (M, 2)
    xfrc: dict  # body name -> (K, 6) applied (force, torque)
    qfrc: np.ndarray  # (K, nv) generalized-force noise applied
    status: str = "completed"
    divergence: dict | None = None
    events: list = field(default_factory=list)  # (t, level, text)
    disturbance_report: dict = field(default_factory=dict)
    timestep: float = 0.0
    steps_per_interval: int = 0
    plan_steps: int = 0  # steps covering the plan's horizon (times cycles)
    cycle: np.ndarray | None = None  # (K+1,) the plan cycle each state belongs to

    @property
    def steps(self) -> int:
        return len(self.t) - 1


@dataclass
class CompiledTwin:
    """A compiled twin ready to replay plans of one system."""

    m: mujoco.MjModel
    map: TwinMap
    spec_changes: list


def timestep_for(interval: float, nominal: float) -> tuple[float, int]:
    """The largest timestep ≤ ``nominal`` dividing ``interval``, and the steps per interval."""
    n = max(int(np.ceil(interval / nominal - 1e-9)), 1)
    return interval / n, n


def build_twin(system, plan, disturbances: Disturbances, cycles: int = 1) -> CompiledTwin:
    """Compile the system's MJCF with the draw's parameter errors and the plan's timestep."""
    twin = system.twin(_rotation(plan))
    try:
        spec = mujoco.MjSpec.from_file(str(system.mjcf))
    except (ValueError, mujoco.FatalError) as e:
        raise ModelError(f"{system.mjcf}: {' '.join(str(e).split())}") from None
    changes = disturbances.edit(spec)
    if twin.terrain is not None:  # e.g. stepping stones at the plan's footholds
        changes = changes + twin.terrain(spec, plan, cycles)
    h = float(plan.t[1] - plan.t[0])
    if not np.allclose(np.diff(plan.t), h, rtol=1e-9, atol=1e-12):
        raise ConfigError("the plan's time grid is not uniform; replay needs equal intervals")
    dt, _ = timestep_for(h, spec.option.timestep)
    spec.option.timestep = dt
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
    try:
        m = spec.compile()
    except (ValueError, mujoco.FatalError) as e:
        raise ModelError(f"{system.mjcf}: {' '.join(str(e).split())}") from None
    joints = twin.joints_of_state(plan.states[0])
    actuators = twin.actuators_of_control(plan.controls[0], 0)
    return CompiledTwin(m, TwinMap(m, joints, actuators, twin.bodies), changes)


def _rotation(plan) -> str:
    return plan.config.get("transcription", {}).get("rotation", "quat")


def replay(system, plan, disturbances: Disturbances, run_on: float = 0.0,
           cycles: int = 1) -> tuple[Trace, CompiledTwin]:
    """Replay ``plan`` open-loop in the twin under ``disturbances``."""
    tw = build_twin(system, plan, disturbances, cycles)
    m, tmap = tw.m, tw.map
    spec = system.twin(_rotation(plan))
    d = mujoco.MjData(m)
    tmap.set_state(d, spec.joints_of_state(plan.states[0]))
    initial = disturbances.perturb_initial(m, d, tmap)
    mujoco.mj_forward(m, d)
    dt = m.opt.timestep
    h = float(plan.t[1] - plan.t[0])
    spi = round(h / dt)
    plan_steps = spi * len(plan.controls) * cycles
    K = plan_steps + round(run_on / dt)
    disturbances.prepare(m, tmap, K)
    bodies = list(tmap.bodies.values())
    nb = len(bodies)
    t = np.empty(K + 1)
    qpos = np.empty((K + 1, m.nq))
    qvel = np.empty((K + 1, m.nv))
    ctrl_cmd = np.zeros((K, m.nu))
    ctrl = np.zeros((K, m.nu))
    u_plan = np.full((K, plan.controls.shape[1]), np.nan)
    xpos = np.empty((K + 1, nb, 3))
    xquat = np.empty((K + 1, nb, 4))
    counts = np.zeros(K, dtype=np.int64)
    c_pos, c_force, c_geoms = [], [], []
    xfrc_bodies = list(disturbances.xfrc)
    warnings = d.warning.number  # a live view of MuJoCo's warning counters
    warnings0 = warnings.copy()
    status, divergence = "completed", None
    zero_ctrl = np.zeros(m.nu)
    N = len(plan.controls)
    resets = [m.geom(g).id for g in spec.phase_reset] if cycles > 1 else []
    since = {g: 0.0 for g in resets}  # since when each reset geom has been in the air
    cycle_of = np.zeros(K + 1, dtype=np.int64)
    cycle, k_cycle = 0, 0
    k = 0
    for k in range(K):
        t[k], qpos[k], qvel[k] = d.time, d.qpos, d.qvel
        cycle_of[k] = cycle
        u = None
        if resets:
            if cycle < cycles:
                u = plan.controls[min(k_cycle // spi, N - 1)]
        elif k < plan_steps:
            u = plan.controls[(k // spi) % N if cycles > 1 else min(k // spi, N - 1)]
            cycle = k // (spi * N)
        if u is not None:
            u_plan[k] = u
            ctrl_cmd[k] = tmap.ctrl(spec.actuators_of_control(u, cycle))
        ctrl[k] = disturbances.actuate(k, ctrl_cmd[k] if u is not None else zero_ctrl, m)
        d.ctrl[:] = ctrl[k]
        for b in xfrc_bodies:
            d.xfrc_applied[b] = disturbances.xfrc[b][k]
        d.qfrc_applied[:] = disturbances.qfrc[k]
        mujoco.mj_step(m, d)
        xpos[k], xquat[k] = d.xpos[bodies], d.xquat[bodies]
        n = 0
        touching = set()
        for i in range(d.ncon):
            c = d.contact[i]
            if c.efc_address < 0:
                continue  # detected in the gap band: no force
            c_pos.append(np.array(c.pos))
            c_force.append(contact_force_world(m, d, i))
            c_geoms.append(np.array(c.geom))
            touching.update(c.geom)
            n += 1
        counts[k] = n
        k_cycle += 1
        for g in resets:  # as gait metrics find heel strikes: touching after airborne_s in the air
            if g not in touching:
                since[g] = t[k] if since[g] is None else since[g]
            else:
                if since[g] is not None and t[k] - since[g] > spec.airborne_s:
                    cycle, k_cycle = cycle + 1, 0  # a touchdown: the next cycle begins
                since[g] = None
        divergence = _diverged(d, warnings, warnings0, k)
        if divergence:
            status = "diverged"
            break
    else:
        k = K
    if status == "completed":
        mujoco.mj_forward(m, d)
        t[K], qpos[K], qvel[K] = d.time, d.qpos, d.qvel
        cycle_of[K] = cycle
        xpos[K], xquat[K] = d.xpos[bodies], d.xquat[bodies]
        n_states, n_steps = K + 1, K
    else:
        n_states = n_steps = k + 1  # states up to the diverging step; its own outputs kept
    body_names = {b: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in xfrc_bodies}
    events = list(disturbances.events)
    if divergence:
        events.append((divergence["time_s"], "ERROR", f"diverged: {divergence['cause']}"))
    trace = Trace(
        t=t[:n_states], qpos=qpos[:n_states], qvel=qvel[:n_states],
        ctrl_cmd=ctrl_cmd[:n_steps], ctrl=ctrl[:n_steps], u_plan=u_plan[:n_steps],
        xpos=xpos[:n_states], xquat=xquat[:n_states], contact_counts=counts[:n_steps],
        contact_pos=np.array(c_pos).reshape(-1, 3), contact_force=np.array(c_force).reshape(-1, 3),
        contact_geoms=np.array(c_geoms, dtype=np.int64).reshape(-1, 2),
        xfrc={body_names[b]: disturbances.xfrc[b][:n_steps] for b in xfrc_bodies},
        qfrc=disturbances.qfrc[:n_steps], status=status, divergence=divergence,
        events=sorted(events), timestep=dt, steps_per_interval=spi, plan_steps=plan_steps,
        cycle=cycle_of[:n_states],
        disturbance_report={"parameters": tw.spec_changes, "initial": initial,
                            "pushes": disturbances.pushes})
    return trace, tw


def _diverged(d, warnings, warnings0, k: int) -> dict | None:
    """The cause, if the step just taken raised a MuJoCo warning or left a non-finite state or a
    runaway speed (checked every step, so the fast path is a few array reductions)."""
    if (warnings != warnings0).any():
        i = int(np.flatnonzero(warnings != warnings0)[0])
        return {"step": k, "time_s": float(d.time),
                "cause": f"MuJoCo warning {mujoco.mjtWarning(i).name}",
                "index": int(d.warning[i].lastinfo)}
    speed = np.abs(d.qvel).max(initial=0.0)
    if speed <= RUNAWAY_SPEED and np.isfinite(d.qpos).all() and np.isfinite(d.qacc).all():
        return None
    for name in ("qpos", "qvel", "qacc"):
        a = getattr(d, name)
        if not np.isfinite(a).all():
            return {"step": k, "time_s": float(d.time), "cause": f"non-finite {name}",
                    "index": int(np.flatnonzero(~np.isfinite(a))[0])}
    i = int(np.argmax(np.abs(d.qvel)))
    return {"step": k, "time_s": float(d.time),
            "cause": f"runaway speed {d.qvel[i]:.3g} at DOF {i}", "index": i}


def plan_states_of(trace: Trace, system, plan, tmap: TwinMap) -> np.ndarray:
    """The simulated states in the plan's coordinates (K+1 × nx), relabelled per cycle of a
    repeated plan (the state at a boundary belongs to the cycle it ends)."""
    spec = system.twin(_rotation(plan))
    cyc = trace.cycle if trace.cycle is not None else np.zeros(len(trace.t), dtype=np.int64)
    return np.array([spec.state_of_joints(tmap.state_values(trace.qpos[k], trace.qvel[k]),
                                          int(cyc[k])) for k in range(len(trace.t))])
