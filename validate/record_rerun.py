"""Rerun recording of a replay: ``view.rrd`` with plan beside simulation (docs/validation.md).

Entities: ``world/plan/<body>`` (the planned motion, drawn as a translucent ghost) and
``world/sim/<body>`` (the twin), their geometry logged once in body coordinates; contact-force
arrows at ``world/sim/contacts``; ``plots/<quantity>/{plan,sim}`` for every state, control and
the total contact normal force (the plan's where it plans contact forces, ``contact_forces``),
``plots/contact_force/<geom>/sim`` for each foot of a gait; ``plots/errors/<signal>`` the
twin's error signals at the plan's nodes, and for a gait ``plots/heel_strike_error/<state>``,
a point per heel strike. A repeated plan is drawn on the twin's clock, restarted at the first
state of every cycle the twin began (``validate.cycles``), its ghost standing on the twin's
footholds. The 3-D view's origin is the tracked body (a walker's trunk, else the first), so
the eye follows it;
for each spring tendon, ``plots/springs/<tendon>/{plan,sim}`` its deflection and
``plots/coupled/<tendon>/<joint>`` the angles of the joints it couples (a motor against its
link); an ``events`` text log (disturbances, contact changes, the plan's phases per cycle,
divergence). Timeline ``sim_time``. Everything is sent with ``send_columns`` after the replay,
with an embedded blueprint, and the stream is disconnected so the file is complete; it is
written as ``view.rrd.partial`` and renamed.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

# The SDK's Rust side logs to stderr (e.g. "Dropping data in MemorySink" when a signal ends a
# run mid-recording); keep that to errors so a failure stays one line. Set before importing.
os.environ.setdefault("RUST_LOG", "error")

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from planner import interrupt
from planner.errors import OutputError
from validate.contacts import normal_force_on, planned_normal_force
from validate.conventions import xyzw

PLAN_COLOR = [80, 160, 255, 90]
SIM_COLOR = [230, 120, 40, 255]
FORCE_SCALE = 0.01  # m per N, as in the MCAP arrows
VIEW_PERIOD = 0.001  # s, chosen: the twin's motion is drawn at ≤ 1 kHz, finer than any frame
# rate and any feature of the plots (the MCAP keeps every step)


def _geometry(rec, m: mujoco.MjModel, body: int, path: str, color) -> None:
    for g in np.flatnonzero(m.geom_bodyid == body):
        kind = mujoco.mjtGeom(m.geom_type[g])
        size, pos = m.geom_size[g], m.geom_pos[g]
        q = m.geom_quat[g]
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, q)
        R = R.reshape(3, 3)
        entity = f"{path}/geom{g}"
        if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            arch = rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], centers=[pos], colors=[color],
                                   fill_mode="solid")
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            arch = rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]],
                                 translations=[pos - R[:, 2] * size[1]],
                                 quaternions=[xyzw(q)], colors=[color])
        elif kind == mujoco.mjtGeom.mjGEOM_BOX:
            arch = rr.Boxes3D(half_sizes=[size], centers=[pos], quaternions=[xyzw(q)],
                              colors=[color], fill_mode="solid")
        elif kind == mujoco.mjtGeom.mjGEOM_PLANE:  # a thin slab, at most 3 m each way
            half = [min(size[0] or 3.0, 3.0), min(size[1] or 3.0, 3.0), 0.001]
            arch = rr.Boxes3D(half_sizes=[half], centers=[pos - R[:, 2] * 0.001],
                              quaternions=[xyzw(q)], colors=[color], fill_mode="solid")
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            arch = rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[pos],
                                  quaternions=[xyzw(q)], colors=[color])
        else:
            continue
        rec.log(entity, arch, static=True)


def _scalars(rec, entity: str, t, values) -> None:
    values = np.asarray(values, dtype=float)
    keep = np.isfinite(values)
    if not keep.any():
        return
    rec.send_columns(entity, indexes=[rr.TimeColumn("sim_time", duration=np.asarray(t)[keep])],
                     columns=rr.Scalars.columns(scalars=values[keep]))


def springs(m: mujoco.MjModel) -> list[tuple[str, int, list[int]]]:
    """(name, id, joint ids) of each tendon with a spring; joint ids where it is fixed."""
    out = []
    for t in range(m.ntendon):
        if m.tendon_stiffness[t] > 0:
            adr, num = m.tendon_adr[t], m.tendon_num[t]
            joints = [int(m.wrap_objid[adr + i]) for i in range(num)
                      if m.wrap_type[adr + i] == mujoco.mjtWrap.mjWRAP_JOINT]
            out.append((mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_TENDON, t) or f"tendon {t}",
                        t, joints))
    return out


def deflections(m: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """(rows, n springs) each spring tendon's stretch outside its dead band at each qpos."""
    d = mujoco.MjData(m)
    ids = [t for _, t, _ in springs(m)]
    lo, hi = m.tendon_lengthspring[ids, 0], m.tendon_lengthspring[ids, 1]
    out = np.zeros((len(qpos), len(ids)))
    for k, q in enumerate(qpos):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_tendon(m, d)
        L = d.ten_length[ids]
        out[k] = np.maximum(L - hi, 0) + np.minimum(L - lo, 0)
    return out


