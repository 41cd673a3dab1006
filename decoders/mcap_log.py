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

from .can_frames import FRAME_SCHEMA, TruncatedLogWarning, log_time_text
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


def _records(f, path: Path, damage: list):
    """Every record of an MCAP file in file order, chunks opened. Salvages what a damaged file
    still holds: a chunk whose CRC fails or that does not decompress is skipped (and said so in
    ``damage``), a chunk cut by the end of the file gives the records in its readable part, an
    unknown or broken record outside chunks ends the pass there."""
    import io
    import struct

    from mcap.data_stream import ReadDataStream
    from mcap.opcode import Opcode
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import read_magic

    readers = {Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read, Opcode.METADATA: Metadata.read}
    read_magic(ReadDataStream(f))
    while True:
        head = f.read(9)
        if len(head) < 9:
            damage.append(f"a record header cut at byte {f.tell() - len(head)}" if head
                          else f"the file ends at byte {f.tell()} without its footer (cut)")
            return
        opcode, length = head[0], struct.unpack("<Q", head[1:])[0]
        at = f.tell() - 9
        body = f.read(length)
        if opcode == Opcode.FOOTER:
            return
        if opcode == Opcode.CHUNK:
            yield from _chunk_records(body, at, len(body) < length, damage)
        elif opcode in readers or opcode == Opcode.MESSAGE:
            if len(body) < length:
                damage.append(f"a record cut at byte {at} (the file ends)")
                return
            stream = ReadDataStream(io.BytesIO(body))
            yield Message.read(stream, length) if opcode == Opcode.MESSAGE else readers[opcode](stream)
        elif len(body) < length:
            damage.append(f"a record cut at byte {at} (the file ends)")
            return


def _chunk_records(body: bytes, at: int, cut: bool, damage: list):
    import io
    import struct
    import zlib

    from mcap.data_stream import ReadDataStream
    from mcap.opcode import Opcode
    from mcap.records import Channel, Message, Schema

    try:
        start_ns, end_ns, size, crc, n = struct.unpack_from("<QQQII", body)
        compression = body[32:32 + n].decode()
        (data_len,) = struct.unpack_from("<Q", body, 32 + n)
        data = body[40 + n: 40 + n + data_len]
    except (struct.error, UnicodeDecodeError):
        damage.append(f"an unreadable chunk at byte {at} (skipped)")
        return
    when = f"chunk at byte {at} ({(end_ns - start_ns) / 1e9:.3f} s of messages)"
    raw, broken = _inflate_chunk(compression, data, size, cut)
    damaged = broken or cut
    if broken:
        damage.append(f"{when} does not decompress ({broken}); its readable part kept")
    elif cut:
        damage.append(f"{when} cut by the end of the file; its readable records kept")
    elif crc and zlib.crc32(raw) != crc:
        damaged = True
        damage.append(f"{when} fails its CRC; its messages kept where they decode and lie in its time span")
    readers = {Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read}
    pos = 0
    while pos + 9 <= len(raw):
        opcode, length = raw[pos], struct.unpack_from("<Q", raw, pos + 1)[0]
        content = raw[pos + 9: pos + 9 + length]
        if len(content) < length:
            return
        stream = ReadDataStream(io.BytesIO(content))
        try:
            if opcode == Opcode.MESSAGE:
                msg = Message.read(stream, length)
                if not damaged or start_ns <= msg.log_time <= end_ns:  # damaged: the chunk's own time span
                    yield msg
            elif opcode in readers:
                yield readers[opcode](stream)
        except (struct.error, UnicodeDecodeError, EOFError, ValueError):
            damage.append(f"a broken record inside the {when}; the rest of the chunk skipped")
            return
        pos += 9 + length


def _inflate_chunk(compression: str, data: bytes, size: int, cut: bool) -> tuple[bytes, str | None]:
    """A chunk's records, and why it did not decompress whole (None: it did). A damaged or cut
    compressed chunk gives what decompresses before the damage, fed in small pieces."""
    if compression not in ("zstd", "lz4"):
        return data, None
    if compression == "lz4":
        import lz4.frame

        try:
            return lz4.frame.decompress(data), None
        except Exception as exc:  # lz4 raises RuntimeError on damaged data
            return b"", type(exc).__name__
    import zstandard

    if not cut:
        try:
            return zstandard.decompress(data, size), None
        except zstandard.ZstdError:
            pass
    d, out, why = zstandard.ZstdDecompressor().decompressobj(), [], None
    for i in range(0, len(data), 4096):
        try:
            out.append(d.decompress(data[i:i + 4096]))
        except zstandard.ZstdError as exc:
            why = type(exc).__name__
            break
    return b"".join(out), why


