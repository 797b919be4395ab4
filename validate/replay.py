"""Open-loop replay of a plan in its system's MuJoCo twin.

The plan's first state is written to ``qpos/qvel`` through the system's twin map; each control is
applied exactly as the plan defines it (piecewise constant over its interval), with the MuJoCo
timestep set to the plan interval divided by a whole number of steps (the largest step no longer
than the twin's own). Optionally a periodic plan's controls repeat for ``cycles`` and the replay
runs on for ``run_on`` seconds with the actuators off (a restarting gait's also for half a cycle
more, ``GAIT_GRACE``, so that a twin walking slower than planned still makes its last strike). A
walker's twin names the geoms whose touchdown starts the next cycle (``Gait.reset_geoms``: its
heel strikes): the plan's control is then a function of the time since the last heel strike, as
the plan defines it, held at its last value if the step runs long; the only thing the replay
senses is that contact event.

The stepping is ``mujoco.rollout``, in chunks: a chunk's controls, generalized-force noise and
pushes are known before it starts (open loop), so MuJoCo steps it in C. A heel strike that
restarts the plan ends its chunk; the next chunk starts from the state after it and the steps
computed past it are dropped. Sensors added to the compiled twin record, per step, the drawn
bodies' poses (``framepos``/``framequat`` of the body frames) and the number of contacts of each
colliding geom of a moving body (``contact`` sensors, ``found``; a contact between two such
geoms would count twice, and none of the twins has one). With ``contacts=True`` a second pass
recomputes every step's contacts (``mj_forward`` at the recorded state and inputs) for their
positions, forces and geom pairs, as the recordings draw them.

Time alignment (MuJoCo computes a step's poses from its pre-step state): state k (t_k, qpos_k,
qvel_k) is before step k; the poses and contacts of step k are computed inside it and belong
to t_k too (rollout's sensor row k; its state row k is state k+1). After the last step one
``mj_forward`` gives the poses at the end.

Divergence: auto-reset is disabled, so MuJoCo never silently rewinds; rollout ends a chunk at the
first MuJoCo warning (padding the rest with the last state), and a non-finite value or a runaway
speed in a state also ends the replay, which then reports ``diverged`` with the step, time and
cause (exit code 6 for a single replay).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

from planner.errors import ModelError
from planner.multibody.mjcf import named
from validate import progress, terrain
from validate.conventions import TwinMap, contact_force_world
from validate.disturbances import Disturbances

log = logging.getLogger(__name__)

RUNAWAY_SPEED = 1e3  # rad/s or m/s: chosen, two orders above anything these systems plan
FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
SENSOR_PREFIX = "twinplan/"
# a restarting plan's first chunk stops this far short of the planned cycle, and later chunks
# are this long, as fractions of the cycle: chosen, because the twins' touchdowns measured so far
# fall within 0.5 % of the planned period (the systems' pages, docs/systems), so a touchdown
# usually lands in the second chunk and at most one chunk (3 % of a cycle) is computed past it
CHUNK_FRACTION = 0.03
# a restarting gait's replay runs this fraction of a cycle past its planned length, with the
# actuators off after its last cycle: chosen, so that a twin whose steps are slower than the
# plan's (measured: 0.4 ms late in a 735 ms cycle) still makes its last planned strike
# inside the replay, half a step being far beyond any lag the criteria accept
GAIT_GRACE = 0.5
MAX_CHUNK_STEPS = 100_000  # chosen: bounds the input matrix built per chunk (~10 MB here)


def _route_mujoco_messages() -> None:
    # MuJoCo's default handler appends to MUJOCO_LOG.TXT in the working directory
    # (the replay reports the warning itself as a divergence; the text goes to the debug log)
    mujoco.set_mju_user_warning(lambda msg: log.info("mujoco: %s", msg.strip()))


_route_mujoco_messages()


@dataclass
class Trace:
    """What one replay recorded. States are at ``t`` (K+1 rows); per-step quantities (controls,
    applied disturbances, poses, contact counts) at ``t[:-1]`` (K rows), poses also at the end.
    The contacts' positions, forces and geom pairs are there when the replay was asked for them
    (``contacts=True``; ``contact_counts`` rows split them per step)."""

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
    # (K,) Σ max(force × velocity, 0) over the actuators at each step, W: their positive power
    # as MuJoCo computes it (``actuatorfrc`` and ``actuatorvel`` sensors)
    actuator_power: np.ndarray | None = None
    status: str = "completed"
    divergence: dict | None = None
    events: list = field(default_factory=list)  # (t, level, text)
    disturbance_report: dict = field(default_factory=dict)
    timestep: float = 0.0
    steps_per_interval: int = 0  # of the plan's first interval
    plan_steps: int = 0  # steps covering the plan's horizon (times cycles)
    cycle: np.ndarray | None = None  # (K+1,) the plan cycle each state belongs to
    # (step, i) of every touchdown of the twin's phase-reset geom i after more than airborne_s
    # in the air (a walker's heel strikes), in step order
    touchdowns: list = field(default_factory=list)
    # (N + 1,) the step of each plan node from a cycle's start
    node_steps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def steps(self) -> int:
        return len(self.t) - 1


@dataclass(frozen=True)
class Sensors:
    """Addresses in ``sensordata`` of the sensors the replay adds to the twin."""

    poses: np.ndarray  # (nbody_drawn, 7): framepos (3) then framequat (4) of each drawn body
    contact_geoms: np.ndarray  # ids of the colliding geoms of moving bodies
    contacts: np.ndarray  # the 'found' address of each
    resets: np.ndarray  # indices into ``contact_geoms`` of the twin's phase-reset geoms
    actuators: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    # (nu, 2): the ``actuatorfrc`` then ``actuatorvel`` address of each actuator


@dataclass
class CompiledTwin:
    """A compiled twin ready to replay plans of one system."""

    m: mujoco.MjModel
    map: TwinMap
    spec_changes: list
    sensors: Sensors


def plan_timestep(plan, nominal: float) -> float:
    """The replay's timestep: on a uniform grid the largest ≤ ``nominal`` that divides the
    plan's interval (every node on a step); on a grid of unequal intervals (phases of
    different durations) ``nominal``, each node on its nearest step."""
    h = float(plan.t[1] - plan.t[0])
    if np.allclose(np.diff(plan.t), h, rtol=1e-9, atol=1e-12):
        return timestep_for(h, nominal)[0]
    return nominal


def node_steps(plan, dt: float) -> np.ndarray:
    """The step of each plan node from the plan's start (N + 1), the nearest to its time."""
    return np.round((plan.t - plan.t[0]) / dt).astype(np.int64)