def eye(m: mujoco.MjModel, body: int) -> rrb.EyeControls3D:
    """The eye of a 3-D view whose origin is ``body`` (so the eye moves with it): from its
    side (−y), framing the system's size, the largest distance of a moving geom's bounding
    sphere from the body at ``qpos0``."""
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    moving = np.flatnonzero(m.geom_bodyid != 0)
    size = max(float(np.max(np.linalg.norm(d.geom_xpos[moving] - d.xpos[body], axis=1)
                            + m.geom_rbound[moving])) if len(moving) else 1.0, 0.1)
    return rrb.EyeControls3D(position=size * np.array([0.5, -2.4, 0.6]),
                             look_target=[0.0, 0.0, 0.0], eye_up=[0, 0, 1])


def blueprint(state_names, control_names, feet=(), spring_names=(), coupled=(),
              errors=(), strikes=False, eye_controls=None, tracked=None) -> rrb.Blueprint:
    plots = [rrb.TimeSeriesView(name=n, origin=f"/plots/{n}") for n in state_names]
    controls = [rrb.TimeSeriesView(name=n, origin=f"/plots/{n}") for n in control_names]
    forces = [rrb.TimeSeriesView(name=f"{g} normal force", origin=f"/plots/contact_force/{g}")
              for g in feet]
    tabs = []
    if errors or strikes:
        tabs.append(rrb.Grid(*[rrb.TimeSeriesView(name=f"error: {n}", origin=f"/plots/errors/{n}")
                               for n in errors],
                             *([rrb.TimeSeriesView(name="heel-strike error per step",
                                                   origin="/plots/heel_strike_error")]
                               if strikes else []), name="errors"))
    if spring_names:
        tabs.append(rrb.Grid(*[rrb.TimeSeriesView(name=f"{n} deflection",
                                                  origin=f"/plots/springs/{n}")
                               for n in spring_names],
                             *[rrb.TimeSeriesView(name=f"{n}: joints", origin=f"/plots/coupled/{n}")
                               for n in coupled], name="springs"))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="plan (ghost) and twin", origin=tracked or "/world",
                                  contents="/world/**", eye_controls=eye_controls),
                rrb.TextLogView(name="events", origin="/events"),
                row_shares=[4, 1]),
            rrb.Tabs(
                rrb.Grid(*plots, name="states"),
                rrb.Grid(*controls, rrb.TimeSeriesView(name="contact force",
                                                       origin="/plots/contact_normal_force"),
                         *forces, name="controls and contacts"), *tabs),
            column_shares=[3, 2]),
        rrb.TimePanel(state="collapsed"), collapse_panels=True)


