"""What the rig's sensors make of the truth: their own sample rates, noise, quantisation,
a small bias, the load cell's slow drift, timestamp jitter and occasional dropped frames.

Each sensor gives a table of samples in SI units (``t_s`` is the logged timestamp, with
jitter, seconds from the start of the log). Seeded: the same seed gives the same samples.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ...models import kernel as k
from ...models.rigtest import RigTestTruth


@dataclass(frozen=True)
class Signal:
    name: str  # SI, unit in the name
    noise_sd: float
    resolution: float  # quantisation step, equal to the DBC scale
    bias: float = 0.0
    minimum: float = -np.inf  # the sensor saturates here (an encoder gives |v|, a pressure is >= 0)


@dataclass(frozen=True)
class Sensor:
    name: str
    rate_hz: float
    signals: tuple[Signal, ...]


# The rig's sensors. Rates: ring velocity sensor >= 1 kHz, hub encoder, drum encoder, load cell.
SENSORS = (
    Sensor("ring", 1000.0, (Signal("ring_speed_radps", 0.02, 0.002, bias=0.01), Signal("ring_twist_rad", 2e-5, 1e-5))),
    Sensor("wheel", 500.0, (Signal("wheel_speed_radps", 0.02, 0.02 * 2 * np.pi / 60),)),
    Sensor("drum", 200.0, (Signal("dyno_speed_mps", 0.003, 0.01 / 3.6, bias=-0.002, minimum=0.0),)),
    Sensor("load", 100.0, (Signal("normal_load_n", 12.0, 1.0),)),
    Sensor("brake", 100.0, (Signal("brake_pressure_bar", 0.05, 0.01, minimum=0.0), Signal("brake_torque_nm", 0.5, 0.1, minimum=0.0))),
    Sensor("status", 10.0, (Signal("test_phase", 0.0, 1.0),)),
)
BRAKE_GAIN_NM_PER_BAR = 20.0
JITTER_SD_S = 30e-6
DROP_PROBABILITY = 0.002
LOAD_DRIFT_N_PER_S = 1.5


def _truth_of(name: str, truth: RigTestTruth, t: np.ndarray) -> np.ndarray:
    y = truth.y
    series = {
        "ring_speed_radps": y[:, k.W_R],
        "ring_twist_rad": y[:, k.TH_R] - y[:, k.TH_W],
        "wheel_speed_radps": y[:, k.W_W],
        "dyno_speed_mps": y[:, k.V],
        "normal_load_n": np.full(truth.t_s.size, truth.normal_load_n),
        "brake_pressure_bar": truth.brake_torque_nm / BRAKE_GAIN_NM_PER_BAR,
        "brake_torque_nm": truth.brake_torque_nm,
    }
    if name == "test_phase":  # a state, not a measurement: hold the last value
        i = np.clip(np.searchsorted(truth.t_s, t, side="right") - 1, 0, truth.t_s.size - 1)
        return truth.phase[i].astype(float)
    return np.interp(t, truth.t_s, series[name])


@dataclass(frozen=True)
class SensorOptions:
    """Variations of the rig's sensors, for test matrices: the ring sensor's sample rate and a
    factor on the ring sensor's noise (speed and twist)."""
    ring_rate_hz: float = 1000.0
    ring_noise_scale: float = 1.0

    def sensors(self) -> tuple[Sensor, ...]:
        def ring(s: Sensor) -> Sensor:
            sig = tuple(dataclasses.replace(x, noise_sd=x.noise_sd * self.ring_noise_scale) for x in s.signals)
            return dataclasses.replace(s, rate_hz=self.ring_rate_hz, signals=sig)
        return tuple(ring(s) if s.name == "ring" else s for s in SENSORS)


DEFAULT_SENSORS = SensorOptions()


def _since_tare(truth: RigTestTruth, t_s: np.ndarray) -> np.ndarray:
    """Time since the current test's spin-up began (the rig tares the load cell then), so a long
    recording of many tests drifts no more than one test does."""
    from ...models.rigtest import PHASES

    spin = truth.phase == PHASES["spin_up"]
    starts = truth.t_s[spin & ~np.concatenate([[False], spin[:-1]])]
    starts = starts if starts.size and starts[0] <= 0.0 else np.concatenate([[0.0], starts])
    return t_s - starts[np.searchsorted(starts, t_s, side="right") - 1]


def sample(truth: RigTestTruth, *, seed: int, options: SensorOptions = DEFAULT_SENSORS) -> dict[str, dict[str, np.ndarray]]:
    """{sensor name: {"t_s": ..., signal name: ...}} for one recording."""
    rng = np.random.default_rng(seed)
    t_end = truth.t_s[-1]
    out = {}
    for sensor in options.sensors():
        t_true = np.arange(0.0, t_end, 1.0 / sensor.rate_hz)
        keep = rng.random(t_true.size) >= DROP_PROBABILITY
        keep[0] = True
        t_true = t_true[keep]
        t_log = np.maximum(t_true + rng.normal(0.0, JITTER_SD_S, t_true.size), 0.0)
        table = {"t_s": t_log}
        for sig in sensor.signals:
            x = _truth_of(sig.name, truth, t_true) + sig.bias + rng.normal(0.0, 1.0, t_true.size) * sig.noise_sd
            if sig.name == "normal_load_n":  # tared at each test's spin-up, drifting from there
                x = x + LOAD_DRIFT_N_PER_S * _since_tare(truth, t_true)
            table[sig.name] = np.round(np.maximum(x, sig.minimum) / sig.resolution) * sig.resolution
        out[sensor.name] = table
    return out