def interval_of(steps, nodes: np.ndarray) -> np.ndarray:
    """The plan interval each step (from a cycle's start) falls in, the last one past its
    end."""
    return np.minimum(np.searchsorted(nodes, steps, side="right") - 1, len(nodes) - 2)


def timestep_for(interval: float, nominal: float) -> tuple[float, int]:
    """The largest timestep ≤ ``nominal`` dividing ``interval``, and the steps per interval."""
    n = max(int(np.ceil(interval / nominal - 1e-9)), 1)
    return interval / n, n


_COMPILED: dict = {}  # (system, MJCF file and its mtime, plan hash, cycles) -> CompiledTwin
COMPILED_KEPT = 4  # chosen: a campaign or sweep replays one or two plans per process


def build_twin(system, plan, disturbances: Disturbances, cycles: int = 1) -> CompiledTwin:
    """Compile the system's MJCF with the draw's parameter errors, the plan's timestep and the
    replay's sensors. A draw without parameter errors reuses the process's compiled twin of
    the same plan (the model is only read while replaying)."""
    if disturbances.of("parameter"):
        return _compile(system, plan, disturbances, cycles)
    try:
        stamp = Path(system.mjcf).stat().st_mtime_ns
    except OSError:
        stamp = None  # _compile reports the missing file
    key = (system.name, str(system.mjcf), stamp, plan.hash, cycles)
    if key not in _COMPILED:
        while len(_COMPILED) >= COMPILED_KEPT:
            _COMPILED.pop(next(iter(_COMPILED)))
        _COMPILED[key] = _compile(system, plan, disturbances, cycles)
    return _COMPILED[key]


