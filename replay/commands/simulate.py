"""``rigreplay simulate``: the rig simulator, writing a rig log and its truth sidecar."""
from __future__ import annotations

import argparse
from pathlib import Path

from ...decoders.formats import MCAP_ENCODINGS
from . import _types as T

HELP = "simulate a locked-wheel braking test on the dyno and write a rig log (CAN or MCAP)"
DESCRIPTION = """\
Simulate a whole test (spin-up to v0, settle, road-load, brake ramp until the wheel locks,
hold until the drum stops, tail at rest) with realistic sensors (rates, noise,
quantisation, bias, load-cell drift, timestamp jitter, dropped frames) and write it as a
CAN log (.blf, .asc, .log, .csv, .trc, ... through python-can, encoded with the rig DBC,
written beside the log as rig.dbc) or as MCAP (--mcap-encoding json | protobuf | can).
The truth (parameters, the model's v* at the log's load, lock times) goes to
OUT.truth.json; CAN logs also get OUT.manifest.json naming the tire, rig and DBC.

Opt-in: other lock transitions (--lock-model kinematic | decel | stiction | overshoot) and
sensor variants (a narrow speed range, load-cell ripple, a toothed-wheel hub, the ring
sensor's low-pass and latency); without them the logs are those of earlier versions.

examples:
  rigreplay simulate --tire sample_logs/tires/tire2.toml --rig sample_logs/rig.toml -o out/t2.blf
  rigreplay simulate --tire sample_logs/tires/tire2.toml --rig sample_logs/rig.toml -o out/t2_kin.blf \\
      --lock-model kinematic --lock-tau-ms 60 --speed-range-radps 31.4 --load-ripple-n 10
  rigreplay simulate --tire sample_logs/tires/tire2.toml --rig sample_logs/rig.toml \\
      --v0-mps 10 --v0-mps 8 -o out/two_events.mcap --mcap-encoding protobuf
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``simulate``: the tire and rig files, the log to write, each test's speed and brake, the lock
    model and the sensor variants."""
    p.add_argument("--tire", required=True, type=Path, metavar="TIRE.toml")
    p.add_argument("--rig", required=True, type=Path, metavar="RIG.toml")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="OUT", help="log to write; format by suffix")
    p.add_argument("--v0-mps", type=T.in_range(0.5, 60.0, "m/s"), action="append", default=None,
                   help="drum speed at the switch to road-load [m/s]; repeat for several braking events (default 10)")
    p.add_argument("--coast-down", action="store_true", help="no brake: a road-load coast-down with no event")
    p.add_argument("--seed", type=T.natural, default=0, help="seed of the sensor noise, jitter and drops (default 0)")
    p.add_argument("--test-id", type=T.natural, default=1, help="test number written into the log's metadata")
    p.add_argument("--mcap-encoding", default="json", choices=MCAP_ENCODINGS,
                   help="for .mcap: decoded signals as JSON or protobuf, or raw CAN frames (ROS 2 can_msgs/Frame)")
    p.add_argument("--ring-rate-hz", type=T.in_range(50.0, 100000.0, "Hz"), default=1000.0,
                   help="sample rate of the ring speed sensor [Hz] (default 1000)")
    p.add_argument("--ring-noise-scale", type=T.non_negative, default=1.0,
                   help="factor on the ring sensor's noise (0.02 rad/s, 2e-5 rad at 1; default 1)")
    p.add_argument("--brake-rate-nm-per-s", type=T.positive, default=6000.0,
                   help="slope of the brake-torque ramp on the hub, or the exponential's initial slope [N m/s] "
                        "(default 6000)")
    p.add_argument("--rest-s", type=T.positive, default=1.0,
                   help="time at rest after each test, before the next spin-up [s] (default 1): e.g. 354 for "
                        "ten tests in an hour-long log")
    p.add_argument("--brake-shape", choices=("ramp", "step", "exponential"), default="ramp",
                   help="how the brake torque rises to its maximum (--brake-max-nm): a ramp, a step, or a "
                        "first-order (exponential) build-up (default ramp)")
    p.add_argument("--brake-max-nm", type=T.positive, default=1500.0,
                   help="the brake torque's maximum [N m] (default 1500); the stiction model's kinetic torque")
    _lock_arguments(p.add_argument_group("lock transition (models/rigtest.py's docstring says what each assumes)"))
    _sensor_arguments(p.add_argument_group("sensor variants (all off by default)"))


# models/rigtest.py's LOCK_MODELS (not imported here: parsing flags compiles no kernels; a test checks they agree)
LOCK_MODEL_NAMES = ("brake", "kinematic", "decel", "stiction", "overshoot")


