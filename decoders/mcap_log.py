"""MCAP files into polars frames through mcap's decoder factories.

Records are read in one linear pass (CRCs checked; ``mcap_records``), the same on files with or
without a summary, index or statistics, and on a file that breaks off (what was read before is
kept, a ``TruncatedLogWarning`` says where); messages of implausible log times are dropped and
counted (``align.implausible_times``). Only the topics asked for are decoded, through mcap's
``DecoderFactory`` mechanism: JSON (a factory here), protobuf and ROS 2 (mcap's support packages).

Raw CAN frames carried in MCAP (``CAN_FRAME_SCHEMAS``: ROS 2 ``can_msgs/msg/Frame``) become
the same frame table as a CAN log's, so the DBC layer decodes them unchanged.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl

from .align import drop_implausible
from .can_frames import FRAME_SCHEMA, TruncatedLogWarning, log_time_text
from .errors import CorruptLogError, McapTopicError, not_content_hint
from .mcap_records import MessageBatch, read_records
from .notes import note


class JsonDecoderFactory:
    """``message_encoding == "json"``: one JSON document per message."""

    def decoder_for(self, message_encoding, schema):
        """mcap's hook: a decoder of JSON messages, None for any other encoding."""
        return (lambda data: json.loads(data)) if message_encoding == "json" else None


def decoder_factories() -> list:
    """mcap's decoder factories for the encodings rig MCAP files carry: JSON, protobuf, ROS 2 (CDR)."""
    from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory
    from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

    return [JsonDecoderFactory(), ProtobufDecoderFactory(), Ros2DecoderFactory()]


@dataclass(frozen=True)
class RawMessage:
    """One MCAP message as read, before decoding: its topic, schema, encoding, time and bytes."""
    topic: str
    schema_name: str
    message_encoding: str
    channel_id: int
    sequence: int
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    schema: object = None  # mcap.records.Schema, or None when schemaless


@dataclass(frozen=True)
class McapLog:
    """An MCAP file read: each topic's frame (``t_s`` in s), the metadata and any raw CAN frames."""
    topics: dict[str, pl.DataFrame]  # topic -> t_s + one column per (flattened) field
    metadata: dict[str, dict[str, str]]
    can_frames: pl.DataFrame | None  # raw CAN frames found on CAN_FRAME_SCHEMAS topics
    schema_of: dict[str, str] = field(default_factory=dict)  # topic -> schema name


@dataclass(frozen=True)
class ChannelBatch:
    """The messages of one channel from one MessageBatch."""
    topic: str
    schema_name: str
    message_encoding: str
    channel_id: int
    log_time_ns: np.ndarray
    data: list
    schema: object = None
    sequence: np.ndarray | None = None
    publish_time_ns: np.ndarray | None = None
    raw: bytes | None = None  # the chunk's records: message i is raw[start[i]:end[i]] (as data[i])
    start: np.ndarray | None = None
    end: np.ndarray | None = None


def iter_records(path: str | Path, *, topics: set[str] | None = None, schemas: set[str] = frozenset()):
    """("metadata", (name, {key: value})) and ("message", RawMessage) records of an MCAP file
    in file order; with ``topics``, only messages on those topics or whose schema is in
    ``schemas``. Damage is salvaged (``mcap_records.read_records``) and ends the iteration with a warning that
    says what was skipped and where."""
    for kind, item in iter_batches(path, topics=topics, schemas=schemas):
        if kind == "metadata":
            yield kind, item
            continue
        for t, q, pt, d in zip(item.log_time_ns.tolist(), item.sequence.tolist(), item.publish_time_ns.tolist(),
                               item.data, strict=True):
            yield "message", RawMessage(item.topic, item.schema_name, item.message_encoding, item.channel_id,
                                        q, t, pt, d, item.schema)