def _compile(system, plan, disturbances: Disturbances, cycles: int) -> CompiledTwin:
    twin = system.twin(plan.rotation)
    try:
        spec = named(mujoco.MjSpec.from_file(str(system.mjcf)))  # as the planner names them
    except (ValueError, mujoco.FatalError) as e:
        raise ModelError(f"{system.mjcf}: {' '.join(str(e).split())}") from None
    changes = twin.edit(spec, plan) if twin.edit is not None else []
    changes = changes + disturbances.edit(spec)
    if twin.gait is not None:  # e.g. stepping stones
        changes = changes + terrain.add(spec, plan, cycles, twin.gait)
    spec.option.timestep = plan_timestep(plan, spec.option.timestep)
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
    geoms = _add_sensors(spec, twin.bodies)
    try:
        m = spec.compile()
    except (ValueError, mujoco.FatalError) as e:
        raise ModelError(f"{system.mjcf}: {' '.join(str(e).split())}") from None
    joints = twin.joints_of_state(plan.states[0])
    actuators = twin.actuators_of_control(plan.controls[0], 0)
    tmap = TwinMap(m, joints, actuators, twin.bodies)
    unknown = [g for g in twin.reset_geoms if g not in geoms]
    if unknown:
        raise ModelError(f"the twin has no colliding geom named {unknown[0]!r} to reset on")
    return CompiledTwin(m, tmap, changes, _sensors(m, twin.bodies, geoms, twin.reset_geoms))


def _add_sensors(spec: mujoco.MjSpec, bodies) -> list[str]:
    """Pose sensors of the drawn bodies and contact counters of the colliding geoms of moving
    bodies (named ``twinplan/…``); the names of the geoms counted."""
    for name in bodies:
        if spec.body(name) is None:
            raise ModelError(f"the twin has no body named {name!r}")
        for kind in ("pos", "quat"):
            spec.add_sensor(name=f"{SENSOR_PREFIX}{kind}/{name}",
                            type=getattr(mujoco.mjtSensor, f"mjSENS_FRAME{kind.upper()}"),
                            objtype=mujoco.mjtObj.mjOBJ_XBODY, objname=name)
    found = 1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)
    geoms = []
    for i, g in enumerate(spec.geoms):
        if g.parent.name == "world" or not (g.contype or g.conaffinity):
            continue
        if not g.name:
            g.name = f"{SENSOR_PREFIX}geom{i}"
        spec.add_sensor(name=f"{SENSOR_PREFIX}contacts/{g.name}",
                        type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=mujoco.mjtObj.mjOBJ_GEOM,
                        objname=g.name, intprm=[found, 0, 1])  # data, reduce (none), num
        geoms.append(g.name)
    for i, a in enumerate(spec.actuators):
        if not a.name:
            a.name = f"{SENSOR_PREFIX}actuator{i}"
        for kind in ("frc", "vel"):
            spec.add_sensor(name=f"{SENSOR_PREFIX}actuator{kind}/{a.name}",
                            type=getattr(mujoco.mjtSensor, f"mjSENS_ACTUATOR{kind.upper()}"),
                            objtype=mujoco.mjtObj.mjOBJ_ACTUATOR, objname=a.name)
    return geoms


def _sensors(m: mujoco.MjModel, bodies, geoms: list[str], resets) -> Sensors:
    def adr(name: str) -> int:
        return int(m.sensor_adr[m.sensor(f"{SENSOR_PREFIX}{name}").id])

    poses = np.array([[adr(f"pos/{b}") + i for i in range(3)] + [adr(f"quat/{b}") + i
                                                                  for i in range(4)]
                      for b in bodies], dtype=np.int64).reshape(-1, 7)
    return Sensors(poses=poses,
                   contact_geoms=np.array([m.geom(g).id for g in geoms], dtype=np.int64),
                   contacts=np.array([adr(f"contacts/{g}") for g in geoms], dtype=np.int64),
                   resets=np.array([geoms.index(g) for g in resets], dtype=np.int64),
                   actuators=np.array([[adr(f"actuator{k}/{m.actuator(i).name}")
                                        for k in ("frc", "vel")] for i in range(m.nu)],
                                      dtype=np.int64).reshape(-1, 2))


