"""The race log (SPEC §8): one MCAP file per run, written while the car drives, read back for
``admpcc log``, the plots and the report.

Scene channels use Foxglove's well-known protobuf schemas (``/track``, ``/car/body``,
``/car/pose``, ``/tf``, ``/mpcc/plan``). The numeric channels (``/state``, ``/input``, ``/eta``,
``/q``, ``/progress``, ``/timing``, ``/summary``, and ``/grip``: the friction map of a
controller with one, :meth:`admpcc.grip.GripMap.to_dict`, at each lap's end and the race's) are JSON
with a JSON Schema: Foxglove has no
well-known schema for them, and unlike ``google.protobuf.Struct`` a JSON Schema names every field
with its unit and type, so the Plot panel offers the paths and the file stays readable without a
descriptor pool. Log time is simulation time in nanoseconds.

The writer finishes a chunk every ``flush_every`` control steps (or ``chunk_bytes`` of payload),
always between two steps, and hands it to the operating system, so a run killed mid-lap leaves
a file whose complete records :func:`read_log` still reads, step by whole step.
"""

from __future__ import annotations

import csv
import json
import math
import struct
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.KeyValuePair_pb2 import KeyValuePair
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.timestamp_pb2 import Timestamp
from mcap.exceptions import EndOfFile
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from mcap_protobuf.decoder import DecoderFactory
from mcap_protobuf.schema import build_file_descriptor_set

from ._version import __version__
from .model import ETA_NAMES, INPUT_NAMES, STATE_NAMES, VehicleParams, effective_peak_friction

Q_NAMES = ("q_c", "q_l", "q_v")
STATE_UNITS = ("m", "m", "rad", "m/s", "m/s", "rad/s", "rad")
MAP, CAR = "map", "car"
CAR_SIZE = (4.5, 1.8, 1.2)  # the paper's car is a road car: a box of about its size


def _numbers(names, units=None) -> dict:
    units = units or [None] * len(names)
    props = {n: {"type": "number", **({"description": u} if u else {})} for n, u in zip(names, units)}
    return {"type": "object", "properties": props, "required": list(names)}


def _flags(names) -> dict:
    return {"type": "object", "properties": {n: {"type": "boolean"} for n in names}}


#: Per control step, in this order; name of the JSON Schema and the schema itself.
STEP_SCHEMAS: dict[str, tuple[str, dict]] = {
    "/state": ("admpcc.State", _numbers(STATE_NAMES, STATE_UNITS)),
    "/input": ("admpcc.Input", {"type": "object", "description": "command u; applied: after the actuator limits",
                                "properties": {**_numbers(INPUT_NAMES, ("rad/s", "N"))["properties"],
                                               "applied": _numbers(INPUT_NAMES, ("rad/s", "N")),
                                               "saturated": _flags(INPUT_NAMES)}}),
    "/eta": ("admpcc.Eta", {"type": "object", "description": "eta the controller used and the plant's",
                            "properties": {"used": _numbers(ETA_NAMES), "true": _numbers(ETA_NAMES),
                                           "mu_used": {"type": "number"}, "mu_true": {"type": "number"}}}),
    "/q": ("admpcc.Weights", _numbers(Q_NAMES)),
    "/progress": ("admpcc.Progress", {"type": "object", "properties": {
        **_numbers(("theta", "progress", "lateral_offset"), ("m", "m since the start", "m, left > 0"))["properties"],
        "lap": {"type": "integer", "description": "laps completed so far"},
        **_flags(("lap_completed", "crashed"))["properties"]}}),
    "/timing": ("admpcc.Timing", {"type": "object", "description": "ms per part of the controller's step "
                                  "(mpcc_cpu: the process's CPU time in the solve; far below mpcc, it waited "
                                  "for a CPU that other processes or the host held)",
                                  "properties": {"total": {"type": "number"}, "solver_ok": {"type": "boolean"},
                                                 "late": {"type": "boolean",
                                                          "description": "the plan came after the deadline"},
                                                 "status": {"type": "string"}},
                                  "additionalProperties": {"type": "number"}}),
}
SCENE_TOPICS = {"/track": SceneUpdate, "/car/body": SceneUpdate, "/car/pose": PoseInFrame,
                "/tf": FrameTransform, "/mpcc/plan": SceneUpdate}
