"""What the rig's sensors make of the truth: their own sample rates, noise, quantisation,
a small bias, the load cell's slow drift, timestamp jitter and occasional dropped frames.

Each sensor gives a table of samples in SI units (``t_s`` is the logged timestamp, with
jitter, seconds from the start of the log). Seeded: the same seed gives the same samples.
``SensorOptions`` holds the opt-in variants (a narrow speed range, load-cell ripple, a
toothed-wheel hub, the ring sensor's low-pass and latency); each is off by default.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ...models import kernel as k
from ...models.errors import ArgumentError
from ...models.rigtest import RigTestTruth


@dataclass(frozen=True)
class Signal:
    """One signal of a sensor: its SI name (unit in the name), noise sd, quantisation step, bias, and
    the level it saturates at below, all in that unit."""
    name: str  # SI, unit in the name
    noise_sd: float
    resolution: float  # quantisation step, equal to the DBC scale
    bias: float = 0.0
    minimum: float = -np.inf  # the sensor saturates here (an encoder gives |v|, a pressure is >= 0)


@dataclass(frozen=True)
class Sensor:
    """One sensor: its name, sample rate (Hz) and signals (one CAN message or MCAP topic)."""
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


SERIES = {  # signal -> its truth on the truth's samples
    "ring_speed_radps": lambda tr: tr.y[:, k.W_R],
    "ring_twist_rad": lambda tr: tr.y[:, k.TH_R] - tr.y[:, k.TH_W],
    "wheel_speed_radps": lambda tr: tr.y[:, k.W_W],
    "dyno_speed_mps": lambda tr: tr.y[:, k.V],
    "normal_load_n": lambda tr: np.full(tr.t_s.size, tr.normal_load_n),
    "brake_pressure_bar": lambda tr: tr.brake_torque_nm / BRAKE_GAIN_NM_PER_BAR,
    "brake_torque_nm": lambda tr: tr.brake_torque_nm,
}
SPEEDS = ("ring_speed_radps", "wheel_speed_radps")  # what SensorOptions.speed_range_radps saturates


def _truth_of(name: str, truth: RigTestTruth, t: np.ndarray) -> np.ndarray:
    if name == "test_phase":  # a state, not a measurement: hold the last value
        i = np.clip(np.searchsorted(truth.t_s, t, side="right") - 1, 0, truth.t_s.size - 1)
        return truth.phase[i].astype(float)
    return np.interp(t, truth.t_s, SERIES[name](truth))


def lowpass(t_s: np.ndarray, x: np.ndarray, corner_hz: float) -> np.ndarray:
    """First-order low-pass of ``x`` on uniform samples ``t_s``, starting at rest at x[0]; exact for
    ``x`` linear between its samples (y' = (x - y) / tau, solved over each interval)."""
    from scipy.signal import lfilter, lfiltic

    h = (t_s[-1] - t_s[0]) / (t_s.size - 1)
    if np.ptp(np.diff(t_s)) > 1e-6 * h:
        raise ArgumentError("ring_lowpass_hz", "the truth's samples must be uniform (one truth sample rate)")
    tau = 1.0 / (2.0 * np.pi * corner_hz)
    a = np.exp(-h / tau)
    c = tau * (1.0 - a) / h
    b, den = [1.0 - c, c - a], [1.0, -a]
    return lfilter(b, den, x, zi=lfiltic(b, den, [x[0]], [x[0]]))[0]


def _ring_sensor(name: str, truth: RigTestTruth, t: np.ndarray, options) -> np.ndarray:
    """A ring signal through the ring sensor's own low-pass and latency."""
    x = SERIES[name](truth)
    if options.ring_lowpass_hz is not None:
        x = lowpass(truth.t_s, x, options.ring_lowpass_hz)
    return np.interp(t - options.ring_latency_s, truth.t_s, x)


def tooth_counts(angle_rad: np.ndarray, pitch_rad: float) -> np.ndarray:
    """Teeth counted (signed) up to each sample of the hub angle: a tooth counts once the hub has
    turned a whole pitch from the last counted one, either way (one pitch of hysteresis)."""
    out = np.empty(angle_rad.size, np.int64)
    n, ref = 0, float(angle_rad[0])
    for i, a in enumerate(angle_rad.tolist()):
        m = int((a - ref) / pitch_rad)  # whole pitches since the last count, towards zero
        if m:
            n, ref = n + m, ref + m * pitch_rad
        out[i] = n
    return out


def _toothed_hub(truth: RigTestTruth, t: np.ndarray, rate_hz: float, teeth: int) -> np.ndarray:
    """Hub speed from a toothed wheel: teeth counted over each sample interval x pitch / interval."""
    w = truth.y[:, k.W_W]  # the angle is re-referenced at lock; its speed is not: integrate it
    angle = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(truth.t_s))])
    pitch, period = 2.0 * np.pi / teeth, 1.0 / rate_hz
    counts = tooth_counts(angle, pitch)

    def at(tt):
        return counts[np.clip(np.searchsorted(truth.t_s, tt + 1e-9, side="right") - 1, 0, None)]

    return (at(t) - at(t - period)) * (pitch / period)