def iter_batches(path: str | Path, *, topics: set[str] | None = None, schemas: set[str] = frozenset()):
    """As ``iter_records``, the messages a channel and a chunk at a time: ("batch", ChannelBatch)."""
    from mcap.records import Channel, Message, Metadata, Schema

    path = Path(path)
    known: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    count = 0
    first_ns = last_ns = None
    damage: list[str] = []
    with open(path, "rb") as f:
        try:
            for record in read_records(f, path, damage):
                if isinstance(record, Schema):
                    known[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Metadata):
                    yield "metadata", (record.name, dict(record.metadata))
                elif isinstance(record, (MessageBatch, Message)):
                    if isinstance(record, Message):  # a message outside any chunk
                        record = MessageBatch(np.array([record.channel_id]), np.array([record.sequence]),
                                              np.array([record.log_time], np.uint64),
                                              np.array([record.publish_time], np.uint64),
                                              np.array([0]), np.array([len(record.data)]), record.data)
                    for cid in np.unique(record.channel_id).tolist():
                        ch = channels.get(cid)
                        if ch is None:
                            continue
                        sc = known.get(ch.schema_id)
                        if topics is not None and ch.topic not in topics and (sc is None or sc.name not in schemas):
                            continue
                        sel = record.channel_id == cid
                        times = record.log_time[sel]
                        raw = record.raw
                        data = [raw[a:b] for a, b in zip(record.start[sel].tolist(), record.end[sel].tolist(),
                                                           strict=True)]
                        count += len(data)
                        first_ns = int(times[0]) if first_ns is None else first_ns
                        last_ns = int(times[-1])
                        yield "batch", ChannelBatch(ch.topic, sc.name if sc else "", ch.message_encoding, ch.id,
                                                    times, data, sc, record.sequence[sel], record.publish_time[sel],
                                                    raw, record.start[sel], record.end[sel])
        except Exception as exc:  # mcap raises its own errors and struct/EOF ones on a damaged file
            damage.append(f"an unreadable record ({type(exc).__name__}: {exc})")
    if damage:
        if count == 0 and not channels:
            hint = not_content_hint(path)
            raise CorruptLogError(str(path), hint or f"not a readable MCAP file: {damage[0]}")
        where = (f"the last at {log_time_text(last_ns / 1e9, first_ns / 1e9)}" if last_ns is not None
                 else "before any message")
        note(f"{path}: MCAP damaged: {'; '.join(damage[:5])}{' ...' if len(damage) > 5 else ''}; keeping the "
                      f"{count} messages read ({where})", TruncatedLogWarning, stacklevel=4)


def _flatten(obj, prefix: str, out: dict) -> None:
    """Scalar fields of a decoded message (dict, protobuf or ROS 2 object), dotted names."""
    if isinstance(obj, dict):
        items = obj.items()
    elif hasattr(obj, "DESCRIPTOR") and hasattr(obj, "ListFields"):  # protobuf: every field, set or not
        items = ((f.name, getattr(obj, f.name)) for f in obj.DESCRIPTOR.fields)
    elif hasattr(obj, "__slots__"):  # mcap-ros2-support's dynamic message classes
        items = ((k, getattr(obj, k)) for k in obj.__slots__)
    else:
        out[prefix] = obj
        return
    for k, v in items:
        name = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, (bool, int, float, str, bytes, type(None))):
            out[name] = v
        elif isinstance(v, (list, tuple)):
            out[name] = list(v)
        else:
            _flatten(v, name, out)


def _ros2_can_frame(msg) -> dict:
    data = bytes(msg.data)[: int(msg.dlc)]
    return {"channel": msg.header.frame_id or None, "arbitration_id": int(msg.id), "is_extended_id": bool(msg.is_extended),
            "is_fd": False, "is_remote_frame": bool(msg.is_rtr), "is_error_frame": bool(msg.is_error),
            "dlc": int(msg.dlc), "payload": b"" if msg.is_rtr else data}


# schema name -> decoded message -> one CAN frame (the FRAME_SCHEMA columns but t_s)
CAN_FRAME_SCHEMAS = {"can_msgs/msg/Frame": _ros2_can_frame}