def replay(system, plan, disturbances: Disturbances, run_on: float = 0.0,
           cycles: int = 1, contacts: bool = True) -> tuple[Trace, CompiledTwin]:
    """Replay ``plan`` open-loop in the twin under ``disturbances``; ``contacts``: also
    recompute each step's contacts in full (positions, forces, geom pairs) for recording."""
    tw = build_twin(system, plan, disturbances, cycles)
    m, tmap, sens = tw.m, tw.map, tw.sensors
    spec = system.twin(plan.rotation)
    d = mujoco.MjData(m)
    tmap.set_state(d, spec.joints_of_state(plan.states[0]))
    initial = disturbances.perturb_initial(m, d, tmap)
    mujoco.mj_forward(m, d)
    dt = m.opt.timestep
    nodes = node_steps(plan, dt)
    spi = int(nodes[1])
    N = len(plan.controls)
    cycle_steps = int(nodes[-1])
    plan_steps = cycle_steps * cycles
    restarts = cycles > 1 and len(sens.resets) > 0
    K = plan_steps + round(run_on / dt) + (round(GAIT_GRACE * cycle_steps) if restarts else 0)
    disturbances.prepare(m, tmap, K)
    commands = np.array([[tmap.ctrl(spec.actuators_of_control(u, c)) for u in plan.controls]
                         for c in range(cycles)]).reshape(cycles, N, m.nu)
    ctrl_cmd = np.zeros((K, m.nu))
    u_plan = np.full((K, plan.controls.shape[1]), np.nan)
    if not restarts:  # the plan's clock: every command known up front
        rows = np.tile(interval_of(np.arange(cycle_steps), nodes), cycles)
        cyc = np.repeat(np.arange(cycles), cycle_steps)
        ctrl_cmd[:plan_steps] = commands[cyc, rows]
        u_plan[:plan_steps] = plan.controls[rows]
    inputs = _Inputs(m, disturbances, K)
    nstate = mujoco.mj_stateSize(m, FULL)
    states = np.empty((K + 1, nstate))
    mujoco.mj_getState(m, d, states[0], FULL)
    sensordata = np.empty((K, m.nsensordata))
    ctrl = np.zeros((K, m.nu))
    cycle_of = np.zeros(K + 1, dtype=np.int64)
    airborne = _Airborne(len(sens.resets), spec.gait.airborne_s if spec.gait else 0.0)
    touchdowns: list[tuple[int, int]] = []
    status, divergence = "completed", None
    cycle, k_start, k = 0, 0, 0
    tail = max(int(CHUNK_FRACTION * cycle_steps), 1)
    line = progress.steps("replay")
    while k < K:
        line(k, K, "steps")
        driven = restarts and cycle < cycles  # this chunk's controls follow the heel strikes
        if driven:
            left = cycle_steps - (k - k_start)
            n = left - tail if left > 2 * tail else tail
            rows = interval_of(np.arange(k - k_start, k - k_start + n), nodes)
            ctrl_cmd[k:k + n] = commands[cycle, rows][:K - k]
            u_plan[k:k + n] = plan.controls[rows][:K - k]
        else:
            n = K - k
        n = min(n, K - k, MAX_CHUNK_STEPS)
        ctrl[k:k + n] = disturbances.actuate_rows(ctrl_cmd, k, k + n, m)
        S, SD = states[k + 1:k + 1 + n], sensordata[k:k + n]  # rollout writes in place
        rollout.rollout(m, d, states[k][None], inputs.rows(ctrl, k, k + n)[None],
                        control_spec=inputs.spec, state=S[None],
                        sensordata=SD[None])
        bad = _diverged(m, d, S, k)
        used = n if bad is None else bad["step"] - k + 1
        t_pre = np.concatenate([[states[k, 0]], S[:used - 1, 0]])
        touching = SD[:used, sens.contacts[sens.resets]] > 0.5
        strikes = airborne.scan(touching, t_pre, commit=False)
        if driven and strikes:
            first = strikes[0][0]
            strikes = [s for s in strikes if s[0] == first]
            if bad is not None and first < used - 1:
                bad = None  # the strike restarts the plan before that step
            used = first + 1
        airborne.scan(touching[:used], t_pre[:used], commit=True)
        steps_in = np.arange(used)
        before = np.searchsorted([s[0] for s in strikes], steps_in, side="left")
        if restarts:
            cycle_of[k:k + used] = cycle + before
        touchdowns += [(k + r, i) for r, i in strikes if r < used]
        if restarts:
            cycle += sum(1 for r, _ in strikes if r < used)
            if driven and strikes and strikes[0][0] < used:
                k_start = k + used
        if bad is not None:
            status, divergence = "diverged", bad
            k += used
            break
        k += used
    line(k, k, "steps" if status == "completed" else "steps, then diverged")
    if not restarts and cycles > 1:  # the plan's clock: the state ending a cycle belongs to it
        ks = np.arange(K + 1)
        cycle_of = np.minimum(np.maximum(ks - 1, 0), max(plan_steps - 1, 0)) // cycle_steps
    if restarts:
        cycle_of[K] = cycle
    # diverged: the states up to the diverging step's own, and that step's outputs
    n_states, n_steps = (K + 1, K) if status == "completed" else (k, k)
    nq, nv = m.nq, m.nv
    t, qpos, qvel = (states[:n_states, 0], states[:n_states, 1:1 + nq],
                     states[:n_states, 1 + nq:1 + nq + nv])
    nb = len(sens.poses)
    xpos = np.empty((n_states, nb, 3))
    xquat = np.empty((n_states, nb, 4))
    m_rows = min(n_steps, n_states)
    xpos[:m_rows] = sensordata[:m_rows, sens.poses[:, :3]]
    xquat[:m_rows] = sensordata[:m_rows, sens.poses[:, 3:]]
    if status == "completed":
        mujoco.mj_setState(m, d, states[K], FULL)
        mujoco.mj_forward(m, d)
        bodies = list(tmap.bodies.values())
        xpos[K], xquat[K] = d.xpos[bodies], d.xquat[bodies]
    counts = sensordata[:n_steps, sens.contacts].sum(axis=1).round().astype(np.int64)
    power = np.maximum(sensordata[:n_steps, sens.actuators[:, 0]] *
                       sensordata[:n_steps, sens.actuators[:, 1]], 0).sum(axis=1)
    c_pos, c_force, c_geoms = np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2), np.int64)
    if contacts:
        counts, c_pos, c_force, c_geoms = _contacts(m, states, ctrl, inputs, n_steps, sens)
    xfrc_bodies = list(disturbances.xfrc)
    body_names = {b: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in xfrc_bodies}
    events = list(disturbances.events)
    if divergence:
        events.append((divergence["time_s"], "ERROR", f"diverged: {divergence['cause']}"))
    trace = Trace(
        t=t.copy(), qpos=qpos.copy(), qvel=qvel.copy(),
        ctrl_cmd=ctrl_cmd[:n_steps], ctrl=ctrl[:n_steps], u_plan=u_plan[:n_steps],
        xpos=xpos, xquat=xquat, contact_counts=counts,
        contact_pos=c_pos, contact_force=c_force, contact_geoms=c_geoms,
        xfrc={body_names[b]: disturbances.xfrc[b][:n_steps] for b in xfrc_bodies},
        qfrc=disturbances.qfrc[:n_steps], actuator_power=power, status=status,
        divergence=divergence,
        events=sorted(events), timestep=dt, steps_per_interval=spi, plan_steps=plan_steps,
        node_steps=nodes,
        cycle=cycle_of[:n_states], touchdowns=[(s, i) for s, i in touchdowns if s < n_steps],
        disturbance_report={"parameters": tw.spec_changes, "initial": initial,
                            "pushes": disturbances.pushes})
    return trace, tw