PER_STEP_TOPICS = ("/car/pose", "/tf", "/mpcc/plan", *STEP_SCHEMAS)


def mu_colour(mu: float, alpha: float = 1.0) -> tuple[float, float, float, float]:
    """Tarmac colour of a peak friction: blue for slippery (0.5) to dark grey for dry (1.3)."""
    s = min(max((mu - 0.5) / 0.8, 0.0), 1.0)
    wet, dry = np.array([0.15, 0.45, 0.95]), np.array([0.33, 0.33, 0.33])
    return (*map(float, wet + s * (dry - wet)), alpha)


def _stamp(t_ns: int) -> Timestamp:
    return Timestamp(seconds=t_ns // 1_000_000_000, nanos=t_ns % 1_000_000_000)


def _line(xy, rgba, thickness, kind=LinePrimitive.LINE_STRIP, z=0.0) -> LinePrimitive:
    return LinePrimitive(type=kind, thickness=thickness, color=Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]),
                         points=[Point3(x=float(x), y=float(y), z=z) for x, y in xy])


def _entity(id_, lines=(), t_ns=0, frame=MAP, **meta) -> SceneEntity:
    return SceneEntity(timestamp=_stamp(t_ns), frame_id=frame, id=id_, lines=list(lines),
                       metadata=[KeyValuePair(key=k, value=str(v)) for k, v in meta.items()])


def track_scene(track, surface, half_width: float | None = None) -> SceneUpdate:
    """``/track``: centre line, both edges, and the tarmac coloured by ``mu`` (a line as wide as
    the road; zones drawn a little higher so they cover the default surface)."""
    e = track.export()
    centre = np.column_stack([e["x"], e["y"]])
    normal = np.column_stack([-e["dy"], e["dx"]]) / np.hypot(e["dx"], e["dy"])[:, None]
    w_left, w_right = (e["w_left"], e["w_right"]) if half_width is None else (half_width, half_width)
    left = centre + normal * np.asarray(w_left)[..., None]
    right = centre - normal * np.asarray(w_right)[..., None]
    width = float(np.min(np.asarray(w_left) + np.asarray(w_right)))
    entities = [
        _entity("surface", [_line(centre, mu_colour(surface.default_mu), width, LinePrimitive.LINE_LOOP)],
                mu=surface.default_mu),
        _entity("left", [_line(left, (1, 1, 1, 1), 0.3, LinePrimitive.LINE_LOOP, z=0.05)]),
        _entity("right", [_line(right, (1, 1, 1, 1), 0.3, LinePrimitive.LINE_LOOP, z=0.05)]),
        _entity("centre", [_line(centre, (1, 0.85, 0.2, 0.8), 0.1, LinePrimitive.LINE_LOOP, z=0.06)],
                length_m=track.length),
    ]
    for i, (start, end, mu) in enumerate(surface.zones):
        inside = (e["theta"] >= start) & (e["theta"] <= end)
        entities.append(_entity(f"zone-{i}", [_line(centre[inside], mu_colour(mu), width, z=0.02)],
                                start_m=start, end_m=end, mu=mu))
    return SceneUpdate(entities=entities)


def _yaw(phi: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(phi / 2), w=math.cos(phi / 2))