def _lock_arguments(g) -> None:
    g.add_argument("--lock-model", choices=LOCK_MODEL_NAMES, default="brake",
                   help="how the hub comes to rest: brake torque on the free hub (brake, the default); speed imposed "
                        "along exp(-t/tau) (kinematic); constant deceleration to an abrupt stop (decel); brake-pad "
                        "stiction after the stop (stiction); second-order brake torque with overshoot (overshoot)")
    g.add_argument("--lock-tau-ms", type=T.in_range(1.0, 1000.0, "ms"), default=60.0,
                   help="kinematic: time constant of the hub's approach to rest [ms] (default 60)")
    g.add_argument("--hub-decel-radps2", type=T.positive, default=100.0,
                   help="decel: the hub's constant deceleration [rad/s^2] (default 100)")
    g.add_argument("--static-brake-torque-nm", type=T.positive, default=2000.0,
                   help="stiction: the torque the stuck pads hold [N m], above --brake-max-nm (default 2000)")
    g.add_argument("--brake-overshoot", type=T.in_range(0.0, 0.99, ""), default=0.2,
                   help="overshoot: the brake torque's overshoot over --brake-max-nm, a fraction (default 0.2)")
    g.add_argument("--brake-natural-hz", type=T.positive, default=10.0,
                   help="overshoot: natural frequency of the brake torque's second-order response [Hz] (default 10)")


def _sensor_arguments(g) -> None:
    g.add_argument("--speed-range-radps", type=T.positive, default=None,
                   help="ring and hub speed saturate at +-this [rad/s], e.g. 31.4 (300 rpm)")
    g.add_argument("--load-ripple-n", type=T.non_negative, default=0.0, help="load-cell ripple amplitude [N]")
    g.add_argument("--load-ripple-hz", type=T.positive, default=0.7, help="load-cell ripple frequency [Hz] (default 0.7)")
    g.add_argument("--hub-teeth", type=T.natural, default=None,
                   help="hub speed from a toothed wheel of this many teeth (teeth counted per sample interval)")
    g.add_argument("--ring-lowpass-hz", type=T.positive, default=None,
                   help="the ring sensor's own first-order low-pass, corner frequency [Hz] (e.g. 40-80)")
    g.add_argument("--ring-latency-ms", type=T.non_negative, default=0.0, help="the ring sensor's latency [ms]")


def plan_options(args: argparse.Namespace) -> dict:
    """RigTestPlan's brake and lock fields from the flags."""
    return dict(brake=not args.coast_down, brake_rate_nm_per_s=args.brake_rate_nm_per_s, brake_shape=args.brake_shape,
                tail_s=args.rest_s, brake_max_nm=args.brake_max_nm, lock_model=args.lock_model,
                lock_tau_s=args.lock_tau_ms * 1e-3, hub_decel_radps2=args.hub_decel_radps2,
                static_brake_torque_nm=args.static_brake_torque_nm, brake_overshoot=args.brake_overshoot,
                brake_natural_hz=args.brake_natural_hz)


def sensor_options(args: argparse.Namespace):
    """The ``SensorOptions`` of the flags."""
    from ..simulator.sensors import SensorOptions

    return SensorOptions(ring_rate_hz=args.ring_rate_hz, ring_noise_scale=args.ring_noise_scale,
                         speed_range_radps=args.speed_range_radps, load_ripple_n=args.load_ripple_n,
                         load_ripple_hz=args.load_ripple_hz, hub_teeth_per_rev=args.hub_teeth or None,
                         ring_lowpass_hz=args.ring_lowpass_hz, ring_latency_s=args.ring_latency_ms * 1e-3)


def run(args: argparse.Namespace) -> int:
    """``simulate``: writes the simulated log and its truth sidecar, and prints the model's v* and the
    locks; exit status 0."""
    from ...models import load_rig, load_tire
    from ...models.rigtest import RigTestPlan
    from ..simulator.recording import write_recording

    tire, rig = load_tire(args.tire), load_rig(args.rig)
    plans = [RigTestPlan(v0_mps=v, **plan_options(args)) for v in (args.v0_mps or [10.0])]
    truth = write_recording(args.output, tire, rig, tire_file=args.tire, rig_file=args.rig, plans=plans,
                            seed=args.seed, test_id=args.test_id, mcap_encoding=args.mcap_encoding,
                            sensor_options=sensor_options(args))
    vs = "none" if truth["v_star_mps"] is None else f"{truth['v_star_mps']:.3f} m/s"
    locks = ", ".join(f"t = {e['t_lock_s']:.3f} s at {e['v_lock_mps']:.2f} m/s" for e in truth["events"]) or "no event"
    print(f"wrote {args.output} ({tire.name} on {rig.name}; model v* {vs}; lock: {locks})")
    return 0
