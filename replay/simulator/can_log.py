"""Sensor samples -> CAN frames (encoded by cantools with the rig's DBC) -> any log format
python-can writes (chosen by suffix: .blf, .asc, .log, .csv, .trc, ...)."""
from __future__ import annotations

import re
from importlib import resources
from pathlib import Path

import numpy as np

# sensor -> (DBC message, {DBC signal: (sample column, factor from SI to the DBC unit)})
CAN_LAYOUT = {
    "ring": ("RingSensor", {"RingSpeed": ("ring_speed_radps", 1.0), "RingTwist": ("ring_twist_rad", 1.0)}),
    "wheel": ("WheelEncoder", {"WheelSpeed": ("wheel_speed_radps", 60.0 / (2 * np.pi))}),
    "drum": ("DrumEncoder", {"DrumSpeed": ("dyno_speed_mps", 3.6)}),
    "load": ("LoadCell", {"NormalLoad": ("normal_load_n", 1e-3)}),
    "brake": ("Brake", {"BrakePressure": ("brake_pressure_bar", 1.0), "BrakeTorque": ("brake_torque_nm", 1.0)}),
}
LOG_START_EPOCH_S = 1_793_700_000.0  # 2026-11-03, when the sample tests were "run"


def dbc_text(speed_range_radps: float | None = None) -> str:
    """The rig's DBC; with ``speed_range_radps`` (SensorOptions), ring and hub speed declare that
    narrower range (in their DBC units, rounded inwards), as a rig whose sensors saturate there."""
    text = resources.files("rigreplay.replay.simulator").joinpath("rig.dbc").read_text()
    if speed_range_radps is None:
        return text
    for sensor in ("ring", "wheel"):
        msg, signals = CAN_LAYOUT[sensor]
        for sig, (col, factor) in signals.items():
            if col.endswith("_speed_radps"):
                top = np.floor(speed_range_radps * factor * 1000.0) / 1000.0
                text = re.sub(rf"(SG_ {sig} :[^\[]*)\[[^\]]*\]", rf"\g<1>[{-top:g}|{top:g}]", text)
    return text


def dbc_name(speed_range_radps: float | None = None) -> str:
    """The file the DBC is written to beside the log (one per speed range, so logs can share a folder)."""
    return "rig.dbc" if speed_range_radps is None else f"rig_range{speed_range_radps:g}radps.dbc"


def load_db(text: str | None = None):
    """The DBC ``text`` (default: the rig's) as a cantools database."""
    import cantools

    return cantools.database.load_string(dbc_text() if text is None else text, database_format="dbc")


def frames(samples: dict, *, test_id: int, tire_id: int, dbc: str | None = None) -> list:
    """All frames of a recording as python-can Messages, in time order (``dbc``: its text, else the rig's)."""
    import can

    db = load_db(dbc)
    out = []
    for sensor, (msg_name, signals) in CAN_LAYOUT.items():
        msg = db.get_message_by_name(msg_name)
        table = samples[sensor]
        # values outside a signal's DBC range saturate, as the sensor's CAN interface would
        cols = {sig: np.clip(table[col] * factor, msg.get_signal_by_name(sig).minimum, msg.get_signal_by_name(sig).maximum)
                for sig, (col, factor) in signals.items()}
        for i, t in enumerate(table["t_s"]):
            values = {sig: float(v[i]) for sig, v in cols.items()}
            if msg_name == "WheelEncoder":
                values["WheelCounter"] = i % 256
            data = msg.encode(values, scaling=True, strict=False)
            out.append(can.Message(timestamp=float(LOG_START_EPOCH_S + t), arbitration_id=msg.frame_id,
                                   is_extended_id=msg.is_extended_frame, dlc=len(data), data=data, channel=1))
    status = db.get_message_by_name("RigStatus")
    st = samples["status"]
    for i, (t, phase) in enumerate(zip(st["t_s"], st["test_phase"], strict=True)):
        values = {"StatusMux": 0, "TestPhase": int(phase)} if i % 2 == 0 else {"StatusMux": 1, "TestId": test_id, "TireId": tire_id}
        data = status.encode(values, strict=False)
        out.append(can.Message(timestamp=float(LOG_START_EPOCH_S + t), arbitration_id=status.frame_id, is_extended_id=True,
                               dlc=len(data), data=data, channel=1))
    out.sort(key=lambda m: m.timestamp)
    return out


def write(path: Path, messages: list) -> None:
    """Write python-can Messages to ``path`` with python-can's writer for its suffix."""
    import can

    with can.Logger(str(path)) as logger:
        for m in messages:
            logger.on_message_received(m)