class RaceLogWriter:
    """Streams one race into ``path``: :meth:`write_step` per control step, then :meth:`finish`.

    ``metadata`` (strings) goes into the file's ``run`` metadata record, written first so a
    killed run still names its controller and scenario.
    """

    def __init__(self, path, *, track, surface, half_width: float | None = None,
                 params: VehicleParams | None = None, metadata: dict | None = None,
                 flush_every: int = 20, chunk_bytes: int = 64 * 1024):
        self.params = params or VehicleParams()
        self.flush_every, self.chunk_bytes = flush_every, chunk_bytes
        self._file = open(path, "wb")
        # Chunks are closed by _flush only (never by size), so they always end between two steps.
        self._mcap = Writer(self._file, chunk_size=1 << 40, compression=CompressionType.ZSTD)
        self._mcap.start(profile="", library=f"admpcc/{__version__}")
        self._mcap.add_metadata("run", {k: str(v) for k, v in (metadata or {}).items()})
        self._channels: dict[str, int] = {}
        for topic, cls in SCENE_TOPICS.items():
            schema = self._mcap.register_schema(cls.DESCRIPTOR.full_name, "protobuf",
                                                build_file_descriptor_set(cls).SerializeToString())
            self._channels[topic] = self._mcap.register_channel(topic, "protobuf", schema)
        others = {"/summary": ("admpcc.Summary", {"type": "object"}), "/grip": ("admpcc.GripMap", {"type": "object"})}
        for topic, (name, schema) in {**STEP_SCHEMAS, **others}.items():
            sid = self._mcap.register_schema(name, "jsonschema", json.dumps(schema).encode())
            self._channels[topic] = self._mcap.register_channel(topic, "json", sid)
        self._sequence = dict.fromkeys(self._channels, 0)
        self._pending_bytes = self._steps = self._last_ns = 0
        self._finished = False
        self._write("/track", track_scene(track, surface, half_width), 0)
        body = CubePrimitive(pose=Pose(position=Vector3(z=CAR_SIZE[2] / 2), orientation=_yaw(0.0)),
                             size=Vector3(x=CAR_SIZE[0], y=CAR_SIZE[1], z=CAR_SIZE[2]),
                             color=Color(r=0.9, g=0.1, b=0.1, a=0.9))
        car = SceneEntity(timestamp=_stamp(0), frame_id=CAR, id="car", frame_locked=True, cubes=[body])
        self._write("/car/body", SceneUpdate(entities=[car]), 0)
        self._flush()  # the scene first: even a run killed at once shows its track

    def _write(self, topic: str, message, t_ns: int) -> None:
        data = json.dumps(message).encode() if isinstance(message, dict) else message.SerializeToString()
        self._mcap.add_message(self._channels[topic], log_time=t_ns, data=data, publish_time=t_ns,
                               sequence=self._sequence[topic])
        self._sequence[topic] += 1
        self._pending_bytes += len(data)

    def write_step(self, row: dict) -> None:
        """One control step: a :class:`~admpcc.race.RaceRecorder` row."""
        info, action = row["info"], row["action"]
        t = self._last_ns = round(row["time"] * 1e9)
        x = np.asarray(info["state"], dtype=float)
        pose = Pose(position=Vector3(x=x[0], y=x[1]), orientation=_yaw(x[2]))
        self._write("/car/pose", PoseInFrame(timestamp=_stamp(t), frame_id=MAP, pose=pose), t)
        self._write("/tf", FrameTransform(timestamp=_stamp(t), parent_frame_id=MAP, child_frame_id=CAR,
                                          translation=pose.position, rotation=pose.orientation), t)
        plan = SceneUpdate(entities=[
            _entity("predicted", [_line(action.plan_xy, (1.0, 0.5, 0.0, 1.0), 0.35, z=0.1)], t,
                    status=action.status, solver_ok=action.solver_ok),
            _entity("reference", [_line(action.ref_xy, (0.0, 0.9, 0.9, 1.0), 0.2, z=0.08)], t)])
        self._write("/mpcc/plan", plan, t)
        for topic, message in step_messages(row, self.params).items():
            self._write(topic, message, t)
        self._steps += 1
        if self._steps % self.flush_every == 0 or self._pending_bytes >= self.chunk_bytes:
            self._flush()

    def write_grip(self, grip_map) -> None:
        """The friction map (:class:`admpcc.grip.GripMap`) as it is at the last step."""
        self._write("/grip", grip_map.to_dict(), self._last_ns)

    def _flush(self) -> None:
        """Closes the chunk and passes it to the OS: a SIGKILL after this cannot lose it."""
        self._mcap.flush()
        self._pending_bytes = 0

    def finish(self, summary: dict | None = None) -> None:
        """Writes ``/summary`` (if given) at the last step's time, the index, and closes the file."""
        if self._finished:
            return
        self._finished = True
        try:
            if summary is not None:
                self._write("/summary", summary, self._last_ns)
            self._mcap.finish()
        finally:
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.finish()