def read_mcap(path: str | Path, *, topics: list[str] | None = None, with_can: bool = False) -> McapLog:
    """Decoded messages of the topics asked for (default: all), one frame per topic, ``t_s``
    from the message log time (seconds since the Unix epoch), sorted by it. ``with_can`` adds
    every topic carrying raw CAN frames (``CAN_FRAME_SCHEMAS``) to the topics asked for."""

    from .safe_io import check_log

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(2, "No such file or directory", str(path))
    check_log(path)  # a FIFO or a device is refused: reading one would block or never end
    wanted = set(topics) if topics else None
    factories = decoder_factories()
    decoders: dict[int, object] = {}
    rows: dict[str, list[dict]] = {}
    schema_of: dict[str, str] = {}
    can_rows: list[dict] = []
    can_tables: list[pl.DataFrame] = []  # raw CAN channels parsed as arrays (``mcap_can``)
    layouts: dict[int, object] = {}  # channel id -> flat protobuf layout (``mcap_protobuf_flat``) or None
    flat_tables: dict[str, list[pl.DataFrame]] = {}  # topic -> its batches parsed as arrays
    metadata: dict[str, dict[str, str]] = {}
    undecodable: dict[str, str] = {}
    bad: dict[str, list] = {}  # topic -> [count, first error, its log time]
    json_batches: dict[str, tuple[list, list]] = {}  # topic -> (log times [ns], raw JSON payloads)
    for kind, item in iter_batches(path, topics=wanted, schemas=set(CAN_FRAME_SCHEMAS) if with_can else frozenset()):
        if kind == "metadata":
            metadata[item[0]] = item[1]
            continue
        schema_of.setdefault(item.topic, item.schema_name)
        if item.message_encoding == "json" and item.schema_name not in CAN_FRAME_SCHEMAS:
            # a channel at a time: the payloads gathered here, parsed by polars in one call below
            t_ns, docs = json_batches.setdefault(item.topic, ([], []))
            t_ns.append(item.log_time_ns)
            docs.extend(item.data)
            continue
        if _can_arrays(item, can_tables) or _flat_arrays(item, layouts, flat_tables):
            continue
        if item.channel_id not in decoders:
            decoders[item.channel_id] = _decoder(factories, item, path)
        dec = decoders[item.channel_id]
        if dec is None:
            undecodable[item.topic] = item.message_encoding
            schema_of.pop(item.topic, None)
            continue
        _decode_each(item, dec, rows, can_rows, bad)
    for topic, tables in flat_tables.items():
        if topic in rows:  # some batches decoded one by one as well
            tables = [pl.DataFrame(rows[topic], infer_schema_length=None), *tables]
        rows[topic] = pl.concat(tables, how="diagonal_relaxed")
    for topic, (t_ns, docs) in json_batches.items():
        frame = _json_frame(np.concatenate(t_ns), docs, topic, bad)
        if frame is not None:
            rows[topic] = frame
    _report(path, bad, undecodable, wanted if not with_can else None, rows, can_rows or can_tables, schema_of)
    frames = {t: _numbers(drop_implausible(r if isinstance(r, pl.DataFrame) else pl.DataFrame(r, infer_schema_length=None),
                                     t, path).sort("t_s", maintain_order=True), t, path) for t, r in rows.items()}
    if can_rows:
        can_tables.insert(0, pl.DataFrame(can_rows, schema=FRAME_SCHEMA))
    can = drop_implausible(pl.concat(can_tables), "its CAN frames", path).sort("t_s", maintain_order=True) if can_tables else None
    return McapLog(frames, metadata, can, schema_of)


def _can_arrays(item: ChannelBatch, out: list) -> bool:
    """ROS 2 CAN frames of one batch parsed as arrays into ``out``; False: decode them one by one."""
    if item.schema_name != "can_msgs/msg/Frame" or item.message_encoding != "cdr" or item.raw is None:
        return False
    from .can_frames import frames_table
    from .mcap_can import can_frame_table

    raw = can_frame_table(item.raw, item.start, item.end, item.log_time_ns)
    if raw is None:
        return False
    out.append(frames_table(raw))
    return True


def _flat_arrays(item: ChannelBatch, layouts: dict, out: dict) -> bool:
    """A flat protobuf channel's batch parsed as arrays into ``out[topic]``; False: one by one."""
    if item.message_encoding != "protobuf" or item.raw is None:
        return False
    from .mcap_protobuf_flat import flat_layout, flat_table

    if item.channel_id not in layouts:
        layouts[item.channel_id] = flat_layout(item.schema)
    layout = layouts[item.channel_id]
    table = None if layout is None else flat_table(layout, item.raw, item.start, item.end, item.log_time_ns)
    if table is None:
        return False
    out.setdefault(item.topic, []).append(table)
    return True


def _decode_each(item: ChannelBatch, dec, rows: dict, can_rows: list, bad: dict) -> None:
    """Messages whose decoder is mcap's (protobuf, ROS 2): one at a time; a bad one skipped and counted."""
    to_frame = CAN_FRAME_SCHEMAS.get(item.schema_name)
    out = rows.setdefault(item.topic, []) if to_frame is None else can_rows
    for ns, data in zip(item.log_time_ns.tolist(), item.data, strict=True):
        try:
            msg = dec(data)
        except Exception as exc:  # protobuf and the ROS 2 deserializer raise many kinds
            bad.setdefault(item.topic, [0, f"{type(exc).__name__}: {exc}", ns])[0] += 1
            continue
        if to_frame is not None:
            out.append({"t_s": ns / 1e9, **to_frame(msg)})
            continue
        flat: dict = {"t_s": ns / 1e9}
        _flatten(msg, "", flat)
        out.append(flat)
    if to_frame is None and not out:
        rows.pop(item.topic)