def iter_records(path: str | Path, *, topics: set[str] | None = None, schemas: set[str] = frozenset()):
    """("metadata", (name, {key: value})) and ("message", RawMessage) records of an MCAP file
    in file order; with ``topics``, only messages on those topics or whose schema is in
    ``schemas``. Damage is salvaged (``_records``) and ends the iteration with a warning that
    says what was skipped and where."""
    from mcap.records import Channel, Message, Metadata, Schema

    path = Path(path)
    known: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    count = 0
    first_ns = last_ns = None
    damage: list[str] = []
    with open(path, "rb") as f:
        try:
            for record in _records(f, path, damage):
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
                    first_ns = record.log_time if first_ns is None else first_ns
                    last_ns = record.log_time
                    yield "message", RawMessage(ch.topic, sc.name if sc else "", ch.message_encoding, ch.id,
                                                record.sequence, record.log_time, record.publish_time, record.data, sc)
        except Exception as exc:  # mcap raises its own errors and struct/EOF ones on a damaged file
            damage.append(f"an unreadable record ({type(exc).__name__}: {exc})")
    if damage:
        if count == 0 and not channels:
            hint = not_content_hint(path)
            raise CorruptLogError(str(path), hint or f"not a readable MCAP file: {damage[0]}")
        where = (f"the last at {log_time_text(last_ns / 1e9, first_ns / 1e9)}" if last_ns is not None
                 else "before any message")
        warnings.warn(f"{path}: MCAP damaged: {'; '.join(damage[:5])}{' ...' if len(damage) > 5 else ''}; keeping the "
                      f"{count} messages read ({where})", TruncatedLogWarning, stacklevel=3)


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
    bad: dict[str, list] = {}  # topic -> [count, first error, its log time]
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
        except Exception as exc:  # json, protobuf and the ROS 2 deserializer raise many kinds
            bad.setdefault(rec.topic, [0, f"{type(exc).__name__}: {exc}", rec.log_time_ns])[0] += 1
            continue
        schema_of[rec.topic] = rec.schema_name
        to_frame = CAN_FRAME_SCHEMAS.get(rec.schema_name)
        if to_frame is not None:
            can_rows.append({"t_s": rec.log_time_ns / 1e9, **to_frame(msg)})
            continue
        flat: dict = {"t_s": rec.log_time_ns / 1e9}
        _flatten(msg, "", flat)
        rows.setdefault(rec.topic, []).append(flat)
    if bad:
        warnings.warn(f"{path}: messages that do not decode were skipped: " + "; ".join(
            f"{n} on {t} (the first at {log_time_text(ns / 1e9, ns / 1e9).split(' (')[-1].rstrip(')')}: {e})"
            for t, (n, e, ns) in bad.items()), UserWarning, stacklevel=2)
        if not rows and not can_rows:
            raise CorruptLogError(str(path), "no message decodes: " + next(iter(bad.values()))[1])
    if wanted and not with_can:
        missing = wanted - set(rows) - set(schema_of) - set(undecodable)
        if missing:
            raise McapTopicError(str(path), f"no messages on {', '.join(sorted(missing))}")
    if undecodable:
        warnings.warn(f"{path}: no decoder for " + ", ".join(f"{t} ({e})" for t, e in undecodable.items())
                      + " (known: json, protobuf, ros2msg)", UserWarning, stacklevel=2)
    frames = {t: _numbers(pl.DataFrame(r, infer_schema_length=None).sort("t_s", maintain_order=True), t, path)
              for t, r in rows.items()}
    can = pl.DataFrame(can_rows, schema=FRAME_SCHEMA).sort("t_s", maintain_order=True) if can_rows else None
    return McapLog(frames, metadata, can, schema_of)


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
                warnings.warn(f"{path}: {bad} of {n} values of {topic} {c} are not numbers (left empty)",
                              UserWarning, stacklevel=3)
    return frame


def _decoder(factories, rec: RawMessage, path: Path):
    for f in factories:
        try:
            d = f.decoder_for(rec.message_encoding, rec.schema)
        except Exception as exc:  # a factory that chokes on a malformed schema
            raise CorruptLogError(str(path), f"schema of {rec.topic} cannot be used: {exc}") from None
        if d is not None:
            return d
    return None
