"""MCAP recording of a replay, plan and simulation in one file (docs/validation.md).

Protobuf throughout: Foxglove's well-known schemas where one fits (``foxglove.FrameTransforms``
for bodies, ``foxglove.SceneUpdate`` for contact-force arrows, ``foxglove.Log`` for events) and
project schemas for numbers (``twinplan.State``: the state in the plan's coordinates plus
MuJoCo's qpos/qvel; ``twinplan.Control``; ``twinplan.Disturbance``; ``twinplan.Metrics``).
``log_time`` is simulation time in ns from 0. A metadata record ``run`` holds the resolved
config, scenario, seeds and versions; ``names`` the state, control and MuJoCo coordinate names.

The file is written as ``<name>.partial`` in time order and the chunk in progress is flushed at
every simulated second, so a killed recorder loses at most one second; ``recover`` rescues the
complete chunks of a truncated file, ``summarize`` describes a file.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from google.protobuf import descriptor_pb2, descriptor_pool
from google.protobuf.message_factory import GetMessageClass
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

from planner.errors import ConfigError, OutputError
from validate import progress
from validate.conventions import xyzw

LIBRARY = "twinplan"  # fixed, so files are reproducible
CHUNK_SIZE = 1 << 18
ARROW_SCALE = 0.01  # m per N: a 50 N wheel load draws as a 0.5 m arrow


def _project_messages():
    F = descriptor_pb2.FieldDescriptorProto
    fdp = descriptor_pb2.FileDescriptorProto(name="twinplan/messages.proto", package="twinplan",
                                             syntax="proto3")

    def message(name, fields):
        msg = fdp.message_type.add(name=name)
        for i, (fname, ftype, repeated) in enumerate(fields, 1):
            msg.field.add(name=fname, number=i, type=ftype,
                          label=F.LABEL_REPEATED if repeated else F.LABEL_OPTIONAL)

    D, S, I = F.TYPE_DOUBLE, F.TYPE_STRING, F.TYPE_INT32
    message("State", [("t", D, False), ("x", D, True), ("qpos", D, True), ("qvel", D, True),
                      ("ncon", I, False)])
    message("Control", [("t", D, False), ("u", D, True), ("ctrl", D, True),
                        ("ctrl_commanded", D, True)])
    message("Disturbance", [("t", D, False), ("bodies", S, True), ("xfrc", D, True),
                            ("qfrc", D, True)])
    message("Metrics", [("names", S, True), ("values", D, True)])
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fdp)
    return {n: GetMessageClass(pool.FindMessageTypeByName(f"twinplan.{n}"))
            for n in ("State", "Control", "Disturbance", "Metrics")}


MSG = _project_messages()
TOPICS = {
    "/plan/state": MSG["State"], "/plan/control": MSG["Control"], "/plan/tf": FrameTransforms,
    "/sim/state": MSG["State"], "/sim/control": MSG["Control"], "/sim/tf": FrameTransforms,
    "/sim/contacts": SceneUpdate, "/sim/disturbance": MSG["Disturbance"], "/events": Log,
    "/metrics": MSG["Metrics"],
}


HASHED = ("/sim/state",)  # the stream whose SHA-256 (log times and bytes) proves determinism


def ns(t: float) -> int:
    return round(t * 1e9)


def _stamp(msg, t: float) -> None:
    msg.FromNanoseconds(ns(t))


def publish_file(path: Path) -> None:
    """Give a complete file written under ``<path>.partial`` its final name."""
    path = Path(path)
    os.replace(path.with_name(path.name + ".partial"), path)


class Recorder:
    """An MCAP file being written under ``path.partial``; ``close`` publishes it."""

    def __init__(self, path: Path, metadata: dict):
        self.path = Path(path)
        self.partial = self.path.with_name(self.path.name + ".partial")
        try:
            self.f = self.partial.open("xb")
        except OSError as e:
            raise OutputError(f"{self.partial}: cannot create ({e})") from None
        self.w = Writer(self.f, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        self.w.start(profile="", library=LIBRARY)
        self.channels = {}
        for topic, cls in TOPICS.items():
            sid = self.w.register_schema(cls.DESCRIPTOR.full_name, SchemaEncoding.Protobuf,
                                         build_file_descriptor_set(cls).SerializeToString())
            self.channels[topic] = self.w.register_channel(topic, MessageEncoding.Protobuf, sid)
        for name, record in metadata.items():
            self.w.add_metadata(name, {k: v if isinstance(v, str) else json.dumps(v)
                                       for k, v in record.items()})
        self.sequence = 0
        self.counts = {t: 0 for t in TOPICS}
        self.hashes = {t: hashlib.sha256() for t in HASHED}

    def add(self, topic: str, t: float, msg) -> None:
        self.sequence += 1
        self.counts[topic] += 1
        stamp = ns(t)
        data = msg.SerializeToString()
        if topic in self.hashes:
            self.hashes[topic].update(stamp.to_bytes(8, "little") + data)
        self.w.add_message(self.channels[topic], log_time=stamp, publish_time=stamp,
                           sequence=self.sequence, data=data)

    def flush(self) -> None:
        self.w.flush()
        self.f.flush()

    def close(self, publish: bool = True) -> Path:
        self.w.finish()
        self.f.flush()
        os.fsync(self.f.fileno())
        self.f.close()
        if publish:
            os.replace(self.partial, self.path)
        return self.path

    def abandon(self) -> None:
        """Finish the file under its ``.partial`` name (readable, never published)."""
        try:
            self.w.finish()
        except OSError:
            pass  # the write that failed fails again; the file stays a .partial
        finally:
            with contextlib.suppress(OSError):
                self.f.close()


def _transforms(t: float, names, xpos, xquat) -> FrameTransforms:
    msg = FrameTransforms()
    q = xyzw(xquat)
    for b, name in enumerate(names):
        tf = msg.transforms.add()
        _stamp(tf.timestamp, t)
        tf.parent_frame_id, tf.child_frame_id = "world", name
        tf.translation.x, tf.translation.y, tf.translation.z = map(float, xpos[b])
        (tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w) = map(float, q[b])
    return msg


def _arrow_orientation(v) -> np.ndarray:
    """(x, y, z, w) of the rotation turning +x onto v (Foxglove arrows point along +x)."""
    u = np.asarray(v, dtype=float) / max(np.linalg.norm(v), 1e-12)
    if u[0] < -1 + 1e-12:
        return np.array([0.0, 0.0, 1.0, 0.0])
    q = np.array([0.0, -u[2], u[1], 1.0 + u[0]])
    return q / np.linalg.norm(q)


def _contacts(t: float, pos, force) -> SceneUpdate:
    msg = SceneUpdate()
    e = msg.entities.add()
    _stamp(e.timestamp, t)
    e.frame_id, e.id = "world", "contacts"
    for p, f in zip(pos, force, strict=True):
        a = e.arrows.add()
        a.pose.position.x, a.pose.position.y, a.pose.position.z = map(float, p)
        o = _arrow_orientation(f)
        a.pose.orientation.x, a.pose.orientation.y, a.pose.orientation.z, \
            a.pose.orientation.w = map(float, o)
        a.shaft_length = float(np.linalg.norm(f)) * ARROW_SCALE
        a.shaft_diameter, a.head_length, a.head_diameter = 0.01, 0.03, 0.03
        a.color.r, a.color.g, a.color.b, a.color.a = 1.0, 0.2, 0.1, 1.0
    return msg


_LEVEL = {"INFO": Log.Level.INFO, "WARN": Log.Level.WARNING, "ERROR": Log.Level.ERROR}


def write(path: Path, metadata: dict, plan, plan_view: dict, trace, X_sim, body_names,
          metrics: dict | None, publish: bool = True) -> Recorder:
    """Write plan and simulation into ``path`` (published on success; with ``publish`` false
    left complete under its ``.partial`` name, for ``publish_file`` once the caller has
    recorded it) and return the recorder (for its counts). ``plan_view`` holds the plan's
    qpos/qvel and body poses at its nodes."""
    rec = Recorder(path, metadata)
    try:
        _write_all(rec, plan, plan_view, trace, X_sim, body_names, metrics)
        rec.close(publish)
    except OSError as e:
        rec.abandon()
        raise OutputError(f"{rec.partial}: cannot write ({e.strerror or e})") from None
    except BaseException:
        rec.abandon()
        raise
    return rec


def _write_all(rec: Recorder, plan, pv: dict, trace, X_sim, body_names, metrics) -> None:
    State, Control, Disturbance = MSG["State"], MSG["Control"], MSG["Disturbance"]
    plan_items = []  # (t, order, topic, msg) merged in time order with the simulation
    for i, t in enumerate(plan.t):
        plan_items.append((t, 0, "/plan/state", State(t=t, x=plan.states[i], qpos=pv["qpos"][i],
                                                      qvel=pv["qvel"][i])))
        plan_items.append((t, 1, "/plan/tf", _transforms(t, body_names, pv["xpos"][i],
                                                         pv["xquat"][i])))
        if i < len(plan.controls):
            plan_items.append((t, 2, "/plan/control", Control(t=t, u=plan.controls[i],
                                                              ctrl_commanded=pv["ctrl"][i])))
    for t, level, text in trace.events:
        log = Log(level=_LEVEL.get(level, Log.Level.INFO), message=text, name="replay")
        _stamp(log.timestamp, t)
        plan_items.append((t, 3, "/events", log))
    plan_items.sort(key=lambda item: (item[0], item[1]))
    j = 0
    offsets = np.concatenate([[0], np.cumsum(trace.contact_counts)])
    bodies = list(trace.xfrc)
    next_flush = 1.0
    line = progress.steps("recording")
    for k in range(len(trace.t)):
        t = float(trace.t[k])
        while j < len(plan_items) and plan_items[j][0] <= t + 1e-12:
            rec.add(plan_items[j][2], plan_items[j][0], plan_items[j][3])
            j += 1
        rec.add("/sim/state", t, State(t=t, x=X_sim[k], qpos=trace.qpos[k], qvel=trace.qvel[k],
                                       ncon=int(trace.contact_counts[k])
                                       if k < len(trace.contact_counts) else 0))
        rec.add("/sim/tf", t, _transforms(t, body_names, trace.xpos[k], trace.xquat[k]))
        if k < len(trace.ctrl):
            u = trace.u_plan[k]
            rec.add("/sim/control", t, Control(t=t, u=u[np.isfinite(u)], ctrl=trace.ctrl[k],
                                               ctrl_commanded=trace.ctrl_cmd[k]))
            a, b = offsets[k], offsets[k + 1]
            rec.add("/sim/contacts", t, _contacts(t, trace.contact_pos[a:b],
                                                  trace.contact_force[a:b]))
            xf = [trace.xfrc[name][k] for name in bodies]
            if any(r.any() for r in xf) or trace.qfrc[k].any():
                rec.add("/sim/disturbance", t, Disturbance(
                    t=t, bodies=bodies, xfrc=np.concatenate(xf) if xf else [],
                    qfrc=trace.qfrc[k]))
        if t >= next_flush:
            rec.flush()
            next_flush += 1.0
            line(k, len(trace.t), "steps")
    line(len(trace.t), len(trace.t), "steps")
    for item in plan_items[j:]:
        rec.add(item[2], item[0], item[3])
    if metrics:
        flat = _flatten(metrics)
        rec.add("/metrics", float(trace.t[-1]), MSG["Metrics"](names=list(flat),
                                                               values=list(flat.values())))


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        elif isinstance(v, bool) or (isinstance(v, int | float) and v is not None):
            out[key] = float(v)
    return out


# -- reading ---------------------------------------------------------------------------------

def summarize(path: str | Path) -> dict:
    """Topics (schema, count), time span and metadata of an MCAP file; a truncated file is
    read linearly and reported as incomplete."""
    from mcap.reader import make_reader

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such file")
    try:
        with path.open("rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None:
                raise ValueError("no summary")
            topics = {}
            for cid, ch in summary.channels.items():
                schema = summary.schemas.get(ch.schema_id)
                topics[ch.topic] = {"schema": schema.name if schema else "",
                                    "messages": summary.statistics.channel_message_counts.get(
                                        cid, 0)}
            meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            st = summary.statistics
            return {"file": str(path), "complete": True, "messages": st.message_count,
                    "start_s": st.message_start_time / 1e9, "end_s": st.message_end_time / 1e9,
                    "topics": topics, "metadata": meta}
    except OSError as e:
        raise OutputError(f"{path}: cannot read ({e})") from None
    except Exception:
        pass
    topics, meta, times, n = {}, {}, [], 0
    schemas, channels = {}, {}
    try:
        with path.open("rb") as f:
            for rec in _records(f):
                kind = type(rec).__name__
                if kind == "Schema":
                    schemas[rec.id] = rec.name
                elif kind == "Channel":
                    channels[rec.id] = rec.topic
                    topics.setdefault(rec.topic, {"schema": schemas.get(rec.schema_id, ""),
                                                  "messages": 0})
                elif kind == "Message":
                    topics[channels[rec.channel_id]]["messages"] += 1
                    times.append(rec.log_time)
                    n += 1
                elif kind == "Metadata":
                    meta[rec.name] = dict(rec.metadata)
    except OSError as e:
        raise OutputError(f"{path}: cannot read ({e})") from None
    if not n and not topics:
        raise ConfigError(f"{path}: not an MCAP file, or nothing in it is readable")
    return {"file": str(path), "complete": False, "messages": n,
            "start_s": min(times) / 1e9 if times else None,
            "end_s": max(times) / 1e9 if times else None, "topics": topics, "metadata": meta}


def _records(f):
    """Every record of a file read linearly (chunks opened), stopping quietly at a cut or a
    damaged record."""
    from mcap.stream_reader import StreamReader

    try:
        yield from StreamReader(f, skip_magic=False, emit_chunks=False,
                                validate_crcs=True).records
    except Exception:
        return


def recover(src: str | Path, dst: str | Path) -> dict:
    """Copy every readable record of ``src`` (complete chunks of a truncated file) into a new,
    indexed ``dst``; returns counts. ``dst`` is written under a fresh hidden name beside it
    and renamed when complete; ``src`` is only ever read, whatever ``dst`` is."""
    from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    src, dst = Path(src), Path(dst)
    if not src.is_file():
        raise ConfigError(f"{src}: no such file")
    if dst.exists() and os.path.samefile(dst, src):
        raise OutputError(f"{dst}: the output must not be the input")
    if dst.exists():
        raise OutputError(f"{dst}: exists; choose a new output name")
    try:  # a name of its own, created exclusively: never the input's, whatever dst is
        fd, tmp = tempfile.mkstemp(prefix=f".{dst.name}.", suffix=".recovering",
                                   dir=dst.parent)
    except OSError as e:
        raise OutputError(f"{dst}: cannot create ({e})") from None
    partial = Path(tmp)
    n, started, complete = 0, False, True
    try:
        with src.open("rb") as f, os.fdopen(fd, "wb") as out:
            w = Writer(out, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
            smap, cmap = {}, {}
            try:
                for rec in StreamReader(f, skip_magic=False, emit_chunks=False,
                                        validate_crcs=True).records:
                    if isinstance(rec, Header):
                        w.start(rec.profile, rec.library)
                        started = True
                    elif not started:
                        continue
                    elif isinstance(rec, Schema) and rec.id not in smap:
                        smap[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
                    elif isinstance(rec, Channel) and rec.id not in cmap:
                        cmap[rec.id] = w.register_channel(rec.topic, rec.message_encoding,
                                                          smap.get(rec.schema_id, 0),
                                                          rec.metadata)
                    elif isinstance(rec, Message) and rec.channel_id in cmap:
                        w.add_message(cmap[rec.channel_id], rec.log_time, rec.data,
                                      rec.publish_time, rec.sequence)
                        n += 1
                    elif isinstance(rec, Metadata):
                        w.add_metadata(rec.name, rec.metadata)
                    elif isinstance(rec, Attachment):
                        w.add_attachment(rec.create_time, rec.log_time, rec.name,
                                         rec.media_type, rec.data)
            except Exception:
                complete = False
            if not started:
                raise ConfigError(f"{src}: not an MCAP file (no header)")
            w.finish()
            out.flush()
            os.fsync(out.fileno())
        os.replace(partial, dst)
    except OSError as e:
        partial.unlink(missing_ok=True)
        raise OutputError(f"{src}: cannot recover ({e})") from None
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    return {"messages": n, "complete": complete, "output": str(dst)}