def step_messages(row: dict, params: VehicleParams | None = None) -> dict[str, dict]:
    """The JSON messages of one control step, keyed by topic (see :data:`STEP_SCHEMAS`)."""
    info, a = row["info"], row["action"]
    named = lambda names, values: {n: float(v) for n, v in zip(names, values)}  # noqa: E731
    return {
        "/state": named(STATE_NAMES, info["state"]),
        "/input": {**named(INPUT_NAMES, a.u), "applied": named(INPUT_NAMES, info["applied"]),
                   "saturated": {n: bool(s) for n, s in zip(INPUT_NAMES, info["saturated"])}},
        "/eta": {"used": named(ETA_NAMES, a.eta), "true": named(ETA_NAMES, row["eta_true"]),
                 "mu_used": effective_peak_friction(a.eta, params)[2], "mu_true": float(row["mu_true"])},
        "/q": named(Q_NAMES, a.q),
        "/progress": {"theta": float(info["theta"]), "progress": float(info["progress"]),
                      "lateral_offset": float(info["lateral_offset"]), "lap": int(info["laps"]),
                      "lap_completed": bool(info["lap_completed"]), "crashed": bool(info["crashed"])},
        "/timing": {**{k: float(v) for k, v in a.timings_ms.items()}, "solver_ok": bool(a.solver_ok),
                    "late": bool(a.late), "status": str(a.status)},
    }


# -- reading ---------------------------------------------------------------------------------------

MAGIC = b"\x89MCAP0\r\n"
FOOTER_OPCODE = 0x02


def _complete_records(data: bytes) -> tuple[bytes, bool]:
    """The longest prefix of whole records, and whether the file was finished (footer + magic).

    A killed writer leaves a cut-off last record; the reader would fail on it, so cut it first.
    """
    if len(data) < len(MAGIC):
        return b"", False
    pos = len(MAGIC)
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if pos + 9 + length > len(data):
            break
        pos += 9 + length
        if opcode == FOOTER_OPCODE:
            finished = data[pos:pos + len(MAGIC)] == MAGIC
            return (data if finished else data[:pos]), finished
    return data[:pos], False


@dataclass
class TrackGeometry:
    """What ``/track`` drew: polylines (N, 2), lap length, default ``mu`` and zones ``(start, end, mu)``."""

    centre: np.ndarray
    left: np.ndarray
    right: np.ndarray
    length: float
    default_mu: float
    zones: list[tuple[float, float, float]] = field(default_factory=list)


@dataclass
class RaceLog:
    """A decoded race log. ``steps`` maps a column (``time``, ``state.vx``, ``eta.used.Df``,
    ``timing.total``, ...) to one value per control step; ``counts`` is messages per topic."""

    path: Path
    complete: bool
    metadata: dict[str, str]
    schemas: dict[str, str]
    counts: dict[str, int]
    start_ns: int | None
    end_ns: int | None
    steps: dict[str, np.ndarray]
    track: TrackGeometry | None = None
    summary: dict | None = None
    grip: list = field(default_factory=list)  # the /grip messages, (time s, map dict), in order

    @property
    def n_steps(self) -> int:
        return len(self.steps.get("time", ()))


def _flatten(prefix: str, obj, out: dict) -> None:
    for k, v in obj.items():
        if isinstance(v, dict):
            _flatten(f"{prefix}{k}.", v, out)
        else:
            out[prefix + k] = v


