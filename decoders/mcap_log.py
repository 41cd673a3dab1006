"""MCAP files into polars frames through mcap's decoder factories.

Records are read with mcap's ``StreamReader`` — a linear pass (CRCs checked), which
works the same on files with or without a summary, index or statistics, and on a file that
breaks off (whatever was read before the break is kept and a ``TruncatedLogWarning`` says
where). Only the topics asked for are decoded. Decoding goes through the
``mcap.decoder.DecoderFactory`` mechanism: JSON (a small factory here: mcap ships none),
protobuf (mcap-protobuf-support) and ROS 2 (mcap-ros2-support).

Raw CAN frames carried in MCAP (``CAN_FRAME_SCHEMAS``: ROS 2 ``can_msgs/msg/Frame``) become
the same frame table as a CAN log's, so the DBC layer decodes them unchanged.
"""
from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import polars as pl

from .can_frames import FRAME_SCHEMA, TruncatedLogWarning
from .errors import CorruptLogError, DecodeError, not_content_hint


class McapTopicError(DecodeError, KeyError):
    """A topic asked for is not in the file."""

    def __str__(self) -> str:  # KeyError would quote the message
        return f"{self.source}: {self.what}"


class JsonDecoderFactory:
    """``message_encoding == "json"``: one JSON document per message."""

    def decoder_for(self, message_encoding, schema):
        return (lambda data: json.loads(data)) if message_encoding == "json" else None


def decoder_factories() -> list:
    from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory
    from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

    return [JsonDecoderFactory(), ProtobufDecoderFactory(), Ros2DecoderFactory()]


@dataclass(frozen=True)
class RawMessage:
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
    topics: dict[str, pl.DataFrame]  # topic -> t_s + one column per (flattened) field
    metadata: dict[str, dict[str, str]]
    can_frames: pl.DataFrame | None  # raw CAN frames found on CAN_FRAME_SCHEMAS topics
    schema_of: dict[str, str] = field(default_factory=dict)  # topic -> schema name


def iter_records(path: str | Path, *, topics: set[str] | None = None, schemas: set[str] = frozenset()):
    """(kind, record) for messages ("message", RawMessage) and metadata ("metadata", (name, dict))
    in file order; with ``topics``, only messages on those topics or whose schema is in
    ``schemas``. A break in the file ends the iteration with a warning."""
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    path = Path(path)
    known: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    count = 0
    last_ns = None
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Schema):
                    known[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Metadata):
                    yield "metadata", (record.name, dict(record.metadata))
                elif isinstance(record, Message):
                    ch = channels.get(record.channel_id)
                    if ch is None:
                        continue
                    sc = known.get(ch.schema_id)
                    if topics is not None and ch.topic not in topics and (sc is None or sc.name not in schemas):
                        continue
                    count += 1
                    last_ns = record.log_time
                    yield "message", RawMessage(ch.topic, sc.name if sc else "", ch.message_encoding, ch.id,
                                                record.sequence, record.log_time, record.publish_time, record.data, sc)
        except Exception as exc:  # mcap raises its own errors and struct/EOF ones on a cut file
            if count == 0 and not channels:
                hint = not_content_hint(path)
                raise CorruptLogError(str(path), hint or f"not a readable MCAP file: {type(exc).__name__}: {exc}") from None
            where = f"t = {last_ns / 1e9:.6f} s" if last_ns is not None else "before any message"
            warnings.warn(f"{path}: MCAP breaks off after {count} messages ({where}): {type(exc).__name__}: {exc}; "
                          f"keeping what was read", TruncatedLogWarning, stacklevel=3)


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
    from mcap.exceptions import McapError

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(2, "No such file or directory", str(path))
    wanted = set(topics) if topics else None
    factories = decoder_factories()
    decoders: dict[int, object] = {}
    rows: dict[str, list[dict]] = {}
    schema_of: dict[str, str] = {}
    can_rows: list[dict] = []
    metadata: dict[str, dict[str, str]] = {}
    undecodable: dict[str, str] = {}
    for kind, rec in iter_records(path, topics=wanted, schemas=set(CAN_FRAME_SCHEMAS) if with_can else frozenset()):
        if kind == "metadata":
            metadata[rec[0]] = rec[1]
            continue
        if rec.channel_id not in decoders:
            decoders[rec.channel_id] = _decoder(factories, rec, path)
        dec = decoders[rec.channel_id]
        if dec is None:
            undecodable[rec.topic] = rec.message_encoding
            continue
        try:
            msg = dec(rec.data)
        except (McapError, ValueError, TypeError, KeyError, IndexError, UnicodeDecodeError) as exc:
            raise CorruptLogError(str(path), f"message on {rec.topic} at t = {rec.log_time_ns / 1e9:.6f} s does not "
                                             f"decode as {rec.message_encoding}: {exc}") from None
        schema_of[rec.topic] = rec.schema_name
        to_frame = CAN_FRAME_SCHEMAS.get(rec.schema_name)
        if to_frame is not None:
            can_rows.append({"t_s": rec.log_time_ns / 1e9, **to_frame(msg)})
            continue
        flat: dict = {"t_s": rec.log_time_ns / 1e9}
        _flatten(msg, "", flat)
        rows.setdefault(rec.topic, []).append(flat)
    if wanted and not with_can:
        missing = wanted - set(rows) - set(schema_of) - set(undecodable)
        if missing:
            raise McapTopicError(str(path), f"no messages on {', '.join(sorted(missing))}")
    if undecodable:
        warnings.warn(f"{path}: no decoder for " + ", ".join(f"{t} ({e})" for t, e in undecodable.items())
                      + " (known: json, protobuf, ros2msg)", UserWarning, stacklevel=2)
    frames = {t: pl.DataFrame(r, infer_schema_length=None).sort("t_s", maintain_order=True) for t, r in rows.items()}
    can = pl.DataFrame(can_rows, schema=FRAME_SCHEMA).sort("t_s", maintain_order=True) if can_rows else None
    return McapLog(frames, metadata, can, schema_of)


def _decoder(factories, rec: RawMessage, path: Path):
    for f in factories:
        try:
            d = f.decoder_for(rec.message_encoding, rec.schema)
        except Exception as exc:  # a factory that chokes on a malformed schema
            raise CorruptLogError(str(path), f"schema of {rec.topic} cannot be used: {exc}") from None
        if d is not None:
            return d
    return None
