"""Sensor samples -> MCAP: decoded signals as JSON or protobuf messages, or the raw CAN
frames as ROS 2 ``can_msgs/msg/Frame`` messages. Test metadata goes in a metadata record."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

METADATA_NAME = "rigreplay.test"
TOPIC_PREFIX = "/rig/"
CAN_TOPIC = "/can/frames"


def _ns(t_s: float, epoch_s: float) -> int:
    return int(round((epoch_s + t_s) * 1e9))


def _fields(table: dict) -> list[str]:
    return [c for c in table if c != "t_s"]


def write_json(path: Path, samples: dict, metadata: dict[str, str], *, epoch_s: float) -> None:
    """Writes the sensors' ``samples`` as an MCAP of JSON messages (one topic per sensor, a JSON schema
    each) with the ``metadata`` record; log times from ``epoch_s`` (Unix s)."""
    from mcap.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="rigreplay")
        channels = {}
        for sensor, table in samples.items():
            schema = {"type": "object", "title": f"rigreplay.{sensor}",
                      "properties": {c: {"type": "number"} for c in _fields(table)}}
            sid = w.register_schema(name=f"rigreplay.{sensor}", encoding="jsonschema", data=json.dumps(schema).encode())
            channels[sensor] = w.register_channel(topic=TOPIC_PREFIX + sensor, message_encoding="json", schema_id=sid)
        for sensor, t_s, row in _rows(samples):
            ns = _ns(t_s, epoch_s)
            w.add_message(channel_id=channels[sensor], log_time=ns, publish_time=ns, sequence=0,
                          data=json.dumps(row).encode())
        w.add_metadata(METADATA_NAME, metadata)
        w.finish()


def _rows(samples: dict):
    """(sensor, t_s, {field: value}) for every sample of every sensor, in time order."""
    events = []
    for sensor, table in samples.items():
        names = _fields(table)
        cols = [np.asarray(table[c], float) for c in names]
        for i, t in enumerate(table["t_s"]):
            events.append((float(t), sensor, {n: float(c[i]) for n, c in zip(names, cols, strict=True)}))
    events.sort(key=lambda e: e[0])
    for t, sensor, row in events:
        yield sensor, t, row


def protobuf_classes(samples: dict) -> dict:
    """One protobuf message class per sensor, built from a descriptor (no protoc needed)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fdp = descriptor_pb2.FileDescriptorProto(name="rigreplay/rig.proto", package="rigreplay", syntax="proto3")
    for sensor, table in samples.items():
        m = fdp.message_type.add(name=sensor.capitalize())
        for i, name in enumerate(_fields(table), start=1):
            m.field.add(name=name, number=i, type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
                        label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fdp)
    return {s: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"rigreplay.{s.capitalize()}")) for s in samples}


def write_protobuf(path: Path, samples: dict, metadata: dict[str, str], *, epoch_s: float) -> None:
    """Writes the sensors' ``samples`` as an MCAP of protobuf messages (one topic per sensor) with the
    ``metadata`` record; log times from ``epoch_s`` (Unix s)."""
    from mcap_protobuf.writer import Writer

    classes = protobuf_classes(samples)
    with open(path, "wb") as f:
        w = Writer(f)
        for sensor, t_s, row in _rows(samples):
            ns = _ns(t_s, epoch_s)
            w.write_message(topic=TOPIC_PREFIX + sensor, message=classes[sensor](**row), log_time=ns, publish_time=ns)
        w.add_metadata(METADATA_NAME, metadata)
        w.finish()


CAN_FRAME_MSGDEF = """std_msgs/Header header
uint32 id
bool is_rtr
bool is_extended
bool is_error
uint8 dlc
uint8[8] data
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


def write_ros2_can(path: Path, messages: list, metadata: dict[str, str]) -> None:
    """Raw CAN frames (python-can Messages with absolute timestamps) as ROS 2 can_msgs/Frame."""
    from mcap_ros2.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef("can_msgs/msg/Frame", CAN_FRAME_MSGDEF)
        for m in messages:
            ns = int(round(m.timestamp * 1e9))
            data = bytes(m.data).ljust(8, b"\0")
            w.write_message(topic=CAN_TOPIC, schema=schema, log_time=ns, publish_time=ns, message={
                "header": {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}, "frame_id": "can1"},
                "id": m.arbitration_id, "is_rtr": m.is_remote_frame, "is_extended": m.is_extended_id,
                "is_error": m.is_error_frame, "dlc": m.dlc, "data": list(data)})
        w.add_metadata(METADATA_NAME, metadata)
        w.finish()