def _report(path: Path, bad: dict, undecodable: dict, wanted: set | None, rows: dict, can_rows: list,
            schema_of: dict) -> None:
    """Warn of skipped and undecodable messages; fail when nothing decodes or a topic asked for is missing."""
    if bad:
        note(f"{path}: messages that do not decode were skipped: " + "; ".join(
            f"{n} on {t} (the first at {log_time_text(ns / 1e9, ns / 1e9).split(' (')[-1].rstrip(')')}: {e})"
            for t, (n, e, ns) in bad.items()), UserWarning, stacklevel=3)
        if not rows and not can_rows:
            raise CorruptLogError(str(path), "no message decodes: " + next(iter(bad.values()))[1])
    if wanted:
        missing = wanted - set(rows) - set(schema_of) - set(undecodable)
        if missing:
            raise McapTopicError(str(path), f"no messages on {', '.join(sorted(missing))}")
    if undecodable:
        note(f"{path}: no decoder for " + ", ".join(f"{t} ({e})" for t, e in undecodable.items())
             + " (known: json, protobuf, ros2msg)", UserWarning, stacklevel=3)


def _unnest(frame: pl.DataFrame, prefix: str = "") -> pl.DataFrame:
    """Struct columns (nested JSON objects) as dotted scalar columns, like ``_flatten``."""
    cols = []
    for c in frame.columns:
        name = f"{prefix}{c}"
        if isinstance(frame[c].dtype, pl.Struct):
            inner = frame[c].struct.unnest()
            cols.extend(_unnest(inner, f"{name}.").get_columns())
        else:
            cols.append(frame[c].alias(name))
    return pl.DataFrame(cols)


class _NotOneDocumentEach(Exception):
    """Internal: polars read a different number of documents than there are messages."""


def _json_frame(t_ns: list, docs: list, topic: str, bad: dict) -> pl.DataFrame | None:
    """One topic's JSON messages parsed by polars in one call (newline-delimited: a raw newline
    can only be whitespace in valid JSON, so it is replaced by a space); if any document does
    not parse, per message with json.loads instead, the bad ones skipped and counted."""
    import io

    try:
        body = b"\n".join(d.replace(b"\n", b" ").replace(b"\r", b" ") for d in docs)
        frame = pl.read_ndjson(io.BytesIO(body), infer_schema_length=None)
        if frame.height != len(docs):
            raise _NotOneDocumentEach
        frame = _unnest(frame)
        return frame.select(pl.Series("t_s", np.asarray(t_ns, np.int64) / 1e9), pl.exclude("t_s"))
    except Exception:  # polars refuses the batch as a whole: find and skip the bad documents
        out = []
        for ns, d in zip(t_ns, docs, strict=True):
            try:
                msg = json.loads(d)
                flat: dict = {"t_s": ns / 1e9}
                _flatten(msg, "", flat)
            except Exception as exc:  # ValueError/UnicodeDecodeError kinds; RecursionError: nested too deep
                bad.setdefault(topic, [0, f"{type(exc).__name__}: {str(exc)[:120]}", ns])[0] += 1
                continue
            out.append(flat)
        try:
            return pl.DataFrame(out, infer_schema_length=None) if out else None
        except (TypeError, OverflowError, ValueError, pl.exceptions.PolarsError):
            # a value no column type holds (an integer beyond 64 bits, mixed kinds): as floats, or left empty
            return pl.DataFrame([{k: _as_number(v) for k, v in row.items()} for row in out], infer_schema_length=None)


def _as_number(v):
    """A JSON value as a float where it is a number (a huge integer: inf), a string as it is, else None."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return v if isinstance(v, str) else None
    return float(v) if abs(v) < 1e308 else float("inf") if v > 0 else float("-inf")


def _numbers(frame: pl.DataFrame, topic: str, path: Path) -> pl.DataFrame:
    """A field that is a number in most messages but not in a few (a string where a number
    belongs) stays a number column, the odd values left empty and counted in a warning."""
    for c in frame.columns:
        if frame[c].dtype != pl.Utf8:
            continue
        as_num = frame[c].cast(pl.Float64, strict=False)
        n, bad = frame[c].drop_nulls().len(), as_num.is_null().sum() - frame[c].is_null().sum()
        if n and bad <= 0.5 * n:
            frame = frame.with_columns(as_num.alias(c))
            if bad:
                note(f"{path}: {bad} of {n} values of {topic} {c} are not numbers (left empty)",
                              UserWarning, stacklevel=3)
    return frame


def _decoder(factories, rec, path: Path):
    for f in factories:
        try:
            d = f.decoder_for(rec.message_encoding, rec.schema)
        except Exception as exc:  # a factory that chokes on a malformed schema
            raise CorruptLogError(str(path), f"schema of {rec.topic} cannot be used: {exc}") from None
        if d is not None:
            return d
    return None
