"""The simulated test matrix for the measured-v* estimator (issue: measured v* over the whole
observable range). Each case is a tire/rig/sensor variant written with ``rigreplay simulate``
(the CLI, in process) into a folder of logs with their truth sidecars; the benchmark
(``bench/bench_vstar.py``) and a handful of tests (``tests/replay/test_vstar_matrix.py``) use it.

Axes (58 cases; ``matrix(replicas)`` repeats them with other seeds): constant K_T 5000-25000 Nm/rad on tire 2's other parameters (v* ~ 9 -> 1.7 m/s on the
sample rig), tire 1 and tire 2 (table) as they are, v0 8-14 m/s, drum mass 250-800 kg
(deceleration about 8 -> 3 m/s^2), ring-speed noise x1 and x4, ring sensor at 500 Hz and
2 kHz, compliant and rigid suspension. Then 12 cases (``VARIANTS``, names ending in their tag)
with the simulator's opt-in lock transitions (``--lock-model``: the kinematic approach at
20 / 60 / 150 ms, constant hub deceleration to an abrupt stop, brake-pad stiction, brake-torque
overshoot; models/rigtest.py) and sensor variants (speed range 31.4 rad/s, load-cell ripple,
a toothed-wheel hub, the ring sensor's low-pass and latency), on tires whose v* lies inside
the test's speeds.
"""
from __future__ import annotations

import itertools
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path

import tomli_w

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_logs"


@dataclass(frozen=True)
class Case:
    name: str
    tire: str  # "tire1", "tire2" (table) or "kt<K_T>" (tire 2 with a constant K_T)
    v0_mps: float
    drum_mass_kg: float
    noise_scale: float
    ring_rate_hz: float
    suspension: str
    seed: int
    flags: tuple[str, ...] = ()  # more `rigreplay simulate` flags (lock model, sensor variants)


def case(tire: str, v0: float, mass: float, noise: float, rate: float, susp: str, seed: int, *, tag: str = "",
         flags: tuple[str, ...] = ()) -> Case:
    name = f"{tire}_v{v0:g}_m{mass:g}_n{noise:g}_r{rate:g}_{susp[:4]}_s{seed}" + (f"_{tag}" if tag else "")
    return Case(name, tire, v0, mass, noise, rate, susp, seed, tuple(flags))


FOREIGN_LIKE = ("--speed-range-radps", "31.4", "--load-ripple-n", "10", "--load-ripple-hz", "0.7")
# (tire, v0, ring rate, tag, flags): the opt-in lock transitions and sensor variants, on the sample rig
VARIANTS = (
    ("kt8000", 10.0, 1000.0, "kin20ms", ("--lock-model", "kinematic", "--lock-tau-ms", "20")),
    ("kt10000", 10.0, 1000.0, "kin60ms_range_ripple", ("--lock-model", "kinematic", "--lock-tau-ms", "60",
                                                        *FOREIGN_LIKE)),
    ("kt13000", 12.0, 1000.0, "kin150ms", ("--lock-model", "kinematic", "--lock-tau-ms", "150")),
    ("kt10000", 14.0, 1000.0, "kin60ms_range", ("--lock-model", "kinematic", "--lock-tau-ms", "60",
                                                 "--speed-range-radps", "31.4")),
    ("tire2", 10.0, 1000.0, "decel300", ("--lock-model", "decel", "--hub-decel-radps2", "300")),
    ("kt8000", 10.0, 1000.0, "decel1000", ("--lock-model", "decel", "--hub-decel-radps2", "1000")),
    ("tire2", 10.0, 1000.0, "stiction", ("--lock-model", "stiction", "--brake-shape", "step", "--brake-max-nm", "700",
                                         "--static-brake-torque-nm", "720")),
    ("kt10000", 10.0, 1000.0, "overshoot", ("--lock-model", "overshoot", "--brake-max-nm", "900")),
    ("tire2", 10.0, 1000.0, "teeth500", ("--hub-teeth", "500")),
    ("kt8000", 10.0, 1000.0, "lp60_lat3", ("--ring-lowpass-hz", "60", "--ring-latency-ms", "3")),
    ("kt13000", 10.0, 500.0, "lp40", ("--ring-lowpass-hz", "40",)),
    ("tire2", 12.0, 1000.0, "kin40ms_foreign", ("--lock-model", "kinematic", "--lock-tau-ms", "40", *FOREIGN_LIKE,
                                                "--ring-lowpass-hz", "80", "--ring-latency-ms", "1")),
)