def _track_geometry(scene: SceneUpdate) -> TrackGeometry:
    ents = {e.id: e for e in scene.entities}
    xy = lambda id_: np.array([[p.x, p.y] for p in ents[id_].lines[0].points])  # noqa: E731
    meta = lambda e: {kv.key: float(kv.value) for kv in e.metadata}  # noqa: E731
    zones = sorted((m["start_m"], m["end_m"], m["mu"]) for m in
                   (meta(e) for i, e in ents.items() if i.startswith("zone-")))
    return TrackGeometry(xy("centre"), xy("left"), xy("right"), meta(ents["centre"])["length_m"],
                         meta(ents["surface"])["mu"], zones)


def read_log(path) -> RaceLog:
    """Reads a race log, finished or cut off; only steps that every per-step channel has are kept."""
    path = Path(path)
    raw = path.read_bytes()
    if not raw.startswith(MAGIC[:len(raw)]):  # a prefix of the magic: a run killed at its start
        raise ValueError(f"{path}: not an MCAP file")
    data, complete = _complete_records(raw)
    schemas, channels, metadata, counts, per_step, times = {}, {}, {}, {}, {}, []
    track = summary = None
    grip = []
    try:
        for record in StreamReader(BytesIO(data)).records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Metadata) and record.name == "run":
                metadata = dict(record.metadata)
            elif isinstance(record, Message):
                channel = channels[record.channel_id]
                topic = channel.topic
                counts[topic] = counts.get(topic, 0) + 1
                times.append(record.log_time)
                if topic in STEP_SCHEMAS:
                    per_step.setdefault(topic, {})[record.log_time] = json.loads(record.data)
                elif topic == "/summary":
                    summary = json.loads(record.data)
                elif topic == "/grip":
                    grip.append((record.log_time / 1e9, json.loads(record.data)))
                elif topic == "/track":
                    decode = DecoderFactory().decoder_for(channel.message_encoding, schemas[channel.schema_id])
                    track = _track_geometry(decode(record.data))
    except EndOfFile:
        pass  # the end of a cut-off file
    rows = []
    for t_ns in sorted(set.intersection(*(set(per_step.get(t, {})) for t in STEP_SCHEMAS))):
        row = {"time": t_ns / 1e9}
        for topic in STEP_SCHEMAS:
            _flatten(topic.strip("/") + ".", per_step[topic][t_ns], row)
        rows.append(row)
    # A part of the controller's step that only some steps time is NaN in the others.
    names = list(dict.fromkeys(k for row in rows for k in row))
    steps = {k: np.array([row.get(k, np.nan) for row in rows]) for k in names}
    names_of = {c.topic: schemas[c.schema_id].name if c.schema_id else "" for c in channels.values()}
    return RaceLog(path=path, complete=complete, metadata=metadata, schemas={t: names_of[t] for t in counts},
                   counts=counts, start_ns=min(times, default=None), end_ns=max(times, default=None),
                   steps=steps, track=track, summary=summary, grip=grip)


def format_info(log: RaceLog) -> str:
    """``admpcc log info``: channels with schema and count, duration, steps, completeness."""
    span = (log.end_ns - log.start_ns) / 1e9 if log.start_ns is not None else 0.0
    state = "" if log.complete else "  (cut off: no footer; read up to its last whole record)"
    lines = [f"file      {log.path}{state}",
             "run       " + ", ".join(f"{k}={v}" for k, v in log.metadata.items()),
             f"duration  {span:.2f} s of simulation, {log.n_steps} control steps",
             "channels"]
    width = max((len(t) for t in log.counts), default=0)
    for topic, n in log.counts.items():
        lines.append(f"  {topic:<{width}}  {n:>7}  {log.schemas[topic]}")
    return "\n".join(lines)


def export_csv(log: RaceLog, out) -> Path:
    """One row per control step, a column per logged field (see :attr:`RaceLog.steps`)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    names = list(log.steps)
    with open(out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        for i in range(log.n_steps):
            w.writerow([_cell(log.steps[n][i]) for n in names])
    return out


def _cell(v):
    if isinstance(v, (bool, np.bool_)):
        return int(v)
    return repr(float(v)) if isinstance(v, (float, np.floating)) else v