def write(path: Path, m: mujoco.MjModel, body_ids: dict, plan, track: dict, trace,
          X_sim: np.ndarray, events: list, run_name: str, feet=(), signals=None,
          strikes=None, tracked: str | None = None) -> Path:
    """Write the recording to ``path`` (via ``.partial``). ``track``: the plan on the twin's
    clock (``t``, ``states``, ``t_controls``, ``controls``, the ghost's ``xpos``/``xquat`` and
    ``qpos`` at the nodes); ``feet``: the geoms whose normal forces are plotted one by one;
    ``signals``: error signal name → (times, values); ``strikes``: (times, per-state errors,
    state names) of a gait's heel strikes; ``tracked``: the body the eye follows."""
    path = Path(path)
    partial = path.with_name(path.name + ".partial")
    # The SDK reports a logging mistake (and an exception raised inside its calls, such as a
    # signal's) as a RerunWarning instead of raising: catch them and decide afterwards.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", rr.error_utils.RerunWarning)
        try:
            _log_all(partial, m, body_ids, plan, track, trace, X_sim, events, run_name,
                     feet, signals or {}, strikes, tracked)
        except RuntimeError as e:  # the SDK's file writer failed (a full disk, a lost file)
            raise OutputError(f"{partial}: cannot write the Rerun recording "
                              f"({' '.join(str(e).split())}{_disk_hint(partial)})") from None
    interrupt.check()
    if caught:
        raise OutputError(f"{path}: the Rerun recording is incomplete "
                          f"({' '.join(str(caught[0].message).split())})")
    try:
        os.replace(partial, path)
    except OSError as e:
        raise OutputError(f"{path}: cannot publish ({e})") from None
    return path


def _log_springs(rec, m, spring, track, trace, every) -> None:
    """Each spring's deflection, planned and simulated, and the joints it couples (sim)."""
    for who, t, qpos in (("plan", track["t"], track["qpos"]),
                         ("sim", trace.t[every], trace.qpos[every])):
        D = deflections(m, qpos)
        for i, (name, _, _) in enumerate(spring):
            color = PLAN_COLOR[:3] if who == "plan" else SIM_COLOR[:3]
            rec.log(f"plots/springs/{name}/{who}", rr.SeriesLines(colors=[color], names=[who]),
                    static=True)
            _scalars(rec, f"plots/springs/{name}/{who}", t, D[:, i])
    for name, _, joints in spring:
        for i, j in enumerate(joints):
            jname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
            rec.log(f"plots/coupled/{name}/{jname}", rr.SeriesLines(
                colors=[[230, 120, 40] if i == 0 else [60, 60, 60]], names=[jname]),
                static=True)
            _scalars(rec, f"plots/coupled/{name}/{jname}", trace.t[every],
                     trace.qpos[every, m.jnt_qposadr[j]])


def _disk_hint(path: Path) -> str:
    """"; no space left on device" when the file's filesystem is full."""
    try:
        st = os.statvfs(path.parent)
    except OSError:
        return ""
    return "; no space left on device" if st.f_bavail * st.f_frsize < (1 << 20) else ""


