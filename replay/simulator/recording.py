"""One recording = one or more whole tests in a row, sampled by the sensors and written in a
log format chosen by suffix, with the truth in a sidecar JSON (never inside the log)."""
from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np

from ...models import Rig, Tire, crossings
from ...models.rigtest import RigTestPlan, RigTestTruth, run_test

from ..atomic import atomic_path
from ...models.errors import ArgumentError
from ..errors import OutputError
from . import can_log, mcap_log, sensors

TRUTH_SUFFIX = ".truth.json"
MANIFEST_SUFFIX = ".manifest.json"
MCAP_ENCODINGS = {"json": "write_json", "protobuf": "write_protobuf", "can": "write_ros2_can"}


def can_suffixes() -> set[str]:
    from can.io.logger import MESSAGE_WRITERS

    return {s for s in MESSAGE_WRITERS if s not in {".txt", ".db"}}


def join_tests(tests: list[RigTestTruth]) -> tuple[RigTestTruth, list[dict]]:
    """Concatenate tests back to back; event times are shifted to the recording's clock."""
    parts, events, offset = [], [], 0.0
    for tr in tests:
        parts.append(dataclasses.replace(tr, t_s=tr.t_s + offset))
        if tr.t_lock_s is not None:
            events.append({"t_brake_s": tr.t_brake_s + offset, "t_lock_s": tr.t_lock_s + offset,
                           "v_lock_mps": tr.v_lock_mps, "t_rest_s": tr.t_rest_s + offset, "brake_held": tr.brake_held})
        offset = parts[-1].t_s[-1] + (tr.t_s[1] - tr.t_s[0])
    first = parts[0]
    joined = dataclasses.replace(
        first, t_s=np.concatenate([p.t_s for p in parts]), y=np.concatenate([p.y for p in parts]),
        phase=np.concatenate([p.phase for p in parts]), brake_torque_nm=np.concatenate([p.brake_torque_nm for p in parts]))
    return joined, events


def _rel(path: Path, start: Path) -> str:
    return os.path.relpath(Path(path).resolve(), Path(start).resolve())


def write_recording(out: Path, tire: Tire, rig: Rig, *, tire_file: Path, rig_file: Path, plans: list[RigTestPlan],
                    seed: int = 0, test_id: int = 1, mcap_encoding: str = "json",
                    sensor_options: sensors.SensorOptions = sensors.SensorOptions()) -> dict:
    """Simulate and write one recording; returns the truth written beside it."""
    out = Path(out)
    suffix = "".join(out.suffixes[-2:]) if out.suffix == ".gz" else out.suffix
    if suffix != ".mcap" and suffix not in can_suffixes():
        raise OutputError(str(out), f"cannot write this format (known: .mcap, {', '.join(sorted(can_suffixes()))})")
    if mcap_encoding not in MCAP_ENCODINGS:
        raise ArgumentError(str(out), f"unknown MCAP encoding {mcap_encoding!r} (known: {', '.join(MCAP_ENCODINGS)})")
    truth, events = join_tests([run_test(tire, rig, plan) for plan in plans])
    samples = sensors.sample(truth, seed=seed, options=sensor_options)
    tire_id = int("".join(ch for ch in tire.name if ch.isdigit()) or 0) % 256
    meta = {"tire": tire.name, "rig": rig.name, "test_id": f"T{test_id:04d}",
            "tire_file": _rel(tire_file, out.parent), "rig_file": _rel(rig_file, out.parent)}
    with atomic_path(out) as tmp:
        if suffix == ".mcap" and mcap_encoding == "can":
            meta["dbc"] = "rig.dbc"
            mcap_log.write_ros2_can(tmp, can_log.frames(samples, test_id=test_id, tire_id=tire_id), meta)
        elif suffix == ".mcap":
            getattr(mcap_log, MCAP_ENCODINGS[mcap_encoding])(tmp, samples, meta, epoch_s=can_log.LOG_START_EPOCH_S)
        else:
            meta["dbc"] = "rig.dbc"
            can_log.write(tmp, can_log.frames(samples, test_id=test_id, tire_id=tire_id))
    if "dbc" in meta:
        dbc = out.parent / "rig.dbc"
        if not dbc.exists():
            with atomic_path(dbc) as tmp:
                tmp.write_text(can_log.dbc_text())
    if suffix != ".mcap":
        _write_json(Path(f"{out}{MANIFEST_SUFFIX}"), meta)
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
    }
    _write_json(Path(f"{out}{TRUTH_SUFFIX}"), truth_doc)
    return truth_doc


def _plain(d: dict) -> dict:
    return {k: v for k, v in d.items() if k != "source"}


def _write_json(path: Path, doc: dict) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(doc, indent=2) + "\n")