class _Inputs:
    """The per-step inputs rollout applies: ctrl, generalized-force noise and, with pushes, the
    applied body wrenches (in mjtState order)."""

    def __init__(self, m: mujoco.MjModel, disturbances: Disturbances, K: int):
        self.spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED
        self.qfrc = disturbances.qfrc
        self.xfrc = None
        if disturbances.xfrc:
            self.spec |= mujoco.mjtState.mjSTATE_XFRC_APPLIED
            self.xfrc = np.zeros((K, m.nbody, 6))
            for b, rows in disturbances.xfrc.items():
                self.xfrc[:, b] = rows

    def rows(self, ctrl: np.ndarray, k0: int, k1: int) -> np.ndarray:
        parts = [ctrl[k0:k1], self.qfrc[k0:k1]]
        if self.xfrc is not None:
            parts.append(self.xfrc[k0:k1].reshape(k1 - k0, -1))
        return np.hstack(parts)


class _Airborne:
    """Since when each phase-reset geom has been in the air (None while it touches), carried
    from chunk to chunk; a touchdown after more than ``airborne_s`` in the air is a strike.
    At the start every geom counts as airborne since t = 0."""

    def __init__(self, n: int, airborne_s: float):
        self.since: list[float | None] = [0.0] * n
        self.airborne_s = airborne_s

    def scan(self, touching: np.ndarray, t: np.ndarray, commit: bool) -> list[tuple[int, int]]:
        """(row, geom) of the strikes in rows of ``touching`` (rows × geoms, pre-step times
        ``t``), in row order; ``commit`` carries the state past the last row."""
        out = []
        since = list(self.since)
        for i in range(touching.shape[1]):
            a = touching[:, i]
            if not len(a):
                continue
            prev = np.concatenate([[self.since[i] is None], a[:-1]])
            down = np.flatnonzero(a & ~prev)
            lift = np.flatnonzero(~a & prev)
            before = np.searchsorted(lift, down) - 1
            for r, j in zip(down, before, strict=True):
                start = t[lift[j]] if j >= 0 else self.since[i]
                if t[r] - start > self.airborne_s:
                    out.append((int(r), i))
            since[i] = None if a[-1] else (float(t[lift[-1]]) if len(lift) else self.since[i])
        if commit:
            self.since = since
        return sorted(out)