def _log_all(partial: Path, m, body_ids, plan, track, trace, X_sim, events,
             run_name, feet, signals, strikes, tracked) -> None:
    spring = springs(m)
    coupled = [n for n, _, joints in spring if joints]
    tracked = tracked if tracked in body_ids else next(iter(body_ids))
    bp = blueprint(plan.state_names, plan.control_names, feet, [n for n, _, _ in spring],
                   coupled, list(signals), strikes is not None,
                   eye(m, body_ids[tracked]), f"/world/sim/{tracked}")
    with interrupt.deferred():  # a stream half built by a signal breaks in its destructor
        rec = rr.RecordingStream("twinplan", recording_id=run_name)
    try:
        with interrupt.deferred():
            rec.save(str(partial), default_blueprint=bp)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        _geometry(rec, m, 0, "world/terrain", [200, 200, 190, 255])
        for who, color in (("plan", PLAN_COLOR), ("sim", SIM_COLOR)):
            for name, b in body_ids.items():
                _geometry(rec, m, b, f"world/{who}/{name}", color)
        K = len(trace.contact_counts)
        stride = max(round(VIEW_PERIOD / trace.timestep), 1) if trace.timestep else 1
        every = np.arange(0, len(trace.t), stride)
        for i, name in enumerate(body_ids):
            for who, t, xpos, xquat in (("plan", track["t"], track["xpos"], track["xquat"]),
                                        ("sim", trace.t[every], trace.xpos[every],
                                         trace.xquat[every])):
                rec.send_columns(
                    f"world/{who}/{name}",
                    indexes=[rr.TimeColumn("sim_time", duration=np.asarray(t))],
                    columns=rr.Transform3D.columns(translation=xpos[:, i],
                                                   quaternion=xyzw(xquat[:, i])))
        steps = every[every < K]
        steps_t = trace.t[steps]
        step_of = np.repeat(np.arange(K), trace.contact_counts)
        shown = step_of % stride == 0
        if shown.any():
            rec.send_columns(
                "world/sim/contacts", indexes=[rr.TimeColumn("sim_time", duration=steps_t)],
                columns=rr.Arrows3D.columns(origins=trace.contact_pos[shown],
                                            vectors=trace.contact_force[shown] * FORCE_SCALE)
                .partition(trace.contact_counts[steps]))
        for who, color in (("plan", PLAN_COLOR[:3]), ("sim", SIM_COLOR[:3])):
            for name in (*plan.state_names, *plan.control_names, "contact_normal_force"):
                rec.log(f"plots/{name}/{who}", rr.SeriesLines(colors=[color], names=[who]),
                        static=True)
        for i, name in enumerate(plan.state_names):
            _scalars(rec, f"plots/{name}/plan", track["t"], track["states"][:, i])
            _scalars(rec, f"plots/{name}/sim", trace.t[every], X_sim[every, i])
        for i, name in enumerate(plan.control_names):
            _scalars(rec, f"plots/{name}/plan", track["t_controls"], track["controls"][:, i])
            _scalars(rec, f"plots/{name}/sim", steps_t, trace.u_plan[steps, i])
        for name, (t, values) in signals.items():
            rec.log(f"plots/errors/{name}", rr.SeriesLines(colors=[SIM_COLOR[:3]],
                                                           names=[name]), static=True)
            _scalars(rec, f"plots/errors/{name}", t, values)
        if strikes is not None:
            times, errors, names = strikes
            for j, name in enumerate(names):
                entity = f"plots/heel_strike_error/{name}"
                rec.log(entity, rr.SeriesPoints(names=[f"|twin − plan| {name}"],
                                                markers=["circle"]), static=True)
                _scalars(rec, entity, times, np.asarray(errors, dtype=float).reshape(
                    len(times), -1)[:, j])
        normal = np.bincount(step_of, weights=trace.contact_force[:, 2], minlength=K)
        _scalars(rec, "plots/contact_normal_force/sim", steps_t, normal[steps])
        planned = plan.extra.get("contact_forces")
        if planned:
            normal_plan = np.sum([c["normal"] for c in planned.values()], axis=0)
            _scalars(rec, "plots/contact_normal_force/plan", track["t_controls"],
                     np.tile(normal_plan, len(track["t_controls"]) // len(normal_plan)))
        for g in feet:
            rec.log(f"plots/contact_force/{g}/sim", rr.SeriesLines(colors=[SIM_COLOR[:3]],
                                                                   names=["sim"]), static=True)
            _scalars(rec, f"plots/contact_force/{g}/sim", steps_t,
                     normal_force_on(trace, m.geom(g).id)[steps])
            own = planned_normal_force(plan, g)
            if own is not None:
                rec.log(f"plots/contact_force/{g}/plan",
                        rr.SeriesLines(colors=[PLAN_COLOR[:3]], names=["plan"]), static=True)
                _scalars(rec, f"plots/contact_force/{g}/plan", track["t_controls"],
                         np.tile(own, len(track["t_controls"]) // len(own)))
        if spring:
            _log_springs(rec, m, spring, track, trace, every)
        if events:
            times, levels, texts = zip(*events, strict=True)
            rec.send_columns("events", indexes=[rr.TimeColumn("sim_time", duration=times)],
                             columns=rr.TextLog.columns(text=list(texts), level=list(levels)))
        rec.flush()
    finally:
        rec.disconnect()