def matrix(replicas: int = 1) -> list[Case]:
    """58 cases: the issue's own four (constant K_T on the sample rig from 10 m/s), then a rotating
    design over the axes (every level of every axis appears often, every K_T meets every v0);
    seeds all different; then the lock and sensor ``VARIANTS``. ``replicas`` > 1 repeats the whole
    design with other seeds."""
    return [c for r in range(replicas) for c in _design(1000 * r)]


def _design(seed0: int) -> list[Case]:
    kts = ["kt5000", "kt8000", "kt13000", "kt17000", "kt25000"]
    v0s = [8.0, 10.0, 14.0]
    masses = [250.0, 400.0, 800.0]
    noises = [1.0, 4.0]
    rates = [500.0, 2000.0]
    out = [case(kt, 10.0, 400.0, 1.0, 1000.0, "compliant", seed0 + 50 + i)
           for i, kt in enumerate(["kt5000", "kt13000", "kt17000", "kt25000"])]
    for i, (kt, v0) in enumerate(itertools.product(kts, v0s)):
        for j in range(2):
            out.append(case(kt, v0, masses[(i + j) % 3], noises[(i + j) % 2], rates[(i // 2 + j) % 2],
                            "compliant", seed0 + 100 + 2 * i + j))
    for i, (t, v0) in enumerate(itertools.product(["tire1", "tire2"], v0s)):
        out.append(case(t, v0, masses[i % 3], noises[(i + 1) % 2], rates[i % 2], "compliant", seed0 + 200 + i))
    for i, (kt, v0) in enumerate(itertools.product(["kt5000", "kt25000", "tire2"], [10.0, 14.0])):
        out.append(case(kt, v0, masses[(i + 1) % 3], noises[i % 2], rates[(i + 1) % 2], "rigid", seed0 + 300 + i))
    for i, (tire, v0, rate, tag, flags) in enumerate(VARIANTS):
        out.append(case(tire, v0, 400.0, 1.0, rate, "compliant", seed0 + 400 + i, tag=tag, flags=flags))
    return out


def _write_params(c: Case, folder: Path) -> tuple[Path, Path]:
    base_tire = "tire1" if c.tire == "tire1" else "tire2"
    tire = tomllib.loads((SAMPLES / "tires" / f"{base_tire}.toml").read_text())
    if c.tire.startswith("kt"):
        tire.pop("kt_table", None)
        tire["kt_nm_per_rad"] = float(c.tire[2:])
        tire["name"] = f"tire2-{c.tire}"
    rig = tomllib.loads((SAMPLES / "rig.toml").read_text())
    rig["drum_mass_kg"] = c.drum_mass_kg
    rig["suspension"] = c.suspension
    rig["name"] = f"dyno-{c.suspension}-m{c.drum_mass_kg:g}"
    tire_file, rig_file = folder / f"{c.name}.tire.toml", folder / f"{c.name}.rig.toml"
    tire_file.write_text(tomli_w.dumps(tire))
    rig_file.write_text(tomli_w.dumps(rig))
    return tire_file, rig_file


def make(c: Case, folder: Path, *, suffix: str = ".blf") -> Path:
    """The case's log (made once; reused while its truth sidecar exists)."""
    from rigreplay.replay.cli import main

    folder.mkdir(parents=True, exist_ok=True)
    log = folder / f"{c.name}{suffix}"
    if Path(f"{log}.truth.json").exists():
        return log
    tire_file, rig_file = _write_params(c, folder)
    rc = main(["simulate", "--tire", str(tire_file), "--rig", str(rig_file), "-o", str(log),
               "--v0-mps", f"{c.v0_mps:g}", "--seed", str(c.seed), "--ring-rate-hz", f"{c.ring_rate_hz:g}",
               "--ring-noise-scale", f"{c.noise_scale:g}", *c.flags])
    if rc != 0:
        raise RuntimeError(f"simulate failed for {c.name}")
    return log


def truth(log: Path) -> dict:
    return json.loads(Path(f"{log}.truth.json").read_text())