def _diverged(m: mujoco.MjModel, d: mujoco.MjData, S: np.ndarray, k: int) -> dict | None:
    """The first step of a chunk (its states ``S``, starting at step ``k``) that raised a
    MuJoCo warning (rollout repeats the last state after it; its counters are in ``d``) or
    left a non-finite state or a runaway speed."""
    nq, nv = m.nq, m.nv
    w = d.warning.number
    qv = S[:, 1:1 + nq + nv]
    if not w.any() and np.isfinite(qv).all() and np.abs(qv[:, nq:]).max(initial=0.0) \
            <= RUNAWAY_SPEED:
        return None
    found = []
    if w.any():
        t = S[:, 0]
        stuck = np.flatnonzero(t[1:] <= t[:-1])
        i = int(np.flatnonzero(w)[0])
        found.append((int(stuck[0]) if len(stuck) else len(S) - 1,
                      f"MuJoCo warning {mujoco.mjtWarning(i).name}", int(d.warning[i].lastinfo)))
    for name, a in (("qpos", S[:, 1:1 + nq]), ("qvel", S[:, 1 + nq:1 + nq + nv])):
        bad = ~np.isfinite(a)
        rows = np.flatnonzero(bad.any(axis=1))
        if len(rows):
            found.append((int(rows[0]), f"non-finite {name}", int(np.flatnonzero(bad[rows[0]])[0])))
    v = np.abs(np.nan_to_num(S[:, 1 + nq:1 + nq + nv], nan=0.0, posinf=0.0, neginf=0.0))
    rows = np.flatnonzero(v.max(axis=1, initial=0.0) > RUNAWAY_SPEED)
    if len(rows):
        r = int(rows[0])
        i = int(np.argmax(v[r]))
        found.append((r, f"runaway speed {S[r, 1 + nq + i]:.3g} at DOF {i}", i))
    if not found:
        return None
    r, cause, index = min(found, key=lambda f: f[0])
    return {"step": k + r, "time_s": float(S[r, 0]), "cause": cause, "index": index}


def _contacts(m: mujoco.MjModel, states: np.ndarray, ctrl: np.ndarray, inputs: _Inputs,
              n_steps: int, sens: Sensors) -> tuple:
    """Every step's contacts of the sensed geoms, recomputed at its state and inputs: per-step
    counts, positions, forces (world frame, on geom2 from geom1; zero for a contact in the gap
    band, which has no constraint) and geom pairs."""
    d = mujoco.MjData(m)
    sensed = set(sens.contact_geoms.tolist())
    counts = np.zeros(n_steps, dtype=np.int64)
    pos, force, geoms = [], [], []
    for k in range(n_steps):
        mujoco.mj_setState(m, d, states[k], FULL)
        d.ctrl[:] = ctrl[k]
        d.qfrc_applied[:] = inputs.qfrc[k]
        if inputs.xfrc is not None:
            d.xfrc_applied[:] = inputs.xfrc[k]
        mujoco.mj_forward(m, d)
        n = 0
        for i in range(d.ncon):
            c = d.contact[i]
            if c.geom[0] not in sensed and c.geom[1] not in sensed:
                continue
            pos.append(np.array(c.pos))
            force.append(contact_force_world(m, d, i) if c.efc_address >= 0 else np.zeros(3))
            geoms.append(np.array(c.geom))
            n += 1
        counts[k] = n
    return (counts, np.array(pos).reshape(-1, 3), np.array(force).reshape(-1, 3),
            np.array(geoms, dtype=np.int64).reshape(-1, 2))


def plan_states_of(trace: Trace, system, plan, tmap: TwinMap, rows=None) -> np.ndarray:
    """The simulated states in the plan's coordinates (K+1 × nx, or at ``rows``), relabelled per
    cycle of a repeated plan (the state at a boundary belongs to the cycle it ends)."""
    spec = system.twin(plan.rotation)
    rows = np.arange(len(trace.t)) if rows is None else np.asarray(rows, dtype=np.int64)
    cyc = trace.cycle if trace.cycle is not None else np.zeros(len(trace.t), dtype=np.int64)
    return np.array([spec.state_of_joints(tmap.state_values(trace.qpos[k], trace.qvel[k]),
                                          int(cyc[k])) for k in rows]).reshape(len(rows), -1)