@dataclass(frozen=True, kw_only=True)
class SensorOptions:
    """Variations of the rig's sensors, for test matrices. Each is off by default (the logs are then
    those of the sensors above, bit for bit) and changes only its own channel:

    * ``ring_rate_hz``, ``ring_noise_scale``: the ring sensor's sample rate; a factor on its noise
      (speed and twist).
    * ``speed_range_radps``: ring and hub speed saturate at +-this (a DBC range narrower than the
      speeds while rolling, e.g. 31.4 rad/s = 300 rpm): the quantised value is clipped to the
      largest step inside the range (to rounding), and the DBC written beside a CAN log declares
      that range (``can_log.dbc_text``).
    * ``load_ripple_n``, ``load_ripple_hz``: a sinusoidal ripple on the load cell (amplitude,
      frequency; phase 0 at the log's start).
    * ``hub_teeth_per_rev``: the hub speed from a toothed wheel instead of an encoder: the teeth
      counted in each sample interval (the sensor's own 1/rate, dropped frames or not) times the
      tooth pitch over the interval; no noise or bias, the DBC's quantisation only. A tooth counts
      once the hub has turned a whole pitch from the last counted one, either way (the pickup's
      hysteresis is one pitch), so once the hub's swing is under a tooth it reads 0; counts are
      registered on the truth's samples (2 kHz).
    * ``ring_lowpass_hz``, ``ring_latency_s``: the ring sensor's own first-order low-pass (corner
      frequency) and latency (a pure delay), on both ring signals; the filter is exact for the
      truth linearly interpolated between its (uniform) samples.
    """
    ring_rate_hz: float = 1000.0
    ring_noise_scale: float = 1.0
    speed_range_radps: float | None = None
    load_ripple_n: float = 0.0
    load_ripple_hz: float = 0.7
    hub_teeth_per_rev: int | None = None
    ring_lowpass_hz: float | None = None
    ring_latency_s: float = 0.0

    def __post_init__(self):
        for name in ("ring_rate_hz", "speed_range_radps", "load_ripple_hz", "hub_teeth_per_rev", "ring_lowpass_hz"):
            value = getattr(self, name)
            if value is not None and not (value > 0 and np.isfinite(value)):
                raise ArgumentError(name, f"must be positive and finite, got {value}")
        for name in ("ring_noise_scale", "load_ripple_n", "ring_latency_s"):
            value = getattr(self, name)
            if not (value >= 0 and np.isfinite(value)):
                raise ArgumentError(name, f"must be >= 0 and finite, got {value}")

    def sensors(self) -> tuple[Sensor, ...]:
        """The rig's sensors with these options: the ring sensor at ``ring_rate_hz`` with its noise
        scaled by ``ring_noise_scale``."""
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
            noise = rng.normal(0.0, 1.0, t_true.size) * sig.noise_sd  # drawn for every signal: same stream
            table[sig.name] = _measure(sig, sensor, truth, t_true, noise, options)
        out[sensor.name] = table
    return out


def _top_step(limit: float, resolution: float) -> float:
    """The largest multiple of ``resolution`` not above ``limit`` (a limit on a step is that step:
    31.4 rad/s in 0.002 steps is 15700 of them, though 31.4 / 0.002 rounds to 15699.999...)."""
    return float(np.floor(limit / resolution * (1.0 + 1e-12)) * resolution)


def _measure(sig: Signal, sensor: Sensor, truth: RigTestTruth, t: np.ndarray, noise: np.ndarray,
             options: SensorOptions) -> np.ndarray:
    """One signal's logged values at the sample instants ``t`` (SensorOptions says what varies)."""
    if sig.name == "wheel_speed_radps" and options.hub_teeth_per_rev is not None:
        x = _toothed_hub(truth, t, sensor.rate_hz, options.hub_teeth_per_rev)  # a count: no noise, no bias
    elif sensor.name == "ring" and (options.ring_lowpass_hz is not None or options.ring_latency_s > 0):
        x = _ring_sensor(sig.name, truth, t, options) + sig.bias + noise
    else:
        x = _truth_of(sig.name, truth, t) + sig.bias + noise
    if sig.name == "normal_load_n":  # tared at each test's spin-up, drifting from there
        x = x + LOAD_DRIFT_N_PER_S * _since_tare(truth, t)
        if options.load_ripple_n > 0:
            x = x + options.load_ripple_n * np.sin(2.0 * np.pi * options.load_ripple_hz * t)
    q = np.round(np.maximum(x, sig.minimum) / sig.resolution) * sig.resolution
    if options.speed_range_radps is not None and sig.name in SPEEDS:  # the largest step inside the range
        q = np.clip(q, -_top_step(options.speed_range_radps, sig.resolution), _top_step(options.speed_range_radps,
                                                                                        sig.resolution))
    return q
