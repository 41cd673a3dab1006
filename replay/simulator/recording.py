"""One recording = one or more whole tests in a row, sampled by the sensors and written in a
log format chosen by suffix, with the truth in a sidecar JSON (never inside the log)."""
from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...decoders.formats import MCAP_ENCODINGS, format_of, manifest_path
from ...models import Rig, Tire, crossings
from ...models.errors import ArgumentError
from ...models.rigtest import RigTestPlan, RigTestTruth, run_test
from ..atomic import atomic_path
from . import can_log, mcap_log, sensors

TRUTH_SUFFIX = ".truth.json"


@dataclass(frozen=True)
class LogWriter:
    """How the simulator writes one (format family, MCAP encoding): ``write(path, samples, meta,
    test_id, tire_id, dbc)``; ``uses_dbc``: the log carries raw CAN frames, encoded with ``dbc``
    (the DBC's text, written beside the log)."""
    write: Callable[[Path, dict, dict, int, int, str], None]
    uses_dbc: bool


def _can_frames(samples, test_id, tire_id, dbc):
    return can_log.frames(samples, test_id=test_id, tire_id=tire_id, dbc=dbc)


# (family from decoders.formats, MCAP encoding) -> writer; a new output format is one row
WRITERS = {
    ("can", None): LogWriter(lambda f, s, m, i, t, d: can_log.write(f, _can_frames(s, i, t, d)), True),
    ("mcap", "json"): LogWriter(
        lambda f, s, m, i, t, d: mcap_log.write_json(f, s, m, epoch_s=can_log.LOG_START_EPOCH_S), False),
    ("mcap", "protobuf"): LogWriter(
        lambda f, s, m, i, t, d: mcap_log.write_protobuf(f, s, m, epoch_s=can_log.LOG_START_EPOCH_S), False),
    ("mcap", "can"): LogWriter(lambda f, s, m, i, t, d: mcap_log.write_ros2_can(f, _can_frames(s, i, t, d), m), True),
}
assert {enc for fam, enc in WRITERS if fam == "mcap"} == set(MCAP_ENCODINGS)


def join_tests(tests: list[RigTestTruth]) -> tuple[RigTestTruth, list[dict]]:
    """Concatenate tests back to back; event times are shifted to the recording's clock."""
    parts, events, offset = [], [], 0.0
    for tr in tests:
        parts.append(dataclasses.replace(tr, t_s=tr.t_s + offset,
                                         slips_s=tuple((a + offset, b + offset) for a, b in tr.slips_s)))
        if tr.t_lock_s is not None:
            events.append({"t_brake_s": tr.t_brake_s + offset, "t_lock_s": tr.t_lock_s + offset,
                           "v_lock_mps": tr.v_lock_mps, "t_rest_s": tr.t_rest_s + offset, "brake_held": tr.brake_held})
            if tr.slips_s:  # the stiction lock model's slips of the pads: (slip, re-stick) times
                events[-1]["slips_s"] = [list(s) for s in parts[-1].slips_s]
        offset = parts[-1].t_s[-1] + (tr.t_s[1] - tr.t_s[0])
    first = parts[0]
    joined = dataclasses.replace(
        first, t_s=np.concatenate([p.t_s for p in parts]), y=np.concatenate([p.y for p in parts]),
        phase=np.concatenate([p.phase for p in parts]), brake_torque_nm=np.concatenate([p.brake_torque_nm for p in parts]),
        slips_s=tuple(s for p in parts for s in p.slips_s))
    return joined, events


def _rel(path: Path, start: Path) -> str:
    return os.path.relpath(Path(path).resolve(), Path(start).resolve())


def write_recording(out: Path, tire: Tire, rig: Rig, *, tire_file: Path, rig_file: Path, plans: list[RigTestPlan],
                    seed: int = 0, test_id: int = 1, mcap_encoding: str = "json",
                    sensor_options: sensors.SensorOptions = sensors.DEFAULT_SENSORS) -> dict:
    """Simulate and write one recording; returns the truth written beside it."""
    out = Path(out)
    fmt = format_of(out, writing=True)
    writer = WRITERS.get((fmt.family, mcap_encoding if fmt.family == "mcap" else None))
    if writer is None:
        raise ArgumentError(str(out), f"unknown MCAP encoding {mcap_encoding!r} (known: {', '.join(MCAP_ENCODINGS)})")
    truth, events = join_tests([run_test(tire, rig, plan) for plan in plans])
    samples = sensors.sample(truth, seed=seed, options=sensor_options)
    tire_id = int("".join(ch for ch in tire.name if ch.isdigit()) or 0) % 256
    meta = {"tire": tire.name, "rig": rig.name, "test_id": f"T{test_id:04d}",
            "tire_file": _rel(tire_file, out.parent), "rig_file": _rel(rig_file, out.parent)}
    dbc_text = can_log.dbc_text(sensor_options.speed_range_radps)  # a narrower speed range is the DBC's too
    if writer.uses_dbc:
        meta["dbc"] = _dbc_beside(out.parent, can_log.dbc_name(sensor_options.speed_range_radps), dbc_text)
    with atomic_path(out) as tmp:
        writer.write(tmp, samples, meta, test_id, tire_id, dbc_text)
    if writer.uses_dbc:
        dbc = out.parent / meta["dbc"]
        if not dbc.exists():
            with atomic_path(dbc) as tmp:
                tmp.write_text(dbc_text)
    if fmt.metadata_in_sidecar:
        _write_json(manifest_path(out), meta)
    model = crossings(tire, rig, normal_load_n=truth.normal_load_n)
    truth_doc = {
        "log": out.name, "seed": seed, "metadata": meta, "normal_load_n": truth.normal_load_n,
        "v_star_mps": model.v_star_mps, "crossings_mps": list(model.crossings_mps),
        "frequency_at_v_star_hz": model.frequency_at_v_star_hz, "events": events,
        "log_start_epoch_s": can_log.LOG_START_EPOCH_S,
        # event times are seconds after log_start_epoch_s; the log's first frame is this late
        "first_sample_s": float(min(t["t_s"][0] for t in samples.values())),
        "tire": _plain(dataclasses.asdict(tire)), "rig": _plain(dataclasses.asdict(rig)),
        "plans": [dataclasses.asdict(p) for p in plans],
        "sensors": {s.name: {"rate_hz": s.rate_hz, "signals": [dataclasses.asdict(x) for x in s.signals]} for s in sensor_options.sensors()},
        "sensor_options": dataclasses.asdict(sensor_options),
    }
    _write_json(Path(f"{out}{TRUTH_SUFFIX}"), truth_doc)
    return truth_doc


def _dbc_beside(folder: Path, name: str, text: str) -> str:
    """The name of the log's DBC beside it: ``name``, unless a different file of that name is already
    there (another rig's, or an edited one): then ours goes beside it under a name of its own
    (its content's hash), the other is left as it is, and a warning says so."""
    import hashlib

    path = folder / name
    if not path.exists() or (path.is_file() and path.read_text(errors="replace") == text):
        return name
    own = f"{path.stem}-{hashlib.sha256(text.encode()).hexdigest()[:8]}{path.suffix}"
    from ...decoders.notes import note

    note(f"{path}: a different {name} is already there: the log's DBC is written as {own} and named in its "
         f"manifest (the other is left as it is)")
    return own


def _plain(d: dict) -> dict:
    return {k: v for k, v in d.items() if k != "source"}


def _write_json(path: Path, doc: dict) -> None:
    with atomic_path(path) as tmp:
        from ..serialise import dumps

        tmp.write_text(dumps(doc) + "\n")
